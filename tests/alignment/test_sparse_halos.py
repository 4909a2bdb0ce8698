"""Certified halos of the sparse responsibilities (lpalfd.alignment._sparse, issue 15)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.alignment import _sparse


def _random_gmm(
    rng: np.random.Generator, k: int, d: int, scale: float = 0.3, triangular: bool = False
):
    """``triangular``: the factors' rounding-level entries below the diagonal set to
    zero, as in a fitted model (the kernels then take their upper-triangular paths)."""
    means = rng.uniform(-1.0, 1.0, size=(k, d))
    a = rng.normal(size=(k, d, d)) * rng.uniform(0.02, scale, size=(k, 1, 1))
    cov = a @ np.swapaxes(a, 1, 2) + 1e-3 * np.eye(d)
    chol = np.linalg.cholesky(cov)
    prec_chol = np.swapaxes(np.linalg.inv(chol), 1, 2)  # P = L L^T
    if triangular:
        prec_chol = np.triu(prec_chol)
    w = rng.dirichlet(np.ones(k))
    return _sparse.Components.from_gmm(np.log(w), means, np.ascontiguousarray(prec_chol))


@settings(max_examples=10, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    tol=st.sampled_from([1e-12, 1e-6, 1e-2]),
    leaf=st.sampled_from([8, 32, 128]),
)
def test_left_out_mass_is_bounded_for_every_training_point(seed: int, tol: float, leaf: int):
    """Sum over left-out components of exp(lp) <= exp(U(leaf)) <= tol * total weight."""
    rng = np.random.default_rng(seed)
    k, d = 40, 3
    comp = _random_gmm(rng, k, d)
    x = rng.uniform(-1.2, 1.2, size=(600, d))
    index = _sparse.TrainIndex.build(x, leaf)
    labels, _best, _, halos = _sparse.assign(index, comp, x, np.zeros(600, np.intp), tol)
    full = comp.log_prob(x, np.arange(k))
    np.testing.assert_array_equal(labels, np.argmax(full, axis=1))  # exact argmax
    li = halos.leaf_of_node[index.leaf_of_row]
    for leaf_i in np.unique(li):
        rows = np.flatnonzero(li == leaf_i)
        out = np.setdiff1d(np.arange(k), halos.comps(leaf_i))
        mass = np.exp(full[np.ix_(rows, out)]).sum(axis=1)
        assert np.all(mass <= np.exp(halos.upper[leaf_i]) * (1 + 1e-9))
        total = np.exp(full[rows]).sum(axis=1)
        assert np.all(mass <= tol * total * (1 + 1e-6))


def test_leaf_drops_smallest_bounds_within_budget() -> None:
    ub = np.log(np.array([0.5, 0.1, 0.2, 10.0, 0.05]))
    keep = _sparse._leaf_keep(ub, np.log(0.3), 0.0)  # budget 1, inherited 0.3
    # 0.05 + 0.1 + 0.2 = 0.35 fits (0.65 <= 1); adding 0.5 would not
    np.testing.assert_array_equal(keep, [True, False, False, True, False])
    assert _sparse._leaf_keep(ub, -np.inf, -10.0).all()  # tiny budget: keep everything


def test_halos_are_local_for_narrow_components() -> None:
    rng = np.random.default_rng(3)
    k = 200
    comp = _random_gmm(rng, k, 2, scale=0.05)
    # points drawn from the mixture (a fitted GMM covers its training points)
    lab = rng.choice(k, size=4000, p=np.exp(comp.const) / np.exp(comp.const).sum())
    z = rng.normal(size=(4000, 2))
    x = comp.means[lab] + np.einsum("nd,nde->ne", z, np.linalg.inv(comp.prec_chol[lab]))
    index = _sparse.TrainIndex.build(x, 32)
    halos = _sparse.assign(index, comp, x, np.zeros(4000, np.intp), 1e-12)[3]
    assert np.median(np.diff(halos.indptr)) < k


# ------------------------------------------------------------ compiled kernels (_kernels)
@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    tol=st.sampled_from([1e-12, 1e-6, 1e-2]),
    leaf=st.sampled_from([4, 16, 64]),
    d=st.sampled_from([2, 4, 5]),
    slack=st.sampled_from([0.0, 10.0]),
    cells=st.booleans(),
)
def test_compiled_halos_equal_the_numpy_reference(seed, tol, leaf, d, slack, cells) -> None:
    """The depth-first numba build gives the very halos of the breadth-first numpy one."""
    rng = np.random.default_rng(seed)
    comp = _random_gmm(rng, 60, d)
    x = rng.uniform(-1.2, 1.2, size=(700, d))
    index = _sparse.TrainIndex.build(x, leaf)
    lower = _sparse.own_log_prob(comp, x, rng.integers(0, 60, size=700))
    boxes = None if cells else index.boxes
    ref = _sparse.build_halos(index.part, comp, lower, tol, slack, boxes, compiled=False)
    new = _sparse.build_halos(index.part, comp, lower, tol, slack, boxes)
    np.testing.assert_array_equal(new.leaf_ids, ref.leaf_ids)
    np.testing.assert_array_equal(new.indptr, ref.indptr)
    np.testing.assert_array_equal(new.indices, ref.indices)
    np.testing.assert_allclose(new.upper, ref.upper, rtol=0, atol=1e-12)


@settings(max_examples=16, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    tol=st.sampled_from([1e-12, 1e-4]),
    d=st.sampled_from([3, 4]),
    triangular=st.booleans(),
    leaf=st.sampled_from([6, 16]),
)
def test_compiled_estep_matches_dense_statistics(
    seed: int, tol: float, d: int, triangular: bool, leaf: int
) -> None:
    """Sparse E-step statistics vs the dense ones: the left-out weight is <= 2 tol per point
    (d = 4 with triangular factors: the centred form, four points per pass and the rest
    of a leaf one by one)."""
    from lpalfd.alignment import _kernels

    rng = np.random.default_rng(seed)
    k = 50
    comp = _random_gmm(rng, k, d, triangular=triangular)
    x = rng.uniform(-1.2, 1.2, size=(800, d))
    index = _sparse.TrainIndex.build(x, leaf)
    full = comp.log_prob(x, np.arange(k))
    halos = _sparse.build_halos(index.part, comp, full.max(axis=1), tol, boxes=index.boxes)
    stats, ll, labels, best = _kernels.estep(index.part, halos, comp, x, 3)
    resp = np.exp(full - full.max(axis=1, keepdims=True))
    resp /= resp.sum(axis=1, keepdims=True)
    feats = np.hstack([np.ones((800, 1)), x, (x[:, :, None] * x[:, None, :]).reshape(800, -1)])
    dense = resp.T @ feats
    # each point's responsibilities move by <= 4 tol in total (2 tol left out, renormalised)
    bound = 4 * tol * np.abs(feats).max(axis=0) * 800 + 1e-9
    assert np.all(np.abs(stats - dense) <= bound)
    np.testing.assert_array_equal(labels, np.argmax(full, axis=1))
    np.testing.assert_allclose(best, full.max(axis=1), rtol=0, atol=1e-9)
    dense_ll = float(np.sum(np.log(np.exp(full - full.max(1, keepdims=True)).sum(1)) + full.max(1)))
    assert abs(ll - dense_ll) <= 800 * 2 * tol + 1e-8
    # the same statistics whatever the thread count (fixed groups, summed in order)
    import numba

    n_threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        again = _kernels.estep(index.part, halos, comp, x, 3)
    finally:
        numba.set_num_threads(n_threads)
    np.testing.assert_array_equal(again[0], stats)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    leaf=st.sampled_from([1, 8, 64]),
    m=st.sampled_from([0, 1, 13, 300, 4096 + 5, 9001]),
)
def test_compiled_route_equals_the_partition_route(seed: int, leaf: int, m: int) -> None:
    """The compiled route (eight rows descending together, tasks of 4,096 rows) gives
    the partition's leaves, for any number of rows (partial lanes and tasks)."""
    from lpalfd.alignment import _kernels

    rng = np.random.default_rng(seed)
    x = rng.normal(size=(500, 3))
    part = _sparse.build_partition(x, leaf)
    q = np.vstack([x, rng.normal(scale=2.0, size=(m, 3))])  # some outside the root box
    q = q[rng.permutation(q.shape[0])]
    np.testing.assert_array_equal(_kernels.route(part, q), part.route(q))
    np.testing.assert_array_equal(_kernels.route(part, q[:0]), part.route(q[:0]))


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    n=st.integers(0, 300),
    low=st.sampled_from([-40.0, -700.0, -1e4]),
)
def test_compiled_exp_weights_match_numpy(seed: int, n: int, low: float) -> None:
    """predict's polynomial exp: exp(lp - max) within 1e-15 of numpy's (relative), the
    sum likewise; below exp(-700) a weight is clamped to ~1e-304 (nothing to blend)."""
    from lpalfd.alignment import _kernels

    kern = _kernels._jit()
    rng = np.random.default_rng(seed)
    lp = rng.uniform(low, 0.0, size=n + 5) + rng.normal(scale=50.0)
    kept = np.sort(rng.choice(lp.size, size=n, replace=False)).astype(np.intp)
    mx = float(lp.max())
    w = np.full(lp.size, np.nan)
    bits = np.zeros(lp.size, dtype=np.int64)
    s = kern.shifted_exp(lp, kept, n, mx, w, bits)
    ref = np.exp(np.maximum(lp[kept] - mx, -700.0))
    np.testing.assert_allclose(w[:n], ref, rtol=1e-15, atol=0)
    assert s == pytest.approx(ref.sum(), rel=1e-15, abs=0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), h=st.integers(0, 40), nw=st.sampled_from([3, 8, 56]))
