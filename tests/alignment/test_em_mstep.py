"""The M-step shared by the dense and the sparse EM (``_gmm._m_step``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.alignment import _gmm


def _stats(seed: int, n: int, k: int, d: int):
    rng = np.random.default_rng(seed)
    xc = rng.normal(size=(n, d)) * rng.uniform(0.1, 2.0, size=d)
    r = rng.random((n, k)) ** 3
    r /= r.sum(axis=1, keepdims=True)
    xx = (xc[:, :, None] * xc[:, None, :]).reshape(n, d * d)
    return xc, r, r.sum(axis=0), r.T @ xc, r.T @ xx


def _two_pass(xc, r, nk, reg):
    mu = (r.T @ xc) / nk[:, None]
    cov = np.stack(
        [((r[:, j, None] * (xc - mu[j])).T @ (xc - mu[j])) / nk[j] for j in range(nk.size)]
    )
    return mu, cov + reg * np.eye(xc.shape[1])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 6), d=st.integers(1, 5))
def test_m_step_equals_the_two_pass_formulas(seed: int, k: int, d: int) -> None:
    xc, r, nk, s1, s2 = _stats(seed, 200, k, d)

    def never(j: int) -> np.ndarray:
        raise AssertionError(f"component {j} recomputed although positive definite")

    weights, means, cov, prec_chol = _gmm._m_step(xc, nk, s1, s2, 1e-6, never)
    nk_eps = nk + 10 * np.finfo(np.float64).eps
    mu, exact = _two_pass(xc, r, nk_eps, 1e-6)
    np.testing.assert_allclose(weights, nk_eps / nk_eps.sum(), rtol=1e-14)
    np.testing.assert_allclose(means, mu, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cov, exact, rtol=1e-9, atol=1e-12)
    # the precisions' factors: L L^T = inv(cov), L upper triangular
    prec = prec_chol @ np.swapaxes(prec_chol, 1, 2)
    np.testing.assert_allclose(prec @ cov, np.broadcast_to(np.eye(d), cov.shape), atol=1e-8)
    assert np.all(np.tril(prec_chol, -1) == 0.0)


@pytest.mark.parametrize("bad", [0, 2])
def test_m_step_recomputes_only_the_indefinite_component(bad: int) -> None:
    """A component whose covariance from the moments is not positive definite (here its
    second moments zeroed) is recomputed by the two-pass formula from the
    responsibilities ``resp_of`` gives, and only that one."""
    xc, r, nk, s1, s2 = _stats(7, 300, 3, 3)
    s2 = s2.copy()
    s2[bad] = 0.0  # cov = -mu mu^T + reg: indefinite
    asked: list[int] = []

    def resp_of(j: int) -> np.ndarray:
        asked.append(j)
        return r[:, j]

    _, _, cov, prec_chol = _gmm._m_step(xc, nk, s1, s2, 1e-6, resp_of)
    assert asked == [bad]
    nk_eps = nk + 10 * np.finfo(np.float64).eps
    _, exact = _two_pass(xc, r, nk_eps, 1e-6)
    np.testing.assert_allclose(cov[bad], exact[bad], rtol=1e-12, atol=1e-14)
    assert np.all(np.isfinite(prec_chol))
