"""Gaussian helpers shared by the dense EM (:mod:`._gmm`) and the sparse responsibilities
(:mod:`._sparse`): one place, so neither imports the other for them."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["FAST_LOGP_TOL", "log_det_precision", "precision_cholesky"]

# Absolute error allowed in a quadratic-form log-density before the row is recomputed
# by the direct form (responsibilities then carry a relative error <= 2 * this).
FAST_LOGP_TOL = 1e-8


def precision_cholesky(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """Batched ``L_k`` (upper triangular) with ``inv(cov_k) = L_k @ L_k.T``, as sklearn.

    Raises ``numpy.linalg.LinAlgError`` if some covariance is not positive definite.
    """
    chol = np.linalg.cholesky(cov)  # lower, batched
    inv = np.linalg.inv(chol)  # batched (d x d)
    return np.ascontiguousarray(np.swapaxes(np.tril(inv), -1, -2))


def log_det_precision(prec_chol: NDArray[np.float64]) -> NDArray[np.float64]:
    """``log det L_k`` = ``1/2 log det P_k``, shape ``(K,)``."""
    return np.sum(np.log(np.diagonal(prec_chol, axis1=1, axis2=2)), axis=1)
