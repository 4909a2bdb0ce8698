"""Vectorised Gaussian-mixture kernels for LPA: log-densities, EM and 2-means.

Everything here works on ``(N, d)`` arrays with small ``d`` (the joint columns) and
up to a few hundred components, and is written as a handful of BLAS products plus
elementwise passes over ``(N, K)`` arrays; only ``(d x d)`` matrices go through
LAPACK (batched Cholesky / inverse).

Quadratic-form log-densities
----------------------------
With ``P_k = L_k L_k^T`` and data centred on a fixed point ``c``
(``x' = x - c``, ``mu'_k = mu_k - c``),

``log pi_k + log N(x | mu_k, Sigma_k) = -1/2 x'^T P_k x' + (P_k mu'_k)^T x' + const_k``,

which is linear in the features ``phi(x') = [x'_i x'_j (i <= j), x'_i, 1]``.  All
``K`` weighted log-densities are then ONE ``(N, q) @ (q, K)`` product
(``q = d(d+1)/2 + d + 1``, 15 for d = 4) instead of the ``(N, K*d)`` intermediate of
the direct form ``||(x - mu_k) L_k||^2``.  The expansion loses accuracy by
cancellation when ``|x'|`` is large compared with the component widths;
:func:`quadratic_error_bound` gives a rigorous per-row bound on the absolute error
(``(q + 6) eps * sum_j |phi_j C_jk|``: GEMM rounding ``q eps``, feature and
coefficient rounding, majorised per row by ``a |x'|^2 + b |x'| + c`` with constants
that are maxima over the components), and callers recompute the
rows whose bound exceeds their tolerance with the direct form.

The majorant is loose where one component is thin: in 7 joint dimensions the teacher's
joints from pose IK lie on a 6-D manifold, some components reach the ``reg_covar``
floor (``|P_k| = 1e6``) and its ``a |x'|^2`` failed the 1e-8 tolerance on 52-76 % of
the rows of the Panda pose fits, though no entry's error exceeded 3e-10.  Rows whose
majorant fails are therefore checked against the bound itself, entry by entry: one more
GEMM, ``|phi| @ |C|`` (:func:`quadratic_entry_bound`), on those rows only, and
:func:`repair_log_prob` recomputes by the direct form only the block of (rows,
components) where some entry's bound fails (the thin components' columns), not whole
rows; the rows whose majorant holds (all of them in 4 dimensions) take the same path
as before.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import os
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sklearn.exceptions import ConvergenceWarning

from lpalfd.alignment._gauss import FAST_LOGP_TOL, log_det_precision, precision_cholesky
from lpalfd.exceptions import LpalfdError

_LOG_2PI = float(np.log(2.0 * np.pi))
_EPS = float(np.finfo(np.float64).eps)
#: Row chunks of the EM steps (fixed, so results do not depend on the thread count).
_EM_CHUNKS = 4
# Extra threshold slack (nats) of the sparse E-step halos: > 0 lets them be reused while
# EM moves the components (see _sparse.drifted_upper).  On the 4-DoF benchmark EM moves
# the precisions by up to ~20% per iteration, the drift exceeds any useful slack and
# rebuilding every iteration was fastest, hence 0 (no reuse).
_EM_SLACK = 0.0
#: Groups of k-d leaves of the sparse E-step (fixed: results independent of threads).
_EM_GROUPS = 8
_EXP_FLOOR = 600.0


# ---------------------------------------------------------------------- quadratic form
@dataclass(frozen=True)
class QuadraticForm:
    """Coefficients of the weighted log-densities as a linear map of ``phi(x - centre)``."""

    centre: NDArray[np.float64]  # (d,)
    coef: NDArray[np.float64]  # (q, K)
    # Majorants of sum_j |phi_j C_jk| = a r^2 + b r + c0, r = |x - centre| (max over k).
    a: float
    b: float
    c0: float

    @property
    def n_terms(self) -> int:
        return int(self.coef.shape[0])

    @functools.cached_property
    def abs_coef(self) -> NDArray[np.float64]:
        """``|coef|``, for the entry-wise rounding bound (:func:`quadratic_entry_bound`)."""
        return np.abs(self.coef)


def _triu(d: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.triu_indices(d)


def quadratic_form(
    log_weights: NDArray[np.float64],
    means: NDArray[np.float64],
    prec_chol: NDArray[np.float64],
    centre: NDArray[np.float64],
) -> QuadraticForm:
    """Build the ``(q, K)`` coefficients of ``log pi_k + log N(x | k)`` (see module doc)."""
    k, d = means.shape
    iu, ju = _triu(d)
    prec = prec_chol @ np.swapaxes(prec_chol, 1, 2)  # P_k = L_k L_k^T
    prec = 0.5 * (prec + np.swapaxes(prec, 1, 2))
    mup = means - centre
    p_mu = np.einsum("kij,kj->ki", prec, mup)
    const = (
        log_weights
        + log_det_precision(prec_chol)
        - 0.5 * d * _LOG_2PI
        - 0.5 * np.einsum("ki,ki->k", mup, p_mu)
    )
    nq = iu.size
    coef = np.empty((nq + d + 1, k))
    off = np.where(iu == ju, 1.0, 2.0)  # x_i x_j appears twice for i != j
    coef[:nq] = (-0.5 * off * prec[:, iu, ju]).T
    coef[nq : nq + d] = p_mu.T
    coef[nq + d] = const
    # sum_ij |P_ij x_i x_j| <= ||abs(P)||_2 |x|^2 (abs(P) is symmetric: eigvalsh)
    a = float(np.max(0.5 * np.linalg.eigvalsh(np.abs(prec))[:, -1])) if k else 0.0
    b = float(np.max(np.sum(np.abs(p_mu), axis=1))) if k else 0.0
    c0 = float(np.max(np.abs(const))) if k else 0.0
    return QuadraticForm(np.asarray(centre, dtype=np.float64), np.ascontiguousarray(coef), a, b, c0)


def quadratic_features(x: NDArray[np.float64], centre: NDArray[np.float64]) -> NDArray[np.float64]:
    """``phi(x - centre)``, shape ``(N, q)``."""
    n, d = x.shape
    iu, ju = _triu(d)
    xc = x - centre
    phi = np.empty((n, iu.size + d + 1))
    np.multiply(xc[:, iu], xc[:, ju], out=phi[:, : iu.size])
    phi[:, iu.size : iu.size + d] = xc
    phi[:, -1] = 1.0
    return phi


def quadratic_error_bound(phi: NDArray[np.float64], qf: QuadraticForm) -> NDArray[np.float64]:
    """Per-row bound on the absolute rounding error of ``phi @ qf.coef`` (all k)."""
    d = qf.centre.size
    nq = d * (d + 1) // 2
    r2 = np.sum(phi[:, nq : nq + d] ** 2, axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        mag = qf.a * r2 + qf.b * np.sqrt(r2) + qf.c0
    return (qf.n_terms + 6) * _EPS * mag


def quadratic_entry_bound(phi: NDArray[np.float64], qf: QuadraticForm) -> NDArray[np.float64]:
    """Bound on the absolute rounding error of each entry of ``phi @ qf.coef``, ``(N, K)``:
    ``(q + 6) eps sum_j |phi_j C_jk|``, the bound that :func:`quadratic_error_bound`
    majorises (never larger than it).  Its own GEMM sums non-negative terms (relative
    rounding <= ``q eps``), covered by the factor ``1 + 2 q eps``; NaN where ``phi``
    overflowed."""
    q = qf.n_terms
    with np.errstate(over="ignore", invalid="ignore"):
        mag = np.abs(phi) @ qf.abs_coef
        mag *= (q + 6) * _EPS * (1.0 + 2.0 * q * _EPS)
    return mag


def _failing_entries(
    phi: NDArray[np.float64], qf: QuadraticForm, tol: float
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """The rows whose cheap majorant (:func:`quadratic_error_bound`) exceeds ``tol`` (or
    is NaN), and for those rows which entries' own bound (:func:`quadratic_entry_bound`,
    one GEMM on them only) does: ``(rows, fail (len(rows), K))``."""
    rows = np.flatnonzero(~(quadratic_error_bound(phi, qf) <= tol))
    if not rows.size:
        return rows, np.zeros((0, qf.coef.shape[1]), dtype=bool)
    return rows, ~(quadratic_entry_bound(phi[rows], qf) <= tol)


def repair_log_prob(
    lp: NDArray[np.float64],
    phi: NDArray[np.float64],
    qf: QuadraticForm,
    x: NDArray[np.float64],
    means: NDArray[np.float64],
    prec_chol: NDArray[np.float64],
    log_w: NDArray[np.float64],
    tol: float = FAST_LOGP_TOL,
) -> NDArray[np.intp]:
    """Make every entry of ``lp = phi @ qf.coef`` exact to ``tol``, in place.

    Rows whose majorant fails (:func:`quadratic_error_bound`) are checked entry by
    entry (:func:`quadratic_entry_bound`); the block of those rows and components in
    which some entry's bound exceeds ``tol`` is recomputed by the direct form
    (:func:`log_gaussians` of ``x``, the points ``phi`` was built from, plus ``log_w``).
    Returns the rows of that block whose direct values are not all finite (queries so
    far that the Mahalanobis distance overflows), for the caller to handle.
    """
    rows, fail = _failing_entries(phi, qf, tol)
    rows = rows[np.any(fail, axis=1)]
    if not rows.size:
        return rows
    cols = np.flatnonzero(np.any(fail, axis=0))
    block = log_gaussians(x[rows], means[cols], prec_chol[cols]) + log_w[cols]
    lp[np.ix_(rows, cols)] = block
    return rows[~np.all(np.isfinite(block), axis=1)]


def quadratic_bound_fails(
    phi: NDArray[np.float64], qf: QuadraticForm, tol: float = FAST_LOGP_TOL
) -> NDArray[np.bool_]:
    """Rows whose rounding bound exceeds ``tol`` (or is NaN): the fast form cannot be
    trusted there and the direct form recomputes them.

    The cheap majorant first (:func:`quadratic_error_bound`, O(N)); the rows it fails
    are checked by the entry-wise bound (:func:`quadratic_entry_bound`, one GEMM on
    them), so a thin component no longer sends every row to the direct form."""
    rows, fail = _failing_entries(phi, qf, tol)
    bad = np.zeros(phi.shape[0], dtype=bool)
    bad[rows] = np.any(fail, axis=1)
    return bad


def shifted_exp(lp: NDArray[np.float64]) -> NDArray[np.float64]:
    """In place ``exp(lp - rowmax)`` with the exponent floored at ``-_EXP_FLOOR``; returns the row max.

    The floor keeps every weight a normal float: ``exp`` producing subnormals and BLAS
    products with subnormal operands are 5-10x slower on x86.  A weight that would be
    below ``exp(-600) ~ 3e-261`` (relative to the largest one in its row) is stored as
    ``3e-261`` instead, which changes sums of such weights by far less than one ulp.
    """
    mx = np.max(lp, axis=1, keepdims=True)
    lp -= mx
    np.maximum(lp, -_EXP_FLOOR, out=lp)
    np.exp(lp, out=lp)
    return mx


def log_gaussians(
    x: NDArray[np.float64], means: NDArray[np.float64], prec_chol: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Direct form ``log N(x_n | mu_k, Sigma_k)`` for all n, k, shape ``(N, K)``."""
    n, d = x.shape
    k = means.shape[0]
    log_det = log_det_precision(prec_chol)
    # y_nk = (x_n - mu_k) @ L_k for all k as ONE (N, d) @ (d, K*d) BLAS product.
    l_cat = prec_chol.transpose(1, 0, 2).reshape(d, k * d)
    mu_l = np.einsum("kd,kde->ke", means, prec_chol).reshape(k * d)
    with np.errstate(over="ignore", invalid="ignore"):
        y = (x @ l_cat - mu_l).reshape(n, k, d)
        maha = np.einsum("nke,nke->nk", y, y)
    return -0.5 * (d * _LOG_2PI + maha) + log_det


