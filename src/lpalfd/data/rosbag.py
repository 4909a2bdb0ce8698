"""Motor babbling from a real robot's recording: ROS 2 bag (sqlite3 / MCAP) or ROS 1 bag.

Joint positions come from a ``sensor_msgs/JointState`` topic, the end-effector position
from a ``geometry_msgs/PoseStamped`` (or ``PoseWithCovarianceStamped``,
``TransformStamped``, ``PointStamped``, or ``tf2_msgs/TFMessage`` filtered by child
frame) topic, or from an unstamped ``geometry_msgs/Pose``, ``Transform`` or ``Point``
topic. The two streams are paired by time: every end-effector message takes the joint
message nearest in time, if it is within ``tolerance`` seconds (each joint message is
used at most once). Unstamped messages have no ``header.stamp``: both streams are then
paired by the bag's receive (log) time, one clock for both (a warning says so). The result is what
:func:`lpalfd.teach.io.read_babbling` returns: ``(q (N, n), x (N, 3), joint_names)``; with
``orientation=True`` also the end-effector's orientation of the pose / transform messages,
rotation matrices ``(N, 3, 3)`` (issue 27), as ``read_babbling(..., orientation=True)``.

Reading goes through the maintained ``rosbags`` package (pure Python, no ROS install).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from lpalfd.data.units import check_units
from lpalfd.exceptions import (
    ConfigError,
    DataError,
    FileFormatError,
    LpalfdError,
    LpalfdWarning,
)
from lpalfd.io.limits import MAX_BAG_MESSAGES, check_size
from lpalfd.taskspace import POSITION

__all__ = [
    "ORIENTATION_TYPES",
    "PAIRINGS",
    "POSE_TYPES",
    "TIME_SOURCES",
    "UNSTAMPED_TYPES",
    "pair_by_time",
    "read_bag_babbling",
]

#: Which joint message a pose takes (``pairing=``), and the clock they are paired on
#: (``time_source=``).
PAIRINGS = ("nearest", "previous")
TIME_SOURCES = ("header", "log")

FloatArray = NDArray[np.float64]

JOINT_TYPE = "sensor_msgs/msg/JointState"
#: End-effector message types and how to get the position out of one message.
POSE_TYPES: dict[str, Any] = {
    "geometry_msgs/msg/PoseStamped": lambda m: m.pose.position,
    "geometry_msgs/msg/PoseWithCovarianceStamped": lambda m: m.pose.pose.position,
    "geometry_msgs/msg/TransformStamped": lambda m: m.transform.translation,
    "geometry_msgs/msg/PointStamped": lambda m: m.point,
}
#: Unstamped end-effector messages (no header): paired by the bag's receive time.
UNSTAMPED_TYPES: dict[str, Any] = {
    "geometry_msgs/msg/Pose": lambda m: m.position,
    "geometry_msgs/msg/Transform": lambda m: m.translation,
    "geometry_msgs/msg/Point": lambda m: m,
}
TF_TYPE = "tf2_msgs/msg/TFMessage"
#: How to get the orientation (a geometry_msgs/Quaternion) out of one message, for the
#: types that have one (a TF message's transforms are TransformStamped).
ORIENTATION_TYPES: dict[str, Any] = {
    "geometry_msgs/msg/PoseStamped": lambda m: m.pose.orientation,
    "geometry_msgs/msg/PoseWithCovarianceStamped": lambda m: m.pose.pose.orientation,
    "geometry_msgs/msg/TransformStamped": lambda m: m.transform.rotation,
    "geometry_msgs/msg/Pose": lambda m: m.orientation,
    "geometry_msgs/msg/Transform": lambda m: m.rotation,
}


def _stamp(header: Any) -> float:
    s = header.stamp
    return float(s.sec) + 1e-9 * float(s.nanosec)


def _check_choice(value: str, name: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        shown = " or ".join(repr(c) for c in choices)
        raise ConfigError(f"{name} must be {shown}, got {value!r}")


def pair_by_time(
    t_joint: FloatArray,
    t_pose: FloatArray,
    tolerance: float,
    pairing: Literal["nearest", "previous"] = "nearest",
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Indices ``(i_joint, i_pose)`` of nearest-in-time pairs within ``tolerance`` (s).

    Every pose takes the nearest joint sample (``pairing="previous"``: the latest one at
    or before the pose, for a pose computed from the joint states it received); a joint
    sample claimed by several poses keeps only the closest one. Pairs come out in
    pose-time order.
    """
    _check_choice(pairing, "pairing", PAIRINGS)
    tj = np.asarray(t_joint, dtype=float)
    tp = np.asarray(t_pose, dtype=float)
    order = np.argsort(tj, kind="stable")
    tjs = tj[order]
    if pairing == "previous":
        before = np.searchsorted(tjs, tp, side="right") - 1
        nearest = np.clip(before, 0, tjs.size - 1)
        gap = np.where(before >= 0, tp - tjs[nearest], np.inf)
    else:
        k = np.clip(np.searchsorted(tjs, tp), 1, max(tjs.size - 1, 1))
        left = np.clip(k - 1, 0, tjs.size - 1)
        right = np.clip(k, 0, tjs.size - 1)
        take_left = np.abs(tp - tjs[left]) <= np.abs(tjs[right] - tp)
        nearest = np.where(take_left, left, right)
        gap = np.abs(tjs[nearest] - tp)
    ok = gap <= tolerance
    ip = np.flatnonzero(ok)
    ij = nearest[ok]
    # one joint sample, one pose: keep the closest (stable in time order)
    by_gap = np.lexsort((ip, gap[ok]))
    _, first = np.unique(ij[by_gap], return_index=True)
    keep = np.sort(by_gap[first])
    return order[ij[keep]], ip[keep]


