"""The quadratic-form log-densities' entry-wise check (``_gmm.repair_log_prob``) and the
dense fit's relabelling when it drops components: the fast paths equal the exact forms."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.alignment import _gmm
from lpalfd.alignment.lpa import LocalProcrustesAnalysis


def _thin_mixture(seed: int, k: int = 40, d: int = 7, n: int = 3000):
    """A 7-D mixture as the pose LPA's: means over +-1 rad, a third of the components
    thin in one direction down to the reg_covar floor (variance 1e-6), points about
    them; centred as fit_em centres its data."""
    rng = np.random.default_rng(seed)
    means = rng.uniform(-1.0, 1.0, size=(k, d))
    covs = np.empty((k, d, d))
    for j in range(k):
        q, _ = np.linalg.qr(rng.normal(size=(d, d)))
        var = rng.uniform(0.005, 0.05, size=d)
        if j % 3 == 0:
            var[0] = 1e-6
        covs[j] = (q * var) @ q.T
    prec_chol = _gmm.precision_cholesky(covs)
    weights = rng.dirichlet(np.ones(k))
    lab = rng.choice(k, size=n, p=weights)
    chol = np.linalg.cholesky(covs)
    x = means[lab] + np.einsum("nij,nj->ni", chol[lab], rng.normal(size=(n, d)))
    c = x.mean(axis=0)
    return x - c, np.log(weights), means - c, prec_chol


@pytest.mark.parametrize("seed", [0, 1])
def test_repaired_fast_log_prob_equals_the_direct_form_with_thin_components(seed) -> None:
    x, log_w, mu, pc = _thin_mixture(seed)
    qf = _gmm.quadratic_form(log_w, mu, pc, np.zeros(x.shape[1]))
    phi = _gmm.quadratic_features(x, qf.centre)
    exact = _gmm.log_gaussians(x, mu, pc) + log_w
    # the per-row majorant fails on most rows here (the case this check is for) ...
    major = _gmm.quadratic_error_bound(phi, qf)
    assert np.mean(major > _gmm.FAST_LOGP_TOL) > 0.5
    # ... the entry-wise bound is never above it and bounds the actual error
    entry = _gmm.quadratic_entry_bound(phi, qf)
    fast = phi @ qf.coef
    assert np.all(entry.max(axis=1) <= major)
    assert np.all(np.abs(fast - exact) <= entry)
    lp = fast.copy()
    far = _gmm.repair_log_prob(lp, phi, qf, x, mu, pc, log_w)
    assert far.size == 0
    err = np.abs(lp - exact)
    print(f"max |repaired - direct| {err.max():.2e}; entries recomputed "
          f"{np.mean(lp != fast):.1%}")  # fmt: skip
    assert err.max() <= _gmm.FAST_LOGP_TOL
    # every entry whose own bound fails is the direct form's, the others stay fast
    fails = entry > _gmm.FAST_LOGP_TOL
    assert np.array_equal(lp[fails], exact[fails])
    assert np.any(fails) and not np.all(fails)
    # rows whose entries all pass are not reported as failing
    assert np.array_equal(_gmm.quadratic_bound_fails(phi, qf), np.any(fails, axis=1))


def test_repair_reports_the_rows_that_overflow_even_the_direct_form() -> None:
    x, log_w, mu, pc = _thin_mixture(3, k=6, n=50)
    x = np.vstack([x, np.full((2, x.shape[1]), 1e200)])
    qf = _gmm.quadratic_form(log_w, mu, pc, np.zeros(x.shape[1]))
    with np.errstate(over="ignore", invalid="ignore"):
        phi = _gmm.quadratic_features(x, qf.centre)
        lp = phi @ qf.coef
        far = _gmm.repair_log_prob(lp, phi, qf, x, mu, pc, log_w)
    assert far.tolist() == [50, 51]
    np.testing.assert_allclose(lp[:50], _gmm.log_gaussians(x[:50], mu, pc) + log_w, atol=1e-8)


def test_dropping_components_relabels_as_a_pass_over_all_rows(monkeypatch) -> None:
    """The dense fit drops too-small clusters one at a time; relabelling only the rows of
    the dropped one (and near ties) gives the labels of a full pass after every drop."""
    from lpalfd.alignment import lpa as lpa_mod

    x, _, _, _ = _thin_mixture(4, k=30, n=1500)
    y = np.hstack([np.sin(x), x[:, :3] ** 2])
    kw = {"n_joints": 7, "random_state": 0, "algorithm": "dense", "n_min": 15}
    fast = LocalProcrustesAnalysis(**kw).fit(x, y)
    monkeypatch.setattr(lpa_mod, "_RELABEL_GAP", np.inf)  # every row, every drop
    full = LocalProcrustesAnalysis(**kw).fit(x, y)
    assert fast.init_n_components_ > fast.n_components_  # components were dropped
    np.testing.assert_array_equal(fast.labels_, full.labels_)
    np.testing.assert_array_equal(fast.predict(x), full.predict(x))
