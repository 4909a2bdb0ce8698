"""Timing of a sampled joint trajectory: derivatives, velocity/acceleration limits, stretching.

A controller needs velocities and accelerations, and a trajectory it can follow. The
derivatives are finite differences on the (possibly uneven) time grid
(``numpy.gradient``, second order inside, first order at the ends). Limits are checked
per joint; when they are exceeded the duration can be stretched uniformly,
``t -> t0 + s (t - t0)``, which divides velocities by ``s`` and accelerations by ``s**2``:
the smallest such factor is ``s = max(1, max |qd| / vmax, sqrt(max |qdd| / amax))``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.exceptions import ConfigError, DataError, LpalfdWarning

__all__ = ["LimitCheck", "check_limits", "joint_derivatives", "respect_limits", "stretch_time"]

FloatArray = NDArray[np.float64]


def _as_trajectory(t: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    tt = as_float_array(t, "t", ndim=1, min_rows=2)
    qq = as_float_array(q, "q", ndim=2, min_rows=2)
    if qq.shape[0] != tt.size:
        raise DataError(f"q has {qq.shape[0]} samples but t has {tt.size}")
    steps = np.diff(tt)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise DataError(f"t must increase strictly (sample {i}: {tt[i]:g} after {tt[i - 1]:g})")
    return tt, qq


def joint_derivatives(t: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Velocities and accelerations of a sampled joint trajectory.

    Parameters
    ----------
    t : array_like (T,)
        Strictly increasing times (s), evenly sampled or not.
    q : array_like (T, n)
        Joint positions (rad or m).

    Returns
    -------
    qd, qdd : ndarray (T, n)
        ``numpy.gradient`` of ``q`` and of ``qd`` over ``t`` (central differences inside,
        one-sided at the two ends).
    """
    tt, qq = _as_trajectory(t, q)
    qd = np.gradient(qq, tt, axis=0)
    qdd = np.gradient(qd, tt, axis=0)
    return qd, qdd


