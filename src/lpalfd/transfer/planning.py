"""Babbling planned from the demonstrations: the postures the skill will need.

Babbling in a box around a home posture (``lpalfd simulate-babbling``, the paper's
"random postures around a home posture") covers a real clip badly: on six real
motion-capture clips 10-95 % of the demonstration lay outside what 5,000 samples in a
+-0.6 rad box reached (issue 23), so the skill was shrunk to fit (``size="fit"``) or
extrapolated. A user with a real robot cannot guess where to babble instead; this module
tells them, from the model fitted on the first round and the demonstrations:

1. the demonstrations are placed at the size the user wants (default the arms'
   relative size, ``T_aux``'s: the full size a first round may have shrunk);
2. each target sample gets a robot posture: the LPA's (the posture-similar first guess),
   then IK on the forward model learned from the babbling, within the robot's joint
   limits (not the babbled ranges: outside them the learned model extrapolates its local
   fits, a guess good to a few centimetres, which is what a plan needs);
3. the plan is those postures, taken evenly along the paths' length (a slow part of a
   clip does not get more postures than a fast one), each moved by Gaussian noise: a
   neighbourhood wide enough that the true postures are inside it even where the guess
   was extrapolated (the spread grows with the guess's distance from the babbling).

The next fit, on every round together (``lpalfd fit --robot-data first.csv plan.csv``),
then has correspondences and a forward model around the whole clip. Not in the paper,
whose babbling is random around a home posture; README "Where we deviate" 18.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lpalfd._checks import as_float_array, check_random_state
from lpalfd.correspondence.sizing import check_size, inside_fraction, resize_alignment
from lpalfd.exceptions import ConfigError, DataError
from lpalfd.io.tables import Demo
from lpalfd.kinematics.solver import LMOptions, solve_lm
from lpalfd.transfer.chain import hold_unmapped, map_trajectories
from lpalfd.transfer.model import TransferModel, demo_points, teacher_trajectory

__all__ = ["DEFAULT_PLAN_SAMPLES", "DEFAULT_SPREAD", "BabblingPlan", "plan_babbling"]

FloatArray = NDArray[np.float64]

#: Postures of a planned round (the issue's "one planned round of at most 5,000").
DEFAULT_PLAN_SAMPLES = 5000
#: Standard deviation (rad) of the neighbourhood around each planned posture where the
#: guess is inside the babbling. Measured on the real clips (bench_real_clips --plan): a
#: tube this wide around a clip's postures holds the refined postures and enough of
#: their neighbours for the learned forward model's local fits.
DEFAULT_SPREAD = 0.1
#: Where the guess is extrapolated, the spread grows by this fraction of its distance
#: (rad) to the nearest babbled posture, up to MAX_SPREAD: the farther the guess, the
#: larger its likely error.
EXTRAPOLATION_GAIN = 0.5
MAX_SPREAD = 0.3
#: Weight (m/rad) that keeps the robot joints the posture mapping holds (no teacher joint:
#: the wrist of a 7-joint arm taught by the 4-joint human arm) at their seed in the plan's
#: IK (``f_post``'s value, :func:`~lpalfd.transfer.chain.hold_unmapped`): moving one of
#: them a radian costs as much as missing the target by 1 cm.
#: Without it the IK on the extrapolated model turned them freely (the redundant
#: directions the teacher does not resolve): on the xArm7 with all 7 joints babbled, a
#: dance's planned postures were up to 10.5 rad (median 0.88) from the babbling and the
#: next fit's rollout left the path by 63 mm (bench_real_clips --joints all).
HELD_WEIGHT = 0.01


@dataclass
class BabblingPlan:
    """Postures for the robot to babble next, and where they come from.

    Attributes
    ----------
    joints : list of str
        The model's (babbled) joints, the columns of :attr:`q`.
    q : ndarray (n, n_joints)
        The planned postures (radians), within :attr:`lower` / :attr:`upper`.
    lower, upper : ndarray (n_joints,)
        The joint limits the plan respects.
    limits_source : str
        ``"robot"`` (the robot's joint limits) or ``"babbled"`` (no limits known: the
        babbled ranges, which a plan cannot widen).
    factor : float
        The planned size relative to the arms' relative size (1: ``T_aux``'s).
    inside_before : dict
        Per demonstration, the share of its samples at the planned size that lie inside
        the babbled region of the first round.
    guess_distance_rad : ndarray (n_seeds,)
        Distance (rad) of each guessed posture to the nearest babbled posture.
    target : dict
        Per demonstration, the target path (robot frame, m) at the planned size.
    """

    joints: list[str]
    q: FloatArray
    lower: FloatArray
    upper: FloatArray
    limits_source: str
    factor: float
    inside_before: dict[str, float]
    guess_distance_rad: FloatArray
    target: dict[str, FloatArray] = field(default_factory=dict)

    def summary(self) -> str:
        """What the plan covers, for ``lpalfd plan-babbling``."""
        inside = ", ".join(f"{k!r} {v:.0%}" for k, v in self.inside_before.items())
        d = self.guess_distance_rad
        line = (
            f"{self.q.shape[0]} postures planned around the demonstrations at "
            f"{self.factor:.2f} x the arms' relative size (inside the babbled region now: "
            f"{inside}); guessed postures up to {d.max():.2f} rad from the babbling "
            f"(median {np.median(d):.2f})"
        )
        if self.limits_source == "babbled":
            line += (
                "; WITHIN THE BABBLED RANGES ONLY: give [robot] position_limits in "
                "robot.toml (and refit) so that the plan can go beyond them"
            )
        return line


def _limits(
    model: TransferModel, lower: ArrayLike | None, upper: ArrayLike | None
) -> tuple[FloatArray, FloatArray, str]:
    n = model.n_joints
    if lower is not None and upper is not None:
        lo = as_float_array(lower, "lower", ndim=1, n_cols=n)
        hi = as_float_array(upper, "upper", ndim=1, n_cols=n)
        source = "robot"
    elif (known := position_limits(model.limits, model.joints)) is not None:
        (lo, hi), source = known, "robot"
    else:
        lo, hi, source = model.lower.copy(), model.upper.copy(), "babbled"
    if np.any(~np.isfinite(lo) | ~np.isfinite(hi) | (hi <= lo)):
        raise ConfigError(f"joint limits must be finite with lower < upper, got {lo}, {hi}")
    return lo, hi, source


def _factor(model: TransferModel, size: str | float) -> tuple[float, float]:
    """The planned size relative to the model's current one (1: keep it), and relative
    to the arms' relative size."""
    size = check_size(size, "size")
    info = (model.summary.get("alignment") or {}).get("size") or {}
    current = float(info.get("factor", 1.0))
    arms_scale = float(info.get("scale_before", model.alignment.scale()))
    if size == "fit":
        raise ConfigError(
            "size 'fit' is what the next fit chooses; plan at 'arms' (the full size, "
            "default), 'human' or a scale"
        )
    wanted = 1.0 if size == "arms" else (1.0 / arms_scale if size == "human" else size / arms_scale)
    return wanted / current, wanted


