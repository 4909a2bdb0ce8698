"""initEM's compiled 2-means (issue 15) against its numpy formulation (the oracle)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.alignment import _gmm


def two_means_numpy(x, rng, max_iter=300, tol=1e-4):
    """The numpy 2-means initEM used before the compiled loops (same random draws)."""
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
    a = _gmm.two_means(x, np.random.default_rng(seed + 1))
    b = two_means_numpy(x, np.random.default_rng(seed + 1))
    np.testing.assert_array_equal(a, b)
    # the same random stream is consumed (initEM's later splits depend on it)
    r1, r2 = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    _gmm.two_means(x, r1)
    two_means_numpy(x, r2)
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
