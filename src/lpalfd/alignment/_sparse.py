"""Sparse, certified responsibilities for LPA: cost local in the data (issue 15).

Idea
----
The training points (GMM columns) are partitioned by a k-d tree (median splits on the
widest axis) into leaves of at most ``leaf_size`` points; every node owns an axis-aligned
box (the root box is the data's bounding box widened by ``_MARGIN`` of its extent, the
children split it at the median).  For a node box ``B`` and a component ``k`` with
``lp_k(x) = log pi_k + log N(x | mu_k, Sigma_k) = c_k - f_k(x)``,
``f_k(x) = 1/2 (x - mu_k)^T P_k (x - mu_k)``, an upper bound of ``lp_k`` over ``B`` is
``c_k - m_k(B)`` where ``m_k(B) <= min_B f_k`` is the convexity (linearisation) bound
``f_k(y) + sum_i min(g_i (lo_i - y_i), g_i (hi_i - y_i))``, ``g = grad f_k(y)``, at a point
``y`` of ``B`` found by a few sweeps of coordinate descent (any ``y`` gives a valid bound;
a good one a tight bound).

Each node gets a threshold ``tau(B) = min_i L_i - Delta`` over the training points in it
(``L_i`` a lower bound of ``max_k lp_k(x_i)``, e.g. the log-density of the point's own
component), ``Delta = log(K / tol)``, and a *halo*: the components it keeps.  Halos are
computed top-down (a child only tests its parent's halo: its box is inside the parent's
and its threshold is not lower), so building costs about ``K`` times the number of
top-level nodes plus ``(nodes) x (halo size)``: not ``N x K``.  An inner node drops a
component whose bound is below ``tau(B) - log 2``; a leaf drops its candidates of
smallest bound for as long as the sum of their ``exp(bound)`` plus the inherited sum
stays within its budget ``tol exp(min_i L_i)`` (each component is dropped at most once
on a path and thresholds do not decrease downwards, so the inner nodes use at most half
of any leaf's budget).  ``U(leaf)`` is the log of the summed bounds of every component
left out on the leaf's path (rounded up).

Certificate
-----------
A query ``x`` in a leaf box whose best halo log-density ``L(x)`` satisfies
``L(x) + log tol >= U(leaf)`` (``Halos.delta = -log tol``) has a left-out weight of at
most ``exp(U) <= tol exp(L(x))``, i.e. at most ``tol`` times the total: responsibilities
computed on the halo differ from the dense ones by at most ``2 tol`` (absolute), and a
prediction by at most ``2 tol max_k ||f_k(x) - y(x)||``.  Training points are certified
by construction; other queries that are not (outside the root box, or far below the
local density) are computed densely over all K components, so the bound holds for every
row.  (The compiled kernels of :mod:`._kernels` that serve fit and predict also skip,
per point, the halo components more than ``log(H / tol)`` below its best: ``tol``
more, bound ``4 tol``.)  (Files saved before the summed bounds stored ``U`` = the largest single bound and
``delta = log(K / tol)``: the same test, ``K exp(U) <= tol exp(L)``, certifies them.)
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lpalfd.alignment._gauss import FAST_LOGP_TOL, log_det_precision

_LOG_2PI = float(np.log(2.0 * np.pi))
_LOG_2 = float(np.log(2.0))
#: Added to logs of summed bounds: covers their rounding (relative 1e-12).
_LOG_ROUND = 1e-12
#: The root box is the data's bounding box widened by this fraction of its extent.
_MARGIN = 0.05
#: Coordinate-descent sweeps of the box bound (more: tighter halos, slower builds).
_CD_SWEEPS = 2
#: Pairs (node, component) per vectorised chunk of the bound computation.
_PAIR_CHUNK = 200_000
#: Smallest chunk handed to a thread.
_MIN_PAIR_CHUNK = 20_000


@functools.cache
def _triu(d: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.triu_indices(d)  # type: ignore[return-value]


@dataclass
class Components:
    """Per-component constants of ``lp_k(x) = c_k - 1/2 (x - mu_k)^T P_k (x - mu_k)``."""

    const: NDArray[np.float64]  # (K,)
    means: NDArray[np.float64]  # (K, d)
    prec: NDArray[np.float64]  # (K, d, d)
    prec_chol: NDArray[np.float64]  # (K, d, d)
    quad: NDArray[np.float64]  # (K, d(d+1)/2): -1/2 (2 - [i == j]) P_ij, i <= j
    a: NDArray[np.float64]  # (K,): 1/2 ||abs(P_k)||_2 (rounding-error bound)
    lam_min: NDArray[np.float64]  # (K,): smallest eigenvalue of P_k

    @classmethod
    def from_gmm(
        cls,
        log_weights: NDArray[np.float64],
        means: NDArray[np.float64],
        prec_chol: NDArray[np.float64],
    ) -> Components:
        d = means.shape[1]
        prec = prec_chol @ np.swapaxes(prec_chol, 1, 2)
        prec = 0.5 * (prec + np.swapaxes(prec, 1, 2))
        const = log_weights + log_det_precision(prec_chol) - 0.5 * d * _LOG_2PI
        iu, ju = np.triu_indices(d)
        quad = -0.5 * np.where(iu == ju, 1.0, 2.0) * prec[:, iu, ju]
        a = 0.5 * np.linalg.eigvalsh(np.abs(prec))[:, -1] if const.size else np.zeros(0)
        lam = np.linalg.eigvalsh(prec)[:, 0] if const.size else np.zeros(0)
        return cls(
            const,
            np.ascontiguousarray(means),
            prec,
            np.ascontiguousarray(prec_chol),
            np.ascontiguousarray(quad),
            a,
            np.maximum(lam, 0.0),
        )

    @property
    def n(self) -> int:
        return int(self.const.size)

    def log_prob_local(
        self, x: NDArray[np.float64], comps: NDArray[np.intp], centre: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """:meth:`log_prob` by the quadratic-form GEMM around a local ``centre``.

        ``phi(x - centre) @ C`` (see :mod:`._gmm`) writes ``(n, m)`` instead of the
        ``(n, m, d)`` of the direct form; rows whose rounding bound exceeds
        ``FAST_LOGP_TOL`` (far from ``centre``) are recomputed by the direct form.
        """
        n, d = x.shape
        m = comps.size
        nq = d * (d + 1) // 2
        mup = self.means[comps] - centre
        p_mu = np.einsum("kij,kj->ki", self.prec[comps], mup)
        const = self.const[comps] - 0.5 * np.einsum("ki,ki->k", mup, p_mu)
        coef = np.empty((nq + d + 1, m))
        coef[:nq] = self.quad[comps].T
        coef[nq : nq + d] = p_mu.T
        coef[nq + d] = const
        iu, ju = _triu(d)
        xc = x - centre
        phi = np.empty((n, nq + d + 1))
        np.multiply(xc[:, iu], xc[:, ju], out=phi[:, :nq])
        phi[:, nq : nq + d] = xc
        phi[:, -1] = 1.0
        lp = phi @ coef
        if m:
            r2 = np.einsum("nd,nd->n", xc, xc)
            a = float(self.a[comps].max())
            b = float(np.abs(p_mu).sum(axis=1).max())
            c0 = float(np.abs(const).max())
            with np.errstate(over="ignore", invalid="ignore"):
                bound = (nq + d + 7) * np.finfo(np.float64).eps * (a * r2 + b * np.sqrt(r2) + c0)
            bad = ~(bound <= FAST_LOGP_TOL)
            if np.any(bad):
                lp[bad] = self.log_prob(x[bad], comps)
        return lp

    def log_prob(self, x: NDArray[np.float64], comps: NDArray[np.intp]) -> NDArray[np.float64]:
        """``lp_k(x_n)`` for all rows of ``x`` and the components ``comps``: ``(n, len)``.

        Direct form ``||(x - mu_k) L_k||^2`` (as scikit-learn), one ``(n, d) @ (d, m d)``
        product: accurate far from the components too.
        """
        n, d = x.shape
        m = comps.size
        lc = self.prec_chol[comps]
        l_cat = lc.transpose(1, 0, 2).reshape(d, m * d)
        mu_l = np.einsum("kd,kde->ke", self.means[comps], lc).reshape(m * d)
        with np.errstate(over="ignore", invalid="ignore"):
            y = (x @ l_cat - mu_l).reshape(n, m, d)
            maha = np.einsum("nke,nke->nk", y, y)
        return self.const[comps] - 0.5 * maha


def box_upper_bound(
    comp: Components,
    k: NDArray[np.intp],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    tau: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Upper bound of ``lp_k`` over the boxes ``[lo, hi]`` for pairs ``(k[p], box p)``.

    With ``tau``, pairs whose cheap bound ``c_k - 1/2 lambda_min(P_k) dist(mu_k, B)^2``
    is already below ``tau`` get that (valid, looser) bound without the descent.
    """
    mu = comp.means[k]
    y = np.clip(mu, lo, hi)
    r = y - mu
    const = comp.const[k]
    out = np.empty(k.size)
    if tau is not None:
        cheap = const - 0.5 * comp.lam_min[k] * np.einsum("pi,pi->p", r, r)
        far = cheap < tau
        out[far] = cheap[far]
        near = np.flatnonzero(~far)
        if near.size < k.size:
            mu, y, r, lo, hi, const = mu[near], y[near], r[near], lo[near], hi[near], const[near]
            k = k[near]
    else:
        near = slice(None)
    p = comp.prec[k]
    d = mu.shape[1]
    # coordinate descent on f = 1/2 r^T P r, r = y - mu, over the box
    for _ in range(_CD_SWEEPS):
        for i in range(d):
            g_i = p[:, i, 0] * r[:, 0]
            for j in range(1, d):
                g_i += p[:, i, j] * r[:, j]
            yi = np.clip(y[:, i] - g_i / p[:, i, i], lo[:, i], hi[:, i])
            r[:, i] += yi - y[:, i]
            y[:, i] = yi
    g = np.einsum("pij,pj->pi", p, r)
    f = 0.5 * np.einsum("pi,pi->p", r, g)
    lin = np.minimum(g * (lo - y), g * (hi - y)).sum(axis=1)
    out[near] = const - np.maximum(f + lin, 0.0)
    return out


