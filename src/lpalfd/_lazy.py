"""Lazy public names for a package: ``from lpalfd.alignment import LocalProcrustesAnalysis``
imports the defining module only when the name is first used, so ``import lpalfd`` and a
command-line call stay cheap (the scikit-learn style of private modules re-exported by
the package)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

__all__ = ["attach"]


def attach(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``__getattr__``, ``__dir__`` and ``__all__`` for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : dict
        Public name -> module that defines it (absolute, or relative to ``package``).
    """
    modules = {k: (v if v.startswith("lpalfd") else f"{package}.{v}") for k, v in exports.items()}
    names = sorted(modules)

    def __getattr__(name: str) -> Any:
        try:
            module = modules[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), name)
        importlib.import_module(package).__dict__[name] = value
        return value

    def __dir__() -> list[str]:
        return names

    return __getattr__, __dir__, names
