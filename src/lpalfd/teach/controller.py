"""From a skill's rollout to what a robot controller plays.

* :func:`goal_from_xyz` — a new goal given in task space (teacher or robot frame), turned
  into joints through the forward model learned from the babbling (no robot model);
* :func:`controller_trajectory` — every robot joint (held ones at their value), with
  velocities and accelerations, checked against the joint velocity/acceleration limits
  and, when asked, stretched in time to respect them.

The JointTrajectory export is :mod:`lpalfd.skills.joint_trajectory`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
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

__all__ = [
    "MODEL_NOT_FOUND",
    "ControllerTrajectory",
    "SkillRollout",
    "controller_trajectory",
    "goal_from_xyz",
    "limits_vector",
    "play_skill",
    "skill_model",
    "skill_model_path",
]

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


@dataclass(frozen=True)
class SkillRollout:
    """What :func:`play_skill` returns: the rollout, as a controller plays it, and where
    it will take the robot (estimated from the babbling in the skill's model).

    Attributes
    ----------
    t, q : ndarray (T,), (T, n)
        The DMP's times and babbled joints (:meth:`Skill.rollout`).
    trajectory : ControllerTrajectory
        Every robot joint (held ones at their value) with velocities and accelerations,
        checked against the skill's joint limits (stretched when ``respect_limits``).
    goal : ndarray (n,) or None
        The goal posture given, or found for ``goal_xyz``.
    model : TransferModel or None
        The skill's model, when it was found (``None``: no estimate, ``no_estimate`` why).
    estimate : ErrorEstimate or None
        The rollout against the demonstration's path (default start and goal).
    end_point, end_uncertainty : ndarray (3,), float, or None
        A new start or goal has no demonstrated path: where the rollout ends (robot
        frame, m) and the forward model's uncertainty there.
    no_estimate : str
        Why there is no estimate ("" when there is one, or when the model has no
        babbled joints to estimate from).
    """

    t: FloatArray
    q: FloatArray
    trajectory: ControllerTrajectory
    goal: FloatArray | None = None
    model: TransferModel | None = None
    estimate: Any = None
    end_point: FloatArray | None = None
    end_uncertainty: float | None = None
    no_estimate: str = ""


def skill_model_path(
    skill: Skill, skill_file: str | os.PathLike[str] | None = None, model: Any = None
) -> Path | None:
    """Where the skill's model is: ``model`` as given, else the skill's ``model`` entry
    (a relative entry is relative to the skill file's folder, never to the current one)."""
    if model is not None:
        return Path(model)
    if not skill.model:
        return None
    p = Path(skill.model)
    if p.is_absolute() or skill_file is None:
        return p
    return Path(skill_file).parent / p


def skill_model(
    skill: Skill, skill_file: str | os.PathLike[str] | None = None, model: Any = None
) -> TransferModel | None:
    """The skill's model (:func:`skill_model_path`) loaded, or None when there is no such
    file; a TransferModel given is returned as it is."""
    if isinstance(model, TransferModel):
        return model
    path = skill_model_path(skill, skill_file, model)
    if path is None or not path.is_file():
        return None
    return TransferModel.load(path)


#: :attr:`SkillRollout.no_estimate` when the skill's model file is not there.
MODEL_NOT_FOUND = "the skill's model file was not found"
#: How :func:`play_skill`'s errors name its arguments (the command line names its flags).
_NAMES = {"model": "model", "goal": "goal", "goal_xyz": "goal_xyz"}


def play_skill(
    skill: Skill | str | os.PathLike[str],
    *,
    model: TransferModel | str | os.PathLike[str] | None = None,
    start: ArrayLike | None = None,
    goal: ArrayLike | None = None,
    goal_xyz: ArrayLike | None = None,
    goal_frame: str = "teacher",
    duration: float | None = None,
    dt: float | None = None,
    respect_limits: bool = False,
    estimate: bool = True,
    names: Mapping[str, str] | None = None,
) -> SkillRollout:
    """Play a skill: the one rollout call (``lpalfd rollout`` is this and a file writer).

    Parameters
    ----------
    skill : Skill or path
        A skill, or its ``skill.json``.
    model : TransferModel or path, optional
        For ``goal_xyz`` and the estimate. Default: the model the skill was made with
        (its ``model`` entry, relative to the skill file).
    start, goal : array_like (n,), optional
        Start and goal postures (default the DMP's: the demonstrations').
    goal_xyz : array_like (3,), optional
        A goal position (m) instead of ``goal``, in ``goal_frame`` ("teacher": the
        demonstrations' frame; "robot"), turned into joints by :func:`goal_from_xyz`.
    duration, dt : float, optional
        Seconds (default the demonstrations').
    respect_limits : bool
        Stretch the duration to respect the skill's joint velocity/acceleration limits
        (default: an LpalfdWarning gives the factor needed).
    estimate : bool
        Estimate where the rollout takes the robot (needs the model).
    names : mapping, optional
        How errors name ``model``, ``goal`` and ``goal_xyz`` (``{"model": "--model"}``).

    Raises
    ------
    ConfigError
        ``goal`` with ``goal_xyz``; ``goal_xyz`` without the skill's model; a start, goal,
        duration or dt out of range (:meth:`Skill.rollout`).
    DataError
        A goal position outside the babbled region; a rollout that is not finite.
    """
    from lpalfd.exceptions import LpalfdError
    from lpalfd.transfer.skill import rollout_estimate

    called = _NAMES | dict(names or {})
    skill_file = None
    if not isinstance(skill, Skill):
        skill_file = skill
        skill = Skill.load(skill)
    loaded = model if isinstance(model, TransferModel) else None
    model_arg = None if isinstance(model, TransferModel) else model
    goal_q = goal
    if goal_xyz is not None:
        if goal is not None:
            raise ConfigError(
                f"give either {called['goal']} (joints) or {called['goal_xyz']} (a position), "
                "not both"
            )
        loaded = loaded or skill_model(skill, skill_file, model_arg)
        if loaded is None:
            tried = skill_model_path(skill, skill_file, model_arg)
            raise ConfigError(
                f"{called['goal_xyz']} needs the skill's model"
                + (f" ({tried} not found" if tried else " (the skill names none")
                + f"; pass {called['model']})"
            )
        goal_q = goal_from_xyz(skill, loaded, goal_xyz, frame=goal_frame)
    t, q = skill.rollout(start=start, goal=goal_q, duration=duration, dt=dt)
    if not (np.isfinite(t).all() and np.isfinite(q).all()):
        raise DataError(
            f"the rollout of {skill_file or 'the skill'} is not finite (NaN/inf): the skill "
            "file is damaged"
        )
    lim = skill.limits
    traj = controller_trajectory(
        skill, t, q, velocity_limits=lim.get("velocity") or None,
        acceleration_limits=lim.get("acceleration") or None, respect=respect_limits,
    )  # fmt: skip
    out = SkillRollout(t, q, traj, goal=None if goal_q is None else np.asarray(goal_q, float))
    if not estimate:
        return out
    if loaded is None:
        try:
            loaded = skill_model(skill, skill_file, model_arg)
        except LpalfdError as exc:
            return dataclasses.replace(out, no_estimate=str(exc))
    if loaded is None:
        return dataclasses.replace(out, no_estimate=MODEL_NOT_FOUND)
    out = dataclasses.replace(out, model=loaded)
    if start is not None or goal_q is not None:
        fwd = loaded.forward_model()
        if fwd is None:
            return out
        last = np.clip(q[-1:], fwd.lower, fwd.upper)
        return dataclasses.replace(
            out, end_point=fwd.fk(last)[0], end_uncertainty=float(fwd.fk_uncertainty(last)[0])
        )
    return dataclasses.replace(out, estimate=rollout_estimate(skill, loaded, q))
