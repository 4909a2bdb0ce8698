"""Gross outliers of the babbling (issue 24): found and dropped, nothing else touched."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.correspondence.babbling import babble
from lpalfd.kinematics.learned import find_outliers
from lpalfd.kinematics.registry import load_arm


@pytest.fixture(scope="module")
def meka():
    arm = load_arm("meka")
    home = (arm.lower + arm.upper) / 2
    q, x = babble(arm, home, 2000, spread=0.6, random_state=0)
    return arm, q, x


def _jumps(x: np.ndarray, share: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.permutation(x.shape[0])[: int(share * x.shape[0])])
    d = rng.normal(size=(idx.size, 3))
    out = x.copy()
    out[idx] += d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.05, 0.2, (idx.size, 1))
    return out, idx


@pytest.mark.parametrize("noise", [0.0, 0.001, 0.003])
def test_clean_and_gaussian_babbling_loses_nothing(meka, noise: float) -> None:
    _, q, x = meka
    xn = x + np.random.default_rng(1).normal(0, noise, x.shape)
    bad, cutoff = find_outliers(q, xn)
    assert bad.size == 0
    assert cutoff >= 0.01


@pytest.mark.parametrize(("noise", "share"), [(0.001, 0.01), (0.003, 0.01), (0.001, 0.05)])
def test_marker_jumps_are_found_exactly(meka, noise: float, share: float) -> None:
    _, q, x = meka
    xn = x + np.random.default_rng(2).normal(0, noise, x.shape)
    xo, idx = _jumps(xn, share, seed=3)
    bad, _ = find_outliers(q, xo)
    assert np.array_equal(bad, idx)
