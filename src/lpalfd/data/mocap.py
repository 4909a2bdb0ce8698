"""Motion-capture files: BVH (skeleton animation) and C3D (markers), read as skeletons.

Both go through maintained libraries (``bvhio`` for BVH, ``ezc3d`` for C3D): the arm's
joints or markers, chosen by name, give per-frame world positions of the shoulder,
elbow, wrist, the other shoulder and the hips, which are then projected onto the human
arm model exactly like a skeleton CSV (:func:`lpalfd.data.skeleton.project_skeleton`).

BVH joint names (defaults, matched case-insensitively, ignoring a ``namespace:``
prefix and ``_``/``-``): the shoulder is the *upper-arm* joint (``LeftArm`` in CMU and
Mixamo files, ``LeftUpperArm`` (Xsens), ``lShldr`` (Poser/DAZ)); ``LeftShoulder`` is
the clavicle there and is only used when none of those exist. C3D marker names: the
Plug-in Gait set (``LSHO``, ``LELB``, wrist = mean of ``LWRA``/``LWRB``, ``RSHO``,
hips = ``LASI``/``LPSI`` and ``RASI``/``RPSI``), then the skeleton CSV names.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd.data.skeleton import (
    ROLES,
    Side,
    SkeletonProjection,
    _norm,
    keypoint_aliases,
    override_hint,
    project_skeleton,
)
from lpalfd.exceptions import ConfigError, DataError, FileFormatError

__all__ = [
    "bvh_joint_names",
    "bvh_keypoints",
    "c3d_hand_frames",
    "c3d_hand_marker_names",
    "c3d_keypoints",
    "c3d_marker_names",
    "read_bvh",
    "read_c3d",
]

FloatArray = NDArray[np.float64]
Spec = str | Sequence[str]


def _sided(arm: Side) -> tuple[str, str]:
    if arm not in ("left", "right"):
        raise ConfigError(f"arm must be 'left' or 'right', got {arm!r}")
    return ("Left", "Right") if arm == "left" else ("Right", "Left")


def bvh_joint_names(arm: Side = "left") -> dict[str, list[str]]:
    """Default BVH joint names per role (first one present wins)."""
    s, o = _sided(arm)
    ls, lo = s[0].lower(), o[0].lower()

    def arm_names(side: str, low: str) -> list[str]:
        return [f"{side}Arm", f"{side}UpperArm", f"{low}Shldr", f"{side}Shoulder"]

    return {
        "shoulder": arm_names(s, ls),
        "elbow": [f"{s}ForeArm", f"{s}LowerArm", f"{ls}ForeArm", f"{s}Elbow"],
        "wrist": [f"{s}Hand", f"{ls}Hand", f"{s}Wrist"],
        "other_shoulder": arm_names(o, lo),
        "left_hip": ["LeftUpLeg", "LeftUpperLeg", "lThigh", "LeftHip"],
        "right_hip": ["RightUpLeg", "RightUpperLeg", "rThigh", "RightHip"],
        "hips": ["Hips", "Pelvis", "hip"],
    }


def c3d_marker_names(arm: Side = "left") -> dict[str, list[Spec]]:
    """Default C3D markers per role: alternatives, each a name or names to average."""
    s, o = (c[0] for c in _sided(arm))
    return {
        "shoulder": [f"{s}SHO"],
        "elbow": [f"{s}ELB"],
        "wrist": [(f"{s}WRA", f"{s}WRB"), f"{s}WRA", f"{s}WRB", f"{s}WRI"],
        "hand": [f"{s}FIN"],
        "other_shoulder": [f"{o}SHO"],
        "left_hip": [("LASI", "LPSI"), "LASI"],
        "right_hip": [("RASI", "RPSI"), "RASI"],
    }


def _name_key(name: str) -> str:
    return _norm(name.rsplit(":", 1)[-1])


def _choose(
    available: Sequence[str],
    arm: Side,
    defaults: Mapping[str, Sequence[Spec]],
    given: Mapping[str, Spec] | None,
    what: str,
    source: Path,
) -> dict[str, list[int]]:
    """Role -> indices (into ``available``) of the names to average."""
    index: dict[str, int] = {}
    for i, n in enumerate(available):
        index.setdefault(_name_key(n), i)
    given = dict(given or {})
    unknown = [r for r in given if r not in ROLES]
    if unknown:
        raise ConfigError(f"unknown role(s) {unknown}; roles: {list(ROLES)}")
    out: dict[str, list[int]] = {}
    for role in ROLES:
        if role in given:
            names = [given[role]] if isinstance(given[role], str) else list(given[role])
            absent = [n for n in names if _name_key(n) not in index]
            if absent:
                raise DataError(
                    f"{source}: no {what} {absent} for {role!r}; {override_hint(what, role)}; "
                    f"{what}s: {list(available)[:40]}"
                )
            out[role] = [index[_name_key(n)] for n in names]
            continue
        alternatives = [*defaults.get(role, []), *keypoint_aliases(role, arm)]
        for alt in alternatives:
            names = [alt] if isinstance(alt, str) else list(alt)
            if all(_name_key(n) in index for n in names):
                out[role] = [index[_name_key(n)] for n in names]
                break
    missing = [r for r in ("shoulder", "elbow", "wrist", "other_shoulder") if r not in out]
    if missing:
        role = missing[0]
        tried = [a if isinstance(a, str) else "+".join(a) for a in defaults.get(role, [])]
        raise DataError(
            f"{source}: no {what} for {role!r} of the {arm} arm (tried {tried}); "
            f"{override_hint(what, role)}; {what}s in the file: {list(available)[:40]}"
        )
    if "hips" in out and ("left_hip" in out or "right_hip" in out):
        del out["hips"]
    return out


# ------------------------------------------------------------------------ BVH
#: |coordinate| or |angle| beyond this in a motion-capture file is a damaged sample (1 km
#: in millimetres, 10 km in centimetres, 10^6 degrees).
MAX_MOCAP_VALUE = 1e6
#: The channels bvhio reads (case-sensitive); any other is skipped by bvhio without
#: consuming its value, which shifts every later column of the row.
BVH_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


class _BvhScan:
    """What :func:`_scan_bvh` found: the motion's frame count, frame time and channels."""

    def __init__(self, n_frames: int, frame_time: float, n_channels: int, n_joints: int):
        self.n_frames = n_frames
        self.frame_time = frame_time
        self.n_channels = n_channels
        self.n_joints = n_joints


