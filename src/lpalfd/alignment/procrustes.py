"""Procrustes Analysis with correspondences (paper Section 4.3.2, Eqs. 6-9, Algs. 2-3).

Given paired samples ``z^s_i <-> z^t_i`` the data sets are centred on their means
``omega^s, omega^t`` and rotated into the eigenbases of their covariance matrices
(``s = B^s (z^s - omega^s)``, ``t = B^t (z^t - omega^t)``, Eqs. 6-7, where the rows
of ``B`` are the covariance eigenvectors in decreasing order of eigenvalue).  The
alignment ``f(s) = A s`` (Eq. 8) is the least-squares map between the rotated
coordinates, ``A = Sigma_ts Sigma_ss^-1`` (Eq. 9; the paper writes the product for
row vectors, we use column vectors, so ``A`` has shape ``(d_t, d_s)``).  A new point
is transferred with ``z^t = B^t# A B^s (z^s - omega^s) + omega^t`` (Alg. 3), where
``B^t#`` is the Moore-Penrose inverse of ``B^t``.

Source and target may have different dimensions ``d_s`` and ``d_t``.

Regularisation
--------------
``Sigma_ss`` is inverted through its eigen-decomposition: eigenvalues at or below
``rcond * lambda_max`` (``rcond = max(d_s, d_t) * eps``) are treated as exactly zero
(pseudo-inverse: no gain along directions the data never varied in), and a ridge
``reg * lambda_max`` is added to the others.  The default ``reg = 1e-12`` keeps exact
affine data exact (to ~1e-12 relative) while a rank-deficient or single-point cluster
yields a finite map (a cluster of identical points maps every query to the target
mean).  NaN never comes out of a fit on finite data.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted

from lpalfd.alignment import _persist
from lpalfd.alignment._validation import check_param, validate_fit, validate_predict
from lpalfd.exceptions import ConfigError, FileFormatError

__all__ = ["LinearMap", "ProcrustesAnalysis", "fit_linear_map"]


@dataclass(frozen=True)
class LinearMap:
    """The parameters of one Procrustes alignment (Alg. 2 output ``Theta``).

    Attributes
    ----------
    A : ndarray of shape (d_t, d_s)
        Alignment between the rotated source and target coordinates (Eq. 9).
    B_source : ndarray of shape (d_s, d_s)
        Rows: source covariance eigenvectors, decreasing eigenvalue (Eq. 6).
    B_target : ndarray of shape (d_t, d_t)
        Rows: target covariance eigenvectors, decreasing eigenvalue (Eq. 7).
    omega_source, omega_target : ndarray of shape (d_s,), (d_t,)
        Data means.
    coef : ndarray of shape (d_t, d_s)
        The composed map ``pinv(B_target) @ A @ B_source`` (precomputed for speed).
    intercept : ndarray of shape (d_t,)
        ``omega_target - coef @ omega_source``, so that ``z^t = coef @ z^s + intercept``.
    """

    A: NDArray[np.float64]
    B_source: NDArray[np.float64]
    B_target: NDArray[np.float64]
    omega_source: NDArray[np.float64]
    omega_target: NDArray[np.float64]
    coef: NDArray[np.float64]
    intercept: NDArray[np.float64]

    def transfer(self, z_source: NDArray[np.float64]) -> NDArray[np.float64]:
        """Algorithm 3: map ``(M, d_s)`` source points to ``(M, d_t)`` target points."""
        return z_source @ self.coef.T + self.intercept


def _eigbasis(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows = eigenvectors of a symmetric matrix, in decreasing order of eigenvalue."""
    _, vecs = np.linalg.eigh(cov)
    return vecs[:, ::-1].T.copy()


