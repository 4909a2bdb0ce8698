"""Build an :class:`~lpalfd.kinematics.arm.Arm` from a URDF (file or string).

Parsing is done by ROS's ``urdf_parser_py`` (no hand-rolled XML). The chain runs from
``base_link`` to ``tip_link``; fixed joints are folded into the next joint's origin.

Joint limits come from the URDF's hard ``<limit lower upper>`` (not the soft
``safety_controller`` limits). URDF ``continuous`` joints get ``[-pi, pi]``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from lpalfd._checks import as_float_array
from lpalfd.exceptions import LpalfdError
from lpalfd.kinematics.arm import Arm, JointSpec, transform_from_xyz_rpy

__all__ = ["arm_from_urdf", "parse_urdf"]

# Limits given to URDF "continuous" joints (they have none in the file).
CONTINUOUS_LIMITS = (-np.pi, np.pi)


def _read_source(source: str | os.PathLike[str]) -> tuple[str, str]:
    """Return (xml text, label for messages). Strings starting with '<' are XML."""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return source, "<URDF string>"
    path = Path(source)
    if not path.is_file():
        raise FileNotFoundError(f"URDF file not found: {path}")
    from lpalfd.io.limits import MAX_TEXT_FILE_BYTES, check_file_size

    check_file_size(path, "URDF file", maximum=MAX_TEXT_FILE_BYTES)
    data = path.read_bytes()
    try:
        return data.decode("utf-8-sig"), str(path)
    except UnicodeDecodeError as exc:
        raise LpalfdError(
            f"URDF file {str(path)!r} is not UTF-8 text (byte {exc.start}: "
            f"{data[exc.start : exc.start + 1]!r}); save it as UTF-8"
        ) from None


def _short(text: str, limit: int = 300) -> str:
    """A parser's message on one line (lxml / urdf_parser_py spread theirs over lines)."""
    one = " ".join(str(text).split())
    return one if len(one) <= limit else one[: limit - 3] + "..."


def parse_urdf(source: str | os.PathLike[str]):
    """Parse a URDF file or XML string with ``urdf_parser_py``.

    Parameters
    ----------
    source : str or path-like
        A path to a URDF file, or the XML text itself (a string starting with ``<``).

    Returns
    -------
    urdf_parser_py.urdf.Robot

    Raises
    ------
    FileNotFoundError
        If ``source`` is a path that does not exist.
    ValueError
        If the text is not a parsable URDF.
    """
    from urdf_parser_py import xml_reflection
    from urdf_parser_py.urdf import URDF

    text, label = _read_source(source)
    messages: list[str] = []
    core = xml_reflection.core
    previous = core.on_error
    # urdf_parser_py prints a line to stderr for every tag it does not model (gazebo,
    # transmissions...). Those are irrelevant to kinematics, so collect them instead.
    core.on_error = messages.append
    try:
        # Bytes: the parser refuses str input that carries an encoding declaration.
        robot = URDF.from_xml_string(text.encode("utf-8"))
    except Exception as exc:  # the parser raises AssertionError, ParseError, KeyError...
        raise LpalfdError(
            f"could not parse URDF {label}: {type(exc).__name__}: {_short(str(exc))}"
        ) from None
    finally:
        core.on_error = previous
    if robot is None or not getattr(robot, "links", None):
        raise LpalfdError(f"could not parse URDF {label}: no links found")
    return robot


