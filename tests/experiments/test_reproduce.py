"""End-to-end tests of ``lpalfd reproduce`` (small sizes, few letters) and its reports."""

from __future__ import annotations

import csv
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main
from lpalfd.experiments import runner
from lpalfd.experiments.report import check_claims, report_markdown
from lpalfd.experiments.table2 import REFINE_ROUTES, ROUTES

SMALL = ["--sizes", "500,1000", "--shapes", "A,C,L", "--no-progress"]


def _finite_positive(x: float) -> bool:
    return math.isfinite(x) and x > 0


@pytest.fixture(scope="module")
def table2_out(letters_npz: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("table2")
    rc = main(
        ["reproduce", "table2", "--quick", "--letters", str(letters_npz), "--out", str(out), *SMALL]
    )
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def fig14_out(letters_npz: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fig14")
    rc = main(["reproduce", "fig14", "--quick", "--runs", "2", "--jobs", "2",
               "--letters", str(letters_npz), "--out", str(out), *SMALL])  # fmt: skip
    assert rc == 0
    return out


def test_table2_quick_outputs(table2_out: Path) -> None:
    for name in ("table2.json", "table2.md", "fig17_paper.png", "fig17_ours.png"):
        assert (table2_out / name).stat().st_size > 0
    data = json.loads((table2_out / "table2.json").read_text())
    assert list(data["protocols"]) == ["paper", "ours"]
    assert "config" in data and data["config"]["sizes"] == [500, 1000]
    assert set(data["protocols"]["paper"]["routes"]) == set(ROUTES)
    # the refinement rows (ours only), at the largest size
    assert set(data["protocols"]["ours"]["routes"]) == set(ROUTES) | set(REFINE_ROUTES)
    for proto in data["protocols"].values():
        for name, r in proto["routes"].items():
            for key in ("mapping_error_m", "encoding_error_m"):
                assert _finite_positive(r[key]["mean"])
                assert math.isfinite(r[key]["std"]) and r[key]["std"] >= 0
            assert r["best_size"] == 1000 if name.endswith("+refine") else r["best_size"] in (
                500, 1000)  # fmt: skip
    md = (table2_out / "table2.md").read_text()
    assert "Human -> PR2 -> Meka" in md and "4.50" in md  # the paper's numbers alongside
    assert "mapping, paper" in md and "mapping, ours" in md and "not the paper's" in md


def test_fig14_outputs_schema_and_lpa_below_pa(fig14_out: Path) -> None:
    both = json.loads((fig14_out / "fig14.json").read_text())
    assert list(both["protocols"]) == ["paper", "ours"]
    data = both["protocols"]["paper"]
    assert data["protocol"]["time_alignment"] == "none"
    assert both["protocols"]["ours"]["protocol"]["refine"] is True
    assert set(data["robots"]) == {"pr2", "meka"}
    for f in both["protocols"]["ours"]["robots"].values():
        ref = f["lpa+refine"]
        assert ref["sizes"] == [1000] and _finite_positive(ref["mapping_mean"][0])
        assert "lpa+refine" not in data["robots"]["pr2"]
    for f in data["robots"].values():
        assert f["sizes"] == [500, 1000]
        for method in ("pa", "lpa"):
            for key in ("mapping_mean", "mapping_std", "encoding_mean", "encoding_std"):
                assert len(f[method][key]) == 2
                assert all(math.isfinite(v) for v in f[method][key])
            assert all(_finite_positive(v) for v in f[method]["mapping_mean"])
        ik = f["ik_baseline"]
        for key in ("mapping_mean", "mapping_std", "encoding_mean", "encoding_std"):
            assert isinstance(ik[key], float) and math.isfinite(ik[key])
        assert len(ik["per_size"]["encoding_mean"]) == 2
        # the paper's main finding, even at these sizes
        assert np.all(np.array(f["lpa"]["mapping_mean"]) < np.array(f["pa"]["mapping_mean"]))
    with (fig14_out / "fig14.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["method"] for r in rows if r["protocol"] == "paper"} == {"pa", "lpa", "ik"}
    assert {r["method"] for r in rows if r["protocol"] == "ours"} == {"pa", "lpa", "lpa+refine",
                                                                       "ik"}  # fmt: skip
    for proto in ("paper", "ours"):
        assert (fig14_out / f"fig14_{proto}.png").stat().st_size > 10_000


def test_claims_and_report_from_numbers(fig14_out: Path, table2_out: Path) -> None:
    fig14 = json.loads((fig14_out / "fig14.json").read_text())
    t2 = json.loads((table2_out / "table2.json").read_text())
    claims = {p: check_claims(fig14["protocols"][p], t2["protocols"][p]) for p in ("paper", "ours")}
    for c in claims.values():
        assert len(c) == 6
        assert c[0]["holds"] is True  # LPA beats PA everywhere
    md = report_markdown(fig14, t2, claims, 12.0)
    assert "PASS" in md and "0.0045" not in md and "4.50" in md
    assert "| claim | paper | ours |" in md and "### Protocol ours" in md


def test_claims_flip_with_the_numbers() -> None:
    f = {"sizes": [1000, 2000], "runs": 2}
    f["pa"] = {"mapping_mean": [0.01, 0.01], "encoding_mean": [0.02, 0.02]}
    f["lpa"] = {"mapping_mean": [0.005, 0.002], "encoding_mean": [0.015, 0.012]}
    fig14 = {"robots": {"pr2": f, "meka": json.loads(json.dumps(f))}}
    assert [c["holds"] for c in check_claims(fig14, None)] == [True, True, False]
    fig14["robots"]["meka"]["lpa"]["mapping_mean"] = [0.02, 0.001]  # worse than PA at 1000
    assert check_claims(fig14, None)[0]["holds"] is False


def test_missing_data_is_a_user_error(monkeypatch, tmp_path: Path, capsys) -> None:
    monkeypatch.delenv(runner.LETTERS_ENV, raising=False)
    rc = main(["reproduce", "fig14", "--quick", "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--letters" in err and runner.LETTERS_ENV in err and "--dataset lasa" in err
    assert not list(tmp_path.iterdir())


def test_env_variable_and_bad_options(monkeypatch, letters_npz: Path, tmp_path: Path) -> None:
    monkeypatch.setenv(runner.LETTERS_ENV, str(tmp_path / "nope.npz"))
    assert main(["reproduce", "table2", "--quick", "--out", str(tmp_path)]) == 2
    with pytest.raises(SystemExit):
        main(["reproduce", "fig14", "--sizes", "ten", "--out", str(tmp_path)])
    assert main(["reproduce", "fig14", "--robots", "r2d2", "--letters", str(letters_npz),
                 "--out", str(tmp_path)]) == 2  # fmt: skip


def test_lasa_outputs_are_labelled(tmp_path: Path) -> None:
    rc = main(["reproduce", "fig14", "--dataset", "lasa", "--robots", "meka", "--runs", "1",
               "--sizes", "500", "--shapes", "Angle,Sshape", "--demos", "2", "--no-progress",
               "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0
    data = json.loads((tmp_path / "fig14.json").read_text())
    assert data["dataset"] == runner.LASA_LABEL
    assert all(p["dataset"] == runner.LASA_LABEL for p in data["protocols"].values())
    assert data["config"]["label"] == runner.LASA_LABEL
    assert runner.LASA_LABEL in (tmp_path / "fig14.csv").read_text()


def test_reusing_a_fitted_model_gives_the_same_numbers(letters_npz: Path) -> None:
    """The unrefined route reuses the refined route's LPA model: same numbers."""
    from lpalfd._checks import LpalfdWarning
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.data.letters import load_2dletters
    from lpalfd.experiments.pipeline import evaluate_mapping
    from lpalfd.experiments.setup import robot_setup
    from lpalfd.kinematics import load_arm

    cfg = runner.ExperimentConfig(letters=("L",), n_demos=2, sizes=(500,), runs=1)
    teacher = runner.make_teacher(load_2dletters(letters_npz, "L", n_demos=2), cfg)
    setup = robot_setup(teacher, load_arm("meka"), PostureMapping.for_robot("meka"), 500,
                        random_state=3)  # fmt: skip
    src = {k: [v + 0.01 for v in vs] for k, vs in teacher.source_vectors().items()}
    with warnings.catch_warnings():  # sparse babbling: the letter may leave it
        warnings.simplefilter("ignore", LpalfdWarning)
        ref, model, _ = evaluate_mapping(setup, teacher, "lpa", source=src, random_state=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LpalfdWarning)
        mine, same, _ = evaluate_mapping(setup, teacher, "lpa", source=src, model=model)
    assert same is model
    assert mine.mapping_error == pytest.approx(ref.mapping_error)
    assert mine.encoding_error == pytest.approx(ref.encoding_error)


def test_letters_figures(letters_npz: Path, tmp_path: Path) -> None:
    rc = main(["reproduce", "letters", "--letters", str(letters_npz), "--sizes", "500",
               "--shapes", "L,O", "--demos", "2", "--no-progress", "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {"fig15_pr2.png", "fig15_meka.png", "fig16_pr2.png", "fig16_meka.png"} <= names
    assert {f"fig18_{r}.png" for r in ROUTES} <= names


def test_protocols_share_the_fits_and_match_the_single_route_api(letters_npz: Path) -> None:
    """One babbling, one LPA fit for the protocols with the same T_aux: "paper" and "0.1"
    have equal mapping errors (only the encoding differs), and "paper" gives exactly what
    the one-route API gives with the paper's settings."""
    from lpalfd._checks import LpalfdWarning
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.experiments.pipeline import evaluate_ik_baseline, evaluate_mapping
    from lpalfd.experiments.setup import robot_setup
    from lpalfd.kinematics import load_arm

    cfg = runner.ExperimentConfig(
        letters_path=str(letters_npz), letters=("L", "O"), n_demos=2, sizes=(400,), runs=1,
        protocols=("paper", "0.1"),
    )  # fmt: skip
    teacher = runner.make_teacher(runner.load_demos(cfg), cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LpalfdWarning)
        it = runner.fig14_task(teacher, "meka", 0, 400, cfg)
        seed = cfg.babble_seed(0)
        setup = robot_setup(teacher, load_arm("meka"), PostureMapping.for_robot("meka"), 400,
                            aux_transform="affine", random_state=seed)  # fmt: skip
        one, _, _ = evaluate_mapping(setup, teacher, "lpa", lpa_params=cfg.lpa_params("meka"),
                                     random_state=seed, time_alignment="none",
                                     dmp_kwargs={"scaling": "none"})  # fmt: skip
        ik = evaluate_ik_baseline(setup, teacher, time_alignment="none",
                                  dmp_kwargs={"scaling": "none"})  # fmt: skip
    paper, old = it["protocols"]["paper"], it["protocols"]["0.1"]
    for m in ("pa", "lpa", "ik"):
        assert paper[m]["mapping_error_m"] == pytest.approx(old[m]["mapping_error_m"], rel=1e-12)
    assert paper["ik"]["encoding_error_m"] != pytest.approx(old["ik"]["encoding_error_m"])
    assert "lpa+refine" not in paper
    assert paper["lpa"]["mapping_error_m"] == pytest.approx(one.mapping_error_mean, rel=1e-9)
    assert paper["lpa"]["encoding_error_m"] == pytest.approx(one.encoding_error_mean, rel=1e-9)
    assert paper["ik"]["encoding_error_m"] == pytest.approx(ik.encoding_error_mean, rel=1e-9)


def test_unknown_protocol_is_a_user_error(letters_npz: Path, tmp_path: Path, capsys) -> None:
    rc = main(["reproduce", "fig14", "--protocols", "paper,best", "--letters", str(letters_npz),
               "--out", str(tmp_path)])  # fmt: skip
    assert rc == 2
    assert "protocols must be among" in capsys.readouterr().err