def fit_linear_map(
    z_source: NDArray[np.float64], z_target: NDArray[np.float64], reg: float = 1e-12
) -> LinearMap:
    """Algorithm 2 on validated, finite ``(N, d_s)`` / ``(N, d_t)`` arrays (N >= 1).

    This is the internal work-horse shared by :class:`ProcrustesAnalysis` and the local
    maps of LPA; it does no input validation.  See the module docstring for the
    regularisation.
    """
    n = z_source.shape[0]
    d_s, d_t = z_source.shape[1], z_target.shape[1]
    omega_s = z_source.mean(axis=0)
    omega_t = z_target.mean(axis=0)
    xs = z_source - omega_s
    xt = z_target - omega_t
    # Population covariances: the 1/N factor cancels in A, so the choice is irrelevant.
    B_s = _eigbasis(xs.T @ xs / n)
    B_t = _eigbasis(xt.T @ xt / n)
    s = xs @ B_s.T  # Eq. 6
    t = xt @ B_t.T  # Eq. 7
    # Sigma_ss is (numerically) diagonal in the rotated frame; invert the empirical
    # matrix rather than the eigenvalues so that exact affine data stay exact.
    sigma_ss = s.T @ s / n
    sigma_ts = t.T @ s / n
    lam, vecs = np.linalg.eigh(sigma_ss)
    lam_max = float(lam[-1]) if lam.size else 0.0
    inv = np.zeros_like(lam)
    if lam_max > 0.0:
        rcond = max(d_s, d_t) * np.finfo(np.float64).eps
        keep = lam > rcond * lam_max
        inv[keep] = 1.0 / (lam[keep] + reg * lam_max)
    sigma_ss_pinv = (vecs * inv) @ vecs.T
    A = sigma_ts @ sigma_ss_pinv  # Eq. 9 (column-vector form)
    coef = np.linalg.pinv(B_t) @ A @ B_s  # B^t# A B^s (Alg. 3)
    intercept = omega_t - coef @ omega_s
    return LinearMap(A, B_s, B_t, omega_s, omega_t, coef, intercept)


