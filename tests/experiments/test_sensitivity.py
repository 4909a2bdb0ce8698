"""``lpalfd reproduce sensitivity`` on a tiny set-up, and the settings it varies."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main
from lpalfd.experiments import runner
from lpalfd.experiments.sensitivity import CHOSEN, SENS_ROUTES, sensitivity_markdown, variants

TINY = ["--dataset", "lasa", "--shapes", "Angle,CShape", "--demos", "2", "--sizes", "300",
        "--runs", "1", "--no-progress"]  # fmt: skip


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("sens")
    rc = main(["reproduce", "sensitivity", *TINY, "--vary", "letter_size,encoding_reference",
               "--out", str(out)])  # fmt: skip
    assert rc == 0
    assert (out / "sensitivity.md").stat().st_size > 0
    return json.loads((out / "sensitivity.json").read_text())


def test_one_setting_at_a_time_around_the_chosen_reading(tiny: dict) -> None:
    rows = {(r["setting"], r["value"]): r for r in tiny["rows"]}
    assert list(rows) == [("chosen", None), ("letter_size", 0.1), ("letter_size", 0.14),
                          ("encoding_reference", "ik-dmp")]  # fmt: skip
    assert tiny["chosen"] == CHOSEN
    for (setting, value), r in rows.items():
        want = dict(CHOSEN) if setting == "chosen" else CHOSEN | {setting: value}
        assert r["config"] == want
        assert set(r["routes"]) == set(SENS_ROUTES)


def test_the_numbers_move_with_the_setting(tiny: dict) -> None:
    rows = {(r["setting"], r["value"]): r for r in tiny["rows"]}
    base = rows[("chosen", None)]
    small = rows[("letter_size", 0.1)]
    # half the letter height: about half the letter on the Meka, other errors
    assert small["meka_letter_size_m"] == pytest.approx(base["meka_letter_size_m"] / 2, rel=0.2)
    for route in SENS_ROUTES:
        b, s = base["routes"][route], small["routes"][route]
        assert b["mapping_error_m"]["mean"] != s["mapping_error_m"]["mean"]
    # the IK + DMP reference: same babbling and fits (mapping equal), encoding not
    ik = rows[("encoding_reference", "ik-dmp")]
    for route in SENS_ROUTES:
        b, r = base["routes"][route], ik["routes"][route]
        assert r["mapping_error_m"]["mean"] == pytest.approx(b["mapping_error_m"]["mean"])
        assert r["encoding_error_m"]["mean"] != pytest.approx(b["encoding_error_m"]["mean"])
    md = sensitivity_markdown(tiny)
    assert "paper's Table 2" in md and "ik-dmp" in md and "0.14" in md


def test_runs_draw_their_own_letters() -> None:
    every = {"A": [np.full((3, 2), float(i)) for i in range(10)]}
    cfg = runner.ExperimentConfig(dataset="lasa", n_demos=5, runs=3, draw_letters=True)
    drawn = [runner.draw_demos(every, cfg, r) for r in range(3)]
    firsts = [tuple(d[0, 0] for d in x["A"]) for x in drawn]
    assert all(len(set(f)) == 5 for f in firsts)  # 5 distinct demonstrations
    assert len(set(firsts)) == 3  # a different draw per run
    assert firsts[1] == tuple(d[0, 0] for d in runner.draw_demos(every, cfg, 1)["A"])


def test_bad_settings_are_user_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["reproduce", "sensitivity", *TINY, "--vary", "colour", "--out", str(tmp_path / "o")])
    assert rc == 2 and "--vary must be among" in capsys.readouterr().err
    assert variants(runner.ExperimentConfig(dataset="lasa"), ["babble_spread"]) == [
        ("chosen", None), ("babble_spread", 0.8), ("babble_spread", 1.0)]  # fmt: skip
    rc = main(["reproduce", "table2", *TINY, "--letter-size", "-1", "--out", str(tmp_path / "p")])
    assert rc == 2 and "--letter-size must be > 0" in capsys.readouterr().err


def test_table2_verdicts_flip_with_the_numbers() -> None:
    from lpalfd.experiments.paper import PAPER_TABLE2
    from lpalfd.experiments.sensitivity import table2_verdicts

    def routes(scale_refined: float = 1.0) -> dict:
        out = {}
        for r, v in PAPER_TABLE2.items():
            k = scale_refined if r == "pr2-meka-refined" else 1.0
            out[r] = {f"{m}_error_m": {"mean": v[m][0] * k, "std": v[m][1]}
                      for m in ("mapping", "encoding")}  # fmt: skip
        return out

    assert table2_verdicts(routes()) == {"similar": True, "worse": True, "target": True}
    # a refined teacher 3x worse: beyond the std's of both, and worse than the unrefined
    assert table2_verdicts(routes(3.0)) == {"similar": False, "worse": False, "target": True}
