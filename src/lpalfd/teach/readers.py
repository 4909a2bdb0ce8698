"""The file readers of the teach workflow, in two registries: demonstrations and babbling.

Each :class:`Reader` names its format, the suffixes it reads (a folder: ``"<folder>"``),
what it needs, and (for a suffix two formats share) how it tells its files by their
content. :func:`reader_for` picks the first reader that claims a file, in registry order;
a file no reader claims is refused in one line naming every format and its suffixes.
:func:`lpalfd.teach.workflow.read_demos` and
:func:`~lpalfd.teach.workflow.read_robot_babbling` read through these; a new format is
one entry here.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.exceptions import ConfigError, DataError

__all__ = [
    "BABBLING_READERS",
    "DEMONSTRATION_READERS",
    "FOLDER",
    "Reader",
    "reader_for",
]

#: The "suffix" of a reader that reads a folder (a ROS 2 bag directory).
FOLDER = "<folder>"


@dataclass(frozen=True)
class Reader:
    """One file format: its name, suffixes, reader and what it needs."""

    name: str
    suffixes: tuple[str, ...]
    #: demonstrations: ``read(path, teacher_joints, drop_invalid, people)`` -> Demo;
    #: babbling: ``read(path, joints, position, drop_invalid, bag, orientation=False)``
    #: -> (q, x, table), with ``orientation=True`` (q, x, rotations (N, 3, 3), table)
    read: Callable[..., Any]
    #: what the reader needs (an optional package, a setting, the teacher), for errors
    #: and docs
    needs: str = ""
    #: for a suffix another format shares: whether a file of that suffix is this format
    claims: Callable[[Path], bool] | None = None
    #: people's motion, projected onto the shipped human arm (the teacher must be it)
    people: bool = False
    #: babbling: ``has_orientation(path, bag)``: whether the file holds the tool's
    #: orientation (a pose task reads it then; ``[fit] task``)
    has_orientation: Callable[[Path, dict[str, Any] | None], bool] | None = None

    def reads(self, path: Path) -> bool:
        """Whether this reader claims ``path`` (by suffix, then by content)."""
        kind = FOLDER if path.is_dir() else path.suffix.lower()
        return kind in self.suffixes and (self.claims is None or self.claims(path))

    def describe(self) -> str:
        """``name (.a, .b; needs ...)``."""
        shown = ", ".join(s or "no suffix" for s in self.suffixes)
        return f"{self.name} ({shown}{'; ' + self.needs if self.needs else ''})"


def reader_for(path: str | os.PathLike[str], readers: Sequence[Reader], what: str) -> Reader:
    """The first reader of ``readers`` that claims ``path``; else a DataError naming the
    formats and suffixes known (``what``: "demonstration", "babbling")."""
    p = Path(path)
    for r in readers:
        if r.reads(p):
            return r
    if not p.exists():
        raise FileNotFoundError(f"{what} file not found: {p}")
    kind = "a folder" if p.is_dir() else repr(p.suffix.lower() or "no suffix")
    known = "; ".join(r.describe() for r in readers)
    raise DataError(
        f"{p}: {kind} is not a {what} format lpalfd reads; known: {known} (a CSV file with "
        "another suffix: rename it to .csv)"
    )


# ----------------------------------------------------------------- demonstrations
def _csv_header(path: Path) -> list[str] | None:
    """The column names of a CSV file (its first line that is not empty or a comment);
    None for no such line or no such file."""
    import csv

    if not path.is_file():
        return None
    with path.open(encoding="utf-8-sig", errors="replace") as fh:
        for line in fh:
            if line.strip() and not line.lstrip().startswith("#"):
                return [c.strip() for c in next(csv.reader([line]))]
    return None


def _is_skeleton_csv(path: Path) -> bool:
    """A CSV whose header has keypoint columns (``<name>_x``, ``<name>.x``, ``<name> X``)
    rather than t,x,y,z / joints."""
    from lpalfd.data.skeleton import keypoint_columns

    cols = _csv_header(path)
    return cols is not None and len(set(keypoint_columns(cols).values())) >= 3


def _people_options(opts: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in opts.items() if k in ("arm", "lowpass_hz", "units", "up")}


def _read_skeleton(p: Path, teacher_joints: Any, drop_invalid: bool, opts: dict[str, Any]) -> Any:
    from lpalfd.data import skeleton

    return skeleton.read_skeleton(
        p, keypoints=opts.get("keypoints"), missing=opts.get("missing", "error"),
        **_people_options(opts),
    ).to_demo(p.stem)  # fmt: skip


def _read_bvh(p: Path, teacher_joints: Any, drop_invalid: bool, opts: dict[str, Any]) -> Any:
    from lpalfd.data import mocap

    if not opts.get("orientation"):
        return mocap.read_bvh(p, joints=opts.get("joints"), **_people_options(opts)).to_demo(p.stem)
    # the hand's pose (issue 27): the BVH hand joint's frame, on the model's hand
    from lpalfd.data.skeleton import hand_pose_demo, project_skeleton

    common = _people_options(opts)
    arm = common.pop("arm", "left")
    t, points, frames = mocap.bvh_keypoints(p, arm=arm, joints=opts.get("joints"), rotations=True)
    if "wrist" not in frames:
        raise ConfigError(
            f"{p}: the wrist role averages several joints, which have no one orientation: "
            "name one hand joint ([demonstrations] joints = { wrist = ... })"
        )
    common.setdefault("units", "cm")
    proj = project_skeleton(t, points, arm=arm, source=str(p), **common)
    return hand_pose_demo(proj, points, frames["wrist"], up=common.get("up"), name=p.stem)


def _read_c3d(p: Path, teacher_joints: Any, drop_invalid: bool, opts: dict[str, Any]) -> Any:
    from lpalfd.data import mocap

    common = _people_options(opts)
    common.pop("units", None)  # a C3D file states its units
    proj = mocap.read_c3d(p, markers=opts.get("markers"), **common)
    if not opts.get("orientation"):
        return proj.to_demo(p.stem)
    # the hand's pose (issue 27): the frame of the wrist bar and hand markers
    from lpalfd.data.skeleton import hand_pose_demo

    arm = common.get("arm", "left")
    _, points, _ = mocap.c3d_keypoints(p, arm=arm, markers=opts.get("markers"))
    _, _, rot = mocap.c3d_hand_frames(p, arm=arm)
    return hand_pose_demo(proj, points, rot, up=common.get("up"), name=p.stem)


def _read_demo_table(p: Path, teacher_joints: Any, drop_invalid: bool, opts: dict[str, Any]) -> Any:
    from lpalfd.data.units import check_units
    from lpalfd.io.tables import read_demo

    demo = read_demo(p, teacher_joints, drop_invalid=drop_invalid)
    # millimetres ("cannot reach 403160 mm") or degrees (only "clipped") said first
    if demo.points is not None:
        check_units(demo.points, ["x", "y", "z"], "position", source=str(p))
    else:
        check_units(demo.joints, list(teacher_joints), "joint", source=str(p))
    return demo


_TABLE_SUFFIXES = (".csv", ".txt", ".npz", "")

#: Demonstration formats, in the order a file is tried (a skeleton CSV before a table).
DEMONSTRATION_READERS: tuple[Reader, ...] = (
    Reader("skeleton CSV", (".csv",), _read_skeleton, claims=_is_skeleton_csv, people=True,
           needs="t or time + <keypoint>_x/_y/_z columns; the human teacher"),
    Reader("BVH", (".bvh",), _read_bvh, people=True, needs="bvhio; the human teacher"),
    Reader("C3D", (".c3d",), _read_c3d, people=True, needs="ezc3d; the human teacher"),
    Reader("table", _TABLE_SUFFIXES, _read_demo_table,
           needs="t,x,y,z (and qx,qy,qz,qw) or t + the teacher's joints"),
)  # fmt: skip


# ----------------------------------------------------------------------- babbling
def _read_bag(
    p: Path, joints: Sequence[str], position: Sequence[str], drop_invalid: bool,
    bag: dict[str, Any] | None, orientation: bool = False,
) -> tuple[Any, ...]:  # fmt: skip
    from lpalfd.data.rosbag import read_bag_babbling
    from lpalfd.io.tables import Table, _check_moving

    opts = dict(bag or {})
    if "pose_topic" not in opts:
        raise ConfigError(
            f"{p} is a ROS recording: [babbling] pose_topic = '/...' (the end-effector "
            "pose topic) is required"
        )
    out = read_bag_babbling(
        p, joints=list(joints), return_times=True, orientation=orientation, **opts
    )
    q, x, t_bag = out[0], out[1], out[-1]
    # a bag is a recording: its pairs' times, as a babbling table's t column
    # (babbling_times; fit then treats the rows as a recording, issue 24)
    table = Table(["t"], t_bag[:, None], np.zeros(t_bag.size, dtype=np.int64), path=str(p))
    # by name, as a babbling CSV's (the learned model's check said "joint 1")
    _check_moving(q, list(joints), f"{p} {opts.get('joint_topic', '/joint_states')}")
    return (q, x, out[2], table) if orientation else (q, x, table)


def _read_babbling_table(
    p: Path, joints: Sequence[str], position: Sequence[str], drop_invalid: bool,
    bag: dict[str, Any] | None, orientation: bool = False,
) -> tuple[Any, ...]:  # fmt: skip
    from lpalfd.io.tables import read_babbling

    return read_babbling(
        p, joints, drop_invalid=drop_invalid, position=position, orientation=orientation
    )


#: Babbling formats, in the order a file is tried.
def _bag_has_orientation(p: Path, bag: dict[str, Any] | None) -> bool:
    from lpalfd.data.rosbag import pose_has_orientation

    opts = dict(bag or {})
    if "pose_topic" not in opts:
        return False
    return pose_has_orientation(p, opts["pose_topic"], opts.get("typestore", "ros2_humble"))


def _table_has_orientation(p: Path, bag: dict[str, Any] | None) -> bool:
    """The table's columns include qx, qy, qz, qw (a CSV's header, an NPZ's arrays)."""
    from lpalfd.taskspace.rotations import QUAT_COLUMNS

    if not p.is_file():
        return False
    if p.suffix.lower() == ".npz":
        try:
            with np.load(p, allow_pickle=False) as z:  # named columns, or a "quat" array
                cols = set(z.files)
        except (OSError, ValueError):
            return False
    else:
        cols = set(_csv_header(p) or ())
    return set(QUAT_COLUMNS) <= cols or (p.suffix.lower() == ".npz" and "quat" in cols)


BABBLING_READERS: tuple[Reader, ...] = (
    Reader("ROS 1/2 bag or MCAP", (".bag", ".db3", ".mcap", FOLDER), _read_bag,
           needs="rosbags; [babbling] pose_topic", has_orientation=_bag_has_orientation),
    Reader("table", _TABLE_SUFFIXES, _read_babbling_table,
           needs="the [robot] joints columns and x, y, z ([babbling] position); "
                 "qx, qy, qz, qw for the orientation",
           has_orientation=_table_has_orientation),
)  # fmt: skip