def _scan_bvh(p: Path) -> _BvhScan:
    """Check a BVH file's structure and size before bvhio reads it.

    bvhio loops forever at an unexpected end of file (an empty file, a hierarchy
    without MOTION, fewer rows than ``Frames:``), skips unknown channels without
    consuming their value, ignores rows past ``Frames:`` and extra values in a row, and
    keeps ~100 bytes per value: every one of those is refused here, with the line, in
    one pass that stops at the first problem and never reads more than
    ``Frames: x channels`` values (bounded by :data:`~lpalfd.io.limits.MAX_BVH_VALUES`).
    The file is decoded like bvhio opens it (the locale's encoding).
    """
    from lpalfd.io.limits import (
        MAX_BVH_DEPTH,
        MAX_BVH_JOINTS,
        MAX_BVH_VALUES,
        MAX_TEXT_FILE_BYTES,
        check_file_size,
        check_memory,
        check_size,
    )

    check_file_size(p, "BVH file", maximum=MAX_TEXT_FILE_BYTES)

    def bad(lineno: int, why: str) -> FileFormatError:
        where = f"line {lineno}: " if lineno else ""
        return FileFormatError(f"{p}: not a valid BVH file: {where}{why}")

    def numbers(toks: list[str], lineno: int, what: str) -> list[float]:
        try:
            if any(not t.isascii() or "_" in t for t in toks):
                raise ValueError
            values = [float(t) for t in toks]
        except ValueError:
            raise bad(lineno, f"{what} must be numbers, got {' '.join(toks)[:60]!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise bad(lineno, f"{what} must be finite, got {' '.join(toks)[:60]!r}")
        if any(abs(v) > MAX_MOCAP_VALUE for v in values):
            big = next(t for t, v in zip(toks, values, strict=True) if abs(v) > MAX_MOCAP_VALUE)
            raise bad(lineno, f"{what}: {big} is beyond +-{MAX_MOCAP_VALUE:g} (a damaged value)")
        return values

    try:
        fh = open(p)  # the locale's encoding, as bvhio opens it; closed below
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot read the BVH file ({exc.strerror})") from None
    with fh:
        lineno = 0

        def nxt(expect: str) -> list[str]:
            nonlocal lineno
            while True:
                line = fh.readline()
                if not line:
                    if not lineno:
                        raise bad(0, "the file is empty")
                    raise bad(0, f"the file ends where {expect} was expected (line {lineno})")
                lineno += 1
                toks = line.split()
                if toks:
                    return toks

        try:
            toks = nxt("HIERARCHY")
            if toks != ["HIERARCHY"]:
                raise bad(lineno, f"the first line must be HIERARCHY, got {toks[0][:40]!r}")
            toks = nxt("ROOT")
            if toks[0] != "ROOT" or len(toks) < 2:
                raise bad(lineno, "the hierarchy must start with 'ROOT <name>'")
            n_channels, n_joints, depth = 0, 0, 0
            # one joint per loop: its '{', OFFSET, CHANNELS, then children / End Site / '}'
            while True:
                n_joints += 1
                depth += 1
                check_size(n_joints, f"{p}: the number of BVH joints", maximum=MAX_BVH_JOINTS)
                if depth > MAX_BVH_DEPTH:
                    raise FileFormatError(
                        f"{p}: the BVH hierarchy is nested deeper than the limit of "
                        f"{MAX_BVH_DEPTH} joints (line {lineno})"
                    )
                if nxt("'{'") != ["{"]:
                    raise bad(lineno, "a joint must open with '{' on its own line")
                toks = nxt("OFFSET")
                if toks[0] != "OFFSET" or len(toks) != 4:
                    raise bad(lineno, "expected 'OFFSET x y z'")
                numbers(toks[1:], lineno, "OFFSET")
                toks = nxt("CHANNELS")
                if toks[0] != "CHANNELS" or len(toks) < 2:
                    raise bad(lineno, "expected 'CHANNELS <count> <names>'")
                count = int(toks[1]) if toks[1].isascii() and toks[1].isdigit() else -1
                if count != len(toks) - 2:
                    raise bad(lineno, f"CHANNELS {toks[1]!r} but {len(toks) - 2} names")
                unknown = [c for c in toks[2:] if c not in BVH_CHANNELS]
                if unknown:
                    raise bad(
                        lineno, f"unknown channel {unknown[0]!r}; channels: {list(BVH_CHANNELS)}"
                    )
                n_channels += count
                # children, End Sites and closing braces until this joint's level is left
                while True:
                    toks = nxt("'}'")
                    if toks[0] == "JOINT":
                        if len(toks) < 2:
                            raise bad(lineno, "expected 'JOINT <name>'")
                        break  # the child is read by the outer loop
                    if toks[0] == "End":
                        if nxt("'{'") != ["{"]:
                            raise bad(lineno, "an End Site must open with '{'")
                        toks = nxt("OFFSET")
                        if toks[0] != "OFFSET" or len(toks) != 4:
                            raise bad(lineno, "expected 'OFFSET x y z' in the End Site")
                        numbers(toks[1:], lineno, "OFFSET")
                        if nxt("'}'") != ["}"]:
                            raise bad(lineno, "an End Site must close with '}'")
                        continue
                    if toks == ["}"]:
                        depth -= 1
                        if depth == 0:
                            break
                        continue
                    raise bad(lineno, f"expected JOINT, End Site or '}}', got {toks[0][:40]!r}")
                if depth == 0:
                    break
            if nxt("MOTION") != ["MOTION"]:
                raise bad(lineno, "the hierarchy must be followed by MOTION")
            toks = nxt("Frames:")
            if toks[0] != "Frames:" or len(toks) != 2:
                raise bad(lineno, "expected 'Frames: <count>' after MOTION")
            if not (toks[1].isascii() and toks[1].isdigit()):
                raise bad(lineno, f"Frames: must be a whole number, got {toks[1][:40]!r}")
            n_frames = int(toks[1])
            if n_frames < 2:
                raise bad(lineno, f"Frames: {n_frames}; a demonstration needs at least 2 frames")
            check_size(
                n_frames * max(n_channels, 1),
                f"{p}: the BVH motion (Frames: {n_frames} x {n_channels} channels)",
                maximum=MAX_BVH_VALUES,
                unit="values",
            )
            # bvhio keeps a pose object per joint and frame (~300 bytes, measured)
            check_memory(n_frames * n_joints * 400.0, f"reading the BVH file {p}")
            toks = nxt("Frame Time:")
            if toks[:2] != ["Frame", "Time:"] or len(toks) != 3:
                raise bad(lineno, "expected 'Frame Time: <seconds>' after Frames:")
            (frame_time,) = numbers(toks[2:], lineno, "Frame Time:")
            if not frame_time > 0:
                raise bad(lineno, f"Frame Time: {toks[2]} s must be > 0")
            rows = 0
            for line in fh:
                lineno += 1
                toks = line.split()
                if not toks:
                    continue
                rows += 1
                if rows > n_frames:
                    raise bad(lineno, f"more motion rows than 'Frames: {n_frames}'")
                if len(toks) != n_channels:
                    raise bad(
                        lineno, f"frame {rows - 1} has {len(toks)} values, the hierarchy has "
                        f"{n_channels} channels"
                    )  # fmt: skip
                numbers(toks, lineno, f"frame {rows - 1}'s values")
            if rows < n_frames:
                raise bad(
                    0, f"'Frames: {n_frames}' but the file has {rows} motion rows (truncated?)"
                )
        except UnicodeDecodeError as exc:
            raise bad(lineno + 1, f"not a text file in the {exc.encoding} encoding") from None
    return _BvhScan(n_frames, frame_time, n_channels, n_joints)


def _quat_rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Rotate vectors ``v`` (F, 3) by unit quaternions ``q`` (F, 4) as (w, x, y, z)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.column_stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def bvh_keypoints(
    path: str | os.PathLike[str],
    *,
    arm: Side = "left",
    joints: Mapping[str, Spec] | None = None,
    rotations: bool = False,
) -> Any:
    """Per-frame world positions of the arm's BVH joints (``rotations``: and their world
    orientations, e.g. the hand's).

    Parameters
    ----------
    path : path-like
        A BVH file (read with ``bvhio.readAsBvh``).
    arm : {"left", "right"}
    joints : mapping role -> joint name (or names to average), optional
        Overrides :func:`bvh_joint_names`.
    rotations : bool
        Also return each role's world orientation (issue 27: the ``"wrist"`` role's is
        the hand's frame): the product of the channel rotations down the chain, as the
        positions are composed (equal to bvhio's ``RotationWorld``; BVH joints have no
        rest rotation). A role averaged over several joints has no one orientation and
        is left out.

    Returns
    -------
    t : ndarray (F,)
        ``frame * Frame Time`` (s).
    points : dict role -> ndarray (F, 3)
        World positions in the file's units and frame.
    frames : dict role -> ndarray (F, 3, 3)
        Only with ``rotations``: world rotation matrices (columns: the joint's axes in
        the file's frame).
    """
    try:
        import bvhio
    except ImportError:
        raise ConfigError("reading BVH files needs bvhio (pip install bvhio)") from None
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"BVH file not found: {p}")
    scan = _scan_bvh(p)  # bvhio hangs or reads garbage on a damaged file
    try:
        bvh = bvhio.readAsBvh(str(p))
    except (SyntaxError, ValueError, IndexError) as exc:
        raise FileFormatError(f"{p}: not a valid BVH file: {exc}") from None
    parent: dict[int, int] = {}
    nodes: list[Any] = []

    def walk(node: Any, up: int) -> None:
        nodes.append(node)
        me = len(nodes) - 1
        parent[me] = up
        for child in node.Children:
            walk(child, me)

    walk(bvh.Root, -1)
    names = [n.Name for n in nodes]
    chosen = _choose(names, arm, bvh_joint_names(arm), joints, "joint", p)
    n_frames = int(bvh.FrameCount)
    if n_frames != scan.n_frames or any(len(n.Keyframes) != n_frames for n in nodes):
        raise FileFormatError(f"{p}: the BVH motion has {n_frames} frames but incomplete data")
    # world pose of every joint on the chosen chains: world = parent o T(pos) R(rot)
    cache: dict[int, tuple[FloatArray, FloatArray]] = {}

    def world(i: int) -> tuple[FloatArray, FloatArray]:
        if i in cache:
            return cache[i]
        keys = nodes[i].Keyframes
        pos = np.array([[k.Position.x, k.Position.y, k.Position.z] for k in keys], dtype=float)
        rot = np.array([[k.Rotation.w, k.Rotation.x, k.Rotation.y, k.Rotation.z] for k in keys])
        if parent[i] >= 0:
            ppos, prot = world(parent[i])
            pos = ppos + _quat_rotate(prot, pos)
            rot = _quat_mul(prot, rot)
        cache[i] = (pos, rot)
        return cache[i]

    points = {role: np.mean([world(i)[0] for i in idx], axis=0) for role, idx in chosen.items()}
    t = np.arange(n_frames) * float(bvh.FrameTime)
    if not rotations:
        return t, points
    from scipy.spatial.transform import Rotation

    frames = {  # the chain's quaternions are (w, x, y, z); scipy's (x, y, z, w)
        role: Rotation.from_quat(world(idx[0])[1][:, [1, 2, 3, 0]]).as_matrix()
        for role, idx in chosen.items()
        if len(idx) == 1
    }
    return t, points, frames


