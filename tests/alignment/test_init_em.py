"""initEM's compiled loops (issue 15) against the numpy formulation (the oracle)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.alignment import _gmm


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 400),
    d=st.integers(1, 7),
    dup=st.booleans(),
)
def test_compiled_two_means_equals_the_numpy_formulation(seed, n, d, dup) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d)) * rng.uniform(0.01, 3.0, size=d)
    if dup:  # duplicates (one half may stay empty) and a constant column
        x[: n // 2] = x[0]
        x[:, 0] = 1.5
    a = _gmm.two_means(x, np.random.default_rng(seed + 1), compiled=True)
    b = _gmm.two_means(x, np.random.default_rng(seed + 1), compiled=False)
    np.testing.assert_array_equal(a, b)
    # the same random stream is consumed (initEM's later splits depend on it)
    r1, r2 = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    _gmm.two_means(x, r1, compiled=True)
    _gmm.two_means(x, r2, compiled=False)
    assert r1.random() == r2.random()


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 200),
    d_s=st.integers(1, 7),
    d_t=st.integers(1, 7),
    rank_deficient=st.booleans(),
)
def test_compiled_cluster_error_equals_algorithm_2(seed, n, d_s, d_t, rank_deficient) -> None:
    """initEM's compiled c_k equals the residual of fit_linear_map (Algorithm 2)."""
    from lpalfd.alignment import _kernels
    from lpalfd.alignment.procrustes import fit_linear_map

    rng = np.random.default_rng(seed)
    xs = rng.normal(size=(n + 10, d_s))
    if rank_deficient:
        xs[:, -1] = xs[:, 0]
    xt = np.tanh(xs @ rng.normal(size=(d_s, d_t))) + 0.01 * rng.normal(size=(n + 10, d_t))
    idx = np.sort(rng.choice(n + 10, size=n, replace=False)).astype(np.intp)
    m = fit_linear_map(xs[idx], xt[idx], 1e-12)
    ref = float(np.sum((m.transfer(xs[idx]) - xt[idx]) ** 2))
    got = _kernels._jit().cluster_sq_residual(xs, xt, idx, 1e-12)
    assert abs(got - ref) <= 1e-9 * max(ref, 1.0)


def test_compiled_init_em_gives_the_same_clusters(monkeypatch) -> None:
    """Large N runs initEM compiled: the very clusters of the numpy run."""
    from lpalfd.alignment import LocalProcrustesAnalysis
    from lpalfd.alignment import lpa as lpa_mod

    rng = np.random.default_rng(4)
    q = rng.uniform(-1.5, 1.5, size=(3000, 3))
    xs = np.hstack([q, np.cos(q[:, :1]) + np.sin(q[:, 1:2])])
    xt = np.hstack([q + 0.3 * np.sin(2 * q), np.cos(q[:, 1:2]) * q[:, :1]])
    est = LocalProcrustesAnalysis(n_joints=3, n_min=10)
    est._check_params()
    out = []
    for min_n in (0, 10**9):  # compiled, numpy
        monkeypatch.setattr(lpa_mod, "_KERNEL_MIN_N", min_n)
        g = np.ascontiguousarray(xs[:, :3])
        out.append(est._init_em(xs, xt, g, np.random.default_rng(7), 300))
    assert out[0].max() > 20  # it did split
    np.testing.assert_array_equal(out[0], out[1])
