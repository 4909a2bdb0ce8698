"""The end-to-end chain of Fig. 4 and its scoring (Section 5).

For one robot learner:

1. human demonstrations: letters placed in the human workspace, traced by the human IK;
2. babbling, workspace alignment ``T_R^H`` and correspondences (:mod:`.setup`);
3. a mapping (PA or LPA) fitted on the correspondences;
4. every human trajectory point (joints + end-effector) mapped to the robot, the robot
   joint trajectories of each letter encoded by one DMP and the first demonstration
   reproduced from it;
5. scores: *mapping error*, the mean task-space distance between the robot's forward
   kinematics along the mapped joint trajectory and the letter located in the robot frame
   by ``T_R^H``; *encoding error*, the same after DMP reproduction (against the letter,
   Section 5.1's "original demonstrations"; README "Where we deviate" 21 and
   :func:`lpalfd.experiments.runner.reference_ik_dmp` for the IK + DMP reference).

The IK baseline (the paper's ground truth, which knows the robot model) traces the
letters in the robot frame with the robot's own IK and is encoded and scored the same
way. Robot-to-robot transfer uses a robot as the teacher (:func:`robot_teacher`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from lpalfd.exceptions import ConfigError, DataError
from lpalfd.experiments.setup import (
    DEFAULT_BABBLE_SPREAD,
    DEFAULT_LETTER_SIZE,
    Letters,
    RobotSetup,
    TeacherDemos,
    robot_setup,
    teacher_demonstrations,
)
from lpalfd.kinematics.arm import Arm
from lpalfd.taskspace import POSITION
from lpalfd.transfer import defaults
from lpalfd.transfer.chain import (
    MappingName,
    Regressor,
    TimeAlignment,
    check_coverage,
    fit_dmp,
    make_mapping,
    map_trajectories,
    trace_many,
)

_Regressor = Regressor


@dataclass
class RouteResult:
    """Scores and trajectories of one transfer route (e.g. human -> Meka with LPA).

    All errors are in metres, in the robot frame.

    Attributes
    ----------
    name : str
        ``"pa"``, ``"lpa"`` or ``"ik"``.
    mapping_error, encoding_error : dict letter -> float
        Per-letter mean task-space errors.
    letter_size : dict letter -> float
        Height of each letter in the robot frame (to report relative errors).
    targets : dict letter -> list of (T, 3)
        The letters in the robot frame (ground truth).
    mapped_paths : dict letter -> list of (T, 3)
        Robot FK along the mapped joint trajectories.
    joints : dict letter -> list of (T, n)
        The mapped robot joint trajectories.
    reproduction : dict letter -> (T, 3)
        Robot FK along the DMP reproduction of the first demonstration.
    """

    name: str
    mapping_error: dict[str, float]
    encoding_error: dict[str, float]
    letter_size: dict[str, float]
    targets: Letters = field(repr=False)
    mapped_paths: Letters = field(repr=False)
    joints: Letters = field(repr=False)
    reproduction: dict[str, NDArray[np.float64]] = field(repr=False)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def mapping_error_mean(self) -> float:
        """Mean mapping error over letters (m)."""
        return float(np.mean(list(self.mapping_error.values())))

    @property
    def encoding_error_mean(self) -> float:
        """Mean encoding error over letters (m)."""
        return float(np.mean(list(self.encoding_error.values())))

    def relative(self, which: Literal["mapping", "encoding"] = "mapping") -> float:
        """Mean error relative to the letter size (dimensionless)."""
        errs = self.mapping_error if which == "mapping" else self.encoding_error
        return float(np.mean([errs[k] / self.letter_size[k] for k in errs]))

    def summary(self) -> dict[str, Any]:
        """Numbers only (JSON-compatible)."""
        return {
            "route": self.name,
            "mapping_error_m": self.mapping_error_mean,
            "encoding_error_m": self.encoding_error_mean,
            "mapping_error_rel": self.relative("mapping"),
            "encoding_error_rel": self.relative("encoding"),
            "per_letter": {
                k: {
                    "mapping_error_m": self.mapping_error[k],
                    "encoding_error_m": self.encoding_error[k],
                    "letter_size_m": self.letter_size[k],
                }
                for k in self.mapping_error
            },
            **self.info,
        }


def _mean_dist(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float(np.mean(POSITION.distance(a, b)))


def _stack(letters: Letters) -> tuple[NDArray[np.float64], list[int]]:
    """All trajectories of all letters stacked (rows), and the split points."""
    arrs = [np.asarray(a, float) for v in letters.values() for a in v]
    return np.vstack(arrs), np.cumsum([a.shape[0] for a in arrs])[:-1].tolist()


def _unstack(stacked: NDArray[np.float64], cuts: list[int], like: Letters) -> Letters:
    parts = iter(np.split(stacked, cuts))
    return {k: [next(parts) for _ in v] for k, v in like.items()}


#: One DMP encoding of a route: (DMP parameters, DTW warps per letter or None).
Encoding = tuple[dict[str, Any] | None, Letters | None]


def score_routes(
    name: str,
    robot: Arm,
    joints: Letters,
    targets: Letters,
    *,
    dt: float,
    encodings: dict[Any, Encoding],
    up: dict[str, NDArray[np.float64]] | None = None,
    info: dict[str, Any] | None = None,
) -> dict[Any, RouteResult]:
    """:func:`score_joint_trajectories` under several DMP encodings at once.

    The mapping error (FK along the clipped joint trajectories) does not depend on the
    encoding and is computed once, for all letters in one FK call; each encoding
    (``key -> (dmp_kwargs, warps)``) then fits one DMP per letter and reproduces the
    first demonstration. Returns ``key -> RouteResult`` (they share the mapping part).
    """
    from lpalfd.data.placement import letter_extent

    stacked, cuts = _stack(joints)
    q_all = robot.clip(stacked)
    jout = _unstack(q_all, cuts, joints)
    paths = _unstack(robot.fk(q_all), cuts, joints)
    mapping_error, sizes = {}, {}
    for k, fk_paths in paths.items():
        tgt = targets[k]
        mapping_error[k] = float(
            np.mean([_mean_dist(p, t) for p, t in zip(fk_paths, tgt, strict=True)])
        )
        sizes[k] = letter_extent(tgt[0], up=None if up is None else up[k])
    out: dict[Any, RouteResult] = {}
    for key, (dmp_kwargs, warps) in encodings.items():
        reps = {}
        for k, trajs in jout.items():
            dmp = fit_dmp(
                trajs,
                dt,
                time_alignment="none" if warps is None else "dtw",
                warps=None if warps is None else warps[k],
                # the paper's fixed DMP form unless the experiment says otherwise
                dmp_params=defaults.PAPER_DMP_PARAMS | dict(dmp_kwargs or {}),
            )
            first = trajs[0]
            duration = dt * (first.shape[0] - 1)
            # one RK4 step per sample: the DMP is smooth at this rate (1e-6 rad from a 5x
            # finer integration on the letters) and 10x cheaper
            roll = dmp.rollout(
                start=first[0], goal=first[-1], duration=duration, dt=dt, max_substep=dt
            )
            reps[k] = [roll.y[: first.shape[0]]]
        rs, rcuts = _stack(reps)
        repro = {k: v[0] for k, v in _unstack(robot.fk(robot.clip(rs)), rcuts, reps).items()}
        encoding_error = {}
        for k, rep in repro.items():
            tgt0 = targets[k][0]
            n = min(rep.shape[0], tgt0.shape[0])
            encoding_error[k] = _mean_dist(rep[:n], tgt0[:n])
        out[key] = RouteResult(
            name=name,
            mapping_error=mapping_error,
            encoding_error=encoding_error,
            letter_size=sizes,
            targets=targets,
            mapped_paths=paths,
            joints=jout,
            reproduction=repro,
            info=dict(info or {}),
        )
    return out


def score_joint_trajectories(
    name: str,
    robot: Arm,
    joints: Letters,
    targets: Letters,
    *,
    dt: float,
    dmp_kwargs: dict[str, Any] | None = None,
    warps: Letters | None = None,
    up: dict[str, NDArray[np.float64]] | None = None,
    info: dict[str, Any] | None = None,
) -> RouteResult:
    """Score robot joint trajectories against the letters in the robot frame.

    The joint trajectories are clipped to the robot's limits (what its controller would
    do), each letter's trajectories are encoded by one DMP, and the first demonstration
    is reproduced from it (its own start, goal and duration). With ``warps`` (from
    :meth:`TeacherDemos.time_warps`) the demonstrations are re-timed onto the first one
    before the DMP fit; without, they are used as they are (the paper's variant).
    The letter size is its extent along ``up[letter]`` (its height), or its diameter
    when no up direction is known.
    """
    return score_routes(
        name, robot, joints, targets, dt=dt, encodings={0: (dmp_kwargs, warps)}, up=up, info=info
    )[0]


def map_letters(model: _Regressor, sources: Letters, n_joints: int) -> tuple[Letters, Letters]:
    """Map every letter's domain vectors with one ``predict`` call (not one per trajectory).

    PA and LPA predict row by row, so this equals per-trajectory
    :func:`~lpalfd.transfer.chain.map_trajectories` (130 calls on the paper's letters,
    8-14 % of a reproduction). Returns ``(joints, mapped)`` per letter.
    """
    stacked, cuts = _stack(sources)
    (q,), (pred,), _ = map_trajectories(model, [stacked], n_joints)
    return _unstack(q, cuts, sources), _unstack(pred, cuts, sources)


def refine_letters(
    forward: Any, robot: Arm, joints: Letters, targets: Letters
) -> tuple[Letters, dict[str, Any]]:
    """LPA + refinement: each trajectory refined on the forward model learned from babbling.

    Not the paper's method (it stops at LPA): :func:`lpalfd.transfer.refine.refine_trajectory`
    drives ``forward`` (a :class:`~lpalfd.kinematics.learned.BabbledArm` of this robot's
    babbling, no robot model) onto the target path, close to the LPA's postures, within
    the robot's joint limits and the babbled ranges.
    """
    from lpalfd.transfer.refine import refine_trajectory

    out: Letters = {}
    n_acc = n_all = 0
    for k, trajs in joints.items():
        out[k] = []
        for q, y in zip(trajs, targets[k], strict=True):
            res = refine_trajectory(forward, q, y, lower=robot.lower, upper=robot.upper)
            out[k].append(res.q)
            n_acc += int(res.accepted)
            n_all += 1
    return out, {"n_refined": n_acc, "n_trajectories": n_all}


def ik_joints(setup: RobotSetup, teacher: TeacherDemos) -> tuple[Letters, int]:
    """The IK baseline's joint trajectories (all letters in one batch per length).

    Each trace starts from ``f_post`` of the teacher's first posture; returns the joints
    per letter and the number of points the IK did not reach.
    """
    targets = setup.targets(teacher.points)
    keys = [k for k, paths in targets.items() for _ in paths]
    starts = setup.robot.clip(
        np.vstack([setup.mapping.forward(q[:1])[0] for k in targets for q in teacher.joints[k]])
    )
    solved = trace_many(setup.robot, [p for paths in targets.values() for p in paths], starts)
    joints: Letters = {k: [] for k in targets}
    n_unreached = 0
    for k, (q, _, conv) in zip(keys, solved, strict=True):
        n_unreached += int((~conv).sum())
        joints[k].append(q)
    return joints, n_unreached


def evaluate_mapping(
    setup: RobotSetup,
    teacher: TeacherDemos,
    kind: MappingName,
    *,
    lpa_params: dict[str, Any] | None = None,
    source: Letters | None = None,
    dmp_kwargs: dict[str, Any] | None = None,
    time_alignment: TimeAlignment = "dtw",
    random_state: Any = None,
    outside_tol: float = defaults.OUTSIDE_TOLERANCE,
    model: _Regressor | None = None,
) -> tuple[RouteResult, _Regressor, Letters]:
    """Fit PA or LPA on the set-up's correspondences and score the transfer.

    ``source`` overrides the teacher's own domain vectors (used for the cascade
    human -> PR2 -> Meka, where the source is what the PR2 received).

    ``model``, an estimator already fitted on these correspondences, is used as it is
    (e.g. the PR2 -> Meka model shared by the refined and unrefined routes).

    Demonstration points farther than ``outside_tol`` (m) from every babbled sample
    (both in the teacher frame) raise an ``LpalfdWarning`` naming them: LPA extrapolates
    there.

    Returns
    -------
    result : RouteResult
    model : the fitted estimator
    mapped : dict letter -> list of (T, d_robot) mapped domain vectors
    """
    corr = setup.correspondences
    if corr.n_samples == 0:
        raise DataError("no correspondences: the teacher reached none of the babbled samples")
    check_coverage(
        {f"{k} #{i}": p for k, v in teacher.points.items() for i, p in enumerate(v)},
        POSITION.task_part(corr.source),
        tol=outside_tol,
        stacklevel=3,
    )
    if model is None:
        model = make_mapping(kind, random_state=random_state, **(lpa_params or {}))
        model.fit(corr.source, corr.target)
    src = teacher.source_vectors() if source is None else source
    n = setup.robot.n_joints
    joints, mapped = map_letters(model, src, n)
    info = {"n_samples": corr.n_samples, "n_dropped": corr.n_dropped}
    if hasattr(model, "n_components_"):
        info["n_components"] = int(model.n_components_)
    result = score_joint_trajectories(
        kind,
        setup.robot,
        joints,
        setup.targets(teacher.points),
        dt=teacher.dt,
        dmp_kwargs=dmp_kwargs,
        warps=_warps(teacher, time_alignment),
        up=_robot_up(setup, teacher),
        info=info,
    )
    return result, model, mapped


def evaluate_ik_baseline(
    setup: RobotSetup,
    teacher: TeacherDemos,
    *,
    dmp_kwargs: dict[str, Any] | None = None,
    time_alignment: TimeAlignment = "dtw",
) -> RouteResult:
    """The paper's ground truth: the robot's own IK traces the letters in its frame.

    Each trace starts from ``f_post`` of the teacher's first posture, the robot posture
    a user would show the robot; unreachable points are kept (and show up as error).
    """
    targets = setup.targets(teacher.points)
    joints, n_unreached = ik_joints(setup, teacher)
    return score_joint_trajectories(
        "ik",
        setup.robot,
        joints,
        targets,
        dt=teacher.dt,
        dmp_kwargs=dmp_kwargs,
        warps=_warps(teacher, time_alignment),
        up=_robot_up(setup, teacher),
        info={"n_unreached_points": n_unreached},
    )


def _warps(teacher: TeacherDemos, time_alignment: TimeAlignment) -> Letters | None:
    if time_alignment == "none":
        return None
    if time_alignment != "dtw":
        raise ConfigError(f"time_alignment must be 'dtw' or 'none', got {time_alignment!r}")
    return teacher.time_warps()


def _robot_up(setup: RobotSetup, teacher: TeacherDemos) -> dict[str, NDArray[np.float64]] | None:
    """Each letter's up direction in the robot frame (for its height), if known."""
    up = teacher.info.get("up")
    if up is None:
        return None
    lin = setup.alignment.teacher_to_robot_.linear
    return {k: lin @ v for k, v in up.items()}