def read_bvh(
    path: str | os.PathLike[str],
    *,
    arm: Side = "left",
    joints: Mapping[str, Spec] | None = None,
    units: str | float = "cm",
    **options: Any,
) -> SkeletonProjection:
    """Read a BVH file's arm motion and project it onto the human model.

    ``units`` is the BVH length unit (default ``"cm"``, as Mixamo and most suits
    write; the angles do not depend on it). Other keywords go to
    :func:`lpalfd.data.skeleton.project_skeleton` (``lowpass_hz``, ...).
    """
    t, points = bvh_keypoints(path, arm=arm, joints=joints)
    return project_skeleton(t, points, arm=arm, units=units, source=str(path), **options)


# ------------------------------------------------------------------------ C3D
_C3D_UNITS = {"mm": "mm", "cm": "cm", "m": "m", "in": "in"}


def _c3d_header_frames(p: Path) -> int | None:
    """The frame count the C3D header declares (None when it cannot say).

    ezc3d reads a truncated file without a word, shortening its own header to the
    frames it found: the raw header (words 4-5: first and last frame, 16-bit, in the
    byte order of the processor type stored in the parameter section) still tells.
    A count at the 16-bit maximum is a saturated field (longer trials keep it in the
    parameters): not checked.
    """
    import struct

    try:
        with open(p, "rb") as fh:
            head = fh.read(512)
            param_block = head[0] if head else 0
            if len(head) < 10 or param_block < 2:
                return None
            fh.seek((param_block - 1) * 512 + 3)
            proc = fh.read(1)
    except OSError:
        return None
    order = ">" if proc == bytes([86]) else "<"  # 84 Intel, 85 DEC: little-endian words
    first, last = struct.unpack(order + "2H", head[6:10])
    if last == 0xFFFF or last < first:
        return None
    return last - first + 1


