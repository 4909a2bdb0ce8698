"""Cropping a demonstration by seconds or frames (lpalfd fit/transfer --start/--end)."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.exceptions import DataError
from lpalfd.io.tables import Demo, crop_demo, parse_clip_time


def _demo() -> Demo:
    t = 3.0 + np.arange(100) / 30.0  # a clip whose times start at 3 s (C3D first frame)
    return Demo("clip", t, joints=np.column_stack([t, -t, 2 * t, t**2]))


def test_seconds_count_from_the_first_sample_and_frames_from_zero() -> None:
    d = _demo()
    a = crop_demo(d, "1", "2s")
    assert a.t[0] == pytest.approx(4.0) and a.t[-1] == pytest.approx(5.0)
    assert a.t.size == 31 and np.array_equal(a.joints, d.joints[30:61])
    b = crop_demo(d, "30f", "60f")
    assert np.array_equal(b.t, a.t) and b.name == "clip"
    c = crop_demo(d, end="10f")
    assert c.t.size == 11 and c.t[0] == d.t[0]
    # the original is untouched
    assert d.t.size == 100


@pytest.mark.parametrize(
    ("start", "end", "match"),
    [
        ("2", "1", "keep 0 sample"),
        ("99f", None, "keep 1 sample"),
        ("abc", None, "seconds .* or a frame"),
        ("-1", None, ">= 0"),
        ("2.5f", None, "whole frame"),
    ],
)
def test_bad_crops_are_one_line(start, end, match) -> None:
    with pytest.raises(DataError, match=match) as exc:
        crop_demo(_demo(), start, end)
    assert "\n" not in str(exc.value)


def test_parse() -> None:
    assert parse_clip_time(" 2.5S ") == (2.5, "s")
    assert parse_clip_time("75f") == (75.0, "f")