def robot_teacher(setup: RobotSetup, teacher: TeacherDemos) -> TeacherDemos:
    """A robot that mastered the skills as a teacher ("refined" skills, Section 5.2).

    The robot's own IK traces the letters in its frame, the way the human demonstrations
    were modelled; the robot's model is assumed known for the teacher, as in the paper.
    """
    ik = evaluate_ik_baseline(setup, teacher, dmp_kwargs=None)
    home = setup.home
    return TeacherDemos(
        arm=setup.robot,
        points=ik.targets,
        joints=ik.joints,
        dt=teacher.dt,
        home=home,
        info={"teacher": setup.robot.name, "up": _robot_up(setup, teacher)},
    )


@dataclass
class PipelineConfig:
    """Settings of one run of the chain (defaults follow the paper where it says)."""

    robot: str = "meka"
    mapping: MappingName = "lpa"
    n_samples: int = 5000
    letters: list[str] | None = None
    n_demos: int = 5
    letter_size: float = DEFAULT_LETTER_SIZE
    babble_spread: float = DEFAULT_BABBLE_SPREAD
    alignment_mode: str = "translation"
    #: T_aux form; the paper's affine fit by default (our user default is "similarity")
    aux_transform: str = defaults.PAPER_AUX_TRANSFORM
    posture_variant: str = "default"
    time_alignment: TimeAlignment = "dtw"
    lpa_params: dict[str, Any] = field(default_factory=dict)
    dmp_params: dict[str, Any] = field(default_factory=dict)
    seed: int = 0


