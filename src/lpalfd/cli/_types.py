"""Strict number types for command-line options.

Python's ``float()`` and ``int()`` read ``1_0`` as 10 and Unicode digits (Arabic-Indic
``١٠``, fullwidth ``１０``) as numbers: a typo or a pasted value would run with a value the
user did not write. These accept ASCII numbers only, and an argparse error otherwise.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_setting_flags", "integer", "number", "setting_type"]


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


def setting_type(name: str, flag: str) -> Any:
    """The argparse ``type`` of a transfer setting's flag: the text read as the setting's
    kind, then checked by its declaration (:mod:`lpalfd.transfer.settings`), so that a
    flag takes exactly what its robot.toml key takes (an argparse error otherwise)."""
    from lpalfd.exceptions import ConfigError
    from lpalfd.transfer.settings import SETTINGS

    s = SETTINGS[name]

    def parse(text: str) -> Any:
        value: Any = text
        if s.kind is float:
            value = number(text)
        elif s.kind is int:
            value = integer(text)
        elif s.kind == "custom":  # a name or a number (the skill's size)
            try:
                value = number(text)
            except argparse.ArgumentTypeError:
                value = text
        try:
            return s.read({flag: value}, "", key=flag)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc).strip().removeprefix(flag).strip()) from None

    return parse


def add_setting_flags(parser: Any, *names: str) -> None:
    """Add the flags of these transfer settings (their flag, help and check from their
    declaration; ``dest`` the TransferSettings field, ``None`` when not given: the model's
    or robot.toml's value stands). A bool's flag sets the opposite of its default."""
    from lpalfd.transfer.settings import SETTINGS

    for name in names:
        s = SETTINGS[name]
        if s.flag is None:
            raise ValueError(f"setting {name!r} has no command-line flag")
        if s.kind is bool:
            action = "store_false" if s.default else "store_true"
            parser.add_argument(s.flag, dest=name, action=action, default=None, help=s.help)
        else:
            parser.add_argument(s.flag, dest=name, type=setting_type(name, s.flag), help=s.help)
