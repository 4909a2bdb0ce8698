"""Babbling as a real robot records it: two time-stamped streams, one behind the other.

A robot babbles by moving, and its joint states and the measured end-effector position
come from two pipelines (encoders; a camera, motion capture or a pose node) with their
own delays. Paired by time stamp, each position then belongs to the joints of a little
earlier: ``x(t) = f(q(t - lag))``. On a continuous motion a 20 ms lag at joint speeds of
1 rad/s puts every position about 10 mm off its joints, and the error is smooth along
the path, so a local forward model fits it away and every check that holds out random
samples (their neighbours in time are in the training set) says the model is accurate.

:func:`estimate_lag` finds the lag as the time shift that minimises the forward model's
residual held out in **blocks of time** (with guard bands: no training sample within
``guard`` of a test block), to a fraction of a sample (the joints are interpolated at the
shifted times by a cubic spline); :func:`repair` re-pairs the rows by it.
:func:`recording_coverage` says when a recording is too short or too slow to cover its
joint box (a walk visits a fraction of the cells a random babbling of as many samples
fills). :func:`time_blocks` gives the blocked hold-out the fit's model choice uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.exceptions import DataError

__all__ = [
    "LagEstimate",
    "estimate_lag",
    "recording_coverage",
    "repair",
    "sharp_turns",
    "time_blocks",
]

FloatArray = NDArray[np.float64]

#: A gap longer than this many median sampling periods is not interpolated across.
MAX_GAP_PERIODS = 2.5
#: The lag is measured only when the blocked residual at half the search bound, on
#: either side, exceeds its minimum by this fraction (a clear minimum).
MIN_GAIN = 0.25
#: The lag is not measurable when the blocked residual exceeds this share of the
#: positions' RMS spread (the model does not predict held-out stretches at all).
MAX_RELATIVE_RESIDUAL = 0.1
#: Coverage below this share of a random babbling's is "too short or too slow".
MIN_COVERAGE = 0.3


@dataclass(frozen=True)
class LagEstimate:
    """The lag of the position stream behind the joint stream.

    Attributes
    ----------
    lag_s : float
        ``x(t) = f(q(t - lag_s))`` (s); positive: the positions are late. 0 when the
        lag could not be measured (``measured`` False).
    measured : bool
        The residual has a clear minimum there (see :data:`MIN_GAIN`), not at the
        search's bound.
    residual_m, residual_zero_m : float
        Blocked hold-out RMS residual (m) of the forward model at ``lag_s`` and at 0.
    period_s, duration_s : float
        Median sampling period and length of the recording.
    grid_s, curve_m : ndarray
        The lags tried and their residuals.
    notes : list of str
        One line each: why the lag is not measured; coverage (:func:`recording_coverage`).
    raw_lag_s : float
        The residual's minimum, measured or not.
    """

    lag_s: float
    measured: bool
    residual_m: float
    residual_zero_m: float
    period_s: float
    duration_s: float
    grid_s: FloatArray
    curve_m: FloatArray
    notes: list[str] = field(default_factory=list)
    raw_lag_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        """JSON form (the model summary's ``recording``)."""
        return {
            "lag_s": self.lag_s,
            "lag_measured": self.measured,
            "lag_residual_m": self.residual_m,
            "residual_at_zero_lag_m": self.residual_zero_m,
            "period_s": self.period_s,
            "duration_s": self.duration_s,
            "notes": list(self.notes),
        }


def _check(t: ArrayLike, q: ArrayLike, x: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    ta = as_float_array(t, "times", ndim=1)
    qa = as_float_array(q, "q", ndim=2)
    xa = as_float_array(x, "x", ndim=2, n_cols=3)
    if not (ta.size == qa.shape[0] == xa.shape[0]):
        raise DataError(
            f"times ({ta.size}), q ({qa.shape[0]}) and x ({xa.shape[0]}) need one row per sample"
        )
    if ta.size < 20 or np.any(np.diff(ta) <= 0):
        raise DataError(
            "a recording needs at least 20 samples with strictly increasing time stamps "
            "(sort the rows by time and drop repeated stamps)"
        )
    return ta, qa, xa


def repair(
    t: ArrayLike, q: ArrayLike, lag: float, t_x: ArrayLike | None = None
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The joints at the positions' times minus ``lag``: ``q(t_x - lag)``.

    ``q`` sampled at ``t`` is interpolated by a cubic spline (piecewise: never across a
    gap longer than :data:`MAX_GAP_PERIODS` periods, nor outside the recording). Returns
    the re-paired joints (rows where ``keep`` is False are unusable: drop them with the
    positions of the same rows) and ``keep``.
    """
    from scipy.interpolate import CubicSpline

    ta = np.asarray(t, float)
    qa = np.asarray(q, float)
    tx = ta if t_x is None else np.asarray(t_x, float)
    ts = tx - float(lag)
    out = np.full((ts.size, qa.shape[1]), np.nan)
    dt = np.diff(ta)
    period = float(np.median(dt))
    breaks = np.flatnonzero(dt > MAX_GAP_PERIODS * period)
    starts = np.r_[0, breaks + 1]
    ends = np.r_[breaks + 1, ta.size]
    for s, e in zip(starts, ends, strict=True):
        inside = (ts >= ta[s]) & (ts <= ta[e - 1])
        if not inside.any():
            continue
        if e - s >= 4:
            out[inside] = CubicSpline(ta[s:e], qa[s:e], axis=0)(ts[inside])
        elif e - s >= 2:
            for j in range(qa.shape[1]):
                out[inside, j] = np.interp(ts[inside], ta[s:e], qa[s:e, j])
    keep = np.all(np.isfinite(out), axis=1)
    return out, keep


def time_blocks(
    t: ArrayLike, n_folds: int = 5, block: float | None = None
) -> list[tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Blocked hold-out folds ``(train, test)`` of a recording.

    The recording is cut into short stretches of ``block`` seconds (default: the
    longer of 10 sampling periods and 1/200 of the recording), dealt to ``n_folds``
    folds in turn; a fold's stretches are its test set, and it trains on every row more
    than half a stretch away from them (a guard band: rows next in time to a test row
    share its lag error and noise history). Short stretches keep the test rows where
    other passes of the motion were recorded (long blocks would test extrapolation).
    """
    ta = np.asarray(t, float)
    period = float(np.median(np.diff(ta))) if ta.size > 1 else 1.0
    span = float(ta[-1] - ta[0])
    length = max(10 * period, span / 200) if block is None else float(block)
    idx = np.minimum(((ta - ta[0]) / max(length, 1e-300)).astype(np.int64), 10**12)
    fold_of = idx % n_folds
    folds = []
    for f in range(n_folds):
        test = np.flatnonzero(fold_of == f)
        if not test.size:
            continue
        # distance in time to the nearest test row of this fold
        tt = ta[test]
        pos = np.clip(np.searchsorted(tt, ta), 1, tt.size - 1) if tt.size > 1 else None
        if pos is None:
            near = np.abs(ta - tt[0])
        else:
            near = np.minimum(np.abs(ta - tt[pos - 1]), np.abs(ta - tt[pos]))
        train = np.flatnonzero(near > length / 2)
        if train.size:
            folds.append((train, test))
    return folds


def _trig_ok(n_joints: int, n_samples: int) -> bool:
    from lpalfd.kinematics.learned import TRIG_MAX_JOINTS

    return n_joints <= TRIG_MAX_JOINTS and n_samples >= 4 * 3**n_joints


def _residual_model(q: FloatArray, x: FloatArray, kind: str) -> Any:
    """The forward models the lag search scores with: ``"trig"`` the revolute-chain basis
    alone (a global least-squares fit, which cannot memorise a lag error), used where it
    fits the data size; else local linear (``"local1"``) and local quadratic
    (``"local2"``) fits, which must agree."""
    from lpalfd.kinematics.learned import BabbledArm

    if kind == "trig":
        return BabbledArm(q, x, basis="trig", local=False)
    return BabbledArm(q, x, degree=1 if kind == "local1" else 2)


def _blocked_residual(
    folds: list[tuple[NDArray[np.intp], NDArray[np.intp]]], q: FloatArray, x: FloatArray,
    kind: str,
) -> float:  # fmt: skip
    se, cnt = 0.0, 0
    for train, test in folds:
        model = _residual_model(q[train], x[train], kind)
        r = model.fk(model.clip(q[test])) - x[test]
        se += float(np.sum(r**2))
        cnt += test.size
    return float(np.sqrt(se / max(cnt, 1)))


def estimate_lag(
    t: ArrayLike,
    q: ArrayLike,
    x: ArrayLike,
    *,
    max_lag: float | None = None,
    n_blocks: int = 5,
    max_samples: int = 5_000,
    t_x: ArrayLike | None = None,
) -> LagEstimate:
    """The lag of the positions ``x`` behind the joints ``q`` of a recording at times ``t``.

    Parameters
    ----------
    t : array_like (N,)
        Time stamps (s), strictly increasing (one per row).
    q : array_like (N, n), x : array_like (N, 3)
        Joints and measured positions of the same rows.
    max_lag : float, optional
        Largest lag searched (s), either sign; default ``max(0.1 s, 3 periods)``.
    n_blocks : int
        Blocks of the hold-out (:func:`time_blocks`).
    max_samples : int
        Longer recordings are scored on an evenly spaced subset of their rows.
    t_x : array_like (M,), optional
        Two streams: the positions' own time stamps (then ``x`` has ``M`` rows and ``q``
        is the joint stream at ``t``, e.g. every message of a bag's joint topic).

    Returns
    -------
    LagEstimate
        The lag minimising the blocked hold-out residual (a grid of 21 lags, then a
        parabola through the best three and a bounded search to a fraction of a sample),
        with the coverage notes of :func:`recording_coverage`.
    """
    from threadpoolctl import threadpool_limits

    # hundreds of small least-squares fits: one BLAS thread (several threads on small
    # matrices were measured 5x slower on a shared 2-core machine, as in the LPA's fit)
    with threadpool_limits(limits=1):
        n_x = np.shape(x)[0]
        if _trig_ok(np.shape(q)[1], min(n_x, max_samples)):
            return _estimate_lag(t, q, x, max_lag, n_blocks, max_samples, t_x, "trig")
        # no exact basis: two local models, which must find the same lag
        one = _estimate_lag(t, q, x, max_lag, n_blocks, max_samples, t_x, "local1")
        two = _estimate_lag(t, q, x, max_lag, n_blocks, max_samples, t_x, "local2")
        if not (one.measured and two.measured):
            return two if not two.measured else one
        if abs(one.raw_lag_s - two.raw_lag_s) <= max(one.period_s / 2, 0.002):
            return two
        note = (
            f"the lag is not measurable: two forward models of the recording put it at "
            f"{one.raw_lag_s * 1000:.1f} and {two.raw_lag_s * 1000:.1f} ms; pairing kept"
        )
        return replace(
            two, lag_s=0.0, measured=False, residual_m=two.residual_zero_m,
            notes=[note, *two.notes],
        )  # fmt: skip


def _estimate_lag(
    t: ArrayLike, q: ArrayLike, x: ArrayLike, max_lag: float | None, n_blocks: int,
    max_samples: int, t_x: ArrayLike | None, kind: str,
) -> LagEstimate:  # fmt: skip
    from scipy.optimize import minimize_scalar

    if t_x is None:
        ta, qa, xa = _check(t, q, x)
        tx = ta
    else:
        ta, qa, _ = _check(t, q, np.zeros((np.size(t), 3)))
        tx, _, xa = _check(t_x, np.zeros((np.size(t_x), 1)), x)
    period = float(np.median(np.diff(ta)))
    duration = float(ta[-1] - ta[0])
    lim = max(0.1, 3 * period) if max_lag is None else float(max_lag)
    sub = np.unique(np.linspace(0, tx.size - 1, min(tx.size, max_samples)).round().astype(int))
    folds = time_blocks(tx[sub], n_blocks)
    spread = float(np.sqrt(np.mean(np.sum((xa - xa.mean(axis=0)) ** 2, axis=1))))

    def resid(lag: float) -> float:
        qs, keep = repair(ta, qa, lag, tx[sub])
        f = [(tr[keep[tr]], te[keep[te]]) for tr, te in folds]
        return _blocked_residual(f, qs, xa[sub], kind)

    grid = np.linspace(-lim, lim, 21)
    curve = np.array([resid(g) for g in grid])
    i = int(np.argmin(curve))
    step = grid[1] - grid[0]
    best = float(grid[i])
    if 0 < i < grid.size - 1:
        y0, y1, y2 = curve[i - 1 : i + 2] ** 2
        den = y0 - 2 * y1 + y2
        if den > 0:
            best = float(grid[i] + 0.5 * step * (y0 - y2) / den)
        res = minimize_scalar(
            resid, bounds=(grid[i] - step, grid[i] + step), method="bounded",
            options={"xatol": min(step / 20, period / 20), "maxiter": 12},
        )  # fmt: skip
        if res.fun <= resid(best):
            best = float(res.x)
    r_best, r_zero = resid(best), resid(0.0)
    notes = []
    edge = i in (0, grid.size - 1)
    side = min(resid(best - lim / 2), resid(best + lim / 2))
    # the held-out residual must say something: a model that cannot predict one stretch
    # of the recording from the others (a short recording of few distinct motions) gives
    # minima that mean nothing
    predictive = r_best <= MAX_RELATIVE_RESIDUAL * spread
    measured = side - r_best >= MIN_GAIN * r_best and not edge and predictive
    if edge:
        notes.append(
            f"the lag search hit its bound ({lim * 1000:.0f} ms): the streams may be "
            "further apart, or on different clocks; pairing kept"
        )
    elif not predictive:
        notes.append(
            f"the lag is not measurable: the forward model cannot predict one stretch of "
            f"the recording from the others (held-out residual {r_best * 1000:.0f} mm, "
            f"{r_best / spread:.0%} of the positions' spread); pairing kept"
        )
    elif not measured:
        notes.append(
            f"the lag between the joint and position streams is not measurable (shifting "
            f"them by {lim * 500:.0f} ms changes the held-out residual by less than "
            f"{MIN_GAIN:.0%}: the motion is too slow, or the forward model too coarse, to "
            "show it); pairing kept"
        )
    cov = recording_coverage(qa)
    if cov["share"] < MIN_COVERAGE:
        notes.append(cov["message"])
    return LagEstimate(
        lag_s=best if measured else 0.0,
        measured=bool(measured),
        residual_m=r_best if measured else r_zero,
        residual_zero_m=r_zero,
        period_s=period,
        duration_s=duration,
        grid_s=grid,
        curve_m=curve,
        notes=notes,
        raw_lag_s=best,
    )


#: The share of a recording's rows :func:`sharp_turns` calls its sharpest turns.
SHARP_SHARE = 0.01


def sharp_turns(t: ArrayLike, q: ArrayLike, share: float = SHARP_SHARE) -> NDArray[np.bool_]:
    """Rows within one sample of the recording's sharpest turns of the joints.

    The joints' acceleration (second divided difference, each joint in its recorded
    range) at every inner row; the top ``share`` of rows and their neighbours. There
    the re-pairing's spline interpolates worst: a joint that reverses within one
    sampling period (a 10 Hz recording of a fast turn) is off by centimetres at the
    tip a few milliseconds away, which the outlier check then finds.
    """
    ta = np.asarray(t, float)
    qa = np.asarray(q, float)
    out = np.zeros(ta.size, bool)
    if ta.size < 5:
        return out
    span = np.ptp(qa, axis=0)
    qs = qa / np.where(span > 0, span, 1.0)
    v = np.diff(qs, axis=0) / np.diff(ta)[:, None]
    acc = np.linalg.norm(np.diff(v, axis=0), axis=1) / ((ta[2:] - ta[:-2]) / 2)
    top = np.flatnonzero(acc >= np.quantile(acc, 1.0 - float(share))) + 1
    for d in (-1, 0, 1):
        out[np.clip(top + d, 0, ta.size - 1)] = True
    return out


def recording_coverage(q: ArrayLike, samples_per_cell: float = 5.0) -> dict[str, Any]:
    """How much of its joint box a recording visits, against a random babbling's.

    The box (each joint's recorded range) is cut into ``c^n`` cells with about
    ``samples_per_cell`` samples of a uniform babbling each; ``share`` is the fraction of
    cells the recording visits divided by the fraction a uniform babbling of as many
    samples would (``1 - exp(-samples_per_cell)``). A walk that is too short or too slow
    sweeps a small share of its box.
    """
    qa = as_float_array(q, "q", ndim=2)
    m, n = qa.shape
    lo, hi = qa.min(axis=0), qa.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    c = max(int(np.floor((m / samples_per_cell) ** (1.0 / n))), 1)
    cells = np.minimum(((qa - lo) / span * c).astype(np.int64), c - 1)
    visited = np.unique(cells, axis=0).shape[0] / float(c**n)
    expected = 1.0 - np.exp(-m / float(c**n))
    share = float(visited / max(expected, 1e-12))
    return {
        "share": share,
        "cells": int(c**n),
        "message": (
            f"the recording visits {share:.0%} of the joint box a random babbling of as "
            f"many samples would ({m} samples, {c}^{n} cells): it is too short or moves too "
            "slowly to cover the region; record longer or faster"
        ),
    }
