"""Named arm models shipped with lpalfd, and loading of any URDF arm.

The shipped URDFs live in ``lpalfd/kinematics/models`` (inside the wheel) and are read
with :mod:`importlib.resources`, so they work from an installed package too.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources

from numpy.typing import ArrayLike

from lpalfd.exceptions import LpalfdError
from lpalfd.kinematics.arm import Arm
from lpalfd.kinematics.urdf import arm_from_urdf

__all__ = ["KNOWN_ARMS", "full_chain", "load_arm", "model_text"]


@dataclass(frozen=True)
class _ArmEntry:
    file: str
    base_link: str
    tip_link: str
    active_joints: tuple[str, ...]
    tool_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    home: tuple[float, ...] | None = None
    fixed_positions: Mapping[str, float] = field(default_factory=dict)


KNOWN_ARMS: dict[str, _ArmEntry] = {
    # 7-DoF human left arm of docs/ARCHITECTURE.md; tool = wrist centre.
    "human": _ArmEntry(
        file="human.urdf",
        base_link="torso",
        tip_link="hand",
        active_joints=("shoulder_pitch", "shoulder_yaw", "upper_arm_roll", "elbow_flex"),
        home=(0.3, 0.2, -0.5, 1.2),
    ),
    # PR2 left arm; tool = origin of l_wrist_flex_link.
    "pr2": _ArmEntry(
        file="pr2_left_arm.urdf",
        base_link="torso_lift_link",
        tip_link="l_wrist_flex_link",
        active_joints=(
            "l_shoulder_pan_joint",
            "l_shoulder_lift_joint",
            "l_upper_arm_roll_joint",
            "l_elbow_flex_joint",
        ),
    ),
    # Meka M3 left arm; tool = palm point, 0.04414 m below the wrist.
    "meka": _ArmEntry(
        file="meka_left_arm.urdf",
        base_link="upper",
        tip_link="palm_left",
        active_joints=("left_arm_j0", "left_arm_j1", "left_arm_j2", "left_arm_j3"),
    ),
}


def model_text(name: str) -> str:
    """The XML text of a shipped model (``"human"``, ``"pr2"``, ``"meka"``)."""
    key = name.lower()
    if key not in KNOWN_ARMS:
        raise LpalfdError(f"unknown arm {name!r}; known arms: {sorted(KNOWN_ARMS)}")
    ref = resources.files("lpalfd.kinematics").joinpath("models", KNOWN_ARMS[key].file)
    return ref.read_text(encoding="utf-8")


def load_arm(
    name_or_path: str | os.PathLike[str],
    *,
    base_link: str | None = None,
    tip_link: str | None = None,
    active_joints: Sequence[str] | None = None,
    fixed_positions: Mapping[str, float] | None = None,
    tool_offset: ArrayLike | None = None,
    name: str | None = None,
) -> Arm:
    """Load a shipped arm by name or build one from any URDF file.

    Parameters
    ----------
    name_or_path : str or path-like
        ``"human"``, ``"pr2"`` or ``"meka"`` (case-insensitive), or a path to a URDF
        file. A string that is neither a known name nor looks like a path (no ``.urdf``
        / ``.xml`` suffix, no path separator) raises ``ValueError`` listing the names.
    base_link, tip_link : str, optional
        Chain ends. Required for a URDF path; for a shipped arm they override the
        defaults.
    active_joints, fixed_positions, tool_offset
        See :func:`lpalfd.kinematics.urdf.arm_from_urdf`. For shipped arms the defaults
        are the 4 paper joints, the other joints at 0, and the model's tool point.
    name : str, optional
        Name of the returned arm (default: the registry name or the URDF robot name).

    Returns
    -------
    Arm
        The human arm has ``home = [0.3, 0.2, -0.5, 1.2]``; robots have ``home=None``.

    Raises
    ------
    ValueError
        Unknown name, missing ``base_link``/``tip_link`` for a path, or URDF problems.
    FileNotFoundError
        If a URDF path does not exist.
    """
    if isinstance(name_or_path, str) and name_or_path.lower() in KNOWN_ARMS:
        key = name_or_path.lower()
        entry = KNOWN_ARMS[key]
        custom_chain = (base_link is not None and base_link != entry.base_link) or (
            tip_link is not None and tip_link != entry.tip_link
        )
        default_active = None if custom_chain else entry.active_joints
        active = tuple(active_joints) if active_joints is not None else default_active
        home = entry.home if active == entry.active_joints and not custom_chain else None
        return arm_from_urdf(
            model_text(key),
            base_link or entry.base_link,
            tip_link or entry.tip_link,
            active_joints=active,
            fixed_positions=fixed_positions
            if fixed_positions is not None
            else dict(entry.fixed_positions),
            tool_offset=tool_offset
            if tool_offset is not None
            else (None if custom_chain else entry.tool_offset),
            home=home,
            name=name or key,
        )
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise LpalfdError(
            f"name_or_path must be an arm name {sorted(KNOWN_ARMS)} or a URDF path, got "
            f"{type(name_or_path).__name__}"
        )
    text = os.fspath(name_or_path)
    looks_like_path = (
        isinstance(name_or_path, os.PathLike)
        or text.lower().endswith((".urdf", ".xml"))
        or os.sep in text
        or "/" in text
        or os.path.exists(text)
    )
    if not looks_like_path:
        raise LpalfdError(f"unknown arm {text!r}; known arms: {sorted(KNOWN_ARMS)} or a URDF path")
    if base_link is None or tip_link is None:
        raise LpalfdError(
            f"base_link and tip_link are required to load an arm from the URDF file {text!r}"
        )
    if not os.path.isfile(text):
        raise FileNotFoundError(f"URDF file not found: {text}")
    return arm_from_urdf(
        text,
        base_link,
        tip_link,
        active_joints=active_joints,
        fixed_positions=fixed_positions,
        tool_offset=tool_offset,
        name=name,
    )


def full_chain(name: str) -> Arm:
    """A shipped arm with every joint of its chain active (the human arm's 7: its wrist
    too), its home the registry's home extended by the other joints at 0 (within the
    limits): the teacher of a pose task (issue 27)."""
    key = name.lower()
    if key not in KNOWN_ARMS:
        raise LpalfdError(f"unknown arm {name!r}; known arms: {sorted(KNOWN_ARMS)}")
    e = KNOWN_ARMS[key]
    full = arm_from_urdf(model_text(key), e.base_link, e.tip_link, name=key)
    if e.home is None:
        return full
    import numpy as np

    home = np.clip(np.zeros(full.n_joints), full.lower, full.upper)
    names = list(full.joint_names)
    for j, v in zip(e.active_joints, e.home, strict=True):
        home[names.index(j)] = v
    return arm_from_urdf(model_text(key), e.base_link, e.tip_link, home=home, name=key)
