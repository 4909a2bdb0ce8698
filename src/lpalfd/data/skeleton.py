"""Project a tracked human skeleton (keypoints) onto lpalfd's human arm model.

The paper's demonstrations come "from a vision-based system, which is then projected
onto a corresponding human skeletal model" (Section 1). A skeleton tracker (MediaPipe
Pose world landmarks, Kinect / Azure Kinect, OpenPose-3D, marker mocap) gives, per
frame, 3-D positions of the shoulder, elbow and wrist of one arm, plus the other
shoulder and the hips, in its own camera frame and units. This module

1. builds the demonstrator's torso frame from the shoulders and the hips (x forward,
   y left, z up: the human model's base frame, docs/ARCHITECTURE.md);
2. expresses the upper-arm and forearm *directions* in it (a right arm is mirrored,
   y -> -y, onto the model's left arm);
3. solves the human model's 4 active joints (shoulder_pitch, shoulder_yaw,
   upper_arm_roll, elbow_flex) in closed form so the model's upper arm and forearm point
   the same way. Only directions are used, so the demonstrator's limb lengths, the
   camera frame and the units do not matter; the wrist path is the model's forward
   kinematics of those angles, i.e. the demonstrated path rescaled to the model's
   0.25 m / 0.25 m arm.

The CSV format (:func:`read_skeleton`): a ``t`` (or ``time``) column (seconds) and three
columns ``<keypoint>_x, <keypoint>_y, <keypoint>_z`` (or ``.x``, `` x``) per keypoint; see docs/demonstrations.md
for the names accepted and how to export each tracker's output.
"""

from __future__ import annotations

import csv
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.data.units import check_units
from lpalfd.exceptions import ConfigError, DataError, LpalfdWarning
from lpalfd.kinematics.arm import Arm

if TYPE_CHECKING:
    from lpalfd.io.tables import Demo

__all__ = [
    "HUMAN_JOINTS",
    "UNITS",
    "SkeletonProjection",
    "joint_angles_from_directions",
    "keypoint_aliases",
    "keypoint_columns",
    "override_hint",
    "project_skeleton",
    "read_skeleton",
    "resolve_keypoints",
    "skeleton_directions",
    "synthetic_skeleton",
    "time_column",
    "write_skeleton_csv",
]

FloatArray = NDArray[np.float64]
Side = Literal["left", "right"]

#: The human model's active joints, in the order of the returned angles.
HUMAN_JOINTS = ("shoulder_pitch", "shoulder_yaw", "upper_arm_roll", "elbow_flex")
#: Length units accepted by ``units=``: the factor to metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
#: The keypoints (roles) of one arm's projection.
ROLES = ("shoulder", "elbow", "wrist", "hand", "other_shoulder", "hips", "left_hip", "right_hip")
_REQUIRED = ("shoulder", "elbow", "wrist", "other_shoulder")
_HIP_ROLES = ("hips", "left_hip", "right_hip")
#: Below this sin(elbow) the forearm is (almost) aligned with the upper arm and the roll
#: is undefined: it is taken from the neighbouring frames instead.
_STRAIGHT = 1e-3


@lru_cache(maxsize=1)
def _human() -> Arm:
    from lpalfd.kinematics.registry import load_arm

    return load_arm("human")


def _norm(name: str) -> str:
    """Normalised keypoint name: lower case, no separators (``Shoulder_Left`` -> ``shoulderleft``)."""
    return "".join(ch for ch in name.lower() if ch.isalnum())


def keypoint_aliases(role: str, arm: Side = "left") -> list[str]:
    """The (normalised) column prefixes accepted for a keypoint role of the given arm.

    The arm-relative names (``shoulder``, ``elbow``, ``wrist``, ``hand``,
    ``other_shoulder``) come first, then the side-named ones of MediaPipe
    (``left_shoulder``), Kinect / Azure Kinect (``shoulder_left``, ``ShoulderLeft``),
    OpenPose (``LShoulder``) and Plug-in Gait markers (``LSHO``, ``LELB``).
    """
    if arm not in ("left", "right"):
        raise ConfigError(f"arm must be 'left' or 'right', got {arm!r}")
    side, other = ("left", "right") if arm == "left" else ("right", "left")

    def sided(word: str, s: str, extra: Sequence[str] = ()) -> list[str]:
        return [f"{s}{word}", f"{word}{s}", f"{s[0]}{word}", *[f"{s[0]}{e}" for e in extra]]

    table = {
        "shoulder": ["shoulder", *sided("shoulder", side, ["sho"])],
        "elbow": ["elbow", *sided("elbow", side, ["elb"])],
        "wrist": ["wrist", *sided("wrist", side, ["wri"])],
        "hand": ["hand", *sided("hand", side, ["fin"])],
        "other_shoulder": ["othershoulder", *sided("shoulder", other, ["sho"])],
        "hips": ["hips", "midhip", "hipcenter", "pelvis", "spinebase", "hip"],
        "left_hip": sided("hip", "left"),
        "right_hip": sided("hip", "right"),
    }
    if role not in table:
        raise ConfigError(f"unknown keypoint role {role!r}; roles: {list(ROLES)}")
    return table[role]


