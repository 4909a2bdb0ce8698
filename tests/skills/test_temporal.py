"""Temporal alignment of demonstrations (DTW) before the DMP fit."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.skills.temporal import align_to_first, apply_warp, dtw_path, warp_indices


def test_dtw_path_is_monotone_and_complete() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(30, 2)), rng.normal(size=(45, 2))
    path = dtw_path(a, b)
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (29, 44)
    steps = np.diff(path, axis=0)
    assert np.all(steps >= 0) and np.all(steps.sum(axis=1) >= 1) and np.all(steps <= 1)


def test_warp_undoes_a_known_time_distortion() -> None:
    t = np.linspace(0, 1, 200)
    ref = np.column_stack([np.sin(2 * np.pi * t), np.cos(3 * np.pi * t)])
    warped_time = t**1.5  # the same curve, traced with another timing
    other = np.column_stack([np.sin(2 * np.pi * warped_time), np.cos(3 * np.pi * warped_time)])
    aligned = apply_warp(other, warp_indices(ref, other))
    before = np.abs(other - ref).max()
    after = np.abs(aligned - ref).max()
    assert after < 0.05 < before


def test_align_to_first_keeps_the_reference_and_lengths() -> None:
    rng = np.random.default_rng(1)
    trajs = [rng.normal(size=(50, 3)).cumsum(axis=0) for _ in range(3)]
    out = align_to_first(trajs)
    np.testing.assert_array_equal(out[0], trajs[0])
    assert all(o.shape == trajs[0].shape for o in out)
    with pytest.raises(ValueError, match="warps"):
        align_to_first(trajs, warps=[np.zeros(50)])
    with pytest.raises(ValueError, match="NaN"):
        dtw_path(np.full((3, 2), np.nan), np.zeros((3, 2)))