def test_compiled_gather_and_blend_match_numpy(seed: int, h: int, nw: int) -> None:
    """predict's gather is the transpose of the halo's packed rows, and its blend the
    weighted sum of the kept maps (to rounding), for halo and kept sizes on both sides
    of the kernels' eight-wide passes, with the unused scratch left alone."""
    from lpalfd.alignment import _kernels

    kern = _kernels._jit()
    rng = np.random.default_rng(seed)
    k = 50
    packed = rng.normal(size=(k, 21))
    ks = rng.choice(k, size=h, replace=False).astype(np.int32)
    par = np.full((21, h + 3), np.nan)
    kern.gather(ks, packed, par)
    np.testing.assert_array_equal(par[:, :h], packed[ks].T)
    assert np.all(np.isnan(par[:, h:]))
    w_flat = rng.normal(size=(k, nw))
    n = int(rng.integers(0, h + 1))
    kept = np.sort(rng.choice(h, size=n, replace=False)).astype(np.intp)
    wts = rng.uniform(0.0, 1.0, size=h + 2)
    wacc = np.full(nw, np.nan)
    kern.blend(n, kept, wts, ks, w_flat, wacc)
    ref = wts[:n] @ w_flat[ks[kept]] if n else np.zeros(nw)
    np.testing.assert_allclose(wacc, ref, rtol=0, atol=1e-13)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), d=st.sampled_from([3, 4]), tol=st.sampled_from([1e-12, 1e-3]))