def _even_along(paths: Sequence[FloatArray], n: int) -> list[tuple[int, int]]:
    """``n`` (path, sample) pairs spread evenly along the paths' total length."""
    weights = []
    for p in paths:
        step = np.linalg.norm(np.diff(p, axis=0), axis=1)
        # each sample owns half of the steps on its sides (a still clip: all alike)
        w = np.concatenate([[0.0], step]) / 2 + np.concatenate([step, [0.0]]) / 2
        weights.append(w + 1e-6 * (w.mean() if w.mean() > 0 else 1.0))
    cum = np.cumsum(np.concatenate(weights))
    where = np.searchsorted(cum, (np.arange(n) + 0.5) / n * cum[-1])
    offsets = np.cumsum([0] + [p.shape[0] for p in paths])
    out = []
    for i in np.minimum(where, offsets[-1] - 1):
        k = int(np.searchsorted(offsets, i, side="right") - 1)
        out.append((k, int(i - offsets[k])))
    return out


def _held_at_seed(
    fk_jac: Any, targets: FloatArray, seeds: FloatArray, held: NDArray[np.bool_], weight: float
) -> tuple[Any, FloatArray]:
    """The IK problem with a posture task on the ``held`` joints: residual rows
    ``weight * q[held]`` with targets ``weight * seeds[:, held]`` (a damped least-squares
    posture term, the refinement's ``posture_weight`` on these joints only)."""
    cols = np.flatnonzero(held)
    eye = np.zeros((cols.size, held.size))
    eye[np.arange(cols.size), cols] = weight

    def aug(q: FloatArray) -> tuple[FloatArray, FloatArray]:
        x, jac = fk_jac(q)
        xa = np.concatenate([x, weight * q[:, cols]], axis=1)
        ja = np.concatenate([jac, np.broadcast_to(eye, (q.shape[0], *eye.shape))], axis=1)
        return xa, ja

    return aug, np.concatenate([targets, weight * seeds[:, cols]], axis=1)


