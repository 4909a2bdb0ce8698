"""Local Procrustes Analysis (paper Section 4.3, Algorithms 1 and 4, Eqs. 3-5 and 10-12).

LPA approximates a non-linear map between two paired domains (rows ``d^s_i <-> d^t_i``,
joints then end-effector) by a Gaussian mixture over the source *joint* columns
(Fig. 11) and one Procrustes map per mixture component:

1. ``initEM`` (Algorithm 1) starts from one cluster and splits, with 2-means on the
   GMM columns, every cluster whose mapping error ``c_k`` exceeds ``c_min`` as long as
   both halves keep at least ``n_min`` points; it is repeated ``n_init`` times and the
   initialisation with the highest log-likelihood is kept;
2. a full-covariance GMM, initialised from it, is trained by EM on the GMM columns
   (default ``em="numpy"``: scikit-learn's EM algorithm vectorised over components
   in :mod:`lpalfd.alignment._gmm`, ~20x faster at K ~ 150; ``em="sklearn"`` runs
   :class:`~sklearn.mixture.GaussianMixture` itself — both agree to rounding); points are assigned to the component with the
   highest responsibility, and a Procrustes map (Algorithm 2) is learned per cluster
   on the full domain vectors;
3. a query is transferred with the responsibility-weighted sum of the local maps
   (Eqs. 11-12).  Responsibilities are computed in log space (log-sum-exp), so a query
   far from every component still gets finite weights that sum to one.

Mapping error (Eq. 5)
---------------------
Eq. (5) as printed, ``c_k = (1/N_k) sqrt(sum_i ||f_k(z^s_i) - z^t_i||^2)``, is the RMS
residual divided by ``sqrt(N_k)``.  It shrinks with the cluster size, so with the
paper's ``c_min = 0.005`` a planar-arm pair never splits at N = 1,000 (``c_1`` is about
6e-4) and LPA degenerates to plain Procrustes Analysis.  The default here is the RMS
of the cluster's residuals, ``sqrt(sum_i ||.||^2 / N_k)`` (``mapping_error="rms"``),
which gives the "narrow clusters" behaviour the paper describes; Eq. (5) as printed is
available as ``mapping_error="paper"``.

Degenerate clusters
-------------------
After EM a component whose hard-assigned cluster holds fewer than
``max(2, min(n_min, d_s + 1))`` points (too few for a well-posed affine map) is
dropped, the mixing weights are renormalised and the points are re-assigned; this is
repeated until every cluster is large enough (at worst one component remains).
Rank-deficient clusters are handled by the regularised pseudo-inverse of
:func:`lpalfd.alignment.procrustes.fit_linear_map`.

Cost (issue 15)
---------------
With the paper's hyper-parameters K grows about linearly with N (initEM keeps splitting
where the map is non-linear), so anything that touches every (point, component) pair
is quadratic in N.  ``algorithm="sparse"`` (default) keeps the method and makes its cost
local (:mod:`lpalfd.alignment._sparse`): a k-d tree over the training points gives each
leaf a *halo* of components, and a point's responsibilities are computed on its leaf's
halo only.  The halos are certified: the left-out components together carry less than
``resp_tol`` (default 1e-6) of the point's total weight; inside the halo, ``fit`` and
``predict`` also skip the components more than ``log(H / resp_tol)`` below the point's
best (at most ``resp_tol`` more, :mod:`lpalfd.alignment._kernels`), so a point's
responsibilities differ from the dense ones by at most ``4 * resp_tol`` in total
(``responsibilities()``, which returns them all: ``2 * resp_tol``, plus the 1e-8
rounding bound of its quadratic-form log-densities) and a prediction by at most
``4 * resp_tol * max_k ||f_k(x) - y(x)||``; query rows the certificate does not cover
(outside the training data's bounding box, or far below its density) are computed
over all K components.  initEM keeps clusters as index lists (O(N log K)); the
E-steps, the halo builds and predict are compiled per-point loops (numba) on all
cores, in memory O(N d) plus the halos, never N x K, and predict costs per query
about the halo size, not K.  Deviation from the paper (README "Where we deviate" 13):
none in the model; the weights below the cut are exactly 0 instead of below
``resp_tol`` of the point's.

The default ``resp_tol = 1e-6`` (it was 1e-12; saved models keep theirs): a millionth
of a point's weight bounds a prediction's difference from the exact one by
``4e-6 max_k ||f_k(x) - y(x)||`` (measured 3e-9 to 2e-8, in radians and metres, on
the scaling benchmark's pair), and at 10^6 samples it cuts what a query pays for
(halo 611 -> 397 components, kept 157 -> 66): predict 6.6e5 -> 1.2e6 points/s, fit
250 -> 152 s, the same K, EM iterations and task error (``bench/bench_lpa_scaling.py``,
docs/benchmarks.md).  ``resp_tol=1e-12`` gives predictions within ~1e-14 of the exact
ones, at that cost.
``algorithm="dense"`` is the exact computation over all K (the paper's variant; the
weighted log-densities of all K components as one GEMM of quadratic features, rows
whose rounding bound exceeds 1e-8 recomputed by the direct form; ``exact=True`` forces
the direct form everywhere), whose EM holds N x K responsibilities.

Before EM, ``fit`` estimates its peak memory and raises
:class:`lpalfd.exceptions.ResourceLimitError` when it exceeds the memory available
(``MemAvailable``, or a cgroup limit; ``memory_limit`` overrides), instead of being
killed; ``verbose=True`` shows tqdm progress bars of initEM and EM on stderr.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.mixture import GaussianMixture
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import ThreadpoolController, threadpool_limits
from tqdm.auto import tqdm

from lpalfd._checks import check_random_state
from lpalfd.alignment import _gmm, _persist, _sparse
from lpalfd.alignment._validation import check_choice, check_param, validate_fit, validate_predict
from lpalfd.alignment.procrustes import LinearMap, fit_linear_map
from lpalfd.exceptions import ConfigError, FileFormatError, LpalfdError, ResourceLimitError
from lpalfd.taskspace import POSITION

__all__ = ["LocalProcrustesAnalysis"]

_LOG_2PI = float(np.log(2.0 * np.pi))
# Rows per predict chunk are chosen so that one chunk's (rows, K) temporaries stay
# around this many float64 elements (~2 MB, cache friendly): big enough for BLAS, small in
# memory; at least _MIN_CHUNK rows (the direct form's (rows, K, d) then stays below ~60 MB
# up to K = 14,000: with 1,024 rows, exact=True on 1,000 rows at K = 7,733 grew the RSS
# by 0.47 GB).
_CHUNK_ELEMS = 262_144
_MIN_CHUNK, _MAX_CHUNK = 128, 8192
#: predict_labels: (rows, K) responsibilities per block, ~128 MB.
_LABEL_BLOCK_ELEMS = 16_777_216
_FAST_LOGP_TOL = _gmm.FAST_LOGP_TOL
_EM_METHODS = ("numpy", "sklearn")
_ALGORITHMS = ("auto", "sparse", "dense")
# algorithm="auto": dense when N * K (K after initEM) is at most this (dense EM then holds
# <= ~0.25 GB of responsibilities and is faster than the sparse one's per-leaf work).
_AUTO_NK = 10_000_000
# k-d leaf sizes (training points per leaf) of the sparse E-steps and of predict, and the
# extra threshold slack (nats) of the predict index, chosen on the 4-DoF benchmark pair
# (compiled kernels): smaller leaves give smaller halos but cost more halo bounds per
# EM iteration (the halos are rebuilt every iteration).  Fit at N = 40k, leaf 64 / 128
# / 256 / 512: 19.2 / 15.0 / 14.0 / 13.3 s.  Predict builds its halos once, and
# smaller leaves (smaller halos) pay off there: 200k queries at leaf 16 / 32 / 64 /
# 128: 0.17 / 0.19 / 0.21 / 0.25 s in the kernel; 32 keeps the index (saved with the
# model) at half the size of 16's.  The slack certifies held-out queries up to exp(-10)
# below the local training density (99.99% of them; 4 nats: 98%, the rest dense).
_EM_LEAF = 512
# Compiled kernels (numba; ~10-25 s to compile once, then cached): initEM from this many
# samples on, predict from this much dense work on (M rows x K components, counted in
# quadratic-form entries: a row whose rounding bound fails takes the direct form over all
# K, ~10 entries' cost each; below, the dense predict takes < ~0.1-0.2 s and needs no
# numba: loading the cached kernel costs ~0.6 s once per process, a call then 2-20 ms).
# Thin components make the bound fail (4-DoF benchmark pair, 2,000 rows: 0 % of the rows
# at K = 421, 73 % at K = 1,687, 34 % at K = 14,011), and a dense threshold on M x K
# alone made 1,400 rows at K = 14,011 take 0.7-1.0 s (dense) and 1,500 rows 15 ms
# (kernel).  Below _DENSE_BELOW_MK (M x K) the dense path is taken regardless.
_KERNEL_MIN_N = 20_000
_KERNEL_MIN_WORK = 20_000_000
_DENSE_BELOW_MK = 2_000_000
_DIRECT_COST = 10.0
# algorithm="auto": predict through the certified index from this many components on
# (dense predict runs at ~1.6e8 / K points/s on 2 cores where its quadratic bound holds,
# ~2e7 / K where it fails; the index at 3-3.5e6 up to K ~ 2,000 and 1.2-2e6 at K = 7,700-
# 41,500 on the 4-DoF benchmark pair at resp_tol 1e-6: its cost per query is the overlap).
_INDEX_MIN_K = 64
_PREDICT_LEAF = 32  # the smallest leaf of predict's index (see _predict_leaf)
_PREDICT_LEAF_MAX = 128
_PREDICT_SLACK = 10.0
_CONTROLLER: ThreadpoolController | None = None


def _predict_leaf(n: int, k: int) -> int:
    """Training points per k-d leaf of predict's index: about ``n / k``, a power of two
    from ``_PREDICT_LEAF`` (32) to ``_PREDICT_LEAF_MAX`` (128).

    A leaf's queries share one gather of its halo, whose size is set by the components
    overlapping the leaf, not by the leaf's points: with many points per component
    (N / K = 71 at N = 10^6 on the scaling pair), leaves of 32 points cut a component's
    region into several leaves that gather nearly the same halo, each for fewer
    queries.  Measured (200,000 queries, whole predict, resp_tol 1e-6): N = 10^6, K =
    14,040, leaves of 64: 180 ms vs 200 with 32 (1e-12: 322 vs 336); at N / K = 24-26
    (N = 40k, 200k, and 400k at constant overlap) 64 was slower or the same (40k: 73-77
    vs 65-70 ms), so those keep 32.
    """
    leaf = _PREDICT_LEAF
    while 2 * leaf <= n / max(k, 1) and 2 * leaf <= _PREDICT_LEAF_MAX:
        leaf *= 2
    return leaf


def _controller() -> ThreadpoolController:
    global _CONTROLLER
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


def _n_workers(n_chunks: int) -> int:
    """Threads for ``n_chunks`` predict chunks: CPUs available, capped by the BLAS limit."""
    if n_chunks < 2:
        return 1
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    blas = [int(i.get("num_threads", 1)) for i in _controller().info() if i["user_api"] == "blas"]
    return max(1, min(n_chunks, cpus or 1, max(blas, default=1)))


_MAPPING_ERRORS = ("rms", "paper")


def _mapping_error(
    m: LinearMap, zs: NDArray[np.float64], zt: NDArray[np.float64], kind: str
) -> float:
    """c_k of Eqs. (5)/(10): ``"rms"`` (default) or ``"paper"`` (RMS / sqrt(N_k))."""
    sq = float(np.sum((m.transfer(zs) - zt) ** 2))
    n = zs.shape[0]
    return float(np.sqrt(sq / n)) if kind == "rms" else float(np.sqrt(sq) / n)


def _groups(labels: NDArray[np.intp], k: int) -> list[NDArray[np.intp]]:
    """Sorted row indices of every label ``0..k-1`` (one stable sort, not k scans)."""
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(k + 1))
    return [order[bounds[j] : bounds[j + 1]] for j in range(k)]


_precision_cholesky = _gmm.precision_cholesky
#: Rows whose best two log-densities are within this (nats: 100 x _FAST_LOGP_TOL) are
#: labelled again when fit drops a component (see _fit).
_RELABEL_GAP = 1e-6


def _top_gap(lp: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row, the best value minus the second best (inf with one column)."""
    if lp.shape[1] < 2:
        return np.full(lp.shape[0], np.inf)
    top = np.partition(lp, -2, axis=1)[:, -2:]
    return top[:, 1] - top[:, 0]


