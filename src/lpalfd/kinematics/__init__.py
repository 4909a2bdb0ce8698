"""Arm models, batched forward kinematics, Jacobians and inverse kinematics.

``load_arm("human" | "pr2" | "meka" | path.urdf, ...)`` returns an :class:`Arm`; every
model follows the :class:`KinematicModel` protocol.
"""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "Arm": "arm",
        "IKResult": "base",
        "KinematicModel": "base",
        "JointSpec": "arm",
        "load_arm": "registry",
        "BabbledArm": "learned",
    },
)