def plan_babbling(
    model: TransferModel,
    demos: Sequence[Demo],
    n: int = DEFAULT_PLAN_SAMPLES,
    *,
    size: str | float = "arms",
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    spread: float = DEFAULT_SPREAD,
    random_state: Any = 0,
) -> BabblingPlan:
    """Plan ``n`` babbling postures around what ``demos`` will need (module docstring).

    Parameters
    ----------
    model : TransferModel
        Fitted on the babbling so far.
    demos : sequence of Demo
        The demonstrations the skill is for.
    n : int
        Number of postures.
    size : {"arms", "human"} or float
        The skill's size to plan for (:mod:`lpalfd.correspondence.sizing`); default the
        arms' relative size, which a first round's ``"fit"`` may have shrunk.
    lower, upper : array_like (n_joints,), optional
        The robot's joint limits (radians); default the model's (``[robot]
        position_limits``), else the babbled ranges.
    spread : float
        Standard deviation (rad) of the neighbourhood where the guess is not
        extrapolated.
    random_state : int, Generator or None

    Returns
    -------
    BabblingPlan
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ConfigError(f"n (the number of planned postures) must be an integer >= 1, got {n!r}")
    if not (isinstance(spread, int | float) and np.isfinite(spread) and spread > 0):
        raise ConfigError(f"spread (rad) must be a finite number > 0, got {spread!r}")
    if not demos:
        raise DataError("no demonstrations given: the plan covers what they need")
    forward = model.forward_model()
    if forward is None:
        raise DataError("the model has no babbled joints (an lpalfd 0.1 model): refit it")
    lo, hi, source = _limits(model, lower, upper)
    teacher = model.teacher.load()
    pts = [demo_points(d, teacher) for d in demos]
    relative, factor = _factor(model, size)
    t_plan = resize_alignment(model.alignment, np.vstack(pts), relative)
    targets = [t_plan(p) for p in pts]
    # the babbled region of the first round, in the robot frame at this size: the share
    # of each demonstration inside it (the coverage policy of lpalfd.transfer.chain)
    tol = model.settings.outside_tolerance * t_plan.scale()
    inside = {
        d.name: inside_fraction(t[:, :3], model.workspace, tol, recording=forward.recording)[0]
        for d, t in zip(demos, targets, strict=True)
    }
    pose = model.task == "pose"
    fk_jac = forward.fk_jac
    sources = []
    if pose:  # the hand's pose: the teacher's pose IK, pose targets, the pose model
        from lpalfd.transfer.pose import SPACE, demo_target, teacher_pose_trajectory
        from lpalfd.transfer.refine import DEFAULT_ORIENTATION_WEIGHT, WeightedPoseModel

        assert model.tool_offset is not None
        targets = [
            demo_target(t_plan, model.tool_offset, p, d.orientations)
            for d, p in zip(demos, pts, strict=True)
        ]
        pose_fwd = model.pose_model()
        assert pose_fwd is not None
        weights = SPACE.residual_weights(DEFAULT_ORIENTATION_WEIGHT)
        fk_jac = WeightedPoseModel(pose_fwd, weights).fk_jac

    for d in demos:
        if pose:
            q_h = teacher_pose_trajectory(d, teacher, model.teacher_home)
            sources.append(SPACE.join(q_h, SPACE.from_frames(*teacher.fk_pose(q_h))))
        else:
            q_h = teacher_trajectory(d, teacher, model.teacher_home)
            sources.append(np.hstack([q_h, teacher.fk(q_h)]))
    q_lpa, _, _ = map_trajectories(model.lpa, sources, model.n_joints, lower=lo, upper=hi)
    if not pose:  # the joints f_post holds at its value, as the transfer does
        q_lpa = [
            hold_unmapped(qk, src[:, : teacher.n_joints], model.mapping, lower=lo, upper=hi)
            for qk, src in zip(q_lpa, sources, strict=True)
        ]
    picks = _even_along([t[:, :3] for t in targets], min(int(n), sum(t.shape[0] for t in targets)))
    seeds_q = np.array([q_lpa[k][i] for k, i in picks])
    seeds_x = np.array([targets[k][i] for k, i in picks])
    # IK on the learned model from each sample's LPA posture, within the ROBOT's limits:
    # outside the babbled ranges the local fits extrapolate (a guess), so few, short
    # steps, and each sample on its own. Not warm-started along the path: where the
    # model extrapolates, errors accumulate sample to sample (median guess 1.9-3.6 rad
    # from the babbling on a dance and a tennis serve, against 0.1-0.6 from the LPA)
    opt = LMOptions(tol=1e-3, max_iter=30, damping=1e-3, max_step=0.1)
    if pose:
        seeds_x = seeds_x * weights
    held = model.mapping.held
    if held.any() and model.mapping.n_target == model.n_joints:
        fk_jac, seeds_x = _held_at_seed(fk_jac, seeds_x, seeds_q, held, HELD_WEIGHT)
    guess = solve_lm(fk_jac, seeds_x, np.clip(seeds_q, lo, hi), lo, hi, opt).q
    tree = cKDTree(forward.q_)
    dist = tree.query(guess)[0]
    sigma = np.clip(spread + EXTRAPOLATION_GAIN * dist, spread, max(MAX_SPREAD, spread))
    rng = check_random_state(random_state)
    reps = rng.integers(0, guess.shape[0], size=int(n)) if n > guess.shape[0] else None
    base = guess if reps is None else guess[reps]
    sig = sigma if reps is None else sigma[reps]
    q = base + rng.normal(size=base.shape) * sig[:, None]
    # reflected at the limits (clipping would pile postures on them), then clipped
    span = hi - lo
    q = lo + np.abs(np.mod(q - lo + span, 2 * span) - span)
    q = np.clip(q, lo, hi)
    return BabblingPlan(
        joints=list(model.joints),
        q=q,
        lower=lo,
        upper=hi,
        limits_source=source,
        factor=float(factor),
        inside_before=inside,
        guess_distance_rad=dist,
        target=dict(zip([d.name for d in demos], [t[:, :3] for t in targets], strict=True)),
    )


def position_limits(
    limits: Mapping[str, Mapping[str, float]], joints: Sequence[str]
) -> tuple[FloatArray, FloatArray] | None:
    """The ``[robot] position_limits`` kept in a model's ``limits`` (None when absent)."""
    lo, hi = limits.get("position_lower"), limits.get("position_upper")
    if not lo or not hi:
        return None
    return (np.array([lo[j] for j in joints], float), np.array([hi[j] for j in joints], float))
