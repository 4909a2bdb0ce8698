"""Tests for lpalfd.skills.segmented: a long movement as several DMPs joined."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lpalfd.skills.dmp as dmp_module
from lpalfd.exceptions import FileFormatError
from lpalfd.skills.dmp import DMP
from lpalfd.skills.segmented import (
    SegmentedDMP,
    fit_long,
    rollout_deviation,
    segment_cuts,
)
from lpalfd.transfer.chain import fit_dmp
from lpalfd.transfer.defaults import DMP_PARAMS, PAPER_DMP_PARAMS


def _clip(duration: float, rate: float, seed: int = 0, width: float = 0.05) -> tuple:
    """Slow waves with a fast swing (1 rad in ~0.1 s) every 2 s, as a serve in a clip."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    f, p = rng.uniform(0.2, 0.8, 3), rng.uniform(0.0, 6.0, 3)
    y = 0.3 * np.sin(2 * np.pi * f * t[:, None] + p)
    for c in np.arange(1.5, duration, 2.0):
        y[:, 0] += np.tanh((t - c) / width)
    return y, 1.0 / rate


@pytest.fixture(scope="module")
def long_clip() -> tuple:
    return _clip(20.0, 50.0)


@pytest.fixture(scope="module")
def fitted(long_clip) -> SegmentedDMP:
    y, dt = long_clip
    return SegmentedDMP(2.0, n_basis=100, derivatives="spline", oversample=4).fit(y, dt)


def test_segments_reproduce_what_one_dmp_of_their_size_cannot(long_clip, fitted) -> None:
    """The same 100 basis functions over 20 s miss the swings; over each ~2 s they follow."""
    y, dt = long_clip
    single = DMP(n_basis=100, derivatives="spline", oversample=4).fit(y, dt)
    e_single = rollout_deviation(single, [y], [dt])
    e_seg = rollout_deviation(fitted, [y], [dt])
    assert fitted.n_segments == 10
    assert e_single.max() > 0.1 and e_seg.max() < 0.01 * e_single.max(), (
        e_single.max(),
        e_seg.max(),
    )
    # the defaults of a rollout are the whole movement's
    r = fitted.rollout(start_velocity=fitted.start_velocity_)
    assert r.y.shape == y.shape and r.t[-1] == pytest.approx((len(y) - 1) * dt)
    np.testing.assert_array_equal(r.y[0], y[0])
    assert fitted.duration_ == pytest.approx((len(y) - 1) * dt)


def test_the_joined_rollout_is_continuous(long_clip, fitted) -> None:
    """No step at a join larger than the movement's own steps there (position), and the
    velocity continues (each segment starts with the velocity it was fitted with)."""
    y, dt = long_clip
    r = fitted.rollout(start_velocity=fitted.start_velocity_)
    cuts = np.round(fitted.fractions * (len(y) - 1)).astype(int)[1:-1]
    steps = np.abs(np.diff(r.y, axis=0)).max(axis=1)
    demo_steps = np.abs(np.diff(y, axis=0)).max(axis=1)
    for c in cuts:
        assert steps[c - 1] <= 1.5 * demo_steps[c - 1] + 1e-4
        assert steps[c] <= 1.5 * demo_steps[c] + 1e-4
    dv = np.abs(np.diff(r.yd, axis=0)).max(axis=1)
    typical = np.abs(np.diff(np.gradient(y, dt, axis=0), axis=0)).max()
    assert dv[cuts - 1].max() <= typical + 1e-3


def test_cuts_fall_where_the_motion_is_slowest() -> None:
    """A movement that rests around 2.1 s and 3.9 s is cut there, not at 2 s / 4 s."""
    dt = 0.02
    t = np.arange(0.0, 6.0 + 1e-9, dt)
    speed = 1.0 + 0.0 * t
    for rest in (2.1, 3.9):
        speed[np.abs(t - rest) < 0.05] = 0.0
    y = np.column_stack([np.cumsum(speed) * dt, np.sin(t)])
    y[:, 1] *= 0.0  # only the moving joint decides
    cuts = segment_cuts(y, dt, 2.0)
    assert len(cuts) == 4 and cuts[0] == 0 and cuts[-1] == len(y) - 1
    assert abs(t[cuts[1]] - 2.1) <= 0.05 and abs(t[cuts[2]] - 3.9) <= 0.05
    # a movement shorter than 1.5 segments is one segment
    assert segment_cuts(y[:60], dt, 2.0) == [0, 59]


