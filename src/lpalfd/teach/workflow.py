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
]


def fit_model(
    babble_q: ArrayLike,
    babble_x: ArrayLike,
    config: TeachConfig,
    demos: Sequence[Demo],
    *,
    tune: bool = False,
    progress: bool = True,
    babble_info: dict[str, Any] | None = None,
) -> TransferModel:
    """Learn the transfer model of the configured robot from its babbling.

    See :func:`lpalfd.transfer.model.fit_transfer_model`.
    """
    return fit_transfer_model(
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
    )


def transfer(
    model: TransferModel, demos: Sequence[Demo], *, progress: bool = True, model_path: str = ""
) -> Skill:
    """Map the demonstrations to the robot and fit the skill's DMP (:func:`make_skill`)."""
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
    """Simulated motor babbling around ``home`` (default: the middle of the joint limits)."""
    from lpalfd.correspondence.babbling import babble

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
) -> list[Demo]:
    """Read several demonstration files (names made unique)."""
    demos = [read_demo(p, teacher_joints, drop_invalid=drop_invalid) for p in paths]
    seen: dict[str, int] = {}
    for d in demos:
        if d.name in seen:
            seen[d.name] += 1
            d.name = f"{d.name}#{seen[d.name]}"
        else:
            seen[d.name] = 0
    return demos
