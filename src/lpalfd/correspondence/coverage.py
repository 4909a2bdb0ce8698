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


def outside_report(
    demos: dict[str, list[NDArray[np.float64]]], babbled: ArrayLike, tol: float
) -> list[str]:
    """One line per demonstration with points farther than ``tol`` from the babbling."""
    tree_points = as_points(babbled, "babbled")
    lines = []
    for name, trajs in demos.items():
        for i, traj in enumerate(trajs):
            d = distance_to_babbling(traj, tree_points)
            far = np.flatnonzero(d > tol)
            if far.size:
                lines.append(
                    f"{name!r} #{i}: {far.size} of {d.size} points (samples {far[0]}-{far[-1]}) "
                    f"up to {d.max() * 1000:.0f} mm outside the babbled region"
                )
    return lines
