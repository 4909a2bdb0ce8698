"""The hand's pose as a task-space sample: :class:`PoseSpace` (issue 27, step 2).

A sample is the tool point ``x, y, z`` (m) followed by the orientation's features in one
of :data:`~lpalfd.taskspace.rotations.ROTATION_FORMS`. Its :meth:`~PoseSpace.distance`
is the position error (metres, as for :data:`~lpalfd.taskspace.POSITION`, so every
position-error report keeps its meaning) and :meth:`~PoseSpace.angle` the orientation
error (radians); an alignment transform moves the point as a position space does and
turns the orientation by the rotation of its linear part (the polar factor: the
rotation itself for a similarity).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from lpalfd.exceptions import DataError
from lpalfd.taskspace.base import POSITION, TaskSpace
from lpalfd.taskspace.rotations import (
    angle_between,
    feature_names,
    from_features,
    polar_rotation,
    to_features,
)

__all__ = ["PoseSpace"]

FloatArray = NDArray[np.float64]


class PoseSpace(TaskSpace):
    """Position plus orientation features of the form ``rotation``.

    The default, ``"matrix"``, is chosen by ``bench/bench_pose_features.py`` (tables in
    docs/benchmarks.md): on the Panda, UR5 and xArm7 with every joint active it is exact
    in the learned forward model's revolute-chain basis (0.001 deg, as ``"6d"``), never
    jumps inside a babbled region (rotation vectors and quaternions do on all three), and
    is the most accurate under local linear fits (0.6-1.2 deg mean vs 1.2-2.0 for
    ``"6d"``).
    """

    def __init__(self, rotation: str = "matrix") -> None:
        names = feature_names(rotation)  # checks the form
        self.rotation = rotation
        self.name = f"pose-{rotation}"
        self.columns = (*POSITION.columns, *names)

    def __repr__(self) -> str:
        return f"PoseSpace(rotation={self.rotation!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, PoseSpace) and other.rotation == self.rotation

    def __hash__(self) -> int:
        return hash(("pose", self.rotation))

    # ------------------------------------------------------------ conversions
    def from_frames(self, position: ArrayLike, rotation: ArrayLike) -> FloatArray:
        """Samples ``(N, dim)`` from points ``(N, 3)`` and rotation matrices ``(N, 3, 3)``."""
        p = POSITION.check(position, "position")
        f = to_features(rotation, self.rotation)
        if f.shape[0] != p.shape[0]:
            raise DataError(f"{p.shape[0]} positions but {f.shape[0]} rotations")
        return np.hstack([p, f])

    def to_frames(self, x: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Points ``(N, 3)`` and the nearest rotation matrices ``(N, 3, 3)`` of samples."""
        xa = self.check(x, "pose samples")
        return xa[:, :3], from_features(xa[:, 3:], self.rotation)

    # ------------------------------------------------------ least squares
    def residual_weights(self, orientation_weight: float) -> FloatArray:
        """Per-feature weights ``(dim,)``: one radian of orientation error costs
        ``orientation_weight`` metres (small angles), the position features 1.

        For the feature difference of two rotations ``theta`` apart: ``"matrix"``
        ``||R1 - R2||_F = 2 sqrt(2) sin(theta / 2) ~ sqrt(2) theta`` (any axis), weight
        ``w / sqrt(2)``; ``"quat"`` ``||q1 - q2|| = 2 sin(theta / 4) ~ theta / 2``,
        weight ``2 w``; ``"rotvec"`` ``~ theta`` near the identity, weight ``w``;
        ``"6d"`` (two columns) ``theta sqrt(1 + (a . c3)^2)`` for axis ``a``: between
        ``theta`` and ``sqrt(2) theta``, weight ``w / sqrt(1.5)`` (the mean square).
        """
        w = float(orientation_weight)
        if not (np.isfinite(w) and w >= 0):
            raise DataError(f"orientation_weight must be a finite number >= 0 (m/rad), got {w!r}")
        per = {"matrix": w / np.sqrt(2.0), "quat": 2.0 * w, "rotvec": w, "6d": w / np.sqrt(1.5)}
        return np.concatenate([np.ones(3), np.full(self.dim - 3, per[self.rotation])])

    # --------------------------------------------------------------- geometry
    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Position error (m) of corresponding samples; :meth:`angle` gives the rest."""
        return POSITION.distance(np.asarray(a, float)[..., :3], np.asarray(b, float)[..., :3])

    def angle(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Orientation error (rad) of corresponding samples ``(N, dim)``."""
        return angle_between(self.to_frames(a)[1], self.to_frames(b)[1])

    def interpolate(self, a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
        """Points linearly, orientations along the shortest rotation (slerp)."""
        pa, ra = self.to_frames(a)
        pb, rb = self.to_frames(b)
        sa = np.broadcast_to(np.asarray(s, float).reshape(-1), (pa.shape[0],))
        p = POSITION.interpolate(pa, pb, sa)
        r0 = Rotation.from_matrix(ra)
        rel = (r0.inv() * Rotation.from_matrix(rb)).as_rotvec()
        r = (r0 * Rotation.from_rotvec(rel * sa[:, None])).as_matrix()
        return self.from_frames(p, r)

    def transform(self, matrix: Any, x: ArrayLike) -> FloatArray:
        m = np.asarray(getattr(matrix, "matrix", matrix), float)
        xa = np.asarray(x, float)
        single = xa.ndim == 1
        p, r = self.to_frames(np.atleast_2d(xa))
        turn = polar_rotation(m)  # the linear part's rotation (polar factor)
        if np.linalg.det(turn) < 0:
            raise DataError("a pose transform must not mirror (its linear part has det < 0)")
        out = self.from_frames(POSITION.transform(m, p), turn @ r)
        return out[0] if single else out
