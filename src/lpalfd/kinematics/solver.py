"""THE Levenberg-Marquardt solver of lpalfd: one driver, :func:`minimize_lm`, for every
damped least-squares problem the package solves.

A problem (:class:`LMProblem`) is ``M`` independent rows of ``n`` bounded variables: it
evaluates a merit (smaller is better) and the state its step needs at given rows, and
computes the damped step from that state. The driver owns everything else: the start
inside the bounds, the step cap, the clip into the bounds, the acceptance of a step
only when it lowers the merit, the damping schedule, the nudges off a limit, the stop
rules and the compaction of finished rows. Two problems use it:

* :func:`solve_lm`, batched position IK for every kinematic model: it only needs a
  function ``fk_jac(q) -> (x (M, d), J (M, d, n))`` (tool points and their Jacobians
  for a batch of postures), the targets and one start posture per target; the merit is
  the Euclidean task error;
* the refinement of a whole joint trajectory on the learned forward model
  (:mod:`lpalfd.transfer.refine`): one row of ``T x n`` variables, its merit the
  refinement's cost, its step a banded solve.

The extras the models need are options of :class:`LMOptions`:

* ``max_nudges`` (analytic arms, :meth:`lpalfd.kinematics.arm.Arm.ik`): a target that
  stalls with joints at a limit is moved a little inward (the boundary singularity of a
  straight elbow with limit 0 has no first-order joint direction for the radial error);
* ``check_every`` / ``min_progress`` (learned models,
  :meth:`lpalfd.kinematics.learned.BabbledArm.ik`): targets that improved by less than
  ``min_progress`` over ``check_every`` iterations are stopped (a target outside the
  babbled workspace crawls along a range limit forever otherwise);
* ``min_gain``, ``damping_min``, ``damping_stall``, ``on_singular`` (the refinement):
  stop when an accepted step lowers the merit by less than a fraction, the damping's
  floor and stall level, and a singular system raising the damping instead of failing.

Each target starts from its own row of ``q0`` and is never restarted elsewhere: the start
posture is how callers bias the solution toward a similar posture (paper Section 4.2,
Fig. 8), so the solver must stay in that start's basin.

The IK step is ``dq = (J^T J + lam I)^-1 J^T e``, computed as ``J^T (J J^T + lam I)^-1 e``
(the same vector, by the push-through identity): a ``d x d`` solve (3 x 3 for a position
task) instead of ``n x n``, which matters for 7-joint arms. Joints at a limit that the
step pushes outward are frozen (their Jacobian columns zeroed) and the step re-solved, so
the remaining joints still make progress. Per-row damping: x1/3 after an accepted
step (floor ``damping_min``, 1e-12), x5 after a rejected one; a row whose damping exceeds
``damping_stall`` (1e8) has stalled (a local minimum, or out of reach).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from lpalfd._checks import as_float_array, check_positive
from lpalfd.exceptions import DataError
from lpalfd.kinematics.base import IKResult

__all__ = [
    "FkJac",
    "LMOptions",
    "LMProblem",
    "LMResult",
    "lm_step",
    "minimize_lm",
    "solve_lm",
    "solve_pose_lm",
    "start_postures",
]

FloatArray = NDArray[np.float64]
#: ``fk_jac(q (M, n)) -> (x (M, d), J (M, d, n))``, no validation (the solver's inner call).
FkJac = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class LMOptions:
    """Settings of :func:`solve_lm`.

    Parameters
    ----------
    tol : float
        Success threshold on the merit (for IK the Euclidean task error, m); 0: rows are
        never finished by it.
    max_iter : int
        Maximum LM iterations.
    damping : float
        Initial damping factor (m^2), unless :func:`solve_lm` is given per-target values.
    max_step : float
        Largest joint change per iteration (rad or m); longer steps are scaled down,
        which keeps the solver close to the start posture's branch.
    max_nudges : int
        How many times a target stalled with joints at a limit is moved ``nudge``
        inward (at most 5 % of the range) and retried; 0 switches the nudges off.
    nudge : float
        Size of a nudge (rad or m).
    check_every : int
        Every ``check_every`` iterations, open targets whose residual fell by less than
        ``min_progress`` (a fraction) since the last check are stopped; 0: never.
    min_progress : float
        See ``check_every``.
    stall_above : float
        ... and only while their merit is above this (0: any open target): a target
        below it is left to finish by ``tol``, the damping or ``max_iter``, as without
        the check.
    damping_min, damping_stall : float
        The damping's floor, and the level above which a row has stalled (stopped).
    min_gain : float
        A row whose accepted step lowered its merit by less than this fraction is
        finished; 0: never.
    on_singular : {"raise", "damp"}
        When the problem's step meets a singular system: raise ``LinAlgError``, or
        multiply the open rows' damping by 10 and try again (the iteration counts).
    """

    tol: float = 1e-6
    max_iter: int = 100
    damping: float = 1e-3
    max_step: float = 0.5
    max_nudges: int = 0
    nudge: float = 0.05
    check_every: int = 0
    min_progress: float = 0.02
    stall_above: float = 0.0
    damping_min: float = 1e-12
    damping_stall: float = 1e8
    min_gain: float = 0.0
    on_singular: Literal["raise", "damp"] = "raise"

    def __post_init__(self) -> None:
        check_positive(self.tol, "tol", allow_zero=True)
        check_positive(self.max_iter, "max_iter", integer=True)
        check_positive(self.damping, "damping")
        check_positive(self.max_step, "max_step")
        check_positive(self.max_nudges, "max_nudges", integer=True, allow_zero=True)
        check_positive(self.nudge, "nudge")
        check_positive(self.check_every, "check_every", integer=True, allow_zero=True)
        check_positive(self.min_progress, "min_progress", allow_zero=True)
        check_positive(self.stall_above, "stall_above", allow_zero=True)
        check_positive(self.damping_min, "damping_min")
        check_positive(self.damping_stall, "damping_stall")
        check_positive(self.min_gain, "min_gain", allow_zero=True)
        if self.on_singular not in ("raise", "damp"):
            raise DataError(f"on_singular must be 'raise' or 'damp', got {self.on_singular!r}")


@dataclass(frozen=True)
class LMResult:
    """What :func:`solve_lm` returns: an :class:`IKResult` and the final damping.

    ``damping`` (M,) is each target's damping factor when it stopped (its initial value
    for targets solved at the start); a trajectory solver can warm-start the next point's
    damping with it. ``residual`` is the final merit (for IK the task error, m).
    """

    q: FloatArray
    residual: FloatArray
    converged: NDArray[np.bool_]
    n_iter: int
    damping: FloatArray

    def ik_result(self) -> IKResult:
        return IKResult(
            q=self.q, residual=self.residual, converged=self.converged, n_iter=self.n_iter
        )


def lm_step(ja: FloatArray, e: FloatArray, lam: FloatArray) -> FloatArray:
    """Damped least-squares steps ``(J^T J + lam I)^-1 J^T e`` for a batch, ``(M, n)``.

    ``ja`` (M, d, n), ``e`` (M, d), ``lam`` (M,). With ``d < n`` the ``d x d`` system
    ``(J J^T + lam I) y = e``, ``dq = J^T y`` is solved instead (the same step).
    """
    _, d, n = ja.shape
    if d < n:
        a = ja @ np.swapaxes(ja, 1, 2)
        a[:, range(d), range(d)] += lam[:, None]
        y = np.linalg.solve(a, e[:, :, None])
        return (np.swapaxes(ja, 1, 2) @ y)[:, :, 0]
    jt = np.swapaxes(ja, 1, 2)
    a = jt @ ja
    a[:, range(n), range(n)] += lam[:, None]
    return np.linalg.solve(a, jt @ e[:, :, None])[:, :, 0]


class LMProblem(Protocol):
    """A damped least-squares problem of ``M`` independent rows for :func:`minimize_lm`.

    ``state`` is a tuple of arrays whose first axis is the row (the driver keeps, selects
    and overwrites rows of it); ``rows`` are indices of the problem's rows (None: all).
    """

    def evaluate(
        self, q: FloatArray, rows: NDArray[np.intp] | None
    ) -> tuple[FloatArray, tuple[FloatArray, ...]]:
        """Merit ``(m,)`` (smaller is better) and state at variables ``q`` ``(m, n)``."""
        ...

    # Optional: ``reset(q, rows)``, the evaluation after a nudge (default: evaluate).

    def step(
        self,
        q: FloatArray,
        state: tuple[FloatArray, ...],
        lam: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> FloatArray:
        """The damped step ``(m, n)`` at ``q`` (variables at a bound that it would push
        outward frozen); ``numpy.linalg.LinAlgError`` on a singular system."""
        ...


def minimize_lm(
    problem: LMProblem,
    q0: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    options: LMOptions | None = None,
    *,
    damping: FloatArray | None = None,
    history: list[float] | None = None,
) -> LMResult:
    """Levenberg-Marquardt iterations of ``problem`` from ``q0``, within the bounds.

    Parameters
    ----------
    problem : LMProblem
    q0 : numpy.ndarray, shape (M, n)
        Start (clipped into ``[lower, upper]`` here); not modified.
    lower, upper : numpy.ndarray, shape (n,)
    options : LMOptions, optional
    damping : numpy.ndarray, shape (M,), optional
        Per-row initial damping; default ``options.damping`` for all.
    history : list, optional
        With one row (``M = 1``): the merit at the start and after each accepted step
        are appended to it.

    Returns
    -------
    LMResult
        ``converged``: merit ``<= tol``; ``q``: the best variables found.
    """
    opt = LMOptions() if options is None else options
    tol, lo, hi = opt.tol, lower, upper
    q = np.clip(q0, lo, hi)
    m = q.shape[0]
    if history is not None and m != 1:
        raise DataError(f"history needs a problem of one row, got {m}")
    res, state = problem.evaluate(q, None)
    lam = np.full(m, opt.damping) if damping is None else np.array(damping, dtype=float)
    idx = np.flatnonzero(res > tol)  # open rows
    if idx.size == m:
        # Nothing solved at the start (the usual case): views, no copies of the batch.
        qa, sa, ra, la = q.copy(), state, res.copy(), lam.copy()
    else:
        qa, ra, la = q[idx], res[idx], lam[idx]
        sa = tuple(v[idx] for v in state)
    if history is not None:
        history.append(float(res[0]))
    na = np.zeros(idx.size, dtype=int) if opt.max_nudges else None  # nudges used
    r_check = ra.copy() if opt.check_every else None  # merits at the last check
    lam_min, lam_stall = opt.damping_min, opt.damping_stall
    it = 0
    while idx.size and it < opt.max_iter:
        it += 1
        try:
            dq = problem.step(qa, sa, la, lo, hi)
        except np.linalg.LinAlgError:
            if opt.on_singular == "raise":
                raise
            la = la * 10.0
            continue
        big = np.max(np.abs(dq), axis=1)
        if big.max() > opt.max_step:
            dq *= np.minimum(1.0, opt.max_step / np.maximum(big, 1e-300))[:, None]
        q_try = np.clip(qa + dq, lo, hi)
        r_try, s_try = problem.evaluate(q_try, idx)
        ok = r_try < ra
        gain = (ra - r_try) / np.maximum(ra, 1e-300) if opt.min_gain else None
        if ok.all():
            qa, sa, ra = q_try, s_try, r_try
            la = np.maximum(la / 3.0, lam_min)
        else:
            qa[ok], ra[ok] = q_try[ok], r_try[ok]
            for v, v_try in zip(sa, s_try, strict=True):
                v[ok] = v_try[ok]
            la = np.where(ok, np.maximum(la / 3.0, lam_min), la * 5.0)
        if history is not None and ok[0]:
            history.append(float(ra[0]))
        if na is not None:
            stalled = (la > lam_stall) & (ra > tol)
            if stalled.any():
                # A stall with joints at a limit is often the boundary singularity of a
                # straight elbow (limit 0). Nudge those joints a little inward and retry
                # from there (a local move, not a restart: the start's branch is kept).
                at_lim = (qa <= lo) | (qa >= hi)
                nudge = np.flatnonzero(stalled & at_lim.any(axis=1) & (na < opt.max_nudges))
                if nudge.size:
                    step = np.minimum(opt.nudge, 0.05 * (hi - lo))
                    qn = qa[nudge]
                    qn = np.where(qn <= lo, lo + step, np.where(qn >= hi, hi - step, qn))
                    rn, sn = getattr(problem, "reset", problem.evaluate)(qn, idx[nudge])
                    qa[nudge], ra[nudge] = qn, rn
                    for v, v_n in zip(sa, sn, strict=True):
                        v[nudge] = v_n
                    la[nudge] = opt.damping
                    na[nudge] += 1
        done = (ra <= tol) | (la > lam_stall)
        if gain is not None:
            done |= ok & (gain < opt.min_gain)
        if r_check is not None and it % opt.check_every == 0:
            # Stalled: less progress than min_progress since the last check.
            done |= (ra > (1.0 - opt.min_progress) * r_check) & (ra > opt.stall_above)
            r_check = ra.copy()
        if done.any():
            # Write back and drop the finished rows (the loop only touches open ones).
            d_idx = idx[done]
            q[d_idx], res[d_idx], lam[d_idx] = qa[done], ra[done], la[done]
            keep = ~done
            idx, qa, ra, la = idx[keep], qa[keep], ra[keep], la[keep]
            sa = tuple(v[keep] for v in sa)
            if na is not None:
                na = na[keep]
            if r_check is not None:
                r_check = r_check[keep]
    if idx.size:
        q[idx], res[idx], lam[idx] = qa, ra, la
    return LMResult(q=q, residual=res, converged=res <= tol, n_iter=it, damping=lam)


class _TaskErrorTargets:
    """The step shared by the IK problems: their state is the task error ``e`` (M, d)
    and its Jacobian ``J`` (M, d, n); the step is :func:`lm_step` with the joints at a
    limit that it pushes outward frozen and re-solved."""

    def step(
        self,
        q: FloatArray,
        state: tuple[FloatArray, ...],
        lam: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> FloatArray:
        ea, ja = state
        return _projected_step(ja, ea, lam, q, lower, upper)


class _PointTargets(_TaskErrorTargets):
    """Position IK as an :class:`LMProblem`: row ``i`` reaches ``targets[i]``; the merit
    is the Euclidean task error, the state ``(e, J)``."""

    def __init__(self, fk_jac: FkJac, targets: FloatArray) -> None:
        self.fk_jac, self.targets = fk_jac, targets

    def evaluate(
        self, q: FloatArray, rows: NDArray[np.intp] | None
    ) -> tuple[FloatArray, tuple[FloatArray, ...]]:
        p, jac = self.fk_jac(q)
        err = (self.targets if rows is None else self.targets[rows]) - p
        return np.sqrt(np.einsum("ij,ij->i", err, err)), (err, jac)

    def reset(
        self, q: FloatArray, rows: NDArray[np.intp] | None
    ) -> tuple[FloatArray, tuple[FloatArray, ...]]:
        """:meth:`evaluate` after a nudge; its norm is ``np.linalg.norm`` (which may
        differ from the loop's in the last bit), as before the driver existed, so that
        every result stays bitwise what lpalfd 0.2 computed."""
        p, jac = self.fk_jac(q)
        err = (self.targets if rows is None else self.targets[rows]) - p
        return np.linalg.norm(err, axis=1), (err, jac)


def _projected_step(
    ja: FloatArray, ea: FloatArray, lam: FloatArray, q: FloatArray, lower: FloatArray,
    upper: FloatArray,
) -> FloatArray:  # fmt: skip
    """:func:`lm_step`, re-solved without the joints at a limit that it pushes outward."""
    dq = lm_step(ja, ea, lam)
    blocked = ((q <= lower) & (dq < 0)) | ((q >= upper) & (dq > 0))
    rows = np.flatnonzero(blocked.any(axis=1))
    if rows.size:
        free = (~blocked[rows]).astype(float)
        dq[rows] = lm_step(ja[rows] * free[:, None, :], ea[rows], lam[rows]) * free
    return dq


#: ``fk_pose_jac(q (M, n)) -> (x (M, 3), R (M, 3, 3), J (M, 6, n))``: tool points, tool
#: frame orientations and geometric Jacobians (linear rows, then angular), no validation.
FkPoseJac = Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray]]


class _PoseTargets(_TaskErrorTargets):
    """Pose IK as an :class:`LMProblem`: row ``i`` reaches the point ``points[i]`` and the
    orientation ``rotations[i]``. The error is ``[p* - p, w log(R* R^T)]`` (the
    orientation error as a rotation vector in the base frame, weighted by ``w`` m/rad);
    its Jacobian the geometric one with the angular rows weighted; the merit its norm."""

    def __init__(
        self, fk_pose_jac: FkPoseJac, points: FloatArray, rotations: FloatArray, weight: float
    ) -> None:
        self.fk_pose_jac, self.points, self.rotations, self.w = (
            fk_pose_jac, points, rotations, float(weight),
        )  # fmt: skip

    def evaluate(
        self, q: FloatArray, rows: NDArray[np.intp] | None
    ) -> tuple[FloatArray, tuple[FloatArray, ...]]:
        p, r, jac = self.fk_pose_jac(q)
        pts = self.points if rows is None else self.points[rows]
        rts = self.rotations if rows is None else self.rotations[rows]
        e_rot = Rotation.from_matrix(rts @ np.swapaxes(r, 1, 2)).as_rotvec()
        err = np.hstack([pts - p, self.w * e_rot])
        jw = jac.copy()
        jw[:, 3:] *= self.w
        return np.sqrt(np.einsum("ij,ij->i", err, err)), (err, jw)


def solve_pose_lm(
    fk_pose_jac: FkPoseJac,
    points: FloatArray,
    rotations: FloatArray,
    q0: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    options: LMOptions | None = None,
    *,
    weight: float = 0.1,
) -> LMResult:
    """Batched LM pose IK on validated input (:func:`minimize_lm` on pose targets).

    ``residual`` is the weighted error norm ``sqrt(|dp|^2 + (weight * angle)^2)``
    (metres; ``weight`` m/rad: one radian of orientation costs as much as ``weight``
    metres of position), and ``options.tol`` applies to it.
    """
    check_positive(weight, "weight")
    return minimize_lm(
        _PoseTargets(fk_pose_jac, points, rotations, weight), q0, lower, upper, options
    )


def solve_lm(
    fk_jac: FkJac,
    targets: FloatArray,
    q0: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    options: LMOptions | None = None,
    *,
    damping: FloatArray | None = None,
) -> LMResult:
    """Batched LM position IK on validated input (:func:`minimize_lm` on the targets).

    Parameters
    ----------
    fk_jac : callable
        ``fk_jac(q (M, n)) -> (x (M, d), J (M, d, n))``.
    targets : numpy.ndarray, shape (M, d)
    q0 : numpy.ndarray, shape (M, n)
        Start postures (clipped into ``[lower, upper]`` here); not modified.
    lower, upper : numpy.ndarray, shape (n,)
    options : LMOptions, optional
    damping : numpy.ndarray, shape (M,), optional
        Per-target initial damping; default ``options.damping`` for all.

    Returns
    -------
    LMResult
        ``converged`` is False (with the residual reported) for targets that are out of
        reach or not solved within ``max_iter``; ``q`` is then the best posture found.
    """
    return minimize_lm(_PointTargets(fk_jac, targets), q0, lower, upper, options, damping=damping)


def start_postures(q0: Any, m: int, n: int, default: FloatArray) -> FloatArray:
    """The ``(m, n)`` start postures of ``m`` IK targets: ``q0`` of shape ``(m, n)`` (one
    per target) or ``(n,)`` (the same for all), or ``default`` (``(n,)``) when None."""
    if q0 is None:
        return np.tile(np.asarray(default, float), (m, 1))
    q = as_float_array(q0, "q0")
    if q.shape == (n,):
        return np.tile(q, (m, 1))
    if q.shape == (m, n):
        return q.copy()
    raise DataError(f"q0 must have shape ({m}, {n}) (one row per target) or ({n},), got {q.shape}")
