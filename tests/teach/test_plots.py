"""The skill's pictures: the figure and the animation (on the lpalfd 0.1 fixture skill)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach.plots import animate_skill, plot_skill
from lpalfd.transfer.model import TransferModel
from lpalfd.transfer.skill import Skill

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
OLD = FIXTURES / "v0.1"
LANKY = FIXTURES / "lanky_arm.urdf"


def test_plot_with_and_without_the_model(tmp_path) -> None:
    skill = Skill.load(OLD / "skill.json")
    a = plot_skill(skill, tmp_path / "a.png")
    b = plot_skill(skill, tmp_path / "b.png", model=TransferModel.load(OLD / "model.npz"))
    assert a.stat().st_size > 10_000 and b.stat().st_size > 10_000
    assert a.read_bytes() != b.read_bytes()  # the rollout's estimated path is drawn


def test_animation_frames(tmp_path) -> None:
    from PIL import Image

    skill = Skill.load(OLD / "skill.json")
    arm = load_arm(str(LANKY), base_link="base", tip_link="tool")
    out = animate_skill(skill, arm, tmp_path / "a.gif", max_frames=8, fps=10)
    with Image.open(out) as im:
        assert im.n_frames == 8
        im.seek(7)
        last = np.asarray(im.convert("RGB"))
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the arms moved


def test_animate_cli_checks(tmp_path, capsys) -> None:
    skill = OLD / "skill.json"
    assert main(["animate", str(skill), "--urdf", str(LANKY), "-o", str(tmp_path / "a.gif")]) == 2
    assert "--base and --tip are required" in capsys.readouterr().err
    args = ["animate", str(skill), "--urdf", str(LANKY), "--base", "base", "--tip", "tool"]
    assert main([*args, "--demo", "3", "-o", str(tmp_path / "a.gif")]) == 2
    assert "--demo must be in [0, 0]" in capsys.readouterr().err
    assert main([*args, "-o", str(skill)]) == 2  # never over an input
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("bad", ["pr2"])
def test_animate_refuses_an_arm_with_other_joints(tmp_path, capsys, bad) -> None:
    out = tmp_path / "a.gif"
    assert main(["animate", str(OLD / "skill.json"), "--urdf", bad, "-o", str(out)]) == 2
    assert "not the skill's" in capsys.readouterr().err and not out.exists()
