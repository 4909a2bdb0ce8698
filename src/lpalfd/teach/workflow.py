"""Teach your own robot, the Python API: a ``robot.toml``, babbling data and demonstrations
in, a model and a skill out (no robot model).

>>> from lpalfd.teach import workflow as tw
>>> cfg = tw.load_config("robot.toml")                      # doctest: +SKIP
>>> q, x, _ = tw.read_babbling("babble.csv", cfg.joints)    # doctest: +SKIP
>>> demos = tw.read_demos(["demo1.csv"], cfg.teacher.load().joint_names)  # doctest: +SKIP
>>> model = tw.fit_model(q, x, cfg, demos)                  # doctest: +SKIP
>>> model.save("model.npz")                                 # doctest: +SKIP
>>> skill = tw.transfer(model, demos)                       # doctest: +SKIP
>>> t, traj = skill.rollout()                               # doctest: +SKIP

This module only turns the configuration into calls of the transfer core
(:mod:`lpalfd.transfer`), the one chain that the paper's experiments use too.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_random_state
from lpalfd.io.tables import Demo, read_babbling, read_demo
from lpalfd.teach.config import TeachConfig, load_config
from lpalfd.transfer import defaults
from lpalfd.transfer.model import TransferModel, fit_transfer_model
from lpalfd.transfer.skill import Skill, make_skill

TeachModel = TransferModel  # the name of lpalfd 0.1

__all__ = [
    "fit_model",
    "load_config",
    "load_skill",
    "plot_skill",
    "read_babbling",
    "read_demo",
    "read_demos",
    "rollout",
    "save_skill",
    "simulate_babbling",
    "transfer",
    "warn_position_only",
]


def warn_position_only(demos: Sequence[Demo], task: str = "position") -> None:
    """One :class:`~lpalfd.exceptions.LpalfdWarning` line when a demonstration holds the
    hand's orientation (``t, x, y, z, qx, qy, qz, qw``) that a ``task = "position"``
    transfer does not use (a model fitted on babbling without the tool's orientation, or
    ``[fit] task = "position"``, or a command that follows positions only): the
    orientation must not be dropped silently."""
    import warnings

    from lpalfd.exceptions import LpalfdWarning

    if task == "pose":
        return
    posed = [d.name for d in demos if getattr(d, "orientations", None) is not None]
    if posed:
        names = ", ".join(repr(n) for n in posed[:4]) + (" ..." if len(posed) > 4 else "")
        warnings.warn(
            f"demonstration(s) {names}: the hand's orientation (qx, qy, qz, qw) was read, "
            "but this transfer uses the hand's position only (a pose transfer needs the "
            'babbling\'s tool orientation and [fit] task = "auto" or "pose")',
            LpalfdWarning,
            stacklevel=3,
        )


def babbling_has_orientation(path: str | os.PathLike[str], bag: dict[str, Any] | None) -> bool:
    """Whether a babbling file holds the tool's orientation: a table's ``qx, qy, qz, qw``
    columns (its header), a ROS recording's pose topic with an orientation."""
    from lpalfd.teach.readers import BABBLING_READERS, reader_for

    p = Path(path)
    reader = reader_for(p, BABBLING_READERS, "babbling")
    return reader.has_orientation is not None and bool(reader.has_orientation(p, bag))


def fit_model(
    babble_q: ArrayLike,
    babble_x: ArrayLike,
    config: TeachConfig,
    demos: Sequence[Demo],
    *,
    tune: bool = False,
    progress: bool = True,
    babble_info: dict[str, Any] | None = None,
    times: ArrayLike | None = None,
    babble_rotations: ArrayLike | None = None,
) -> TransferModel:
    """Learn the transfer model of the configured robot from its babbling.

    ``times``: the babbling rows' time stamps when it is a recording
    (:func:`babbling_times`). See :func:`lpalfd.transfer.model.fit_transfer_model`.
    ``babble_rotations``: the tool's orientations (a pose task, ``[fit] task``).
    """
    model = fit_transfer_model(
        babble_q,
        babble_x,
        demos,
        joints=config.joints,
        mapping=None if config.auto_mapping else config.mapping,
        teacher=config.teacher,
        teacher_home=config.teacher_home,
        robot_home=config.robot_home,
        settings=config.settings(),
        robot_name=config.robot_name,
        tune=tune,
        progress=progress,
        babble_info=babble_info,
        fixed=config.fixed,
        order=config.order,
        limits={
            "velocity": config.velocity_limits or {},
            "acceleration": config.acceleration_limits or {},
            # how far a planned round may go (lpalfd plan-babbling), kept in the model
            "position_lower": {j: lo for j, (lo, _) in (config.position_limits or {}).items()},
            "position_upper": {j: hi for j, (_, hi) in (config.position_limits or {}).items()},
        },
        times=times,
        babble_rotations=babble_rotations,
    )
    warn_position_only(demos, model.task)
    # how people's motion is read (skeleton, BVH, C3D): transfer reads it the same way
    model.summary["demonstration_options"] = dict(config.people)
    return model


