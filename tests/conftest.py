"""Shared fixtures: where the reference material (../shared) lives."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LPALFD_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The project's reference material (paper, 2Dletters, robot descriptions)."""
    # an empty or unrelated folder (LPALFD_SHARED pointed elsewhere) skips like a missing
    # one: the tests below read data/ and robots/ from it
    missing = [d for d in ("data", "robots") if not (SHARED / d).is_dir()]
    if missing:
        pytest.skip(f"reference material not found at {SHARED} (no {missing}; set LPALFD_SHARED)")
    return SHARED


@pytest.fixture(scope="session")
def letters_npz(shared_dir: Path) -> Path:
    """The 2Dletters data set as plain arrays."""
    return shared_dir / "data" / "2Dletters" / "2Dletters.npz"


@pytest.fixture(scope="session")
def letter_file() -> Path | None:
    """The 2Dletters file when the reference material is there, else None (the tests
    that take it fall back to a letter they make themselves, so they always run)."""
    path = SHARED / "data" / "2Dletters" / "2Dletters.npz"
    return path if path.is_file() else None