def test_new_start_goal_duration_and_period(long_clip, fitted) -> None:
    y, dt = long_clip
    v0 = fitted.start_velocity_
    base = fitted.rollout(start_velocity=v0).y
    # a start and goal moved alike move the whole movement (the DMP is translation
    # equivariant, the offsets are spread over the joins)
    c = np.array([0.1, -0.2, 0.05])
    moved = fitted.rollout(start=y[0] + c, goal=fitted.goal_ + c, start_velocity=v0).y
    np.testing.assert_allclose(moved, base + c, atol=1e-9)
    # twice the duration: the same path at half the speed
    slow = fitted.rollout(duration=2 * fitted.duration_, start_velocity=v0 / 2)
    assert slow.y.shape[0] == 2 * (len(y) - 1) + 1
    assert np.abs(slow.y[::2] - base).max() < 2e-3
    # another period: interpolated between the segments' samples
    other = fitted.rollout(dt=0.013, start_velocity=v0)
    n = round(fitted.duration_ / 0.013) + 1
    assert other.y.shape == (n, 3)
    ref = np.column_stack(
        [np.interp(other.t, np.arange(len(y)) * dt, base[:, j]) for j in range(3)]
    )
    assert np.abs(other.y - ref).max() < 0.02


def test_round_trip_is_exact_and_broken_files_are_refused(fitted) -> None:
    doc = json.loads(json.dumps(fitted.to_dict()))
    back = SegmentedDMP.from_dict(doc)
    v0 = fitted.start_velocity_
    np.testing.assert_array_equal(
        back.rollout(start_velocity=v0).y, fitted.rollout(start_velocity=v0).y
    )
    broken = json.loads(json.dumps(doc))
    broken["segments"][3]["fitted"]["start"][0] += 0.5
    with pytest.raises(FileFormatError, match="segment 3 does not start"):
        SegmentedDMP.from_dict(broken, "skill.json")
    with pytest.raises(FileFormatError, match="non-empty list"):
        SegmentedDMP.from_dict(doc | {"segments": []})
    with pytest.raises(FileFormatError, match="not a serialised SegmentedDMP"):
        SegmentedDMP.from_dict({"format": "lpalfd.DMP"})


def test_fit_long_segments_only_what_one_dmp_cannot_reproduce(monkeypatch) -> None:
    """With the tried basis counts unable to follow the swings, fit_long measures the
    segment lengths and keeps the best; a movement one DMP reproduces stays one DMP, and
    a fixed count (the paper's form) is never segmented."""
    y, dt = _clip(12.0, 25.0)
    monkeypatch.setattr(dmp_module, "AUTO_N_BASIS", (25, 50))
    m = fit_long(y, dt, **DMP_PARAMS)
    assert isinstance(m, SegmentedDMP)
    report = dict(m.fit_report_)
    assert set(report) == {0.0, 0.5, 1.0, 2.0, 4.0}
    assert report[m.segment_s] == min(report.values()) < 0.2 * report[0.0]
    # the same through the chain's fit_dmp, and a fixed count stays one DMP
    assert isinstance(fit_dmp([y], [dt]), SegmentedDMP)
    assert isinstance(fit_dmp([y], [dt], dmp_params=PAPER_DMP_PARAMS), DMP)
    monkeypatch.undo()
    short, dt_s = _clip(3.0, 30.0, width=0.3)
    one = fit_long(short, dt_s, **DMP_PARAMS)
    assert isinstance(one, DMP) and not hasattr(one, "fit_report_")