def transfer(
    model: TransferModel, demos: Sequence[Demo], *, progress: bool = True, model_path: str = ""
) -> Skill:
    """Map the demonstrations to the robot and fit the skill's DMP (:func:`make_skill`).

    A demonstration's orientation that the model does not use is said
    (:func:`warn_position_only`)."""
    warn_position_only(demos, model.task)
    return make_skill(model, demos, progress=progress, model_path=model_path)


def _as_skill(skill: Skill | dict[str, Any]) -> Skill:
    return skill if isinstance(skill, Skill) else Skill.from_dict(skill)


def save_skill(skill: Skill | dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write ``skill.json`` atomically."""
    return _as_skill(skill).save(path)


def load_skill(path: str | os.PathLike[str]) -> Skill:
    """Read and check a ``skill.json``."""
    return Skill.load(path)


def rollout(
    skill: Skill | dict[str, Any],
    *,
    start: ArrayLike | None = None,
    goal: ArrayLike | None = None,
    duration: float | None = None,
    dt: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times ``(T,)`` and joints ``(T, n)`` of the skill (:meth:`Skill.rollout`)."""
    return _as_skill(skill).rollout(start=start, goal=goal, duration=duration, dt=dt)


def plot_skill(
    skill: Skill | dict[str, Any],
    path: str | os.PathLike[str],
    *,
    model: TransferModel | None = None,
) -> Path:
    """The skill's figure (:func:`lpalfd.teach.plots.plot_skill`)."""
    from lpalfd.teach.plots import plot_skill as _plot

    return _plot(_as_skill(skill), path, model=model)


def simulate_babbling(
    arm: Any,
    n: int,
    *,
    home: ArrayLike | None = None,
    spread: float = defaults.BABBLE_SPREAD,
    noise: float = 0.0,
    random_state: Any = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Simulated motor babbling around ``home`` (default: the middle of the joint limits).

    ``n`` postures (an integer, at most :data:`lpalfd.io.limits.MAX_BABBLING_SAMPLES`)
    uniformly within ``home +- spread`` (radians, > 0) and the joint limits; ``noise``
    (metres, >= 0) is the standard deviation of Gaussian noise added to the measured
    end-effector positions.

    Raises
    ------
    ConfigError
        If ``n``, ``spread`` or ``noise`` is not a valid number (one line naming it).
    ResourceLimitError
        If ``n`` exceeds the limit or the arrays would not fit in the memory available.
    """
    from lpalfd.correspondence.babbling import babble
    from lpalfd.exceptions import ConfigError
    from lpalfd.io.limits import MAX_BABBLING_SAMPLES, check_memory, check_size

    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ConfigError(f"n (the number of babbling samples) must be an integer >= 1, got {n!r}")
    check_size(n, "n (the number of babbling samples)", maximum=MAX_BABBLING_SAMPLES,
               unit="samples")  # fmt: skip
    if (
        isinstance(noise, bool)
        or not isinstance(noise, int | float | np.integer | np.floating)
        or not (np.isfinite(noise) and noise >= 0)
    ):
        raise ConfigError(f"noise (metres) must be a finite number >= 0, got {noise!r}")
    try:
        spreads = np.asarray(spread, dtype=float)
    except (TypeError, ValueError):
        spreads = np.array(np.nan)
    if spreads.size == 0 or not np.all(np.isfinite(spreads) & (spreads > 0)):
        raise ConfigError(f"spread (radians) must be finite and > 0, got {spread!r}")
    # q, x and the forward kinematics' temporaries, float64
    check_memory(8.0 * 4 * int(n) * (arm.n_joints + 3), f"n = {int(n)} babbling samples")
    h = (arm.lower + arm.upper) / 2 if home is None else as_float_array(home, "home", ndim=1)
    rng = check_random_state(random_state)
    q, x = babble(arm, h, n, spread=spread, random_state=rng)
    if noise > 0:
        x = x + rng.normal(scale=noise, size=x.shape)
    return q, x


def read_demos(
    paths: Sequence[str | os.PathLike[str]],
    teacher_joints: Sequence[str],
    *,
    drop_invalid: bool = False,
    people: dict[str, Any] | None = None,
) -> list[Demo]:
    """Read demonstration files (names made unique).

    A file is, by its content: a wrist path ``t,x,y,z`` or teacher joints ``t,<joints>``
    (:func:`lpalfd.io.tables.read_demo`); a skeleton CSV (``t`` or ``time`` +
    ``<keypoint>_x/_y/_z`` columns, or ``.x``, `` X``: MediaPipe, Kinect, OpenPose, mocap
    markers, per-joint exports of BVH data), a ``.bvh`` or a ``.c3d`` file:
    people's motion, projected onto the shipped human arm model
    (:mod:`lpalfd.data.skeleton`, :mod:`lpalfd.data.mocap`) with the options in
    ``people`` (``arm``, ``units``, ``lowpass_hz``, ``keypoints``/``joints``/``markers``,
    ``missing``; see docs/demonstrations.md).
    """
    from lpalfd.teach.readers import DEMONSTRATION_READERS, reader_for

    opts = dict(people or {})
    demos = []
    for path in paths:
        p = Path(path)
        reader = reader_for(p, DEMONSTRATION_READERS, "demonstration")
        if reader.people and list(teacher_joints) != list(_human_joints()):
            from lpalfd.exceptions import ConfigError

            raise ConfigError(
                f"{p}: people's motion ({reader.name}) is projected onto the human model, but "
                f"the teacher's joints are {list(teacher_joints)}: use the default human teacher"
            )
        demos.append(reader.read(p, teacher_joints, drop_invalid, opts))
    seen: dict[str, int] = {}
    for d in demos:
        if d.name in seen:
            seen[d.name] += 1
            d.name = f"{d.name}#{seen[d.name]}"
        else:
            seen[d.name] = 0
    return demos


def _human_joints() -> tuple[str, ...]:
    from lpalfd.kinematics.registry import load_arm

    return tuple(load_arm("human").joint_names)


#: Babbling table columns read as the rows' time stamps (s): the babbling is a recording.
TIME_COLUMNS = ("t", "time")


def babbling_times(table: Any) -> NDArray[np.float64] | None:
    """The time stamps of a babbling table read by :func:`read_robot_babbling` (its
    ``t`` or ``time`` column, the rows kept), or None: no such column (or no table)."""
    for name in TIME_COLUMNS:
        if table is not None and name in getattr(table, "columns", ()):
            return np.asarray(table.column(name), float)
    return None


def read_robot_babbling(
    path: str | os.PathLike[str],
    joints: Sequence[str],
    *,
    position: Sequence[str] = ("x", "y", "z"),
    drop_invalid: bool = False,
    bag: dict[str, Any] | None = None,
    orientation: bool = False,
) -> tuple[Any, ...]:
    """A robot's babbling from a CSV/NPZ table or a ROS recording.

    Tables: the ``joints`` columns and the measured position columns ``position``; other
    columns (time stamps, other joints) are ignored. ROS 1/2 bags and MCAP files (a
    directory with ``metadata.yaml``, a ``.bag``, ``.db3`` or ``.mcap``): joint positions
    from a ``sensor_msgs/JointState`` topic and the end-effector position from a pose
    topic, paired by time stamp (``bag``: the ``[babbling]`` keys ``joint_topic``,
    ``pose_topic``, ``tolerance``, ``child_frame``, ``time_source``, ``pairing``,
    ``typestore``; :func:`lpalfd.data.rosbag.read_bag_babbling`; an unstamped pose topic
    is paired by the bag's receive time). Positions that look
    like millimetres and joints that look like degrees are warned about.

    ``orientation``: also the end-effector's orientation (issue 27): a table's
    ``qx, qy, qz, qw`` columns, a bag's pose / transform orientations
    (:func:`lpalfd.io.tables.read_babbling`, :func:`lpalfd.data.rosbag.read_bag_babbling`).

    Returns
    -------
    q (N, n), x (N, 3), with ``orientation`` the rotations (N, 3, 3), and the table read
    (``dropped`` rows; for a bag, its pairs' times as a ``t`` column).
    """
    from lpalfd.data.units import check_units
    from lpalfd.teach.readers import BABBLING_READERS, reader_for

    p = Path(path)
    reader = reader_for(p, BABBLING_READERS, "babbling")
    out = reader.read(p, joints, position, drop_invalid, bag, orientation=orientation)
    q, x = out[0], out[1]
    if x.shape[0] and float(np.ptp(x, axis=0).max()) < 1e-9:
        # the alignment said only "source points are degenerate", naming no file
        from lpalfd.exceptions import DataError

        raise DataError(
            f"{p}: the position columns {list(position)} never change (every sample at "
            f"{[round(float(v), 6) for v in x[0]]}): the babbling needs the measured "
            "end-effector position of each sample"
        )
    check_units(x, list(position), "position", source=str(p))
    check_units(q, list(joints), "joint", source=str(p))
    return out
