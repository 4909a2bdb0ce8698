"""Checked configuration values: types checked, never coerced.

``bool("false")`` is True, ``int(1.7)`` is 1 and ``float("nan")`` passes every ``<``
test: converting a configuration value instead of checking it turns a typo into a silent
wrong result. These readers take one key of a parsed section (a TOML table, a JSON
object) and raise :class:`~lpalfd.exceptions.ConfigError` with one line naming the
file, ``[section] key``, the value and what is valid::

    where = f"{path} [fit]"
    refit = get_bool(fit, "refit", where, default=True)
    seed = get_int(fit, "seed", where, default=0, minimum=0)
    tol = get_float(fit, "workspace_tolerance", where, default=0.03, minimum=0.0)
    # robot.toml [fit] refit must be true or false (a TOML boolean), got 'false' (a string)

Rules: a bool is never an int or a float; an int is accepted for a float (exact); a
float is never an int (``cv = 2.0`` is refused: write ``cv = 2``); strings are never
parsed. numpy integers and floats (from arrays) count as ints and floats. A missing key
returns ``default`` as given (unchecked); without a default it is an error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from lpalfd.exceptions import ConfigError

__all__ = ["MISSING", "get_bool", "get_float", "get_int", "get_list_of", "get_str"]


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


#: The default of ``default=``: the key is required.
MISSING: Any = _Missing()

_KIND_NAMES = {
    bool: "true or false (a TOML boolean)",
    int: "an integer",
    float: "a number",
    str: "a string",
}


def _type_name(value: Any) -> str:
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a float",
        str: "a string",
        list: "a list",
        dict: "a table",
    }
    for kind, name in names.items():
        if type(value) is kind:
            return name
    return f"a {type(value).__name__}"


def _got(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"got {text} ({_type_name(value)})"


def _lookup(section: Mapping[str, Any], key: str, where: str, default: Any, kind: str) -> Any:
    if not isinstance(section, Mapping):
        raise ConfigError(f"{where} must be a table of key = value, {_got(section)}")
    if key in section:
        return section[key]
    if default is MISSING:
        raise ConfigError(f"{where} {key} is required ({kind})")
    return default


def _is_int(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        return False
    return isinstance(value, np.integer)


def _is_real(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)) or _is_int(value):
        return True
    import numpy as np

    return isinstance(value, np.floating)


def _bounds_text(
    minimum: float | None, maximum: float | None, min_inclusive: bool, max_inclusive: bool
) -> str:
    if minimum is not None and maximum is not None:
        lo = "[" if min_inclusive else "("
        hi = "]" if max_inclusive else ")"
        return f"in {lo}{minimum:g}, {maximum:g}{hi}"
    if minimum is not None:
        return f"{'>=' if min_inclusive else '>'} {minimum:g}"
    return f"{'<=' if max_inclusive else '<'} {maximum:g}"


def _check_bounds(
    value: float,
    name: str,
    minimum: float | None,
    maximum: float | None,
    min_inclusive: bool,
    max_inclusive: bool,
) -> None:
    if minimum is None and maximum is None:
        return
    low_ok = minimum is None or (value >= minimum if min_inclusive else value > minimum)
    high_ok = maximum is None or (value <= maximum if max_inclusive else value < maximum)
    if not (low_ok and high_ok):
        bounds = _bounds_text(minimum, maximum, min_inclusive, max_inclusive)
        raise ConfigError(f"{name} must be {bounds}, got {value!r}")


def get_bool(section: Mapping[str, Any], key: str, where: str, *, default: Any = MISSING) -> bool:
    """``section[key]`` as a bool; only ``true`` / ``false`` are accepted (not "false", 0)."""
    value = _lookup(section, key, where, default, _KIND_NAMES[bool])
    if key not in section:
        return value  # type: ignore[no-any-return]
    if not isinstance(value, bool):
        raise ConfigError(f"{where} {key} must be {_KIND_NAMES[bool]}, {_got(value)}")
    return value


def get_int(
    section: Mapping[str, Any],
    key: str,
    where: str,
    *,
    default: Any = MISSING,
    minimum: int | None = None,
    maximum: int | None = None,
) -> int:
    """``section[key]`` as an int in ``[minimum, maximum]``; a float (even 2.0) or a bool is
    refused."""
    value = _lookup(section, key, where, default, _KIND_NAMES[int])
    if key not in section:
        return value  # type: ignore[no-any-return]
    if not _is_int(value):
        hint = f" (write {int(value)})" if isinstance(value, float) and value.is_integer() else ""
        raise ConfigError(f"{where} {key} must be {_KIND_NAMES[int]}, {_got(value)}{hint}")
    _check_bounds(int(value), f"{where} {key}", minimum, maximum, True, True)
    return int(value)


def get_float(
    section: Mapping[str, Any],
    key: str,
    where: str,
    *,
    default: Any = MISSING,
    minimum: float | None = None,
    maximum: float | None = None,
    min_inclusive: bool = True,
    max_inclusive: bool = True,
    finite: bool = True,
) -> float:
    """``section[key]`` as a float; an int is accepted, a bool or a string is not.

    ``finite`` (default) refuses ``nan`` and ``inf`` (TOML has both); ``minimum`` /
    ``maximum`` bound it (``min_inclusive=False`` for a strict ``>``). NaN is always
    refused when a bound is given (it fails every comparison silently otherwise).
    """
    value = _lookup(section, key, where, default, _KIND_NAMES[float])
    if key not in section:
        return value  # type: ignore[no-any-return]
    if not _is_real(value):
        raise ConfigError(f"{where} {key} must be {_KIND_NAMES[float]}, {_got(value)}")
    v = float(value)
    if (finite and not math.isfinite(v)) or (
        math.isnan(v) and (minimum is not None or maximum is not None)
    ):
        raise ConfigError(f"{where} {key} must be a finite number, got {v!r}")
    _check_bounds(v, f"{where} {key}", minimum, maximum, min_inclusive, max_inclusive)
    return v


def get_str(
    section: Mapping[str, Any],
    key: str,
    where: str,
    *,
    default: Any = MISSING,
    choices: Sequence[str] | None = None,
    allow_empty: bool = False,
) -> str:
    """``section[key]`` as a string, one of ``choices`` if given (never a number's text)."""
    value = _lookup(section, key, where, default, _KIND_NAMES[str])
    if key not in section:
        return value  # type: ignore[no-any-return]
    if not isinstance(value, str):
        raise ConfigError(f"{where} {key} must be {_KIND_NAMES[str]}, {_got(value)}")
    if choices is not None and value not in choices:
        raise ConfigError(f"{where} {key} must be one of {list(choices)}, got {value!r}")
    if not allow_empty and not value.strip():
        raise ConfigError(f"{where} {key} must not be empty")
    return value


_CHECKERS = {bool: get_bool, int: get_int, float: get_float, str: get_str}


def get_list_of(
    section: Mapping[str, Any],
    key: str,
    where: str,
    kind: type,
    *,
    default: Any = MISSING,
    min_len: int = 1,
    max_len: int | None = None,
    unique: bool = False,
    **item_checks: Any,
) -> list[Any]:
    """``section[key]`` as a list of ``kind`` (bool, int, float or str).

    Every item is checked as the ``get_<kind>`` reader would (``item_checks`` are passed
    on: ``minimum=``, ``maximum=``, ``finite=``, ``choices=``); an error names the item,
    ``[section] key[2]``. ``unique`` refuses repeated items.
    """
    if kind not in _CHECKERS:
        raise TypeError(f"get_list_of kind must be one of bool, int, float, str, got {kind!r}")
    value = _lookup(section, key, where, default, f"a list of {_KIND_NAMES[kind]}")
    if key not in section:
        return value  # type: ignore[no-any-return]
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{where} {key} must be a list of {_KIND_NAMES[kind]}, {_got(value)}")
    if len(value) < min_len or (max_len is not None and len(value) > max_len):
        want = (
            f"{min_len} to {max_len}"
            if max_len is not None and max_len != min_len
            else f"exactly {min_len}"
            if max_len == min_len
            else f"at least {min_len}"
        )
        raise ConfigError(f"{where} {key} must have {want} item(s), got {len(value)}")
    checker = _CHECKERS[kind]
    items = [
        checker({f"{key}[{i}]": item}, f"{key}[{i}]", where, **item_checks)
        for i, item in enumerate(value)
    ]
    if unique:
        seen: set[Any] = set()
        dup = [x for x in items if x in seen or seen.add(x)]
        if dup:
            raise ConfigError(f"{where} {key} must not repeat items, {dup[0]!r} appears twice")
    return items
