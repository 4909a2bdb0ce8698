"""Strict JSON: no NaN/Infinity in or out, numpy converted, duplicate keys refused.

Python's ``json`` writes ``NaN`` and ``Infinity`` (which are not JSON: other readers
fail on them, or worse, read them as strings) and reads them back silently; it also
keeps the last of two duplicated keys and turns ``1e400`` into ``inf``. A NaN in a
result is a numerical failure that must be reported where it appears, naming where it
is (``demonstrations[0].joints[3][1]``), not written to a file for the next tool to
choke on.

- :func:`to_jsonable` / :func:`dumps_strict` / :func:`write_json`: numpy scalars and
  arrays become Python numbers and lists; a non-finite float, a non-string key or an
  unknown type raises :class:`~lpalfd.exceptions.DataError` naming the key path;
  :func:`write_json` builds the whole text first and writes it through
  :func:`~lpalfd.io.atomic.atomic_write` (nothing is touched on an error).
- :func:`loads_strict` / :func:`read_json`: ``NaN``, ``Infinity``, numbers that overflow
  to infinity, duplicated keys, nesting deeper than
  :data:`~lpalfd.io.limits.MAX_JSON_DEPTH` and (for files) more than
  :data:`~lpalfd.io.limits.MAX_TEXT_FILE_BYTES` are refused with
  :class:`~lpalfd.exceptions.FileFormatError` / ``ResourceLimitError`` (one line with the
  line and column when the parser gives them).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

from lpalfd.exceptions import DataError, FileFormatError, LpalfdError
from lpalfd.io.atomic import atomic_write
from lpalfd.io.limits import (
    MAX_JSON_DEPTH,
    MAX_TEXT_FILE_BYTES,
    check_depth,
    check_file_size,
    depth_guard,
)

__all__ = ["dumps_strict", "loads_strict", "read_json", "to_jsonable", "write_json"]


def _key_path(parent: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    if key.isidentifier():
        return f"{parent}.{key}" if parent else key
    return f"{parent}[{key!r}]"


def _shown(path: str) -> str:
    return path if path else "the value"


def _convert_array(arr: Any, path: str, depth: int) -> Any:
    import numpy as np

    kind = arr.dtype.kind
    if kind == "O":
        return [_convert(v, _key_path(path, i), depth + 1) for i, v in enumerate(arr.tolist())]
    if kind == "f":
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = np.argwhere(bad)[0] if arr.ndim else ()
            where = path + "".join(f"[{int(i)}]" for i in idx)
            raise DataError(
                f"{_shown(where)} is {float(arr[tuple(idx)])!r}; NaN and infinity cannot be "
                "saved (JSON has no such numbers): the computation that made it failed"
            )
        return arr.tolist()
    if kind in "biuU":
        return arr.tolist()
    raise DataError(f"{_shown(path)} is an array of dtype {arr.dtype}, which JSON cannot hold")


def _convert(obj: Any, path: str, depth: int) -> Any:
    if depth > MAX_JSON_DEPTH:
        raise DataError(f"{_shown(path)} is nested deeper than {MAX_JSON_DEPTH} levels (a cycle?)")
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)  # an IntEnum or int subclass becomes a plain int
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise DataError(
                f"{_shown(path)} is {obj!r}; NaN and infinity cannot be saved (JSON has no "
                "such numbers): the computation that made it failed"
            )
        return float(obj)
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise DataError(
                    f"{_shown(path)} has the key {key!r} of type {type(key).__name__}; "
                    "JSON keys must be strings"
                )
            out[key] = _convert(value, _key_path(path, key), depth + 1)
        return out
    if isinstance(obj, (list, tuple)):
        return [_convert(v, _key_path(path, i), depth + 1) for i, v in enumerate(obj)]
    module = type(obj).__module__
    if module == "numpy":
        import numpy as np

        if isinstance(obj, np.ndarray):
            return _convert_array(obj, path, depth)
        if isinstance(obj, np.generic):
            return _convert(obj.item(), path, depth)
    raise DataError(
        f"{_shown(path)} is a {type(obj).__name__}, which JSON cannot hold (convert it to "
        "numbers, strings, lists or dicts first)"
    )


def to_jsonable(obj: Any) -> Any:
    """``obj`` as plain JSON values (dict with str keys, list, str, int, finite float,
    bool, None); numpy scalars and arrays converted.

    Raises
    ------
    DataError
        For NaN / infinity, a non-string key, or a type JSON cannot hold, naming the key
        path (``demonstrations[0].joints[3][1]``).
    """
    return _convert(obj, "", 0)


def dumps_strict(obj: Any, *, indent: int | None = 2, sort_keys: bool = False) -> str:
    """The JSON text of ``obj`` (see :func:`to_jsonable` for what is refused).

    Non-ASCII characters are written as they are (UTF-8 files), not as ``\\u`` escapes.
    """
    return json.dumps(
        to_jsonable(obj), allow_nan=False, indent=indent, sort_keys=sort_keys, ensure_ascii=False
    )


def write_json(
    path: str | os.PathLike[str], obj: Any, *, indent: int | None = 2, sort_keys: bool = False
) -> None:
    """Write ``obj`` as strict JSON (one trailing newline) to ``path`` atomically.

    The text is built before the file is opened: a NaN found half-way leaves ``path``
    untouched.
    """
    text = dumps_strict(obj, indent=indent, sort_keys=sort_keys) + "\n"
    with atomic_write(path, "w") as fh:
        fh.write(text)


def _refuse_constant(what: str) -> Any:
    def hook(token: str) -> Any:
        raise FileFormatError(
            f"{what}: {token} is not a JSON number (NaN and infinity are not allowed)"
        )

    return hook


def _finite_float(what: str) -> Any:
    def hook(text: str) -> float:
        value = float(text)
        if not math.isfinite(value):
            raise FileFormatError(f"{what}: the number {text[:40]} is too large for a float")
        return value

    return hook


def _unique_keys(what: str) -> Any:
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise FileFormatError(f"{what}: the key {key!r} appears twice in one object")
            out[key] = value
        return out

    return hook


def loads_strict(text: str | bytes, *, what: str = "JSON", max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse JSON strictly.

    Parameters
    ----------
    text : str or bytes
        The document (bytes are decoded as UTF-8).
    what : str
        How the document is called in messages (a file name).
    max_depth : int
        Deepest nesting of arrays / objects accepted.

    Raises
    ------
    FileFormatError
        Invalid JSON (with line and column), ``NaN`` / ``Infinity`` tokens, a number that
        overflows to infinity or has too many digits, a duplicated key, invalid UTF-8.
    ResourceLimitError
        Nesting deeper than ``max_depth``.
    """
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise FileFormatError(
                f"{what}: not UTF-8 text ({exc.reason} at byte {exc.start})"
            ) from None
    try:
        with depth_guard(what, maximum=max_depth):
            obj = json.loads(
                text,
                parse_constant=_refuse_constant(what),
                parse_float=_finite_float(what),
                object_pairs_hook=_unique_keys(what),
            )
    except json.JSONDecodeError as exc:
        raise FileFormatError(
            f"{what}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except LpalfdError:
        raise
    except ValueError as exc:  # an integer with more digits than Python converts
        if "digits" in str(exc):
            raise FileFormatError(f"{what}: a number has too many digits") from None
        raise
    check_depth(obj, what, maximum=max_depth)
    return obj


def read_json(
    path: str | os.PathLike[str],
    what: str = "JSON file",
    *,
    max_bytes: int = MAX_TEXT_FILE_BYTES,
    max_depth: int = MAX_JSON_DEPTH,
) -> Any:
    """Read a JSON file with :func:`loads_strict` after checking its size."""
    shown = f"{what} {os.fspath(path)!r}"
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{shown} not found")
    check_file_size(path, what, maximum=max_bytes)
    with open(path, "rb") as fh:
        data = fh.read()
    return loads_strict(data, what=shown, max_depth=max_depth)