def _typestore(name: str):
    from rosbags.typesys import Stores, get_typestore

    try:
        store = Stores[name.upper()]
    except KeyError:
        raise ConfigError(
            f"typestore must be one of {[s.name.lower() for s in Stores]}, got {name!r}"
        ) from None
    return get_typestore(store)


def read_bag_babbling(
    path: str | os.PathLike[str],
    *,
    joint_topic: str = "/joint_states",
    pose_topic: str,
    joints: Sequence[str] | None = None,
    tolerance: float = 0.01,
    time_source: Literal["header", "log"] = "header",
    pairing: Literal["nearest", "previous"] = "nearest",
    child_frame: str | None = None,
    typestore: str = "ros2_humble",
    return_times: bool = False,
    orientation: bool = False,
) -> Any:
    """Babbling ``(q, x, joint_names)`` from a ROS bag (``return_times``: and ``t``, the
    time of each pair's joint message on the clock used: a bag is a recording;
    ``orientation``: and the end-effector's orientation, ``(q, x, rotations, joint_names)``).

    Parameters
    ----------
    path : path-like
        A ROS 2 bag directory (sqlite3 or MCAP storage), or a ROS 1 ``.bag`` file.
    joint_topic : str
        The ``sensor_msgs/JointState`` topic.
    pose_topic : str
        The end-effector topic (:data:`POSE_TYPES`, :data:`UNSTAMPED_TYPES` or
        ``tf2_msgs/TFMessage``).
    joints : sequence of str, optional
        Joint names to keep, in this order (default: all, in the first message's order).
    tolerance : float
        Largest time difference (s) between paired joint and pose messages (default
        10 ms; at 100 Hz joint states the nearest one is at most 5 ms away).
    time_source : {"header", "log"}
        Pair by the messages' ``header.stamp`` (default; falls back to the bag's log
        (receive) time, with a warning, for a topic whose stamps are all zero or an
        unstamped pose type) or by log time. Both streams always use the same clock.
    pairing : {"nearest", "previous"}
        Which joint message a pose takes: the nearest in time (default), or the latest
        one at or before it, for a pose that a node computes from the joint states it
        received. On the Franka bag's unstamped tool pose (tolerance 0.04 s; receive
        delays of 0.3-55 ms at 30 Hz joint states), "previous": 98 % of the pairs equal
        pinocchio's FK of their joints (< 0.01 mm), RMS 0.21 mm; "nearest": 70 %,
        RMS 1.43 mm.
    child_frame : str, optional
        For a TF topic: the end-effector frame (``child_frame_id``); required there.
    typestore : str
        ``rosbags`` type store for bags without embedded message definitions (ROS 2
        sqlite3 bags before Iron): a ``rosbags.typesys.Stores`` name.
    orientation : bool
        Also keep the pose messages' orientation (``Pose``, ``PoseStamped``,
        ``PoseWithCovarianceStamped``, ``Transform``, ``TransformStamped``, TF; a
        ``Point`` topic has none and is refused). Each quaternion is normalised, its sign
        does not matter; a zero or non-unit one is an error naming the message. On the
        Franka bag (``pairing="previous"``) the orientation equals pinocchio's FK rotation
        of the paired joints (bench/bench_franka_bag.py, step 5).

    Returns
    -------
    q : ndarray (N, n), x : ndarray (N, 3)
    rotations : ndarray (N, 3, 3)
        Only with ``orientation``: the end-effector frames (columns: its axes in the pose
        topic's frame).
    joint_names : list of str
    t : ndarray (N,)
        Only with ``return_times``: the pairs' joint-message times (s), increasing.

    Raises
    ------
    DataError
        A topic missing or of the wrong type, a named joint absent, no pairs within the
        tolerance.
    FileFormatError
        Not a readable bag.
    """
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise ConfigError("reading ROS bags needs rosbags (pip install rosbags)") from None
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"bag not found: {p}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ConfigError(f"tolerance must be > 0 seconds, got {tolerance!r}")
    # checked before the bag is opened (pair_by_time checks pairing again, for its callers)
    _check_choice(time_source, "time_source", TIME_SOURCES)
    _check_choice(pairing, "pairing", PAIRINGS)
    try:
        reader = AnyReader([p], default_typestore=_typestore(typestore))
        reader.open()
    except (OSError, ValueError) as exc:
        raise FileFormatError(f"{p}: not a readable ROS bag: {exc}") from None
    except Exception as exc:  # rosbags' own reader errors
        raise FileFormatError(f"{p}: not a readable ROS bag: {type(exc).__name__}: {exc}") from None
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        for topic, kinds in (
            (joint_topic, [JOINT_TYPE]),
            (pose_topic, [*POSE_TYPES, *UNSTAMPED_TYPES, TF_TYPE]),
        ):
            if topic not in topics:
                listing = ", ".join(f"{k} ({v})" for k, v in sorted(topics.items()))
                raise DataError(f"{p}: no topic {topic!r} in the bag; topics: {listing}")
            if topics[topic] not in kinds:
                raise DataError(f"{p}: topic {topic!r} is {topics[topic]}, expected one of {kinds}")
        if topics[pose_topic] == TF_TYPE and not child_frame:
            raise ConfigError(
                f"{p}: {pose_topic!r} is a TF topic: pass child_frame=<end-effector frame>"
            )
        if orientation and topics[pose_topic] not in (*ORIENTATION_TYPES, TF_TYPE):
            has = [k for k in ORIENTATION_TYPES if k.startswith("geometry_msgs")]
            raise DataError(
                f"{p}: topic {pose_topic!r} is {topics[pose_topic]}, which has no orientation; "
                f"the orientation needs one of {[*has, TF_TYPE]}"
            )
        try:
            names, qs, tj_head, tj_log = _read_joints(reader, joint_topic, joints, p)
            xs, tp_head, tp_log, quats = _read_poses(
                reader, pose_topic, child_frame, p, orientation=orientation
            )
        except LpalfdError:
            raise
        except Exception as exc:  # rosbags' reader / deserialiser on a damaged file
            raise FileFormatError(
                f"{p}: damaged ROS bag (reading {joint_topic!r} / {pose_topic!r}): "
                f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
            ) from None
    finally:
        reader.close()
    unstamped = topics[pose_topic] in UNSTAMPED_TYPES
    if time_source == "header" and unstamped:
        # no header stamp on the poses: the joint stream must use receive times too (its
        # header stamps may be on another clock: the Franka bag's are 203.6 s ahead)
        warnings.warn(
            f"{p}: {pose_topic!r} is {topics[pose_topic]} (no header stamp): pairing it with "
            f"{joint_topic!r} by the bag's receive time",
            LpalfdWarning,
            stacklevel=2,
        )
        time_source = "log"
    zero = [tp for tp, h in ((joint_topic, tj_head), (pose_topic, tp_head)) if np.all(h == 0)]
    if time_source == "header" and zero:
        # one clock for both streams: never pair header stamps with log times
        warnings.warn(
            f"{p}: the header stamps of {zero} are all zero; pairing by the bag's log time",
            LpalfdWarning,
            stacklevel=2,
        )
        time_source = "log"
    tj, tp = (tj_log, tp_log) if time_source == "log" else (tj_head, tp_head)
    ij, ip = pair_by_time(tj, tp, tolerance, pairing)
    if ij.size == 0:
        gap = np.min(np.abs(tj[:, None] - tp[None, :])) if tj.size * tp.size < 4e7 else np.nan
        raise DataError(
            f"{p}: no {pose_topic!r} message within {tolerance} s of a {joint_topic!r} "
            f"message (closest: {gap:.4g} s); raise tolerance or use time_source='log'"
        )
    q, x, t_pair = qs[ij], xs[ip], np.asarray(tj, float)[ij]
    rot = None
    if quats is not None:
        from lpalfd.taskspace.rotations import from_quaternions

        # every pose message's, before the pairing: the error names the message read
        all_rot = from_quaternions(
            quats, where=lambda i: f"{p}: {pose_topic!r} message {i} (orientation)"
        )
        rot = all_rot[ip]
    _, first = np.unique(q, axis=0, return_index=True)
    if first.size < q.shape[0]:
        keep = np.sort(first)
        warnings.warn(
            f"{p}: {q.shape[0] - keep.size} paired sample(s) repeat the joint values of an "
            "earlier one (robot at rest) and were dropped",
            LpalfdWarning,
            stacklevel=2,
        )
        q, x, t_pair = q[keep], x[keep], t_pair[keep]
        rot = None if rot is None else rot[keep]
    check_units(q, names, "joint", source=f"{p} {joint_topic}")
    check_units(x, list(POSITION.columns), "position", source=f"{p} {pose_topic}")
    head = (q, x, names) if rot is None else (q, x, rot, names)
    return (*head, t_pair) if return_times else head


