"""Procrustes Analysis (Eqs. 6-9, Algorithms 2-3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from lpalfd import ProcrustesAnalysis
from lpalfd.alignment.procrustes import fit_linear_map
from lpalfd.exceptions import ConfigError, DataError


def _affine_problem(seed: int, n: int, d_s: int, d_t: int):
    rng = np.random.default_rng(seed)
    # Well-conditioned source cloud with an offset and anisotropic scales.
    x = rng.normal(size=(n, d_s)) * rng.uniform(0.5, 2.0, size=d_s) + rng.normal(size=d_s)
    m = rng.normal(size=(d_t, d_s))
    c = rng.normal(size=d_t) * 3.0
    return x, x @ m.T + c, m, c


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    d_s=st.integers(1, 7),
    d_t=st.integers(1, 7),
    extra=st.integers(0, 40),
)
def test_recovers_random_affine_maps(seed: int, d_s: int, d_t: int, extra: int) -> None:
    n = 4 * d_s + 10 + extra
    x, y, m, c = _affine_problem(seed, n, d_s, d_t)
    pa = ProcrustesAnalysis().fit(x, y)
    np.testing.assert_allclose(pa.coef_, m, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(pa.intercept_, c, rtol=1e-10, atol=1e-10)
    x_new = np.random.default_rng(seed + 1).normal(size=(20, d_s))
    # The relative ridge (reg=1e-12) perturbs the map by ~reg * cond(Sigma_ss); summed
    # over d_s terms a prediction can be off by ~1e-10 (hypothesis found seed=216, d_s=5).
    np.testing.assert_allclose(pa.predict(x_new), x_new @ m.T + c, rtol=1e-9, atol=1e-9)
    assert pa.A_.shape == (d_t, d_s)
    assert pa.predict(x_new).shape == (20, d_t)


def test_algorithm_structure() -> None:
    """B are orthonormal eigenbases (decreasing eigenvalue) and coef = pinv(B_t) A B_s."""
    x, y, _, _ = _affine_problem(0, 200, 4, 3)
    pa = ProcrustesAnalysis().fit(x, y)
    for b in (pa.B_source_, pa.B_target_):
        np.testing.assert_allclose(b @ b.T, np.eye(b.shape[0]), atol=1e-12)
    s = (x - pa.omega_source_) @ pa.B_source_.T
    var = s.var(axis=0)
    assert np.all(np.diff(var) <= 1e-12)  # decreasing eigenvalue order
    np.testing.assert_allclose(
        pa.coef_, np.linalg.pinv(pa.B_target_) @ pa.A_ @ pa.B_source_, atol=1e-12
    )
    np.testing.assert_allclose(pa.omega_source_, x.mean(axis=0))


@pytest.mark.parametrize(
    "x",
    [
        np.ones((1, 4)),  # a single sample
        np.ones((10, 4)),  # identical points
        np.c_[np.arange(10.0), np.arange(10.0), np.zeros(10)],  # rank 1
        np.c_[np.arange(5.0), np.arange(5.0) ** 2, np.ones(5), np.arange(5.0) * 1e-9],
    ],
)
def test_rank_deficient_stays_finite(x: np.ndarray) -> None:
    y = np.c_[x.sum(axis=1), np.sin(x[:, 0])]
    pa = ProcrustesAnalysis().fit(x, y)
    q = np.random.default_rng(0).normal(size=(7, x.shape[1])) * 100
    out = pa.predict(q)
    assert np.all(np.isfinite(out))
    # The training mean always maps to the target mean.
    np.testing.assert_allclose(pa.predict(x.mean(axis=0)[None]), y.mean(axis=0)[None], atol=1e-9)


def test_identical_points_map_to_target_mean() -> None:
    m = fit_linear_map(np.ones((5, 3)), np.arange(10.0).reshape(5, 2))
    np.testing.assert_array_equal(m.coef, np.zeros((2, 3)))
    np.testing.assert_allclose(m.intercept, [4.0, 5.0])


def test_bad_input() -> None:
    x, y, _, _ = _affine_problem(0, 30, 3, 2)
    pa = ProcrustesAnalysis()
    with pytest.raises(NotFittedError):
        pa.predict(x)
    with pytest.raises(DataError, match="inconsistent numbers of samples"):
        pa.fit(x, y[:-1])
    with pytest.raises(DataError, match="Reshape your data"):
        pa.fit(x[:, 0], y)
    with pytest.raises(DataError, match="must be 2-D"):
        pa.fit(x, y[:, 0])
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(DataError, match="Input X contains NaN"):
        pa.fit(bad, y)
    bad[3, 1] = np.inf
    with pytest.raises(DataError, match="Input X contains infinity"):
        pa.fit(bad, y)
    with pytest.raises(DataError, match="Input y contains NaN"):
        pa.fit(x, np.where(y > 0, np.nan, y))
    with pytest.raises(ConfigError, match="reg must be >= 0"):
        ProcrustesAnalysis(reg=-1.0).fit(x, y)
    pa.fit(x, y)
    with pytest.raises(DataError, match="expecting 3 features"):
        pa.predict(x[:, :2])
    with pytest.raises(DataError, match="NaN"):
        pa.predict(np.full((2, 3), np.nan))


def test_sklearn_conventions() -> None:
    x, y, _, _ = _affine_problem(1, 40, 3, 3)
    pa = ProcrustesAnalysis(reg=1e-9)
    assert pa.get_params() == {"reg": 1e-9}
    c = clone(pa).set_params(reg=0.0)
    assert c.reg == 0.0
    assert pa.fit(x, y).score(x, y) == pytest.approx(1.0)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_roundtrip(tmp_path, suffix: str) -> None:
    x, y, _, _ = _affine_problem(2, 50, 5, 4)
    pa = ProcrustesAnalysis(reg=1e-10).fit(x, y)
    path = pa.save(tmp_path / f"pa{suffix}")
    back = ProcrustesAnalysis.load(path)
    assert back.get_params() == pa.get_params()
    q = np.random.default_rng(3).normal(size=(100, 5))
    assert np.array_equal(back.predict(q), pa.predict(q))
    for key in ProcrustesAnalysis._ARRAYS:
        assert np.array_equal(getattr(back, key), getattr(pa, key))


def test_load_rejects_foreign_files(tmp_path) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a valid lpalfd model file"):
        ProcrustesAnalysis.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(ValueError, match="not a valid lpalfd model file"):
        ProcrustesAnalysis.load(other)
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{")
    with pytest.raises(ValueError, match="not a valid lpalfd model file"):
        ProcrustesAnalysis.load(bad_json)
    with pytest.raises(ValueError, match="no such file"):
        ProcrustesAnalysis.load(tmp_path / "missing.npz")


def test_feature_names_and_estimator_checks() -> None:
    from sklearn.utils.estimator_checks import check_estimator

    res = check_estimator(ProcrustesAnalysis(), on_fail=None)
    assert [r["check_name"] for r in res if r["status"] == "failed"] == []
    x, y, _, _ = _affine_problem(3, 30, 3, 2)
    pa = ProcrustesAnalysis().fit(x, y)
    assert pa.n_features_in_ == 3 and not hasattr(pa, "feature_names_in_")


# ------------------------------------------------------------ load checks (issue 14)
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    d_s=st.integers(1, 6),
    d_t=st.integers(1, 6),
    n=st.integers(1, 30),
    unit=st.sampled_from([1e-6, 1.0, 1e6]),
)
def test_every_saved_fit_loads_back(tmp_path_factory, seed, d_s, d_t, n, unit) -> None:
    # the consistency checks of load never refuse what save wrote (rank-deficient,
    # single-sample and badly scaled fits included)
    x, y, _, _ = _affine_problem(seed, n, d_s, d_t)
    pa = ProcrustesAnalysis().fit(x * unit, y / unit)
    path = pa.save(tmp_path_factory.mktemp("pa") / "pa.npz")
    back = ProcrustesAnalysis.load(path)
    assert np.array_equal(back.coef_, pa.coef_)


def _saved(tmp_path, edit, suffix: str = ".npz"):
    from lpalfd.io.archive import read_archive, write_archive

    x, y, _, _ = _affine_problem(4, 40, 3, 2)
    path = ProcrustesAnalysis().fit(x, y).save(tmp_path / f"pa{suffix}")
    arc = read_archive(path)
    edit(arc)
    write_archive(path, arc)
    return path


def _set_array(name, value):
    def edit(arc):
        arc.arrays[name] = value(arc.arrays[name]) if callable(value) else value

    return edit


def _set_param(name, value):
    def edit(arc):
        arc.params[name] = value

    return edit


def _nudge(a):
    a = a.copy()
    a.flat[0] += 0.5
    return a


LOAD_CASES = [
    (_set_param("colour", "red"), r"unknown parameter\(s\) \['colour'\]"),
    (_set_param("reg", -1.0), "reg must be >= 0"),
    (_set_param("reg", "small"), "reg must be a number"),
    (_set_array("coef_", np.zeros(3)), r"'coef_' must be a \(d_t, d_s\) matrix"),
    (_set_array("coef_", np.zeros((2, 0))), r"'coef_' must be a \(d_t, d_s\) matrix"),
    (_set_array("intercept_", np.zeros(3)), r"'intercept_' is \(3,\), expected \(2,\)"),
    (_set_array("A_", np.zeros((3, 2))), r"'A_' is \(3, 2\), expected \(2, 3\)"),
    (_set_array("B_source_", np.eye(2)), r"'B_source_' is \(2, 2\), expected \(3, 3\)"),
    (_set_array("omega_source_", np.zeros(2)), r"'omega_source_' is \(2,\)"),
    (_set_array("B_target_", lambda b: 2 * b), "'B_target_' is not a rotation"),
    (_set_array("coef_", _nudge), "'coef_' is not pinv"),
    (_set_array("A_", _nudge), "'coef_' is not pinv"),
    (_set_array("intercept_", _nudge), "'intercept_' is not omega_target_"),
    (_set_array("omega_source_", _nudge), "'intercept_' is not omega_target_"),
    (_set_array("coef_", lambda a: a.astype(str)), "'coef_' has dtype <U"),
    (_set_array("coef_", lambda a: np.where(a == a.flat[0], np.inf, a)), "NaN/inf"),
]


@pytest.mark.parametrize(("edit", "match"), LOAD_CASES)
@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_load_refuses_tampered_files_in_one_line(tmp_path, edit, match, suffix) -> None:
    from lpalfd.exceptions import FileFormatError

    try:
        path = _saved(tmp_path, edit, suffix)
    except ValueError:  # JSON cannot hold this edit (inf): npz only
        assert suffix == ".json"
        return
    with pytest.raises(FileFormatError, match=match) as info:
        ProcrustesAnalysis.load(path)
    msg = str(info.value)
    assert "\n" not in msg and path.name in msg


def test_load_refuses_complex_arrays(tmp_path) -> None:
    from lpalfd.exceptions import FileFormatError

    path = _saved(tmp_path, lambda arc: None)
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    data["coef_"] = data["coef_"] + 1j
    np.savez(path, **data)
    with pytest.raises(FileFormatError, match="'coef_' has unsupported dtype complex128"):
        ProcrustesAnalysis.load(path)


def test_a_log_bound_of_minus_infinity_loads_and_nan_does_not():
    """The sparse index's ``upper`` is a log of summed bounds: -inf (nothing left out of a
    leaf's halo) is a value, NaN and +inf are damage; other arrays stay strictly finite."""
    from lpalfd.alignment._persist import _check_finite
    from lpalfd.exceptions import FileFormatError

    _check_finite({"index_upper": np.array([-np.inf, 1.0])}, "x", "f")
    for name, bad in (("index_upper", np.nan), ("index_upper", np.inf), ("coef_", -np.inf)):
        with pytest.raises(FileFormatError, match="NaN/inf"):
            _check_finite({name: np.array([0.0, bad])}, "x", "f")