def _limits(value: ArrayLike | float | None, n: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    arr = np.broadcast_to(as_float_array(value, name), (n,)) if np.ndim(value) == 0 else None
    if arr is None:
        arr = as_float_array(value, name, ndim=1)
        if arr.size != n:
            raise ConfigError(f"{name} must be one number or {n} (one per joint), got {arr.size}")
    if np.any(~(arr > 0)):
        raise ConfigError(f"{name} must be > 0 (use inf for no limit), got {arr.tolist()}")
    return np.array(arr, dtype=float)


@dataclass
class LimitCheck:
    """Peak velocities/accelerations against the limits.

    Attributes
    ----------
    joint_names : list of str
    peak_velocity, peak_acceleration : ndarray (n,)
        ``max |qd|`` and ``max |qdd|`` per joint.
    velocity_limits, acceleration_limits : ndarray (n,) or None
    factor : float
        The smallest duration stretch ``s >= 1`` that respects every limit (1: all fine).
    worst : str
        Which limit sets ``factor`` (``"velocity of 'j2'"``), ``""`` when ``factor == 1``.
    """

    joint_names: list[str]
    peak_velocity: FloatArray
    peak_acceleration: FloatArray
    velocity_limits: FloatArray | None
    acceleration_limits: FloatArray | None
    factor: float
    worst: str = ""

    @property
    def ok(self) -> bool:
        """All limits respected."""
        return self.factor <= 1.0

    def message(self) -> str:
        """One line describing the worst violation and the stretch needed."""
        if self.ok:
            return "all joint velocity/acceleration limits respected"
        return (
            f"the trajectory exceeds the {self.worst} limit: stretch its duration by a factor "
            f">= {self.factor:.4g} (respect_limits(..., action='stretch'))"
        )


def check_limits(
    t: ArrayLike,
    q: ArrayLike,
    *,
    velocity_limits: ArrayLike | float | None = None,
    acceleration_limits: ArrayLike | float | None = None,
    joint_names: Sequence[str] | None = None,
) -> LimitCheck:
    """Compare a trajectory's peak velocities/accelerations with the limits (no exception).

    Parameters
    ----------
    t, q : see :func:`joint_derivatives`
    velocity_limits, acceleration_limits : float or array_like (n,), optional
        Symmetric limits per joint (rad/s, rad/s^2); ``None`` or ``inf``: unlimited.
    joint_names : sequence of str, optional
        For messages (default ``q0, q1, ...``).
    """
    qd, qdd = joint_derivatives(t, q)
    n = qd.shape[1]
    names = list(joint_names) if joint_names is not None else [f"q{i}" for i in range(n)]
    if len(names) != n:
        raise ConfigError(f"joint_names has {len(names)} names, q has {n} columns")
    vmax = _limits(velocity_limits, n, "velocity_limits")
    amax = _limits(acceleration_limits, n, "acceleration_limits")
    pv, pa = np.abs(qd).max(axis=0), np.abs(qdd).max(axis=0)
    candidates = [(1.0, "")]
    if vmax is not None:
        r = pv / vmax
        j = int(np.argmax(r))
        candidates.append((float(r[j]), f"velocity of {names[j]!r} ({pv[j]:.4g} > {vmax[j]:.4g})"))
    if amax is not None:
        r = np.sqrt(pa / amax)
        j = int(np.argmax(r))
        candidates.append(
            (float(r[j]), f"acceleration of {names[j]!r} ({pa[j]:.4g} > {amax[j]:.4g})")
        )
    factor, worst = max(candidates, key=lambda c: c[0])
    if factor <= 1.0:
        factor, worst = 1.0, ""
    return LimitCheck(names, pv, pa, vmax, amax, factor, worst)


def stretch_time(t: ArrayLike, factor: float) -> FloatArray:
    """``t0 + factor * (t - t0)``: the same path, ``factor`` times slower."""
    tt = as_float_array(t, "t", ndim=1)
    if not (np.isfinite(factor) and factor > 0):
        raise ConfigError(f"factor must be a finite number > 0, got {factor!r}")
    return tt[0] + factor * (tt - tt[0])


def respect_limits(
    t: ArrayLike,
    q: ArrayLike,
    *,
    velocity_limits: ArrayLike | float | None = None,
    acceleration_limits: ArrayLike | float | None = None,
    joint_names: Sequence[str] | None = None,
    action: Literal["warn", "stretch", "raise"] = "warn",
) -> tuple[FloatArray, LimitCheck]:
    """Check the limits and, when they are exceeded, warn, stretch the duration, or raise.

    Parameters
    ----------
    t, q, velocity_limits, acceleration_limits, joint_names : see :func:`check_limits`
    action : {"warn", "stretch", "raise"}
        On a violation: an ``LpalfdWarning`` giving the factor needed (``t`` unchanged),
        a uniformly stretched ``t`` that respects every limit, or a ``DataError``.

    Returns
    -------
    t : ndarray (T,)
        The (possibly stretched) times; the positions ``q`` are unchanged.
    check : LimitCheck
        The check of the *input* timing (``check.factor`` is the stretch applied).
    """
    if action not in ("warn", "stretch", "raise"):
        raise ConfigError(f"action must be 'warn', 'stretch' or 'raise', got {action!r}")
    check = check_limits(
        t,
        q,
        velocity_limits=velocity_limits,
        acceleration_limits=acceleration_limits,
        joint_names=joint_names,
    )
    tt = as_float_array(t, "t", ndim=1)
    if check.ok:
        return tt.copy(), check
    if action == "raise":
        raise DataError(check.message())
    if action == "warn":
        warnings.warn(check.message(), LpalfdWarning, stacklevel=2)
        return tt.copy(), check
    # a hair more than the exact factor, so round-off never leaves a limit violated
    return stretch_time(tt, check.factor * (1 + 1e-9)), check