def _c3d_markers(p: Path) -> tuple[list[str], FloatArray, FloatArray, str]:
    """A C3D file's marker labels, positions ``(3, n_markers, F)`` (NaN where invalid),
    times ``(F,)`` and units."""
    try:
        import ezc3d
    except ImportError:
        raise ConfigError("reading C3D files needs ezc3d (pip install ezc3d)") from None
    if not p.is_file():
        raise FileNotFoundError(f"C3D file not found: {p}")
    from lpalfd.io.limits import MAX_C3D_BYTES, check_file_size, check_memory

    size = check_file_size(p, "C3D file", maximum=MAX_C3D_BYTES)
    check_memory(10.0 * size, f"reading the C3D file {p}")  # ~9x the file, measured
    try:
        c3d = ezc3d.c3d(str(p))
    except Exception as exc:  # ezc3d raises plain RuntimeError/IOError on bad files
        raise FileFormatError(f"{p}: not a readable C3D file: {exc}") from None
    point_params = c3d["parameters"]["POINT"]
    labels = [str(s).strip() for s in point_params["LABELS"]["value"]]
    data = np.asarray(c3d["data"]["points"], dtype=float)  # (4, n_markers, n_frames)
    declared = _c3d_header_frames(p)
    # fewer only: a writer that wraps the 16-bit field (> 65535 frames) declares fewer
    if declared is not None and data.shape[2] < declared:
        raise FileFormatError(
            f"{p}: the C3D header declares {declared} frames but the file holds "
            f"{data.shape[2]} (truncated?)"
        )
    if data.shape[2] < 2:
        raise FileFormatError(
            f"{p}: the C3D file has {data.shape[2]} frame(s); a demonstration needs at least 2"
        )
    residuals = c3d["data"]["meta_points"]["residuals"]
    xyz = data[:3].copy()
    if residuals.size:
        xyz[:, np.asarray(residuals)[0] < 0] = np.nan  # C3D: a negative residual = invalid
    rate = float(c3d["header"]["points"]["frame_rate"])
    if not rate > 0:
        raise FileFormatError(f"{p}: the C3D point rate is {rate!r}")
    first = int(c3d["header"]["points"]["first_frame"])
    t = (first + np.arange(xyz.shape[2])) / rate
    unit_values = list(point_params.get("UNITS", {}).get("value", []))
    unit = str(unit_values[0]).strip().lower() if unit_values else "mm"
    if unit not in _C3D_UNITS:
        raise FileFormatError(
            f"{p}: unknown POINT:UNITS {unit!r}; expected one of {list(_C3D_UNITS)}"
        )
    return labels, xyz, t, unit


