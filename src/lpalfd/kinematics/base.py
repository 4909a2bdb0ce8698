"""What every kinematic model in lpalfd offers: the :class:`KinematicModel` protocol.

An arm from a URDF (:class:`~lpalfd.kinematics.arm.Arm`) and an arm known only by its
babbling (:mod:`lpalfd.kinematics.learned`) are used interchangeably by the transfer
chain (as teacher, for correspondences, for refinement and scoring), so they share
this contract.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.exceptions import LpalfdError
from lpalfd.taskspace import TaskSpace

__all__ = ["IKResult", "JointRangeMixin", "KinematicModel"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class IKResult:
    """Result of an inverse-kinematics solve.

    Attributes
    ----------
    q : numpy.ndarray, shape (M, n)
        Joint solutions, always within the joint limits (for unconverged targets:
        the best posture found).
    residual : numpy.ndarray, shape (M,)
        Final Euclidean position error of each target, metres.
    converged : numpy.ndarray of bool, shape (M,)
        ``residual <= tol``.
    n_iter : int
        Iterations run (for trajectories: the maximum over the points).
    """

    q: FloatArray
    residual: FloatArray
    converged: NDArray[np.bool_]
    n_iter: int

    @property
    def success_rate(self) -> float:
        """Fraction of converged targets."""
        return float(np.mean(self.converged)) if self.converged.size else 1.0


@runtime_checkable
class KinematicModel(Protocol):
    """Kinematics of a serial arm in its task space, batched over samples.

    Arrays are ``(n_samples, n_joints)`` joint angles (radians, or metres for prismatic
    joints) and ``(n_samples, task_space.dim)`` task-space samples (for
    :data:`lpalfd.taskspace.POSITION`, the only space today: tool-point positions in
    metres, base frame).
    """

    name: str
    task_space: TaskSpace
    joint_names: tuple[str, ...]
    n_joints: int
    lower: FloatArray
    upper: FloatArray

    def fk(self, q: ArrayLike) -> FloatArray:
        """Task-space samples ``(N, task_space.dim)`` of postures ``(N, n)``."""
        ...

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Task-space Jacobians ``(N, task_space.dim, n)``."""
        ...

    def clip(self, q: ArrayLike) -> FloatArray:
        """Postures clipped into the joint limits."""
        ...

    def ik(self, targets: ArrayLike, q0: ArrayLike, **kw: Any) -> IKResult:
        """Batched IK, each target from its own start (no restarts)."""
        ...


class JointRangeMixin:
    """Posture validation, clipping and range checks shared by every kinematic model.

    Needs ``name``, ``joint_names``, ``n_joints``, ``lower`` and ``upper``; ``_RANGE``
    names the range in messages ("limits" for a URDF arm, "babbled range" for a model
    learned from babbling).
    """

    name: str
    joint_names: tuple[str, ...]
    n_joints: int
    lower: FloatArray
    upper: FloatArray
    _RANGE = "limits"

    def _as_q(self, q: ArrayLike, name: str) -> tuple[FloatArray, bool]:
        """Validate ``(N, n)`` or ``(n,)`` joint values; returns 2-D array + was-1-D flag."""
        arr = as_float_array(q, name, min_rows=0)
        single = arr.ndim == 1
        if single:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.n_joints:
            raise LpalfdError(
                f"{name} must have shape (N, {self.n_joints}) or ({self.n_joints},) for "
                f"arm {self.name!r} (joints {self.joint_names}), got shape {np.shape(q)}"
            )
        return arr, single

    def clip(self, q: ArrayLike) -> FloatArray:
        """Clip joint values into the joint range; same shape as ``q``."""
        arr, single = self._as_q(q, "q")
        out = np.clip(arr, self.lower, self.upper)
        return out[0] if single else out

    def check_limits(self, q: ArrayLike, name: str = "q", *, atol: float = 1e-9) -> FloatArray:
        """Return ``q`` as a float array; ``LpalfdError`` naming the first sample and joint
        outside the range (``atol`` absorbs round-off of mapped postures)."""
        arr, single = self._as_q(q, name)
        bad = (arr < self.lower - atol) | (arr > self.upper + atol)
        if np.any(bad):
            r, c = np.argwhere(bad)[0]
            where = f"[{c}]" if single else f"[{r}, {c}]"
            raise LpalfdError(
                f"{name}{where} = {arr[r, c]!r} is outside the {self._RANGE} of joint "
                f"{self.joint_names[c]!r} [{self.lower[c]}, {self.upper[c]}] "
                f"({int(bad.any(axis=1).sum())} sample(s) outside)"
            )
        return arr[0] if single else arr