def pose_has_orientation(
    path: str | os.PathLike[str], pose_topic: str, typestore: str = "ros2_humble"
) -> bool:
    """Whether a bag's ``pose_topic`` carries an orientation (a pose or transform
    message); False for a point topic, a missing topic or an unreadable bag (the
    reading itself then says why)."""
    try:
        from rosbags.highlevel import AnyReader

        reader = AnyReader([Path(path)], default_typestore=_typestore(typestore))
        reader.open()
    except Exception:  # reported by read_bag_babbling, with its message
        return False
    try:
        kind = {c.topic: c.msgtype for c in reader.connections}.get(pose_topic)
    finally:
        reader.close()
    return kind in (*ORIENTATION_TYPES, TF_TYPE)


def _check_magnitude(a: np.ndarray, names: Sequence[str], topic: str, p: Path, what: str) -> None:
    """The babbling files' bound (a 1e300 fitted, then failed at the save)."""
    from lpalfd.io.tables import MAX_ABS_VALUE

    big = np.abs(a) > MAX_ABS_VALUE
    if big.any():
        i, j = (int(v) for v in np.argwhere(big)[0])
        raise DataError(
            f"{p}: {topic!r} message {i}: {what} {names[j]!r} = {a[i, j]:g} is beyond "
            f"+-{MAX_ABS_VALUE:g} (a damaged message or wrong units?)"
        )


