"""Dynamic Movement Primitives (Eqs. 13-17) and re-timing of demonstrations."""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__, {"DMP": "dmp", "DMPRollout": "dmp", "align_to_first": "temporal"}
)
