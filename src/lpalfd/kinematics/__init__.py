"""Arm models, batched forward kinematics, Jacobians and inverse kinematics.

``load_arm("human" | "pr2" | "meka" | path.urdf, ...)`` returns an :class:`Arm`.
"""

from lpalfd.kinematics.arm import Arm, IKResult
from lpalfd.kinematics.registry import load_arm

__all__ = ["Arm", "IKResult", "load_arm"]
