"""One batched Levenberg-Marquardt (damped least squares) position-IK solver.

:func:`solve_lm` serves every kinematic model: it only needs a function
``fk_jac(q) -> (x (M, d), J (M, d, n))`` (tool points and their Jacobians for a batch of
postures), the joint limits, the targets and one start posture per target. The extras
the models need are options of :class:`LMOptions`:

* ``max_nudges`` (analytic arms, :meth:`lpalfd.kinematics.arm.Arm.ik`): a target that
  stalls with joints at a limit is moved a little inward (the boundary singularity of a
  straight elbow with limit 0 has no first-order joint direction for the radial error);
* ``check_every`` / ``min_progress`` (learned models,
  :meth:`lpalfd.kinematics.learned.BabbledArm.ik`): targets that improved by less than
  ``min_progress`` over ``check_every`` iterations are stopped (a target outside the
  babbled workspace crawls along a range limit forever otherwise).

Each target starts from its own row of ``q0`` and is never restarted elsewhere: the start
posture is how callers bias the solution toward a similar posture (paper Section 4.2,
Fig. 8), so the solver must stay in that start's basin.

The step is ``dq = (J^T J + lam I)^-1 J^T e``, computed as ``J^T (J J^T + lam I)^-1 e``
(the same vector, by the push-through identity): a ``d x d`` solve (3 x 3 for a position
task) instead of ``n x n``, which matters for 7-joint arms. Joints at a limit that the
step pushes outward are frozen (their Jacobian columns zeroed) and the step re-solved, so
the remaining joints still make progress. Per-target damping: x1/3 after an accepted
step (floor 1e-12), x5 after a rejected one; a target whose damping exceeds 1e8 has
stalled (a local minimum, or out of reach).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd._checks import as_float_array, check_positive
from lpalfd.exceptions import DataError
from lpalfd.kinematics.base import IKResult

__all__ = ["FkJac", "LMOptions", "LMResult", "lm_step", "solve_lm", "start_postures"]

FloatArray = NDArray[np.float64]
#: ``fk_jac(q (M, n)) -> (x (M, d), J (M, d, n))``, no validation (the solver's inner call).
FkJac = Callable[[FloatArray], tuple[FloatArray, FloatArray]]

_LAM_MIN = 1e-12
_LAM_STALL = 1e8


@dataclass(frozen=True)
class LMOptions:
    """Settings of :func:`solve_lm`.

    Parameters
    ----------
    tol : float
        Success threshold on the Euclidean task error (m).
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
    """

    tol: float = 1e-6
    max_iter: int = 100
    damping: float = 1e-3
    max_step: float = 0.5
    max_nudges: int = 0
    nudge: float = 0.05
    check_every: int = 0
    min_progress: float = 0.02

    def __post_init__(self) -> None:
        check_positive(self.tol, "tol")
        check_positive(self.max_iter, "max_iter", integer=True)
        check_positive(self.damping, "damping")
        check_positive(self.max_step, "max_step")
        check_positive(self.max_nudges, "max_nudges", integer=True, allow_zero=True)
        check_positive(self.nudge, "nudge")
        check_positive(self.check_every, "check_every", integer=True, allow_zero=True)
        check_positive(self.min_progress, "min_progress", allow_zero=True)


@dataclass(frozen=True)
class LMResult:
    """What :func:`solve_lm` returns: an :class:`IKResult` and the final damping.

    ``damping`` (M,) is each target's damping factor when it stopped (its initial value
    for targets solved at the start); a trajectory solver can warm-start the next point's
    damping with it.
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
    """Batched LM position IK on validated input.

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
    opt = LMOptions() if options is None else options
    tol, lo, hi = opt.tol, lower, upper
    q = np.clip(q0, lo, hi)
    m = q.shape[0]
    p, jac = fk_jac(q)
    err = targets - p
    res = np.sqrt(np.einsum("ij,ij->i", err, err))
    lam = np.full(m, opt.damping) if damping is None else np.array(damping, dtype=float)
    idx = np.flatnonzero(res > tol)  # open targets
    if idx.size == m:
        # Nothing solved at the start (the usual case): views, no copies of the batch.
        qa, ea, ra, ja, la = q.copy(), err, res.copy(), jac, lam.copy()
    else:
        qa, ea, ra, ja, la = q[idx], err[idx], res[idx], jac[idx], lam[idx]
    xa = targets[idx]
    na = np.zeros(idx.size, dtype=int) if opt.max_nudges else None  # nudges used
    r_check = ra.copy() if opt.check_every else None  # residuals at the last check
    it = 0
    while idx.size and it < opt.max_iter:
        it += 1
        dq = lm_step(ja, ea, la)
        blocked = ((qa <= lo) & (dq < 0)) | ((qa >= hi) & (dq > 0))
        rows = np.flatnonzero(blocked.any(axis=1))
        if rows.size:
            free = (~blocked[rows]).astype(float)
            dq[rows] = lm_step(ja[rows] * free[:, None, :], ea[rows], la[rows]) * free
        big = np.max(np.abs(dq), axis=1)
        if big.max() > opt.max_step:
            dq *= np.minimum(1.0, opt.max_step / np.maximum(big, 1e-300))[:, None]
        q_try = np.clip(qa + dq, lo, hi)
        p_try, j_try = fk_jac(q_try)
        e_try = xa - p_try
        r_try = np.sqrt(np.einsum("ij,ij->i", e_try, e_try))
        ok = r_try < ra
        if ok.all():
            qa, ea, ra, ja = q_try, e_try, r_try, j_try
            la = np.maximum(la / 3.0, _LAM_MIN)
        else:
            qa[ok], ea[ok], ra[ok], ja[ok] = q_try[ok], e_try[ok], r_try[ok], j_try[ok]
            la = np.where(ok, np.maximum(la / 3.0, _LAM_MIN), la * 5.0)
        if na is not None:
            stalled = (la > _LAM_STALL) & (ra > tol)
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
                    pn, jn = fk_jac(qn)
                    qa[nudge], ja[nudge] = qn, jn
                    ea[nudge] = xa[nudge] - pn
                    ra[nudge] = np.linalg.norm(ea[nudge], axis=1)
                    la[nudge] = opt.damping
                    na[nudge] += 1
        done = (ra <= tol) | (la > _LAM_STALL)
        if r_check is not None and it % opt.check_every == 0:
            # Stalled: less progress than min_progress since the last check.
            done |= ra > (1.0 - opt.min_progress) * r_check
            r_check = ra.copy()
        if done.any():
            # Write back and drop the finished targets (the loop only touches open ones).
            d_idx = idx[done]
            q[d_idx], res[d_idx], lam[d_idx] = qa[done], ra[done], la[done]
            keep = ~done
            idx, qa, ea, ra, ja, la, xa = (
                idx[keep],
                qa[keep],
                ea[keep],
                ra[keep],
                ja[keep],
                la[keep],
                xa[keep],
            )
            if na is not None:
                na = na[keep]
            if r_check is not None:
                r_check = r_check[keep]
    if idx.size:
        q[idx], res[idx], lam[idx] = qa, ra, la
    return LMResult(q=q, residual=res, converged=res <= tol, n_iter=it, damping=lam)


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