@dataclass
class PipelineResult:
    """What :func:`run_pipeline` returns: the config, the route scores, the set-up."""

    config: PipelineConfig
    result: RouteResult
    baseline: RouteResult | None
    setup: RobotSetup = field(repr=False)
    teacher: TeacherDemos = field(repr=False)

    def summary(self) -> dict[str, Any]:
        """Numbers only."""
        out = {"mapping": self.result.summary()}
        if self.baseline is not None:
            out["ik_baseline"] = self.baseline.summary()
        out["correspondences"] = self.setup.correspondences.summary()
        out["alignment"] = self.setup.alignment.summary()
        return out


def keep_within_reach(
    letters3d: Letters, arm: Arm, *, max_fraction: float = 0.92, min_fraction: float = 0.4
) -> Letters:
    """Move each letter radially (toward or away from the shoulder) until the arm reaches it.

    The reach is the sum of the arm's link lengths at its home posture; points are kept
    between ``min_fraction`` and ``max_fraction`` of it from the first joint, away from
    the singular stretched-out arm. A letter (all its demonstrations together) is only
    translated, so its size and shape are unchanged.
    """
    pts = arm.link_positions(np.asarray(arm.home, float)[None, :])[0]
    shoulder = pts[0]
    reach = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    r_max, r_min = max_fraction * reach, min_fraction * reach
    out: Letters = {}
    for name, demos in letters3d.items():
        allp = np.vstack(demos)
        centre = allp.mean(axis=0)
        radial = centre - shoulder
        radial /= np.linalg.norm(radial)
        shift = np.zeros(3)
        for _ in range(50):
            d = np.linalg.norm(allp + shift - shoulder, axis=1)
            if d.max() > r_max:
                shift -= (d.max() - r_max + 1e-3) * radial
            elif d.min() < r_min:
                shift += (r_min - d.min() + 1e-3) * radial
            else:
                break
        else:
            raise DataError(
                f"letter {name!r} does not fit in the reach of the {arm.name!r} arm "
                f"({r_min:.3f}-{r_max:.3f} m from its shoulder): make the letters smaller"
            )
        out[name] = [p + shift for p in demos]
    return out


