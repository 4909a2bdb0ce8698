"""Strict number types for command-line options.

Python's ``float()`` and ``int()`` read ``1_0`` as 10 and Unicode digits (Arabic-Indic
``١٠``, fullwidth ``１０``) as numbers: a typo or a pasted value would run with a value the
user did not write. These accept ASCII numbers only, and an argparse error otherwise.
"""

from __future__ import annotations

import argparse

__all__ = ["integer", "number"]


def _plain(text: str, what: str) -> str:
    s = text.strip()
    if not s.isascii() or "_" in s:
        raise argparse.ArgumentTypeError(f"expected {what} (ASCII digits, no '_'), got {text!r}")
    return s


def number(text: str) -> float:
    """A float option: ``2``, ``0.5``, ``1e-3`` (``inf``/``nan`` pass here; the command's
    own checks name them)."""
    s = _plain(text, "a number")
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def integer(text: str) -> int:
    """An int option (``10``; not ``1_0``, ``10.0`` or ``١٠``)."""
    s = _plain(text, "an integer")
    try:
        return int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
