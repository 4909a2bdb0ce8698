"""Tests for lpalfd.skills.timing: derivatives, limit checks, time stretching."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.exceptions import DataError, LpalfdWarning
from lpalfd.skills.timing import check_limits, joint_derivatives, respect_limits, stretch_time

NAMES = ["a", "b"]


def traj(n: int = 401, duration: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, duration, n)
    return t, np.column_stack([np.sin(2 * t), 0.5 * t**2])


def test_derivatives_match_analytic() -> None:
    t, q = traj()
    qd, qdd = joint_derivatives(t, q)
    inner = slice(2, -2)
    np.testing.assert_allclose(qd[inner, 0], 2 * np.cos(2 * t[inner]), atol=1e-4)
    np.testing.assert_allclose(qd[inner, 1], t[inner], atol=1e-9)
    np.testing.assert_allclose(qdd[inner, 0], -4 * np.sin(2 * t[inner]), atol=1e-3)
    np.testing.assert_allclose(qdd[inner, 1], 1.0, atol=1e-6)


def test_uneven_sampling() -> None:
    t = np.sort(np.random.default_rng(0).uniform(0, 1, 200))
    qd, _ = joint_derivatives(t, np.column_stack([3 * t]))
    np.testing.assert_allclose(qd, 3.0, atol=1e-9)


def test_check_and_factor() -> None:
    t, q = traj()
    ok = check_limits(t, q, velocity_limits=10.0, acceleration_limits=10.0, joint_names=NAMES)
    assert ok.ok and ok.factor == 1.0
    bad = check_limits(t, q, velocity_limits=[1.0, 10.0], joint_names=NAMES)
    assert not bad.ok and bad.factor == pytest.approx(2.0, rel=1e-3) and "'a'" in bad.worst
    acc = check_limits(t, q, acceleration_limits=[1.0, 1.0], joint_names=NAMES)
    assert acc.factor == pytest.approx(2.0, rel=2e-3)  # sqrt(4 / 1)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.05, 5.0), st.floats(0.05, 5.0))
def test_stretch_respects_limits(vmax: float, amax: float) -> None:
    """Property: after stretching by the reported factor every limit holds."""
    t, q = traj(101)
    t2, check = respect_limits(
        t, q, velocity_limits=vmax, acceleration_limits=amax, action="stretch"
    )
    after = check_limits(t2, q, velocity_limits=vmax, acceleration_limits=amax)
    assert after.ok
    assert t2[-1] - t2[0] == pytest.approx(check.factor * (t[-1] - t[0]), rel=1e-6)


def test_warn_and_raise() -> None:
    t, q = traj()
    with pytest.warns(LpalfdWarning, match=r"factor >= 2"):
        t2, _ = respect_limits(t, q, velocity_limits=1.0, joint_names=NAMES)
    np.testing.assert_array_equal(t2, t)
    with pytest.raises(DataError, match="velocity of 'a'") as exc:
        respect_limits(t, q, velocity_limits=1.0, joint_names=NAMES, action="raise")
    assert "\n" not in str(exc.value)


def test_bad_input() -> None:
    t, q = traj(10)
    with pytest.raises(ValueError, match="increase strictly"):
        joint_derivatives(t[::-1], q)
    with pytest.raises(ValueError, match="one per joint"):
        check_limits(t, q, velocity_limits=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="> 0"):
        check_limits(t, q, velocity_limits=0.0)
    with pytest.raises(ValueError, match="factor"):
        stretch_time(t, -1.0)
