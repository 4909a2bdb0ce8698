"""How far demonstrations lie from the region the robot babbled in.

LPA interpolates between babbled samples; far outside them its local maps extrapolate
and the robot may not reach the demonstration at all. Users are warned with the
distance so they can babble around the demonstration or move it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lpalfd._checks import as_points


def distance_to_babbling(points: ArrayLike, babbled: ArrayLike) -> NDArray[np.float64]:
    """Distance (m) of each of ``points`` (N, 3) to the nearest babbled end-effector position."""
    p = as_points(points, "points")
    b = as_points(babbled, "babbled")
    d, _ = cKDTree(b).query(p)
    return np.asarray(d, dtype=float)


def outside_limit(babbled: ArrayLike, tol: float) -> float:
    """The distance (m) beyond which a point is outside the babbled region: ``tol``, or
    three times the babbling's typical spacing where that is larger (in a sparse cloud a
    point can be centimetres from its nearest sample without being outside it)."""
    b = as_points(babbled, "babbled")
    return max(float(tol), 3.0 * babbling_spacing(b)) if len(b) > 1 else float(tol)


def babbling_spacing(babbled: ArrayLike, max_points: int = 4000) -> float:
    """Median distance (m) between a babbled position and its nearest other one."""
    b = as_points(babbled, "babbled", min_rows=2)
    if b.shape[0] > max_points:  # a deterministic subsample is plenty for a median
        b = b[:: int(np.ceil(b.shape[0] / max_points))]
    d, _ = cKDTree(b).query(b, k=2)
    return float(np.median(d[:, 1]))


#: What every "outside the babbled region" message advises: the command that lists the
#: postures to babble there (``lpalfd plan-babbling``, :mod:`lpalfd.transfer.planning`).
PLAN_ADVICE = "'lpalfd plan-babbling model.npz DEMO... -o plan.csv' lists the postures to babble"
