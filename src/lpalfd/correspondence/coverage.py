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


def outside_limit(babbled: ArrayLike, tol: float, *, recording: bool = False) -> float:
    """The distance (m) beyond which a point is outside the babbled region: ``tol``, or
    three times the babbling's typical spacing where that is larger (in a sparse cloud a
    point can be centimetres from its nearest sample without being outside it)."""
    b = as_points(babbled, "babbled")
    if len(b) <= 1:
        return float(tol)
    return max(float(tol), 3.0 * babbling_spacing(b, recording=recording))


def babbling_spacing(
    babbled: ArrayLike, max_points: int = 4000, *, recording: bool = False
) -> float:
    """Median distance (m) between a babbled position and its nearest other one.

    ``recording``: the babbling is a continuous recording, whose nearest samples are one
    time step apart; the spacing is then at least the gap of as many samples spread over
    the volume they cover (:func:`lpalfd.kinematics.learned.volume_gap`), so that a dense
    recording is not "outside" one time step away from it (issue 24).
    """
    from lpalfd.kinematics.learned import volume_gap

    b = as_points(babbled, "babbled", min_rows=2)
    full = b
    if b.shape[0] > max_points:  # a deterministic subsample is plenty for a median
        b = b[:: int(np.ceil(b.shape[0] / max_points))]
    d, _ = cKDTree(b).query(b, k=2)
    gap = float(np.median(d[:, 1]))
    return max(gap, volume_gap(full)) if recording else gap


#: What every "outside the babbled region" message advises: the command that lists the
#: postures to babble there (``lpalfd plan-babbling``, :mod:`lpalfd.transfer.planning`).
PLAN_ADVICE = "'lpalfd plan-babbling model.npz DEMO... -o plan.csv' lists the postures to babble"
