"""Controller-ready rollouts: every joint, derivatives, limits, task-space goals, export."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main
from lpalfd.kinematics.registry import load_arm

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "lanky"


@pytest.fixture(scope="module")
def lanky(tmp_path_factory):
    d = tmp_path_factory.mktemp("ctl")
    for f in ("arm.urdf", "robot.toml", "demo1.csv"):
        shutil.copy(EXAMPLE / f, d / f)
    a = ["--urdf", d / "arm.urdf", "--base", "base", "--tip", "tool", "--config", d / "robot.toml"]
    assert main(["simulate-babbling", *map(str, a), "-n", "1500", "-o", str(d / "b.csv")]) == 0
    assert main(["fit", "--robot-data", str(d / "b.csv"), "--config", str(d / "robot.toml"),
                 "--demos", str(d / "demo1.csv"), "-o", str(d / "m.npz"), "--quiet"]) == 0  # fmt: skip
    assert main(["transfer", str(d / "m.npz"), str(d / "demo1.csv"), "-o", str(d / "s.json"),
                 "--quiet"]) == 0  # fmt: skip
    return d


def _traj(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.loadtxt(path, delimiter=",", skiprows=1)


def test_limits_warn_then_stretch(lanky, capsys) -> None:
    capsys.readouterr()
    assert main(["rollout", str(lanky / "s.json"), "-o", str(lanky / "a.csv")]) == 0
    err = capsys.readouterr().err
    assert "exceeds the velocity" in err and "factor" in err
    _, a = _traj(lanky / "a.csv")
    assert main(["rollout", str(lanky / "s.json"), "--respect-limits", "--derivatives",
                 "-o", str(lanky / "b.csv")]) == 0  # fmt: skip
    assert "stretched x" in capsys.readouterr().out
    names, b = _traj(lanky / "b.csv")
    assert names[:5] == ["t", "turn", "lift", "twist", "bend"] and names[5] == "turn_vel"
    assert np.allclose(a[:, 1:5], b[:, 1:5])  # the same path, slower
    assert b[-1, 0] > a[-1, 0]
    vel = b[:, 5:9]
    assert np.abs(vel).max() <= 0.5 * 1.02  # within the limit (finite differences)
    assert np.allclose(np.gradient(b[:, 1], b[:, 0]), vel[:, 0])


def test_goal_xyz_reaches_the_point(lanky) -> None:
    """A task-space goal, through the learned model, checked by the arm's own FK."""
    skill = json.loads((lanky / "s.json").read_text())
    goal_teacher = np.asarray(skill["demonstrations"][0]["demo_path"][-1]) + np.array([0, 0, 0.02])
    arg = "--goal-xyz=" + ",".join(map(str, goal_teacher))
    assert main(["rollout", str(lanky / "s.json"), arg, "-o", str(lanky / "g.csv")]) == 0
    _, g = _traj(lanky / "g.csv")
    arm = load_arm(str(lanky / "arm.urdf"), base_link="base", tip_link="tool")
    t_rh = np.asarray(skill["alignment"])
    goal_robot = t_rh[:3, :3] @ goal_teacher + t_rh[:3, 3]
    assert np.linalg.norm(arm.fk(g[-1:, 1:5])[0] - goal_robot) < 0.002


def test_joint_trajectory_export(lanky) -> None:
    out = lanky / "t.json"
    assert main(["rollout", str(lanky / "s.json"), "-o", str(out)]) == 0
    msg = json.loads(out.read_text())
    assert msg["joint_names"] == ["turn", "lift", "twist", "bend"]
    p = msg["points"]
    assert len(p[0]["positions"]) == 4 and len(p[0]["velocities"]) == 4
    assert p[-1]["time_from_start"]["sec"] >= 1 and 0 <= p[-1]["time_from_start"]["nanosec"] < 1e9


def test_bad_goal_is_one_line(lanky, capsys) -> None:
    capsys.readouterr()
    args = ["rollout", str(lanky / "s.json"), "--goal-xyz=5,5,5", "-o", str(lanky / "x.csv")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "cannot be reached within the babbled region" in err and err.count("\n") == 1
    assert not (lanky / "x.csv").exists()


def test_play_skill_is_what_rollout_writes(lanky, capsys) -> None:
    """The API's one rollout call gives the file 'lpalfd rollout' writes and the estimate
    it prints (issue 27: the CLI is a writer over play_skill)."""
    import lpalfd
    from lpalfd.exceptions import ConfigError

    assert (
        main(["rollout", str(lanky / "s.json"), "--derivatives", "-o", str(lanky / "p.csv")]) == 0
    )
    printed = capsys.readouterr().out
    with pytest.warns(lpalfd.LpalfdWarning, match="exceeds the velocity"):
        played = lpalfd.play_skill(lanky / "s.json")  # the model: the skill's, beside it
    names, data = played.trajectory.columns(True)
    header, written = _traj(lanky / "p.csv")
    assert header == names and np.allclose(written, data, rtol=0, atol=1e-12)
    assert played.model is not None and played.end_point is None
    assert f"{played.estimate.mean_m * 1000:.3g} mm mean" in printed
    moved = lanky / "alone"
    moved.mkdir(exist_ok=True)
    shutil.copy(lanky / "s.json", moved / "s.json")
    with pytest.warns(lpalfd.LpalfdWarning):
        alone = lpalfd.play_skill(moved / "s.json")
    assert alone.estimate is None and alone.no_estimate == "the skill's model file was not found"
    with pytest.raises(
        ConfigError, match=r"goal_xyz needs the skill's model \(.*not found; pass model\)"
    ):
        lpalfd.play_skill(moved / "s.json", goal_xyz=[0.3, 0.2, 0.0])
    with pytest.raises(ConfigError, match=r"either goal \(joints\) or goal_xyz"):
        lpalfd.play_skill(lanky / "s.json", goal=played.q[-1], goal_xyz=[0, 0, 0])
