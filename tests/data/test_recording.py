"""Babbling recorded as a continuous motion (issue 24): lag, re-pairing, blocked hold-outs,
the region unit, the estimate's floor. Tested where the model is wrong: lagged, noisy
positions on a smooth walk."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.data.recording import estimate_lag, recording_coverage, repair, time_blocks
from lpalfd.kinematics.learned import (
    BabbledArm,
    holdout_blocks,
    learn_forward_model,
    volume_gap,
)
from lpalfd.kinematics.registry import load_arm


def _walk(rate: float, n: int, lag: float, noise: float = 0.001, seed: int = 0):
    """A smooth walk of the shipped Meka arm (triangle waves of drifting speed, about
    0.8 rad/s) sampled at ``rate``; the positions ``lag`` s behind the joints."""
    arm = load_arm("meka")
    rng = np.random.default_rng(seed)
    home = (arm.lower + arm.upper) / 2
    w = 2.0 + rng.uniform(-0.5, 0.5, 4)
    phase = rng.uniform(0, 2 * np.pi, 4)

    def q_at(t: np.ndarray) -> np.ndarray:
        theta = phase + np.outer(t, w) + 0.3 * np.sin(np.outer(t, w / 7))
        return np.clip(home + 0.6 * (2 / np.pi) * np.arcsin(np.sin(theta)), arm.lower, arm.upper)

    t = np.arange(n) / rate
    q = q_at(t)
    x = arm.fk(q_at(t - lag)) + rng.normal(0, noise, (n, 3))
    return arm, t, q, x


@pytest.mark.parametrize(("rate", "n"), [(10.0, 600), (100.0, 1500)])
def test_lag_found_within_2_ms(rate: float, n: int) -> None:
    _, t, q, x = _walk(rate, n, 0.020)
    est = estimate_lag(t, q, x)
    assert est.measured
    assert abs(est.lag_s - 0.020) < 0.002
    assert est.residual_m < 0.5 * est.residual_zero_m  # re-pairing explains the misfit


def test_no_lag_is_found_as_zero() -> None:
    _, t, q, x = _walk(10.0, 600, 0.0)
    est = estimate_lag(t, q, x)
    assert abs(est.lag_s) < 0.002


def test_a_still_recording_is_not_measurable() -> None:
    arm, t, _, _ = _walk(10.0, 400, 0.0)
    rng = np.random.default_rng(1)
    q = np.tile((arm.lower + arm.upper) / 2, (t.size, 1)) + rng.normal(0, 1e-3, (t.size, 4))
    x = arm.fk(q) + rng.normal(0, 1e-3, (t.size, 3))
    est = estimate_lag(t, q, x)
    assert not est.measured and est.lag_s == 0.0
    assert any("not measurable" in n or "bound" in n for n in est.notes)


def test_repair_interpolates_within_segments_only() -> None:
    t = np.r_[np.arange(0, 1, 0.01), np.arange(2, 3, 0.01)]  # a 1 s gap
    q = np.column_stack([np.sin(t), t**2])
    out, keep = repair(t, q, 0.013)
    want = np.column_stack([np.sin(t - 0.013), (t - 0.013) ** 2])
    assert np.allclose(out[keep], want[keep], atol=1e-6)
    # the first sample of each segment has no joints 13 ms before it
    assert not keep[:2].any() and not keep[100:102].any() and keep[2:100].all()


@settings(max_examples=25, deadline=None)
@given(st.integers(50, 400), st.floats(0.05, 0.4), st.integers(0, 5))
def test_blocked_holdout_keeps_a_guard_band(n: int, frac: float, seed: int) -> None:
    t = np.sort(np.random.default_rng(seed).uniform(0, 100, n))
    for n_blocks in (20, None):
        test, train = holdout_blocks(t, frac, random_state=seed, n_blocks=n_blocks)
        assert test.size and train.size
        assert not set(test) & set(train)
        width = (t.max() - t.min()) / (
            n_blocks or max(int(100 / max(10 * np.median(np.diff(t)), 0.5)), 10)
        )
        gap = np.min(np.abs(t[test][:, None] - t[train][None, :]))
        assert gap >= width / 2 - 1e-9  # half a block
    for tr, te in time_blocks(t, 5, block=2.0):
        assert np.min(np.abs(t[te][:, None] - t[tr][None, :])) > 1.0


def test_volume_gap_is_the_gap_of_random_babbling_and_of_a_walks_passes() -> None:
    rng = np.random.default_rng(0)
    box = rng.uniform(0, 1, (4000, 4))
    from scipy.spatial import cKDTree

    nn = np.median(cKDTree(box).query(box, k=2)[0][:, 1])
    assert 0.7 * nn < volume_gap(box) < 1.3 * nn
    _, _, q, _ = _walk(100.0, 4000, 0.0)
    qs = (q - q.min(0)) / np.ptp(q, axis=0)
    nn_walk = np.median(cKDTree(qs).query(qs, k=2)[0][:, 1])
    assert volume_gap(qs) > 3 * nn_walk  # a step of the walk is not the region's unit
    # a random babbling fills its box; 40 s of a walk visit a part of its cells
    assert recording_coverage(box)["share"] > 0.95 > recording_coverage(q)["share"]


def test_dense_recording_unit_is_the_regions_not_the_time_steps() -> None:
    _, _, q, x = _walk(100.0, 4000, 0.0)
    _, _, q2, _ = _walk(100.0, 4000, 0.0, seed=1)  # another walk over the same box
    plain, rec = BabbledArm(q, x), BabbledArm(q, x, recording=True)
    # the old unit (one 10 ms step): nearly all of another walk "outside"
    assert np.mean(plain.distance_to_babbling(q2[::10]) > 3) > 0.95
    assert np.mean(rec.distance_to_babbling(q2[::10]) > 3) < 0.8
    assert np.all(rec.distance_to_babbling(q[5::10]) < 1)  # its own samples: inside
    # 10x denser sampling of the same path: the unit shrinks like N^(-1/4), not 10x
    dec = BabbledArm(q[::10], x[::10], recording=True)
    assert 0.4 < rec.spacing / dec.spacing < 0.8
    assert plain.spacing / BabbledArm(q[::10], x[::10]).spacing < 0.2


def test_floor_lifts_the_estimate_where_a_lag_biases_the_model() -> None:
    arm, t, q, x = _walk(100.0, 3000, 0.030, noise=0.0005)
    model = learn_forward_model(q, x, times=t, basis="none")
    truth = np.linalg.norm(model.fk(q[::10]) - arm.fk(q[::10]), axis=1).mean()
    plain = learn_forward_model(q, x, basis="none")
    assert plain.fk_uncertainty(q[::10]).mean() < 0.8 * truth  # fooled by the neighbours
    assert model.error_floor > 0
    assert model.fk_uncertainty(q[::10]).mean() >= 0.8 * truth
    assert model.params()["recording"] is True


def test_even_rows_spread_a_lingering_recording_over_its_region() -> None:
    """A recording that lingers in one corner (slow there, or passing it again and
    again) weighs it in every mean; one row per visited cell is spread as a random
    babbling of the same region would be (the workspace alignment's rows, issue 24)."""
    from lpalfd.kinematics.learned import even_rows

    rng = np.random.default_rng(0)
    box = rng.uniform(0, 1, (3000, 4))
    corner = rng.uniform(0, 0.2, (6000, 4))  # twice as many rows in 1/625 of the box
    q = np.vstack([box, corner])
    rows = even_rows(q)
    assert np.all(np.diff(rows) > 0) and rows.max() < q.shape[0]
    assert np.abs(q.mean(axis=0) - 0.5).max() > 0.25  # the raw mean is pulled to the corner
    assert np.abs(q[rows].mean(axis=0) - 0.5).max() < 0.05
    # on a random babbling: a row per cell of about 5 samples (4^4 here), the same spread
    even = even_rows(box)
    assert even.size == 4**4
    assert np.abs(box[even].mean(axis=0) - 0.5).max() < 0.05


def test_sharp_turns_are_where_the_joints_reverse_within_a_sample() -> None:
    from lpalfd.data.recording import sharp_turns

    t = np.arange(0, 60, 0.1)  # 10 Hz
    rng = np.random.default_rng(0)
    smooth = np.sin(0.3 * t) + 1e-4 * rng.normal(size=t.size)  # encoder noise
    tri = (2 / np.pi) * np.arcsin(np.sin(0.5 * t))  # reverses instantly every 2 pi s
    q = np.column_stack([smooth, tri])
    mask = sharp_turns(t, q, share=0.02)
    kinks = np.pi / 0.5 * (np.arange(10) + 0.5)  # the triangle's turn-arounds
    kinks = kinks[kinks < t[-1]]
    near = np.min(np.abs(t[:, None] - kinks[None, :]), axis=1) <= 0.2 + 1e-9  # 2 samples
    assert mask.sum() <= 3 * 0.02 * t.size + 3
    assert near[mask].all() and mask[np.argmin(np.abs(t - kinks[0]))]  # at the turns, each


def test_even_rows_keep_every_row_of_a_recording_too_small_for_its_grid() -> None:
    from lpalfd.kinematics.learned import even_rows

    q = np.random.default_rng(1).uniform(0, 1, (1454, 7))  # the Franka bag's size
    np.testing.assert_array_equal(even_rows(q), np.arange(1454))
