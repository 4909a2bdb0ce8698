"""Manifold alignment: rough alignment (Eqs. 1-2), Procrustes Analysis, Local Procrustes
Analysis (Algorithms 1-4)."""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "AffineTransform": "rough",
        "RoughAlignment": "rough",
        "ProcrustesAnalysis": "procrustes",
        "LocalProcrustesAnalysis": "lpa",
    },
)
