"""One archive format for everything lpalfd saves: a tagged header plus named arrays.

An archive is a JSON header ``{"format": TAG, "version": N, "params": {...},
"meta": {...}}`` and a flat mapping of named numeric arrays, in one of two containers
holding the same content:

* ``.npz`` (default): arrays stored natively, the header as a 0-d unicode array under
  :data:`HEADER_KEY` (read with ``allow_pickle=False``: never unpickles);
* ``.json``: ``{"header": ..., "arrays": {name: {"dtype", "shape", "data"}}}``. Python's
  ``json`` writes floats with ``repr``, so float64 round-trips exactly.

Archives also live in memory (:func:`archive_bytes` / :func:`read_archive_bytes`) so
that one archive can embed another (a transfer model embeds its LPA) without
temporary files. Writes to disk are atomic (:func:`lpalfd.io.atomic.atomic_write`).

Files written by lpalfd 0.1 (estimators with a ``kind``/``format_version`` header
under ``__lpalfd_header__``, teach models under ``__lpalfd_teach__``) are read too.
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from lpalfd.exceptions import FileFormatError, LpalfdError

__all__ = [
    "HEADER_KEY",
    "Archive",
    "archive_bytes",
    "read_archive",
    "read_archive_bytes",
    "write_archive",
]

HEADER_KEY = "__lpalfd__"
# headers of lpalfd 0.1 files, read for compatibility
_LEGACY_KEYS = ("__lpalfd_header__", "__lpalfd_teach__")


@dataclass
class Archive:
    """The content of an archive.

    Attributes
    ----------
    format : str
        The format tag, e.g. ``"lpalfd.LocalProcrustesAnalysis"``.
    version : int
    params : dict
        Constructor hyper-parameters (JSON values).
    meta : dict
        Anything else JSON-compatible (summaries, names, configuration).
    arrays : dict of str to ndarray
        Numeric arrays.
    """

    format: str
    version: int
    params: dict[str, Any] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, NDArray[Any]] = field(default_factory=dict)

    def header(self) -> dict[str, Any]:
        """The JSON header."""
        return {
            "format": self.format,
            "version": self.version,
            "params": self.params,
            "meta": self.meta,
        }

    def require(self, names: list[str], where: str) -> None:
        """Raise :class:`FileFormatError` if any of ``names`` is missing from the arrays."""
        missing = [n for n in names if n not in self.arrays]
        if missing:
            raise FileFormatError(f"{where}: missing arrays {missing}")


def _check_arrays(arrays: dict[str, Any]) -> dict[str, NDArray[Any]]:
    out = {}
    for k, v in arrays.items():
        a = np.asarray(v)
        if a.dtype.kind not in "biufU":
            raise TypeError(f"archive array {k!r} has dtype {a.dtype}: numeric arrays only")
        if k == HEADER_KEY:
            raise LpalfdError(f"{HEADER_KEY!r} is reserved for the header")
        out[k] = a
    return out


def _json_header(header: dict[str, Any]) -> str:
    # strict JSON: NaN/inf in a header is a bug upstream, never written silently
    return json.dumps(header, allow_nan=False)


def _write_npz(fh: IO[bytes], archive: Archive, compress: bool) -> None:
    payload: dict[str, Any] = _check_arrays(archive.arrays)
    payload[HEADER_KEY] = np.array(_json_header(archive.header()))
    (np.savez_compressed if compress else np.savez)(fh, **payload)


def archive_bytes(archive: Archive, *, compress: bool = False) -> bytes:
    """The archive as ``.npz`` bytes (to embed it in another archive)."""
    buf = io.BytesIO()
    _write_npz(buf, archive, compress)
    return buf.getvalue()


def write_archive(
    path: str | os.PathLike[str], archive: Archive, *, compress: bool = False
) -> Path:
    """Write ``archive`` atomically to ``path`` (``.json`` suffix: JSON, otherwise npz).

    Returns the path written (the given one: no suffix is appended).
    """
    from lpalfd.io.atomic import atomic_write

    p = Path(path)
    if p.suffix.lower() == ".json":
        doc = {
            "header": archive.header(),
            "arrays": {
                k: {"dtype": str(v.dtype), "shape": list(v.shape), "data": v.ravel().tolist()}
                for k, v in _check_arrays(archive.arrays).items()
            },
        }
        text = json.dumps(doc, allow_nan=True)
        with atomic_write(p, "w") as fh:
            fh.write(text)
        return p
    with atomic_write(p, "wb") as fh:
        _write_npz(fh, archive, compress)
    return p


def _from_header(header: Any, arrays: dict[str, NDArray[Any]], where: str) -> Archive:
    if not isinstance(header, dict):
        raise FileFormatError(f"{where}: the header is not a JSON object")
    if "kind" in header and "format" not in header:  # lpalfd 0.1 estimator files
        header = {
            "format": header.get("kind"),
            "version": header.get("format_version"),
            "params": header.get("params", {}),
            "meta": {},
        }
    fmt, version = header.get("format"), header.get("version")
    if not isinstance(fmt, str) or isinstance(version, bool) or not isinstance(version, int):
        raise FileFormatError(f"{where}: the header has no format tag and version")
    params = header.get("params", {})
    meta = header.get("meta")
    if meta is None:  # lpalfd 0.1 teach models kept everything at the top level
        meta = {k: v for k, v in header.items() if k not in ("format", "version", "params")}
    if not isinstance(params, dict) or not isinstance(meta, dict):
        raise FileFormatError(f"{where}: malformed header (params/meta must be objects)")
    return Archive(fmt, version, params, meta, arrays)


def _read_npz_source(src: Any, where: str, what: str | None = None) -> Archive:
    from lpalfd.io.limits import check_npz

    # shapes and dtypes from the members' headers first: a small file claiming 1e12
    # elements is refused in one line, before numpy allocates
    check_npz(src, where if what is None else what)
    if hasattr(src, "seek"):
        src.seek(0)
    try:
        with np.load(src, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise FileFormatError(f"{where} cannot be read as .npz: {exc}") from None
    key = next((k for k in (HEADER_KEY, *_LEGACY_KEYS) if k in arrays), None)
    if key is None:
        raise FileFormatError(f"{where} is not an lpalfd file (no lpalfd header)")
    raw = arrays.pop(key)
    if raw.ndim != 0 or raw.dtype.kind != "U":
        raise FileFormatError(f"{where}: corrupt header (not a text entry)")
    from lpalfd.io.jsonsafe import loads_strict

    header = loads_strict(str(raw[()]), what=f"{where}: the header")
    for k, v in arrays.items():
        if v.dtype.kind not in "biufU":
            raise FileFormatError(f"{where}: array {k!r} has unsupported dtype {v.dtype}")
    return _from_header(header, arrays, where)


def read_archive_bytes(data: bytes | NDArray[Any], where: str = "embedded archive") -> Archive:
    """Read an archive from ``.npz`` bytes (see :func:`archive_bytes`)."""
    raw = data.tobytes() if isinstance(data, np.ndarray) else bytes(data)
    if not zipfile.is_zipfile(io.BytesIO(raw)):
        raise FileFormatError(f"{where} is not an .npz archive")
    return _read_npz_source(io.BytesIO(raw), where)


def read_archive(
    path: str | os.PathLike[str],
    expected: str | tuple[str, ...] | None = None,
    *,
    what: str = "file",
    versions: tuple[int, ...] | None = None,
) -> Archive:
    """Read an archive written by :func:`write_archive` (or by lpalfd 0.1).

    Parameters
    ----------
    path : path-like
    expected : str or tuple of str, optional
        Accepted format tag(s); another tag raises :class:`FileFormatError` naming it.
    what : str
        What the file is, for messages ("model file", ...).
    versions : tuple of int, optional
        Accepted versions.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    FileFormatError
        If it is not an lpalfd archive, holds another format, an unsupported version,
        or is corrupt.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {p}")
    where = f"{what} {p}"
    if p.suffix.lower() == ".json":
        from lpalfd.io.limits import (
            MAX_JSON_DEPTH,
            MAX_TEXT_FILE_BYTES,
            check_file_size,
            depth_guard,
        )

        check_file_size(p, what, maximum=MAX_TEXT_FILE_BYTES)
        try:
            with depth_guard(where, maximum=MAX_JSON_DEPTH):
                doc = json.loads(p.read_text(encoding="utf-8"), parse_constant=_nonfinite)
            if not isinstance(doc, dict) or not isinstance(doc.get("arrays"), dict):
                raise TypeError("not an object with 'header' and 'arrays'")
            header = doc["header"]
            arrays = {
                str(k): np.asarray(v["data"], dtype=np.dtype(v["dtype"])).reshape(v["shape"])
                for k, v in doc["arrays"].items()
            }
            bad = [k for k, v in arrays.items() if v.dtype.kind not in "biufU"]
            if bad:
                raise TypeError(f"array {bad[0]!r} is not numeric")
        except (OSError, KeyError, TypeError, ValueError, UnicodeDecodeError) as exc:
            raise FileFormatError(f"{where} is not a valid lpalfd JSON archive ({exc})") from None
        arc = _from_header(header, arrays, where)
    else:
        if not zipfile.is_zipfile(p):
            raise FileFormatError(f"{where} is not an .npz archive")
        arc = _read_npz_source(p, where, what)
    if expected is not None:
        tags = (expected,) if isinstance(expected, str) else expected
        if arc.format not in tags:
            raise FileFormatError(f"{where} holds {arc.format!r}, not {' or '.join(tags)}")
    if versions is not None and arc.version not in versions:
        raise FileFormatError(
            f"{where}: unsupported version {arc.version} of {arc.format!r} (this lpalfd "
            f"reads {', '.join(map(str, versions))})"
        )
    return arc


def _nonfinite(token: str) -> float:
    # JSON archives of estimators may legitimately hold inf (e.g. an unbounded limit);
    # the data arrays are validated by their readers.
    return {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}[token]