@dataclass
class SkeletonProjection:
    """A skeleton demonstration projected onto the human arm model.

    Attributes
    ----------
    t : ndarray (T,)
        Times (s).
    joints : ndarray (T, 4)
        Human-model joint angles (rad), in :data:`HUMAN_JOINTS` order, within the limits.
    wrist : ndarray (T, 3)
        The model's wrist path (forward kinematics of ``joints``): the demonstrated path
        rescaled to the model's arm, in the model's torso frame (m).
    limb_lengths : ndarray (T, 2)
        The demonstrator's upper-arm and forearm lengths per frame (m, after ``units``).
    arm : str
        Which arm was demonstrated (a right arm is mirrored onto the model's left arm).
    n_clipped : int
        Samples (frame, joint) clipped into the model's limits.
    joint_names : tuple of str
    source : str
        File name or ``""``.
    """

    t: FloatArray
    joints: FloatArray
    wrist: FloatArray
    limb_lengths: FloatArray
    arm: str
    n_clipped: int = 0
    joint_names: tuple[str, ...] = HUMAN_JOINTS
    source: str = ""

    def to_demo(self, name: str | None = None) -> Demo:
        """This projection as a joint-space :class:`lpalfd.io.tables.Demo` (teacher joints)."""
        from lpalfd.io.tables import Demo

        stem = name if name is not None else (Path(self.source).stem or "skeleton")
        return Demo(stem, self.t.copy(), joints=self.joints.copy())