# ---------------------------------------------------------------------- EM
@dataclass
class EMResult:
    weights: NDArray[np.float64]
    means: NDArray[np.float64]
    covariances: NDArray[np.float64]
    precisions_cholesky: NDArray[np.float64]
    converged: bool
    n_iter: int
    lower_bound: float


def _covariances_from_moments(
    second: NDArray[np.float64],
    nk: NDArray[np.float64],
    means: NDArray[np.float64],
    reg_covar: float,
) -> NDArray[np.float64]:
    """Weighted covariances ``sum_n r_nk (x_n - mu_k)(x_n - mu_k)^T / N_k + reg I``.

    From the second moments ``second = resp.T @ xx`` of the (globally centred) data: one
    GEMM instead of K passes; exact per-component two-pass covariances are the fallback
    for any component that comes out not positive definite.
    """
    k, d = means.shape
    cov = second.reshape(k, d, d) / nk[:, None, None] - means[:, :, None] * means[:, None, :]
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    cov[:, np.arange(d), np.arange(d)] += reg_covar
    return cov


def _exact_covariance(
    x: NDArray[np.float64], r: NDArray[np.float64], nk: float, mu: NDArray[np.float64], reg: float
) -> NDArray[np.float64]:
    diff = x - mu
    c = (r[:, None] * diff).T @ diff / nk
    c.flat[:: c.shape[0] + 1] += reg
    return c