def _read_joints(reader, topic: str, joints: Sequence[str] | None, p: Path):
    conns = [c for c in reader.connections if c.topic == topic]
    names: list[str] | None = list(joints) if joints is not None else None
    rows, t_head, t_log = [], [], []
    for conn, t_ns, raw in reader.messages(connections=conns):
        if len(rows) >= MAX_BAG_MESSAGES:
            check_size(len(rows) + 1, f"{p}: messages of {topic!r}", maximum=MAX_BAG_MESSAGES)
        msg = reader.deserialize(raw, conn.msgtype)
        msg_names = list(msg.name)
        pos = np.asarray(msg.position, dtype=float)
        if pos.size != len(msg_names):
            raise DataError(
                f"{p}: {topic!r} message at {t_ns * 1e-9:.6f} s has {len(msg_names)} names "
                f"but {pos.size} positions"
            )
        if names is None:
            names = msg_names
        index = {n: i for i, n in enumerate(msg_names)}
        absent = [n for n in names if n not in index]
        if absent:
            raise DataError(
                f"{p}: joint(s) {absent} not in the {topic!r} message at {t_ns * 1e-9:.6f} s "
                f"(it has {msg_names})"
            )
        rows.append(pos[[index[n] for n in names]])
        t_head.append(_stamp(msg.header))
        t_log.append(t_ns * 1e-9)
    if not rows or names is None:
        raise DataError(f"{p}: the topic {topic!r} has no messages")
    q = np.asarray(rows, dtype=float)
    if not np.isfinite(q).all():
        i = int(np.argmax(~np.isfinite(q).all(axis=1)))
        raise DataError(f"{p}: {topic!r} message {i} has NaN/inf joint positions")
    _check_magnitude(q, names, topic, p, "joint position")
    return names, q, np.asarray(t_head), np.asarray(t_log)