# ---------------------------------------------------------------- the projection
def _unit(v: FloatArray, what: str, t: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    bad = n[..., 0] < 1e-12
    if np.any(bad):
        i = int(np.argmax(bad))
        raise DataError(
            f"degenerate skeleton at frame {i} (t = {t[i]:.6g} s): the {what} has zero "
            "length (two keypoints coincide)"
        )
    return v / n


def joint_angles_from_directions(
    upper: ArrayLike, forearm: ArrayLike, model: Arm | None = None
) -> FloatArray:
    """Human-model angles whose upper arm and forearm point along the given directions.

    Closed form for the chain Ry(pitch) Rz(yaw) Rx(roll), elbow about -z: the upper arm
    is ``u = (cos p cos y, sin y, -sin p cos y)``; the forearm, in the upper-arm frame,
    ``(cos e, -sin e cos r, -sin e sin r)``. Of the two (pitch, yaw, roll) solutions
    the principal one (yaw in [-pi/2, pi/2]) is kept unless the other one (pitch + pi,
    pi - yaw, roll + pi) is nearer to (or inside) the joint limits. Where the roll is
    undefined (straight elbow) or the pitch is (upper arm along +-y) the value of the
    nearest defined frame is used.

    Parameters
    ----------
    upper, forearm : array_like, shape (T, 3)
        Upper-arm (shoulder -> elbow) and forearm (elbow -> wrist) vectors in the model's
        torso frame, any lengths > 0 (left arm).
    model : Arm, optional
        The human model (for the pitch/yaw limits; default ``load_arm("human")``).

    Returns
    -------
    ndarray (T, 4)
        Unclipped angles (rad) in :data:`HUMAN_JOINTS` order.
    """
    u = as_float_array(upper, "upper", ndim=2, n_cols=3)
    f = as_float_array(forearm, "forearm", ndim=2, n_cols=3)
    if u.shape != f.shape:
        raise DataError(f"upper {u.shape} and forearm {f.shape} must have the same shape")
    arm = model if model is not None else _human()
    frames = np.arange(u.shape[0], dtype=float)
    u = _unit(u, "upper arm", frames)
    f = _unit(f, "forearm", frames)
    yaw = np.arcsin(np.clip(u[:, 1], -1.0, 1.0))
    pitch = np.arctan2(-u[:, 2], u[:, 0])
    pitch = _fill_undefined(pitch, np.hypot(u[:, 0], u[:, 2]) < 1e-9)
    q1 = _roll_elbow(pitch, yaw, f)
    # the other solution (same posture): pitch + pi, pi - yaw, roll + pi
    q2 = _roll_elbow(np.angle(np.exp(1j * (pitch + np.pi))), np.pi - yaw, f)
    lo, hi = arm.lower, arm.upper

    def violation(q: FloatArray) -> FloatArray:
        return np.sum(np.maximum(lo - q, 0.0) + np.maximum(q - hi, 0.0), axis=1)

    # keep the principal solution unless the other one is closer to the limits
    alt = violation(q2) < violation(q1) - 1e-12
    return np.where(alt[:, None], q2, q1)


def _roll_elbow(pitch: FloatArray, yaw: FloatArray, f: FloatArray) -> FloatArray:
    """Complete (pitch, yaw) with the roll and elbow that point the forearm along ``f``."""
    # forearm in the frame after pitch and yaw: Rz(yaw)^T Ry(pitch)^T f
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    a = cp * f[:, 0] - sp * f[:, 2]
    b = f[:, 1]
    c = sp * f[:, 0] + cp * f[:, 2]
    lx = cy * a + sy * b
    ly = -sy * a + cy * b
    lz = c
    elbow = np.arccos(np.clip(lx, -1.0, 1.0))
    roll = np.arctan2(-lz, -ly)
    roll = _fill_undefined(roll, np.hypot(ly, lz) < _STRAIGHT)
    return np.column_stack([pitch, yaw, roll, elbow])


def _fill_undefined(values: FloatArray, undefined: NDArray[np.bool_]) -> FloatArray:
    """Replace undefined entries by the nearest defined one (0 if none is defined)."""
    if not undefined.any():
        return values
    good = np.flatnonzero(~undefined)
    if good.size == 0:
        return np.zeros_like(values)
    idx = np.arange(values.size)
    pos = np.clip(np.searchsorted(good, idx), 0, good.size - 1)
    prev = good[np.clip(pos - 1, 0, good.size - 1)]
    nxt = good[pos]
    nearest = np.where(np.abs(idx - prev) <= np.abs(nxt - idx), prev, nxt)
    return np.where(undefined, values[nearest], values)


def skeleton_directions(
    points: Mapping[str, FloatArray], arm: Side, t: FloatArray, up: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """Upper-arm and forearm vectors in the demonstrator's torso frame, mirrored to a left arm.

    ``points`` maps roles (see :data:`ROLES`) to (T, 3) positions in any right-handed
    frame. Torso frame: y from the right to the left shoulder, z the shoulder midpoint
    minus the hip midpoint (or ``up``) made orthogonal to y, x = y x z (forward).
    """
    basis = _torso_basis(points, arm, t, up)
    sh = points["shoulder"]

    def to_torso(v: FloatArray) -> FloatArray:
        out = np.einsum("tij,tj->ti", basis, v)
        if arm == "right":
            out[:, 1] = -out[:, 1]  # mirror the right arm onto the model's left arm
        return out

    return to_torso(points["elbow"] - sh), to_torso(points["wrist"] - points["elbow"])


def _torso_basis(
    points: Mapping[str, FloatArray], arm: Side, t: FloatArray, up: ArrayLike | None
) -> FloatArray:
    """The torso frame's axes (T, 3 axes, 3 coords; rows x, y, z) of :func:`skeleton_directions`."""
    sh, other = points["shoulder"], points["other_shoulder"]
    left, right = (sh, other) if arm == "left" else (other, sh)
    y = _unit(left - right, "shoulder line", t)
    if up is not None:
        upv = np.broadcast_to(as_float_array(up, "up", ndim=1, n_cols=3), y.shape)
    else:
        hips = [points[r] for r in _HIP_ROLES if r in points]
        if not hips:
            raise DataError(
                "the torso frame needs the hips (a 'hips' keypoint or 'left_hip' and "
                "'right_hip') or an 'up' direction"
            )
        upv = 0.5 * (left + right) - np.mean(hips, axis=0)
    z = _unit(upv - np.sum(upv * y, axis=1, keepdims=True) * y, "torso up direction", t)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)  # (T, 3 axes, 3 coords): rows are x, y, z


def hand_pose_demo(
    projection: SkeletonProjection,
    points: Mapping[str, ArrayLike],
    hand_rotations: ArrayLike,
    *,
    up: ArrayLike | None = None,
    name: str | None = None,
) -> Demo:
    """A skeleton demonstration with the hand's orientation (issue 27): a task-space
    :class:`~lpalfd.io.tables.Demo` of the model's wrist path and hand frames.

    ``hand_rotations`` (T, 3, 3): the hand's world frames of the recording (a BVH hand
    joint's, :func:`lpalfd.data.mocap.bvh_keypoints` with ``rotations``; a C3D hand's
    markers, :func:`lpalfd.data.mocap.c3d_hand_frames`), ``points`` the keypoints that
    made ``projection`` (for the torso frame). They are turned into the torso frame (a
    right arm mirrored onto the model's left, as the positions are), then by one constant
    rotation onto the human model's hand frame: the rotation mean of ``R_rec^T R_model``
    over the clip, ``R_model`` the model's hand at the projected arm posture with the
    wrist straight. A recording's hand frame is its skeleton's convention (a rest pose,
    marker placement), not the model's; the constant says the demonstrator's wrist is
    straight on average, so the wrist's motion about it is what the skill reproduces.
    Not in the paper (README "Where we deviate" 24).
    """
    from lpalfd.io.tables import Demo
    from lpalfd.kinematics.registry import full_chain
    from lpalfd.taskspace.rotations import nearest_rotations

    t = projection.t
    pts = {k: as_float_array(v, f"keypoint {k!r}", ndim=2, n_cols=3) for k, v in points.items()}
    r = as_float_array(hand_rotations, "hand_rotations", ndim=3)
    if r.shape != (t.size, 3, 3):
        raise DataError(f"hand_rotations must be ({t.size}, 3, 3), got {r.shape}")
    basis = _torso_basis(pts, projection.arm, t, up)  # type: ignore[arg-type]
    r_t = basis @ r
    if projection.arm == "right":  # the mirror y -> -y, conjugated: still a rotation
        m = np.diag([1.0, -1.0, 1.0])
        r_t = m @ r_t @ m
    full = full_chain("human")
    q7 = np.tile(np.asarray(full.home, float), (t.size, 1))
    q7[:, : projection.joints.shape[1]] = projection.joints
    _, r_model = full.fk_pose(q7)
    offset = nearest_rotations(np.einsum("tba,tbc->ac", r_t, r_model))
    stem = name if name is not None else (Path(projection.source).stem or "skeleton")
    return Demo(stem, t.copy(), points=projection.wrist.copy(), orientations=r_t @ offset)


def _lowpass(data: FloatArray, t: FloatArray, cutoff: float, order: int) -> FloatArray:
    """Zero-phase Butterworth low-pass along the frames (scipy.signal.sosfiltfilt)."""
    from scipy.signal import butter, sosfiltfilt

    if not isinstance(order, (int, np.integer)) or isinstance(order, bool) or order < 1:
        raise ConfigError(f"filter_order must be an integer >= 1, got {order!r}")
    steps = np.diff(t)
    if np.ptp(steps) > 0.05 * np.mean(steps):
        raise DataError(
            f"low-pass filtering needs evenly sampled frames (time steps from "
            f"{steps.min():.4g} to {steps.max():.4g} s); resample or pass lowpass_hz=None"
        )
    fs = 1.0 / float(np.mean(steps))
    if not (np.isfinite(cutoff) and 0 < cutoff < fs / 2):
        raise ConfigError(
            f"lowpass_hz must be in (0, {fs / 2:.4g}) Hz (half the {fs:.4g} Hz frame rate), "
            f"got {cutoff!r}"
        )
    sos = butter(order, cutoff, btype="low", fs=fs, output="sos")
    padlen = 3 * (2 * len(sos) + 1)
    if data.shape[0] <= padlen:
        raise DataError(
            f"low-pass filtering of order {order} needs more than {padlen} frames, got "
            f"{data.shape[0]}"
        )
    return sosfiltfilt(sos, data, axis=0)


def _units_factor(units: str | float) -> float:
    if isinstance(units, str):
        if units not in UNITS:
            raise ConfigError(
                f"units must be one of {sorted(UNITS)} or a factor to metres, got {units!r}"
            )
        return UNITS[units]
    if isinstance(units, bool) or not isinstance(units, (int, float)) or not units > 0:
        raise ConfigError(f"units must be one of {sorted(UNITS)} or a factor > 0, got {units!r}")
    return float(units)


def project_skeleton(
    t: ArrayLike,
    points: Mapping[str, ArrayLike],
    *,
    arm: Side = "left",
    units: str | float = "m",
    lowpass_hz: float | None = None,
    filter_order: int = 4,
    left_handed: bool = False,
    up: ArrayLike | None = None,
    max_length_jump: float = 0.2,
    source: str = "",
) -> SkeletonProjection:
    """Project keypoint trajectories onto the human arm model.

    Parameters
    ----------
    t : array_like (T,)
        Frame times (s), strictly increasing.
    points : mapping role -> array_like (T, 3)
        Keypoint positions in the tracker's frame. Roles: ``shoulder``, ``elbow``,
        ``wrist`` (of the demonstrating arm), ``other_shoulder``, and ``hips`` or
        ``left_hip`` / ``right_hip`` (any of them; averaged), unless ``up`` is given.
        ``hand`` is accepted and ignored (the model's wrist joints are held at 0).
    arm : {"left", "right"}
        The demonstrating arm; a right arm is mirrored onto the model's left arm.
    units : str or float
        Length unit of the positions (:data:`UNITS`) or the factor to metres. The angles
        do not depend on it; it scales ``limb_lengths`` and the unit check.
    lowpass_hz : float, optional
        Cut-off of a zero-phase Butterworth low-pass (``scipy.signal.sosfiltfilt``) applied
        to the keypoints before the projection (a typical value for arm motion: 6 Hz).
        Frames must then be evenly sampled. Default: no filtering.
    filter_order : int
        Order of that filter (default 4; zero-phase doubles the effective order).
    left_handed : bool
        The tracker's frame is left-handed (Unity, some Kinect SDK wrappers): its third
        coordinate is negated first.
    up : array_like (3,), optional
        The demonstrator's up direction in the tracker's frame, replacing the hips.
    max_length_jump : float
        Warn when a limb length changes between consecutive frames by more than this
        fraction of its median (tracking glitches).
    source : str
        Name shown in messages.

    Returns
    -------
    SkeletonProjection

    Raises
    ------
    DataError
        Missing role, NaN keypoint (naming the role and frame), shapes, degenerate frames.
    """
    tt = as_float_array(t, "t", ndim=1, min_rows=2)
    where = f"{source}: " if source else ""
    if np.any(np.diff(tt) <= 0):
        i = int(np.argmax(np.diff(tt) <= 0)) + 1
        raise DataError(
            f"{where}t must increase strictly (frame {i}: t = {tt[i]!r} after {tt[i - 1]!r})"
        )
    if arm not in ("left", "right"):
        raise ConfigError(f"arm must be 'left' or 'right', got {arm!r}")
    unknown = [k for k in points if k not in ROLES]
    if unknown:
        raise DataError(f"{where}unknown keypoint role(s) {unknown}; roles: {list(ROLES)}")
    missing = [r for r in _REQUIRED if r not in points]
    if missing:
        raise DataError(
            f"{where}missing keypoint(s) {missing} of the {arm} arm; roles: {list(ROLES)}"
        )
    scale = _units_factor(units)
    pts: dict[str, FloatArray] = {}
    for role, value in points.items():
        arr = as_float_array(value, f"keypoint {role!r}", ndim=2, n_cols=3, allow_nonfinite=True)
        if arr.shape[0] != tt.size:
            raise DataError(f"{where}keypoint {role!r} has {arr.shape[0]} frames, t has {tt.size}")
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(
                f"{where}keypoint {role!r} is NaN/inf in {int(bad.sum())} frame(s), first at "
                f"frame {i} (t = {tt[i]:.6g} s); drop or interpolate those frames"
            )
        arr = arr * scale
        if left_handed:
            arr[:, 2] = -arr[:, 2]
        pts[role] = arr
    check_units(
        np.column_stack(list(pts.values())),
        [f"{r}_{c}" for r in pts for c in "xyz"],
        "position",
        source=source or "skeleton",
    )
    raw_upper = pts["elbow"] - pts["shoulder"]
    raw_fore = pts["wrist"] - pts["elbow"]
    lengths = np.column_stack([np.linalg.norm(raw_upper, axis=1), np.linalg.norm(raw_fore, axis=1)])
    _warn_length_jumps(lengths, tt, max_length_jump, where)
    if lowpass_hz is not None:
        roles = list(pts)
        stacked = _lowpass(
            np.stack([pts[r] for r in roles], axis=1), tt, float(lowpass_hz), filter_order
        )
        pts = {r: stacked[:, k] for k, r in enumerate(roles)}
    upper, fore = skeleton_directions(pts, arm, tt, up)
    model = _human()
    q = joint_angles_from_directions(upper, fore, model)
    clipped = (q < model.lower) | (q > model.upper)
    n_clipped = int(clipped.sum())
    if n_clipped:
        warnings.warn(
            f"{where}{n_clipped} joint value(s) of the projected skeleton were outside the "
            f"human model's limits and were clipped: "
            + describe_clipping(q, model.lower, model.upper, model.joint_names, tt),
            LpalfdWarning,
            stacklevel=2,
        )
        q = model.clip(q)
    return SkeletonProjection(
        t=tt,
        joints=q,
        wrist=model.fk(q),
        limb_lengths=lengths,
        arm=arm,
        n_clipped=n_clipped,
        source=source,
    )


#: What exceeding each limit of the human model means for the person (the model's ranges
#: are people's: AAOS 1965, see kinematics/models/human.urdf).
_LIMIT_MEANING = {
    ("shoulder_pitch", "upper"): "the upper arm further behind the torso than 60 deg of extension",
    ("shoulder_pitch", "lower"): "the upper arm raised beyond overhead, toward the back",
    ("shoulder_yaw", "upper"): "the upper arm swung further out to its side than the model allows",
    ("shoulder_yaw", "lower"): "the upper arm further across the chest than the model allows",
    ("upper_arm_roll", "upper"): "the upper arm rotated beyond the model's range",
    ("upper_arm_roll", "lower"): "the upper arm rotated beyond the model's range",
    ("elbow_flex", "upper"): "the elbow bent beyond 150 deg",
    ("elbow_flex", "lower"): "the elbow straighter than straight",
}


def _frame_runs(frames: NDArray[np.int64]) -> list[tuple[int, int]]:
    """Consecutive runs ``(first, last)`` of sorted frame indices."""
    if frames.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(frames) > 1)
    starts = np.r_[frames[0], frames[breaks + 1]]
    ends = np.r_[frames[breaks], frames[-1]]
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def describe_clipping(
    q: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    joint_names: Sequence[str],
    t: ArrayLike,
) -> str:
    """Say, per joint, which limit a projected clip exceeds, in which frames, and why.

    The cause is judged from the pattern: most of the clip beyond a limit is a set-up
    error (the wrong ``arm=`` side, a left-handed frame, a wrong ``up``); a few isolated
    frames are tracking glitches; runs of frames are a real posture beyond the model's
    (people's) range, which the transfer then follows only up to the limit.

    Returns
    -------
    str
        One line, e.g. ``"shoulder_pitch above 2.618 rad in frames 120-180 (t 4.00-6.00
        s; 61 frames, worst 2.90 rad): the upper arm further behind the torso ...; ..."``.
    """
    qq = as_float_array(q, "q", ndim=2)
    lo = as_float_array(lower, "lower", ndim=1, n_cols=qq.shape[1])
    hi = as_float_array(upper, "upper", ndim=1, n_cols=qq.shape[1])
    tt = as_float_array(t, "t", ndim=1)
    n = qq.shape[0]
    parts: list[str] = []
    for j, name in enumerate(joint_names[: qq.shape[1]]):
        for side, bad, limit, worst in (
            ("above", qq[:, j] > hi[j], hi[j], np.max(qq[:, j])),
            ("below", qq[:, j] < lo[j], lo[j], np.min(qq[:, j])),
        ):
            frames = np.flatnonzero(bad)
            if frames.size == 0:
                continue
            runs = _frame_runs(frames)
            shown = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:3]) + (
                f" and {len(runs) - 3} more run(s)" if len(runs) > 3 else ""
            )
            if frames.size > 0.5 * n:
                cause = (
                    "most of the clip: probably a set-up error, not the person (check arm= "
                    "the demonstrating side, left_handed=, up=)"
                )
            elif max(b - a + 1 for a, b in runs) <= 2:
                cause = "isolated frames: tracking glitches (gap-fill or filter the recording)"
            else:
                meaning = _LIMIT_MEANING.get(
                    (name, "upper" if side == "above" else "lower"), "beyond the model's range"
                )
                cause = (
                    f"{meaning}: a posture beyond people's usual range, followed up to the limit"
                )
            parts.append(
                f"{name} {side} {limit:.3f} rad in frame(s) {shown} (t {tt[frames[0]]:.2f}-"
                f"{tt[frames[-1]]:.2f} s; {frames.size} frame(s), worst {worst:.2f} rad): {cause}"
            )
    return "; ".join(parts)