def _safe_precision_cholesky(
    cov: NDArray[np.float64],
    recompute: object,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    try:
        return cov, precision_cholesky(cov)
    except np.linalg.LinAlgError:
        pass
    cov = cov.copy()
    for j in range(cov.shape[0]):
        try:
            np.linalg.cholesky(cov[j])
        except np.linalg.LinAlgError:
            cov[j] = recompute(j)  # type: ignore[operator]
    try:
        return cov, precision_cholesky(cov)
    except np.linalg.LinAlgError:
        raise LpalfdError(
            "Fitting the mixture model failed because some components have ill-defined "
            "empirical covariance (for instance caused by singleton or collapsed samples). "
            "Try to decrease the number of components, or increase reg_covar."
        ) from None


def _m_step(
    xc: NDArray[np.float64],
    nk: NDArray[np.float64],
    s1: NDArray[np.float64],
    s2: NDArray[np.float64],
    reg_covar: float,
    resp_of: Callable[[int], NDArray[np.float64]],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """scikit-learn's M-step from summed statistics: ``(weights, means, cov, prec_chol)``.

    ``nk``, ``s1``, ``s2``: the sums of the responsibilities, of ``r x`` and of
    ``r x x^T`` (flattened) over the centred data ``xc``; ``N_k = nk + 10 eps``;
    ``resp_of(j)``: component j's responsibilities over all of ``xc``, asked only for a
    component whose covariance from the moments is not positive definite (recomputed
    by the exact two-pass formula, see :func:`_safe_precision_cholesky`).
    """
    nk = nk + 10 * _EPS
    means_c = s1 / nk[:, None]
    cov = _covariances_from_moments(s2, nk, means_c, reg_covar)

    def _recompute(j: int) -> NDArray[np.float64]:
        return _exact_covariance(xc, resp_of(j), float(nk[j]), means_c[j], reg_covar)

    cov, prec_chol = _safe_precision_cholesky(cov, _recompute)
    weights = nk / xc.shape[0]
    return weights / weights.sum(), means_c, cov, prec_chol


def _warn_not_converged() -> None:
    # stacklevel 4 from here is 3 from fit_em / fit_em_sparse, where the warning was
    # raised before this helper: the same frame of the estimator is named
    warnings.warn(
        "EM did not converge. Try different init parameters, or increase max_iter, "
        "tol, or check for degenerate data.",
        ConvergenceWarning,
        stacklevel=4,
    )


def _em_workers(n_chunks: int) -> int:
    """Threads for the E-step chunks (BLAS runs single-threaded inside ``fit``)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(n_chunks, cpus or 1))


def fit_em(
    x: NDArray[np.float64],
    weights: NDArray[np.float64],
    means: NDArray[np.float64],
    prec_chol: NDArray[np.float64],
    *,
    reg_covar: float,
    max_iter: int,
    tol: float,
    progress: object = None,
) -> EMResult:
    """EM for a full-covariance GMM, same algorithm and stopping rule as scikit-learn.

    Starts from ``(weights, means, prec_chol)`` (E-step first, like
    ``GaussianMixture`` with ``weights_init/means_init/precisions_init``), stops when
    the mean log-likelihood changes by less than ``tol`` or after ``max_iter``
    iterations, and returns the parameters of the last M-step.  M-step as in sklearn:
    ``N_k = sum_n r_nk + 10 eps``, ``mu_k``, ``Sigma_k + reg_covar I``, ``pi_k`` renormalised.

    The E-step and the M-step's sufficient statistics are computed on a fixed number of
    row chunks in parallel threads (numpy and the single-threaded BLAS release the GIL)
    and summed in chunk order, so the result does not depend on the number of threads.
    """
    n, d = x.shape
    centre = x.mean(axis=0)
    xc = x - centre
    phi = quadratic_features(x, centre)
    xx = (xc[:, :, None] * xc[:, None, :]).reshape(n, d * d)
    means_c = means - centre
    cov = np.empty((means.shape[0], d, d))
    lower = -np.inf
    converged = False
    n_iter = 0
    n_chunks = _EM_CHUNKS if n >= _EM_CHUNKS * 512 else 1
    bounds = np.linspace(0, n, n_chunks + 1).astype(int)
    chunks = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
    resp_chunks: list[NDArray[np.float64]] = [np.empty(0)] * n_chunks

    def e_step(
        i: int,
        qf: QuadraticForm,
        log_w: NDArray[np.float64],
        prec: NDArray[np.float64],
        mu: NDArray[np.float64],
    ) -> tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        sl = chunks[i]
        lp = phi[sl] @ qf.coef
        repair_log_prob(lp, phi[sl], qf, xc[sl], mu, prec, log_w)
        mx = shifted_exp(lp)
        s = np.sum(lp, axis=1)
        ll = float(np.sum(np.log(s) + mx[:, 0]))
        lp /= s[:, None]
        resp_chunks[i] = lp
        return ll, lp.sum(axis=0), lp.T @ xc[sl], lp.T @ xx[sl]

    workers = _em_workers(n_chunks)
    pool = ThreadPoolExecutor(workers) if workers > 1 else None
    try:
        for n_iter in range(1, max_iter + 1):  # noqa: B007
            prev = lower
            log_w = np.log(weights)
            qf = quadratic_form(log_w, means_c, prec_chol, np.zeros(d))
            args = (qf, log_w, prec_chol, means_c)
            if pool is None:
                parts = [e_step(i, *args) for i in range(n_chunks)]
            else:
                parts = list(pool.map(e_step, range(n_chunks), *([a] * n_chunks for a in args)))
            lower = sum(p[0] for p in parts) / n
            # M-step from the summed sufficient statistics (chunk order fixed).
            weights, means_c, cov, prec_chol = _m_step(
                xc,
                sum(p[1] for p in parts),
                sum(p[2] for p in parts),
                sum(p[3] for p in parts),
                reg_covar,
                lambda j: np.concatenate([c[:, j] for c in resp_chunks]),
            )
            if progress is not None:
                progress.update(1)  # type: ignore[attr-defined]
                progress.set_postfix(loglik=f"{lower:.4f}")  # type: ignore[attr-defined]
            if abs(lower - prev) < tol:
                converged = True
                break
    finally:
        if pool is not None:
            pool.shutdown()
    if not converged:
        _warn_not_converged()
    return EMResult(weights, means_c + centre, cov, prec_chol, converged, n_iter, lower)


def fit_em_sparse(
    x: NDArray[np.float64],
    weights: NDArray[np.float64],
    means: NDArray[np.float64],
    prec_chol: NDArray[np.float64],
    labels: NDArray[np.intp],
    *,
    reg_covar: float,
    max_iter: int,
    tol: float,
    resp_tol: float,
    leaf_size: int,
    progress: object = None,
) -> tuple[EMResult, NDArray[np.intp]]:
    """:func:`fit_em` with certified sparse E-steps (:mod:`._sparse`), in bounded memory.

    Same M-step, ``reg_covar`` and stopping rule as :func:`fit_em`; every E-step uses,
    for each point, only the components of its k-d leaf's halo that lie within
    ``log(H / resp_tol)`` of its best (the halo leaves out at most ``resp_tol`` of its
    total weight, see :mod:`._sparse`, the per-point cut at most ``resp_tol`` more, see
    :mod:`._kernels`), so each point's responsibilities move by at most
    ``4 * resp_tol`` in total and the sufficient statistics equal the dense ones to that
    relative bound.  The loops are compiled (:mod:`._kernels`).  Memory: O(N d) plus
    ``_EM_GROUPS`` x K statistics and the halos, never ``N x K``.  ``labels`` (the initEM clusters)
    seed the lower bounds of the first E-step; the hard labels of the last E-step are
    returned with the result.  ``progress``: a tqdm-like bar updated once per iteration.
    """
    from lpalfd.alignment import _kernels, _sparse

    n, d = x.shape
    centre = x.mean(axis=0)
    xc = x - centre
    index = _sparse.TrainIndex.build(xc, leaf_size)
    means_c = means - centre
    k = means.shape[0]
    cov = np.empty((k, d, d))
    lower = -np.inf
    converged = False
    n_iter = 0
    labels = np.asarray(labels, dtype=np.intp).copy()
    halos = None
    ref = None
    n_builds = 0

    def e_step(comp, halos, upper):
        if upper is not None:
            halos = dataclasses.replace(halos, upper=upper)
        out = _kernels.estep(index.part, halos, comp, xc, _EM_GROUPS)
        if out is None:
            return None
        stats, ll, new_labels, _best = out
        nk, s1, s2 = stats[:, 0], stats[:, 1 : 1 + d], stats[:, 1 + d :]
        return nk, s1, s2, ll, new_labels

    for n_iter in range(1, max_iter + 1):  # noqa: B007
        prev = lower
        comp = _sparse.Components.from_gmm(np.log(weights), means_c, prec_chol)
        out = None
        if halos is not None and _EM_SLACK > 0:
            # Reuse the halos while the parameter drift keeps the certificate valid.
            out = e_step(comp, halos, _sparse.drifted_upper(halos, ref, comp))
        if out is None:
            lower_b = _sparse.own_log_prob(comp, xc, labels)
            halos = _sparse.build_halos(
                index.part, comp, lower_b, resp_tol, _EM_SLACK, boxes=index.boxes
            )
            ref = comp
            n_builds += 1
            out = e_step(comp, halos, None)
            if out is None:  # pragma: no cover - training points are certified
                raise RuntimeError("sparse E-step: a training point is not certified")
        nk, s1, s2, ll, labels = out
        lower = ll / n

        def _resp(j: int, _comp=comp) -> NDArray[np.float64]:
            lp_j = _comp.log_prob(xc, np.arange(k, dtype=np.intp)[j : j + 1])[:, 0]
            r = np.zeros(n)
            step = max(1, 2**24 // k)  # exact responsibilities of j, <= 128 MB at a time
            for a in range(0, n, step):
                sl = slice(a, a + step)
                full = _comp.log_prob(xc[sl], np.arange(k, dtype=np.intp))
                mx = full.max(axis=1)
                r[sl] = np.exp(lp_j[sl] - mx) / np.exp(full - mx[:, None]).sum(axis=1)
            return r

        weights, means_c, cov, prec_chol = _m_step(xc, nk, s1, s2, reg_covar, _resp)
        if progress is not None:
            progress.update(1)  # type: ignore[attr-defined]
            progress.set_postfix(loglik=f"{lower:.4f}", K=k)  # type: ignore[attr-defined]
        if abs(lower - prev) < tol:
            converged = True
            break
    if not converged:
        _warn_not_converged()
    return EMResult(weights, means_c + centre, cov, prec_chol, converged, n_iter, lower), labels


# ---------------------------------------------------------------------- 2-means
def two_means(
    x: NDArray[np.float64],
    rng: np.random.Generator,
    max_iter: int = 300,
    tol: float = 1e-4,
    compiled: bool = False,
) -> NDArray[np.intp]:
    """Labels (0/1) of a 2-means clustering of ``x`` (``(n, d)``, n >= 2).

    Same algorithm as ``sklearn.cluster.KMeans(n_clusters=2, n_init=1)``: greedy
    k-means++ seeding (2 local trials) followed by Lloyd iterations until the labels
    stop changing or the centre shift drops below ``tol`` times the mean variance.
    Duplicate points can leave one half empty (all labels 0).  ``compiled``: the same
    arithmetic and random draws as compiled loops (:mod:`._numba_kernels`; initEM on
    large N, where its ~N / 10 calls dominate; the same labels, tested).
    """
    if compiled:
        from lpalfd.alignment import _kernels

        # the random draws stay here, in the same order (the same stream)
        n = x.shape[0]
        kern = _kernels._jit()
        i0 = int(rng.integers(n))
        xc, d0, pot = kern.two_means_start(np.ascontiguousarray(x, dtype=np.float64), i0)
        if not pot > 0.0:
            return np.zeros(n, dtype=np.intp)
        return kern.two_means_finish(xc, d0, pot, i0, rng.random(2), int(max_iter), float(tol))
    n = x.shape[0]
    xc = x - x.mean(axis=0)
    c0 = xc[int(rng.integers(n))]
    d0 = np.sum((xc - c0) ** 2, axis=1)
    pot = float(d0.sum())
    if not pot > 0.0:
        return np.zeros(n, dtype=np.intp)
    cand = np.searchsorted(np.cumsum(d0), rng.random(2) * pot)
    cand = np.minimum(cand, n - 1)
    dc = np.sum((xc[None, :, :] - xc[cand][:, None, :]) ** 2, axis=2)
    best = int(np.argmin(np.minimum(d0, dc).sum(axis=1)))
    c1 = xc[cand[best]]
    thr = tol * float(np.mean(np.var(xc, axis=0)))
    centres = np.stack([c0, c1])
    labels = np.zeros(n, dtype=bool)
    for it in range(max_iter):
        # ||x - c1||^2 < ||x - c0||^2  <=>  2 x.(c1 - c0) > |c1|^2 - |c0|^2
        new = 2.0 * (xc @ (centres[1] - centres[0])) > (centres[1] @ centres[1]) - (
            centres[0] @ centres[0]
        )
        if it > 0 and np.array_equal(new, labels):
            break
        labels = new
        n1 = int(np.count_nonzero(labels))
        if n1 == 0 or n1 == n:
            break
        s1 = xc[labels].sum(axis=0)
        new_c = np.stack([(xc.sum(axis=0) - s1) / (n - n1), s1 / n1])
        shift = float(np.sum((new_c - centres) ** 2))
        centres = new_c
        if shift <= thr:
            labels = 2.0 * (xc @ (centres[1] - centres[0])) > (centres[1] @ centres[1]) - (
                centres[0] @ centres[0]
            )
            break
    return labels.astype(np.intp)
