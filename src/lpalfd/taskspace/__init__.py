"""What a task-space sample is (issue 27): :class:`TaskSpace`, its spaces and rotation
features.

* :mod:`.base`: the :class:`TaskSpace` contract, :data:`POSITION` and :func:`task_space`;
* :mod:`.rotations`: rotation matrices <-> feature vectors (``6d``, ``matrix``,
  ``rotvec``, ``quat``);
* :mod:`.pose`: :class:`PoseSpace`, position plus orientation features;
* :mod:`.registry`: :func:`task_space`, the spaces by name.

This package sits just above :mod:`lpalfd._checks`: every layer may use it.
"""

from lpalfd.taskspace.base import POSITION, PositionSpace, TaskSpace
from lpalfd.taskspace.pose import PoseSpace
from lpalfd.taskspace.registry import SPACES, task_space
from lpalfd.taskspace.rotations import ROTATION_FORMS, from_features, to_features

__all__ = [
    "POSITION",
    "ROTATION_FORMS",
    "SPACES",
    "PoseSpace",
    "PositionSpace",
    "TaskSpace",
    "from_features",
    "task_space",
    "to_features",
]
