"""Compiled per-point kernels of the sparse LPA: E-step, predict, routing (issue 15).

Why compiled code
-----------------
The certified halos of :mod:`._sparse` bound, per k-d leaf, the components a point
can need; inside the halo a point only needs the few components within
``log(H / tol)`` of its best.  Written with numpy, the work is one BLAS product per
leaf over the whole halo plus ~10 elementwise passes over ``(rows, halo)`` arrays and
~30 Python-level calls per leaf, and the halo build a Python loop over the tree's
nodes, so small leaves (tight halos) drown in per-leaf overhead and large leaves
(cheap overhead) weigh 10-20 times more components than needed (on the 4-DoF
benchmark pair: fit at N = 40k 26 s with numpy, 13 s compiled; halo build 0.11 s ->
0.03 s).  These loops run per point, with no per-leaf overhead, on every core
(numba ``prange``), and accumulate the M-step statistics of a point only for the
components that carry its weight.  numba (a maintained JIT compiler for numpy code)
is the library for this; nothing else here is hand-written that numpy or scipy
offers.

Per-point pruning (on top of the halo certificate)
--------------------------------------------------
With ``H`` halo components and ``L(x)`` the best halo log-density, the components
with ``lp_k(x) < L(x) - log(H / tol)`` together weigh less than ``tol exp(L(x))``,
i.e. less than ``tol`` of the point's total: they are left out too.  With the halo's
own ``tol``, at most ``2 tol`` of a point's weight is left out, so responsibilities
differ from the dense ones by at most ``4 tol`` (sum over components) and a
prediction by at most ``4 tol max_k ||f_k(x) - y(x)||``.

Determinism: E-step statistics are summed per fixed group of leaves (serially inside
a group) and the groups are added in order, so the result does not depend on the
number of threads; predict rows are independent.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Levels of the halo tree built before the subtrees are handed to threads (16 tasks).
_SPLIT_DEPTH = 4


@functools.cache
def _jit() -> Any:
    """The compiled kernels (numba compiles them on first use, or loads its cache).

    Imported lazily: numba costs ~0.5 s to import, and the dense path never needs it.
    """
    from lpalfd.alignment import _numba_kernels

    return _numba_kernels


def _upper_tri(prec_chol: NDArray[np.float64]) -> bool:
    """True when every ``L_k`` is upper triangular (as fitted): 10 of 16 products for d=4."""
    d = prec_chol.shape[1]
    return bool(np.all(prec_chol[:, np.tril_indices(d, -1)[0], np.tril_indices(d, -1)[1]] == 0.0))


def _halo_args(halos: Any, comp: Any) -> tuple[Any, ...]:
    """The halo CSR, its certificate and the components, as the E-step kernel takes them."""
    return (halos.indptr, halos.indices, halos.upper, float(halos.delta),
            pack_components(comp), _upper_tri(comp.prec_chol))  # fmt: skip


def route(part: Any, x: NDArray[np.float64]) -> NDArray[np.intp]:
    """Leaf node id of every row of ``x`` (-1 outside the root box); as ``Partition.route``."""
    return _jit().route(
        np.ascontiguousarray(x, dtype=np.float64),
        part.lo[0],
        part.hi[0],
        part.dim,
        part.thr,
        part.left,
        part.right,
    )


@dataclass(frozen=True)
class PredictLayout:
    """The predict index re-laid for the compiled kernel (built once per model, not saved).

    Components are numbered in k-d order (by the leaf their mean falls in), so that the
    halo of a leaf, and the maps its points blend, are a few nearby runs of rows instead
    of ``H`` random ones: at K = 14,000 the blend's reads were memory-bound (2.0 -> 1.5
    us per query, one core). ``indices``: the halos in the new numbers (int32, sorted
    within each halo); ``packed``: :func:`pack_components` in the new order;
    ``w_flat``: the stacked maps in the new order; ``upper_tri``: :func:`_upper_tri`.
    """

    indices: NDArray[np.int32]
    packed: NDArray[np.float64]
    w_flat: NDArray[np.float64]
    upper_tri: bool


def pack_components(comp: Any) -> NDArray[np.float64]:
    """``(K, d + d*d + 1)`` rows ``[mu_k | L_k^T (row-major) | c_k]``, one per component:
    what :func:`~lpalfd.alignment._numba_kernels.gather` reads."""
    k, d = comp.means.shape
    out = np.empty((k, d + d * d + 1))
    out[:, :d] = comp.means
    out[:, d : d + d * d] = np.transpose(comp.prec_chol, (0, 2, 1)).reshape(k, d * d)
    out[:, -1] = comp.const
    return out


def predict_layout(part: Any, halos: Any, comp: Any, w_flat: NDArray[np.float64]) -> PredictLayout:
    """The :class:`PredictLayout` of a predict index (``O(K + halo entries)``)."""
    kern = _jit()
    node = route(part, comp.means)
    n_leaves = halos.leaf_ids.size
    # components whose mean lies outside the root box go last
    key = np.where(node >= 0, halos.leaf_of_node[np.maximum(node, 0)], n_leaves)
    order = np.argsort(key, kind="stable")  # new number -> old
    new_id = np.empty(order.size, dtype=np.intp)
    new_id[order] = np.arange(order.size)
    return PredictLayout(
        indices=kern.renumber_halos(halos.indptr, halos.indices, new_id),
        packed=np.ascontiguousarray(pack_components(comp)[order]),
        w_flat=np.ascontiguousarray(w_flat[order]),
        upper_tri=_upper_tri(comp.prec_chol),
    )


def predict(
    part: Any,
    halos: Any,
    layout: PredictLayout,
    g: NDArray[np.float64],
    xs: NDArray[np.float64],
    d_t: int,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Sparse LPA prediction of the certified rows; ``ok[i]`` False: compute row i densely.

    ``layout``: :func:`predict_layout` of the model (its stacked maps ``w_flat`` =
    ``[coefs_k | intercepts_k]`` row-major, ``(K, d_t (d_s + 1))``).
    """
    kern = _jit()
    g = np.ascontiguousarray(g, dtype=np.float64)
    node = route(part, g)
    order, gstart, gleaf = kern.bucket(node, halos.leaf_of_node, halos.leaf_ids.size)
    out_s = np.zeros((order.size, d_t))
    ok_s = np.zeros(order.size, dtype=np.bool_)
    kern.predict(
        kern.take_rows(g, order),
        kern.take_rows(np.ascontiguousarray(xs, dtype=np.float64), order),
        gstart,
        gleaf,
        halos.indptr,
        layout.indices,
        halos.upper,
        float(halos.delta),
        layout.packed,
        layout.upper_tri,
        layout.w_flat,
        int(d_t),
        out_s,
        ok_s,
    )
    out = np.zeros((g.shape[0], d_t))
    ok = np.zeros(g.shape[0], dtype=np.bool_)
    kern.put_rows(out, order, out_s, ok, ok_s)
    return out, ok