@dataclass
class Partition:
    """k-d tree over training points; nodes in breadth-first order, leaves last per level."""

    perm: NDArray[np.intp]  # points in node order
    start: NDArray[np.intp]  # (nodes,) first position in perm
    stop: NDArray[np.intp]
    lo: NDArray[np.float64]  # (nodes, d)
    hi: NDArray[np.float64]
    dim: NDArray[np.intp]  # split axis (-1 for a leaf)
    thr: NDArray[np.float64]  # split value: x[dim] < thr -> left
    left: NDArray[np.intp]  # child ids (-1 for a leaf)
    right: NDArray[np.intp]
    parent: NDArray[np.intp]
    depth: NDArray[np.intp]

    @property
    def leaves(self) -> NDArray[np.intp]:
        return np.flatnonzero(self.dim < 0)

    def route(self, x: NDArray[np.float64]) -> NDArray[np.intp]:
        """Leaf of every row of ``x`` (-1 outside the root box)."""
        node = np.zeros(x.shape[0], dtype=np.intp)
        inside = np.all((x >= self.lo[0]) & (x <= self.hi[0]), axis=1)
        active = np.flatnonzero(inside)
        while active.size:
            nd = node[active]
            dim = self.dim[nd]
            inner = dim >= 0
            active, nd, dim = active[inner], nd[inner], dim[inner]
            if not active.size:
                break
            go_left = x[active, dim] < self.thr[nd]
            node[active] = np.where(go_left, self.left[nd], self.right[nd])
        node[~inside] = -1
        return node


