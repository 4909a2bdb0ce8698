"""Workspace alignment ``T_R^H`` between the teacher's and the robot's task spaces (Fig. 9).

1. The babbled robot postures are mapped into the teacher's joint space with the
   inverse posture mapping and put through the teacher's forward kinematics, giving
   auxiliary points ``x_aux`` in the teacher frame, paired with the robot points.
2. ``T_aux``: least-squares affine map robot points -> ``x_aux`` (pairs are known).
3. ``T_aux^H``: the rough alignment (Eqs. 1-2) of ``x_aux`` onto the demonstrations
   (no pairs: Gaussians matched by KL).
4. robot -> teacher is ``T_aux^H ∘ T_aux``; ``T_R^H`` (teacher -> robot) is its inverse.

Which rough alignment: the paper uses the general solution of Eq. (2) (translation,
rotation and scaling). It makes the demonstrations' Gaussian match that of the babbled
points, so the letter drawn by the robot takes the size and orientation of the
*babbling cloud*: on our set-ups it scaled letters by a further 1.5x and rotated them
by about 48 degrees, and the robot then drew larger, turned letters (mapping errors 2-3x
larger). Since ``T_aux`` already relates the two frames through the posture mapping,
we default to the translation-only variant the paper mentions before Eq. (2)
(``mode="translation"``): the demonstrations keep their orientation and are scaled by
``T_aux`` alone (the robot's size relative to the teacher). ``mode="full"`` is the
paper's variant.

Following footnote 3 of the paper, ``T_R^H`` maps teacher-frame points into the robot
frame and its inverse maps robot points into the teacher frame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, as_points
from lpalfd.alignment.rough import AffineTransform, RoughAlignment, RoughMode, fit_affine

if TYPE_CHECKING:
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.kinematics.arm import Arm


class WorkspaceAlignment:
    """Learn ``T_R^H`` from babbling data, a posture mapping and the demonstrations.

    Parameters
    ----------
    teacher : Arm
        The teacher's arm model (the human model, or a robot teacher with known model).
    mapping : PostureMapping
        Teacher -> robot posture mapping.
    mode : {"translation", "rotation", "full"}
        Rough-alignment variant (see :class:`lpalfd.alignment.rough.RoughAlignment`);
        ``"full"`` is the paper's Eq. (2), ``"translation"`` (default) the variant that
        keeps the demonstrations' size and orientation (see the module docstring).

    Attributes
    ----------
    aux_ : AffineTransform
        ``T_aux``: robot points -> auxiliary teacher-frame points.
    rough_ : RoughAlignment
        ``T_aux^H``: auxiliary points -> demonstrations.
    robot_to_teacher_ : AffineTransform
        ``(T_R^H)^-1``.
    teacher_to_robot_ : AffineTransform
        ``T_R^H``.
    aux_residual_ : float
        RMS residual (m) of the auxiliary fit, a measure of how differently the two arms
        are built.
    """

    def __init__(
        self, teacher: Arm, mapping: PostureMapping, mode: RoughMode = "translation"
    ) -> None:
        self.teacher = teacher
        self.mapping = mapping
        self.mode = mode

    def fit(self, robot_q: ArrayLike, robot_x: ArrayLike, demos_x: ArrayLike) -> WorkspaceAlignment:
        """Fit from robot babbling ``(q, x)`` and the demonstrations' task-space points.

        Parameters
        ----------
        robot_q : array_like of shape (N, n_robot_joints)
        robot_x : array_like of shape (N, 3)
        demos_x : array_like of shape (T, 3)
            All demonstration points in the teacher frame, stacked.
        """
        q = as_float_array(robot_q, "robot_q", ndim=2, n_cols=self.mapping.n_target, min_rows=4)
        x = as_points(robot_x, "robot_x", min_rows=4)
        if x.shape[0] != q.shape[0]:
            raise ValueError(f"robot_q has {q.shape[0]} rows but robot_x has {x.shape[0]}")
        demos = as_points(demos_x, "demos_x", min_rows=4)
        q_teacher = self.teacher.clip(self.mapping.inverse(q))
        x_aux = self.teacher.fk(q_teacher)
        self.aux_ = fit_affine(x, x_aux)
        self.aux_residual_ = float(np.sqrt(np.mean(np.sum((self.aux_(x) - x_aux) ** 2, axis=1))))
        self.rough_ = RoughAlignment(mode=self.mode).fit(x_aux, demos)
        self.robot_to_teacher_ = self.rough_.transform_.compose(self.aux_)
        self.teacher_to_robot_ = self.robot_to_teacher_.inverse()
        return self

    @classmethod
    def from_matrix(cls, teacher_to_robot: ArrayLike) -> FixedAlignment:
        """A fixed, already known ``T_R^H`` (4x4 homogeneous matrix)."""
        return FixedAlignment(AffineTransform(np.asarray(teacher_to_robot, dtype=float)))

    def to_robot(self, points: ArrayLike) -> NDArray[np.float64]:
        """Teacher-frame points -> robot frame (``T_R^H``)."""
        self._check_fitted()
        return self.teacher_to_robot_(points)

    def to_teacher(self, points: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame points -> teacher frame (``(T_R^H)^-1``)."""
        self._check_fitted()
        return self.robot_to_teacher_(points)

    def _check_fitted(self) -> None:
        if not hasattr(self, "teacher_to_robot_"):
            raise ValueError(
                "WorkspaceAlignment is not fitted: call fit(robot_q, robot_x, demos_x)"
            )

    def summary(self) -> dict[str, Any]:
        """Diagnostics for logs and saved models."""
        self._check_fitted()
        return {
            "mode": self.mode,
            "aux_residual_m": self.aux_residual_,
            "scale_teacher_to_robot": self.teacher_to_robot_.scale(),
            "kl_before": self.rough_.kl_before_,
            "kl_after": self.rough_.kl_after_,
            "teacher_to_robot": self.teacher_to_robot_.to_list(),
        }


class FixedAlignment:
    """A known workspace alignment with the same interface as a fitted one."""

    def __init__(self, teacher_to_robot: AffineTransform) -> None:
        self.teacher_to_robot_ = teacher_to_robot
        self.robot_to_teacher_ = teacher_to_robot.inverse()

    def to_robot(self, points: ArrayLike) -> NDArray[np.float64]:
        """Teacher-frame points -> robot frame."""
        return self.teacher_to_robot_(points)

    def to_teacher(self, points: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame points -> teacher frame."""
        return self.robot_to_teacher_(points)