def _check_damaged(p: Path, xyz: FloatArray, labels: Sequence[str], used: Sequence[int]) -> None:
    with np.errstate(invalid="ignore"):
        big = np.abs(xyz[:, used]) > MAX_MOCAP_VALUE
    if big.any():
        # a damaged sample (1e30) was clipped as a "tracking glitch" by the projection
        _axis, m, f = (int(v) for v in np.argwhere(big)[0])
        raise DataError(
            f"{p}: marker {labels[used[m]]!r} at frame {f} is {xyz[_axis, used[m], f]:.3g} "
            f"(beyond +-{MAX_MOCAP_VALUE:g} in the file's units): a damaged sample"
        )


def c3d_keypoints(
    path: str | os.PathLike[str],
    *,
    arm: Side = "left",
    markers: Mapping[str, Spec] | None = None,
) -> tuple[FloatArray, dict[str, FloatArray], str]:
    """Per-frame positions of the arm's C3D markers (NaN where a marker is missing).

    Returns
    -------
    t : ndarray (F,)
        ``(first_frame + frame) / rate`` (s).
    points : dict role -> ndarray (F, 3)
        In the file's units.
    units : str
        The file's ``POINT:UNITS`` (``"mm"`` when absent, the C3D default).
    """
    p = Path(path)
    labels, xyz, t, unit = _c3d_markers(p)
    chosen = _choose(labels, arm, c3d_marker_names(arm), markers, "marker", p)
    _check_damaged(p, xyz, labels, sorted({i for idx in chosen.values() for i in idx}))
    points = {role: np.mean([xyz[:, i].T for i in idx], axis=0) for role, idx in chosen.items()}
    return t, points, unit