def place_and_trace(
    letters2d: Letters, human: Arm, *, letter_size: float, seed: int, dt: float = 0.01
) -> TeacherDemos:
    """Place 2-D letters in the human workspace and trace them with the human IK.

    Letters are placed around the hand position of the human's default home posture
    (:func:`lpalfd.data.placement.place_letters`), moved radially into the arm's reach
    where needed (:func:`keep_within_reach`), and the home posture of the experiment is
    the human IK solution at the centre of all demonstrations (the paper's "human home
    posture at the center of the demonstrations").
    """
    from lpalfd.data.placement import place_letters

    default_home = np.asarray(human.home, float)
    centre = human.fk(default_home[None, :])[0]
    placed, placements = place_letters(
        letters2d, centre, letter_size=letter_size, random_state=seed, return_placements=True
    )
    placed = keep_within_reach(placed, human)
    centroid = np.vstack([p for v in placed.values() for p in v]).mean(axis=0)
    res = human.ik(centroid[None, :], default_home[None, :])
    home = res.q[0] if bool(res.converged[0]) else default_home
    demos = teacher_demonstrations(human, placed, home=home, dt=dt)
    demos.info["up"] = {k: np.asarray(p.up, float) for k, p in placements.items()}
    return demos


def run_pipeline(
    letters2d: Letters,
    config: PipelineConfig | None = None,
    *,
    baseline: bool = True,
    teacher: TeacherDemos | None = None,
) -> PipelineResult:
    """Run the whole chain for one robot, one mapping, one sample size and one seed.

    Parameters
    ----------
    letters2d : dict name -> list of (T, 2)
        The handwriting demonstrations (see :mod:`lpalfd.data.letters`).
    config : PipelineConfig
    baseline : bool
        Also run the IK baseline.
    teacher : TeacherDemos, optional
        Already traced human demonstrations (reused across runs).
    """
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.kinematics.registry import load_arm

    cfg = config or PipelineConfig()
    if cfg.letters is not None:
        missing = [k for k in cfg.letters if k not in letters2d]
        if missing:
            raise DataError(f"unknown letters {missing}; available: {sorted(letters2d)}")
        letters2d = {k: letters2d[k] for k in cfg.letters}
    letters2d = {k: v[: cfg.n_demos] for k, v in letters2d.items()}
    human = load_arm("human")
    if teacher is None:
        teacher = place_and_trace(letters2d, human, letter_size=cfg.letter_size, seed=cfg.seed)
    robot = load_arm(cfg.robot)
    mapping = PostureMapping.for_robot(cfg.robot, variant=cfg.posture_variant)  # type: ignore[arg-type]
    setup = robot_setup(
        teacher,
        robot,
        mapping,
        cfg.n_samples,
        spread=cfg.babble_spread,
        alignment_mode=cfg.alignment_mode,  # type: ignore[arg-type]
        aux_transform=cfg.aux_transform,
        random_state=cfg.seed,
    )
    result, _, _ = evaluate_mapping(
        setup,
        teacher,
        cfg.mapping,
        lpa_params=cfg.lpa_params,
        dmp_kwargs=cfg.dmp_params,
        time_alignment=cfg.time_alignment,
        random_state=cfg.seed,
    )
    base = (
        evaluate_ik_baseline(
            setup, teacher, dmp_kwargs=cfg.dmp_params, time_alignment=cfg.time_alignment
        )
        if baseline
        else None
    )
    return PipelineResult(cfg, result, base, setup, teacher)
