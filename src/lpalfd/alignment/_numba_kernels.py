"""The numba kernels of :mod:`._kernels` (imported only when the sparse path runs).

Kept in their own module so that ``import lpalfd`` never imports numba (~0.5 s) and
numba can cache the compiled code (``cache=True``) next to this file.

Layout: every point of a k-d leaf needs the log-densities of the same halo, so a leaf's
halo parameters are first gathered into one contiguous component-minor array (see
:func:`gather`); the per-point loops then run over the halo index ``j`` innermost, with
no reduction across ``j``, which the compiler turns into SIMD code.  Measured per
log-density (one core): 29 ns with a loop per component over the ``(K, d, d)`` arrays,
2.6 ns gathered, 0.9 ns gathered and unrolled for d = 4; the centred form for d = 4
(predict and the E-step), four points per pass over the halo, 1.1 ns per point and
component where the direct form took 1.9 at K = 14,000 (:func:`centred_log_prob4x4`);
the E-step's weights by the same polynomial ``exp`` as predict's (it took libm's):
E-step 32.7 -> 23.8 s of a 200k-sample fit.  Likewise the statistics
(E-step) of a leaf's halo are kept in contiguous leaf-local arrays.  Predict reads the
local maps in place, from an array whose components are numbered in k-d order (see
:class:`lpalfd.alignment._kernels.PredictLayout`), so that a halo's maps lie in a few
runs of nearby rows, and computes its weights with a polynomial ``exp`` that
vectorises (:func:`shifted_exp`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# Log-densities here use the direct form ||(x - mu) L||^2 (accurate far from the
# components too); this margin covers its rounding in the certificate test.
LOGP_MARGIN = 1e-9
#: Added to logs of summed bounds: covers their rounding (as _sparse._LOG_ROUND).
LOG_ROUND = 1e-12
CD_SWEEPS = 2
#: Leaf groups per parallel task of predict (and leaves per scratch allocation).
LEAVES_PER_TASK = 16


@nb.njit(cache=True, nogil=True)
def row_max(v, h):
    """``max(v[:h])`` with four independent running maxima (no loop-carried chain)."""
    m0 = -np.inf
    m1 = -np.inf
    m2 = -np.inf
    m3 = -np.inf
    j = 0
    while j + 4 <= h:
        a0, a1, a2, a3 = v[j], v[j + 1], v[j + 2], v[j + 3]
        m0 = a0 if a0 > m0 else m0
        m1 = a1 if a1 > m1 else m1
        m2 = a2 if a2 > m2 else m2
        m3 = a3 if a3 > m3 else m3
        j += 4
    while j < h:
        m0 = v[j] if v[j] > m0 else m0
        j += 1
    return max(max(m0, m1), max(m2, m3))


@nb.njit(cache=True, nogil=True)
def first_max(lp, kept, n, mx):
    """The first kept index ``j`` with ``lp[j] == mx`` (numpy's argmax over the row)."""
    for t in range(n):
        if lp[kept[t]] == mx:
            return kept[t]
    return -1


@nb.njit(cache=True, nogil=True)
def gather(ks, packed, par):
    """Halo parameters, component-minor, in one ``(d + d*d + 1, H)`` array ``par``.

    ``packed``: one row ``[mu_k | L_k^T (row-major) | c_k]`` per component (see
    :func:`lpalfd.alignment._kernels.pack_components`), so that row ``[0, d)`` of
    ``par`` is ``mu_j``, row ``d + e*d + i`` is ``L_j[i, e]`` and the last is ``c_j``;
    one contiguous read per component (three from the ``(K, d)``, ``(K, d, d)`` and
    ``(K,)`` arrays cost 1.2 instead of 0.8 us per query at K = 14,000).  Eight
    components per pass, so that each row of ``par`` gets eight consecutive stores
    (measured per 525-component halo at K = 14,000: 4.0 us, one component per pass 4.7).
    """
    nr = packed.shape[1]
    h = ks.size
    j = 0
    while j + 8 <= h:
        a0, a1, a2, a3 = packed[ks[j]], packed[ks[j + 1]], packed[ks[j + 2]], packed[ks[j + 3]]
        a4, a5, a6, a7 = packed[ks[j + 4]], packed[ks[j + 5]], packed[ks[j + 6]], packed[ks[j + 7]]
        for i in range(nr):
            p = par[i]
            p[j], p[j + 1], p[j + 2], p[j + 3] = a0[i], a1[i], a2[i], a3[i]
            p[j + 4], p[j + 5], p[j + 6], p[j + 7] = a4[i], a5[i], a6[i], a7[i]
        j += 8
    while j < h:
        a0 = packed[ks[j]]
        for i in range(nr):
            par[i, j] = a0[i]
        j += 1


@nb.njit(cache=True, nogil=True)
def leaf_log_prob(x, h, par, upper_tri, dbuf, acc, out):
    """``out[j] = c_j - 1/2 ||(x - mu_j) L_j||^2`` for the ``h`` gathered components."""
    d = x.shape[0]
    cr = d + d * d
    if d == 4 and upper_tri:  # the 4-joint arms of the paper: unrolled, ~3x faster
        x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
        for j in range(h):
            d0 = x0 - par[0, j]
            d1 = x1 - par[1, j]
            d2 = x2 - par[2, j]
            d3 = x3 - par[3, j]
            y0 = d0 * par[4, j]
            y1 = d0 * par[8, j] + d1 * par[9, j]
            y2 = d0 * par[12, j] + d1 * par[13, j] + d2 * par[14, j]
            y3 = d0 * par[16, j] + d1 * par[17, j] + d2 * par[18, j] + d3 * par[19, j]
            out[j] = par[cr, j] - 0.5 * (y0 * y0 + y1 * y1 + y2 * y2 + y3 * y3)
        return
    for i in range(d):
        xi = x[i]
        for j in range(h):
            dbuf[i, j] = xi - par[i, j]
    for j in range(h):
        out[j] = 0.0
    for e in range(d):
        for j in range(h):
            acc[j] = 0.0
        top = e + 1 if upper_tri else d
        for i in range(top):
            row = d + e * d + i
            for j in range(h):
                acc[j] += dbuf[i, j] * par[row, j]
        for j in range(h):
            out[j] += acc[j] * acc[j]
    for j in range(h):
        out[j] = par[cr, j] - 0.5 * out[j]


@nb.njit(cache=True, nogil=True, fastmath={"contract"})
def gather_centred4(ks, packed, c, par):
    """:func:`gather` for d = 4 and upper-triangular ``L``, in the centred form of
    :func:`centred_log_prob4`: rows ``[0, 4)`` of ``par`` hold ``b_j = L_j^T (mu_j - c)``
    instead of ``mu_j``, the rows of the zeros of ``L_j`` are not written.

    ``c`` is a point of the leaf (its first query).  Computing ``b_j`` here costs ten
    fused multiply-adds per component per leaf, which the gather's memory reads hide
    (measured with the predict kernel at K = 14,000, one core: 0.61 us per query
    against the plain gather's 0.68).
    """
    c0, c1, c2, c3 = c[0], c[1], c[2], c[3]
    for j in range(ks.size):
        a = packed[ks[j]]
        m0, m1, m2, m3 = a[0] - c0, a[1] - c1, a[2] - c2, a[3] - c3
        l4, l8, l9 = a[4], a[8], a[9]
        l12, l13, l14 = a[12], a[13], a[14]
        l16, l17, l18, l19 = a[16], a[17], a[18], a[19]
        par[0, j] = m0 * l4
        par[1, j] = m0 * l8 + m1 * l9
        par[2, j] = m0 * l12 + m1 * l13 + m2 * l14
        par[3, j] = m0 * l16 + m1 * l17 + m2 * l18 + m3 * l19
        par[4, j] = l4
        par[8, j], par[9, j] = l8, l9
        par[12, j], par[13, j], par[14, j] = l12, l13, l14
        par[16, j], par[17, j], par[18, j], par[19, j] = l16, l17, l18, l19
        par[20, j] = a[20]


@nb.njit(inline="always", fastmath={"contract"})
def _centred_sq(x0, x1, x2, x3, p):
    """``||L^T x' - b||^2`` of one component; ``p`` = the ten entries of its upper
    triangular ``L`` by columns, then ``b`` (:func:`_centred_par`)."""
    y0 = x0 * p[0] - p[10]
    y1 = x0 * p[1] + x1 * p[2] - p[11]
    y2 = x0 * p[3] + x1 * p[4] + x2 * p[5] - p[12]
    y3 = x0 * p[6] + x1 * p[7] + x2 * p[8] + x3 * p[9] - p[13]
    return y0 * y0 + y1 * y1 + y2 * y2 + y3 * y3


@nb.njit(inline="always")
def _centred_par(par, j):
    """Component ``j``'s entries for :func:`_centred_sq`, read once into registers (a
    caller that stores between the reads would otherwise read them again)."""
    return (par[4, j], par[8, j], par[9, j], par[12, j], par[13, j], par[14, j],
            par[16, j], par[17, j], par[18, j], par[19, j],
            par[0, j], par[1, j], par[2, j], par[3, j])  # fmt: skip


@nb.njit(cache=True, nogil=True, fastmath={"contract"})
def centred_log_prob4(g, r, c, h, par, out):
    """``out[j] = c_j - 1/2 ||L_j^T (x - c) - b_j||^2`` for the row ``x = g[r]``
    (:func:`gather_centred4`'s halo): the log-density of :func:`leaf_log_prob`.

    Why centred: ``L^T (x - mu) = L^T (x - c) - L^T (mu - c)`` saves the four
    subtractions per component and query, and the compiler fuses the rest into
    multiply-adds (15 operations instead of 29).  Rounding: the computed ``y`` is
    within about ``6 u |L| (|x - c| + |mu - c|)`` of the exact one (``u`` = 1.1e-16),
    the direct form's bound with ``|x - mu|`` replaced by ``|x - c| + |mu - c|``;
    ``x`` and ``c`` share a leaf, so for the components near ``x``, the only ones
    whose log-density decides anything, the two bounds are of the same size and far
    inside ``LOGP_MARGIN`` (measured: predictions 2.0e-14 from the exact ones, as
    with the direct form).
    """
    x0, x1, x2, x3 = g[r, 0] - c[0], g[r, 1] - c[1], g[r, 2] - c[2], g[r, 3] - c[3]
    for j in range(h):
        out[j] = par[20, j] - 0.5 * _centred_sq(x0, x1, x2, x3, _centred_par(par, j))


@nb.njit(cache=True, nogil=True, fastmath={"contract"})
def centred_log_prob4x4(g, r0, r1, r2, r3, c, h, par, out):
    """:func:`centred_log_prob4` of the four rows ``g[r0]``, ..., ``g[r3]`` in one pass
    over the halo, into ``out[0:4]``.

    A query's pass streams the gathered halo (15 rows of ``H`` doubles, 63 KB at
    ``H`` = 528: more than L1) for 15 multiply-adds per component; four queries per
    pass read it once.  Measured at K = 14,000 (one core): 0.58 us per query against
    0.87 one query per pass (the direct form: 1.0).  The arithmetic per query is the
    same, so the results equal :func:`centred_log_prob4`'s bitwise.
    """
    a0, a1, a2, a3 = g[r0, 0] - c[0], g[r0, 1] - c[1], g[r0, 2] - c[2], g[r0, 3] - c[3]
    b0, b1, b2, b3 = g[r1, 0] - c[0], g[r1, 1] - c[1], g[r1, 2] - c[2], g[r1, 3] - c[3]
    e0, e1, e2, e3 = g[r2, 0] - c[0], g[r2, 1] - c[1], g[r2, 2] - c[2], g[r2, 3] - c[3]
    f0, f1, f2, f3 = g[r3, 0] - c[0], g[r3, 1] - c[1], g[r3, 2] - c[2], g[r3, 3] - c[3]
    oa, ob, oe, of = out[0], out[1], out[2], out[3]
    for j in range(h):
        p = _centred_par(par, j)
        cc = par[20, j]
        oa[j] = cc - 0.5 * _centred_sq(a0, a1, a2, a3, p)
        ob[j] = cc - 0.5 * _centred_sq(b0, b1, b2, b3, p)
        oe[j] = cc - 0.5 * _centred_sq(e0, e1, e2, e3, p)
        of[j] = cc - 0.5 * _centred_sq(f0, f1, f2, f3, p)


@nb.njit(cache=True, nogil=True)
def rows_log_prob(x, rows, nr, centred, c, h, par, upper_tri, dbuf, acc, lpq):
    """Log-densities of the ``nr <= 4`` points ``x[rows[:nr]]`` of one leaf into
    ``lpq[:nr]``: four in one pass in the centred form (:func:`centred_log_prob4x4`),
    fewer one by one, the direct form (:func:`leaf_log_prob`) where not ``centred``.
    Predict and the E-step both call it (their rows: consecutive / through ``perm``)."""
    if centred and nr == 4:
        centred_log_prob4x4(x, rows[0], rows[1], rows[2], rows[3], c, h, par, lpq)
        return
    for u in range(nr):
        if centred:
            centred_log_prob4(x, rows[u], c, h, par, lpq[u])
        else:
            leaf_log_prob(x[rows[u]], h, par, upper_tri, dbuf, acc, lpq[u])


@nb.njit(inline="always")
def centred_form(d, upper_tri):
    """Whether a halo is gathered and evaluated in the centred form: d = 4 with
    upper-triangular ``L`` (the 4-joint arms); else the direct form."""
    return d == 4 and upper_tri


@nb.njit(cache=True, nogil=True)
def gather_leaf(ks, packed, c, centred, par):
    """A leaf's halo in the form :func:`rows_log_prob` reads with the same ``centred``:
    :func:`gather_centred4` around the leaf point ``c``, else :func:`gather`.
    Predict and the E-step both call it."""
    if centred:
        gather_centred4(ks, packed, c, par)
    else:
        gather(ks, packed, par)


#: Rows per parallel task of :func:`route`, and rows descending the tree together.
ROUTE_TASK = 4096
ROUTE_LANES = 8


@nb.njit(cache=True, nogil=True, parallel=True)
def route(x, lo0, hi0, dim, thr, left, right):
    """Leaf node of every row (-1 outside the root box ``[lo0, hi0]``).

    ``ROUTE_LANES`` rows descend together, one level per pass: a row's descent is a
    chain of dependent loads (node -> split -> child), so one row at a time waits on
    each level's load; eight independent chains overlap them (200,000 rows, a tree of
    16,384 leaves, 2 threads: 11.7 -> 4.8 ms; the same leaves, tested).
    """
    n, d = x.shape
    out = np.empty(n, dtype=np.intp)
    n_tasks = (n + ROUTE_TASK - 1) // ROUTE_TASK
    for task in nb.prange(n_tasks):
        a = task * ROUTE_TASK
        b = min(n, a + ROUTE_TASK)
        for r in range(a, b):
            inside = True
            for i in range(d):
                if not (x[r, i] >= lo0[i] and x[r, i] <= hi0[i]):
                    inside = False
            out[r] = 0 if inside else -1
        r0 = a
        while r0 < b:
            r1 = min(b, r0 + ROUTE_LANES)
            busy = True
            while busy:
                busy = False
                for r in range(r0, r1):
                    node = out[r]
                    if node < 0:
                        continue
                    dn = dim[node]
                    if dn < 0:
                        continue
                    busy = True
                    out[r] = left[node] if x[r, dn] < thr[node] else right[node]
            r0 = r1
    return out


@nb.njit(cache=True, nogil=True)
def bucket(node, leaf_of_node, n_leaves):
    """Counting sort of the rows by leaf: ``(order, gstart, gleaf)`` (rows outside skipped).

    Rows ``order[gstart[t]:gstart[t + 1]]`` lie in leaf ``gleaf[t]``.
    """
    n = node.size
    leaf = np.empty(n, dtype=np.intp)
    count = np.zeros(n_leaves + 1, dtype=np.intp)
    for r in range(n):
        lf = leaf_of_node[node[r]] if node[r] >= 0 else -1
        leaf[r] = lf
        if lf >= 0:
            count[lf + 1] += 1
    n_groups = 0
    for lf in range(n_leaves):
        if count[lf + 1] > 0:
            n_groups += 1
        count[lf + 1] += count[lf]
    order = np.empty(count[n_leaves], dtype=np.intp)
    pos = count[:n_leaves].copy()
    for r in range(n):
        lf = leaf[r]
        if lf >= 0:
            order[pos[lf]] = r
            pos[lf] += 1
    gstart = np.empty(n_groups + 1, dtype=np.intp)
    gleaf = np.empty(n_groups, dtype=np.intp)
    t = 0
    for lf in range(n_leaves):
        if count[lf + 1] > count[lf]:
            gstart[t] = count[lf]
            gleaf[t] = lf
            t += 1
    gstart[n_groups] = count[n_leaves]
    return order, gstart, gleaf


@nb.njit(cache=True, nogil=True, parallel=True)
def take_rows(a, order):
    """``a[order]`` (a tight gather: the predict loop then reads its rows in sequence)."""
    out = np.empty((order.size, a.shape[1]))
    for p in nb.prange(order.size):
        out[p] = a[order[p]]
    return out


@nb.njit(cache=True, nogil=True, parallel=True)
def put_rows(dst, order, src, ok_dst, ok_src):
    """``dst[order] = src`` and ``ok_dst[order] = ok_src``."""
    for p in nb.prange(order.size):
        dst[order[p]] = src[p]
        ok_dst[order[p]] = ok_src[p]


# exp(x) = 2^k p(r), x = k ln 2 + r, |r| <= ln(2) / 2 (Cody-Waite split of ln 2); p is
# the degree-12 Taylor polynomial: relative error < 5e-16 on [-700, 0] (measured 4.4e-16
# against numpy's exp over [-40, 0]). Written out so that the loop vectorises (libm's
# exp is a scalar call per weight: ~5 ns, a quarter of predict at K = 14,000).
LOG2E = 1.4426950408889634
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
EXP_MIN = -700.0  # exp(-700) ~ 1e-304: still a normal double, 2^k needs no subnormal


@nb.njit(cache=True, nogil=True, fastmath={"contract"})
def _exp_core(w, n, bits):
    """In place ``w[t] = p(r)``, ``bits[t] = `` the bits of ``2^k`` (``w[t] = k ln2 + r``).

    A loop of its own over contiguous arrays (no gather, no reduction) so that it
    vectorises; ``contract`` lets the compiler fuse the polynomial into FMAs (1.8 ns
    per weight measured, libm's exp 4.9 ns).
    """
    for t in range(n):
        x = w[t]
        kf = np.floor(x * LOG2E + 0.5)
        r = (x - kf * LN2_HI) - kf * LN2_LO
        q = 1.0 / 479001600.0
        q = q * r + 1.0 / 39916800.0
        q = q * r + 1.0 / 3628800.0
        q = q * r + 1.0 / 362880.0
        q = q * r + 1.0 / 40320.0
        q = q * r + 1.0 / 5040.0
        q = q * r + 1.0 / 720.0
        q = q * r + 1.0 / 120.0
        q = q * r + 1.0 / 24.0
        q = q * r + 1.0 / 6.0
        q = q * r + 0.5
        q = q * r + 1.0
        w[t] = q * r + 1.0
        bits[t] = (np.int64(kf) + 1023) << 52


@nb.njit(cache=True, nogil=True)
def shifted_exp(lp, kept, n, mx, w, bits):
    """``w[t] = exp(lp[kept[t]] - mx)`` for ``t < n`` (each <= 1); returns their sum.

    ``bits`` is int64 scratch of at least ``n`` entries: ``2^k`` is built from its
    exponent bits (``(k + 1023) << 52``), which vectorises where ``ldexp`` does not.
    """
    for t in range(n):
        w[t] = max(lp[kept[t]] - mx, EXP_MIN)
    _exp_core(w, n, bits)
    scale = bits.view(np.float64)
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    t = 0
    while t + 4 <= n:  # four running sums: no loop-carried chain of additions
        w[t] *= scale[t]
        w[t + 1] *= scale[t + 1]
        w[t + 2] *= scale[t + 2]
        w[t + 3] *= scale[t + 3]
        s0 += w[t]
        s1 += w[t + 1]
        s2 += w[t + 2]
        s3 += w[t + 3]
        t += 4
    while t < n:
        w[t] *= scale[t]
        s0 += w[t]
        t += 1
    return (s0 + s1) + (s2 + s3)


@nb.njit(cache=True, nogil=True, fastmath={"contract"})
def blend(n, kept, wts, ks, w_flat, wacc):
    """``wacc = sum_t wts[t] w_flat[ks[kept[t]]]``, eight rows per pass over ``wacc``.

    Each entry of ``wacc`` is loaded once per eight rows and gets a chain of eight
    fused multiply-adds (``contract``): one vector load, eight FMAs with a memory operand
    and one store per four entries.  Measured against four rows per pass summed as a
    tree of products: 1.6 -> 1.2 us per query for the blend alone (one core, 156 rows
    of 56 at K = 14,000); with the eight-wide :func:`gather`, the whole-process time
    of 200,000-query predicts fell to 0.91-0.95 of before (paired runs at K = 1,687
    and 14,011).
    """
    nw = wacc.size
    for q in range(nw):
        wacc[q] = 0.0
    u = 0
    while u + 8 <= n:
        w0, w1, w2, w3 = wts[u], wts[u + 1], wts[u + 2], wts[u + 3]
        w4, w5, w6, w7 = wts[u + 4], wts[u + 5], wts[u + 6], wts[u + 7]
        r0, r1 = w_flat[ks[kept[u]]], w_flat[ks[kept[u + 1]]]
        r2, r3 = w_flat[ks[kept[u + 2]]], w_flat[ks[kept[u + 3]]]
        r4, r5 = w_flat[ks[kept[u + 4]]], w_flat[ks[kept[u + 5]]]
        r6, r7 = w_flat[ks[kept[u + 6]]], w_flat[ks[kept[u + 7]]]
        for q in range(nw):
            v = wacc[q]
            v += w0 * r0[q]
            v += w1 * r1[q]
            v += w2 * r2[q]
            v += w3 * r3[q]
            v += w4 * r4[q]
            v += w5 * r5[q]
            v += w6 * r6[q]
            v += w7 * r7[q]
            wacc[q] = v
        u += 8
    while u < n:
        w0 = wts[u]
        r0 = w_flat[ks[kept[u]]]
        for q in range(nw):
            wacc[q] += w0 * r0[q]
        u += 1


@nb.njit(cache=True, nogil=True)
def kept_of(lp, h, cut, kept):
    """Indices ``j < h`` with ``lp[j] >= cut`` in ``kept``; returns their count.

    Branch-free (an index is always written, the count advances by the test): about
    15 % of a halo passes, in no predictable pattern, and a branch per entry cost more
    than the rest of the loop (measured 2 ns -> 0.5 ns per entry).
    """
    n = 0
    for j in range(h):
        kept[n] = j
        n += lp[j] >= cut
    return n


@nb.njit(cache=True, nogil=True, parallel=True)
def renumber_halos(indptr, indices, new_id):
    """``new_id[indices]`` as int32, sorted within each halo (ascending addresses)."""
    out = np.empty(indices.size, dtype=np.int32)
    for lf in nb.prange(indptr.size - 1):
        a, b = indptr[lf], indptr[lf + 1]
        seg = np.empty(b - a, dtype=np.int32)
        for j in range(b - a):
            seg[j] = new_id[indices[a + j]]
        seg.sort()
        out[a:b] = seg
    return out


@nb.njit(cache=True, nogil=True, parallel=True)
def predict(g, xs, gstart, gleaf, indptr, indices, upper, delta, packed, upper_tri,
            w_flat, d_t, out, ok):  # fmt: skip
    """Rows ``gstart[t]:gstart[t+1]`` all lie in leaf ``gleaf[t]``.

    ``indices``, ``packed`` and ``w_flat`` are in the layout order of
    :func:`lpalfd.alignment._kernels.predict_layout` (components numbered in k-d
    order, so that a halo's rows lie close together in memory); ``w_flat[k]`` =
    ``[coefs_k | intercepts_k]`` row-major, shape ``(K, d_t (d_s + 1))``.
    """
    d = g.shape[1]
    nw = w_flat.shape[1]
    d_s = nw // d_t - 1
    # the centred form: four queries per pass over the halo (see centred_log_prob4x4)
    centred = centred_form(d, upper_tri)
    hmax = 1
    for j in range(indptr.size - 1):
        hmax = max(hmax, indptr[j + 1] - indptr[j])
    # blocks of leaf groups per parallel task: the scratch buffers (sized for the
    # largest halo) are allocated once per block, not per leaf (large per-leaf
    # allocations cost page faults at ~10 queries per leaf)
    n_tasks = (gleaf.size + LEAVES_PER_TASK - 1) // LEAVES_PER_TASK
    for task in nb.prange(n_tasks):
        par = np.empty((d + d * d + 1, hmax))
        dbuf = np.empty((d, hmax))
        acc = np.empty(hmax)
        lpq = np.empty((4, hmax))
        rows = np.empty(4, dtype=np.intp)
        wacc = np.empty(nw)
        kept = np.empty(hmax, dtype=np.intp)
        wts = np.empty(hmax)
        bits = np.empty(hmax, dtype=np.int64)
        for t in range(task * LEAVES_PER_TASK, min(gleaf.size, (task + 1) * LEAVES_PER_TASK)):
            lf = gleaf[t]
            a, b = indptr[lf], indptr[lf + 1]
            h = b - a
            if h == 0:
                continue
            ks = indices[a:b]
            c = g[gstart[t]]
            gather_leaf(ks, packed, c, centred, par)
            cut_gap = math.log(h) + delta
            r0 = gstart[t]
            while r0 < gstart[t + 1]:
                # the log-densities of up to four rows, then each row on its own
                nr = min(4, gstart[t + 1] - r0)
                for u in range(nr):
                    rows[u] = r0 + u
                rows_log_prob(g, rows, nr, centred, c, h, par, upper_tri, dbuf, acc, lpq)
                for u in range(nr):
                    r = rows[u]
                    lp = lpq[u]
                    mx = row_max(lp, h)
                    if not (mx - LOGP_MARGIN - delta >= upper[lf]):
                        continue  # not certified: the caller computes the row densely
                    # the maps are read in place (not copied per leaf): at ~6 queries
                    # per leaf a copy of the halo's maps cost more than the reads saved
                    n_kept = kept_of(lp, h, mx - cut_gap, kept)
                    s = shifted_exp(lp, kept, n_kept, mx, wts, bits)
                    blend(n_kept, kept, wts, ks, w_flat, wacc)
                    for e in range(d_t):
                        val = wacc[e * (d_s + 1) + d_s]
                        for i in range(d_s):
                            val += wacc[e * (d_s + 1) + i] * xs[r, i]
                        out[r, e] = val / s
                    ok[r] = True
                r0 += nr


@nb.njit(cache=True, nogil=True, parallel=True)
def estep(x, perm, lstart, lstop, indptr, indices, upper, delta, packed, upper_tri, cuts,
          with_stats, stats, ll, labels, best, fail):  # fmt: skip
    d = x.shape[1]
    n_groups = cuts.size - 1
    centred = centred_form(d, upper_tri)
    hmax = 1
    for j in range(indptr.size - 1):
        hmax = max(hmax, indptr[j + 1] - indptr[j])
    for gi in nb.prange(n_groups):
        if with_stats:
            stats[gi, :, :] = 0.0
        # scratch buffers for the largest halo, once per group (not per leaf)
        par = np.empty((d + d * d + 1, hmax))
        dbuf = np.empty((d, hmax))
        acc = np.empty(hmax)
        lpq = np.empty((4, hmax))
        rows = np.empty(4, dtype=np.intp)
        kept = np.empty(hmax, dtype=np.intp)
        wts = np.empty(hmax)
        bits = np.empty(hmax, dtype=np.int64)
        st_leaf = np.zeros((hmax, stats.shape[2]) if with_stats else (1, 1))
        acc_ll = 0.0
        failed = False
        for lf in range(cuts[gi], cuts[gi + 1]):
            if failed:
                break
            a, b = indptr[lf], indptr[lf + 1]
            h = b - a
            if h == 0:
                if lstop[lf] > lstart[lf]:
                    failed = True
                continue
            ks = indices[a:b]
            c = x[perm[lstart[lf]]]
            gather_leaf(ks, packed, c, centred, par)
            cut_gap = math.log(h) + delta
            if with_stats:  # the leaf's statistics, contiguous; added to stats at its end
                st_leaf[:h] = 0.0
            p0 = lstart[lf]
            while p0 < lstop[lf] and not failed:
                # the log-densities of up to four points (as in predict), then each alone
                nr = min(4, lstop[lf] - p0)
                for u in range(nr):
                    rows[u] = perm[p0 + u]
                rows_log_prob(x, rows, nr, centred, c, h, par, upper_tri, dbuf, acc, lpq)
                for u in range(nr):
                    r = rows[u]
                    lp = lpq[u]
                    mx = row_max(lp, h)
                    if not (mx - LOGP_MARGIN - delta >= upper[lf]):
                        failed = True
                        break
                    best[r] = mx
                    n_kept = kept_of(lp, h, mx - cut_gap, kept)
                    s = shifted_exp(lp, kept, n_kept, mx, wts, bits)
                    labels[r] = ks[first_max(lp, kept, n_kept, mx)]  # as numpy's argmax
                    acc_ll += math.log(s) + mx
                    if not with_stats:
                        continue
                    inv = 1.0 / s
                    for t in range(n_kept):
                        w = wts[t] * inv
                        st = st_leaf[kept[t]]
                        st[0] += w
                        col = 1 + d
                        for i in range(d):
                            wx = w * x[r, i]
                            st[1 + i] += wx
                            for i2 in range(i, d):  # upper triangle of x x^T
                                st[col] += wx * x[r, i2]
                                col += 1
                p0 += nr
            if with_stats:
                for j in range(h):
                    stats[gi, ks[j]] += st_leaf[j]
        ll[gi] = acc_ll
        fail[gi] = failed


# ---------------------------------------------------------------------- halo build
@nb.njit(cache=True, nogil=True)
def _box_bound(k, lo, hi, thr, const, means, prec, lam_min, y, r, g):
    """As _sparse.box_upper_bound for one pair (cheap bound first, then descent)."""
    d = means.shape[1]
    rr = 0.0
    for i in range(d):
        m = means[k, i]
        yi = min(max(m, lo[i]), hi[i])
        y[i] = yi
        r[i] = yi - m
        rr += r[i] * r[i]
    cheap = const[k] - 0.5 * lam_min[k] * rr
    if cheap < thr:
        return cheap
    for _ in range(CD_SWEEPS):
        for i in range(d):
            gi = 0.0
            for j in range(d):
                gi += prec[k, i, j] * r[j]
            yi = min(max(y[i] - gi / prec[k, i, i], lo[i]), hi[i])
            r[i] += yi - y[i]
            y[i] = yi
    f = 0.0
    lin = 0.0
    for i in range(d):
        gi = 0.0
        for j in range(d):
            gi += prec[k, i, j] * r[j]
        g[i] = gi
        f += 0.5 * r[i] * gi
        lin += min(gi * (lo[i] - y[i]), gi * (hi[i] - y[i]))
    return const[k] - max(f + lin, 0.0)


@nb.njit(cache=True, nogil=True)
def _log_add(log_a, vals, n):
    if n == 0:
        return log_a
    m = log_a
    for t in range(n):
        if vals[t] > m:
            m = vals[t]
    if m == -np.inf:
        return m
    tot = math.exp(log_a - m)
    for t in range(n):
        tot += math.exp(vals[t] - m)
    return m + math.log(tot) + LOG_ROUND


@nb.njit(cache=True, nogil=True)
def halo_subtree(root, process_root, cand0, up0, stop_depth, dim, left, right, depth,
                 box_lo, box_hi, tau, thr, log_k, const, means, prec, lam_min):  # fmt: skip
    """Halos of the leaves under ``root`` (and of its nodes at ``stop_depth``), depth first.

    Same rules as :func:`._sparse._build_halos`: an inner node keeps the parent's
    candidates whose box bound is ``>= thr`` (``tau - log 2``); a leaf drops those of
    smallest bound while their summed bound (plus the inherited sum) stays within its
    budget ``tau + log K``.  Returns ``(nodes, lengths, indices, uppers)``.
    """
    d = means.shape[1]
    m0 = cand0.size
    levels = int(depth.max()) - int(depth[root]) + 3
    cbuf = np.empty((levels, max(m0, 1)), dtype=np.intp)
    upl = np.empty(levels)
    cnt = np.zeros(levels, dtype=np.intp)
    ub = np.empty(max(m0, 1))
    dropped = np.empty(max(m0, 1))
    y = np.empty(d)
    r = np.empty(d)
    gg = np.empty(d)
    cap = 1024
    out_idx = np.empty(cap, dtype=np.intp)
    n_out = 0
    out_node = np.empty(64, dtype=np.intp)
    out_len = np.empty(64, dtype=np.intp)
    out_up = np.empty(64)
    n_nodes = 0
    stack_node = np.empty(2 * levels + 4, dtype=np.intp)
    stack_lvl = np.empty(2 * levels + 4, dtype=np.intp)
    sp = 0
    if process_root:
        cbuf[0, :m0] = cand0
        cnt[0] = m0
        upl[0] = up0
        stack_node[0] = root
        stack_lvl[0] = 1
        sp = 1
    elif dim[root] >= 0:
        cbuf[1, :m0] = cand0
        cnt[1] = m0
        upl[1] = up0
        stack_node[0] = right[root]
        stack_lvl[0] = 2
        stack_node[1] = left[root]
        stack_lvl[1] = 2
        sp = 2
    while sp > 0:
        sp -= 1
        node = stack_node[sp]
        lv = stack_lvl[sp]
        m = cnt[lv - 1]
        inherited = upl[lv - 1]
        lo = box_lo[node]
        hi = box_hi[node]
        t_node = thr[node]
        for t in range(m):
            ub[t] = _box_bound(cbuf[lv - 1, t], lo, hi, t_node, const, means, prec, lam_min,
                               y, r, gg)  # fmt: skip
        is_leaf = dim[node] < 0
        n_keep = 0
        n_drop = 0
        if is_leaf and m > 0:
            budget = tau[node] + log_k
            order = np.argsort(ub[:m], kind="mergesort")
            cum = math.exp(min(inherited - budget, 1.0))
            n_cut = 0
            for t in range(m):
                cum += math.exp(min(ub[order[t]] - budget, 1.0))
                if cum <= 1.0 - 1e-9:
                    n_cut += 1
                else:
                    break
            keep = np.ones(m, dtype=np.bool_)
            for t in range(n_cut):
                keep[order[t]] = False
            for t in range(m):
                if keep[t]:
                    cbuf[lv, n_keep] = cbuf[lv - 1, t]
                    n_keep += 1
                else:
                    dropped[n_drop] = ub[t]
                    n_drop += 1
        else:
            for t in range(m):
                if ub[t] >= t_node:
                    cbuf[lv, n_keep] = cbuf[lv - 1, t]
                    n_keep += 1
                else:
                    dropped[n_drop] = ub[t]
                    n_drop += 1
        cnt[lv] = n_keep
        upl[lv] = _log_add(inherited, dropped, n_drop)
        if is_leaf or depth[node] == stop_depth:
            while n_out + n_keep > cap:
                cap *= 2
                grown = np.empty(cap, dtype=np.intp)
                grown[:n_out] = out_idx[:n_out]
                out_idx = grown
            out_idx[n_out : n_out + n_keep] = cbuf[lv, :n_keep]
            n_out += n_keep
            if n_nodes == out_node.size:
                on = np.empty(2 * n_nodes, dtype=np.intp)
                on[:n_nodes] = out_node
                out_node = on
                ol = np.empty(2 * n_nodes, dtype=np.intp)
                ol[:n_nodes] = out_len
                out_len = ol
                ou = np.empty(2 * n_nodes)
                ou[:n_nodes] = out_up
                out_up = ou
            out_node[n_nodes] = node
            out_len[n_nodes] = n_keep
            out_up[n_nodes] = upl[lv]
            n_nodes += 1
            continue
        stack_node[sp] = right[node]
        stack_lvl[sp] = lv + 1
        stack_node[sp + 1] = left[node]
        stack_lvl[sp + 1] = lv + 1
        sp += 2
    return out_node[:n_nodes], out_len[:n_nodes], out_idx[:n_out].copy(), out_up[:n_nodes]


# ---------------------------------------------------------------------- initEM
@nb.njit(cache=True, nogil=True)
def _sq(c):
    s = 0.0
    for i in range(c.size):
        s += c[i] * c[i]
    return s


@nb.njit(cache=True, nogil=True)
def _row_sq_dist(xc, r, c):
    """``||xc[r] - xc[c]||^2`` (summed in coordinate order, as numpy's row sums)."""
    s = 0.0
    for i in range(xc.shape[1]):
        t = xc[r, i] - xc[c, i]
        s += t * t
    return s


@nb.njit(cache=True, nogil=True)
def two_means_start(x, i0):
    """Centred ``x``, squared distances to the first seed ``xc[i0]`` and their sum."""
    n, d = x.shape
    mean = np.zeros(d)
    for r in range(n):
        for i in range(d):
            mean[i] += x[r, i]
    for i in range(d):
        mean[i] /= n
    xc = np.empty((n, d))
    for r in range(n):
        for i in range(d):
            xc[r, i] = x[r, i] - mean[i]
    d0 = np.empty(n)
    pot = 0.0
    for r in range(n):
        s = _row_sq_dist(xc, r, i0)
        d0[r] = s
        pot += s
    return xc, d0, pot


@nb.njit(cache=True, nogil=True)
def two_means_finish(xc, d0, pot, i0, u, max_iter, tol):
    """k-means++ second seed (2 local trials drawn as ``u``) and Lloyd iterations.

    The arithmetic of :func:`lpalfd.alignment._gmm.two_means` step by step (greedy
    seeding, the ``2 x.(c1 - c0) > |c1|^2 - |c0|^2`` test, the centre-shift stop).
    """
    n, d = xc.shape
    csum = np.cumsum(d0)
    best_c = -1
    best_pot = np.inf
    for t in range(2):
        c = np.searchsorted(csum, u[t] * pot)
        c = min(c, n - 1)
        s = 0.0
        for r in range(n):
            s += min(d0[r], _row_sq_dist(xc, r, c))
        if s < best_pot:
            best_pot = s
            best_c = c
    var_mean = 0.0
    for i in range(d):
        m = 0.0
        for r in range(n):
            m += xc[r, i]
        m /= n
        v = 0.0
        for r in range(n):
            q = xc[r, i] - m
            v += q * q
        var_mean += v / n
    thr = tol * (var_mean / d)
    c0 = xc[i0].copy()
    c1 = xc[best_c].copy()
    labels = np.zeros(n, dtype=np.bool_)
    new = np.empty(n, dtype=np.bool_)
    tot = np.zeros(d)
    for r in range(n):
        for i in range(d):
            tot[i] += xc[r, i]
    s1 = np.empty(d)
    for it in range(max_iter):
        rhs = _sq(c1) - _sq(c0)
        same = True
        n1 = 0
        for r in range(n):
            lhs = 0.0
            for i in range(d):
                lhs += xc[r, i] * (c1[i] - c0[i])
            b = 2.0 * lhs > rhs
            new[r] = b
            if b != labels[r]:
                same = False
            if b:
                n1 += 1
        if it > 0 and same:
            break
        labels[:] = new
        if n1 == 0 or n1 == n:
            break
        s1[:] = 0.0
        for r in range(n):
            if labels[r]:
                for i in range(d):
                    s1[i] += xc[r, i]
        shift = 0.0
        for i in range(d):
            a0 = (tot[i] - s1[i]) / (n - n1)
            a1 = s1[i] / n1
            shift += (a0 - c0[i]) ** 2 + (a1 - c1[i]) ** 2
            c0[i] = a0
            c1[i] = a1
        if shift <= thr:
            rhs = _sq(c1) - _sq(c0)
            for r in range(n):
                lhs = 0.0
                for i in range(d):
                    lhs += xc[r, i] * (c1[i] - c0[i])
                labels[r] = 2.0 * lhs > rhs
            break
    return labels.astype(np.intp)


@nb.njit(cache=True, nogil=True)
def cluster_sq_residual(xs, xt, idx, reg):
    """Sum of squared residuals of Algorithm 2's map fitted on the rows ``idx``.

    The eigenbasis rotations of Eqs. (6)-(7) are orthogonal, so the map's residuals
    equal those of ``xt_c ~ xs_c C_ss^+ C_st`` in the original coordinates (centred
    rows, ``C`` the covariances), with the pseudo-inverse and ridge of
    :func:`lpalfd.alignment.procrustes.fit_linear_map` applied to ``C_ss``'s
    eigenvalues: one ``(d_s x d_s)`` eigendecomposition per cluster.
    """
    n = idx.size
    d_s, d_t = xs.shape[1], xt.shape[1]
    ms = np.zeros(d_s)
    mt = np.zeros(d_t)
    for p in range(n):
        r = idx[p]
        for i in range(d_s):
            ms[i] += xs[r, i]
        for i in range(d_t):
            mt[i] += xt[r, i]
    ms /= n
    mt /= n
    zs = np.empty((n, d_s))
    zt = np.empty((n, d_t))
    for p in range(n):
        r = idx[p]
        for i in range(d_s):
            zs[p, i] = xs[r, i] - ms[i]
        for i in range(d_t):
            zt[p, i] = xt[r, i] - mt[i]
    css = zs.T @ zs / n
    cts = zt.T @ zs / n
    lam, vecs = np.linalg.eigh(css)
    lam_max = lam[-1] if lam.size else 0.0
    inv = np.zeros(d_s)
    if lam_max > 0.0:
        rcond = max(d_s, d_t) * np.finfo(np.float64).eps
        for i in range(d_s):
            if lam[i] > rcond * lam_max:
                inv[i] = 1.0 / (lam[i] + reg * lam_max)
    pinv = (vecs * inv) @ vecs.T
    coef = cts @ pinv
    res = zs @ coef.T - zt
    sq = 0.0
    for p in range(n):
        for i in range(d_t):
            sq += res[p, i] * res[p, i]
    return sq
