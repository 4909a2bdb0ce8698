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


def babbling_spacing(babbled: ArrayLike, max_points: int = 4000) -> float:
    """Median distance (m) between a babbled position and its nearest other one."""
    b = as_points(babbled, "babbled", min_rows=2)
    if b.shape[0] > max_points:  # a deterministic subsample is plenty for a median
        b = b[:: int(np.ceil(b.shape[0] / max_points))]
    d, _ = cKDTree(b).query(b, k=2)
    return float(np.median(d[:, 1]))


def outside_report(
    demos: dict[str, list[NDArray[np.float64]]], babbled: ArrayLike, tol: float
) -> list[str]:
    """One line per demonstration with points outside the babbled region.

    A point is outside when its nearest babbled sample is farther than ``tol`` (m) and
    than three times the babbling's typical spacing (:func:`babbling_spacing`): inside
    a sparse cloud, a point can be a few centimetres from its nearest sample without
    being outside it.
    """
    tree_points = as_points(babbled, "babbled")
    limit = max(tol, 3.0 * babbling_spacing(tree_points)) if len(tree_points) > 1 else tol
    lines = []
    for name, trajs in demos.items():
        for i, traj in enumerate(trajs):
            d = distance_to_babbling(traj, tree_points)
            far = np.flatnonzero(d > limit)
            if far.size:
                lines.append(
                    f"{name!r} #{i}: {far.size} of {d.size} points (samples {far[0]}-{far[-1]}) "
                    f"up to {d.max() * 1000:.0f} mm from the nearest babbled sample "
                    f"(outside the babbled region: > {limit * 1000:.0f} mm)"
                )
    return lines
