"""Checked configuration readers: types checked, never coerced; one line naming the key."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lpalfd.exceptions import ConfigError
from lpalfd.io.values import get_bool, get_float, get_int, get_list_of, get_str

W = "robot.toml [fit]"


def _fit(text: str) -> dict:
    return tomllib.loads("[fit]\n" + text)["fit"]


def _refused(fn, sec, key, *, match: str, **kw) -> str:
    with pytest.raises(ConfigError, match=match) as info:
        fn(sec, key, W, **kw)
    msg = str(info.value)
    assert msg.startswith(f"{W} {key}") and "\n" not in msg
    return msg


def test_bool() -> None:
    assert get_bool(_fit("refit = false"), "refit", W) is False
    assert get_bool({}, "refit", W, default=True) is True
    msg = _refused(get_bool, _fit('refit = "false"'), "refit", match="true or false")
    assert "'false' (a string)" in msg
    _refused(get_bool, _fit("refit = 0"), "refit", match="an integer")


def test_int() -> None:
    assert get_int(_fit("seed = 3"), "seed", W) == 3
    assert get_int({"seed": np.int64(4)}, "seed", W) == 4
    _refused(get_int, _fit("seed = 1.7"), "seed", match=r"got 1\.7 \(a float\)")
    msg = _refused(get_int, _fit("cv = 2.0"), "cv", match="an integer")
    assert "write 2" in msg
    _refused(get_int, _fit("cv = 2.9"), "cv", match="an integer")
    _refused(get_int, _fit("seed = true"), "seed", match="a boolean")  # bool is not an int
    _refused(get_int, _fit('seed = "1"'), "seed", match="a string")
    _refused(get_int, _fit("cv = 1"), "cv", match=">= 2", minimum=2)
    _refused(get_int, _fit("cv = 99"), "cv", match=r"in \[2, 10\]", minimum=2, maximum=10)


def test_float() -> None:
    assert get_float(_fit("workspace_tolerance = 0.05"), "workspace_tolerance", W) == 0.05
    v = get_float(_fit("tol = 1"), "tol", W)  # an int is an exact float
    assert v == 1.0 and type(v) is float
    for text in ("tol = nan", "tol = inf", "tol = -inf"):
        _refused(get_float, _fit(text), "tol", match="finite")
    _refused(get_float, _fit("tol = -0.1"), "tol", match=">= 0", minimum=0.0)
    _refused(get_float, _fit("tol = 0.0"), "tol", match="> 0", minimum=0.0, min_inclusive=False)
    _refused(
        get_float,
        _fit("holdout = 0.5"),
        "holdout",
        match=r"in \[0, 0.5\)",
        minimum=0.0,
        maximum=0.5,
        max_inclusive=False,
    )
    _refused(get_float, _fit("tol = true"), "tol", match="a boolean")
    _refused(get_float, _fit('tol = "0.1"'), "tol", match="a string")
    # finite=False lets inf through, but NaN is still refused when bounded
    assert get_float(_fit("t = inf"), "t", W, finite=False) == math.inf
    _refused(get_float, _fit("t = nan"), "t", match="finite", finite=False, minimum=0.0)


def test_str() -> None:
    assert (
        get_str(_fit('mode = "affine"'), "mode", W, choices=["translation", "affine"]) == "affine"
    )
    _refused(get_str, _fit('mode = "afine"'), "mode", match="one of", choices=["affine"])
    _refused(get_str, _fit("mode = 3"), "mode", match="a string")
    _refused(get_str, _fit('mode = ""'), "mode", match="empty")


def test_required_key() -> None:
    _refused(get_int, {}, "seed", match="is required")
    with pytest.raises(ConfigError, match="must be a table"):
        get_int([1], "seed", W)  # type: ignore[arg-type]


def test_list_of() -> None:
    assert get_list_of(_fit("n_min = [10, 20]"), "n_min", W, int, minimum=2) == [10, 20]
    assert get_list_of(_fit("c = [1, 0.5]"), "c", W, float) == [1.0, 0.5]
    msg = _refused(get_list_of, _fit("n_min = [10, 4.5]"), "n_min", match="an integer", kind=int)
    assert "n_min[1]" in msg
    _refused(get_list_of, _fit("n_min = [10, 1]"), "n_min", match=">= 2", kind=int, minimum=2)
    _refused(get_list_of, _fit("n_min = []"), "n_min", match="at least 1", kind=int)
    _refused(get_list_of, _fit("n_min = 3"), "n_min", match="a list of", kind=int)
    _refused(get_list_of, _fit('j = ["a", "a"]'), "j", match="twice", kind=str, unique=True)
    _refused(
        get_list_of, _fit("h = [1, 2]"), "h", match="exactly 3", kind=float, min_len=3, max_len=3
    )
    _refused(get_list_of, _fit("c = [0.1, nan]"), "c", match="finite", kind=float)
    with pytest.raises(TypeError):
        get_list_of({"a": [1]}, "a", W, complex)


scalars = st.one_of(
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.none(),
)


@given(scalars)
def test_no_coercion_property(value: object) -> None:
    """Each reader returns the value unchanged when its type is right and refuses it
    otherwise: nothing is ever converted from another type."""
    sec = {"k": value}
    is_int = isinstance(value, int) and not isinstance(value, bool)
    for fn, ok in (
        (get_bool, isinstance(value, bool)),
        (get_int, is_int),
        (get_float, is_int or (isinstance(value, float) and math.isfinite(value))),
        (get_str, isinstance(value, str) and bool(value.strip())),
    ):
        if ok:
            assert fn(sec, "k", W) == value
        else:
            with pytest.raises(ConfigError, match=r"^robot\.toml \[fit\] k "):
                fn(sec, "k", W)
