"""API inputs that were silently reinterpreted or crashed deep in numpy (issue 26).

Masked arrays lost their mask in LPA, PA and ``DMP.fit`` (the masked values, often
fill garbage, became data); ``dt = [True, True]`` was one second; LPA fitted one
sample; values of 1e300 ended in numpy's LinAlgError; an NPZ babbling file had no row
bound (CSV stops at 2,000,000).
"""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.alignment import LocalProcrustesAnalysis, ProcrustesAnalysis
from lpalfd.exceptions import DataError, ResourceLimitError
from lpalfd.skills.dmp import DMP

RNG = np.random.default_rng(0)
X = RNG.random((60, 3))
Y = X @ RNG.normal(size=(3, 3))


def masked(a: np.ndarray) -> np.ma.MaskedArray:
    m = np.ma.masked_array(a.copy(), mask=np.zeros(a.shape, bool))
    m.mask[4, 1] = True
    m.data[4, 1] = 1e20  # what the mask hides
    return m


@pytest.mark.parametrize(
    "call",
    [
        lambda: LocalProcrustesAnalysis(n_min=5).fit(masked(X), Y),
        lambda: LocalProcrustesAnalysis(n_min=5).fit(X, masked(Y)),
        lambda: ProcrustesAnalysis().fit(masked(X), Y),
        lambda: ProcrustesAnalysis().fit(X, Y).predict(masked(X)),
        lambda: DMP(n_basis=5).fit(masked(X), 0.01),
        lambda: DMP(n_basis=5).fit([X, masked(X)], 0.01),
    ],
    ids=["lpa-X", "lpa-y", "pa-X", "pa-predict", "dmp", "dmp-list"],
)
def test_masked_arrays_refused(call):
    with pytest.raises(DataError, match=r"masked array with 1 masked entries"):
        call()


def test_unmasked_masked_array_is_plain_data():
    m = np.ma.masked_array(X)  # nothing masked: the same numbers
    a = ProcrustesAnalysis().fit(m, Y).predict(X)
    np.testing.assert_allclose(a, ProcrustesAnalysis().fit(X, Y).predict(X))


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: LocalProcrustesAnalysis().fit(X[:1], Y[:1]), "minimum of 2"),
        (lambda: LocalProcrustesAnalysis().fit(X * 1e300, Y), r"X \(source domain\) holds values"),
        (lambda: ProcrustesAnalysis().fit(X, Y * 1e300), r"y \(target domain\) holds values"),
        (lambda: DMP(n_basis=5).fit([X, X], [True, True]), "dt must be a number"),
        (lambda: DMP(n_basis=5).fit(X, np.array([True])), "dt must be a number"),
    ],
    ids=["lpa-1-sample", "lpa-1e300", "pa-1e300", "dmp-dt-bools", "dmp-dt-bool-array"],
)
def test_bad_api_values_refused(call, needle):
    with pytest.raises(DataError, match=needle) as exc:
        call()
    assert "\n" not in str(exc.value)


def test_npz_babbling_row_bound(tmp_path, monkeypatch):
    """The CSV reader's row bound, applied to NPZ from its headers (before loading)."""
    from lpalfd.io import tables

    monkeypatch.setattr(tables, "MAX_BABBLING_SAMPLES", 1000)
    n = 1001
    np.savez(tmp_path / "b.npz", **{c: np.arange(n, dtype=float) + i for i, c in
                                    enumerate(["a", "x", "y", "z"])})  # fmt: skip
    loaded = []
    monkeypatch.setattr(tables, "read_npz", lambda *a, **k: loaded.append(1) or {})
    with pytest.raises(ResourceLimitError, match=r"b.npz: the number of rows = 1_001 exceeds"):
        tables.read_table(tmp_path / "b.npz", what="babbling")
    assert not loaded  # refused from the headers
    (tmp_path / "b.csv").write_text("a,x,y,z\n" + "".join(f"{i},1,2,{i}\n" for i in range(n)))
    with pytest.raises(ResourceLimitError, match=r"b.csv: the number of rows = 1_001 exceeds"):
        tables.read_table(tmp_path / "b.csv", what="babbling")


@pytest.mark.parametrize(
    "call",
    [
        lambda: DMP(n_basis=5).fit(X, np.float64(-0.49)),
        lambda: ProcrustesAnalysis(reg=np.float64(-0.49)).fit(X, Y),
        lambda: __import__("lpalfd.skills.timing", fromlist=["x"]).check_limits(
            np.array([0.0, 0.49, 0.2]), np.zeros((3, 1)), velocity_limits=1.0
        ),
    ],
    ids=["dmp-dt", "pa-reg", "timing-t"],
)
def test_messages_show_plain_numbers(call):
    """numpy 2 writes np.float64(0.49): messages show 0.49."""
    from lpalfd.exceptions import LpalfdError

    with pytest.raises(LpalfdError) as exc:
        call()
    assert "np.float64" not in str(exc.value) and "0.49" in str(exc.value), str(exc.value)