_log_gaussians = _gmm.log_gaussians


def _log_responsibilities(
    x: NDArray[np.float64],
    log_weights: NDArray[np.float64],
    means: NDArray[np.float64],
    prec_chol: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Eq. (11) in log space; always finite rows that log-sum-exp to zero."""
    log_p = _log_gaussians(x, means, prec_chol) + log_weights
    bad = ~np.all(np.isfinite(log_p), axis=1)
    if np.any(bad):
        # Only for astronomically far queries whose Mahalanobis distance overflows:
        # compare components on a rescaled distance and give the nearest weight 1.
        y = np.einsum("nd,kde->nke", x[bad], prec_chol) - np.einsum("kd,kde->ke", means, prec_chol)
        scale = np.max(np.abs(y), axis=(1, 2), keepdims=True)
        scale[scale == 0] = 1.0
        nearest = np.argmin(np.sum((y / scale) ** 2, axis=2), axis=1)
        rows = np.full((nearest.size, means.shape[0]), -np.inf)
        rows[np.arange(nearest.size), nearest] = 0.0
        log_p[bad] = rows
        return log_p - logsumexp(log_p, axis=1, keepdims=True)
    return log_p - logsumexp(log_p, axis=1, keepdims=True)


def _available_memory() -> int | None:
    """Bytes this process may still allocate: MemAvailable, capped by a cgroup limit."""
    avail: int | None = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            lim = fh.read().strip()
        with open("/sys/fs/cgroup/memory.current") as fh:
            cur = int(fh.read().strip())
        if lim != "max":
            room = int(lim) - cur
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def _estimate_fit_bytes(
    n: int, d_s: int, d_t: int, d_g: int, k_dense: int | None, k: int | None = None
) -> int:
    """Peak bytes of fit beyond the inputs (float64 everywhere).

    Sparse: the validated copies, the centred GMM columns and their products, the
    labels and bounds (O(N d^2) in total), plus, once K is known (``k``), the E-step's
    per-group statistics (16 x K x (1 + d + d(d+1)/2)) and the halos of the EM and
    predict indexes (at most min(K, 1024) components per leaf, and twice that while
    they are built).  Dense EM (``k_dense`` components): additionally the N x K
    responsibilities and their exp/normalisation temporaries, about three N x K arrays.
    """
    q = d_g * (d_g + 1) // 2 + d_g + 1
    per_row = 2 * (d_s + d_t) + 4 * d_g + 3 * d_g * d_g + q + 9
    total = 8 * n * per_row + 64 * 2**20
    if k is not None:
        total += 8 * 16 * k * (1 + d_g + d_g * (d_g + 1) // 2)
        leaves = n // _PREDICT_LEAF + n // _EM_LEAF + 2
        total += 2 * 8 * leaves * min(k, 1024)
    if k_dense is not None:
        total += 8 * n * 3 * k_dense
    return int(total)


def _check_memory(
    est: LocalProcrustesAnalysis,
    n: int,
    d_s: int,
    d_t: int,
    d_g: int,
    k_dense: int | None,
    k: int | None = None,
) -> None:
    limit = est.memory_limit if est.memory_limit is not None else _available_memory()
    if limit is None:
        return
    need = _estimate_fit_bytes(n, d_s, d_t, d_g, k_dense, k)
    if need > limit:
        where = f"dense EM with K={k_dense}" if k_dense is not None else "the sparse fit"
        raise ResourceLimitError(
            f"LocalProcrustesAnalysis.fit needs about {need / 2**30:.2f} GiB for N={n} "
            f"({where}) but only {limit / 2**30:.2f} GiB are available (memory_limit): "
            f"{'use algorithm=' + chr(39) + 'sparse' + chr(39) + ', ' if k_dense else ''}"
            f"set max_components, a larger n_min, or subsample the babbling"
        )


_INDEX_INT = ("dim", "left", "right", "leaf_ids", "leaf_of_node", "indptr", "indices")
_INDEX_FLOAT = ("lo", "hi", "thr", "upper", "delta")


def _index_to_arrays(part: _sparse.Partition, halos: _sparse.Halos) -> dict[str, NDArray[Any]]:
    """The predict index as named arrays (only what routing and predict read)."""
    out: dict[str, NDArray[Any]] = {}
    for name in ("lo", "hi", "thr"):
        out[f"index_{name}"] = np.asarray(getattr(part, name), dtype=np.float64)
    for name in ("dim", "left", "right"):
        out[f"index_{name}"] = np.asarray(getattr(part, name), dtype=np.int64)
    for name in ("leaf_ids", "leaf_of_node", "indptr", "indices"):
        out[f"index_{name}"] = np.asarray(getattr(halos, name), dtype=np.int64)
    out["index_upper"] = np.asarray(halos.upper, dtype=np.float64)
    out["index_delta"] = np.array([halos.delta])
    return out


def _index_from_arrays(
    arrays: dict[str, NDArray[Any]], k: int, d_g: int, what: str
) -> tuple[_sparse.Partition, _sparse.Halos] | None:
    """Rebuild the predict index saved by :func:`_index_to_arrays` (None if absent)."""
    names = [f"index_{n}" for n in (*_INDEX_INT, *_INDEX_FLOAT)]
    if not any(n in arrays for n in names):
        return None  # a file of a dense model (or of an older version): dense predict
    if not all(n in arrays for n in names):
        raise FileFormatError(f"cannot load {what}: incomplete predict index")
    a = {n[6:]: np.asarray(arrays[n]) for n in names}
    ints = {n: a[n].astype(np.intp) for n in _INDEX_INT}
    n_nodes = a["dim"].size
    n_leaves = ints["leaf_ids"].size
    ok = (
        a["lo"].shape == (n_nodes, d_g)
        and a["hi"].shape == (n_nodes, d_g)
        and all(ints[n].shape == (n_nodes,) for n in ("left", "right", "leaf_of_node"))
        and a["thr"].shape == (n_nodes,)
        and n_nodes > 0
        and ints["indptr"].shape == (n_leaves + 1,)
        and a["upper"].shape == (n_leaves,)
        and a["delta"].shape == (1,)
        and bool(np.all(ints["dim"] < d_g))
        and bool(np.all((ints["leaf_ids"] >= 0) & (ints["leaf_ids"] < n_nodes)))
        and bool(np.all(ints["leaf_of_node"] < n_leaves))
        and bool(np.all((ints["left"] < n_nodes) & (ints["right"] < n_nodes)))
        and bool(np.all(np.diff(ints["indptr"]) >= 0))
        and int(ints["indptr"][0]) == 0
        and int(ints["indptr"][-1]) == ints["indices"].size
        and bool(np.all((ints["indices"] >= 0) & (ints["indices"] < k)))
    )
    inner = ints["dim"] >= 0
    ok = ok and bool(np.all(ints["left"][inner] > np.flatnonzero(inner)))
    ok = ok and bool(np.all(ints["right"][inner] > np.flatnonzero(inner)))
    if not ok:
        raise FileFormatError(f"cannot load {what}: inconsistent predict index")
    empty = np.empty(0, dtype=np.intp)
    part = _sparse.Partition(
        empty, empty, empty, a["lo"].astype(np.float64), a["hi"].astype(np.float64),
        ints["dim"], a["thr"].astype(np.float64), ints["left"], ints["right"], empty, empty,
    )  # fmt: skip
    halos = _sparse.Halos(
        ints["leaf_ids"], ints["leaf_of_node"], ints["indptr"], ints["indices"],
        a["upper"].astype(np.float64), float(a["delta"][0]),
    )  # fmt: skip
    return part, halos


class LocalProcrustesAnalysis(RegressorMixin, BaseEstimator):
    """Non-linear alignment of paired domains by Local Procrustes Analysis.

    Parameters
    ----------
    c_min : float, default=0.005
        Mapping-error threshold of Algorithm 1: a cluster whose error exceeds it is
        split. Smaller values give more, narrower clusters.
    n_min : int, default=15
        Minimum number of points in each half of a split (Algorithm 1). Also the
        minimum number of training samples.
    n_init : int, default=3
        Number of initEM runs; the one with the highest log-likelihood initialises EM.
    max_components : int or None, default=None
        Cap on the number of components K (None: only ``n_min`` limits K).
    mapping_error : {"rms", "paper"}, default="rms"
        How c_k is computed: ``"rms"`` is the RMS of the cluster's residuals;
        ``"paper"`` is Eq. (5) as printed (RMS / sqrt(N_k)), which barely ever splits
        at the paper's ``c_min`` (see the module docstring).
    n_joints : int or None, default=None
        Number of leading joint columns of the source vectors; the GMM is trained on
        them (Fig. 11). None: ``d_s - 3`` when ``d_s > 3`` (joints then a 3-D
        end-effector, :data:`lpalfd.taskspace.POSITION`), else all columns. Ignored when ``gmm_columns`` is given.
    gmm_columns : sequence of int or None, default=None
        Explicit source columns the GMM is trained on (overrides ``n_joints``).
    reg : float, default=1e-12
        Relative ridge of each local Procrustes map (see
        :func:`lpalfd.alignment.procrustes.fit_linear_map`).
    reg_covar : float, default=1e-6
        Added to the diagonal of every GMM covariance (initEM and EM).
    max_iter : int, default=100
        EM iterations.
    tol : float, default=1e-3
        EM convergence threshold on the lower bound.
    random_state : None, int or numpy Generator, default=None
        Seeds the 2-means splits and EM.
    em : {"numpy", "sklearn"}, default="numpy"
        EM implementation. ``"sklearn"`` is scikit-learn's
        :class:`~sklearn.mixture.GaussianMixture` (full covariances) started from the
        initEM solution, as the issue specified; ``"numpy"`` (default) is the same
        algorithm — same E/M-steps, ``reg_covar``, stopping rule (mean log-likelihood
        change < ``tol``) and ``max_iter`` — vectorised over components (one GEMM per
        E-step, two per M-step, batched Cholesky), about 20x faster at K ~ 150.  The
        two agree to rounding from the same initialisation (see the tests).  Both are
        dense EM (N x K responsibilities); with ``algorithm="sparse"`` and
        ``em="numpy"`` the EM is the sparse one (same algorithm, see the module doc).
    algorithm : {"auto", "sparse", "dense"}, default="auto"
        ``"sparse"``: certified sparse responsibilities in EM, labels, predict and
        :meth:`responsibilities` (cost local in the data, memory O(N d^2)).
        ``"dense"``: every component for every point (exact; the paper's variant).
        ``"auto"``: dense EM when ``N * K <= 1e7`` (K after initEM; e.g. N = 10,000
        with K ~ 400), where it is faster, else sparse; ``algorithm_`` tells which ran.
        With K >= 64, predict (large batches) and :meth:`responsibilities` then use
        the certified index whichever EM ran (cost per query: the components near it).
    resp_tol : float in (0, 1), default=1e-6
        Sparse only: the total weight of the components left out of a point's
        computation is below ``resp_tol`` times its total weight, so predictions are
        within ``4 * resp_tol * max_k ||f_k(x) - y(x)||`` of the exact ones (module
        docstring; 1e-12: ~1e-14, and slower at large N).
    verbose : bool, default=False
        Show tqdm progress bars of initEM and EM on stderr.
    memory_limit : int or None, default=None
        Bytes ``fit`` may use; None: what the machine (or cgroup) has available.  A fit
        estimated to need more raises :class:`lpalfd.exceptions.ResourceLimitError`.

    Attributes
    ----------
    n_components_ : int
        Number of mixture components K after EM (and dropping degenerate ones).
    weights_ : ndarray of shape (K,)
        Mixing coefficients pi_k.
    means_ : ndarray of shape (K, d_g)
        Component means on the GMM columns.
    covariances_ : ndarray of shape (K, d_g, d_g)
        Component covariances on the GMM columns.
    precisions_cholesky_ : ndarray of shape (K, d_g, d_g)
        Cholesky factors of the precisions (as in scikit-learn).
    gmm_columns_ : ndarray of int, shape (d_g,)
        Source columns the GMM uses.
    A_ : ndarray of shape (K, d_t, d_s)
    B_source_ : ndarray of shape (K, d_s, d_s)
    B_target_ : ndarray of shape (K, d_t, d_t)
    omega_source_ : ndarray of shape (K, d_s)
    omega_target_ : ndarray of shape (K, d_t)
        The local Procrustes parameters Theta_k (Algorithm 2).
    coefs_ : ndarray of shape (K, d_t, d_s)
        Composed local maps ``pinv(B_target_k) @ A_k @ B_source_k``.
    intercepts_ : ndarray of shape (K, d_t)
        So that local map k is ``x @ coefs_[k].T + intercepts_[k]``.
    labels_ : ndarray of int, shape (N,)
        Cluster of every training sample (highest responsibility).
    cluster_sizes_ : ndarray of int, shape (K,)
        Number of training samples per cluster.
    mapping_errors_ : ndarray of shape (K,)
        c_k of every final cluster, computed as set by ``mapping_error``.
    init_n_components_ : int
        K found by the best initEM run (before EM and dropping).
    init_log_likelihood_ : float
        Mean log-likelihood of that initialisation.
    algorithm_ : {"sparse", "dense"}
        The computation ``fit`` used (see ``algorithm``).
    converged_ : bool
        Whether EM converged.
    n_iter_ : int
        EM iterations run.
    n_features_in_ : int
        d_s.
    n_targets_ : int
        d_t.
    """

    _KIND = "lpalfd.LocalProcrustesAnalysis"
    _FLOAT_ARRAYS = ("weights_", "means_", "covariances_", "precisions_cholesky_", "A_",
                     "B_source_", "B_target_", "omega_source_", "omega_target_", "coefs_",
                     "intercepts_", "mapping_errors_")  # fmt: skip
    _INT_ARRAYS = ("gmm_columns_", "labels_", "cluster_sizes_")

    def __init__(
        self,
        c_min: float = 0.005,
        n_min: int = 15,
        n_init: int = 3,
        max_components: int | None = None,
        mapping_error: str = "rms",
        n_joints: int | None = None,
        gmm_columns: Sequence[int] | None = None,
        reg: float = 1e-12,
        reg_covar: float = 1e-6,
        max_iter: int = 100,
        tol: float = 1e-3,
        random_state: Any = None,
        em: str = "numpy",
        algorithm: str = "auto",
        resp_tol: float = 1e-6,
        verbose: bool = False,
        memory_limit: int | None = None,
    ) -> None:
        self.c_min = c_min
        self.n_min = n_min
        self.n_init = n_init
        self.max_components = max_components
        self.mapping_error = mapping_error
        self.n_joints = n_joints
        self.gmm_columns = gmm_columns
        self.reg = reg
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state
        self.em = em
        self.algorithm = algorithm
        self.resp_tol = resp_tol
        self.verbose = verbose
        self.memory_limit = memory_limit

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        # Domains are (N, d_t) vector sets: a 1-D target is rejected on purpose.
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        tags.non_deterministic = self.random_state is None
        return tags

    # ------------------------------------------------------------------ validation
    def _check_params(self) -> None:
        check_param(self.c_min, "c_min", allow_zero=True)
        check_param(self.n_min, "n_min", integer=True)
        check_param(self.n_init, "n_init", integer=True)
        check_param(self.max_components, "max_components", integer=True, allow_none=True)
        check_choice(self.mapping_error, "mapping_error", _MAPPING_ERRORS)
        check_param(self.reg, "reg", allow_zero=True)
        check_param(self.reg_covar, "reg_covar", allow_zero=True)
        check_param(self.max_iter, "max_iter", integer=True)
        check_param(self.tol, "tol", allow_zero=True)
        check_choice(self.em, "em", _EM_METHODS)
        check_choice(self.algorithm, "algorithm", _ALGORITHMS)
        check_param(self.resp_tol, "resp_tol")
        if not self.resp_tol < 1.0:
            raise ConfigError(f"resp_tol must be in (0, 1), got {self.resp_tol!r}")
        if not isinstance(self.verbose, (bool, np.bool_)):
            raise ConfigError(f"verbose must be True or False, got {self.verbose!r}")
        check_param(self.memory_limit, "memory_limit", integer=True, allow_none=True)

    def _resolve_columns(self, d_s: int) -> NDArray[np.intp]:
        if self.gmm_columns is not None:
            try:
                cols = np.asarray(self.gmm_columns)
                ok = cols.ndim == 1 and cols.size > 0 and np.issubdtype(cols.dtype, np.integer)
            except (TypeError, ValueError):
                ok = False
            if (
                not ok
                or np.any(cols < 0)
                or np.any(cols >= d_s)
                or np.unique(cols).size != cols.size
            ):
                raise ConfigError(
                    f"gmm_columns must be distinct column indices in [0, {d_s}), "
                    f"got {self.gmm_columns!r}"
                )
            return cols.astype(np.intp)
        if self.n_joints is None:
            # [joints, task] vectors: the task columns are one position sample.
            n_j = POSITION.n_joints(d_s) if d_s > POSITION.dim else d_s
        else:
            check_param(self.n_joints, "n_joints", integer=True)
            if self.n_joints > d_s:
                raise ConfigError(
                    f"n_joints must be <= {d_s} (source columns), got {self.n_joints}"
                )
            n_j = int(self.n_joints)
        return np.arange(n_j, dtype=np.intp)

    # ------------------------------------------------------------------ initEM
    def _gmm_from_labels(
        self, g: NDArray[np.float64], labels: NDArray[np.intp], k: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """pi_k, mu_k, Sigma_k of hard clusters (last step of Algorithm 1)."""
        d = g.shape[1]
        weights = np.empty(k)
        means = np.empty((k, d))
        covs = np.empty((k, d, d))
        for j, idx in enumerate(_groups(labels, k)):
            gj = g[idx]
            weights[j] = gj.shape[0] / g.shape[0]
            means[j] = gj.mean(axis=0)
            diff = gj - means[j]
            covs[j] = diff.T @ diff / gj.shape[0] + self.reg_covar * np.eye(d)
            if self.reg_covar == 0.0:  # keep Cholesky possible on degenerate clusters
                covs[j] += 1e-12 * max(np.trace(covs[j]) / d, 1.0) * np.eye(d)
        return weights, means, covs

    def _init_em(
        self,
        xs: NDArray[np.float64],
        xt: NDArray[np.float64],
        g: NDArray[np.float64],
        rng: np.random.Generator,
        k_cap: int,
        bar: Any = None,
    ) -> NDArray[np.intp]:
        """One run of Algorithm 1; returns the hard cluster labels.

        Clusters are kept as index arrays (sorted, as ``flatnonzero(labels == j)``) and
        the mapping error of a cluster is computed once per membership change, so a run
        costs O(N log K) instead of O(N K) per round; splits and random draws are the
        same as the label-scanning formulation (same result).
        """
        n = xs.shape[0]
        # compiled 2-means and cluster errors from _KERNEL_MIN_N samples on (the same
        # clusters, tested); below, numpy, which needs no compilation (~10 s, once)
        compiled = n >= _KERNEL_MIN_N
        if compiled:
            from lpalfd.alignment import _kernels

            kern = _kernels._jit()
            xs = np.ascontiguousarray(xs, dtype=np.float64)
            xt = np.ascontiguousarray(xt, dtype=np.float64)
        members: list[NDArray[np.intp]] = [np.arange(n, dtype=np.intp)]
        err: list[float | None] = [None]  # cached c_k (None: to compute)
        final = [False]  # cluster can no longer be split (error small or halves too small)
        k = 1
        while k < k_cap:
            # c_k of every open cluster; split the worst first so that a max_components
            # cap spends its budget where the map is least linear.
            cand: list[tuple[float, int]] = []
            for j in range(k):
                if final[j]:
                    continue
                idx = members[j]
                if idx.size < 2 * self.n_min:
                    final[j] = True
                    continue
                c = err[j]
                if c is None and compiled:
                    # c_k of Algorithm 2's map on the cluster, compiled (one (d_s x d_s)
                    # eigendecomposition; see _numba_kernels.cluster_sq_residual)
                    sq = kern.cluster_sq_residual(xs, xt, idx, float(self.reg))
                    c = float(np.sqrt(sq / idx.size))
                    if self.mapping_error != "rms":
                        c = float(np.sqrt(sq) / idx.size)
                    err[j] = c
                elif c is None:
                    m = fit_linear_map(xs[idx], xt[idx], float(self.reg))
                    c = err[j] = _mapping_error(m, xs[idx], xt[idx], self.mapping_error)
                if c > self.c_min:
                    cand.append((c, j))
                else:
                    final[j] = True
            if not cand:
                break
            split_any = False
            for _, j in sorted(cand, reverse=True):
                if k >= k_cap:
                    break
                idx = members[j]
                # 2-means (k-means++ seeding + Lloyd, as sklearn's KMeans(2, n_init=1));
                # duplicate points can leave one half empty: rejected below.
                half = _gmm.two_means(g[idx], rng, compiled=compiled)
                n1 = int(np.count_nonzero(half))
                if n1 >= self.n_min and idx.size - n1 >= self.n_min:
                    members[j] = idx[half == 0]
                    members.append(idx[half == 1])
                    err[j] = None
                    err.append(None)
                    final.append(False)
                    k += 1
                    split_any = True
                    if bar is not None:
                        bar.update(1)
                else:
                    final[j] = True
            if not split_any:
                break
        labels = np.empty(n, dtype=np.intp)
        for j, idx in enumerate(members):
            labels[idx] = j
        return labels

    # ------------------------------------------------------------------ fit
    def fit(self, X: ArrayLike, y: ArrayLike) -> LocalProcrustesAnalysis:
        """Learn the LPA model from paired samples (Algorithm 4).

        Parameters
        ----------
        X : array_like of shape (N, d_s)
            Source domain vectors, joints first (e.g. 4 joints + 3-D end-effector).
        y : array_like of shape (N, d_t)
            Corresponding target domain vectors (2-D: a 1-D ``y`` is rejected).

        Returns
        -------
        self

        Notes
        -----
        With fewer than ``2 * n_min`` samples initEM cannot split (each half needs
        ``n_min`` points), so the model has a single component: plain Procrustes
        Analysis on all samples.

        Raises
        ------
        lpalfd.exceptions.ConfigError
            On bad hyper-parameters (the message names the parameter and valid values).
        lpalfd.exceptions.DataError
            On non-finite, mismatched or non-2-D inputs.
        """
        self._check_params()
        # a local alignment of one sample is none (its clusters need n_min >= 2 points)
        xs, xt = validate_fit(self, X, y, min_samples=2)
        # Every linear-algebra call in fit works on tiny (d x d) matrices or small
        # clusters, where BLAS/OpenMP threads only add overhead, and on a loaded machine
        # oversubscription slowed fit down by ~8x in our measurements: run it serially.
        with threadpool_limits(limits=1):
            return self._fit(xs, xt)

    def _fit(self, xs: NDArray[np.float64], xt: NDArray[np.float64]) -> LocalProcrustesAnalysis:
        n, d_s = xs.shape
        d_t = xt.shape[1]
        cols = self._resolve_columns(d_s)
        g = np.ascontiguousarray(xs[:, cols])
        rng = check_random_state(self.random_state)
        k_cap = n // self.n_min
        if self.max_components is not None:
            k_cap = min(k_cap, int(self.max_components))
        k_cap = max(k_cap, 1)
        _check_memory(self, n, d_s, d_t, cols.size, None)
        resp_tol = float(self.resp_tol)
        bar = functools.partial(tqdm, disable=not self.verbose, file=sys.stderr, leave=False)
        init_index = None

        # initEM, n_init times; keep the highest log-likelihood (Section 4.3.1).
        best: tuple[float, Any, Any, Any, Any] = (-np.inf, None, None, None, None)
        for run in range(self.n_init):
            with bar(total=k_cap, desc=f"initEM {run + 1}/{self.n_init}", unit="comp") as pb:
                pb.update(1)
                labels = self._init_em(xs, xt, g, rng, k_cap, pb)
            k = int(labels.max()) + 1
            w, mu, cov = self._gmm_from_labels(g, labels, k)
            pc = _precision_cholesky(cov)
            if self._use_sparse(n, k):
                if init_index is None:
                    init_index = _sparse.TrainIndex.build(g, _EM_LEAF)
                comp = _sparse.Components.from_gmm(np.log(w), mu, pc)
                ll = _sparse.assign(init_index, comp, g, labels, resp_tol)[2]
            else:
                log_p = _log_gaussians(g, mu, pc) + np.log(w)
                ll = float(np.mean(logsumexp(log_p, axis=1)))
            if ll > best[0]:
                best = (ll, w, mu, cov, labels)
        ll0, w0, mu0, cov0, labels0 = best
        self.init_n_components_ = int(w0.size)
        self.init_log_likelihood_ = ll0
        sparse = self._use_sparse(n, w0.size)
        self.algorithm_ = "sparse" if sparse else "dense"
        em_dense = self.em == "sklearn" or not sparse
        _check_memory(self, n, d_s, d_t, cols.size, w0.size if em_dense else None, w0.size)

        # EM on the GMM columns (Algorithm 4, fitGMM).
        gmm_seed = int(rng.integers(2**31 - 1))
        em_labels = labels0
        if self.em == "sklearn":
            gmm = GaussianMixture(
                n_components=w0.size,
                covariance_type="full",
                reg_covar=self.reg_covar,
                max_iter=self.max_iter,
                tol=self.tol,
                weights_init=w0,
                means_init=mu0,
                precisions_init=np.linalg.inv(cov0),
                random_state=gmm_seed,
            )
            gmm.fit(g)
            weights = np.asarray(gmm.weights_, dtype=np.float64)
            means = np.asarray(gmm.means_, dtype=np.float64)
            covs = np.asarray(gmm.covariances_, dtype=np.float64)
            prec_chol = np.asarray(gmm.precisions_cholesky_, dtype=np.float64)
            self.converged_ = bool(gmm.converged_)
            self.n_iter_ = int(gmm.n_iter_)
        else:
            kw = {
                "reg_covar": float(self.reg_covar),
                "max_iter": int(self.max_iter),
                "tol": float(self.tol),
            }
            with bar(total=int(self.max_iter), desc=f"EM (K={w0.size})", unit="it") as pb:
                if sparse:
                    res, em_labels = _gmm.fit_em_sparse(
                        g, w0, mu0, _precision_cholesky(cov0), labels0,
                        resp_tol=resp_tol, leaf_size=_EM_LEAF, progress=pb, **kw,
                    )  # fmt: skip
                else:
                    res = _gmm.fit_em(g, w0, mu0, _precision_cholesky(cov0), progress=pb, **kw)
            weights, means, covs = res.weights, res.means, res.covariances
            prec_chol = res.precisions_cholesky
            self.converged_ = res.converged
            self.n_iter_ = res.n_iter

        # Hard assignment; drop components whose cluster is too small for a local map.
        min_size = max(2, min(self.n_min, d_s + 1))
        if sparse:
            labels, keep = self._assign_sparse(g, weights, means, prec_chol, em_labels, min_size)
            weights = weights[keep] / weights[keep].sum()
            means, covs, prec_chol = means[keep], covs[keep], prec_chol[keep]
            sizes = np.bincount(labels, minlength=weights.size)
        else:
            # Labels use the same log-densities as predict_labels (so they agree on x).
            # Dropping a component and renormalising the weights shifts the other
            # log-densities of every row by one constant: only the rows it labelled, and
            # those whose best two were within _RELABEL_GAP (each evaluation is exact to
            # _FAST_LOGP_TOL), can change label, so only they are evaluated again, by
            # the new model as a pass over all rows would (the Panda pose fit at 20,000
            # drops ~70 components one at a time: ~70 passes over every row before).
            labels = np.empty(n, dtype=np.intp)
            gap = np.empty(n)
            redo = np.arange(n)
            while True:
                log_w = np.log(weights)
                qf = _gmm.quadratic_form(log_w, means, prec_chol, weights @ means)
                for sl in self._row_chunks(redo.size, weights.size):
                    rows = redo[sl]
                    lp = self._log_prob_chunk(g[rows], qf, log_w, means, prec_chol)
                    labels[rows] = np.argmax(lp, axis=1)
                    gap[rows] = _top_gap(lp)
                sizes = np.bincount(labels, minlength=weights.size)
                if weights.size == 1 or sizes.min() >= min_size:
                    break
                j = int(np.argmin(sizes))
                keep = np.ones(weights.size, dtype=bool)
                keep[j] = False  # one at a time: others may gain points
                weights = weights[keep] / weights[keep].sum()
                means, covs, prec_chol = means[keep], covs[keep], prec_chol[keep]
                # (a row's gap to its next best only grows when a component goes)
                redo = np.flatnonzero((labels == j) | ~(gap > _RELABEL_GAP))
                labels -= labels > j

        maps = []
        errors = []
        for idx in _groups(labels, weights.size):
            m = fit_linear_map(xs[idx], xt[idx], float(self.reg))
            maps.append(m)
            errors.append(_mapping_error(m, xs[idx], xt[idx], self.mapping_error))

        self.n_components_ = int(weights.size)
        self.weights_ = weights
        self.means_ = means
        self.covariances_ = covs
        self.precisions_cholesky_ = prec_chol
        self.gmm_columns_ = cols
        self.A_ = np.stack([m.A for m in maps])
        self.B_source_ = np.stack([m.B_source for m in maps])
        self.B_target_ = np.stack([m.B_target for m in maps])
        self.omega_source_ = np.stack([m.omega_source for m in maps])
        self.omega_target_ = np.stack([m.omega_target for m in maps])
        self.coefs_ = np.stack([m.coef for m in maps])
        self.intercepts_ = np.stack([m.intercept for m in maps])
        self.labels_ = labels.astype(np.intp)
        self.cluster_sizes_ = sizes.astype(np.intp)
        self.mapping_errors_ = np.asarray(errors, dtype=np.float64)
        self.n_targets_ = d_t
        self._index = None
        if sparse or (self.algorithm == "auto" and weights.size >= _INDEX_MIN_K):
            # predict through the certified index whatever EM ran: per query the cost
            # of the halo, not of K (the dense GEMM is faster only for small K)
            self._index = self._build_predict_index(g, labels, compiled=sparse)
        self._set_stacked()
        return self

    def _use_sparse(self, n: int, k: int) -> bool:
        if self.algorithm == "auto":
            return n * k > _AUTO_NK
        return self.algorithm == "sparse"

    def _assign_sparse(
        self,
        g: NDArray[np.float64],
        weights: NDArray[np.float64],
        means: NDArray[np.float64],
        prec_chol: NDArray[np.float64],
        seed_labels: NDArray[np.intp],
        min_size: int,
    ) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """Exact hard labels, dropping too-small clusters one at a time (as the dense path).

        Dropping component j and renormalising the weights shifts every log-density by
        the same constant, so only the points labelled j need a new label: the best of
        their leaf's halo (certified when it beats the leaf's bound on the left-out
        components, else computed over every remaining component).
        """
        k = weights.size
        comp = _sparse.Components.from_gmm(np.log(weights), means, prec_chol)
        index = _sparse.TrainIndex.build(g, _EM_LEAF)
        labels, _, _, halos = _sparse.assign(index, comp, g, seed_labels, float(self.resp_tol))
        alive = np.ones(k, dtype=bool)
        while True:
            sizes = np.bincount(labels, minlength=k)
            live = np.flatnonzero(alive)
            if live.size == 1 or sizes[live].min() >= min_size:
                break
            j = int(live[np.argmin(sizes[live])])
            alive[j] = False
            rows = np.flatnonzero(labels == j)
            if rows.size == 0:
                continue
            leaf_of_row = index.leaf_of_row[rows]
            for sub, ks, lp, _ok in _sparse.iter_leaf_blocks(
                index.part, halos, comp, g[rows], leaf_of_row
            ):
                leaf = int(halos.leaf_of_node[leaf_of_row[sub[0]]])
                live_k = alive[ks]
                ks, lp = ks[live_k], lp[:, live_k]
                if ks.size:
                    best = lp.max(axis=1)
                    new = ks[np.argmax(lp, axis=1)]
                    bad = ~(best > halos.upper[leaf])
                else:
                    new = np.zeros(sub.size, dtype=np.intp)
                    bad = np.ones(sub.size, dtype=bool)
                if np.any(bad):
                    alive_k = np.flatnonzero(alive)
                    full = comp.log_prob(g[rows[sub[bad]]], alive_k)
                    new[bad] = alive_k[np.argmax(full, axis=1)]
                labels[rows[sub]] = new
        remap = np.cumsum(alive) - 1
        return remap[labels].astype(np.intp), alive

    def _build_predict_index(
        self, g: NDArray[np.float64], labels: NDArray[np.intp], compiled: bool = True
    ) -> tuple[_sparse.Partition, _sparse.Halos]:
        """k-d leaves and halos of predict (see :mod:`._sparse`), from the final model.

        ``compiled=False``: the numpy halo build (same halos; no compilation, for the
        small problems of a dense EM).
        """
        comp = _sparse.Components.from_gmm(
            np.log(self.weights_), self.means_, self.precisions_cholesky_
        )
        part = _sparse.build_partition(g, _predict_leaf(g.shape[0], self.weights_.size))
        lower = _sparse.own_log_prob(comp, g, labels)  # the exact best of every point
        halos = _sparse.build_halos(
            part, comp, lower, float(self.resp_tol), _PREDICT_SLACK, compiled=compiled
        )
        return part, halos

    def _set_stacked(self) -> None:
        """Precompute the quadratic-form coefficients and stacked local maps of predict."""
        k, d_t, d_s = self.coefs_.shape
        self._log_weights = np.log(self.weights_)
        # Centre of the quadratic expansion: derived from the stored arrays only, so a
        # loaded model predicts bitwise like the one that was saved.
        self._qf = _gmm.quadratic_form(
            self._log_weights, self.means_, self.precisions_cholesky_, self.weights_ @ self.means_
        )
        # W[k, (e, i)] = [coefs_k | intercepts_k][e, i]: sum_k gamma_k (coefs_k x + b_k)
        # becomes gamma @ W (one (rows, K) @ (K, d_t*(d_s+1)) GEMM) contracted with [x, 1].
        w = np.concatenate([self.coefs_, self.intercepts_[:, :, None]], axis=2)
        self._w_flat = np.ascontiguousarray(w.reshape(k, d_t * (d_s + 1)))
        self._comp = _sparse.Components.from_gmm(
            self._log_weights, self.means_, self.precisions_cholesky_
        )
        # the compiled predict's layout of the index: built on the first large predict
        self._layout: Any = None  # a _kernels.PredictLayout (numba is imported lazily)

    # ------------------------------------------------------------------ transfer
    @staticmethod
    def _row_chunks(n: int, k: int) -> list[slice]:
        step = min(_MAX_CHUNK, max(_MIN_CHUNK, _CHUNK_ELEMS // max(k, 1)))
        return [slice(i, min(i + step, n)) for i in range(0, n, step)]

    @staticmethod
    def _log_prob_chunk(
        g: NDArray[np.float64],
        qf: _gmm.QuadraticForm,
        log_w: NDArray[np.float64],
        means: NDArray[np.float64],
        prec_chol: NDArray[np.float64],
        exact: bool = False,
    ) -> NDArray[np.float64]:
        """Un-normalised log responsibilities of one chunk (softmax over axis 1 = Eq. 11).

        Fast path: one GEMM of the quadratic features (see :mod:`._gmm`); rows whose
        rounding-error bound exceeds ``_FAST_LOGP_TOL`` (queries far from the data, or
        overflow) are recomputed by the exact direct form, which also handles the
        astronomically far queries.  ``exact=True``: direct form for every row.
        """
        if exact:
            return _log_responsibilities(g, log_w, means, prec_chol)
        phi = _gmm.quadratic_features(g, qf.centre)
        lp = phi @ qf.coef
        # the bound majorises |lp| too, so entries it accepts are finite; the others are
        # the direct form's, and a row that overflows even there is normalised by Eq. 11
        far = _gmm.repair_log_prob(lp, phi, qf, g, means, prec_chol, log_w, _FAST_LOGP_TOL)
        if far.size:
            lp[far] = _log_responsibilities(g[far], log_w, means, prec_chol)
        return lp

    def _lp(self, g: NDArray[np.float64], exact: bool) -> NDArray[np.float64]:
        return self._log_prob_chunk(
            g, self._qf, self._log_weights, self.means_, self.precisions_cholesky_, exact
        )

    def _run_chunks(self, n: int, work: Any) -> None:
        """Call ``work(slice)`` for every row chunk, on up to n_cpu threads.

        Chunk boundaries depend only on ``n`` and K, every chunk is computed the same
        way on whichever thread, so results do not depend on the thread count.  Uses
        at most as many threads as BLAS is allowed (``threadpoolctl`` limits are
        honoured) and runs BLAS single-threaded inside the workers.
        """
        chunks = self._row_chunks(n, self.n_components_)
        n_workers = _n_workers(len(chunks))
        if n_workers <= 1:
            for sl in chunks:
                work(sl)
            return
        with _controller().limit(limits=1), ThreadPoolExecutor(n_workers) as pool:
            for _ in pool.map(work, chunks):
                pass

    def _check_query(self, source: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self, "coefs_")
        if not hasattr(self, "_w_flat"):
            self._set_stacked()
        return validate_predict(self, source)

    def responsibilities(self, source: ArrayLike, *, exact: bool = False) -> NDArray[np.float64]:
        """Component responsibilities gamma_k of Eq. (11), computed in log space.

        Parameters
        ----------
        source : array_like of shape (M, d_s)
        exact : bool, default=False
            False: log-densities by the quadratic-form GEMM, whose absolute error is
            bounded by ``_FAST_LOGP_TOL`` (1e-8) per entry (rows with a larger bound
            are computed exactly), i.e. responsibilities to a relative 2e-8 at worst
            (~1e-13 measured on the human -> Meka data); with ``algorithm="sparse"``
            only the certified halo components of each row (the others, below
            ``resp_tol`` of the row's weight, are 0), so entries differ from the dense
            ones by at most ``2 * resp_tol`` more.  True: the direct form
            ``||(x - mu_k) L_k||^2`` (as scikit-learn) over all K components for every
            row, several times slower and O(K) per row.

        Returns
        -------
        ndarray of shape (M, K)
            Finite, non-negative, rows sum to 1 — also for queries far from every
            component (the nearest one in Mahalanobis distance then gets weight ~1).
        """
        xs = self._check_query(source)
        g = np.ascontiguousarray(xs[:, self.gmm_columns_])
        out = np.empty((xs.shape[0], self.n_components_))
        index = getattr(self, "_index", None)
        if index is not None and not exact:
            out[:] = 0.0

            def leaf_work(rows, ks, lp) -> None:
                _gmm.shifted_exp(lp)
                lp /= np.sum(lp, axis=1, keepdims=True)
                out[rows[:, None], ks[None, :]] = lp

            rest = self._sparse_blocks(g, leaf_work)
            if rest.size == 0:
                return out
            g, sub = g[rest], rest
        else:
            sub = None

        def work(sl: slice) -> None:
            lp = self._lp(g[sl], exact)
            _gmm.shifted_exp(lp)
            lp /= np.sum(lp, axis=1, keepdims=True)
            if sub is None:
                out[sl] = lp
            else:
                out[sub[sl]] = lp

        self._run_chunks(g.shape[0], work)
        return out

    def _sparse_blocks(self, g: NDArray[np.float64], leaf_work: Any) -> NDArray[np.intp]:
        """Run ``leaf_work(rows, comps, lp)`` on the certified rows of every k-d leaf.

        Returns the rows that are not certified (outside the index or below its bound):
        the caller computes them over all K components.
        """
        part, halos = self._index
        comp = self._comp
        leaf_of_row = part.route(g)
        rest = [np.flatnonzero(leaf_of_row < 0)]
        blocks = list(_sparse.iter_leaf_blocks_lazy(part, halos, leaf_of_row))

        def run(block: tuple[NDArray[np.intp], int]) -> NDArray[np.intp]:
            rows, leaf = block
            ks = halos.comps(leaf)
            node = halos.leaf_ids[leaf]
            lp = comp.log_prob_local(g[rows], ks, 0.5 * (part.lo[node] + part.hi[node]))
            ok = _sparse.certified(halos, leaf, lp)
            if not np.all(ok):
                rows, lp, bad = rows[ok], lp[ok], rows[~ok]
            else:
                bad = rows[:0]
            if rows.size:
                leaf_work(rows, ks, lp)
            return bad

        n_workers = _n_workers(len(blocks) // 4)
        if n_workers <= 1:
            rest.extend(run(b) for b in blocks)
        else:
            with _controller().limit(limits=1), ThreadPoolExecutor(n_workers) as pool:
                rest.extend(pool.map(run, blocks))
        return np.sort(np.concatenate(rest)).astype(np.intp)

    def predict(self, source: ArrayLike, *, exact: bool = False) -> NDArray[np.float64]:
        """Transfer source points to the target domain (Eq. 12).

        Parameters
        ----------
        source : array_like of shape (M, d_s)
        exact : bool, default=False
            How the responsibilities are computed, see :meth:`responsibilities`
            (models with a certified index: False is the compiled halo kernel for
            large batches, M x K >= 2e7, or >= 2e6 when the dense computation's
            rounding bound fails on many rows, within
            ``4 * resp_tol * max_k ||f_k(x) - y(x)||`` of the exact prediction, and the
            exact dense computation for smaller batches; True uses all K components,
            exactly).

        Returns
        -------
        ndarray of shape (M, d_t)
            ``sum_k gamma_k(x) (coefs_[k] @ x + intercepts_[k])``.
        """
        xs = self._check_query(source)
        out = np.empty((xs.shape[0], self.coefs_.shape[1]))
        g_all = np.ascontiguousarray(xs[:, self.gmm_columns_])
        index = getattr(self, "_index", None)
        # the compiled halo kernel when the dense work would be large (see
        # _KERNEL_MIN_WORK); smaller batches are computed exactly over all K (cheap, and
        # no compilation for a demonstration's few hundred rows)
        big = index is not None and not exact and self._dense_work(g_all) >= _KERNEL_MIN_WORK
        if big:
            from lpalfd.alignment import _kernels

            part, halos = index
            if self._layout is None:  # once per model: components renumbered in k-d order
                self._layout = _kernels.predict_layout(part, halos, self._comp, self._w_flat)
            out, ok = _kernels.predict(part, halos, self._layout, g_all, xs, self.coefs_.shape[1])
            rest = np.flatnonzero(~ok)
            if rest.size:
                out[rest] = self._predict_dense(xs[rest], g_all[rest], exact)
            return out
        out[:] = self._predict_dense(xs, g_all, exact)
        return out

    def _dense_work(self, g: NDArray[np.float64]) -> float:
        """Dense predict's cost in quadratic-form entries: ``M K (1 + c f)``, ``f`` the
        fraction of rows whose rounding bound fails (recomputed by the direct form, ``c``
        = ``_DIRECT_COST``; an over-estimate since only their failing components are);
        O(M) plus one GEMM on the rows whose majorant fails, computed only between the two
        thresholds."""
        work = float(g.shape[0] * self.n_components_)
        if work < _DENSE_BELOW_MK or work >= _KERNEL_MIN_WORK:
            return work
        phi = _gmm.quadratic_features(g, self._qf.centre)
        bad = _gmm.quadratic_bound_fails(phi, self._qf, _FAST_LOGP_TOL)
        return work * (1.0 + _DIRECT_COST * float(np.mean(bad)))

    def _predict_dense(
        self, xs: NDArray[np.float64], g_all: NDArray[np.float64], exact: bool
    ) -> NDArray[np.float64]:
        m = xs.shape[0]
        _, d_t, d_s = self.coefs_.shape
        out = np.empty((m, d_t))

        def work(sl: slice) -> None:
            x = xs[sl]
            e = self._lp(g_all[sl], exact)
            _gmm.shifted_exp(e)  # gamma up to the row normaliser s
            s = np.sum(e, axis=1)
            gw = (e @ self._w_flat).reshape(x.shape[0], d_t, d_s + 1)
            y = np.einsum("nei,ni->ne", gw[:, :, :d_s], x)
            y += gw[:, :, d_s]
            y /= s[:, None]
            out[sl] = y

        self._run_chunks(m, work)
        return out

    def predict_labels(self, source: ArrayLike) -> NDArray[np.intp]:
        """Index of the most responsible component for every query, shape ``(M,)``.

        Computed in row blocks of about ``1.7e7 / K`` rows (~128 MB of responsibilities
        each), never as the whole ``(M, K)`` matrix (10^6 queries at K = 14,000 would be
        112 GB); the labels are those of :meth:`responsibilities`.
        """
        xs = self._check_query(source)
        step = max(1, _LABEL_BLOCK_ELEMS // self.n_components_)
        order = np.arange(xs.shape[0])
        index = getattr(self, "_index", None)
        if index is not None and xs.shape[0] > step:
            # blocks of nearby rows (by k-d leaf): each block then visits few leaves, as
            # one call on all rows would (50,000 queries at K = 7,733: 5.7 s; in input
            # order 20 s; one call 13.6 s and 3.2 GB)
            leaf = index[0].route(np.ascontiguousarray(xs[:, self.gmm_columns_]))
            order = np.argsort(leaf, kind="stable")
        out = np.empty(xs.shape[0], dtype=np.intp)
        for a in range(0, xs.shape[0], step):
            rows = order[a : a + step]
            out[rows] = np.argmax(self.responsibilities(xs[rows]), axis=1)
        return out

    # ------------------------------------------------------------------ persistence
    def _json_params(self) -> dict[str, Any]:
        params = self.get_params()
        rs = params["random_state"]
        # A Generator/RandomState cannot be written as JSON; the fitted model does not
        # need it, so it is stored as None.
        params["random_state"] = int(rs) if isinstance(rs, (int, np.integer)) else None
        if params["gmm_columns"] is not None:
            params["gmm_columns"] = [int(c) for c in params["gmm_columns"]]
        for key in ("n_min", "n_init", "max_iter", "max_components", "n_joints", "memory_limit"):
            if params[key] is not None:
                params[key] = int(params[key])
        return params

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save hyper-parameters and all fitted arrays to ``.npz`` (default) or ``.json``.

        Never uses pickle; :meth:`load` restores a model whose predictions are bitwise
        equal to this one's.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        check_is_fitted(self, "coefs_")
        arrays: dict[str, NDArray[Any]] = {k: getattr(self, k) for k in self._FLOAT_ARRAYS}
        arrays.update({k: np.asarray(getattr(self, k), dtype=np.int64) for k in self._INT_ARRAYS})
        arrays["scalars_"] = np.array(
            [self.init_log_likelihood_, self.init_n_components_, self.n_iter_, self.converged_,
             self.n_targets_], dtype=np.float64
        )  # fmt: skip
        if getattr(self, "_index", None) is not None:
            arrays.update(_index_to_arrays(*self._index))
            arrays["fit_sparse_"] = np.array([self.algorithm_ == "sparse"], dtype=np.int64)
        return _persist.save_model(path, self._KIND, self._json_params(), arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> LocalProcrustesAnalysis:
        """Load a model written by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            If the file is missing.
        lpalfd.exceptions.FileFormatError
            One line naming the file and the entry if it is foreign, corrupt or
            inconsistent: unknown or invalid parameters, shapes that do not fit together,
            mixing weights that are not positive or do not sum to one, Cholesky factors of
            the precisions that are not upper triangular with a positive diagonal, labels
            outside the clusters, negative sizes or errors, rotations ``B`` that are not
            orthonormal, local maps ``coefs_`` / ``intercepts_`` that do not follow from
            ``A_``, ``B_*`` and ``omega_*`` (an edited file).
        """
        params, arrays = _persist.load_model(path, cls._KIND)
        names = [*cls._FLOAT_ARRAYS, *cls._INT_ARRAYS, "scalars_"]
        _persist.require(arrays, names, cls._KIND, path)
        where = f"cannot load {cls._KIND} from {str(path)!r}"
        known = set(cls._get_param_names())
        unknown = sorted(set(params) - known)
        if unknown:
            raise FileFormatError(
                f"{where}: unknown parameter(s) {unknown} (known: {sorted(known)})"
            )
        obj = cls(**params)
        try:
            obj._check_params()
        except LpalfdError as exc:
            raise FileFormatError(f"{where}: parameter {exc}") from None
        for key in names:
            if arrays[key].dtype.kind not in "fiu":
                raise FileFormatError(
                    f"{where}: array {key!r} has dtype {arrays[key].dtype}, not numbers"
                )
        for key in cls._INT_ARRAYS:
            a = arrays[key]
            if a.dtype.kind == "f" and not np.array_equal(a, np.round(a)):
                raise FileFormatError(f"{where}: array {key!r} must hold integers")
        try:
            for key in cls._FLOAT_ARRAYS:
                setattr(obj, key, np.asarray(arrays[key], dtype=np.float64))
            for key in cls._INT_ARRAYS:
                setattr(obj, key, np.asarray(arrays[key], dtype=np.intp))
            ll, k0, n_iter, conv, d_t = (float(v) for v in arrays["scalars_"])
            k, d_t2, d_s = obj.coefs_.shape
            d_g = obj.gmm_columns_.size
            shapes_ok = (
                int(d_t) == d_t2
                and obj.weights_.shape == (k,)
                and obj.means_.shape == (k, d_g)
                and obj.covariances_.shape == (k, d_g, d_g)
                and obj.precisions_cholesky_.shape == (k, d_g, d_g)
                and obj.intercepts_.shape == (k, d_t2)
                and obj.cluster_sizes_.shape == (k,)
                and bool(np.all((obj.gmm_columns_ >= 0) & (obj.gmm_columns_ < d_s)))
            )
        except (ValueError, TypeError, IndexError) as exc:
            raise FileFormatError(f"{where}: {' '.join(str(exc).split())}") from None
        if not shapes_ok:
            raise FileFormatError(f"{where}: inconsistent shapes")
        _check_loaded(obj, (ll, k0, n_iter, conv, d_t), where)
        obj.init_log_likelihood_ = ll
        obj.init_n_components_ = int(k0)
        obj.n_iter_ = int(n_iter)
        obj.converged_ = bool(conv)
        obj.n_components_ = int(k)
        obj.n_features_in_ = int(d_s)
        obj.n_targets_ = int(d_t2)
        obj._index = _index_from_arrays(arrays, int(k), d_g, f"{cls._KIND} from {str(path)!r}")
        sparse_fit = obj._index is not None  # files before "fit_sparse_": index <=> sparse
        if "fit_sparse_" in arrays:
            sparse_fit = bool(np.asarray(arrays["fit_sparse_"]).reshape(-1)[:1].any())
        obj.algorithm_ = "sparse" if sparse_fit else "dense"
        obj._set_stacked()
        return obj


def _check_loaded(obj: LocalProcrustesAnalysis, scalars: tuple[float, ...], where: str) -> None:
    """Semantic checks of a loaded LPA (finiteness is checked by ``_persist``, the shapes
    of the GMM arrays by ``load``): what predict relies on without checking it."""
    ll, k0, n_iter, conv, d_t = scalars
    k, _, d_s = obj.coefs_.shape
    d_g = obj.gmm_columns_.size

    def bad(msg: str) -> FileFormatError:
        return FileFormatError(f"{where}: {msg}")

    if k < 1 or d_s < 1 or d_t < 1 or d_g < 1:
        raise bad(f"no clusters or no dimensions (coefs_ {obj.coefs_.shape}, {d_g} GMM columns)")
    if np.unique(obj.gmm_columns_).size != d_g:
        raise bad(f"'gmm_columns_' repeats a column: {obj.gmm_columns_.tolist()}")
    expected = {
        "A_": (k, int(d_t), d_s),
        "B_source_": (k, d_s, d_s),
        "B_target_": (k, int(d_t), int(d_t)),
        "omega_source_": (k, d_s),
        "omega_target_": (k, int(d_t)),
        "mapping_errors_": (k,),
    }
    for key, shape in expected.items():
        got = getattr(obj, key).shape
        if got != shape:
            raise bad(f"inconsistent shapes: {key!r} is {got}, expected {shape}")
    if obj.labels_.ndim != 1:
        raise bad(f"'labels_' must be 1-D, got shape {obj.labels_.shape}")
    # the mixing weights (log taken by predict) are > 0 and sum to one
    w = obj.weights_
    if np.any(w <= 0) or abs(float(w.sum()) - 1.0) > 1e-6:
        raise bad(f"'weights_' must be > 0 and sum to 1, got min {w.min():.3g}, sum {w.sum():.6g}")
    # predict's log-determinant is the sum of the logs of the Cholesky factor's diagonal
    pc = obj.precisions_cholesky_
    diag = np.diagonal(pc, axis1=1, axis2=2)
    if np.any(diag <= 0) or np.any(np.tril(pc, -1) != 0):
        raise bad("'precisions_cholesky_' must be upper triangular with a positive diagonal")
    cov = obj.covariances_
    asym = float(np.abs(cov - np.swapaxes(cov, 1, 2)).max())
    if asym > 1e-8 * max(float(np.abs(cov).max()), 1e-300):
        raise bad("'covariances_' must be symmetric")
    if obj.labels_.size and (obj.labels_.min() < 0 or obj.labels_.max() >= k):
        raise bad(f"'labels_' must be cluster numbers in [0, {k - 1}]")
    if np.any(obj.cluster_sizes_ < 0):
        raise bad("'cluster_sizes_' must be >= 0")
    if np.any(obj.mapping_errors_ < 0):
        raise bad("'mapping_errors_' must be >= 0")
    counts_ok = k0 >= 1 and k0 == round(k0) and n_iter >= 0 and n_iter == round(n_iter)
    if not (counts_ok and conv in (0.0, 1.0) and d_t == round(d_t)):
        raise bad(f"'scalars_' are not valid: {[ll, k0, n_iter, conv, d_t]}")
    # The rows of every B_k are covariance eigenvectors (orthonormal), and the local maps
    # predict uses follow from them (Alg. 3): a file edited in one place is refused.
    for key in ("B_source_", "B_target_"):
        b = getattr(obj, key)
        err = float(np.abs(b @ np.swapaxes(b, 1, 2) - np.eye(b.shape[1])).max())
        if err > 1e-6:
            raise bad(f"{key!r} holds a matrix that is not a rotation (error {err:.3g})")
    composed = np.linalg.pinv(obj.B_target_) @ obj.A_ @ obj.B_source_
    scale = max(float(np.abs(obj.A_).max()), float(np.abs(obj.coefs_).max()), 1e-300)
    if float(np.abs(composed - obj.coefs_).max()) > 1e-6 * scale:
        raise bad("'coefs_' is not pinv(B_target_) @ A_ @ B_source_ (the file was edited)")
    icpt = obj.omega_target_ - np.einsum("kij,kj->ki", obj.coefs_, obj.omega_source_)
    scale = max(
        float(np.abs(obj.omega_target_).max()),
        float(np.abs(obj.coefs_).max() * np.abs(obj.omega_source_).max()),
        1e-300,
    )
    if float(np.abs(icpt - obj.intercepts_).max()) > 1e-6 * scale:
        raise bad("'intercepts_' is not omega_target_ - coefs_ @ omega_source_ (file edited)")
