"""Unit sanity checks: positions that look like millimetres, joints that look like degrees.

lpalfd works in metres and radians. A file in millimetres or degrees is still numbers,
so nothing fails: the alignment just learns nonsense. These checks look at the range of
every column and warn (``LpalfdWarning``) when it is far beyond what metres or radians
give, naming the column, so the user can convert or declare the units.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from lpalfd._checks import as_float_array
from lpalfd.exceptions import DataError, LpalfdWarning

__all__ = ["MAX_ABS_METRES", "MAX_ABS_RADIANS", "MAX_RANGE_METRES", "check_units"]

#: A position coordinate beyond this (m) is not an arm in a room or a camera frame; in
#: millimetres a shoulder 1.4 m above the floor already reads 1400.
MAX_ABS_METRES = 50.0
#: A position column spanning more than this (m) is not one arm's (or one person's) motion.
MAX_RANGE_METRES = 10.0
#: A revolute joint beyond +-(2 pi + 0.5) rad (~ +-390 deg) is most likely in degrees
#: (continuous joints that wrap several times are the exception: pass ``warn=False``).
MAX_ABS_RADIANS = 2 * np.pi + 0.5


def check_units(
    data: ArrayLike,
    columns: Sequence[str],
    kind: Literal["position", "joint"],
    *,
    source: str = "",
    warn: bool = True,
) -> list[str]:
    """Warn about columns whose values look like millimetres (positions) or degrees (joints).

    Parameters
    ----------
    data : array_like, shape (N, len(columns))
        The values, supposedly in metres (``kind="position"``) or radians
        (``kind="joint"``, revolute joints; prismatic joints in metres pass too).
    columns : sequence of str
        The column names, used in the warning.
    kind : {"position", "joint"}
    source : str
        Where the data came from (file name), prefixed to the warning.
    warn : bool
        Emit the warning (default) or only return the suspicious columns.

    Returns
    -------
    list of str
        The suspicious columns (empty when all look right).

    Notes
    -----
    Positions are suspicious when ``max |value| > MAX_ABS_METRES`` or the column's range
    exceeds ``MAX_RANGE_METRES``; joints when ``max |value| > MAX_ABS_RADIANS``. Small
    motions recorded in degrees (all within +-6.8) cannot be told from radians.
    """
    arr = as_float_array(data, "data", ndim=2, min_rows=0, allow_nonfinite=True)
    cols = list(columns)
    if arr.shape[1] != len(cols):
        raise DataError(f"data has {arr.shape[1]} columns but {len(cols)} column names were given")
    if kind not in ("position", "joint"):
        raise DataError(f"kind must be 'position' or 'joint', got {kind!r}")
    if arr.shape[0] == 0:
        return []
    finite = np.where(np.isfinite(arr), arr, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
        peak = np.nanmax(np.abs(finite), axis=0)
        span = np.nanmax(finite, axis=0) - np.nanmin(finite, axis=0)
    if kind == "position":
        bad = (peak > MAX_ABS_METRES) | (span > MAX_RANGE_METRES)
        hint = "metres; they look like millimetres (divide by 1000 or declare the units)"
    else:
        bad = peak > MAX_ABS_RADIANS
        hint = "radians; they look like degrees (convert with numpy.radians)"
    flagged = [c for c, b in zip(cols, bad, strict=True) if b]
    if flagged and warn:
        where = f"{source}: " if source else ""
        ranges = ", ".join(
            f"{c} in [{np.nanmin(finite[:, i]):.4g}, {np.nanmax(finite[:, i]):.4g}]"
            for i, c in enumerate(cols)
            if c in flagged
        )
        warnings.warn(f"{where}column(s) {ranges} should be {hint}", LpalfdWarning, stacklevel=2)
    return flagged