def test_predict_layout_renumbers_without_changing_predictions(seed, d, tol) -> None:
    """The kernel's layout (components in k-d order, halos renumbered and sorted) gives
    the predictions of the identity layout (to rounding: the blend's order changes)."""
    from lpalfd.alignment import _kernels

    rng = np.random.default_rng(seed)
    k, d_t = 60, 2
    comp = _random_gmm(rng, k, d)
    x = rng.uniform(-1.2, 1.2, size=(900, d))
    part = _sparse.build_partition(x, 16)
    full = comp.log_prob(x, np.arange(k))
    halos = _sparse.build_halos(part, comp, full.max(axis=1), tol, 10.0)
    w_flat = rng.normal(size=(k, d_t * (d + 1)))
    lay = _kernels.predict_layout(part, halos, comp, w_flat)
    assert lay.indices.dtype == np.int32
    ident = _kernels.PredictLayout(
        halos.indices.astype(np.int32),
        _kernels.pack_components(comp),
        w_flat,
        _kernels._upper_tri(comp.prec_chol),
    )
    for a, b in zip(halos.indptr[:-1], halos.indptr[1:], strict=True):
        seg = lay.indices[a:b]
        assert np.all(np.diff(seg) > 0)  # sorted, no repeats
        # the same components: their packed rows and maps match as sets
        np.testing.assert_array_equal(
            np.sort(lay.w_flat[seg][:, 0]), np.sort(w_flat[halos.indices[a:b]][:, 0])
        )
    q = rng.uniform(-1.3, 1.3, size=(700, d))
    xs = rng.normal(size=(700, d))  # the maps' inputs (here not the GMM's columns)
    out, ok = _kernels.predict(part, halos, lay, q, xs, d_t)
    ref, ok_ref = _kernels.predict(part, halos, ident, q, xs, d_t)
    np.testing.assert_array_equal(ok, ok_ref)
    assert ok.mean() > 0.5
    np.testing.assert_allclose(out[ok], ref[ok], rtol=1e-12, atol=1e-13)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), h=st.integers(0, 40), spread=st.sampled_from([0.01, 0.3, 3.0]))
