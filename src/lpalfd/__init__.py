"""lpalfd: robot learning from demonstrations for robots whose kinematics are unknown.

Implements Makondo et al., "A Non-Linear Manifold Alignment Approach to Robot
Learning from Demonstrations": human demonstrations are projected on a human arm
model, mapped to the robot by Local Procrustes Analysis (LPA) learned from the
robot's motor babbling, and encoded as Dynamic Movement Primitives (DMPs).

The public names are imported lazily so that ``import lpalfd`` stays cheap and a
command-line call only loads the parts it uses.
"""

from __future__ import annotations

from lpalfd._lazy import attach

__version__ = "0.2.0"

__getattr__, __dir__, _names = attach(
    __name__,
    {
        "Arm": "lpalfd.kinematics.arm",
        "IKResult": "lpalfd.kinematics.base",
        "KinematicModel": "lpalfd.kinematics.base",
        "load_arm": "lpalfd.kinematics.registry",
        "PostureMapping": "lpalfd.correspondence.posture",
        "babble": "lpalfd.correspondence.babbling",
        "Correspondences": "lpalfd.correspondence.generate",
        "generate_correspondences": "lpalfd.correspondence.generate",
        "AffineTransform": "lpalfd.alignment.rough",
        "RoughAlignment": "lpalfd.alignment.rough",
        "WorkspaceAlignment": "lpalfd.correspondence.workspace",
        "ProcrustesAnalysis": "lpalfd.alignment.procrustes",
        "LocalProcrustesAnalysis": "lpalfd.alignment.lpa",
        "DMP": "lpalfd.skills.dmp",
        "TransferModel": "lpalfd.transfer.model",
        "TransferSettings": "lpalfd.transfer.model",
        "fit_transfer_model": "lpalfd.transfer.model",
        "Skill": "lpalfd.transfer.skill",
        "make_skill": "lpalfd.transfer.skill",
        "play_skill": "lpalfd.teach.controller",
        "SkillRollout": "lpalfd.teach.controller",
        "Retargeter": "lpalfd.transfer.retarget",
        "LpalfdError": "lpalfd.exceptions",
        "LpalfdWarning": "lpalfd.exceptions",
    },
)
__all__ = ["__version__", *_names]
