"""The steps of the transfer chain (Fig. 4), shared by every robot and every caller.

Both the user's workflow (:mod:`lpalfd.transfer.model`, :mod:`lpalfd.transfer.skill`,
the ``lpalfd`` commands) and the paper's experiments (:mod:`lpalfd.experiments`) are
made of these functions, so a change to the method lands once:

1. :func:`trace` — a teacher's trajectory IK (task-space demonstrations -> teacher
   joints), warm-started point by point;
2. :func:`align_and_correspond` — workspace alignment ``T_R^H`` and the
   correspondences from the robot's babbling (Section 4.2);
3. :func:`make_mapping` — the PA or LPA estimator (Section 4.3);
4. :func:`map_trajectories` — teacher trajectories -> robot joint trajectories;
5. :func:`fit_dmp` — one DMP on a skill's robot trajectories, re-timed onto the first
   by DTW (our default) or as they are (the paper's variant) (Section 4.4);
6. :func:`check_coverage` — the one "outside the babbled region" policy.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.correspondence.coverage import PLAN_ADVICE, distance_to_babbling, outside_limit
from lpalfd.correspondence.generate import Correspondences, generate_correspondences
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.workspace import WorkspaceAlignment
from lpalfd.exceptions import ConfigError, LpalfdWarning
from lpalfd.kinematics.arm import warm_started_ik, warm_started_ik_many
from lpalfd.kinematics.base import KinematicModel
from lpalfd.transfer import defaults

__all__ = [
    "MappingName",
    "TimeAlignment",
    "TraceResult",
    "align_and_correspond",
    "check_coverage",
    "coverage",
    "fit_dmp",
    "hold_unmapped",
    "make_mapping",
    "map_trajectories",
    "time_warps",
    "trace",
    "trace_many",
]

MappingName = Literal["pa", "lpa"]
TimeAlignment = Literal["dtw", "none"]
_MAPPINGS = ("pa", "lpa")
_TIME_ALIGNMENTS = ("dtw", "none")

FloatArray = NDArray[np.float64]


class Regressor(Protocol):
    """What the chain needs of a mapping (PA, LPA or any scikit-learn regressor)."""

    def fit(self, X: FloatArray, y: FloatArray) -> Any: ...
    def predict(self, X: FloatArray) -> FloatArray: ...


# ---------------------------------------------------------------------- 1. teacher IK
@dataclass(frozen=True)
class TraceResult:
    """Joint trajectories of :func:`trace`: ``q`` (K, T, n), ``residual`` and ``converged`` (K, T)."""

    q: FloatArray
    residual: FloatArray
    converged: NDArray[np.bool_]


def trace(
    arm: KinematicModel,
    paths: ArrayLike,
    q_start: ArrayLike,
    *,
    tol: float = defaults.TRACE_IK_TOL,
    max_iter: int = 300,
) -> TraceResult:
    """Trace ``K`` task-space paths of ``T`` points at once with the arm's IK.

    Point ``t`` of every path is solved from the solution of point ``t - 1`` (continuous
    joint paths); the first point starts from ``q_start`` (``(n,)`` or ``(K, n)``).
    """
    p = as_float_array(paths, "paths", ndim=3)
    if p.shape[2] != arm.task_space.dim:
        raise ConfigError(
            f"paths must have shape (K, T, {arm.task_space.dim}) "
            f"({arm.task_space.name}: {', '.join(arm.task_space.columns)}), got {p.shape}"
        )
    q0 = as_float_array(q_start, "q_start")
    q, res, conv, _ = warm_started_ik(arm, p, q0, tol=tol, max_iter=max_iter)
    return TraceResult(q, res, conv)


def trace_many(
    arm: KinematicModel,
    paths: Sequence[ArrayLike],
    q_start: ArrayLike,
    *,
    tol: float = defaults.TRACE_IK_TOL,
    max_iter: int = 300,
) -> list[tuple[FloatArray, FloatArray, NDArray[np.bool_]]]:
    """:func:`trace` for many paths of any lengths at once (one batch per length: the
    trajectory IK's cost is per point in Python, so this is ~20x cheaper than one call
    per path). Returns ``(q, residual, converged)`` per path, in order."""
    return warm_started_ik_many(arm, paths, q_start, tol=tol, max_iter=max_iter)


# -------------------------------------------------------- 2. alignment, correspondences
def align_and_correspond(
    teacher: KinematicModel,
    robot_q: ArrayLike,
    robot_x: ArrayLike,
    mapping: PostureMapping,
    demo_points: ArrayLike,
    *,
    alignment_mode: str = defaults.ALIGNMENT_MODE,
    aux_transform: str = defaults.AUX_TRANSFORM,
    aux_scale: str = defaults.AUX_SCALE,
    ik_tol: float = defaults.CORRESPONDENCE_IK_TOL,
    size: str | float = "arms",
    centre: ArrayLike | None = None,
    outside_tol: float = defaults.OUTSIDE_TOLERANCE,
    reach: Any = None,
    rotation: Any = None,
    recording: bool = False,
    correspond: bool = True,
    reach_miss: Any = None,
) -> tuple[WorkspaceAlignment, Correspondences]:
    """Workspace alignment ``T_R^H`` and the teacher <-> robot correspondences.

    Parameters
    ----------
    teacher : KinematicModel
    robot_q, robot_x : array_like (N, n_r), (N, 3)
        The robot's babbling (joints, measured end-effector positions, robot frame).
    mapping : PostureMapping
        Teacher -> robot posture mapping ``f_post``.
    demo_points : array_like (M, 3)
        All demonstration points (teacher frame): they drive the rough alignment.
    alignment_mode, aux_transform, aux_scale
        The rough alignment's mode and the form of ``T_aux`` (see
        :class:`~lpalfd.correspondence.workspace.WorkspaceAlignment`; the paper's is
        ``aux_transform="affine"``).
    size, centre, outside_tol
        The skill's size and place (:meth:`WorkspaceAlignment.place`; the default
        ``"arms"`` is the paper's ``T_R^H``; the users' default is
        :data:`lpalfd.transfer.defaults.SKILL_SIZE`), judged with the coverage
        tolerance ``outside_tol``. They are set before the correspondences are made,
        which then surround the placed demonstrations.
    reach : callable, optional
        ``reach(points_robot) -> bool array``: which robot-frame points the babbling
        shows the robot can reach (``BabbledArm.reachable``); ``"fit"`` keeps the skill
        within reach too (none: the paper's placement, by the babbled region only).
    reach_miss : callable, optional
        ``reach_miss(points_robot) -> (bool array, miss)`` (``BabbledArm.reach_miss``):
        ``"fit"`` also moves the skill where shrinking alone leaves part of it beyond
        reach (:meth:`WorkspaceAlignment.place`), kept only where the teacher IK still
        reaches :data:`~lpalfd.correspondence.sizing.TEACHER_KEEP` of the babbled samples
        it reaches unmoved (a position task: the correspondences are made here).
    rotation : 3 angles (degrees), optional
        Turns the skill about its centre in the robot frame (with ``centre``: its frame).
    recording : bool
        The babbling is a continuous recording: the workspace alignment is fitted on
        rows spread over the region it covers (:func:`~lpalfd.kinematics.learned.
        even_rows`). The skill's size is still chosen in the unit of one time step (not
        :meth:`WorkspaceAlignment.place`'s ``recording``): in the recording's unit the
        Franka bag's demonstration, 55 % inside at full size, was shrunk 2x, which left
        the teacher 211 of 1,455 correspondences and a held-out error of 87 mm (1.27 mm
        at full size).
    correspond : bool
        False: the alignment only (the correspondences are None): a pose task pairs pose
        samples (:func:`lpalfd.correspondence.pose.generate_pose_correspondences`).
    """
    from lpalfd.correspondence.sizing import TEACHER_KEEP

    alignment = WorkspaceAlignment(
        teacher, mapping, mode=alignment_mode, transform=aux_transform, scale=aux_scale
    )  # type: ignore[arg-type]
    if recording:
        from lpalfd.kinematics.learned import even_rows

        rows = even_rows(robot_q)
        alignment.fit(np.asarray(robot_q)[rows], np.asarray(robot_x)[rows], demo_points)
    else:
        alignment.fit(robot_q, robot_x, demo_points)
    # a move only where the correspondences are made here (a pose task pairs its own)
    moves = reach_miss is not None and correspond
    plain = copy.deepcopy(alignment) if moves else None
    placing = {"size": size, "centre": centre, "tol": outside_tol, "reach": reach,
               "rotation": rotation}  # fmt: skip
    alignment.place(robot_x, demo_points, reach_miss=reach_miss if moves else None, **placing)
    if not correspond:  # the caller pairs other samples (poses: correspondence.pose)
        return alignment, None
    corr = generate_correspondences(teacher, robot_q, robot_x, mapping, alignment, tol=ik_tol)
    if plain is not None and alignment.size_.moved is not None:
        # The move is kept only where the teacher still reaches most of what it reaches
        # unmoved: the correspondences are the babbled samples the teacher IK reaches, and
        # moving the skill on the robot moves the babbled cloud in the teacher frame (the
        # Franka bag's recording, its demonstration outside the recorded region: shrunk
        # 2x and moved 6 cm, 66 of the 1,455 correspondences unmoved; its held-out error
        # 1.27 -> 20-123 mm).
        plain.place(robot_x, demo_points, **placing)
        corr_plain = generate_correspondences(teacher, robot_q, robot_x, mapping, plain, tol=ik_tol)
        if corr.n_samples < TEACHER_KEEP * corr_plain.n_samples:
            return plain, corr_plain
    return alignment, corr


# ----------------------------------------------------------------------- 3. mapping
def make_mapping(kind: str = "lpa", random_state: Any = None, **params: Any) -> Regressor:
    """A fresh PA or LPA estimator; ``params`` override :data:`defaults.LPA_PARAMS`."""
    if kind == "pa":
        from lpalfd.alignment.procrustes import ProcrustesAnalysis

        return ProcrustesAnalysis()
    if kind == "lpa":
        from lpalfd.alignment.lpa import LocalProcrustesAnalysis

        kw = defaults.LPA_PARAMS | {"random_state": random_state} | params
        return LocalProcrustesAnalysis(**kw)
    raise ConfigError(f"mapping must be one of {_MAPPINGS}, got {kind!r}")


# ----------------------------------------------------------------------- 4. transfer
def map_trajectories(
    model: Regressor,
    sources: Sequence[FloatArray],
    n_joints: int,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
) -> tuple[list[FloatArray], list[FloatArray], list[int]]:
    """Map teacher trajectories (``[joints, end-effector]`` rows) to robot joints.

    Returns
    -------
    joints : list of (T, n_joints)
        The robot joint trajectories, clipped to ``[lower, upper]`` when given (what the
        robot's controller would do with postures outside its babbled ranges).
    predicted : list of (T, d_robot)
        The mapping's raw output (joints and its end-effector columns).
    n_clipped : list of int
        Samples of each trajectory that were clipped.
    """
    joints, predicted, clipped = [], [], []
    for src in sources:
        pred = model.predict(np.asarray(src, float))
        q = pred[:, :n_joints]
        if lower is not None or upper is not None:
            lo = -np.inf if lower is None else np.asarray(lower, float)
            hi = np.inf if upper is None else np.asarray(upper, float)
            qc = np.clip(q, lo, hi)
            clipped.append(int(np.sum(np.any(qc != q, axis=1))))
            q = qc
        else:
            clipped.append(0)
        joints.append(q)
        predicted.append(pred)
    return joints, predicted, clipped


def hold_unmapped(
    q_robot: FloatArray,
    q_teacher: FloatArray,
    mapping: PostureMapping,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
) -> FloatArray:
    """``q_robot`` with the joints ``mapping`` holds (:attr:`PostureMapping.held`) at
    ``f_post``'s value for ``q_teacher`` (clipped into ``[lower, upper]``).

    Deviation from the paper (README "Where we deviate"): the paper's LPA gives every
    robot joint. A robot joint no teacher joint moves (every joint of a 7-joint arm
    babbled, the 4-joint human arm teaching) varies in the babbling independently of the
    teacher's postures, so the LPA's output for it is the noise of its clusters' local
    fits: on a UR5 with all 6 joints babbled it jumped by up to 3.7 rad between two
    samples of a tennis serve (wrist 2; wrist 3, which does not move the tool point, by
    1.2 rad), which the DMP cannot encode. Held at ``f_post``'s value, the posture a
    human-like robot keeps them in, the refinement moves them where reaching needs it.
    A mapping without held joints (every 4-joint arm) returns ``q_robot`` unchanged.
    """
    held = mapping.held
    if not held.any() or mapping.n_target != q_robot.shape[1]:
        return q_robot
    out = q_robot.copy()
    hold = mapping.forward(q_teacher)[:, held]
    lo = -np.inf if lower is None else np.asarray(lower, float)[held]
    hi = np.inf if upper is None else np.asarray(upper, float)[held]
    out[:, held] = np.clip(hold, lo, hi)
    return out


# --------------------------------------------------------------------------- 5. DMP
def time_warps(points: Sequence[FloatArray]) -> list[NDArray[np.int64]]:
    """DTW warps of demonstrations ``1..K-1`` onto demonstration 0 (task space)."""
    from lpalfd.skills.temporal import warp_indices

    return [warp_indices(points[0], p) for p in points[1:]]


def fit_dmp(
    trajectories: Sequence[FloatArray],
    dt: float | Sequence[float],
    *,
    time_alignment: str = defaults.TIME_ALIGNMENT,
    warps: Sequence[NDArray[np.int64]] | None = None,
    teacher_points: Sequence[FloatArray] | None = None,
    dmp_params: Mapping[str, Any] | None = None,
) -> Any:
    """Fit one DMP on the robot joint trajectories of one skill.

    With ``time_alignment="dtw"`` (our default; a deviation from the paper, see README
    "Where we deviate" 8) demonstrations ``1..K-1`` are re-timed onto the first one
    before the fit, with ``warps`` or warps computed from ``teacher_points`` (the
    teacher's task-space demonstrations); ``"none"`` fits them as they are (the
    paper's variant).
    """
    from lpalfd.skills.dmp import DMP
    from lpalfd.skills.temporal import align_to_first

    if time_alignment not in _TIME_ALIGNMENTS:
        raise ConfigError(
            f"time_alignment must be one of {_TIME_ALIGNMENTS}, got {time_alignment!r}"
        )
    trajs = list(trajectories)
    fit_on = trajs
    if time_alignment == "dtw" and len(trajs) > 1:
        if warps is None:
            if teacher_points is None:
                raise ConfigError("DTW re-timing needs the warps or the teacher's points")
            warps = time_warps(teacher_points)
        fit_on = align_to_first(trajs, list(warps))
        if not np.isscalar(dt):  # re-timed onto the first: its period for all
            dt = float(np.asarray(dt, float).ravel()[0])
    kw = defaults.DMP_PARAMS | dict(dmp_params or {})
    if kw.get("n_basis") == "auto":
        # a long or fast clip that one DMP cannot reproduce: several joined at velocity
        # minima (README "Where we deviate": lpalfd.skills.segmented)
        from lpalfd.skills.segmented import fit_long

        return fit_long(fit_on, dt, **kw)
    return DMP(**kw).fit(fit_on, dt)


# ---------------------------------------------------------------------- 6. coverage
def check_coverage(
    demos: Mapping[str, FloatArray],
    babbled: ArrayLike,
    *,
    tol: float = defaults.OUTSIDE_TOLERANCE,
    warn: bool = True,
    stacklevel: int = 2,
    recording: bool = False,
) -> dict[str, float]:
    """How far each demonstration leaves the babbled region, in the teacher frame
    (:func:`coverage`'s largest distances; the same warning).

    Returns
    -------
    dict name -> largest distance (m) to the nearest babbled sample
    """
    report = coverage(
        demos, babbled, tol=tol, warn=warn, stacklevel=stacklevel + 1, recording=recording
    )
    return {name: far for name, (far, _) in report.items()}


def coverage(
    demos: Mapping[str, FloatArray],
    babbled: ArrayLike,
    *,
    tol: float = defaults.OUTSIDE_TOLERANCE,
    warn: bool = True,
    stacklevel: int = 2,
    recording: bool = False,
) -> dict[str, tuple[float, float]]:
    """How far each demonstration leaves the babbled region, and how much of it is inside.

    The one policy of lpalfd: a point is outside when its nearest babbled sample
    (``babbled``: the babbled end-effector positions located in the teacher frame) is
    farther than ``tol`` (m) and than three times the babbling's typical spacing (in a
    sparse cloud a point can be centimetres from its nearest sample without being
    outside it; for a ``recording``, a continuous motion, the spacing of as many samples
    over the volume it covers: :func:`~lpalfd.correspondence.coverage.babbling_spacing`).
    LPA extrapolates outside; an :class:`LpalfdWarning` names the demonstration, the
    samples and the distance.

    Returns
    -------
    dict name -> (largest distance (m) to the nearest babbled sample, share of the
    demonstration's samples inside the babbled region)
    """
    b = np.asarray(babbled, float)
    limit = outside_limit(b, tol, recording=recording)
    out: dict[str, tuple[float, float]] = {}
    lines = []
    for name, pts in demos.items():
        d = distance_to_babbling(pts, b)
        far = np.flatnonzero(d > limit)
        out[name] = (float(d.max()), 1.0 - far.size / d.size)
        if far.size:
            lines.append(
                f"{name!r}: {far.size} of {d.size} samples ({far[0]}-{far[-1]}) up to "
                f"{d.max() * 1000:.0f} mm from the nearest babbled sample (limit "
                f"{limit * 1000:.0f} mm)"
            )
    if warn and lines:
        shown = "; ".join(lines[:5]) + (
            f"; ... and {len(lines) - 5} more" if len(lines) > 5 else ""
        )
        warnings.warn(
            f"demonstrations lie outside the babbled region (the mapping extrapolates there; "
            f"babble around them ({PLAN_ADVICE}) or move them): {shown}",
            LpalfdWarning,
            stacklevel=stacklevel,
        )
    return out