def build_partition(g: NDArray[np.float64], leaf_size: int) -> Partition:
    """Median k-d tree on ``g`` with leaves of at most ``leaf_size`` points."""
    n = g.shape[0]
    perm = np.arange(n, dtype=np.intp)
    lo0, hi0 = g.min(axis=0), g.max(axis=0)
    ext = np.maximum(hi0 - lo0, 1e-12)
    lo0, hi0 = lo0 - _MARGIN * ext, hi0 + _MARGIN * ext
    start, stop, lo, hi = [0], [n], [lo0], [hi0]
    dims: list[int] = []
    thrs: list[float] = []
    left: list[int] = []
    right: list[int] = []
    parent, depth = [-1], [0]
    i = 0
    while i < len(start):
        s, e = start[i], stop[i]
        if e - s <= leaf_size:
            dims.append(-1)
            thrs.append(0.0)
            left.append(-1)
            right.append(-1)
            i += 1
            continue
        pts = g[perm[s:e]]
        ax = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
        half = (e - s) // 2
        order = np.argpartition(pts[:, ax], half)
        perm[s:e] = perm[s:e][order]
        vals = g[perm[s:e], ax]
        t = float(0.5 * (vals[:half].max() + vals[half:].min()))
        if not vals[:half].max() < vals[half:].min():  # ties: keep as a leaf
            dims.append(-1)
            thrs.append(0.0)
            left.append(-1)
            right.append(-1)
            i += 1
            continue
        dims.append(ax)
        thrs.append(t)
        for a, b in ((s, s + half), (s + half, e)):
            lo_c, hi_c = lo[i].copy(), hi[i].copy()
            if a == s:
                hi_c[ax] = t
            else:
                lo_c[ax] = t
            start.append(a)
            stop.append(b)
            lo.append(lo_c)
            hi.append(hi_c)
            parent.append(i)
            depth.append(depth[i] + 1)
        left.append(len(start) - 2)
        right.append(len(start) - 1)
        i += 1
    ip = np.intp
    return Partition(
        perm,
        np.asarray(start, ip),
        np.asarray(stop, ip),
        np.asarray(lo),
        np.asarray(hi),
        np.asarray(dims, ip),
        np.asarray(thrs),
        np.asarray(left, ip),
        np.asarray(right, ip),
        np.asarray(parent, ip),
        np.asarray(depth, ip),
    )