def test_centred_log_densities_match_the_direct_form(seed: int, h: int, spread: float) -> None:
    """predict's centred form for d = 4 (``L^T (x - c) - L^T (mu - c)``, four rows per
    pass) gives the direct form's log-densities to rounding, the four-row pass the
    one-row values bitwise, for points near and far from the centre ``c``."""
    from lpalfd.alignment import _kernels

    kern = _kernels._jit()
    rng = np.random.default_rng(seed)
    k = 50
    comp = _random_gmm(rng, k, 4, scale=0.05, triangular=True)
    packed = _kernels.pack_components(comp)
    ks = rng.choice(k, size=h, replace=False).astype(np.int32)
    g = rng.uniform(-1.0, 1.0, size=4) + rng.normal(scale=spread, size=(6, 4))
    c = g[0].copy()
    direct = np.full((21, h + 1), np.nan)
    kern.gather(ks, packed, direct)
    par = np.full((21, h + 1), np.nan)
    kern.gather_centred4(ks, packed, c, par)
    scratch = np.empty((4, h + 1)), np.empty(h + 1)
    four = np.full((4, h + 1), np.nan)
    kern.centred_log_prob4x4(g, 1, 2, 3, 4, c, h, par, four)
    for r in range(6):
        ref = np.full(h + 1, np.nan)
        kern.leaf_log_prob(g[r], h, direct, True, scratch[0], scratch[1], ref)
        np.testing.assert_allclose(ref[:h], comp.log_prob(g[r : r + 1], ks)[0], rtol=1e-12)
        one = np.full(h + 1, np.nan)
        kern.centred_log_prob4(g, r, c, h, par, one)
        # rounding of both forms: u |L| (|x - mu| + |x - c| + |mu - c|) |y| per entry
        np.testing.assert_allclose(one[:h], ref[:h], rtol=1e-11, atol=1e-9)
        assert np.isnan(one[h])
        if 1 <= r <= 4:
            np.testing.assert_array_equal(four[r - 1, :h], one[:h])


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16), d=st.sampled_from([3, 4]), triangular=st.booleans())
def test_compiled_predict_equals_the_exact_blend(seed: int, d: int, triangular: bool) -> None:
    """The kernel's certified rows are the exact responsibility-weighted blend of the
    maps (all K components), within its bound plus rounding; d = 4 with triangular
    factors takes the centred form (four rows per pass and the rest one by one), the
    others the direct one."""
    from lpalfd.alignment import _kernels

    rng = np.random.default_rng(seed)
    k, d_t = 60, 2
    comp = _random_gmm(rng, k, d, triangular=triangular)
    assert _kernels._upper_tri(comp.prec_chol) == triangular
    x = rng.uniform(-1.2, 1.2, size=(900, d))
    part = _sparse.build_partition(x, 16)
    full = comp.log_prob(x, np.arange(k))
    halos = _sparse.build_halos(part, comp, full.max(axis=1), 1e-12, 10.0)
    w_flat = rng.normal(size=(k, d_t * (d + 1)))
    lay = _kernels.predict_layout(part, halos, comp, w_flat)
    q = rng.uniform(-1.3, 1.3, size=(700, d))
    xs = rng.normal(size=(700, d))
    out, ok = _kernels.predict(part, halos, lay, q, xs, d_t)
    assert ok.mean() > 0.5
    lp = comp.log_prob(q, np.arange(k))
    r = np.exp(lp - lp.max(axis=1, keepdims=True))
    r /= r.sum(axis=1, keepdims=True)
    maps = w_flat.reshape(k, d_t, d + 1)
    f = np.einsum("ked,nd->nke", maps[:, :, :d], xs) + maps[:, :, d][None]
    exact = np.einsum("nk,nke->ne", r, f)
    np.testing.assert_allclose(out[ok], exact[ok], rtol=0, atol=1e-11)
