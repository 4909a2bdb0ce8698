"""npz / JSON persistence helpers for the alignment estimators (never pickle).

A saved model is a flat mapping of named float/int arrays plus a JSON header that
names the estimator class, the format version and the constructor hyper-parameters.
Two containers hold the same content:

* ``.npz`` (default): every array stored natively; the header is a 0-d unicode array
  (``np.load(..., allow_pickle=False)`` reads both);
* ``.json``: the arrays as nested lists with their dtype and shape.  Python's ``json``
  writes floats with ``repr``, which round-trips float64 exactly, so predictions from
  a JSON round trip are bitwise equal as well.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd._checks import read_npz

FORMAT_VERSION = 1
_HEADER_KEY = "__lpalfd_header__"


def _is_json(path: Path) -> bool:
    return path.suffix.lower() == ".json"


def save_model(
    path: str | os.PathLike[str],
    kind: str,
    params: dict[str, Any],
    arrays: dict[str, NDArray[Any]],
) -> Path:
    """Write ``params`` (JSON-able) and ``arrays`` to ``path`` (``.json`` or ``.npz``).

    Parameters
    ----------
    path : path-like
        Destination. A ``.json`` suffix selects JSON; anything else writes npz (numpy
        appends ``.npz`` when the suffix is missing, so the real path is returned).
    kind : str
        Estimator identifier written to the header and checked by :func:`load_model`.
    params : dict
        Constructor hyper-parameters (JSON-serialisable values only).
    arrays : dict of str to ndarray
        Fitted arrays (numeric dtypes only).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path)
    header = {"kind": kind, "format_version": FORMAT_VERSION, "params": params}
    if _is_json(path):
        doc = {
            "header": header,
            "arrays": {
                k: {"dtype": str(v.dtype), "shape": list(v.shape), "data": v.ravel().tolist()}
                for k, v in arrays.items()
            },
        }
        path.write_text(json.dumps(doc))
        return path
    if path.suffix.lower() != ".npz":
        path = path.with_name(path.name + ".npz")
    payload: dict[str, NDArray[Any]] = {k: np.asarray(v) for k, v in arrays.items()}
    payload[_HEADER_KEY] = np.array(json.dumps(header))
    np.savez(path, **payload)  # type: ignore[arg-type]
    return path


def load_model(
    path: str | os.PathLike[str], kind: str
) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """Read a file written by :func:`save_model` and check that it holds ``kind``.

    Returns
    -------
    params : dict
        The stored hyper-parameters.
    arrays : dict of str to ndarray
        The stored arrays.

    Raises
    ------
    ValueError
        If the file is missing, is not an lpalfd model file, holds another estimator,
        has an unknown format version or is corrupt.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"cannot load {kind}: no such file {str(path)!r}")
    try:
        if _is_json(path):
            doc = json.loads(path.read_text())
            header = doc["header"]
            arrays = {
                k: np.asarray(v["data"], dtype=np.dtype(v["dtype"])).reshape(v["shape"])
                for k, v in doc["arrays"].items()
            }
        else:
            npz = read_npz(path, "model file")
            if _HEADER_KEY not in npz:
                raise ValueError("no lpalfd header")
            header = json.loads(str(npz[_HEADER_KEY][()]))
            arrays = {k: v for k, v in npz.items() if k != _HEADER_KEY}
    except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(
            f"cannot load {kind} from {str(path)!r}: not a valid lpalfd model file ({exc})"
        ) from None
    if not isinstance(header, dict) or header.get("kind") != kind:
        found = header.get("kind") if isinstance(header, dict) else None
        raise ValueError(f"cannot load {kind} from {str(path)!r}: the file holds {found!r}")
    if header.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"cannot load {kind} from {str(path)!r}: unsupported format version "
            f"{header.get('format_version')!r} (expected {FORMAT_VERSION})"
        )
    params = header.get("params")
    if not isinstance(params, dict):
        raise ValueError(f"cannot load {kind} from {str(path)!r}: missing hyper-parameters")
    return params, arrays


def require(arrays: dict[str, NDArray[Any]], names: list[str], kind: str, path: Any) -> None:
    """Raise ``ValueError`` if any of ``names`` is missing from ``arrays``."""
    missing = [n for n in names if n not in arrays]
    if missing:
        raise ValueError(f"cannot load {kind} from {str(path)!r}: missing arrays {missing}")
