"""The transfer chain for any robot: babbling + teacher + demonstrations -> skill.

One core, called by the user workflow (``lpalfd fit/transfer/rollout``) and by the
paper's experiments alike (see docs/ARCHITECTURE.md).
"""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "TransferModel": "model",
        "TransferSettings": "model",
        "fit_transfer_model": "model",
        "Skill": "skill",
        "SkillDemo": "skill",
        "make_skill": "skill",
        "TeacherSpec": "teacher",
        "Retargeter": "retarget",
        "align_and_correspond": "chain",
        "check_coverage": "chain",
        "fit_dmp": "chain",
        "make_mapping": "chain",
        "map_trajectories": "chain",
        "trace": "chain",
    },
)
