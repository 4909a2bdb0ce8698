"""Input validation shared by every public entry point.

Errors are raised at the public boundary with the argument's name and what was
wrong, so users never meet a NaN or a stack trace from deep inside numpy.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd.exceptions import DataError, FileFormatError, LpalfdWarning

__all__ = [
    "LpalfdWarning",
    "as_float_array",
    "as_points",
    "check_positive",
    "check_random_state",
    "read_npz",
    "reject_masked",
    "shown",
]


def shown(value: Any) -> str:
    """``repr`` for a message: numpy scalars as plain Python numbers (numpy 2 writes
    ``np.float64(0.49)``)."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def reject_masked(x: Any, name: str) -> None:
    """Refuse a numpy masked array with masked entries (``np.asarray`` drops the mask:
    the masked values, often fill garbage, would be used as data)."""
    if isinstance(x, np.ma.MaskedArray) and np.ma.getmaskarray(x).any():
        n = int(np.ma.getmaskarray(x).sum())
        raise DataError(
            f"{name} is a masked array with {n} masked entries; lpalfd does not honour masks: "
            f"drop those samples or fill them first (x.filled(value), x[~x.mask.any(axis=1)])"
        )


def as_float_array(
    x: ArrayLike,
    name: str,
    *,
    ndim: int | None = None,
    n_cols: int | None = None,
    min_rows: int = 1,
    allow_nonfinite: bool = False,
) -> NDArray[np.float64]:
    """Convert ``x`` to a float64 array and validate it.

    Parameters
    ----------
    x : array_like
        The value to check.
    name : str
        The argument's name, used in error messages.
    ndim : int, optional
        Required number of dimensions.
    n_cols : int, optional
        Required size of the last axis (for 2-D arrays: number of columns).
    min_rows : int
        Minimum size of the first axis.
    allow_nonfinite : bool
        If False (default) NaN and inf raise a ``ValueError`` naming the first bad entry.

    Returns
    -------
    numpy.ndarray
        ``x`` as a float64 array.

    Raises
    ------
    ValueError
        If ``x`` is not numeric, has the wrong shape or holds NaN/inf.
    """
    reject_masked(x, name)
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name} must be a numeric array, got {type(x).__name__}: {exc}") from None
    if ndim is not None and arr.ndim != ndim:
        hint = ""
        if ndim == 2 and arr.ndim == 1:
            hint = " (reshape a single sample with x[None, :], a single feature with x[:, None])"
        raise DataError(f"{name} must be {ndim}-D, got shape {arr.shape}{hint}")
    if n_cols is not None and (arr.ndim == 0 or arr.shape[-1] != n_cols):
        raise DataError(f"{name} must have {n_cols} columns, got shape {arr.shape}")
    if arr.ndim > 0 and arr.shape[0] < min_rows:
        raise DataError(f"{name} must have at least {min_rows} row(s), got shape {arr.shape}")
    if not allow_nonfinite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = ", ".join(str(int(i)) for i in bad)
        raise DataError(
            f"{name} contains NaN or inf (first at index [{where}]: {arr[tuple(bad)]!r})"
        )
    return arr


def as_points(x: ArrayLike, name: str, dim: int = 3, *, min_rows: int = 1) -> NDArray[np.float64]:
    """Validate an ``(N, dim)`` array of points; a single point of shape ``(dim,)`` is accepted."""
    arr = as_float_array(x, name)
    if arr.ndim == 1:
        arr = arr[None, :]
    return as_float_array(arr, name, ndim=2, n_cols=dim, min_rows=min_rows)


def check_positive(
    value: Any, name: str, *, integer: bool = False, allow_zero: bool = False
) -> Any:
    """Raise ``ValueError`` unless ``value`` is a finite positive number (or int)."""
    ok_type = (
        isinstance(value, (int, np.integer))
        if integer
        else isinstance(value, (int, float, np.integer, np.floating))
    )
    if isinstance(value, bool) or not ok_type:
        kind = "an integer" if integer else "a number"
        raise DataError(f"{name} must be {kind}, got {shown(value)}")
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise DataError(f"{name} must be {bound}, got {shown(value)}")
    return value


def check_random_state(seed: Any) -> np.random.Generator:
    """Turn ``None``, an int or a Generator into a ``numpy.random.Generator``."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (bool, np.bool_)):
        raise DataError(f"random_state must be None, an int or a numpy Generator, got {seed!r}")
    if seed is None or isinstance(seed, (int, np.integer)):
        if seed is not None and seed < 0:
            # numpy's bare "expected non-negative integer" names no argument
            raise DataError(f"random_state must be a non-negative int (a seed), got {shown(seed)}")
        return np.random.default_rng(seed)
    if isinstance(seed, np.random.RandomState):
        return np.random.default_rng(seed.randint(0, 2**31 - 1))
    raise DataError(f"random_state must be None, an int or a numpy Generator, got {seed!r}")


def read_npz(path: str | os.PathLike[str], what: str = "file") -> dict[str, NDArray[Any]]:
    """All arrays of an ``.npz`` file, never unpickling anything.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If it is not an ``.npz`` archive (numpy's own message would talk about pickles)
        or holds object arrays.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {p}")
    if not zipfile.is_zipfile(p):
        raise FileFormatError(f"{what} {p} is not an .npz archive")
    try:
        with np.load(p, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise FileFormatError(f"{what} {p} cannot be read as .npz: {exc}") from None
