"""Persistence of the alignment estimators, on lpalfd's one archive format.

A saved estimator is an :class:`lpalfd.io.archive.Archive`: the format tag is the
estimator's kind, ``params`` its constructor hyper-parameters, ``arrays`` its fitted
arrays; ``.npz`` (default) or ``.json`` (:mod:`lpalfd.io.archive`). Never pickle.

An estimator can also be written into, and read from, memory (:func:`to_archive`,
:func:`from_archive`), so that a transfer model embeds its LPA without temporary
files: the estimators' own ``save``/``load`` are used with an in-memory sink/source.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, TypeVar

from numpy.typing import NDArray

from lpalfd.exceptions import FileFormatError, MissingFileError
from lpalfd.io.archive import Archive, read_archive, write_archive

__all__ = [
    "from_archive",
    "from_legacy_arrays",
    "load_model",
    "require",
    "save_model",
    "to_archive",
]

FORMAT_VERSION = 1
_LEGACY_HEADER = "__lpalfd_header__"

T = TypeVar("T")


class _MemorySink:
    """Stands for a path in ``save``: the archive is kept in memory."""

    archive: Archive | None = None

    def __str__(self) -> str:
        return "<memory>"


class _MemorySource:
    """Stands for a path in ``load``: the archive comes from memory."""

    def __init__(self, archive: Archive, where: str) -> None:
        self.archive, self.where = archive, where

    def __str__(self) -> str:
        return self.where


def save_model(
    path: str | os.PathLike[str] | _MemorySink,
    kind: str,
    params: dict[str, Any],
    arrays: dict[str, NDArray[Any]],
) -> Path:
    """Write ``params`` (JSON-able) and ``arrays`` to ``path`` (``.json`` or ``.npz``).

    Parameters
    ----------
    path : path-like
        Destination. A ``.json`` suffix selects JSON; anything else writes npz (with
        ``.npz`` appended when the suffix is missing, as numpy does; the real path is
        returned). The write is atomic.
    kind : str
        Estimator identifier, the archive's format tag.
    params : dict
        Constructor hyper-parameters (JSON-serialisable values only).
    arrays : dict of str to ndarray
        Fitted arrays (numeric dtypes only).
    """
    arc = Archive(format=kind, version=FORMAT_VERSION, params=params, arrays=dict(arrays))
    if isinstance(path, _MemorySink):
        path.archive = arc
        return Path(str(path))
    p = Path(path)
    if p.suffix.lower() not in (".json", ".npz"):
        p = p.with_name(p.name + ".npz")
    return write_archive(p, arc)


def load_model(
    path: str | os.PathLike[str] | _MemorySource, kind: str
) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """Read a file written by :func:`save_model` (or lpalfd 0.1) holding ``kind``.

    Raises
    ------
    FileNotFoundError
        If the file is missing.
    FileFormatError
        If it is not an lpalfd model file, holds another estimator, has an unknown
        format version or is corrupt.
    """
    if isinstance(path, _MemorySource):
        arc = path.archive
        if arc.format != kind:
            raise FileFormatError(f"{path}: holds {arc.format!r}, not {kind!r}")
    else:
        p = Path(path)
        if not p.is_file():
            raise MissingFileError(f"cannot load {kind}: no such file {str(p)!r}")
        try:
            arc = read_archive(p, what="model file")
        except FileFormatError as exc:
            raise FileFormatError(
                f"cannot load {kind} from {str(p)!r}: not a valid lpalfd model file ({exc})"
            ) from None
        if arc.format != kind:
            raise FileFormatError(
                f"cannot load {kind} from {str(p)!r}: the file holds {arc.format!r}"
            )
        if arc.version != FORMAT_VERSION:
            raise FileFormatError(
                f"cannot load {kind} from {str(p)!r}: unsupported format version "
                f"{arc.version!r} (expected {FORMAT_VERSION})"
            )
    _check_finite(arc.arrays, kind, path)
    return arc.params, arc.arrays


#: Arrays holding logarithms of bounds, where -inf (the log of 0) is a value: the sparse
#: predict index's ``upper`` (the summed bound of a leaf's left-out components, -inf when
#: its halo holds every component). A saved 7-joint pose LPA had one such leaf and could
#: not be loaded before.
LOG_BOUNDS = ("index_upper",)


def _check_finite(arrays: dict[str, NDArray[Any]], kind: str, path: Any) -> None:
    """Fitted arrays of an estimator are finite: a NaN or inf is a tampered or damaged file
    (predictions would be NaN without an error). Semantic checks (weights summing to one,
    positive-definite covariances) belong to each estimator's ``load``."""
    import numpy as np

    for name, a in arrays.items():
        ok = np.isfinite(a) if a.dtype.kind in "fc" else None
        if ok is not None and name in LOG_BOUNDS:
            ok = ok | (a == -np.inf)  # log(0): a leaf whose halo holds every component
        if ok is not None and not np.all(ok):
            idx = np.argwhere(~ok)[0] if a.ndim else ()
            at = "".join(f"[{int(i)}]" for i in idx)
            raise FileFormatError(
                f"cannot load {kind} from {str(path)!r}: array {name!r}{at} is "
                f"{a[tuple(idx)]!r} (NaN/inf): the file is damaged or was edited"
            )


def require(arrays: dict[str, NDArray[Any]], names: list[str], kind: str, path: Any) -> None:
    """Raise :class:`FileFormatError` if any of ``names`` is missing from ``arrays``."""
    missing = [n for n in names if n not in arrays]
    if missing:
        raise FileFormatError(f"cannot load {kind} from {str(path)!r}: missing arrays {missing}")


def to_archive(estimator: Any) -> Archive:
    """The archive an estimator's ``save`` would write, in memory."""
    sink = _MemorySink()
    estimator.save(sink)
    assert sink.archive is not None
    return sink.archive


def from_archive(cls: type[T], archive: Archive, where: str = "embedded model") -> T:
    """An estimator of class ``cls`` rebuilt by its ``load`` from an in-memory archive."""
    return cls.load(_MemorySource(archive, where))  # type: ignore[attr-defined]


def from_legacy_arrays(cls: type[T], arrays: dict[str, NDArray[Any]], where: str) -> T:
    """An estimator from the flattened arrays an lpalfd 0.1 teach model embedded."""
    arrays = dict(arrays)
    if _LEGACY_HEADER not in arrays:
        raise FileFormatError(f"{where}: the embedded estimator has no header")
    try:
        header = json.loads(str(arrays.pop(_LEGACY_HEADER)[()]))
        arc = Archive(
            format=str(header["kind"]),
            version=int(header["format_version"]),
            params=dict(header["params"]),
            arrays=arrays,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{where}: corrupt embedded estimator header ({exc})") from None
    return from_archive(cls, arc, where)