class ProcrustesAnalysis(RegressorMixin, BaseEstimator):
    """Global linear alignment of paired domains by Procrustes Analysis (Eqs. 6-9).

    Parameters
    ----------
    reg : float, default=1e-12
        Ridge added to the eigenvalues of the rotated source covariance, relative to
        the largest one; eigenvalues below ``max(d_s, d_t) * eps * lambda_max`` are
        dropped (pseudo-inverse).  Keeps rank-deficient data finite.

    Attributes
    ----------
    A_ : ndarray of shape (d_t, d_s)
        Alignment matrix between the rotated coordinates (Eq. 9).
    B_source_, B_target_ : ndarray of shape (d_s, d_s), (d_t, d_t)
        Eigenvector rotations (rows, decreasing eigenvalue) of Eqs. 6-7.
    omega_source_, omega_target_ : ndarray of shape (d_s,), (d_t,)
        Means of the training data.
    coef_ : ndarray of shape (d_t, d_s)
        Composed map ``pinv(B_target_) @ A_ @ B_source_``.
    intercept_ : ndarray of shape (d_t,)
        So that ``predict(X) == X @ coef_.T + intercept_``.
    n_features_in_ : int
        ``d_s``.
    n_targets_ : int
        ``d_t``.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(50, 3))
    >>> Y = X @ rng.normal(size=(3, 2)) + 1.0
    >>> pa = ProcrustesAnalysis().fit(X, Y)
    >>> bool(np.allclose(pa.predict(X), Y))
    True
    """

    _KIND = "lpalfd.ProcrustesAnalysis"
    _ARRAYS = ("A_", "B_source_", "B_target_", "omega_source_", "omega_target_", "coef_",
               "intercept_")  # fmt: skip

    def __init__(self, reg: float = 1e-12) -> None:
        self.reg = reg

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        # Domains are (N, d_t) vector sets: a 1-D target is rejected on purpose.
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        return tags

    def fit(self, X: ArrayLike, y: ArrayLike) -> ProcrustesAnalysis:
        """Learn the alignment from paired samples (Algorithm 2).

        Parameters
        ----------
        X : array_like of shape (N, d_s)
            Source domain vectors (e.g. joints then end-effector).
        y : array_like of shape (N, d_t)
            Corresponding target domain vectors (2-D: a 1-D ``y`` is rejected).

        Returns
        -------
        self

        Raises
        ------
        lpalfd.exceptions.ConfigError
            If ``reg`` is negative or not a number.
        lpalfd.exceptions.DataError
            On non-finite, mismatched or non-2-D inputs.
        """
        check_param(self.reg, "reg", allow_zero=True)
        xs, xt = validate_fit(self, X, y)
        m = fit_linear_map(xs, xt, float(self.reg))
        self.A_ = m.A
        self.B_source_ = m.B_source
        self.B_target_ = m.B_target
        self.omega_source_ = m.omega_source
        self.omega_target_ = m.omega_target
        self.coef_ = m.coef
        self.intercept_ = m.intercept
        self.n_targets_ = xt.shape[1]
        return self

    def predict(self, X: ArrayLike) -> NDArray[np.float64]:
        """Transfer source points to the target domain (Algorithm 3).

        Parameters
        ----------
        X : array_like of shape (M, d_s)

        Returns
        -------
        ndarray of shape (M, d_t)
        """
        check_is_fitted(self, "coef_")
        xs = validate_predict(self, X)
        return xs @ self.coef_.T + self.intercept_

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save hyper-parameters and fitted arrays to ``.npz`` (default) or ``.json``.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        check_is_fitted(self, "coef_")
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        return _persist.save_model(path, self._KIND, self.get_params(), arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ProcrustesAnalysis:
        """Load a model written by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            If the file is missing.
        lpalfd.exceptions.FileFormatError
            One line naming the file and the entry if it is foreign, corrupt or
            inconsistent: an unknown or invalid parameter, a non-numeric array, NaN/inf,
            shapes that do not fit together, rotations ``B`` that are not orthonormal, a
            composed map ``coef_`` / ``intercept_`` that does not follow from ``A_``,
            ``B_*`` and ``omega_*`` (an edited file).
        """
        params, arrays = _persist.load_model(path, cls._KIND)
        _persist.require(arrays, list(cls._ARRAYS), cls._KIND, path)
        where = f"cannot load {cls._KIND} from {str(path)!r}"
        obj = cls(**_check_params(params, where))
        for k in cls._ARRAYS:
            a = arrays[k]
            if a.dtype.kind not in "fiu":
                raise FileFormatError(f"{where}: array {k!r} has dtype {a.dtype}, not numbers")
            setattr(obj, k, np.asarray(a, dtype=np.float64))
        _check_loaded(obj, where)
        d_t, d_s = obj.coef_.shape
        obj.n_features_in_ = int(d_s)
        obj.n_targets_ = int(d_t)
        return obj


def _check_params(params: dict[str, Any], where: str) -> dict[str, Any]:
    """The saved hyper-parameters: only ``reg``, a finite number >= 0."""
    from lpalfd.io.values import get_float

    unknown = sorted(set(params) - {"reg"})
    if unknown:
        raise FileFormatError(f"{where}: unknown parameter(s) {unknown} (known: ['reg'])")
    try:
        reg = get_float(params, "reg", f"{where}: parameter", default=1e-12, minimum=0.0)
    except ConfigError as exc:
        raise FileFormatError(str(exc)) from None
    return {"reg": reg}


def _check_loaded(obj: ProcrustesAnalysis, where: str) -> None:
    """Semantic checks of loaded arrays (finiteness is checked by ``_persist``)."""
    coef = obj.coef_
    if coef.ndim != 2 or 0 in coef.shape:
        raise FileFormatError(
            f"{where}: 'coef_' must be a (d_t, d_s) matrix, got shape {coef.shape}"
        )
    d_t, d_s = coef.shape
    expected = {
        "A_": (d_t, d_s),
        "B_source_": (d_s, d_s),
        "B_target_": (d_t, d_t),
        "omega_source_": (d_s,),
        "omega_target_": (d_t,),
        "intercept_": (d_t,),
    }
    for k, shape in expected.items():
        got = getattr(obj, k).shape
        if got != shape:
            raise FileFormatError(
                f"{where}: inconsistent shapes: {k!r} is {got}, expected {shape} "
                f"(coef_ is {coef.shape})"
            )
    # The rows of B are covariance eigenvectors: orthonormal (to round-off).
    for k in ("B_source_", "B_target_"):
        b = getattr(obj, k)
        err = float(np.abs(b @ b.T - np.eye(b.shape[0])).max())
        if err > 1e-6:
            raise FileFormatError(
                f"{where}: {k!r} is not a rotation (rows not orthonormal, error {err:.3g})"
            )
    # coef_ and intercept_ (which predict uses) follow from A, B and omega (Alg. 3); a
    # file edited in one place only is refused. Tolerance: far above round-off.
    composed = np.linalg.pinv(obj.B_target_) @ obj.A_ @ obj.B_source_
    scale = max(float(np.abs(obj.A_).max()), float(np.abs(coef).max()), 1e-300)
    if float(np.abs(composed - coef).max()) > 1e-6 * scale:
        raise FileFormatError(
            f"{where}: 'coef_' is not pinv(B_target_) @ A_ @ B_source_ (the file was edited)"
        )
    icpt = obj.omega_target_ - coef @ obj.omega_source_
    scale = max(
        float(np.abs(obj.omega_target_).max()),
        float(np.abs(coef).max() * np.abs(obj.omega_source_).max()),
        1e-300,
    )
    if float(np.abs(icpt - obj.intercept_).max()) > 1e-6 * scale:
        raise FileFormatError(
            f"{where}: 'intercept_' is not omega_target_ - coef_ @ omega_source_ "
            "(the file was edited)"
        )