def _read_poses(reader, topic: str, child_frame: str | None, p: Path, *, orientation: bool = False):
    """Positions, header and log times (and with ``orientation`` the raw quaternions
    ``(M, 4)`` x, y, z, w, else None) of every end-effector message."""
    conns = [c for c in reader.connections if c.topic == topic]
    rows, t_head, t_log, quats = [], [], [], []
    for conn, t_ns, raw in reader.messages(connections=conns):
        if len(rows) >= MAX_BAG_MESSAGES:
            check_size(len(rows) + 1, f"{p}: messages of {topic!r}", maximum=MAX_BAG_MESSAGES)
        msg = reader.deserialize(raw, conn.msgtype)
        if conn.msgtype == TF_TYPE:
            items = [tr for tr in msg.transforms if tr.child_frame_id == child_frame]
        else:
            items = [msg]
        kind = "geometry_msgs/msg/TransformStamped" if conn.msgtype == TF_TYPE else conn.msgtype
        stamped = kind in POSE_TYPES
        get = POSE_TYPES[kind] if stamped else UNSTAMPED_TYPES[kind]
        turn = ORIENTATION_TYPES[kind] if orientation else None
        for item in items:
            v = get(item)
            rows.append([v.x, v.y, v.z])
            if turn is not None:
                o = turn(item)
                quats.append([o.x, o.y, o.z, o.w])
            t_head.append(_stamp(item.header) if stamped else 0.0)
            t_log.append(t_ns * 1e-9)
    if not rows:
        what = f" with child_frame_id {child_frame!r}" if child_frame else ""
        raise DataError(f"{p}: the topic {topic!r} has no messages{what}")
    x = np.asarray(rows, dtype=float)
    if not np.isfinite(x).all():
        i = int(np.argmax(~np.isfinite(x).all(axis=1)))
        raise DataError(f"{p}: {topic!r} message {i} has a NaN/inf position")
    _check_magnitude(x, list(POSITION.columns), topic, p, "position")
    quat = np.asarray(quats, dtype=float).reshape(-1, 4) if orientation else None
    if quat is not None and not np.isfinite(quat).all():
        i = int(np.argmax(~np.isfinite(quat).all(axis=1)))
        raise DataError(f"{p}: {topic!r} message {i} has a NaN/inf orientation")
    return x, np.asarray(t_head), np.asarray(t_log), quat