def estep(
    part: Any,
    halos: Any,
    comp: Any,
    x: NDArray[np.float64],
    n_groups: int,
    with_stats: bool = True,
) -> tuple[NDArray[np.float64] | None, float, NDArray[np.intp], NDArray[np.float64]] | None:
    """One sparse E-step over the training points ``x`` (those the partition was built on).

    Returns ``(stats, ll, labels, best)``: ``stats`` ``(K, 1 + d + d*d)`` =
    ``sum_n gamma_nk [1, x_n, vec(x_n x_n^T)]`` (None without ``with_stats``), the
    summed log-likelihood, the argmax component and best log-density of every point;
    None if some point is not certified (cannot happen for halos built on these points).
    """
    n, d = x.shape
    k = comp.n
    leaf_ids = halos.leaf_ids
    lstart = part.start[leaf_ids]
    lstop = part.stop[leaf_ids]
    n_leaves = leaf_ids.size
    n_groups = max(1, min(n_groups, n_leaves))
    # contiguous groups of leaves with about equal numbers of points
    csum = np.concatenate([[0], np.cumsum(lstop - lstart)])
    cuts = np.searchsorted(csum, np.linspace(0, csum[-1], n_groups + 1)[1:-1])
    cuts = np.concatenate([[0], cuts, [n_leaves]]).astype(np.intp)
    n_stat = 1 + d + d * (d + 1) // 2
    stats = np.empty((n_groups, k, n_stat) if with_stats else (n_groups, 1, 1))
    ll = np.zeros(n_groups)
    labels = np.zeros(n, dtype=np.intp)
    best = np.full(n, -np.inf)
    fail = np.zeros(n_groups, dtype=np.bool_)
    _jit().estep(
        np.ascontiguousarray(x),
        part.perm,
        lstart,
        lstop,
        *_halo_args(halos, comp),
        cuts,
        with_stats,
        stats,
        ll,
        labels,
        best,
        fail,
    )
    if np.any(fail):
        return None
    total = None
    if with_stats:
        packed = stats[0].copy()
        for gi in range(1, n_groups):  # fixed order: independent of the thread count
            packed += stats[gi]
        iu, ju = np.triu_indices(d)
        total = np.empty((k, 1 + d + d * d))
        total[:, : 1 + d] = packed[:, : 1 + d]
        second = total[:, 1 + d :].reshape(k, d, d)
        second[:, iu, ju] = packed[:, 1 + d :]
        second[:, ju, iu] = packed[:, 1 + d :]
    return total, float(np.sum(ll)), labels, best


