"""Correspondences between a teacher and a robot (Section 4.2): posture mapping,
babbling, workspace alignment, biased teacher IK."""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "PostureMapping": "posture",
        "babble": "babbling",
        "WorkspaceAlignment": "workspace",
        "Correspondences": "generate",
        "generate_correspondences": "generate",
    },
)
