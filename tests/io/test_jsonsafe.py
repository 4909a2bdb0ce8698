"""Strict JSON out and in: non-finite numbers refused with their key path, numpy converted."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.exceptions import DataError, FileFormatError, ResourceLimitError
from lpalfd.io.jsonsafe import dumps_strict, loads_strict, read_json, to_jsonable, write_json


def test_numpy_converted() -> None:
    obj = {
        "a": np.float64(1.5),
        "b": np.int32(3),
        "c": np.array([[1.0, 2.0]]),
        "d": np.bool_(True),
        "e": (1, 2),
        "f": np.array(["x", "y"]),
    }
    assert to_jsonable(obj) == {
        "a": 1.5,
        "b": 3,
        "c": [[1.0, 2.0]],
        "d": True,
        "e": [1, 2],
        "f": ["x", "y"],
    }
    assert type(to_jsonable(np.int64(3))) is int


@pytest.mark.parametrize(
    "obj, where",
    [
        (
            {"demonstrations": [{"joints": np.array([[0, 1]] * 3 + [[0, np.nan]])}]},
            "demonstrations[0].joints[3][1]",
        ),
        (
            {"demonstrations": [{"joints": [[0.0, 1.0], [0.0, math.inf]]}]},
            "demonstrations[0].joints[1][1]",
        ),
        ({"score": np.float32(np.nan)}, "score"),
        ({"my key": [1.0, -math.inf]}, "['my key'][1]"),
        (float("nan"), "the value"),
        (np.array(np.inf), "the value"),
    ],
)
def test_non_finite_refused_with_key_path(obj: object, where: str) -> None:
    with pytest.raises(DataError) as info:
        dumps_strict(obj)
    msg = str(info.value)
    assert msg.startswith(where + " is ") and "\n" not in msg


@pytest.mark.parametrize(
    "obj, match",
    [
        ({1: "a"}, "key 1 of type int"),
        ({"p": Path("x")}, "p is a PosixPath|p is a WindowsPath"),
        ({"c": np.array([1j])}, "dtype complex128"),
        ({"s": {1, 2}}, "s is a set"),
    ],
)
def test_unsupported_refused(obj: object, match: str) -> None:
    with pytest.raises(DataError, match=match):
        dumps_strict(obj)


def test_cycle_refused() -> None:
    a: list = []
    a.append(a)
    with pytest.raises(DataError, match="nested deeper"):
        dumps_strict(a)


def test_write_json_atomic_and_untouched_on_error(tmp_path: Path) -> None:
    out = tmp_path / "report.json"
    write_json(out, {"rmse": np.float64(0.01), "name": "ü"})
    text = out.read_text(encoding="utf-8")
    assert text.endswith("}\n") and "ü" in text
    assert json.loads(text) == {"rmse": 0.01, "name": "ü"}
    before = out.read_bytes()
    with pytest.raises(DataError, match="rows\\[2\\]"):
        write_json(out, {"rmse": 0.02, "rows": [1.0, 2.0, float("nan")]})
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


@pytest.mark.parametrize(
    "text, match",
    [
        ("[NaN]", "NaN is not a JSON number"),
        ('{"a": Infinity}', "Infinity is not a JSON number"),
        ("[-Infinity]", "-Infinity"),
        ("[1e400]", "too large"),
        ('{"a": 1, "a": 2}', "'a' appears twice"),
        ('{"a": }', "line 1 column 7"),
        ("[" + "1" * 5000 + "]", "too many digits"),
        (b"\xff\xfe", "not UTF-8"),
    ],
)
def test_loads_strict_refuses(text: str | bytes, match: str) -> None:
    with pytest.raises(FileFormatError, match=match) as info:
        loads_strict(text, what="model.json")
    assert str(info.value).startswith("model.json: ")


def test_loads_strict_depth() -> None:
    assert loads_strict("[[[1]]]", max_depth=3) == [[[1]]]
    with pytest.raises(ResourceLimitError, match="nested deeper than the limit of 2"):
        loads_strict("[[[1]]]", max_depth=2)
    with pytest.raises(ResourceLimitError):
        loads_strict("[" * 100_000 + "]" * 100_000)


def test_read_json(tmp_path: Path) -> None:
    f = tmp_path / "d.json"
    f.write_bytes(b'\xef\xbb\xbf{"a": [1, 2.5]}')  # a BOM, as some editors write
    assert read_json(f) == {"a": [1, 2.5]}
    with pytest.raises(ResourceLimitError, match="bytes"):
        read_json(f, max_bytes=5)
    with pytest.raises(FileNotFoundError, match=r"missing.json"):
        read_json(tmp_path / "missing.json")
    f.write_text("[NaN]")
    with pytest.raises(FileFormatError, match=r"d.json"):
        read_json(f)


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=50)
@given(json_values)
def test_round_trip(value: object) -> None:
    assert loads_strict(dumps_strict(value)) == value