def node_minimum(part: Partition, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``min`` of the per-point ``values`` over every node's points."""
    leaves = part.leaves
    by_start = leaves[np.argsort(part.start[leaves])]
    out = np.full(part.start.size, np.inf)
    out[by_start] = np.minimum.reduceat(values[part.perm], part.start[by_start])
    for node in range(part.start.size - 1, -1, -1):  # children come after parents
        if part.dim[node] >= 0:
            out[node] = min(out[part.left[node]], out[part.right[node]])
    return out


@dataclass
class Halos:
    """Per-leaf candidate components (CSR over the partition's leaves) and bounds."""

    leaf_ids: NDArray[np.intp]  # (L,) node id of every leaf
    leaf_of_node: NDArray[np.intp]  # node id -> leaf index (-1 for inner nodes)
    indptr: NDArray[np.intp]  # (L + 1,)
    indices: NDArray[np.intp]
    upper: NDArray[np.float64]  # (L,) U(leaf): bound on every left-out component
    delta: float

    def comps(self, leaf: int) -> NDArray[np.intp]:
        return self.indices[self.indptr[leaf] : self.indptr[leaf + 1]]


def node_bbox(
    part: Partition, g: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bounding box of every node's points (inside its cell; tighter for training points)."""
    leaves = part.leaves
    by_start = leaves[np.argsort(part.start[leaves])]
    gp = g[part.perm]
    lo = part.lo.copy()
    hi = part.hi.copy()
    lo[by_start] = np.minimum.reduceat(gp, part.start[by_start], axis=0)
    hi[by_start] = np.maximum.reduceat(gp, part.start[by_start], axis=0)
    for node in range(part.start.size - 1, -1, -1):  # children come after parents
        if part.dim[node] >= 0:
            lo[node] = np.minimum(lo[part.left[node]], lo[part.right[node]])
            hi[node] = np.maximum(hi[part.left[node]], hi[part.right[node]])
    return lo, hi


def build_halos(
    part: Partition,
    comp: Components,
    lower: NDArray[np.float64],
    tol: float,
    slack: float = 0.0,
    boxes: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    compiled: bool = True,
) -> Halos:
    """Halos of every node, top-down, from the per-point lower bounds ``lower`` (N,).

    ``slack`` (nats) lowers every threshold: larger halos that also certify queries
    whose density is up to ``exp(-slack)`` below the least dense training point nearby.
    ``boxes``: per-node ``(lo, hi)`` replacing the cells (e.g. :func:`node_bbox`, when
    only the training points themselves will be queried); must be nested like the cells.
    ``compiled``: the numba kernel (:mod:`._kernels`, depth first, one thread per
    subtree); False: the numpy reference (breadth first, vectorised per depth), which
    gives the same halos and serves the tests.
    """
    box_lo, box_hi = (part.lo, part.hi) if boxes is None else boxes
    delta = float(np.log(max(comp.n, 1) / tol))
    tau = node_minimum(part, lower) - delta - slack
    workers = _cpus()
    pool = ThreadPoolExecutor(workers) if workers > 1 else None
    try:
        if not compiled:
            all_k = np.arange(comp.n, dtype=np.intp)
            return _build_halos(part, comp, tau, tol, box_lo, box_hi, all_k, workers, pool)
        from lpalfd.alignment import _kernels

        nodes, lens, indices, upper = _kernels.build_halos(part, comp, tau, box_lo, box_hi, pool)
    finally:
        if pool is not None:
            pool.shutdown()
    if not np.array_equal(nodes, part.leaves):  # pragma: no cover - a kernel bug
        raise RuntimeError("halo kernel: leaves do not match the partition")
    return _leaf_halos(part, lens, indices, upper, tol)


def _leaf_halos(
    part: Partition,
    lens: NDArray[np.intp],
    indices: NDArray[np.intp],
    upper: NDArray[np.float64],
    tol: float,
) -> Halos:
    """:class:`Halos` from every leaf's halo length, the concatenated halos and bounds."""
    leaf_ids = part.leaves
    leaf_of_node = np.full(part.start.size, -1, dtype=np.intp)
    leaf_of_node[leaf_ids] = np.arange(leaf_ids.size)
    indptr = np.concatenate([[0], np.cumsum(lens)]).astype(np.intp)
    indices = np.asarray(indices, dtype=np.intp)
    return Halos(leaf_ids, leaf_of_node, indptr, indices, upper, -np.log(tol))


def _log_add(log_a: float, values: NDArray[np.float64]) -> float:
    """``log(exp(log_a) + sum(exp(values)))``, rounded up (it is a bound)."""
    if values.size == 0:
        return log_a
    m = max(log_a, float(values.max()))
    if m == -np.inf:
        return m
    tot = float(np.exp(log_a - m)) + float(np.sum(np.exp(values - m)))
    return m + float(np.log(tot)) + _LOG_ROUND


def _leaf_keep(ub: NDArray[np.float64], inherited: float, budget: float) -> NDArray[np.bool_]:
    """Leaf halo: drop the components of smallest bound while the summed bound fits.

    ``inherited``: log of the summed bounds left out above the leaf; ``budget``: log of
    the mass allowed, ``log tol + min L - slack``.  Keeps the rest (True).
    """
    order = np.argsort(ub, kind="stable")
    # weights relative to the budget; bounds far above it cannot be dropped anyway
    w = np.exp(np.minimum(ub[order] - budget, 1.0))
    cum = float(np.exp(min(inherited - budget, 1.0))) + np.cumsum(w)
    n_drop = int(np.searchsorted(cum, 1.0 - 1e-9, side="right"))
    keep = np.ones(ub.size, dtype=bool)
    keep[order[:n_drop]] = False
    return keep


def _cpus() -> int:
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def _build_halos(
    part: Partition,
    comp: Components,
    tau: NDArray[np.float64],
    tol: float,
    box_lo: NDArray[np.float64],
    box_hi: NDArray[np.float64],
    all_k: NDArray[np.intp],
    workers: int,
    pool: ThreadPoolExecutor | None,
) -> Halos:
    n_nodes = part.start.size
    halo: list[NDArray[np.intp]] = [np.empty(0, np.intp)] * n_nodes
    upper = np.full(n_nodes, -np.inf)  # log of the summed bounds of the left-out ones
    log_k = float(np.log(max(comp.n, 1)))
    # Inner nodes drop a component when its bound is below the node's threshold minus
    # log 2: each component is dropped at most once on a path and thresholds only grow
    # downwards, so a leaf inherits at most half of its budget (module docstring).
    thr = tau - _LOG_2
    # breadth-first ids: process depth by depth, vectorised over the nodes of a depth
    for dep in range(int(part.depth.max()) + 1):
        nodes = np.flatnonzero(part.depth == dep)
        if dep == 0:
            cand = [all_k]
            up_parent = np.array([-np.inf])
        else:
            par = part.parent[nodes]
            cand = [halo[p] for p in par]
            up_parent = upper[par]
        sizes = np.array([c.size for c in cand], dtype=np.intp)
        node_rep = np.repeat(nodes, sizes)
        ks = np.concatenate(cand) if sizes.sum() else np.empty(0, np.intp)
        ub = np.empty(ks.size)

        def bound_chunk(sl: slice, ks=ks, node_rep=node_rep, ub=ub) -> None:
            nr = node_rep[sl]
            ub[sl] = box_upper_bound(comp, ks[sl], box_lo[nr], box_hi[nr], thr[nr])

        # elementwise in the pairs: the chunking (and the threads) do not change ub
        step = min(_PAIR_CHUNK, max(_MIN_PAIR_CHUNK, -(-ks.size // workers)))
        chunks = [slice(a, a + step) for a in range(0, ks.size, step)]
        if pool is None or len(chunks) < 2:
            for sl in chunks:
                bound_chunk(sl)
        else:
            list(pool.map(bound_chunk, chunks))
        keep = ub >= thr[node_rep]
        offs = np.concatenate([[0], np.cumsum(sizes)])
        for j, nd in enumerate(nodes):
            a, b = offs[j], offs[j + 1]
            seg_ub, seg_keep = ub[a:b], keep[a:b]
            if part.dim[nd] < 0 and b > a:
                seg_keep = _leaf_keep(seg_ub, float(up_parent[j]), float(tau[nd]) + log_k)
            halo[nd] = ks[a:b][seg_keep]
            upper[nd] = _log_add(float(up_parent[j]), seg_ub[~seg_keep])
    leaf_ids = part.leaves
    sizes = np.array([halo[i].size for i in leaf_ids], dtype=np.intp)
    indices = np.concatenate([halo[i] for i in leaf_ids]) if leaf_ids.size else np.empty(0, np.intp)
    return _leaf_halos(part, sizes, indices, upper[leaf_ids], tol)


def certified(
    halos: Halos, leaf: int, lp: NDArray[np.float64], upper: NDArray[np.float64] | None = None
) -> NDArray[np.bool_]:
    """Rows of ``lp`` (a leaf's halo log-densities) that meet the certificate.

    ``FAST_LOGP_TOL`` covers the rounding of the quadratic-form log-densities;
    ``upper`` replaces ``halos.upper`` (bounds of halos built for other parameters).
    """
    if lp.shape[1] == 0:
        return np.zeros(lp.shape[0], dtype=bool)
    u = halos.upper[leaf] if upper is None else upper[leaf]
    return lp.max(axis=1) - FAST_LOGP_TOL - halos.delta >= u


def drifted_upper(halos: Halos, old: Components, new: Components) -> NDArray[np.float64]:
    """Bounds ``U(leaf)`` still valid for ``new`` parameters with halos built for ``old``.

    With ``(1 - eps) P_k <= P'_k``, ``eta = ||mu'_k - mu_k||_{P_k}`` and
    ``gamma = c'_k - c_k`` (maxima over k), a component left out of a leaf had
    ``c_k - m_k <= U`` with ``m_k <= min_B f_k``, and
    ``f'_k >= 1/2 (1 - eps) (||x - mu_k||_P - eta)_+^2`` gives
    ``lp'_k <= h(c_k) = c_k + gamma - 1/2 (1 - eps) (sqrt(2 (c_k - U)) - eta)_+^2``,
    increasing in ``c_k``: ``h(max_k c_k)`` bounds every left-out component.  So the
    same halos stay exact (to ``tol``) while EM moves the components a little.
    """
    if old.n == 0 or old.n != new.n:
        return np.full(halos.upper.shape, np.inf)
    linv = np.linalg.inv(old.prec_chol)  # P = L L^T  ->  L^-1 P' L^-T
    m = linv @ new.prec @ np.swapaxes(linv, 1, 2)
    lam = np.linalg.eigvalsh(0.5 * (m + np.swapaxes(m, 1, 2)))[:, 0]
    eps = np.maximum(0.0, 1.0 - lam)
    if not np.all(eps < 1.0):
        return np.full(halos.upper.shape, np.inf)
    dmu = np.einsum("kd,kde->ke", new.means - old.means, old.prec_chol)
    eta = np.sqrt(np.einsum("ke,ke->k", dmu, dmu))
    gamma = np.maximum(0.0, new.const - old.const)
    c = old.const
    # h_k(U) is increasing in U: evaluate max_k h_k on a grid of U values and give each
    # leaf the value at the first grid point >= its U (a valid, slightly larger bound).
    u = halos.upper
    finite = np.isfinite(u)
    out = np.full(u.shape, -np.inf)
    if not np.any(finite):
        return out
    grid = np.unique(np.quantile(u[finite], np.linspace(0.0, 1.0, 65)))
    gap = np.sqrt(np.maximum(2.0 * (c[None, :] - grid[:, None]), 0.0))
    h = c + gamma - 0.5 * (1.0 - eps) * np.maximum(gap - eta, 0.0) ** 2
    hmax = np.max(h, axis=1)
    pos = np.minimum(np.searchsorted(grid, u[finite], side="left"), grid.size - 1)
    # upper is the log of a sum of at most K bounds: each is <= upper, each drifts to
    # <= hmax, so K exp(hmax) bounds the sum
    out[finite] = hmax[pos] + np.log(old.n)
    return out


def iter_leaf_blocks_lazy(
    part: Partition,
    halos: Halos,
    leaf_of_row: NDArray[np.intp],
    max_rows: int = 4096,
) -> Iterator[tuple[NDArray[np.intp], int]]:
    """Yield ``(rows, leaf index)`` for the rows routed to every leaf (rows < 0 skipped)."""
    li = np.where(leaf_of_row >= 0, halos.leaf_of_node[np.maximum(leaf_of_row, 0)], -1)
    order = np.argsort(li, kind="stable")
    li_sorted = li[order]
    first = int(np.searchsorted(li_sorted, 0))
    if first >= li_sorted.size:
        return
    bounds = np.flatnonzero(np.diff(li_sorted[first:])) + 1 + first
    starts = np.concatenate([[first], bounds])
    stops = np.concatenate([bounds, [li_sorted.size]])
    for a, b in zip(starts, stops, strict=True):
        for c in range(a, b, max_rows):  # bounded temporaries for crowded leaves
            yield order[c : min(c + max_rows, b)], int(li_sorted[a])


def iter_leaf_blocks(
    part: Partition,
    halos: Halos,
    comp: Components,
    x: NDArray[np.float64],
    leaf_of_row: NDArray[np.intp],
    upper: NDArray[np.float64] | None = None,
) -> Iterator[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.bool_]]]:
    """Yield ``(rows, comps, lp, certified)`` per leaf for the rows routed to a leaf.

    ``lp`` is ``(len(rows), len(comps))``; ``certified[i]`` tells whether row i meets the
    certificate (module docstring).  Rows with ``leaf_of_row < 0`` are not yielded; a
    crowded leaf comes in blocks of bounded size (:func:`iter_leaf_blocks_lazy`).
    """
    for rows, leaf in iter_leaf_blocks_lazy(part, halos, leaf_of_row):
        ks = halos.comps(leaf)
        if ks.size == 0:
            yield rows, ks, np.empty((rows.size, 0)), np.zeros(rows.size, dtype=bool)
            continue
        node = halos.leaf_ids[leaf]
        lp = comp.log_prob_local(x[rows], ks, 0.5 * (part.lo[node] + part.hi[node]))
        yield rows, ks, lp, certified(halos, leaf, lp, upper)


# ---------------------------------------------------------------------- passes over data
def own_log_prob(
    comp: Components, x: NDArray[np.float64], labels: NDArray[np.intp]
) -> NDArray[np.float64]:
    """``lp_{labels_i}(x_i)`` for every row (a lower bound of the row's best)."""
    out = np.empty(x.shape[0])
    step = 65_536
    for a in range(0, x.shape[0], step):
        sl = slice(a, a + step)
        lab = labels[sl]
        y = np.einsum("nd,nde->ne", x[sl] - comp.means[lab], comp.prec_chol[lab])
        out[sl] = comp.const[lab] - 0.5 * np.einsum("ne,ne->n", y, y)
    return out


@dataclass
class TrainIndex:
    """Fixed partition of the training points, with each point's leaf."""

    part: Partition
    leaf_of_row: NDArray[np.intp]
    boxes: tuple[NDArray[np.float64], NDArray[np.float64]]

    @classmethod
    def build(cls, g: NDArray[np.float64], leaf_size: int) -> TrainIndex:
        part = build_partition(g, leaf_size)
        return cls(part, part.route(g), node_bbox(part, g))


def _dense_rows(comp: Components, x: NDArray[np.float64]) -> NDArray[np.float64]:
    return comp.log_prob(x, np.arange(comp.n, dtype=np.intp))


def assign(
    index: TrainIndex,
    comp: Components,
    x: NDArray[np.float64],
    labels: NDArray[np.intp],
    tol: float,
) -> tuple[NDArray[np.intp], NDArray[np.float64], float, Halos]:
    """Exact argmax component and best log-density of every row; mean log-likelihood.

    ``labels`` (any assignment, e.g. the previous one) only serves the lower bounds.
    """
    lower = own_log_prob(comp, x, labels)
    halos = build_halos(index.part, comp, lower, tol, boxes=index.boxes)
    from lpalfd.alignment import _kernels

    out = _kernels.estep(index.part, halos, comp, x, 16, with_stats=False)
    if out is None:  # pragma: no cover - training points are certified by construction
        raise RuntimeError("sparse assignment: a training point is not certified")
    _, ll, new, best = out
    return new, best, ll / max(x.shape[0], 1), halos
