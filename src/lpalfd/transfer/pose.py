"""The chain's steps for a pose task: the hand's orientation transferred too (issue 27).

:func:`lpalfd.transfer.model.fit_transfer_model` and :func:`lpalfd.transfer.skill.make_skill`
call these where the skill reproduces the hand's pose (``[fit] task``, :func:`wants_pose`):

* the babbling's tool orientations become pose samples (:data:`SPACE`, position plus
  the rotation matrix's nine entries, the form ``bench/bench_pose_features.py`` chose);
* the correspondences pair poses with the human arm's 7 joints
  (:mod:`lpalfd.correspondence.pose`), located by ``T_R^H`` and the tool offset ``R_c``;
* a demonstration's target in the robot frame is its points moved by ``T_R^H`` and its
  orientations ``turn @ R_d @ R_c^T`` (:func:`demo_target`);
* the teacher's joints along a demonstration come from its pose IK
  (:func:`teacher_pose_trajectory`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.correspondence.pose import POSE_TOL_RAD, teacher_pose_path
from lpalfd.exceptions import ConfigError, DataError
from lpalfd.io.tables import Demo
from lpalfd.taskspace.pose import PoseSpace

__all__ = [
    "SPACE",
    "demo_target",
    "pose_samples",
    "teacher_pose_trajectory",
    "wants_pose",
]

FloatArray = NDArray[np.float64]

#: The pose samples' features: position + the rotation matrix (bench_pose_features).
SPACE = PoseSpace("matrix")


def wants_pose(task: str, babble_rotations: Any, demos: Sequence[Demo]) -> bool:
    """Whether the transfer is a pose task (``[fit] task``: auto / position / pose).

    ``"pose"`` needs the babbling's orientations and every demonstration's (a one-line
    error says which is missing); ``"auto"`` is the pose exactly when both are there.
    """
    has_b = babble_rotations is not None
    missing = [d.name for d in demos if getattr(d, "orientations", None) is None]
    if task == "position":
        return False
    if task == "pose":
        if not has_b:
            raise ConfigError(
                "[fit] task = 'pose' needs the babbling's tool orientations (qx, qy, qz, qw "
                "columns, or a bag's pose / TF orientation)"
            )
        if missing:
            raise ConfigError(
                f"[fit] task = 'pose' needs every demonstration's hand orientation; "
                f"{', '.join(repr(m) for m in missing[:3])} "
                f"{'has' if len(missing) == 1 else 'have'} none"
            )
        return True
    if task != "auto":
        raise ConfigError(f"task must be one of auto, position, pose, got {task!r}")
    return has_b and not missing and bool(demos)


def pose_samples(x: ArrayLike, rotations: ArrayLike) -> FloatArray:
    """Pose samples ``(N, 12)`` of tool points ``(N, 3)`` and orientations ``(N, 3, 3)``."""
    return SPACE.from_frames(x, rotations)


def demo_target(
    alignment: Any, offset: ArrayLike, points: ArrayLike, rotations: ArrayLike
) -> FloatArray:
    """A demonstration's pose target in the robot frame ``(T, 12)``.

    ``alignment``: ``T_R^H`` (teacher -> robot; an AffineTransform or a (4, 4) matrix);
    ``offset``: the tool offset ``R_c`` (:func:`lpalfd.correspondence.pose.tool_offset`).
    The points move as positions do; the hand's orientation ``R_d`` asks the tool for
    ``turn @ R_d @ R_c^T``.
    """
    p = as_float_array(points, "points", ndim=2, n_cols=3)
    r = as_float_array(rotations, "rotations", ndim=3)
    rc = as_float_array(offset, "offset", ndim=2)
    return SPACE.transform(alignment, SPACE.from_frames(p, r @ rc.T))


def teacher_pose_trajectory(
    demo: Demo, teacher: Any, home: ArrayLike, *, tol: float = 1e-4
) -> FloatArray:
    """The teacher's joints ``(T, n)`` reaching a demonstration's hand poses.

    Each sample's pose IK starts from the previous sample's solution (the first from
    ``home``), so the trajectory stays on one branch of the redundant arm.
    """
    if demo.points is None or demo.orientations is None:
        raise DataError(f"demonstration {demo.name!r} has no hand orientation")
    p = as_float_array(demo.points, f"demonstration {demo.name!r}", ndim=2, n_cols=3)
    r = np.asarray(demo.orientations, float)
    # the whole path from home first (one batched solve), then each sample again from its
    # predecessor's solution where that is closer to it
    q, ok, dp, da = teacher_pose_path(teacher, p, r, np.tile(home, (p.shape[0], 1)), tol=tol)
    for i in range(1, p.shape[0]):
        qi, oki, dpi, dai = teacher_pose_path(
            teacher, p[i : i + 1], r[i : i + 1], q[i - 1 : i], tol=tol
        )
        if oki[0] and (not ok[i] or np.abs(qi[0] - q[i - 1]).max() < np.abs(q[i] - q[i - 1]).max()):
            q[i], ok[i], dp[i], da[i] = qi[0], True, dpi[0], dai[0]
    if not ok.all():
        i = int(np.argmax(~ok))
        raise DataError(
            f"the teacher {teacher.name!r} cannot take demonstration {demo.name!r}'s hand "
            f"pose at sample {i} (position {dp[i] * 1000:.2f} mm, orientation "
            f"{np.rad2deg(da[i]):.2f} deg off; within {tol * 1000:g} mm and "
            f"{np.rad2deg(POSE_TOL_RAD):g} deg needed): the orientations must be the hand's, "
            "in the teacher's frame"
        )
    return q