def c3d_hand_marker_names(arm: Side = "left") -> dict[str, str]:
    """The three markers of the hand frame (Plug-in Gait): the wrist bar's thumb side
    (``wrist_a``), its little-finger side (``wrist_b``) and the hand (``hand``)."""
    s = _sided(arm)[0][0]
    return {"wrist_a": f"{s}WRA", "wrist_b": f"{s}WRB", "hand": f"{s}FIN"}


def c3d_hand_frames(
    path: str | os.PathLike[str],
    *,
    arm: Side = "left",
    markers: Mapping[str, str] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The hand's frame from three C3D markers (issue 27: the hand's orientation).

    Origin: the middle of the wrist bar (``wrist_a``, ``wrist_b``); x: from there to the
    ``hand`` marker (along the hand); y: the wrist bar, ``wrist_b`` -> ``wrist_a``, made
    orthogonal to x; z = x cross y. This is lpalfd's construction from the Plug-in Gait
    markers (:func:`c3d_hand_marker_names`), not Plug-in Gait's own hand segment model.

    Parameters
    ----------
    markers : mapping, optional
        ``{"wrist_a": ..., "wrist_b": ..., "hand": ...}``: other marker names (some or
        all of the three).

    Returns
    -------
    t : ndarray (F,)
    origin : ndarray (F, 3)
        In the file's units and frame.
    rotations : ndarray (F, 3, 3)
        Columns: the hand's x, y, z axes in the file's frame.

    Raises
    ------
    DataError
        A marker missing from the file (naming the ones missing and the file's markers),
        a frame where one is not tracked, or a frame where the three are in a line.
    """
    p = Path(path)
    names = c3d_hand_marker_names(arm)
    given = dict(markers or {})
    unknown = [k for k in given if k not in names]
    if unknown:
        raise ConfigError(f"unknown hand marker role(s) {unknown}; roles: {list(names)}")
    names.update(given)
    labels, xyz, t, _unit = _c3d_markers(p)
    index: dict[str, int] = {}
    for i, n in enumerate(labels):
        index.setdefault(_name_key(n), i)
    absent = [n for n in names.values() if _name_key(n) not in index]
    if absent:
        raise DataError(
            f"{p}: no marker(s) {absent} for the {arm} hand's frame (it needs "
            f"{list(names.values())}: wrist bar and hand; markers={{'wrist_a': ..., "
            f"'wrist_b': ..., 'hand': ...}} names others); markers in the file: {labels[:40]}"
        )
    used = [index[_name_key(n)] for n in names.values()]
    _check_damaged(p, xyz, labels, used)
    a, b, h = (xyz[:, i].T for i in used)
    for role, v in zip(names, (a, b, h), strict=True):
        gap = np.flatnonzero(~np.isfinite(v).all(axis=1))
        if gap.size:
            raise DataError(
                f"{p}: marker {names[role]!r} ({role}) is not tracked at frame {int(gap[0])} "
                f"({gap.size} frame(s)); gap-fill it in the capture software first"
            )
    origin = 0.5 * (a + b)
    x = h - origin
    y = a - b
    with np.errstate(invalid="ignore", divide="ignore"):  # a degenerate frame: said below
        y = y - np.sum(x * y, axis=1, keepdims=True) / np.sum(x * x, axis=1, keepdims=True) * x
    nx, ny = np.linalg.norm(x, axis=1), np.linalg.norm(y, axis=1)
    scale = np.linalg.norm(a - b, axis=1)
    flat = np.flatnonzero(~((nx > 1e-9 * np.maximum(scale, 1)) & (ny > 1e-6 * scale)))
    if flat.size:
        raise DataError(
            f"{p}: at frame {int(flat[0])} the markers {list(names.values())} are in a line "
            f"({flat.size} frame(s)): no hand frame there"
        )
    x, y = x / nx[:, None], y / ny[:, None]
    return t, origin, np.stack([x, y, np.cross(x, y)], axis=2)


def read_c3d(
    path: str | os.PathLike[str],
    *,
    arm: Side = "left",
    markers: Mapping[str, Spec] | None = None,
    **options: Any,
) -> SkeletonProjection:
    """Read a C3D file's arm markers and project them onto the human model.

    Frames where a chosen marker is missing raise a ``DataError`` naming the marker
    role and frame (gap-fill in the capture software first). The units come from the
    file. Other keywords go to :func:`lpalfd.data.skeleton.project_skeleton`.
    """
    t, points, unit = c3d_keypoints(path, arm=arm, markers=markers)
    return project_skeleton(t, points, arm=arm, units=unit, source=str(path), **options)
