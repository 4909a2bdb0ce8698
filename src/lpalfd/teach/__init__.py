"""Teach your own robot: ``robot.toml`` + babbling + demonstrations -> model -> skill."""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "TeachConfig": "config",
        "load_config": "config",
        "TeachModel": "model",
        "play_skill": "controller",
        "SkillRollout": "controller",
    },
)
