"""Paired teacher/robot samples that LPA learns from (steps 2-3 of Fig. 4).

Every babbled robot sample ``(theta_t, x_t)`` is located in the teacher frame,
``x_s = (T_R^H)^-1 x_t``, and the teacher's numerical IK solves for a posture reaching
``x_s`` *starting from* ``f_post^-1(theta_t)``, the teacher posture that looks like the
robot's. Starting there biases the redundant IK toward consistent postures (Figs. 6, 8).
Samples whose IK does not converge are dropped and counted (README "Where we deviate"
23: the paper mentions no loss, and its N counts babbled samples, as ours does).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import LpalfdWarning, as_float_array
from lpalfd.exceptions import LpalfdError

if TYPE_CHECKING:
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.kinematics.arm import Arm


class _Alignment(Protocol):
    def to_teacher(self, points: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class Correspondences:
    """Paired samples: ``source[i]`` (teacher) corresponds to ``target[i]`` (robot).

    Attributes
    ----------
    source : ndarray of shape (N, n_teacher_joints + dim)
        Teacher joints then teacher end-effector (teacher frame): ``[joints, task]``
        vectors of the task space (:mod:`lpalfd.taskspace`; ``dim`` = 3 for positions).
    target : ndarray of shape (N, n_robot_joints + dim)
        Robot joints then robot end-effector (robot frame).
    n_dropped : int
        Babbled samples dropped because the teacher IK did not converge.
    kept : ndarray of bool, shape (N_babbled,)
        Which babbled samples were kept.
    ik_residual : ndarray of shape (N_babbled,)
        Final teacher IK residual of every babbled sample (m).
    """

    source: NDArray[np.float64]
    target: NDArray[np.float64]
    n_dropped: int
    kept: NDArray[np.bool_]
    ik_residual: NDArray[np.float64]

    @property
    def n_samples(self) -> int:
        """Number of kept pairs."""
        return int(self.source.shape[0])

    def summary(self) -> dict[str, Any]:
        """Counts for logs."""
        return {
            "n_babbled": int(self.kept.size),
            "n_kept": self.n_samples,
            "n_dropped": self.n_dropped,
            "max_ik_residual_kept_m": float(self.ik_residual[self.kept].max())
            if self.n_samples
            else float("nan"),
        }


def generate_correspondences(
    teacher: Arm,
    robot_q: ArrayLike,
    robot_x: ArrayLike,
    mapping: PostureMapping,
    alignment: _Alignment,
    *,
    tol: float = 1e-5,
    max_iter: int = 200,
    min_kept_fraction: float = 0.5,
) -> Correspondences:
    """Pair robot babbling with teacher postures by biased IK on the teacher model.

    Parameters
    ----------
    teacher : Arm
        Teacher model (human arm, or a robot teacher whose model is known).
    robot_q : array_like of shape (N, n_robot_joints)
        Babbled robot postures.
    robot_x : array_like of shape (N, 3)
        Their end-effector positions in the robot frame.
    mapping : PostureMapping
        Teacher -> robot posture mapping ``f_post``.
    alignment : WorkspaceAlignment or FixedAlignment
        Anything with ``to_teacher(points)`` (``(T_R^H)^-1``).
    tol : float
        IK position tolerance (m) for a sample to be kept.
    max_iter : int
        IK iterations.
    min_kept_fraction : float
        Warn when fewer samples than this fraction converge (usually a wrong
        alignment or posture mapping).

    Returns
    -------
    Correspondences
    """
    q = as_float_array(robot_q, "robot_q", ndim=2, n_cols=mapping.n_target)
    x = teacher.task_space.points(robot_x, "robot_x")
    if x.shape[0] != q.shape[0]:
        raise LpalfdError(f"robot_q has {q.shape[0]} rows but robot_x has {x.shape[0]}")
    if mapping.n_source != teacher.n_joints:
        raise LpalfdError(
            f"the posture mapping expects {mapping.n_source} teacher joints, "
            f"the teacher {teacher.name!r} has {teacher.n_joints}"
        )
    x_s = alignment.to_teacher(x)
    q_init = teacher.clip(mapping.inverse(q))
    res = teacher.ik(x_s, q_init, tol=tol, max_iter=max_iter)
    kept = np.asarray(res.converged, dtype=bool)
    n_dropped = int((~kept).sum())
    if kept.size and kept.mean() < min_kept_fraction:
        warnings.warn(
            f"only {kept.sum()} of {kept.size} babbled samples could be reached by the "
            f"teacher {teacher.name!r}: check the workspace alignment and posture mapping",
            LpalfdWarning,
            stacklevel=2,
        )
    q_t = res.q[kept]
    # teacher end-effector from its own FK, so the source domain is kinematically exact
    space = teacher.task_space
    source = (
        space.join(q_t, teacher.fk(q_t))
        if kept.any()
        else np.empty((0, space.width(teacher.n_joints)))
    )
    target = space.join(q[kept], x[kept])
    return Correspondences(
        source=source,
        target=target,
        n_dropped=n_dropped,
        kept=kept,
        ik_residual=np.asarray(res.residual, dtype=float),
    )
