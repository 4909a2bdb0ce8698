"""A smooth, limited joint trajectory through a set of postures (a babbling round).

A planned babbling round (:mod:`lpalfd.transfer.planning`) is a cloud of postures; a
real robot records them best by moving through them while its positions are recorded.
:func:`tour` orders them (nearest neighbour first, in time: joint distances divided by
the velocity limits) and :func:`through_postures` times the path: piecewise-cubic
Hermite (PCHIP) interpolation, which never overshoots between two postures (so the path
stays within the joint limits the postures respect), with segment durations from the
velocity and acceleration limits, then checked on a fine grid and stretched until every
limit holds.

Written here, not taken from a motion-planning library: the path is joint-space only
(no collision model: the planned postures are already where the robot may go), and a
``trajectory_msgs/JointTrajectory`` with positions and velocities is interpolated by a
ROS joint trajectory controller with the same cubic Hermite segments, so the controller
plays exactly the checked trajectory.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator
from scipy.spatial import cKDTree

from lpalfd._checks import as_float_array
from lpalfd.exceptions import ConfigError
from lpalfd.skills.timing import check_limits

__all__ = ["through_postures", "tour"]

FloatArray = NDArray[np.float64]

#: Samples per segment of the fine grid on which the limits are checked.
CHECK_SAMPLES = 16


def _positive(values: ArrayLike, n: int, name: str) -> FloatArray:
    v = np.broadcast_to(np.asarray(values, float), (n,)).astype(float)
    if not np.all(np.isfinite(v) & (v > 0)):
        raise ConfigError(f"{name} must be finite numbers > 0, got {values!r}")
    return v


def tour(postures: ArrayLike, start: ArrayLike, velocity_limits: ArrayLike = 1.0) -> NDArray:
    """Order ``postures`` ``(N, n)`` by a nearest-neighbour tour from ``start`` ``(n,)``.

    Distances are the time a joint-by-joint move takes at the velocity limits (the
    largest ``|dq_j| / v_j``), so a slow joint's moves count for more.
    """
    q = as_float_array(postures, "postures", ndim=2, min_rows=1)
    s = as_float_array(start, "start", ndim=1, n_cols=q.shape[1])
    v = _positive(velocity_limits, q.shape[1], "velocity_limits")
    scaled = q / v
    tree = cKDTree(scaled)
    visited = np.zeros(q.shape[0], bool)
    order = np.empty(q.shape[0], dtype=np.intp)
    here = s / v
    for i in range(q.shape[0]):
        k = 8
        while True:
            _, idx = tree.query(here, k=min(k, q.shape[0]), p=np.inf)
            idx = np.atleast_1d(idx)
            free = idx[~visited[idx]]
            if free.size:
                nxt = int(free[0])
                break
            if k >= q.shape[0]:  # cannot happen while postures remain; kept finite
                nxt = int(np.flatnonzero(~visited)[0])
                break
            k *= 4
        order[i], visited[nxt], here = nxt, True, scaled[nxt]
    return order


def through_postures(
    postures: ArrayLike,
    *,
    velocity_limits: ArrayLike,
    acceleration_limits: ArrayLike,
    min_segment: float = 0.05,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times, positions and velocities of a PCHIP trajectory through ``postures`` in order.

    Parameters
    ----------
    postures : array_like (N, n)
        The postures to pass through (the first is the start, at rest; the last, at rest).
    velocity_limits, acceleration_limits : float or array_like (n,)
        Per joint (rad/s, rad/s^2), > 0.
    min_segment : float
        Shortest time (s) between two postures.

    Returns
    -------
    t : ndarray (N,)
        Times (s) at the postures, from 0.
    q : ndarray (N, n)
        The postures.
    qd : ndarray (N, n)
        Joint velocities at the postures (the Hermite data a controller interpolates).
    """
    q = as_float_array(postures, "postures", ndim=2, min_rows=2)
    n = q.shape[1]
    vmax = _positive(velocity_limits, n, "velocity_limits")
    amax = _positive(acceleration_limits, n, "acceleration_limits")
    d = np.abs(np.diff(q, axis=0))
    # a rest-to-rest cubic over T peaks at 1.5 d / T in velocity and 6 d / T^2 in
    # acceleration: a first timing that the check below then corrects
    seg = np.maximum(np.max(1.5 * d / vmax, axis=1), np.max(np.sqrt(6.0 * d / amax), axis=1))
    t = np.concatenate([[0.0], np.cumsum(np.maximum(seg, min_segment))])
    for _ in range(8):
        spline = _hermite(t, q)
        frac = np.arange(CHECK_SAMPLES) / CHECK_SAMPLES
        fine = np.append((t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1])
        check = check_limits(fine, spline(fine), velocity_limits=vmax, acceleration_limits=amax)
        if check.ok:
            break
        # PCHIP's velocities follow the timing, so a uniform stretch is exact for the
        # velocities and the accelerations (both scale with 1/factor, 1/factor^2); the
        # fine grid's finite differences are an estimate: a 2 % margin
        t = t * check.factor * 1.02
    spline = _hermite(t, q)
    return t, q, spline.derivative()(t)


def _hermite(t: FloatArray, q: FloatArray) -> CubicHermiteSpline:
    """PCHIP's cubic Hermite segments, at rest at both ends (a zero slope stays inside
    the Fritsch-Carlson region: still no overshoot)."""
    slopes = PchipInterpolator(t, q, axis=0).derivative()(t)
    slopes[0] = slopes[-1] = 0.0
    return CubicHermiteSpline(t, q, slopes, axis=0)
