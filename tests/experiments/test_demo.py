"""``lpalfd demo`` end to end (small: 2 shapes, N = 1000)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from lpalfd.cli.main import main
from lpalfd.experiments.runner import LASA_LABEL


def test_demo_end_to_end(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    rc = main(["demo", "--out", str(out), "--samples", "1000", "--shapes", "Angle,Sshape",
               "--demos", "2", "--no-progress"])  # fmt: skip
    assert rc == 0
    printed = capsys.readouterr().out
    assert "LPA" in printed and "IK baseline" in printed and str(out / "demo.png") in printed
    assert (out / "demo.png").stat().st_size > 10_000
    data = json.loads((out / "demo.json").read_text())
    assert data["dataset"] == LASA_LABEL
    res = {(r["robot"], r["method"]): r for r in data["results"]}
    methods = ("pa", "lpa", "lpa+refine", "ik")
    assert set(res) == {(r, m) for r in ("pr2", "meka") for m in methods}
    assert "LPA + refine" in printed and "not the paper's method" in printed
    for robot in ("pr2", "meka"):
        for m in ("pa", "lpa", "lpa+refine"):
            for key in ("mapping_error_m", "encoding_error_m"):
                v = res[(robot, m)][key]
                assert math.isfinite(v) and v > 0
        assert res[(robot, "lpa")]["mapping_error_m"] < res[(robot, "pa")]["mapping_error_m"]
        assert res[(robot, "lpa")]["mapping_error_m"] < 0.02  # letters are ~0.2 m tall


def test_demo_rejects_unknown_shape(tmp_path: Path, capsys) -> None:
    assert main(["demo", "--out", str(tmp_path), "--shapes", "Pentagram"]) == 2
    assert "unknown LASA shapes" in capsys.readouterr().err