def _warn_length_jumps(lengths: FloatArray, t: FloatArray, limit: float, where: str) -> None:
    if not (np.isfinite(limit) and limit > 0):
        raise ConfigError(f"max_length_jump must be > 0, got {limit!r}")
    med = np.median(lengths, axis=0)
    jump = np.abs(np.diff(lengths, axis=0)) / med
    bad = jump > limit
    if bad.any():
        i, j = np.argwhere(bad)[0]
        limb = ("upper arm", "forearm")[j]
        warnings.warn(
            f"{where}limb lengths jump by more than {limit:.0%} between frames in "
            f"{int(bad.any(axis=1).sum())} place(s), first at t = {t[i + 1]:.6g} s ({limb} "
            f"{lengths[i, j]:.4g} -> {lengths[i + 1, j]:.4g}, median {med[j]:.4g}): tracking "
            "glitches? check those frames or low-pass the keypoints (lowpass_hz)",
            LpalfdWarning,
            stacklevel=3,
        )


# ------------------------------------------------------------------- CSV files
def _read_csv(path: Path) -> tuple[list[str], FloatArray, list[int]]:
    """Header and numbers of a CSV; empty / ``nan`` cells become NaN (reported later)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise DataError(f"{path} is not a text (CSV) file") from None
    header: list[str] | None = None
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in next(csv.reader([raw]))]
        if header is None:
            header = cells
            dup = sorted({c for c in cells if cells.count(c) > 1})
            if dup:
                raise DataError(f"{path}: line {lineno}: duplicated column names {dup}")
            continue
        if len(cells) != len(header):
            raise DataError(
                f"{path}: line {lineno}: {len(cells)} cells, the header has {len(header)}"
            )
        row = []
        for name, cell in zip(header, cells, strict=True):
            try:
                row.append(float(cell) if cell else np.nan)
            except ValueError:
                raise DataError(
                    f"{path}: line {lineno}: column {name!r}: {cell!r} is not a number"
                ) from None
        rows.append(row)
        lines.append(lineno)
    if header is None:
        raise DataError(f"{path}: empty skeleton file (no header row)")
    return header, np.asarray(rows, dtype=float).reshape(len(rows), len(header)), lines


#: Time column names of a skeleton CSV, in order of preference (case ignored).
TIME_COLUMNS = ("t", "time")
#: A trailing word of keypoint column prefixes that is not part of the name
#: (``Hand_L_pos.x`` of a third party's export of the Bandai Namco dataset).
_POSITION_SUFFIXES = ("position", "pos")


def keypoint_columns(columns: Sequence[str]) -> dict[str, tuple[int, int, int]]:
    """Normalised keypoint name -> indices of its x, y, z columns.

    Accepted spellings (case ignored): ``<name>_x``, ``<name>.x``, ``<name> x``; a
    trailing ``_pos`` / ``_position`` of the name is optional (``Hand_L_pos.x`` is
    keypoint ``Hand_L``, and ``Hand_L_pos``).
    """
    idx = {c.lower(): i for i, c in enumerate(columns)}
    out: dict[str, tuple[int, int, int]] = {}
    short: dict[str, tuple[int, int, int]] = {}
    for c in columns:
        low = c.lower()
        for sep in ("_", ".", " "):
            if low.endswith(f"{sep}x"):
                stem = low[:-2]
                keys = [f"{stem}{sep}{a}" for a in "xyz"]
                if all(k in idx for k in keys):
                    key = _norm(stem)
                    cols = (idx[keys[0]], idx[keys[1]], idx[keys[2]])
                    out[key] = cols
                    for suffix in _POSITION_SUFFIXES:
                        if key.endswith(suffix) and len(key) > len(suffix):
                            short.setdefault(key[: -len(suffix)], cols)
                            break
    # a column really named like the short form wins over the stripped one
    return short | out


#: How a user names the file's keypoint / BVH joint / C3D marker of a role: the
#: ``robot.toml [demonstrations]`` key (also the Python keyword) and the ``lpalfd fit``
#: / ``transfer`` flag.
NAME_OVERRIDES = {
    "keypoint": ("keypoints", "--keypoint"),
    "joint": ("joints", "--bvh-joint"),
    "marker": ("markers", "--marker"),
}


def override_hint(what: str, role: str) -> str:
    """How to name ``role``'s ``what`` (keypoint, joint, marker): flag, robot.toml, Python."""
    key, flag = NAME_OVERRIDES[what]
    return (
        f"name it with {flag} {role}=<name> (lpalfd fit / transfer), robot.toml "
        f"[demonstrations] {key} = {{ {role} = \"<name>\" }}, or {key}={{{role!r}: '<name>'}} "
        "in Python"
    )


