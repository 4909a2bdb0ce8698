"""Local Procrustes Analysis (Algorithms 1 and 4, Eqs. 3-5 and 10-12)."""

from __future__ import annotations

import inspect
import re
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import GridSearchCV, KFold, cross_val_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from lpalfd import LocalProcrustesAnalysis, ProcrustesAnalysis
from lpalfd.exceptions import ConfigError, DataError

# ---------------------------------------------------------------- planar 3-link arms
# Two planar arms with different link ratios (as in Makondo et al., Humanoids 2015).
SOURCE_LINKS = np.array([0.5, 0.3, 0.2])
TARGET_LINKS = np.array([0.3, 0.4, 0.35])


def planar_fk(q: np.ndarray, links: np.ndarray) -> np.ndarray:
    """End-effector (x, y) of a planar serial arm, ``q`` of shape (N, 3)."""
    a = np.cumsum(q, axis=1)
    return np.stack([(links * np.cos(a)).sum(axis=1), (links * np.sin(a)).sum(axis=1)], axis=1)


def planar_pair(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Paired 5-D domains (3 joints + 2-D end-effector); target joints = source joints."""
    q = np.random.default_rng(seed).uniform(-1.2, 1.2, size=(n, 3))
    return np.hstack([q, planar_fk(q, SOURCE_LINKS)]), np.hstack([q, planar_fk(q, TARGET_LINKS)])


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.fixture(autouse=True)
def _compiled_predict_for_any_size(monkeypatch):
    """Predict through the compiled kernel whatever the batch (by default only from
    M x K = 2e6-2e7 on): the tests here check the kernel on small query sets."""
    from lpalfd.alignment import lpa as lpa_mod

    monkeypatch.setattr(lpa_mod, "_KERNEL_MIN_WORK", 0)


@pytest.fixture(scope="module")
def held_out() -> tuple[np.ndarray, np.ndarray]:
    return planar_pair(2000, 12345)


@pytest.fixture(scope="module")
def fitted_small() -> tuple[LocalProcrustesAnalysis, np.ndarray, np.ndarray]:
    x, y = planar_pair(600, 1)
    return LocalProcrustesAnalysis(n_joints=3, random_state=0).fit(x, y), x, y


def test_planar_lpa_beats_pa_and_improves_with_n(held_out) -> None:
    xq, yq = held_out
    errors = {}
    for n in (500, 4000):
        x, y = planar_pair(n, n)
        pa_err = rmse(ProcrustesAnalysis().fit(x, y).predict(xq), yq)
        lpa = LocalProcrustesAnalysis(n_joints=3, random_state=0).fit(x, y)
        errors[n] = rmse(lpa.predict(xq), yq)
        assert lpa.n_components_ > 1
        assert errors[n] < 0.35 * pa_err, (n, lpa.n_components_, errors[n], pa_err)
        assert lpa.cluster_sizes_.sum() == n
        np.testing.assert_array_equal(np.bincount(lpa.labels_), lpa.cluster_sizes_)
        # initEM splits until every cluster maps with c_k <= c_min or cannot split; after
        # EM most clusters still meet it.
        assert np.median(lpa.mapping_errors_) < 2 * lpa.c_min
    assert errors[4000] < 0.75 * errors[500], errors


def test_paper_mapping_error_degenerates_to_pa(held_out) -> None:
    """Eq. (5) as printed is RMS/sqrt(N_k): at c_min = 0.005 nothing ever splits."""
    x, y = planar_pair(1000, 3)
    lpa = LocalProcrustesAnalysis(n_joints=3, mapping_error="paper", random_state=0).fit(x, y)
    assert lpa.n_components_ == 1
    assert lpa.mapping_errors_[0] < 0.005
    pa = ProcrustesAnalysis().fit(x, y)
    np.testing.assert_allclose(lpa.predict(held_out[0]), pa.predict(held_out[0]), atol=1e-12)


def test_gmm_columns_defaults_and_override() -> None:
    rng = np.random.default_rng(0)
    x7 = rng.normal(size=(60, 7))
    m = LocalProcrustesAnalysis(c_min=1e9, random_state=0).fit(x7, x7 * 2)
    np.testing.assert_array_equal(m.gmm_columns_, [0, 1, 2, 3])  # 4 joints + 3-D EE
    assert m.means_.shape == (1, 4)
    m = LocalProcrustesAnalysis(c_min=1e9, n_joints=2, random_state=0).fit(x7, x7)
    np.testing.assert_array_equal(m.gmm_columns_, [0, 1])
    m = LocalProcrustesAnalysis(c_min=1e9, gmm_columns=[4, 6], random_state=0).fit(x7, x7)
    np.testing.assert_array_equal(m.gmm_columns_, [4, 6])
    m = LocalProcrustesAnalysis(c_min=1e9, random_state=0).fit(x7[:, :3], x7[:, :2])
    np.testing.assert_array_equal(m.gmm_columns_, [0, 1, 2])  # d <= 3: all columns
    for bad in ([7], [0, 0], [], [1.5]):
        with pytest.raises(ValueError, match="gmm_columns"):
            LocalProcrustesAnalysis(gmm_columns=bad).fit(x7, x7)
    with pytest.raises(ValueError, match="n_joints"):
        LocalProcrustesAnalysis(n_joints=8).fit(x7, x7)


def test_max_components_caps_k() -> None:
    x, y = planar_pair(1500, 4)
    lpa = LocalProcrustesAnalysis(n_joints=3, max_components=4, random_state=0).fit(x, y)
    assert lpa.init_n_components_ <= 4
    assert lpa.n_components_ <= 4


def test_tiny_clusters_after_em_are_dropped() -> None:
    """n_min = 2 lets initEM make tiny clusters; EM may empty some: they are dropped."""
    x, y = planar_pair(300, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # EM may warn about convergence at K ~ 100
        lpa = LocalProcrustesAnalysis(n_joints=3, n_min=2, c_min=1e-4, random_state=0).fit(x, y)
    assert lpa.cluster_sizes_.min() >= 2
    assert lpa.weights_.sum() == pytest.approx(1.0)
    assert np.all(np.isfinite(lpa.predict(x)))


# ---------------------------------------------------------------- properties
def _random_pair(seed: int, n: int, d_s: int, d_t: int):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, d_s)) * rng.uniform(0.2, 3.0, size=d_s)
    y = np.tanh(x @ rng.normal(size=(d_s, d_t))) + rng.normal(size=d_t)
    return x, y


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), d_s=st.integers(1, 7), d_t=st.integers(1, 6))
def test_one_component_equals_pa(seed: int, d_s: int, d_t: int) -> None:
    x, y = _random_pair(seed, 80, d_s, d_t)
    lpa = LocalProcrustesAnalysis(max_components=1, random_state=seed % 1000).fit(x, y)
    assert lpa.n_components_ == 1
    pa = ProcrustesAnalysis().fit(x, y)
    q = np.random.default_rng(seed + 1).normal(size=(30, d_s)) * 5
    np.testing.assert_allclose(lpa.predict(q), pa.predict(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lpa.coefs_[0], pa.coef_, rtol=1e-12, atol=1e-14)


@settings(max_examples=40, deadline=None)
@given(
    query=st.lists(
        st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False), min_size=5, max_size=5
    ),
    scale=st.sampled_from([1.0, 1e3, 1e6, 1e150]),
)
def test_responsibilities_finite_and_normalised(fitted_small, query, scale) -> None:
    lpa, _, _ = fitted_small
    q = np.array([query]) * scale if scale < 1e100 else np.array([query]) * 1e-6 * scale
    r = lpa.responsibilities(q)
    assert r.shape == (1, lpa.n_components_)
    assert np.all(np.isfinite(r)) and np.all(r >= 0)
    assert r.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.isfinite(lpa.predict(q)))


def test_responsibilities_match_sklearn_gmm(fitted_small) -> None:
    from sklearn.mixture import GaussianMixture

    lpa, x, _ = fitted_small
    gmm = GaussianMixture(lpa.n_components_)
    gmm.weights_, gmm.means_ = lpa.weights_, lpa.means_
    gmm.covariances_, gmm.precisions_cholesky_ = lpa.covariances_, lpa.precisions_cholesky_
    gmm.precisions_ = np.linalg.inv(lpa.covariances_)
    np.testing.assert_allclose(
        lpa.responsibilities(x), gmm.predict_proba(x[:, lpa.gmm_columns_]), atol=1e-9
    )
    np.testing.assert_array_equal(lpa.predict_labels(x), lpa.labels_)


def test_dense_work_counts_the_rows_whose_quadratic_bound_fails(sparse_dense_pair, monkeypatch):
    """Predict's choice of path: M x K entries, each row whose rounding bound fails
    (direct form over all K) counted _DIRECT_COST more; only between the two thresholds
    (below: dense whatever; above: the kernel whatever)."""
    from lpalfd.alignment import lpa as lpa_mod

    sp, _, x = sparse_dense_pair
    g = np.ascontiguousarray(x[:, sp.gmm_columns_])
    mk = float(g.shape[0] * sp.n_components_)
    monkeypatch.setattr(lpa_mod, "_DENSE_BELOW_MK", 0.5 * mk)
    monkeypatch.setattr(lpa_mod, "_KERNEL_MIN_WORK", 2.0 * mk)
    monkeypatch.setattr(lpa_mod, "_FAST_LOGP_TOL", np.inf)  # no row fails
    assert sp._dense_work(g) == mk
    monkeypatch.setattr(lpa_mod, "_FAST_LOGP_TOL", -1.0)  # every row fails
    assert sp._dense_work(g) == pytest.approx(mk * (1.0 + lpa_mod._DIRECT_COST))
    half = np.concatenate(
        [np.zeros(g.shape[0] // 2, bool), np.ones(g.shape[0] - g.shape[0] // 2, bool)]
    )
    monkeypatch.setattr(
        lpa_mod._gmm, "quadratic_error_bound", lambda phi, qf: np.where(half, 1.0, 0.0)
    )
    # the rows the majorant fails are checked entry by entry: let those fail too
    monkeypatch.setattr(
        lpa_mod._gmm, "quadratic_entry_bound", lambda phi, qf: np.ones((phi.shape[0], 1))
    )
    monkeypatch.setattr(lpa_mod, "_FAST_LOGP_TOL", 0.5)  # the second half fails
    assert sp._dense_work(g) == pytest.approx(mk * (1.0 + lpa_mod._DIRECT_COST * np.mean(half)))
    monkeypatch.setattr(lpa_mod, "_DENSE_BELOW_MK", 2.0 * mk)  # below the floor
    assert sp._dense_work(g) == mk


@pytest.mark.parametrize("model", ["dense", "sparse"])
def test_predict_labels_in_row_blocks_match_the_whole_matrix(
    model, fitted_small, sparse_dense_pair, monkeypatch
) -> None:
    """Labels come in blocks of rows (never the whole (M, K) matrix; a model with an
    index takes the rows in k-d order): blocks of 1 to 7 rows, the last one short, give
    the argmax of the whole responsibility matrix, in the input order."""
    from lpalfd.alignment import lpa as lpa_mod

    lpa, x = (fitted_small[0], fitted_small[1]) if model == "dense" else sparse_dense_pair[::2]
    assert (getattr(lpa, "_index", None) is not None) == (model == "sparse")
    q = np.vstack([x[:40], x[:23] + 0.02])
    whole = np.argmax(lpa.responsibilities(q), axis=1)
    for rows in (1, 2, 7):
        monkeypatch.setattr(lpa_mod, "_LABEL_BLOCK_ELEMS", rows * lpa.n_components_)
        np.testing.assert_array_equal(lpa.predict_labels(q), whole)


def test_predict_is_the_weighted_sum_of_local_maps(fitted_small) -> None:
    lpa, x, _ = fitted_small
    q = x[:50] + 0.01
    r = lpa.responsibilities(q)
    local = np.einsum("ked,nd->nke", lpa.coefs_, q) + lpa.intercepts_
    np.testing.assert_allclose(lpa.predict(q), np.einsum("nk,nke->ne", r, local), atol=1e-12)


def test_numpy_em_matches_sklearn_gaussian_mixture() -> None:
    """em="numpy" (default) is sklearn's EM vectorised: same init -> same fit to rounding."""
    x, y = planar_pair(1500, 11)
    fast = LocalProcrustesAnalysis(n_joints=3, random_state=0).fit(x, y)
    ref = LocalProcrustesAnalysis(n_joints=3, random_state=0, em="sklearn").fit(x, y)
    assert fast.init_log_likelihood_ == ref.init_log_likelihood_  # same initEM
    assert fast.n_components_ == ref.n_components_ > 5
    assert (fast.n_iter_, fast.converged_) == (ref.n_iter_, ref.converged_)
    np.testing.assert_allclose(fast.weights_, ref.weights_, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(fast.means_, ref.means_, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(fast.covariances_, ref.covariances_, rtol=1e-6, atol=1e-10)
    np.testing.assert_array_equal(fast.labels_, ref.labels_)
    g = x[:, fast.gmm_columns_]

    def loglik(m):
        from scipy.special import logsumexp

        from lpalfd.alignment._gmm import log_gaussians

        lp = log_gaussians(g, m.means_, m.precisions_cholesky_) + np.log(m.weights_)
        return float(np.mean(logsumexp(lp, axis=1)))

    assert loglik(fast) == pytest.approx(loglik(ref), abs=1e-9)
    np.testing.assert_allclose(fast.predict(x), ref.predict(x), atol=1e-8)
    with pytest.raises(ConfigError, match="em must be one of"):
        LocalProcrustesAnalysis(em="torch").fit(x, y)


def test_fast_and_exact_responsibilities_agree(fitted_small, held_out) -> None:
    """The quadratic-form GEMM path is exact to its bound (1e-8 in log-density)."""
    lpa, x, _ = fitted_small
    q = np.vstack([held_out[0], x, held_out[0] * 3.0, held_out[0] * 1e4])  # incl. far rows
    r_fast, r_exact = lpa.responsibilities(q), lpa.responsibilities(q, exact=True)
    p_fast, p_exact = lpa.predict(q), lpa.predict(q, exact=True)
    d_r, d_p = np.abs(r_fast - r_exact).max(), np.abs(p_fast - p_exact).max()
    print(f"max |fast - exact|: responsibilities {d_r:.2e}, predict {d_p:.2e}")
    assert d_r < 1e-10
    n_h = held_out[0].shape[0]
    near = slice(0, n_h + x.shape[0])
    np.testing.assert_allclose(p_fast[near], p_exact[near], rtol=0, atol=1e-10)
    np.testing.assert_allclose(p_fast, p_exact, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(lpa.predict_labels(x), np.argmax(r_exact[near][n_h:], axis=1))


def test_predict_chunking_is_consistent(fitted_small) -> None:
    lpa, _, _ = fitted_small
    q = np.random.default_rng(0).uniform(-1, 1, size=(20000, 5))
    full = lpa.predict(q)
    # a row's leaf block differs with the query set: equal to rounding, not bitwise
    np.testing.assert_allclose(full[12345:12350], lpa.predict(q[12345:12350]), atol=1e-13)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # one thread: bitwise the same
        np.testing.assert_array_equal(lpa.predict(q), full)


# ---------------------------------------------------------------- sparse (issue 15)
@pytest.fixture(scope="module")
def sparse_dense_pair():
    x, y = planar_pair(2500, 21)
    kw = {"n_joints": 3, "random_state": 0}
    return (
        # a tight tolerance: the same model as the dense EM to rounding
        LocalProcrustesAnalysis(algorithm="sparse", resp_tol=1e-12, **kw).fit(x, y),
        LocalProcrustesAnalysis(algorithm="dense", **kw).fit(x, y),
        x,
    )


def test_sparse_fit_equals_dense_fit(sparse_dense_pair, held_out) -> None:
    """Sparse EM keeps all but resp_tol (1e-12) of every point's weight: same model."""
    sp, de, x = sparse_dense_pair
    assert sp.algorithm_ == "sparse" and de.algorithm_ == "dense"
    assert sp.init_log_likelihood_ == pytest.approx(de.init_log_likelihood_, abs=1e-9)
    assert sp.n_components_ == de.n_components_ > 10
    assert sp.n_iter_ == de.n_iter_
    np.testing.assert_allclose(sp.weights_, de.weights_, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(sp.means_, de.means_, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(sp.covariances_, de.covariances_, rtol=1e-7, atol=1e-12)
    np.testing.assert_array_equal(sp.labels_, de.labels_)
    q = np.vstack([held_out[0], x])
    d_pred = np.abs(sp.predict(q) - de.predict(q)).max()
    print(f"max |sparse - dense| prediction: {d_pred:.2e}")
    assert d_pred < 1e-8


def test_sparse_predict_within_stated_bound(sparse_dense_pair, held_out) -> None:
    """Same model: sparse vs exact dense responsibilities differ by <= 2 resp_tol (+ the
    1e-8 rounding bound of the quadratic-form log-densities); far queries fall back."""
    sp, _, x = sparse_dense_pair
    q = np.vstack([held_out[0], x, held_out[0] * 3.0, held_out[0] * 1e4])
    r_sp, r_ex = sp.responsibilities(q), sp.responsibilities(q, exact=True)
    assert np.abs(r_sp - r_ex).max() < 2 * sp.resp_tol + 5e-8
    np.testing.assert_allclose(sp.predict(q), sp.predict(q, exact=True), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(r_sp.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(sp.predict_labels(x), sp.labels_)
    # the cost is local: a point's halo holds a fraction of the K components
    _, halos = sp._index
    assert np.median(np.diff(halos.indptr)) < sp.n_components_


@pytest.mark.parametrize("algorithm", ["dense", "sparse"])
def test_em_that_stops_early_warns_from_the_estimator(algorithm: str) -> None:
    """Both EM loops warn ConvergenceWarning when max_iter ends them, naming the
    estimator's fit (the shared warning keeps their stacklevel)."""
    from sklearn.exceptions import ConvergenceWarning

    x, y = planar_pair(900, 3)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        m = LocalProcrustesAnalysis(
            n_joints=3, random_state=0, max_iter=1, algorithm=algorithm
        ).fit(x, y)
    hits = [w for w in rec if issubclass(w.category, ConvergenceWarning)]
    assert m.n_iter_ == 1 and not m.converged_
    assert len(hits) == 1 and "EM did not converge" in str(hits[0].message)
    # named: LocalProcrustesAnalysis.fit (the method the user called)
    lines, first = inspect.getsourcelines(LocalProcrustesAnalysis.fit)
    assert hits[0].filename == inspect.getsourcefile(LocalProcrustesAnalysis.fit)
    assert first <= hits[0].lineno < first + len(lines)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**16), tol=st.sampled_from([1e-12, 1e-6, 1e-3]))
def test_sparse_bound_holds_for_any_tolerance(seed: int, tol: float) -> None:
    x, y = planar_pair(900, seed)
    m = LocalProcrustesAnalysis(
        n_joints=3, random_state=seed, resp_tol=tol, algorithm="sparse"
    ).fit(x, y)
    q = planar_pair(500, seed + 1)[0]
    err = np.abs(m.responsibilities(q) - m.responsibilities(q, exact=True)).max()
    assert err <= 2 * tol + 5e-8


def test_memory_guard_refuses_cleanly() -> None:
    from lpalfd.exceptions import ResourceLimitError

    x, y = planar_pair(400, 3)
    with pytest.raises(ResourceLimitError, match=r"max_components.*n_min.*subsample"):
        LocalProcrustesAnalysis(n_joints=3, memory_limit=10_000).fit(x, y)
    # the dense EM needs N x K: refused where the sparse one fits
    limit = 2 * 2**20 + 64 * 2**20 + 400 * 200
    LocalProcrustesAnalysis(n_joints=3, memory_limit=limit, random_state=0, algorithm="sparse").fit(
        x, y
    )
    with pytest.raises(ResourceLimitError, match=r"dense EM with K=.*use algorithm=.sparse."):
        LocalProcrustesAnalysis(
            n_joints=3, memory_limit=64 * 2**20 + 8 * 400 * (65 + 3 * 5), algorithm="dense", n_min=2,
            random_state=0,
        ).fit(x, y)  # fmt: skip


def test_verbose_shows_progress_on_stderr(capsys) -> None:
    x, y = planar_pair(400, 4)
    LocalProcrustesAnalysis(n_joints=3, random_state=0, verbose=True).fit(x, y)
    err = capsys.readouterr().err
    assert "initEM 1/3" in err and "EM (K=" in err
    LocalProcrustesAnalysis(n_joints=3, random_state=0).fit(x, y)
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------- errors
def test_bad_input(fitted_small) -> None:
    lpa, x, y = fitted_small
    fresh = LocalProcrustesAnalysis()
    with pytest.raises(NotFittedError):
        fresh.predict(x)
    with pytest.raises(NotFittedError):
        fresh.responsibilities(x)
    with pytest.raises(DataError, match="inconsistent numbers of samples"):
        fresh.fit(x, y[:-2])
    with pytest.raises(DataError, match="Reshape your data"):
        fresh.fit(x[:, 0], y)
    with pytest.raises(DataError, match=r"y \(target domain\) must be 2-D"):
        fresh.fit(x, y[:, 0])
    bad = x.copy()
    bad[0, 0] = np.inf
    with pytest.raises(DataError, match="infinity"):
        fresh.fit(bad, y)
    with pytest.raises(DataError, match="expecting 5 features"):
        lpa.predict(x[:, :4])
    with pytest.raises(ConfigError, match="mapping_error must be one of 'rms', 'paper'"):
        LocalProcrustesAnalysis(mapping_error="mse").fit(x, y)
    with pytest.raises(ConfigError, match="n_min must be > 0"):
        LocalProcrustesAnalysis(n_min=0).fit(x, y)
    with pytest.raises(ConfigError, match="c_min must be >= 0"):
        LocalProcrustesAnalysis(c_min=-1).fit(x, y)
    with pytest.raises(ConfigError, match="max_components"):
        LocalProcrustesAnalysis(max_components=0).fit(x, y)
    with pytest.raises(ConfigError, match="algorithm must be one of 'auto', 'sparse', 'dense'"):
        LocalProcrustesAnalysis(algorithm="kd").fit(x, y)
    for bad in (0.0, 1.0, -1e-3):
        with pytest.raises(ConfigError, match="resp_tol"):
            LocalProcrustesAnalysis(resp_tol=bad).fit(x, y)
    with pytest.raises(ConfigError, match="verbose must be True or False"):
        LocalProcrustesAnalysis(verbose="yes").fit(x, y)
    with pytest.raises(ConfigError, match="memory_limit"):
        LocalProcrustesAnalysis(memory_limit=-5).fit(x, y)


# ---------------------------------------------------------------- persistence
@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_bitwise(tmp_path, fitted_small, suffix: str) -> None:
    lpa, _, _ = fitted_small
    path = lpa.save(tmp_path / f"lpa{suffix}")
    back = LocalProcrustesAnalysis.load(path)
    assert back.get_params() == lpa.get_params()
    q = np.random.default_rng(1).uniform(-1.5, 1.5, size=(3000, 5))
    assert np.array_equal(back.predict(q), lpa.predict(q))
    assert np.array_equal(back.responsibilities(q), lpa.responsibilities(q))
    np.testing.assert_array_equal(back.labels_, lpa.labels_)
    assert back.n_components_ == lpa.n_components_
    assert back.init_n_components_ == lpa.init_n_components_


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_bitwise_sparse(tmp_path, sparse_dense_pair, suffix: str) -> None:
    sp, _, _ = sparse_dense_pair
    back = LocalProcrustesAnalysis.load(sp.save(tmp_path / f"sp{suffix}"))
    assert back.algorithm_ == "sparse"
    q = np.random.default_rng(2).uniform(-1.5, 1.5, size=(3000, 5))
    assert np.array_equal(back.predict(q), sp.predict(q))
    assert np.array_equal(back.responsibilities(q), sp.responsibilities(q))


def test_auto_picks_dense_for_small_problems(fitted_small) -> None:
    lpa, _, _ = fitted_small
    assert lpa.algorithm == "auto" and lpa.algorithm_ == "dense"


def test_load_rejects_foreign_and_corrupt(tmp_path, fitted_small) -> None:
    lpa, x, y = fitted_small
    pa_path = ProcrustesAnalysis().fit(x, y).save(tmp_path / "pa.npz")
    with pytest.raises(ValueError, match=r"holds 'lpalfd\.ProcrustesAnalysis'"):
        LocalProcrustesAnalysis.load(pa_path)
    good = lpa.save(tmp_path / "lpa.npz")
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ValueError, match="not a valid lpalfd model file"):
        LocalProcrustesAnalysis.load(corrupt)
    with np.load(good, allow_pickle=False) as npz:
        parts = {k: npz[k] for k in npz.files}
    parts["means_"] = parts["means_"][:, :2]
    np.savez(tmp_path / "shapes.npz", **parts)
    with pytest.raises(ValueError, match="inconsistent shapes"):
        LocalProcrustesAnalysis.load(tmp_path / "shapes.npz")
    del parts["coefs_"]
    np.savez(tmp_path / "missing.npz", **parts)
    with pytest.raises(ValueError, match="missing arrays"):
        LocalProcrustesAnalysis.load(tmp_path / "missing.npz")


def _tamper(arrays, name, edit):
    arrays = dict(arrays)
    arrays[name] = edit(arrays[name].copy())
    return arrays


def _neg_first(a):
    a.flat[0] = -abs(a.flat[0]) - 1.0
    return a


def _nudge(a):
    a.flat[0] += 0.5
    return a


LOAD_EDITS = [
    ("weights_", _neg_first, "'weights_' must be > 0 and sum to 1"),
    ("weights_", lambda a: 2 * a, "'weights_' must be > 0 and sum to 1"),
    (
        "precisions_cholesky_",
        lambda a: -a,
        "'precisions_cholesky_' must be upper triangular",
    ),
    (
        "precisions_cholesky_",
        lambda a: a + 1.0,
        "'precisions_cholesky_' must be upper triangular",
    ),
    ("labels_", lambda a: a + 10**6, "'labels_' must be cluster numbers"),
    ("cluster_sizes_", _neg_first, "'cluster_sizes_' must be >= 0"),
    ("mapping_errors_", _neg_first, "'mapping_errors_' must be >= 0"),
    ("A_", lambda a: a[:, :1], "'A_' is"),
    ("B_source_", lambda a: 2 * a, "'B_source_' holds a matrix that is not a rotation"),
    ("coefs_", _nudge, "'coefs_' is not pinv"),
    ("intercepts_", _nudge, "'intercepts_' is not omega_target_"),
    ("gmm_columns_", lambda a: np.zeros_like(a), "'gmm_columns_' repeats a column"),
    (
        "scalars_",
        lambda a: np.concatenate([a[:2], [-1.0], a[3:]]),
        "'scalars_' are not valid",
    ),
]


@pytest.mark.parametrize(("name", "edit", "match"), LOAD_EDITS)
def test_load_refuses_tampered_arrays_in_one_line(tmp_path, fitted_small, name, edit, match):
    from lpalfd.exceptions import FileFormatError

    lpa, _, _ = fitted_small
    good = lpa.save(tmp_path / "lpa.npz")
    with np.load(good, allow_pickle=False) as npz:
        parts = {k: npz[k] for k in npz.files}
    np.savez(tmp_path / "bad.npz", **_tamper(parts, name, edit))
    with pytest.raises(FileFormatError, match=re.escape(match)) as info:
        LocalProcrustesAnalysis.load(tmp_path / "bad.npz")
    assert "\n" not in str(info.value) and "bad.npz" in str(info.value)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("colour", "red", "unknown parameter(s) ['colour']"),
        ("c_min", -1.0, "c_min must be"),
    ],
)
def test_load_refuses_bad_parameters(tmp_path, fitted_small, key, value, match):
    from lpalfd.exceptions import FileFormatError
    from lpalfd.io.archive import read_archive, write_archive

    lpa, _, _ = fitted_small
    path = lpa.save(tmp_path / "lpa.npz")
    arc = read_archive(path)
    arc.params[key] = value
    write_archive(path, arc)
    with pytest.raises(FileFormatError, match=re.escape(match)):
        LocalProcrustesAnalysis.load(path)


# ---------------------------------------------------------------- scikit-learn
def test_sklearn_tools() -> None:
    x, y = planar_pair(400, 7)
    est = LocalProcrustesAnalysis(n_joints=3, random_state=0)
    assert clone(est).get_params() == est.get_params()
    est2 = clone(est).set_params(n_min=20, c_min=0.01)
    assert (est2.n_min, est2.c_min) == (20, 0.01)
    cv = KFold(3, shuffle=True, random_state=0)
    scores = cross_val_score(est, x, y, cv=cv)
    assert scores.shape == (3,) and np.all(scores > 0.99)
    search = GridSearchCV(est, {"n_min": [10, 40]}, cv=cv).fit(x, y)
    assert search.best_params_["n_min"] in (10, 40)
    assert search.best_estimator_.predict(x).shape == y.shape


@parametrize_with_checks([LocalProcrustesAnalysis(random_state=0), ProcrustesAnalysis()])
def test_sklearn_estimator_checks(estimator, check) -> None:
    check(estimator)


def test_check_estimator_small_n_min_passes() -> None:
    """The brief's exact call: no failed check (small fits fall back to one component)."""
    from sklearn.utils.estimator_checks import check_estimator

    res = check_estimator(LocalProcrustesAnalysis(n_min=5, random_state=0), on_fail=None)
    assert [r["check_name"] for r in res if r["status"] == "failed"] == []


def test_fewer_than_two_n_min_samples_is_one_component() -> None:
    x, y = planar_pair(20, 2)
    lpa = LocalProcrustesAnalysis(n_joints=3, random_state=0).fit(x, y)  # n_min = 15
    assert lpa.n_components_ == 1
    np.testing.assert_allclose(
        lpa.predict(x), ProcrustesAnalysis().fit(x, y).predict(x), atol=1e-12
    )


def test_sparse_predict_error_within_stated_bound(sparse_dense_pair, held_out) -> None:
    """predict (compiled kernel): |sparse - exact| <= 4 resp_tol max_k |f_k(x) - y(x)|
    (halo and per-point pruning each leave out <= resp_tol of a point's weight)."""
    sp, _, x = sparse_dense_pair
    q = np.vstack([held_out[0], x])
    exact = sp.predict(q, exact=True)
    local = np.einsum("kei,ni->nke", sp.coefs_, q) + sp.intercepts_[None]
    spread = np.linalg.norm(local - exact[:, None, :], axis=2).max(axis=1)
    err = np.linalg.norm(sp.predict(q) - exact, axis=1)
    assert np.all(err <= 4 * sp.resp_tol * spread + 1e-9)


def test_auto_dense_fit_predicts_through_the_index() -> None:
    """K >= 64 with a dense EM: predict uses the certified index (within its bound) and
    the saved model says which EM ran."""
    x, y = planar_pair(3000, 5)
    lpa = LocalProcrustesAnalysis(n_joints=3, random_state=0, n_min=8).fit(x, y)
    assert lpa.algorithm_ == "dense" and lpa.n_components_ >= 64
    assert lpa._index is not None
    q = planar_pair(800, 6)[0]
    exact = lpa.predict(q, exact=True)
    local = np.einsum("kei,ni->nke", lpa.coefs_, q) + lpa.intercepts_[None]
    spread = np.linalg.norm(local - exact[:, None, :], axis=2).max(axis=1)
    assert np.all(
        np.linalg.norm(lpa.predict(q) - exact, axis=1) <= 4 * lpa.resp_tol * spread + 1e-9
    )


def test_auto_dense_model_round_trips(tmp_path) -> None:
    x, y = planar_pair(3000, 5)
    lpa = LocalProcrustesAnalysis(n_joints=3, random_state=0, n_min=8).fit(x, y)
    back = LocalProcrustesAnalysis.load(lpa.save(tmp_path / "m.npz"))
    assert back.algorithm_ == "dense" and back._index is not None
    q = planar_pair(300, 7)[0]
    assert np.array_equal(back.predict(q), lpa.predict(q))


def test_refit_drops_the_kernel_layout_of_the_old_model() -> None:
    """The compiled predict's layout is cached per model: a refit must not predict
    through the previous model's (a stale cache would give the old model's numbers)."""
    x1, y1 = planar_pair(2500, 31)
    x2, y2 = planar_pair(2500, 32)
    y2 = y2 + 0.05
    kw = {"n_joints": 3, "random_state": 0, "algorithm": "sparse"}
    q = planar_pair(600, 33)[0]
    m = LocalProcrustesAnalysis(**kw).fit(x1, y1)
    first = m.predict(q)
    assert m._layout is not None  # the kernel ran (autouse fixture: no size threshold)
    m.fit(x2, y2)
    fresh = LocalProcrustesAnalysis(**kw).fit(x2, y2)
    np.testing.assert_array_equal(m.predict(q), fresh.predict(q))
    assert np.abs(m.predict(q) - first).max() > 1e-3


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 10**7), k=st.integers(1, 10**5))
def test_predict_leaf_is_about_the_points_per_component(n: int, k: int) -> None:
    """predict's k-d leaves: a power of two in [32, 128], the largest <= N / K."""
    from lpalfd.alignment.lpa import _predict_leaf

    leaf = _predict_leaf(n, k)
    assert leaf in (32, 64, 128)
    assert leaf == 32 or leaf <= n / k
    assert leaf == 128 or 2 * leaf > n / k
