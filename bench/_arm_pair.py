"""A non-linear pair of 4-DoF spatial arms for the LPA scaling benchmark (issue 15).

Source: yaw-pitch-roll shoulder + elbow, links 0.30 / 0.25 m.  Target: links 0.40 /
0.28 m and a non-linear joint correspondence ``q_t = q_s + 0.35 sin(1.5 q_s)``.
Domain vectors are ``[q (4), end-effector (3)]``, as in the paper's 4-DoF experiments.
"""

from __future__ import annotations

import numpy as np


def _fk(q: np.ndarray, l1: float, l2: float) -> np.ndarray:
    c, s = np.cos(q), np.sin(q)
    # shoulder: Rz(q0) Ry(q1) Rx(q2); elbow: Ry(q3); links along x
    c0, s0, c1, s1, c2, s2, c3, s3 = (a for i in range(4) for a in (c[:, i], s[:, i]))
    elbow_local = np.stack([l1 + l2 * c3, np.zeros_like(c3), -l2 * s3], axis=1)
    # apply Rx(q2)
    x, y, z = elbow_local.T
    y, z = c2 * y - s2 * z, s2 * y + c2 * z
    # Ry(q1)
    x, z = c1 * x + s1 * z, -s1 * x + c1 * z
    # Rz(q0)
    x, y = c0 * x - s0 * y, s0 * x + c0 * y
    return np.stack([x, y, z], axis=1)


def arm_pair(n: int, seed: int = 0, half_range: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """``n`` paired babbling samples ``(source (n, 7), target (n, 7))``.

    Source joints uniform in ``[-half_range, half_range]`` rad (default 1.5: the
    scaling benchmark's pair); a wider range at the same samples per unit volume
    gives more components at the same overlap between them.
    """
    q = np.random.default_rng(seed).uniform(-half_range, half_range, size=(n, 4))
    qt = q + 0.35 * np.sin(1.5 * q)
    return (
        np.hstack([q, _fk(q, 0.30, 0.25)]),
        np.hstack([qt, _fk(qt, 0.40, 0.28)]),
    )
