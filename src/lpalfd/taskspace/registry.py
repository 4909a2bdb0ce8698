"""Task spaces by name: :func:`task_space` (``"position"``, ``"pose-matrix"``, ...)."""

from __future__ import annotations

from lpalfd.exceptions import ConfigError
from lpalfd.taskspace.base import POSITION, TaskSpace
from lpalfd.taskspace.pose import PoseSpace
from lpalfd.taskspace.rotations import ROTATION_FORMS

__all__ = ["SPACES", "task_space"]

#: Every task space by the name saved models and configuration use.
SPACES: dict[str, TaskSpace] = {
    POSITION.name: POSITION,
    **{f"pose-{f}": PoseSpace(f) for f in ROTATION_FORMS},
}


def task_space(name: str | TaskSpace) -> TaskSpace:
    """The task space called ``name`` (``"position"``, ``"pose-matrix"``, ``"pose-6d"``,
    ...; a :class:`~lpalfd.taskspace.base.TaskSpace` is returned as is).

    Raises
    ------
    ConfigError
        For an unknown name; the message lists the known ones.
    """
    if isinstance(name, TaskSpace):
        return name
    try:
        return SPACES[str(name)]
    except KeyError:
        raise ConfigError(
            f"unknown task space {name!r}; choose one of: {', '.join(SPACES)}"
        ) from None
