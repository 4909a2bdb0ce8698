"""Damaged motion-capture files: refused in one line within seconds, never read silently.

bvhio loops forever at an unexpected end of file and reads unknown channels, extra
values and rows past ``Frames:`` without a word; ezc3d reads a truncated C3D as a
shorter one. Every case is refused before a demonstration is made of it.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_user_error, snapshot
from lpalfd.data.mocap import bvh_keypoints, c3d_keypoints
from lpalfd.exceptions import FileFormatError, LpalfdError, ResourceLimitError

pytest.importorskip("bvhio")

CH6 = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"


def bvh_text(n_frames: int = 30, *, declared: int | None = None, channel: str = "Xrotation",
             extra: int = 0, depth: int = 3, frame_time: str = "0.02") -> str:  # fmt: skip
    """A chain Hips -> J0 -> J1 ... (6 + 3 (depth - 1) channels) with random motion."""
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", CH6]
    for j in range(depth - 1):
        lines += [f"JOINT J{j}", "{", "OFFSET 0 10 0", f"CHANNELS 3 Zrotation {channel} Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 10 0", "}"] + ["}"] * depth
    n_ch = 6 + 3 * (depth - 1)
    frames = n_frames if declared is None else declared
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"]
    rng = np.random.default_rng(0)
    lines += [" ".join(f"{v:.4f}" for v in rng.normal(size=n_ch + extra)) for _ in range(n_frames)]
    return "\n".join(lines) + "\n"


@contextmanager
def deadline(seconds: float) -> Iterator[None]:
    """Fail (not hang) when the body runs longer than ``seconds`` (bvhio's loop is Python)."""

    def expire(*_: object) -> None:
        raise TimeoutError(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


GOOD = bvh_text()


def first_value(text: str, token: str) -> str:
    """``text`` with the first motion value replaced by ``token``."""
    head, rows = text.split("Frame Time: 0.02\n")
    _first, rest = rows.split(" ", 1)
    return f"{head}Frame Time: 0.02\n{token} {rest}"


MOTION_AT = GOOD.index("MOTION")

# name -> (text, the words the message must have)
HANGS = {
    "empty": ("", "empty"),
    "blank lines": ("\n \n\n", "ends where HIERARCHY"),
    "no MOTION": (GOOD[:MOTION_AT], "ends where MOTION"),
    "Frames: over the rows": (bvh_text(30, declared=45), "'Frames: 45' but the file has 30"),
    "Frames: 1e12": (bvh_text(30, declared=10**12), "exceeds the limit"),
    "cut in the hierarchy": (GOOD[:150], "line"),
}
SILENT = {
    "Frames: under the rows": (bvh_text(30, declared=20), "more motion rows than 'Frames: 20'"),
    "unknown channel": (bvh_text(channel="Wrotation"), "unknown channel 'Wrotation'"),
    "extra value in a row": (bvh_text(extra=1), "has 13 values, the hierarchy has 12 channels"),
    "cut in a row": (GOOD[: len(GOOD) - 40], "values"),
    "Frame Time: nan": (bvh_text(frame_time="nan"), "Frame Time: must be finite"),
    "Frame Time: 0": (bvh_text(frame_time="0"), "Frame Time: 0 s must be > 0"),
    "one frame": (bvh_text(1), "at least 2 frames"),
    "nested 5000 deep": (bvh_text(2, depth=5000), "nested deeper than the limit"),
    "nan value": (first_value(GOOD, "nan"), "must be finite"),
    "1e400 value": (first_value(GOOD, "1e400"), "must be finite"),
    "1e30 value": (first_value(GOOD, "1e30"), "1e30 is beyond +-1e+06"),
    "fullwidth digit": (first_value(GOOD, "\uff11"), "must be numbers"),
    "arabic-indic digit": (first_value(GOOD, "\u0661"), "must be numbers"),
    "underscore digit": (first_value(GOOD, "1_0"), "must be numbers"),
}


@pytest.mark.parametrize("name", [*HANGS, *SILENT])
def test_damaged_bvh_refused_in_one_line(tmp_path: Path, name: str) -> None:
    text, needle = {**HANGS, **SILENT}[name]
    p = tmp_path / "bad.bvh"
    p.write_text(text)
    with deadline(10), pytest.raises(LpalfdError) as exc:
        bvh_keypoints(p)
    msg = str(exc.value)
    assert isinstance(exc.value, FileFormatError | ResourceLimitError)
    assert str(p) in msg and needle in msg and "\n" not in msg, msg


def test_good_bvh_still_read(tmp_path: Path) -> None:
    """The scan refuses nothing bvhio reads right (and its frame count is the file's)."""
    p = tmp_path / "ok.bvh"
    p.write_text(bvh_text(30).replace("Hips", "Hips\n\n", 1))  # blank lines are legal
    with pytest.raises(LpalfdError, match="no joint for 'shoulder'"):
        bvh_keypoints(p)  # it got past the scan and bvhio: the arm's names are absent
    joints = {"shoulder": "J0", "elbow": "J1", "wrist": "Hips", "other_shoulder": "Hips"}
    t, pts = bvh_keypoints(p, joints=joints)
    assert t.size == 30 and pts["elbow"].shape == (30, 3)
    np.testing.assert_allclose(np.diff(t), 0.02)


def test_truncated_c3d_refused(tmp_path: Path) -> None:
    ezc3d = pytest.importorskip("ezc3d")

    def write_c3d(path: Path, n: int) -> None:
        names = ["LSHO", "LELB", "LWRA", "RSHO"]
        c3d = ezc3d.c3d()
        c3d["parameters"]["POINT"]["RATE"]["value"] = [50.0]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
        data = np.ones((4, len(names), n))
        data[:3] = np.random.default_rng(0).normal(size=(3, len(names), n))
        c3d["data"]["points"] = data
        c3d.write(str(path))

    write_c3d(tmp_path / "full.c3d", 150)
    t, _pts, _u = c3d_keypoints(tmp_path / "full.c3d")
    assert t.size == 150
    data = (tmp_path / "full.c3d").read_bytes()
    (tmp_path / "half.c3d").write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError, match=r"declares 150 frames but the file holds \d+"):
        c3d_keypoints(tmp_path / "half.c3d")
    c3d = ezc3d.c3d(str(tmp_path / "full.c3d"))
    pts = c3d["data"]["points"]
    pts[0, 1, 50] = 1e30  # LELB at frame 50: was clipped as a glitch (reported at frame 0)
    c3d["data"]["points"] = pts
    c3d.write(str(tmp_path / "spike.c3d"))
    with pytest.raises(LpalfdError, match=r"marker 'LELB' at frame 50 is 1e\+30"):
        c3d_keypoints(tmp_path / "spike.c3d")
    write_c3d(tmp_path / "one.c3d", 1)
    with pytest.raises(FileFormatError, match=r"1 frame\(s\); a demonstration needs at least 2"):
        c3d_keypoints(tmp_path / "one.c3d")


def test_transfer_of_a_hanging_bvh_exits_2(workdir: Path, cli) -> None:
    p = workdir / "bad.bvh"
    p.write_text(GOOD[:MOTION_AT])
    before = snapshot(workdir)
    with deadline(30):
        result = cli("transfer", workdir / "model.npz", p, "-o", workdir / "skill.json")
    assert_user_error(result, "bad.bvh", "MOTION")
    assert snapshot(workdir) == before


def test_c3d_size_bound(tmp_path, monkeypatch):
    """A C3D file is bounded before ezc3d reads it (it holds ~9x the file in memory)."""
    pytest.importorskip("ezc3d")
    from lpalfd.io import limits

    monkeypatch.setattr(limits, "MAX_C3D_BYTES", 1000)
    (tmp_path / "big.c3d").write_bytes(b"\0" * 1001)
    with pytest.raises(ResourceLimitError, match=r"C3D file .*big.c3d.* is 1_001 bytes, more than"):
        c3d_keypoints(tmp_path / "big.c3d")
