"""Tests for lpalfd.data.units.check_units."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lpalfd.data.units import check_units
from lpalfd.exceptions import LpalfdWarning


def test_metres_and_radians_pass() -> None:
    rng = np.random.default_rng(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_units(rng.uniform(-1, 1, (100, 3)), "xyz", "position") == []
        assert check_units(rng.uniform(-3, 3, (100, 4)), list("abcd"), "joint") == []


def test_millimetres_and_degrees_named() -> None:
    x = np.column_stack([np.linspace(-500, 500, 10), np.zeros(10), np.full(10, 0.3)])
    with pytest.warns(LpalfdWarning, match=r"bag.csv: column\(s\) x in .*millimetres") as rec:
        assert check_units(x, "xyz", "position", source="bag.csv") == ["x"]
    assert "y in" not in str(rec[0].message)
    q = np.column_stack([np.linspace(-90, 90, 10), np.linspace(-1, 1, 10)])
    with pytest.warns(LpalfdWarning, match="j1 in .*degrees"):
        assert check_units(q, ["j1", "j2"], "joint") == ["j1"]
    assert check_units(q, ["j1", "j2"], "joint", warn=False) == ["j1"]


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="column names"):
        check_units(np.zeros((3, 2)), ["a"], "joint")
    with pytest.raises(ValueError, match="kind"):
        check_units(np.zeros((3, 1)), ["a"], "speed")