def _found(available: Mapping[str, tuple[int, int, int]]) -> list[str]:
    """The keypoints found, once each (the shortest of the names of the same columns)."""
    best: dict[tuple[int, int, int], str] = {}
    for name, cols in available.items():
        if cols not in best or len(name) < len(best[cols]):
            best[cols] = name
    return sorted(best.values())


def time_column(columns: Sequence[str]) -> int | None:
    """Index of the time column (:data:`TIME_COLUMNS`, case ignored), or None."""
    lower = [c.strip().lower() for c in columns]
    for name in TIME_COLUMNS:
        if name in lower:
            return lower.index(name)
    return None


def resolve_keypoints(
    columns: Sequence[str],
    arm: Side,
    keypoints: Mapping[str, str | Sequence[str]] | None = None,
    *,
    source: str = "",
) -> dict[str, list[tuple[int, int, int]]]:
    """Which columns hold each role: role -> list of (x, y, z) column indices (averaged)."""
    available = keypoint_columns(columns)
    chosen: dict[str, list[tuple[int, int, int]]] = {}
    given = dict(keypoints or {})
    bad_roles = [r for r in given if r not in ROLES]
    if bad_roles:
        raise ConfigError(
            f"unknown keypoint role(s) {bad_roles} in keypoints; roles: {list(ROLES)}"
        )
    where = f"{source}: " if source else ""
    for role in ROLES:
        if role in given:
            names = [given[role]] if isinstance(given[role], str) else list(given[role])
            cols = []
            for n in names:
                if _norm(n) not in available:
                    raise DataError(
                        f"{where}no columns {n}_x, {n}_y, {n}_z for the keypoint {role!r}; "
                        f"{override_hint('keypoint', role)}; keypoints found: "
                        f"{_found(available)}"
                    )
                cols.append(available[_norm(n)])
            chosen[role] = cols
            continue
        for alias in keypoint_aliases(role, arm):
            if alias in available:
                chosen[role] = [available[alias]]
                break
    missing = [r for r in _REQUIRED if r not in chosen]
    if missing:
        role = missing[0]
        names = ", ".join(keypoint_aliases(role, arm)[:3])
        raise DataError(
            f"{where}missing keypoint column(s) for {role!r} of the {arm} arm: expected "
            f"<name>_x, <name>_y, <name>_z with <name> one of {names}, ...; "
            f"{override_hint('keypoint', role)}; keypoints found: {_found(available)}"
        )
    if "hips" in chosen and ("left_hip" in chosen or "right_hip" in chosen):
        del chosen["hips"]  # both hips define the midpoint better than a pelvis point
    return chosen


