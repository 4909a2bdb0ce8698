"""From a skill's rollout to what a robot controller plays.

* :func:`goal_from_xyz` — a new goal given in task space (teacher or robot frame), turned
  into joints through the forward model learned from the babbling (no robot model);
* :func:`controller_trajectory` — every robot joint (held ones at their value), with
  velocities and accelerations, checked against the joint velocity/acceleration limits
  and, when asked, stretched in time to respect them.

The JointTrajectory export is :mod:`lpalfd.skills.joint_trajectory`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.correspondence.coverage import PLAN_ADVICE
from lpalfd.exceptions import ConfigError, DataError
from lpalfd.skills.timing import LimitCheck, joint_derivatives, respect_limits
from lpalfd.taskspace import POSITION
from lpalfd.transfer.model import TransferModel
from lpalfd.transfer.skill import Skill

__all__ = ["ControllerTrajectory", "controller_trajectory", "goal_from_xyz", "limits_vector"]

FloatArray = NDArray[np.float64]
_FRAMES = ("teacher", "robot")


def goal_from_xyz(
    skill: Skill, model: TransferModel, xyz: ArrayLike, *, frame: str = "teacher"
) -> FloatArray:
    """Robot joints that put the end-effector at ``xyz`` (m), from the babbling alone.

    ``frame="teacher"``: ``xyz`` is in the demonstrations' frame (located in the robot
    frame by the skill's ``T_R^H``); ``"robot"``: in the robot's base frame. The IK runs
    on the learned forward model from the skill's goal posture, so the new goal keeps the
    demonstrated posture as far as it can.

    Raises
    ------
    DataError
        When the point cannot be reached within the babbled joint ranges.
    """
    if frame not in _FRAMES:
        raise ConfigError(f"frame must be one of {_FRAMES}, got {frame!r}")
    p = POSITION.check_one(xyz, "goal xyz")
    target = p if frame == "robot" else POSITION.transform(skill.alignment, p)
    forward = model.forward_model()
    if forward is None:
        raise DataError("the model holds no babbled joints: a task-space goal needs them")
    start = np.clip(skill.dmp.goal_, forward.lower, forward.upper)
    res = forward.ik(target[None], start[None], tol=1e-4, max_iter=200)
    if not bool(res.converged[0]):
        raise DataError(
            f"the goal {p.tolist()} ({frame} frame) cannot be reached within the babbled "
            f"region (closest {res.residual[0] * 1000:.1f} mm away): babble around it ({PLAN_ADVICE})"
        )
    return res.q[0]


def limits_vector(
    limits: Mapping[str, float] | Sequence[float] | float | None,
    names: Sequence[str],
    what: str,
) -> FloatArray | None:
    """Per-joint limits in ``names`` order from a mapping, a list or one number."""
    if limits is None:
        return None
    if isinstance(limits, Mapping):
        missing = [n for n in names if n not in limits]
        if missing:
            raise ConfigError(f"{what}: no limit for joint(s) {missing}")
        vals = [limits[n] for n in names]
    elif np.isscalar(limits):
        vals = [float(limits)] * len(names)  # type: ignore[arg-type]
    else:
        vals = list(limits)  # type: ignore[arg-type]
        if len(vals) != len(names):
            raise ConfigError(
                f"{what}: {len(vals)} values for the {len(names)} joints {list(names)}"
            )
    out = as_float_array(vals, what, ndim=1)
    if np.any(out <= 0):
        raise ConfigError(f"{what} must be > 0, got {out.tolist()}")
    return out


@dataclass(frozen=True)
class ControllerTrajectory:
    """Every robot joint over time, as a controller plays it."""

    t: FloatArray
    joint_names: list[str]
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    check: LimitCheck | None

    def columns(self, derivatives: bool) -> tuple[list[str], FloatArray]:
        """CSV header and data: ``t``, the positions, and (``derivatives``) ``<joint>_vel``,
        ``<joint>_acc``."""
        names = ["t", *self.joint_names]
        data = [self.t[:, None], self.positions]
        if derivatives:
            names += [f"{n}_vel" for n in self.joint_names]
            names += [f"{n}_acc" for n in self.joint_names]
            data += [self.velocities, self.accelerations]
        return names, np.hstack(data)


def controller_trajectory(
    skill: Skill,
    t: ArrayLike,
    q: ArrayLike,
    *,
    velocity_limits: Any = None,
    acceleration_limits: Any = None,
    respect: bool = False,
) -> ControllerTrajectory:
    """The rollout ``(t, q)`` of ``skill`` for a controller.

    Limits (rad/s, rad/s^2: a mapping joint -> value over :attr:`Skill.all_joints`, a
    list in that order, or one number) are checked; when exceeded, ``respect=True``
    stretches the duration uniformly (the path is unchanged) by the factor needed,
    otherwise an :class:`~lpalfd.exceptions.LpalfdWarning` gives that factor.
    """
    names = skill.all_joints
    q_all = skill.full_trajectory(q)
    ta = as_float_array(t, "t", ndim=1, min_rows=2)
    vmax = limits_vector(velocity_limits, names, "velocity limits")
    amax = limits_vector(acceleration_limits, names, "acceleration limits")
    check = None
    if vmax is not None or amax is not None:
        ta, check = respect_limits(
            ta,
            q_all,
            velocity_limits=vmax,
            acceleration_limits=amax,
            joint_names=names,
            action="stretch" if respect else "warn",
        )
        if respect and check.factor > 1:
            from lpalfd.io.limits import MAX_TRAJECTORY_SECONDS, check_size

            # a limit of 1e-300 rad/s stretched a rollout to 1.7e300 s, exit 0
            check_size(
                float(ta[-1] - ta[0]),
                f"the trajectory stretched x{check.factor:.3g} to respect the joint limits "
                "(are they in rad/s, rad/s^2?)",
                maximum=MAX_TRAJECTORY_SECONDS,
                unit="s",
            )
    qd, qdd = joint_derivatives(ta, q_all)
    return ControllerTrajectory(ta, list(names), q_all, qd, qdd, check)
