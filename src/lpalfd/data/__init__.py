"""Data loaders (2Dletters, LASA) and placement of letters in the human workspace."""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {"load_2dletters": "letters", "load_lasa": "letters", "place_letters": "placement"},
)
