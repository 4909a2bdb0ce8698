"""Refinement of a transferred joint trajectory on the forward model learned from babbling.

The LPA maps the teacher's postures to human-like robot postures, but its mapping is
learned from correspondences that are themselves an approximation (posture mapping,
workspace alignment, a local linear model per cluster): on public arms the robot
misses the target by 2-45 mm (issue 10). The babbling data know where the robot
really goes; :func:`refine_trajectory` corrects the LPA trajectory ``q_init`` with
the learned forward model ``f`` (:class:`lpalfd.kinematics.learned.BabbledArm`):

.. math::

    \\min_{q}\\ \\sum_t \\|f(q_t) - y_t\\|^2 + \\alpha^2 \\sum_t \\|q_t - q^{LPA}_t\\|^2
    + \\beta^2 \\sum_t \\|(q_{t+1} - q^{LPA}_{t+1}) - (q_t - q^{LPA}_t)\\|^2,
    \\quad \\text{lower} \\le q_t \\le \\text{upper}

``alpha`` (``posture_weight``) keeps the solution at the LPA's (human-like) postures:
moving one radian away costs as much as missing the target by ``alpha`` metres; it
decides the redundant directions (4 joints for a 3-D target). ``beta``
(``smooth_weight``) keeps the *correction* smooth in time (the LPA's own motion is
not damped). Solved by Levenberg-Marquardt on the whole trajectory at once: the normal
equations are banded (bandwidth ``n``), solved by :func:`scipy.linalg.solveh_banded`,
with the joints clipped into the babbled ranges after each step and steps accepted only
when they lower the cost: one row of the package's one Levenberg-Marquardt driver,
:func:`lpalfd.kinematics.solver.minimize_lm`, whose step is that banded solve.

This is not in the paper (which reports the LPA mapping as is); it is on by default in
the chain and can be switched off there (the paper's variant).

A pose target (:class:`~lpalfd.taskspace.pose.PoseSpace`, issue 27): the residual
``f(q_t) - y_t`` holds the position (m) and the orientation features, weighted by
:meth:`~lpalfd.taskspace.pose.PoseSpace.residual_weights` so that one radian of
orientation error costs ``orientation_weight`` metres (``gamma``):
``||p - p_y||^2 + gamma^2 theta^2`` for small angles ``theta``.

Refinement never makes the estimated error worse: if the refined trajectory's
estimated mean or max error is larger than the LPA's, ``q_init`` is returned
(``RefineResult.accepted`` is False). For a pose target the error compared is the
per-sample ``sqrt(e_m^2 + (gamma e_rad)^2)`` of the estimate's position and orientation
errors, the cost's own trade (a refinement that gains 20 mm for 0.01 deg is kept).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solveh_banded

from lpalfd._checks import as_float_array, check_positive
from lpalfd.correspondence.coverage import PLAN_ADVICE
from lpalfd.exceptions import DataError
from lpalfd.kinematics.arm import warm_started_ik
from lpalfd.kinematics.base import IKResult
from lpalfd.kinematics.learned import BabbledArm
from lpalfd.kinematics.solver import LMOptions, minimize_lm, solve_lm
from lpalfd.taskspace.pose import PoseSpace
from lpalfd.transfer.estimate import DEFAULT_MAX_DISTANCE, ErrorEstimate, estimate_error

__all__ = [
    "DEFAULT_ORIENTATION_WEIGHT",
    "DEFAULT_POSTURE_WEIGHT",
    "DEFAULT_REACH_TOL_RAD",
    "DEFAULT_SMOOTH_WEIGHT",
    "RefineResult",
    "continuity_repair",
    "joint_jumps",
    "learned_ik_baseline",
    "refine_trajectory",
    "refine_warnings",
    "reseed_unreached",
]

FloatArray = NDArray[np.float64]

#: Default ``posture_weight`` (m/rad). Chosen by ``bench/bench_refine.py --weights`` (Panda,
#: UR5, xArm7, Jaco2, N = 5,000, 0.12 m letter, pinocchio check): the refined error is flat
#: up to 0.01 and grows beyond (0.03: Jaco2 2.1 mm; 0.1: 0.5-6.9 mm) while the posture
#: distance to ``f_post(teacher)`` hardly changes (within 0.02 rad over 0.001-0.1): the
#: smallest-error region with a margin from the ill-conditioned direction of the Jaco2.
DEFAULT_POSTURE_WEIGHT = 0.003
#: Default ``smooth_weight`` (m/rad): 0.1 makes the refined trajectory as smooth as the
#: LPA's or smoother (mean |second difference| on the xArm7 1.3e-3 vs 2.1e-3 without, LPA
#: 1.9e-3) for 0.01-0.04 mm more error; 0.3 costs 0.05-0.5 mm.
DEFAULT_SMOOTH_WEIGHT = 0.1
#: Where samples are still not reached, the smoothness weight is relaxed by these
#: factors in turn (each stage kept only when no sample's estimate gets worse on average
#: or at the worst): on letters every sample is reached with 0.1 and nothing changes.
SMOOTH_RELAXATION = (0.1, 0.01)
#: Samples whose refined model error exceeds this (m) are reported as not reached.
DEFAULT_REACH_TOL = 1e-3
#: Default ``orientation_weight`` (m/rad) of a pose target: one radian of orientation
#: error costs as much as this many metres of position error, i.e. the tip of a 0.1 m
#: tool. Measured by ``bench/bench_pose_refine.py`` (Panda, xArm7, all 7 joints, a 0.12 m
#: path turning 76-77 deg, starts 0.1-0.2 rad off, exact stand-in model, pinocchio):
#: 0.1 reaches 0.014-0.040 mm / 0.024-0.048 deg mean (max 0.68 mm / 0.48 deg); 0.03
#: leaves 4x the orientation error (0.10-0.20 deg mean), 0.01 leaves 0.7-1.5 deg and
#: unreached samples; 0.3-3 gain orientation (0.006 deg and less) at the same position
#: where the pose is reachable, but where it is not (5 joints active) give up 56-62 mm
#: (0.3) to 230-290 mm (3) of position for it, against 8 mm at 0.1 and 0.8 mm at 0.03.
DEFAULT_ORIENTATION_WEIGHT = 0.1
#: Samples whose refined model orientation error exceeds this (rad) are reported as not
#: reached: 0.01 rad moves the tip of a 0.1 m tool by DEFAULT_REACH_TOL.
DEFAULT_REACH_TOL_RAD = 0.01


class WeightedPoseModel:
    """A pose model seen through weighted features: ``w * f(q)`` and ``w * J`` (the
    least-squares residual in metres, :meth:`PoseSpace.residual_weights`)."""

    def __init__(self, model: BabbledArm, weights: FloatArray) -> None:
        self.model, self.w = model, weights
        self.lower, self.upper, self.n_joints = model.lower, model.upper, model.n_joints

    def fk_jac(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        x, jac = self.model.fk_jac(q)
        return x * self.w, jac * self.w[:, None]

    _fk_jac = fk_jac

    def clip(self, q: ArrayLike) -> FloatArray:
        return self.model.clip(q)

    def lm_options(self, **kw: float) -> LMOptions:
        return self.model.lm_options(**kw)


def _pose_weights(model: BabbledArm, orientation_weight: float) -> FloatArray | None:
    """The residual weights of a pose model, ``None`` for a position one (whose
    arithmetic stays exactly what it was: no multiplication by ones)."""
    if not isinstance(model.task_space, PoseSpace):
        return None
    return model.task_space.residual_weights(orientation_weight)


def _score(est: ErrorEstimate, orientation_weight: float) -> tuple[float, float]:
    """Mean and max of the estimated error the accept rule compares (m): the position
    error, with a pose target's orientation error added in quadrature (in metres by
    ``orientation_weight``)."""
    if not est.has_orientation:
        return est.mean_m, est.max_m
    assert est.per_sample_rad is not None
    e = np.hypot(est.per_sample_m, orientation_weight * est.per_sample_rad)
    return float(e.mean()), float(e.max())


def _not_worse(a: ErrorEstimate, b: ErrorEstimate, orientation_weight: float) -> bool:
    """Whether estimate ``a`` is no worse than ``b`` on average and at the worst."""
    (ma, xa), (mb, xb) = _score(a, orientation_weight), _score(b, orientation_weight)
    return ma <= mb and xa <= xb


def _unreached(est: ErrorEstimate, reach_tol: float, reach_tol_rad: float) -> NDArray[np.bool_]:
    """Samples whose model residual exceeds the reach tolerances."""
    out = est.residual_m > reach_tol
    if est.residual_rad is not None:
        out = out | (est.residual_rad > reach_tol_rad)
    return out


@dataclass(frozen=True)
class RefineResult:
    """Result of :func:`refine_trajectory`.

    Attributes
    ----------
    q : ndarray (T, n)
        Refined joint trajectory (within the babbled ranges); ``q_init`` (clipped) when
        refinement did not lower the estimated error.
    q_init : ndarray (T, n)
        The start trajectory clipped into the babbled ranges.
    before, after : ErrorEstimate
        Estimated error of ``q_init`` and of ``q``.
    accepted : bool
        Whether the refined trajectory was kept.
    unreached : ndarray of int
        Samples whose estimated error after refinement still exceeds ``reach_tol``: the
        target is not reachable within the babbled ranges (or the posture prior holds
        it back), e.g. a target outside the babbled workspace.
    n_iter : int
    cost : ndarray
        Cost after each accepted iteration (the first entry: ``q_init``); for a pose
        target on the weighted features (m^2).
    posture_change_rad : float
        Mean ``|q - q_init|`` over samples and joints.
    time_s : float
    """

    q: FloatArray
    q_init: FloatArray
    before: ErrorEstimate
    after: ErrorEstimate
    accepted: bool
    unreached: NDArray[np.intp]
    n_iter: int
    cost: FloatArray
    posture_change_rad: float
    time_s: float


def _bounds(model: BabbledArm, lower: ArrayLike | None, upper: ArrayLike | None, n: int):
    lo = model.lower if lower is None else as_float_array(lower, "lower", ndim=1, n_cols=n)
    hi = model.upper if upper is None else as_float_array(upper, "upper", ndim=1, n_cols=n)
    if lo.shape != (n,) or hi.shape != (n,):
        raise DataError(f"lower and upper must have {n} entries (one per joint)")
    if np.any(lo > hi):
        j = int(np.argmax(lo > hi))
        raise DataError(f"lower[{j}] = {lo[j]} is above upper[{j}] = {hi[j]}")
    # Never outside the babbled ranges: the model is only known there.
    return np.maximum(lo, model.lower), np.minimum(hi, model.upper)


def _banded_system(jac: FloatArray, alpha2: float, beta2: float, lam: float) -> NDArray[np.float64]:
    """Upper banded form (bandwidth n) of blockdiag(J^T J) + a^2 I + b^2 (L^T L kron I) + lam I."""
    t, _, n = jac.shape
    jtj = np.einsum("tki,tkj->tij", jac, jac)  # (T, n, n)
    ab = np.zeros((n + 1, t * n))
    # row n - d of ab holds the d-th superdiagonal (solveh_banded's upper form)
    for d in range(n):
        vals = np.zeros((t, n))
        vals[:, d:] = np.einsum("tii->ti", jtj[:, np.arange(n - d)[:, None], np.arange(d, n)])
        ab[n - d] = vals.reshape(-1)
    lap = np.full(t, 2.0)
    lap[[0, -1]] = 1.0
    if t == 1:
        lap[:] = 0.0
    ab[n] += alpha2 + lam + beta2 * np.repeat(lap, n)
    # coupling (t, i) - (t + 1, i): superdiagonal n, entries -beta2 (first n entries unused)
    ab[0, n:] = -beta2
    return ab


def _smooth_grad(dq: FloatArray) -> FloatArray:
    """``(L^T L) dq`` for the first-difference operator L along time."""
    g = np.zeros_like(dq)
    diff = np.diff(dq, axis=0)
    g[:-1] -= diff
    g[1:] += diff
    return g


def refine_trajectory(
    model: BabbledArm,
    q_init: ArrayLike,
    target: ArrayLike,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    posture_weight: float = DEFAULT_POSTURE_WEIGHT,
    smooth_weight: float = DEFAULT_SMOOTH_WEIGHT,
    max_iter: int = 30,
    rtol: float = 1e-3,
    max_step: float = 0.2,
    reach_tol: float = DEFAULT_REACH_TOL,
    max_distance: float = DEFAULT_MAX_DISTANCE,
    orientation_weight: float = DEFAULT_ORIENTATION_WEIGHT,
    reach_tol_rad: float = DEFAULT_REACH_TOL_RAD,
) -> RefineResult:
    """Correct a transferred joint trajectory so the learned model reaches the target path.

    Parameters
    ----------
    model : BabbledArm
        Forward model learned from the robot's babbling.
    q_init : array_like (T, n)
        The LPA's joint trajectory (clipped into the joint ranges first).
    target : array_like (T, dim)
        Target path in the robot frame, in the model's task space (``(T, 3)`` points;
        ``(T, 12)`` poses for a :class:`~lpalfd.taskspace.pose.PoseSpace` model).
    lower, upper : array_like (n,), optional
        Joint ranges; default (and always within) the babbled ranges ``model.lower`` /
        ``model.upper``.
    posture_weight : float
        ``alpha`` (m/rad, >= 0): one radian away from the LPA's posture costs as much as
        ``alpha`` metres of task error. Small values reach the target; large values stay
        at the LPA's postures.
    smooth_weight : float
        ``beta`` (m/rad, >= 0): penalty on changes of the correction between samples.
    max_iter : int
        Levenberg-Marquardt iterations at most.
    rtol : float
        Stop when an accepted step lowers the cost by less than this fraction.
    max_step : float
        Largest change of any joint in one step (rad).
    reach_tol : float
        Samples with a refined estimated error above this (m) are listed in
        ``RefineResult.unreached``.
    max_distance : float
        Passed to :func:`estimate_error`.
    orientation_weight : float
        ``gamma`` (m/rad, >= 0), pose targets only: one radian of orientation error costs
        as much as ``gamma`` metres of position error, in the cost and in the accept rule.
    reach_tol_rad : float
        Pose targets: samples with a refined orientation residual above this (rad) are
        listed in ``RefineResult.unreached`` too.

    Returns
    -------
    RefineResult
    """
    t0 = time.perf_counter()
    qa = as_float_array(q_init, "q_init", ndim=2, n_cols=model.n_joints, min_rows=1)
    ya = model.task_space.check(target, "target")
    if qa.shape[0] != ya.shape[0]:
        raise DataError(
            f"q_init has {qa.shape[0]} samples but target has {ya.shape[0]}: one target point "
            "per joint sample"
        )
    for val, nm in (
        (posture_weight, "posture_weight"),
        (smooth_weight, "smooth_weight"),
        (orientation_weight, "orientation_weight"),
    ):
        if not (np.isfinite(val) and val >= 0):
            raise DataError(f"{nm} must be a finite number >= 0 (m/rad), got {val!r}")
    check_positive(max_iter, "max_iter", integer=True)
    check_positive(rtol, "rtol")
    check_positive(max_step, "max_step")
    check_positive(reach_tol, "reach_tol")
    check_positive(reach_tol_rad, "reach_tol_rad")
    w = _pose_weights(model, orientation_weight)
    ow = float(orientation_weight)
    # the solver sees the weighted features (a pose) or the model itself (a position)
    fm, yw = (model, ya) if w is None else (WeightedPoseModel(model, w), ya * w)
    n = qa.shape[1]
    lo, hi = _bounds(model, lower, upper, n)
    q0 = np.clip(qa, lo, hi)
    before = estimate_error(model, qa, ya, max_distance=max_distance)
    alpha2 = float(posture_weight) ** 2
    q, it, costs = _levenberg_marquardt(
        fm, q0, q0, yw, lo, hi, alpha2, float(smooth_weight) ** 2, max_iter, rtol, max_step
    )
    after = estimate_error(model, q, ya, max_distance=max_distance)
    # Samples still not reached: the smoothness of the correction, not the model, held
    # them back where the LPA's error changes quickly along the path (a real clip's LPA
    # switches clusters; a letter's does not). Relax it from there, kept when the
    # estimate says every sample is at least as close (issue 23: a wave on the UR5,
    # 1.2 -> 0.03 mm, the joints no less smooth, since the target path itself is).
    # A pose: a sample not reached in position or in orientation, and the kept stage is
    # no worse in the combined error (_score).
    for relax in SMOOTH_RELAXATION:
        if not np.any(_unreached(after, reach_tol, reach_tol_rad)) or smooth_weight == 0:
            break
        q_r, it_r, costs_r = _levenberg_marquardt(
            fm, q, q0, yw, lo, hi, alpha2, (float(smooth_weight) * relax) ** 2, max_iter,
            rtol, max_step,
        )  # fmt: skip
        relaxed = estimate_error(model, q_r, ya, max_distance=max_distance)
        if not _not_worse(relaxed, after, ow):
            break
        q, after, it, costs = q_r, relaxed, it + it_r, costs + costs_r[1:]
    # Never worse than the LPA alone (by the model's own estimate).
    accepted = _not_worse(after, before, ow)
    if not accepted:
        q, after = q0, estimate_error(model, q0, ya, max_distance=max_distance)
    unreached = np.flatnonzero(_unreached(after, reach_tol, reach_tol_rad))
    return RefineResult(
        q=q,
        q_init=q0,
        before=before,
        after=after,
        accepted=bool(accepted),
        unreached=unreached,
        n_iter=it,
        cost=np.asarray(costs),
        posture_change_rad=float(np.mean(np.abs(q - q0))),
        time_s=time.perf_counter() - t0,
    )


class _Trajectory:
    """The refinement as one row of :func:`~lpalfd.kinematics.solver.minimize_lm`: the
    variables are the whole trajectory ``(T x n)``, the merit its cost, the state the
    learned model's tool points and Jacobians, the step the banded solve of the normal
    equations (the prior and the smoothness couple consecutive samples)."""

    def __init__(
        self, model: BabbledArm, q0: FloatArray, ya: FloatArray, alpha2: float, beta2: float
    ) -> None:
        self.model, self.q0, self.ya, self.alpha2, self.beta2 = model, q0, ya, alpha2, beta2
        self.shape = q0.shape

    def cost(self, q: FloatArray, x: FloatArray) -> float:
        dq = q - self.q0
        c = float(np.sum((x - self.ya) ** 2) + self.alpha2 * np.sum(dq**2))
        return c + self.beta2 * float(np.sum(np.diff(dq, axis=0) ** 2))

    def evaluate(
        self, q: FloatArray, rows: NDArray[np.intp] | None
    ) -> tuple[FloatArray, tuple[FloatArray, ...]]:
        qt = q.reshape(self.shape)
        x, jac = self.model.fk_jac(qt)
        return np.array([self.cost(qt, x)]), (x[None], jac[None])

    def step(
        self,
        q: FloatArray,
        state: tuple[FloatArray, ...],
        lam: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> FloatArray:
        t_n, n = self.shape
        qt = q.reshape(self.shape)
        x, jac = state[0][0], state[1][0]
        dq = qt - self.q0
        grad = (
            np.einsum("tki,tk->ti", jac, x - self.ya)
            + self.alpha2 * dq
            + self.beta2 * _smooth_grad(dq)
        )
        # Joints at a range limit pushed outward are frozen for this step (projected LM).
        lo, hi = lower.reshape(self.shape), upper.reshape(self.shape)
        blocked = ((qt <= lo) & (grad > 0)) | ((qt >= hi) & (grad < 0))
        jb = jac * (~blocked)[:, None, :]
        ab = _banded_system(jb, self.alpha2, self.beta2, float(lam[0]))
        rhs = np.where(blocked, 0.0, -grad).reshape(-1)
        step = solveh_banded(ab, rhs, lower=False).reshape(t_n, n)
        step[blocked] = 0.0
        return step.reshape(1, -1)


def _levenberg_marquardt(
    model: BabbledArm,
    q_start: FloatArray,
    q0: FloatArray,
    ya: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    alpha2: float,
    beta2: float,
    max_iter: int,
    rtol: float,
    max_step: float,
) -> tuple[FloatArray, int, list[float]]:
    """The refinement's LM iterations from ``q_start`` (the prior stays ``q0``), on the
    one solver: damping 1e-4 at the start, floor 1e-9, stop at 1e4 or when an accepted
    step gains less than ``rtol``; a singular system raises the damping."""
    t_n, n = q0.shape
    opt = LMOptions(
        tol=0.0,
        max_iter=max_iter,
        damping=1e-4,
        max_step=max_step,
        damping_min=1e-9,
        damping_stall=1e4,
        min_gain=rtol,
        on_singular="damp",
    )
    costs: list[float] = []
    res = minimize_lm(
        _Trajectory(model, q0, ya, alpha2, beta2),
        q_start.reshape(1, -1),
        np.tile(lo, t_n),
        np.tile(hi, t_n),
        opt,
        history=costs,
    )
    return res.q.reshape(t_n, n), res.n_iter, costs


#: Babbled samples (nearest to the target) an unreached sample is started from again.
RESEED_SEEDS = 8


def reseed_unreached(
    model: BabbledArm,
    result: RefineResult,
    target: ArrayLike,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    reach_tol: float = DEFAULT_REACH_TOL,
) -> RefineResult:
    """A refinement's unreached samples started again where the babbling reaches them.

    The refinement starts at the LPA's postures; where those lie in another IK basin
    than any posture reaching the target (a branch the arm's limits close), it stops at
    the basin's edge, centimetres off, although the babbling shows the arm there: the
    reach check of the skill's placement (:meth:`BabbledArm.reachable`) said every
    sample of a tennis serve was within reach on a 4-joint xArm7, the refinement left
    32 % of them up to 6 cm off. Each unreached sample is solved as the reach check
    solves it (IK from the babbled samples nearest its target, within the babbled
    ranges), traced along the path with the samples that jump (below); the refinement
    then runs again from the trajectory so seeded (its posture prior at the new
    postures, its smoothness joining them to the rest), kept when the estimate says no
    sample is worse (:func:`_not_worse`) and fewer stay unreached (or as many, with
    fewer jumps). Position targets only. Not in the paper (README "Where we deviate"
    19).
    """
    if model.task_space.dim != 3:
        return result
    jumps = joint_jumps(result.q)
    if result.unreached.size == 0 and jumps.size == 0:
        return result
    ya = model.task_space.check(target, "target")
    lo, hi = _bounds(model, lower, upper, model.n_joints)
    idx = result.unreached
    if idx.size:
        ok, q_k, _ = model.reach_solve(ya[idx], tol=reach_tol, k=RESEED_SEEDS, lower=lo, upper=hi)
    # Traced along the path, as a robot would move: a refined sample that reaches its
    # target and follows on from the one before (within a jump's size) is kept; any
    # other is warm-started from the one before (its branch continued), and where that
    # does not reach, an unreached sample takes the reaching posture (of the babbled
    # seeds') nearest the one before. Each sample's nearest seed alone, the trajectory
    # re-refined, left 84 branch jumps in a serve's 1,092 samples on a 4-joint xArm7
    # and its rollout 6 cm off the path.
    _, limit = _steps(result.q)
    opt = model.lm_options(tol=reach_tol, max_iter=60, max_step=max(limit / 2, 0.05))
    tol_eff = model.effective_tol(reach_tol)
    seeded = result.q.copy()
    n_seeded = 0
    row = {int(t): i for i, t in enumerate(idx)}
    prev: FloatArray | None = None
    for t in range(ya.shape[0]):
        i = row.get(t)
        if i is None and (prev is None or np.abs(seeded[t] - prev).max() <= limit):
            prev = seeded[t]
            continue
        if prev is not None:
            sol = solve_lm(model.fk_jac, ya[t : t + 1], prev[None], lo, hi, opt)
            reached = sol.residual[0] <= max(
                tol_eff, result.after.residual_m[t] if i is None else 0.0
            )
            if reached and np.abs(sol.q[0] - prev).max() <= limit:
                seeded[t] = prev = sol.q[0]
                n_seeded += 1
                continue
        if i is not None and ok[i].any():
            ref = result.q[t] if prev is None else prev
            cand = q_k[i][ok[i]]
            seeded[t] = prev = np.clip(cand[np.argmin(np.abs(cand - ref).max(axis=1))], lo, hi)
            n_seeded += 1
        else:
            prev = seeded[t]
    if not n_seeded:
        return result
    again = refine_trajectory(model, seeded, ya, lower=lo, upper=hi, reach_tol=reach_tol)
    fewer = again.unreached.size < idx.size or (
        again.unreached.size == idx.size and joint_jumps(again.q).size < jumps.size
    )
    if not (_not_worse(again.after, result.after, DEFAULT_ORIENTATION_WEIGHT) and fewer):
        return result
    return replace(
        again,
        q_init=result.q_init,
        before=result.before,
        n_iter=result.n_iter + again.n_iter,
        posture_change_rad=float(np.mean(np.abs(again.q - result.q_init))),
        time_s=result.time_s + again.time_s,
    )


def refine_warnings(result: RefineResult, *, name: str = "demonstration") -> list[str]:
    """The warnings (one line each) a transfer should print after :func:`refine_trajectory`.

    Conditions: target samples not reachable within the babbled ranges
    (``result.unreached``); the refinement was not kept (it did not lower the estimated
    error). Combine with :func:`lpalfd.transfer.estimate.error_warnings` on
    ``result.after``.
    """
    out = []
    idx = result.unreached
    if idx.size:
        worst = float(result.after.residual_m[idx].max())
        turn = result.after.residual_rad
        deg = "" if turn is None else f", {np.degrees(float(turn[idx].max())):.1f} deg"
        out.append(
            f"{name}: {idx.size} of {result.q.shape[0]} target samples (first {int(idx[0])}, "
            f"last {int(idx[-1])}) are not reachable within the babbled joint ranges "
            f"(estimated miss up to {worst * 1000:.1f} mm{deg}): babble a wider range around "
            f"them ({PLAN_ADVICE}), or move the demonstration"
        )
    if not result.accepted:
        out.append(
            f"{name}: refinement did not lower the estimated error; the transferred "
            "trajectory is kept unrefined"
        )
    return out


#: A step of a joint trajectory is a jump (not motion) when some joint moves more than
#: this many times the trajectory's median step (largest joint) between two samples, and
#: more than JUMP_MIN_RAD. Relative, because real clips move fast: a dance at 120 Hz
#: moves the robot's joints 0.05 rad per sample in the median, while its branch flips
#: (a joint swinging 2.6-6.7 rad between two samples, the hand within 0.1 mm of its
#: target on both sides) are 20-140x that.
JUMP_FACTOR = 10.0
JUMP_MIN_RAD = 0.2


def joint_jumps(q: ArrayLike) -> NDArray[np.intp]:
    """Indices ``i`` of the steps ``q[i] -> q[i + 1]`` that are jumps (see JUMP_FACTOR)."""
    qa = as_float_array(q, "q", ndim=2)
    if qa.shape[0] < 3:
        return np.zeros(0, dtype=np.intp)
    step, limit = _steps(qa)
    return np.flatnonzero(step > limit)


def _steps(q: FloatArray) -> tuple[FloatArray, float]:
    """Each step's largest joint move, and the size beyond which a step is a jump."""
    step = np.abs(np.diff(q, axis=0)).max(axis=1)
    return step, max(JUMP_FACTOR * float(np.median(step)), JUMP_MIN_RAD)


def continuity_repair(
    model: BabbledArm,
    q: ArrayLike,
    target: ArrayLike,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    tol: float = DEFAULT_REACH_TOL,
    orientation_weight: float = DEFAULT_ORIENTATION_WEIGHT,
) -> tuple[FloatArray, int, int]:
    """Keep a joint trajectory on one branch where it jumps between IK branches.

    The LPA maps each posture on its own; where the teacher passes a singularity of its
    model (the human shoulder's yaw at 90 deg) or the robot's target passes near one
    (the hand near the base axis), consecutive samples can land on different branches,
    and refinement keeps them: the hand stays on the path while a joint swings by
    several radians between two samples, which no robot can execute and no DMP can
    encode (a tennis serve on the Panda: transfer 1.5 mm, rollout 79 mm). From the
    first jump on, each sample is re-solved by IK on the learned model warm-started at
    the previous (repaired) sample, until the refined trajectory is back within a
    step of the repaired one. A sample whose continuous solution misses the target by
    more than ``tol`` (and than the refined one) keeps its refined posture: the jump
    stays. A jump that stays is then tried backwards: the samples before it re-solved
    from the branch after it, kept when they all reach their targets and fewer jumps
    remain (see the code). The jumps left are counted. Not in the paper.

    A pose target: the IK and the miss are on the weighted features of
    :func:`refine_trajectory` (``tol`` in metres, one radian costing
    ``orientation_weight`` metres).

    Returns
    -------
    q : ndarray (T, n)
        The repaired trajectory (``q`` where nothing jumped).
    n_repaired : int
        Samples re-solved.
    n_left : int
        Jumps that remain.
    """
    qa = as_float_array(q, "q", ndim=2, n_cols=model.n_joints)
    ya = model.task_space.check(target, "target")
    if qa.shape[0] < 3:
        return qa.copy(), 0, 0
    step, limit = _steps(qa)
    if not np.any(step > limit):
        return qa.copy(), 0, 0
    lo, hi = _bounds(model, lower, upper, qa.shape[1])
    opt = model.lm_options(tol=tol, max_iter=100, max_step=max(limit / 2, 0.05))
    w = _pose_weights(model, orientation_weight)
    if w is None:
        fk_jac, yw = model.fk_jac, ya
        res_refined = model.task_space.distance(model.fk(np.clip(qa, lo, hi)), ya)
    else:  # the weighted pose residual (m), as the refinement's
        fk_jac, yw = WeightedPoseModel(model, w).fk_jac, ya * w
        res_refined = np.linalg.norm(fk_jac(np.clip(qa, lo, hi))[0] - yw, axis=1)
    out = qa.copy()
    n_repaired = 0
    for t in range(1, qa.shape[0]):
        if np.abs(qa[t] - out[t - 1]).max() <= limit:
            continue  # the refined sample follows on: keep it (the LPA's posture)
        sol = solve_lm(fk_jac, yw[t : t + 1], out[t - 1 : t], lo, hi, opt)
        cand = sol.q[0]
        miss = float(sol.residual[0])
        if miss <= max(tol, res_refined[t]) and np.abs(cand - out[t - 1]).max() <= limit:
            out[t] = cand
            n_repaired += 1
    # A jump the forward pass could not remove: the branch before it cannot be continued
    # (a joint reaches its limit: a tennis serve on the Panda, joint 3 at -2.9 rad, then
    # 2.9 rad on joints 2-3 in 20 ms). The branch after it may reach the samples before:
    # re-solve them backwards from the jump, warm-started at the next (repaired) sample,
    # until the trajectory before is rejoined within a step or its start is reached; the
    # pass is kept when every re-solved sample reaches its target as the forward pass
    # requires and fewer jumps remain (a measured case: the serve's one 2.9 rad jump
    # removed, the path 0.18 -> 0.20 mm mean through the URDF, the start on the other
    # branch). Not in the paper.
    for j in joint_jumps(out)[::-1]:
        if np.abs(out[j + 1] - out[j]).max() <= limit:
            continue  # a later pass removed it
        back, joined, n_back = out.copy(), False, 0
        for t in range(j, -1, -1):
            sol = solve_lm(fk_jac, yw[t : t + 1], back[t + 1 : t + 2], lo, hi, opt)
            cand, miss = sol.q[0], float(sol.residual[0])
            if miss > max(tol, res_refined[t]) or np.abs(cand - back[t + 1]).max() > limit:
                break
            back[t] = cand
            n_back += 1
            if t == 0 or np.abs(back[t] - out[t - 1]).max() <= limit:
                joined = True
                break
        if joined and joint_jumps(back).size < joint_jumps(out).size:
            out = back
            n_repaired += n_back
    return out, n_repaired, int(joint_jumps(out).size)


def learned_ik_baseline(
    model: BabbledArm,
    target: ArrayLike,
    q_home: ArrayLike,
    *,
    tol: float = 1e-5,
    max_iter: int = 100,
    orientation_weight: float = DEFAULT_ORIENTATION_WEIGHT,
) -> IKResult:
    """The learned-model IK peer of the LPA: IK on the babbling-learned model, no LPA.

    Learn the forward model from the same babbling, then solve IK for the target path
    point by point, each point warm-started from the previous solution, the first from
    ``q_home`` (the posture-mapped teacher home ``f_post(home)``), within the babbled
    ranges (:meth:`BabbledArm.ik_trajectory`).

    Parameters
    ----------
    model : BabbledArm
    target : array_like (T, dim)
        Target path in the robot frame (points, or poses for a pose model).
    q_home : array_like (n,)
        Start posture.
    tol, max_iter
        IK tolerance (m; raised to ``model.min_tol``) and iterations per point.
    orientation_weight : float
        Pose targets: the IK's residual is the weighted one of :func:`refine_trajectory`
        (m; one radian costs ``orientation_weight`` metres).

    Returns
    -------
    IKResult
        ``q`` (T, n), ``residual`` (T,) on the learned model (the weighted pose residual,
        m, for a pose target).
    """
    ya = model.task_space.check(target, "target")
    home = as_float_array(q_home, "q_home", ndim=1, n_cols=model.n_joints)
    w = _pose_weights(model, orientation_weight)
    if w is None:
        return model.ik_trajectory(ya, model.clip(home), tol=tol, max_iter=max_iter)
    q, res, conv, n_iter = warm_started_ik(
        WeightedPoseModel(model, w), (ya * w)[None], model.clip(home), tol=tol, max_iter=max_iter
    )
    return IKResult(q=q[0], residual=res[0], converged=conv[0], n_iter=n_iter)
