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

__all__ = ["IKResult", "KinematicModel"]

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
    """Positional kinematics of a serial arm, batched over samples.

    Arrays are ``(n_samples, n_joints)`` joint angles (radians, or metres for prismatic
    joints) and ``(n_samples, 3)`` tool-point positions (metres, base frame).
    """

    name: str
    joint_names: tuple[str, ...]
    n_joints: int
    lower: FloatArray
    upper: FloatArray

    def fk(self, q: ArrayLike) -> FloatArray:
        """Tool-point positions ``(N, 3)`` of postures ``(N, n)``."""
        ...

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Positional Jacobians ``(N, 3, n)``."""
        ...

    def clip(self, q: ArrayLike) -> FloatArray:
        """Postures clipped into the joint limits."""
        ...

    def ik(self, targets: ArrayLike, q0: ArrayLike, **kw: Any) -> IKResult:
        """Batched IK, each target from its own start (no restarts)."""
        ...