def read_skeleton(
    path: str | os.PathLike[str],
    *,
    arm: Side = "left",
    keypoints: Mapping[str, str | Sequence[str]] | None = None,
    missing: Literal["error", "interpolate"] = "error",
    **options,
) -> SkeletonProjection:
    """Read a skeleton CSV and project it onto the human model (:func:`project_skeleton`).

    Parameters
    ----------
    path : path-like
        CSV with a ``t`` or ``time`` column (s) and ``<keypoint>_x, _y, _z`` columns
        (or ``<keypoint>.x``, ``<keypoint> X``, ``<keypoint>_pos.x``: see
        :func:`keypoint_columns`). Keypoint names are matched case-insensitively, ignoring ``_``/``-``/spaces, against
        :func:`keypoint_aliases` (``shoulder``/``left_shoulder``/``shoulder_left``/
        ``LShoulder``/``LSHO``, ...). Other columns are ignored.
    arm : {"left", "right"}
    keypoints : mapping role -> name or list of names, optional
        Explicit column prefixes per role; a list is averaged (e.g. the wrist as the
        mean of two markers: ``{"wrist": ["LWRA", "LWRB"]}``).
    missing : {"error", "interpolate"}
        Frames with an empty/NaN keypoint: a ``DataError`` naming the line and column,
        or linear interpolation over time from the valid frames (with a warning;
        leading/trailing invalid frames are dropped).
    **options
        ``units``, ``lowpass_hz``, ``filter_order``, ``left_handed``, ``up``,
        ``max_length_jump`` of :func:`project_skeleton`.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"skeleton file not found: {p}")
    columns, data, lines = _read_csv(p)
    it = time_column(columns)
    if it is None:
        raise DataError(
            f"{p}: missing the time column 't' or 'time' (seconds); columns: {columns[:20]}"
        )
    if data.shape[0] < 4:
        raise DataError(f"{p}: {data.shape[0]} frame(s), need at least 4")
    t = data[:, it]
    if not np.isfinite(t).all():
        i = int(np.argmax(~np.isfinite(t)))
        raise DataError(f"{p}: line {lines[i]}: the time column {columns[it]!r} is empty or NaN")
    chosen = resolve_keypoints(columns, arm, keypoints, source=str(p))
    points = {
        role: np.mean([data[:, list(ix)] for ix in idxs], axis=0) for role, idxs in chosen.items()
    }
    if missing not in ("error", "interpolate"):
        raise ConfigError(f"missing must be 'error' or 'interpolate', got {missing!r}")
    bad = np.zeros(t.size, dtype=bool)
    for role, arr in points.items():
        rows = ~np.isfinite(arr).all(axis=1)
        if rows.any() and missing == "error":
            i = int(np.argmax(rows))
            cols = [columns[c] for ix in chosen[role] for c in ix if not np.isfinite(data[i, c])]
            raise DataError(
                f"{p}: line {lines[i]}: keypoint {role!r} is empty/NaN ({', '.join(cols)}); "
                f"{int(rows.sum())} such frame(s): fix them or pass missing='interpolate'"
            )
        bad |= rows
    if bad.any():
        good = np.flatnonzero(~bad)
        if good.size < 4:
            raise DataError(f"{p}: only {good.size} frame(s) have all keypoints, need at least 4")
        keep = slice(good[0], good[-1] + 1)
        warnings.warn(
            f"{p}: {int(bad.sum())} frame(s) with missing keypoints interpolated or dropped",
            LpalfdWarning,
            stacklevel=2,
        )
        t_all = t
        t = t_all[keep]
        points = {
            r: np.column_stack([np.interp(t, t_all[good], a[good, k]) for k in range(3)])
            for r, a in points.items()
        }
    return project_skeleton(t, points, arm=arm, source=str(p), **options)


def write_skeleton_csv(
    path: str | os.PathLike[str], t: ArrayLike, points: Mapping[str, ArrayLike]
) -> Path:
    """Write keypoints as a skeleton CSV (``t``, then ``<name>_x, _y, _z`` per keypoint)."""
    from lpalfd.io.tables import write_csv

    tt = as_float_array(t, "t", ndim=1)
    names = list(points)
    cols = ["t", *[f"{n}_{a}" for n in names for a in "xyz"]]
    arrays = [as_float_array(points[n], n, ndim=2, n_cols=3, allow_nonfinite=True) for n in names]
    return write_csv(path, cols, np.column_stack([tt, *arrays]))


def synthetic_skeleton(
    q: ArrayLike,
    *,
    upper_length: float = 0.25,
    forearm_length: float = 0.25,
    arm: Side = "left",
    shoulder_width: float = 0.4,
    torso_length: float = 0.5,
) -> dict[str, FloatArray]:
    """Keypoints of a demonstrator moving like the human model's joint trajectory ``q``.

    For tests and examples: the skeleton (torso frame, metres) whose projection gives
    back ``q`` (within the limits). A right arm is the mirror image (y -> -y).

    Returns
    -------
    dict role -> ndarray (T, 3)
        ``shoulder``, ``elbow``, ``wrist``, ``hand``, ``other_shoulder``, ``left_hip``,
        ``right_hip``.
    """
    model = _human()
    qq = as_float_array(q, "q", ndim=2, n_cols=4)
    pts = model.link_positions(qq)  # (T, 5, 3): joint origins, then the wrist
    sh_model = pts[:, 0]
    ua = (pts[:, 3] - sh_model) / 0.25
    fa = (pts[:, 4] - pts[:, 3]) / 0.25
    half = shoulder_width / 2
    shoulder = np.tile([0.0, half, 0.0], (qq.shape[0], 1))
    elbow = shoulder + upper_length * ua
    wrist = elbow + forearm_length * fa
    hand = wrist + 0.08 * fa
    out = {
        "shoulder": shoulder,
        "elbow": elbow,
        "wrist": wrist,
        "hand": hand,
        "other_shoulder": np.tile([0.0, -half, 0.0], (qq.shape[0], 1)),
        "left_hip": np.tile([0.0, half / 2, -torso_length], (qq.shape[0], 1)),
        "right_hip": np.tile([0.0, -half / 2, -torso_length], (qq.shape[0], 1)),
    }
    if arm == "right":
        out = {k: v * [1.0, -1.0, 1.0] for k, v in out.items()}
        out["left_hip"], out["right_hip"] = out["right_hip"], out["left_hip"]
    elif arm != "left":
        raise ConfigError(f"arm must be 'left' or 'right', got {arm!r}")
    return out
