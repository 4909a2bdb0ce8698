"""Rotation matrices as feature vectors, and back (issue 27: the hand's orientation).

A pose sample holds its orientation as a feature vector that the LPA's local linear
maps, the learned forward model and the refinement work on. The forms:

``"6d"``
    The first two columns of ``R`` (Zhou et al., "On the continuity of rotation
    representations in neural networks", CVPR 2019); back by Gram-Schmidt.
``"matrix"``
    All nine entries of ``R``; back by the nearest rotation (SVD).
``"rotvec"``
    The rotation vector (axis times angle); jumps where the angle passes pi.
``"quat"``
    The unit quaternion ``(x, y, z, w)`` with ``w >= 0``; jumps where ``w`` passes 0.

Which one lpalfd uses is measured (``bench/bench_pose_features.py``), not assumed: for a
serial chain of revolute joints every entry of ``R`` is, in each joint, a combination of
``1, cos q_i, sin q_i``, exactly like the tool point, so ``6d`` and ``matrix`` lie in the
span of the learned forward model's revolute-chain basis and are continuous; ``rotvec``
and ``quat`` are neither. Conversions use :class:`scipy.spatial.transform.Rotation`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from lpalfd._checks import as_float_array
from lpalfd.exceptions import ConfigError, DataError

__all__ = [
    "QUAT_COLUMNS",
    "QUAT_TOLERANCE",
    "ROTATION_FORMS",
    "angle_between",
    "feature_names",
    "from_features",
    "from_quaternions",
    "nearest_rotations",
    "polar_rotation",
    "to_features",
]

FloatArray = NDArray[np.float64]

#: Feature names per form (the CSV columns of a pose sample's orientation).
_NAMES: dict[str, tuple[str, ...]] = {
    "6d": ("r11", "r21", "r31", "r12", "r22", "r32"),
    "matrix": ("r11", "r21", "r31", "r12", "r22", "r32", "r13", "r23", "r33"),
    "rotvec": ("rx", "ry", "rz"),
    "quat": ("qx", "qy", "qz", "qw"),
}
ROTATION_FORMS: tuple[str, ...] = tuple(_NAMES)
#: The quaternion columns of a table (scalar last: ``x, y, z, w``, as scipy and ROS).
QUAT_COLUMNS: tuple[str, ...] = _NAMES["quat"]
#: Largest ``| |q| - 1 |`` of a quaternion read from a file. It is normalised; beyond this
#: it is not a rotation someone wrote (a column of degrees, Euler angles, a sum of
#: quaternions) and is refused. Written with 3 decimals a unit quaternion is off by at
#: most 1e-3, a float32 one by 1e-7.
QUAT_TOLERANCE = 1e-2


def _form(form: str) -> str:
    if form not in _NAMES:
        raise ConfigError(
            f"unknown rotation form {form!r}; choose one of: {', '.join(ROTATION_FORMS)}"
        )
    return form


def feature_names(form: str) -> tuple[str, ...]:
    """The feature names of ``form`` (e.g. ``("qx", "qy", "qz", "qw")``)."""
    return _NAMES[_form(form)]


def _as_rotations(r: ArrayLike, name: str) -> FloatArray:
    ra = as_float_array(r, name)
    if ra.shape[-2:] != (3, 3):
        raise DataError(f"{name} must hold 3x3 rotation matrices, got shape {ra.shape}")
    return ra.reshape(-1, 3, 3)


def to_features(r: ArrayLike, form: str) -> FloatArray:
    """Rotation matrices ``(N, 3, 3)`` -> features ``(N, k)`` of ``form``."""
    f = _form(form)
    ra = _as_rotations(r, "rotations")
    if f == "6d":
        return np.concatenate([ra[:, :, 0], ra[:, :, 1]], axis=1)
    if f == "matrix":
        return np.swapaxes(ra, 1, 2).reshape(-1, 9)  # column-major: r11 r21 r31 r12 ...
    rot = Rotation.from_matrix(ra)
    if f == "rotvec":
        return rot.as_rotvec()
    q = rot.as_quat()  # (x, y, z, w)
    return np.where(q[:, 3:] < 0, -q, q)


def from_features(x: ArrayLike, form: str) -> FloatArray:
    """Features ``(N, k)`` of ``form`` -> the nearest rotation matrices ``(N, 3, 3)``.

    Features that are not exactly a rotation's (a model's prediction) are projected:
    Gram-Schmidt for ``6d``, the nearest rotation (SVD) for ``matrix``, normalisation
    for ``quat``.
    """
    f = _form(form)
    k = len(_NAMES[f])
    xa = as_float_array(x, "rotation features", ndim=2, n_cols=k)
    if f == "6d":
        a, b = xa[:, :3], xa[:, 3:]
        e1 = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-300)
        b = b - np.sum(e1 * b, axis=1, keepdims=True) * e1
        e2 = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-300)
        return np.stack([e1, e2, np.cross(e1, e2)], axis=2)
    if f == "matrix":
        return nearest_rotations(np.swapaxes(xa.reshape(-1, 3, 3), 1, 2))
    if f == "rotvec":
        return Rotation.from_rotvec(xa).as_matrix()
    return Rotation.from_quat(xa).as_matrix()


def nearest_rotations(m: ArrayLike) -> FloatArray:
    """The rotations nearest (Frobenius) to 3x3 matrices ``(..., 3, 3)``: the SVD's
    ``U V^T`` with the last axis flipped where that would mirror."""
    u, _, vt = np.linalg.svd(np.asarray(m, float))
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt


def polar_rotation(matrix: Any) -> FloatArray:
    """The rotation of a homogeneous transform's linear part (``(4, 4)`` array, or an
    object with a ``matrix`` attribute such as an AffineTransform): its polar factor
    ``U V^T``, the rotation itself for a similarity (a mirror stays a mirror)."""
    m = np.asarray(getattr(matrix, "matrix", matrix), float)
    u, _, vt = np.linalg.svd(m[:3, :3])
    return u @ vt


def from_quaternions(
    quat: ArrayLike,
    *,
    tolerance: float = QUAT_TOLERANCE,
    where: Callable[[int], str] | None = None,
) -> FloatArray:
    """Quaternions ``(N, 4)`` ``x, y, z, w`` (scalar last, as scipy and ROS) -> rotation
    matrices ``(N, 3, 3)``.

    Each quaternion is normalised (``q`` and ``-q`` are the same rotation: the sign does
    not matter). A zero one, or one whose norm is off 1 by more than ``tolerance``, is a
    :class:`DataError` naming it: ``where(i)`` says where row ``i`` came from
    (``"line 12"``, ``"message 4"``; default ``"row i"``).
    """
    qa = as_float_array(quat, "quaternions", ndim=2, n_cols=4)
    norm = np.linalg.norm(qa, axis=1)
    bad = np.flatnonzero(~(np.abs(norm - 1.0) <= tolerance))
    if bad.size:
        i = int(bad[0])
        at = where(i) if where is not None else f"row {i}"
        shown = ", ".join(f"{v:.6g}" for v in qa[i])
        what = "a zero quaternion" if norm[i] == 0 else f"a quaternion of norm {norm[i]:.6g}"
        more = f" ({bad.size - 1} more)" if bad.size > 1 else ""
        raise DataError(
            f"{at}: {what} (qx, qy, qz, qw = {shown}){more}; an orientation is a unit "
            f"quaternion x, y, z, w (scalar last), norm 1 +- {tolerance:g}"
        )
    return Rotation.from_quat(qa / norm[:, None]).as_matrix()


def angle_between(ra: ArrayLike, rb: ArrayLike) -> FloatArray:
    """The angle (rad) of ``ra^T rb`` for corresponding rotations ``(N, 3, 3)``."""
    a, b = _as_rotations(ra, "rotations"), _as_rotations(rb, "rotations")
    # the relative rotation's magnitude (arccos of the trace loses half the digits
    # near 0, where a good model's errors are)
    return Rotation.from_matrix(np.swapaxes(a, 1, 2) @ b).magnitude()
