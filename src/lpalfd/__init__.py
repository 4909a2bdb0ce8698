"""lpalfd: robot learning from demonstrations for robots whose kinematics are unknown.

Implements Makondo et al., "A Non-Linear Manifold Alignment Approach to Robot
Learning from Demonstrations": human demonstrations are projected on a human arm
model, mapped to the robot by Local Procrustes Analysis (LPA) learned from the
robot's motor babbling, and encoded as Dynamic Movement Primitives (DMPs).

The public names are imported lazily so that ``import lpalfd`` stays cheap and a
command-line call only loads the parts it uses.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    "Arm": "lpalfd.kinematics.arm",
    "IKResult": "lpalfd.kinematics.arm",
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
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'lpalfd' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
