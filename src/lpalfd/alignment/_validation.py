"""Input and hyper-parameter validation of the alignment estimators (scikit-learn contract).

Arrays are validated by scikit-learn's own :func:`sklearn.utils.validation.validate_data`
(which also sets ``n_features_in_`` / ``feature_names_in_`` and checks them at predict
time); its ``ValueError`` is re-raised as :class:`lpalfd.exceptions.DataError` on one
line (``TypeError`` for non-numeric entries is kept, as scikit-learn's checks expect).
Bad hyper-parameters raise :class:`lpalfd.exceptions.ConfigError` naming the parameter
and what is valid.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.utils.validation import validate_data

from lpalfd._checks import check_positive, reject_masked, shown
from lpalfd.exceptions import ConfigError, DataError

__all__ = ["check_choice", "check_param", "validate_fit", "validate_predict"]


#: Largest |value| a training array may hold: its squares and sums stay finite.
MAX_ABS_VALUE = 1e100


def _one_line(msg: str) -> str:
    return re.sub(r"\s+", " ", msg).strip()


def validate_fit(
    est: Any, X: ArrayLike, y: ArrayLike, *, min_samples: int = 1
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate paired ``(N, d_s)`` / ``(N, d_t)`` training arrays, set ``n_features_in_``.

    Masked arrays with masked entries are refused (the mask would be dropped), and so are
    values beyond :data:`MAX_ABS_VALUE` (their squares overflow in the covariances).
    """
    reject_masked(X, "X (source domain)")
    reject_masked(y, "y (target domain)")
    try:
        xs, xt = validate_data(
            est,
            X,
            y,
            multi_output=True,
            y_numeric=True,
            dtype=np.float64,
            ensure_min_samples=min_samples,
        )
    except ValueError as exc:
        raise DataError(_one_line(str(exc))) from None
    for arr, name in ((xs, "X (source domain)"), (xt, "y (target domain)")):
        big = float(np.max(np.abs(arr))) if arr.size else 0.0
        if big > MAX_ABS_VALUE:
            # squared in the covariances: numpy's LinAlgError ("did not converge") otherwise
            raise DataError(
                f"{name} holds values up to {big:.3g}, beyond +-{MAX_ABS_VALUE:g}; rescale "
                "it (wrong units?)"
            )
    if xt.ndim != 2:
        # Domains are vector sets: a 1-D target would silently become one column.
        raise DataError(
            f"y (target domain) must be 2-D (N, d_t), got shape {xt.shape}. Reshape your "
            f"data: a single target column with y[:, None]"
        )
    return np.asarray(xs, dtype=np.float64), np.asarray(xt, dtype=np.float64)


def validate_predict(est: Any, X: ArrayLike) -> NDArray[np.float64]:
    """Validate an ``(M, n_features_in_)`` query (``M = 0`` allowed)."""
    reject_masked(X, "X")
    try:
        xs = validate_data(est, X, reset=False, dtype=np.float64, ensure_min_samples=0)
    except ValueError as exc:
        raise DataError(_one_line(str(exc))) from None
    return np.asarray(xs, dtype=np.float64)


def check_param(
    value: Any,
    name: str,
    *,
    integer: bool = False,
    allow_zero: bool = False,
    allow_none: bool = False,
) -> None:
    """Raise :class:`ConfigError` unless ``value`` is a finite number > 0 (or >= 0, None)."""
    if allow_none and value is None:
        return
    try:
        check_positive(value, name, integer=integer, allow_zero=allow_zero)
    except DataError as exc:
        extra = " or None" if allow_none else ""
        raise ConfigError(f"{exc}{extra}") from None


def check_choice(value: Any, name: str, choices: Sequence[Any]) -> None:
    """Raise :class:`ConfigError` unless ``value`` is one of ``choices``."""
    if not any(value == c and type(value) is type(c) for c in choices):
        valid = ", ".join(repr(c) for c in choices)
        raise ConfigError(f"{name} must be one of {valid}, got {shown(value)}")