def build_halos(
    part: Any,
    comp: Any,
    tau: NDArray[np.float64],
    box_lo: NDArray[np.float64],
    box_hi: NDArray[np.float64],
    pool: Any = None,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Leaf halos (same rules as :func:`._sparse._build_halos`), compiled and threaded.

    The top ``_SPLIT_DEPTH`` levels are built first, then every subtree below them on
    its own thread (the kernel releases the GIL).  Returns ``(leaf nodes, lengths,
    indices, uppers)`` in leaf-node order.
    """
    kern = _jit()
    k = comp.n
    log_k = float(np.log(max(k, 1)))
    thr = tau - np.log(2.0)
    args = (part.dim, part.left, part.right, part.depth, box_lo, box_hi, tau, thr, log_k,
            comp.const, comp.means, comp.prec, comp.lam_min)  # fmt: skip
    split = min(_SPLIT_DEPTH, int(part.depth.max()))
    all_k = np.arange(k, dtype=np.intp)
    nodes, lens, idx, ups = kern.halo_subtree(0, True, all_k, -np.inf, split, *args)
    offs = np.concatenate([[0], np.cumsum(lens)])
    res_nodes, res_lens, res_idx, res_ups = [], [], [], []
    jobs = []
    for t, nd in enumerate(nodes):
        seg = idx[offs[t] : offs[t + 1]]
        if part.dim[nd] < 0:
            res_nodes.append(nodes[t : t + 1])
            res_lens.append(lens[t : t + 1])
            res_idx.append(seg)
            res_ups.append(ups[t : t + 1])
        else:
            jobs.append((int(nd), seg, float(ups[t])))

    def run(job: tuple[int, NDArray[np.intp], float]) -> tuple[Any, Any, Any, Any]:
        nd, seg, up = job
        return kern.halo_subtree(nd, False, seg, up, -1, *args)

    results = list(pool.map(run, jobs)) if pool is not None else [run(j) for j in jobs]
    for r in results:
        res_nodes.append(r[0])
        res_lens.append(r[1])
        res_idx.append(r[2])
        res_ups.append(r[3])
    nodes = np.concatenate(res_nodes)
    lens = np.concatenate(res_lens)
    ups = np.concatenate(res_ups)
    seg_off = np.concatenate([[0], np.cumsum(lens)])
    flat = np.concatenate(res_idx) if res_idx else np.empty(0, np.intp)
    order = np.argsort(nodes, kind="stable")
    lens_o = lens[order]
    starts = seg_off[:-1][order]
    # gather the segments in leaf-node order
    total = int(lens_o.sum())
    pos = np.repeat(starts - np.concatenate([[0], np.cumsum(lens_o)[:-1]]), lens_o)
    indices = flat[np.arange(total) + pos] if total else np.empty(0, np.intp)
    return nodes[order], lens_o, indices.astype(np.intp), ups[order]