def arm_from_urdf(
    source: str | os.PathLike[str],
    base_link: str,
    tip_link: str,
    *,
    active_joints: Sequence[str] | None = None,
    fixed_positions: Mapping[str, float] | None = None,
    tool_offset: ArrayLike | None = None,
    home: ArrayLike | None = None,
    name: str | None = None,
) -> Arm:
    """Build an :class:`Arm` for the chain ``base_link -> tip_link`` of a URDF.

    Parameters
    ----------
    source : str or path-like
        URDF file path or XML string.
    base_link, tip_link : str
        The chain's end links; ``tip_link`` must be a descendant of ``base_link``.
    active_joints : sequence of str, optional
        The joints forming ``q``, in chain order. Default: every movable joint on the
        path.
    fixed_positions : mapping, optional
        Positions of the other movable joints on the path (default 0).
    tool_offset : array_like, shape (3,), optional
        Tool point in the ``tip_link`` frame (default: its origin).
    home : array_like, optional
        Home posture of the active joints.
    name : str, optional
        Arm name (default: the URDF robot name).

    Returns
    -------
    Arm

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        Unparsable file, unknown link (the message lists the available links), tip not
        below base, unsupported joint type, or bad joint names / positions.
    """
    robot = parse_urdf(source)
    links = sorted(robot.link_map)
    for arg, link in (("base_link", base_link), ("tip_link", tip_link)):
        if not isinstance(link, str) or link not in robot.link_map:
            raise LpalfdError(
                f"{arg} {link!r} is not a link of URDF robot {robot.name!r}; "
                f"available links: {links}"
            )
    # Walk up from the tip to the base via the parent map (the tree is unique upward).
    chain: list = []
    link = tip_link
    while link != base_link:
        if link not in robot.parent_map:
            raise LpalfdError(
                f"tip_link {tip_link!r} is not below base_link {base_link!r} in URDF robot "
                f"{robot.name!r}"
            )
        joint_name, parent = robot.parent_map[link]
        chain.append(robot.joint_map[joint_name])
        link = parent
    chain.reverse()

    specs: list[JointSpec] = []
    acc = np.eye(4)
    for j in chain:
        xyz = j.origin.xyz if j.origin is not None and j.origin.xyz is not None else [0, 0, 0]
        rpy = j.origin.rpy if j.origin is not None and j.origin.rpy is not None else [0, 0, 0]
        origin = acc @ transform_from_xyz_rpy(np.asarray(xyz, float), np.asarray(rpy, float))
        if j.type == "fixed":
            acc = origin
            continue
        if getattr(j, "mimic", None) is not None:
            # A mimic joint moves with another one (q = multiplier * q_other + offset):
            # treating it as independent would give a wrong model, silently.
            mimic = j.mimic
            raise LpalfdError(
                f"joint {j.name!r} of URDF robot {robot.name!r} mimics joint "
                f"{getattr(mimic, 'joint', '?')!r} (<mimic>): coupled joints in the chain "
                f"{base_link!r} -> {tip_link!r} are not supported; remove the <mimic> tag "
                "(the joint becomes independent) or choose another chain"
            )
        if j.type not in ("revolute", "continuous", "prismatic"):
            raise LpalfdError(
                f"joint {j.name!r} has type {j.type!r}; only revolute, continuous, prismatic "
                "and fixed joints are supported"
            )
        axis = np.asarray(j.axis if j.axis is not None else [1.0, 0.0, 0.0], dtype=float)
        if j.type == "continuous":
            lower, upper = CONTINUOUS_LIMITS
        else:
            if j.limit is None or j.limit.lower is None or j.limit.upper is None:
                raise LpalfdError(f"joint {j.name!r} ({j.type}) has no <limit lower upper>")
            lower, upper = float(j.limit.lower), float(j.limit.upper)
        specs.append(
            JointSpec(
                name=j.name,
                origin=origin,
                axis=axis,
                kind="prismatic" if j.type == "prismatic" else "revolute",
                lower=lower,
                upper=upper,
            )
        )
        acc = np.eye(4)
    if not specs:
        raise LpalfdError(
            f"the chain {base_link!r} -> {tip_link!r} of URDF robot {robot.name!r} has no "
            "movable joints"
        )
    tool = (
        None
        if tool_offset is None
        else as_float_array(tool_offset, "tool_offset", ndim=1, n_cols=3)
    )
    return Arm(
        specs,
        tip_transform=acc,
        active_joints=active_joints,
        fixed_positions=fixed_positions,
        tool_offset=tool,
        home=home,
        name=name if name is not None else str(robot.name),
        base_link=base_link,
        tip_link=tip_link,
    )
