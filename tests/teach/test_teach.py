"""Teach your own robot, as a user would: simulate babbling from a URDF, then fit,
transfer, rollout and plot through the CLI, and check with the URDF's forward
kinematics that the robot draws the letter where ``transfer`` said it would."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main
from lpalfd.correspondence.posture import DEFAULT_MATRICES
from lpalfd.kinematics.registry import load_arm

DATA = Path(__file__).parents[1] / "fixtures"
LANKY = DATA / "lanky_arm.urdf"
LANKY_TOML = DATA / "lanky.toml"
LPALFD = shutil.which("lpalfd") or str(Path(sys.executable).with_name("lpalfd"))
# The babbling sizes of the shared end-to-end fixtures (5,000 before): the guide's examples
# (the same lanky arm, the same PR2 -> Meka setup) babble 1,500-2,000 samples. At 2,000 the
# rollouts are 0.08 mm (lanky) and 0.06 / 0.08 mm (PR2 -> Meka) off the paths they check
# against a 10 mm bound, and the refined transfer's true error stays under its 2 mm bound:
# the same checks, far from failing by size, at less than half the fit time.
N_LANKY = 2000
N_PR2_MEKA = 2000


def _letter(letter_file: Path | None, name: str = "S") -> np.ndarray:
    """A 0.2 m letter facing the human, around the human hand at home (human frame)."""
    human = load_arm("human")
    centre = human.fk(human.home[None, :])[0]
    if letter_file is not None and letter_file.is_file():
        from lpalfd.data.letters import load_2dletters
        from lpalfd.data.placement import place_letters

        demos = load_2dletters(letter_file, letters=[name], n_demos=1)
        return place_letters(demos, centre, letter_size=0.2, spread=0.0, max_tilt=0.0)[name][0]
    s = np.linspace(0, 1, 150)  # a synthetic "S" in the y-z plane
    y = 0.06 * np.sin(2 * np.pi * s)
    z = 0.1 - 0.2 * s
    return centre + np.column_stack([np.zeros_like(s), y, z])


def _write_demo(path: Path, pts: np.ndarray, dt: float = 0.01) -> Path:
    t = np.arange(len(pts)) * dt
    np.savetxt(path, np.column_stack([t, pts]), delimiter=",", header="t,x,y,z", comments="")
    return path


def _run(*args: str) -> int:
    return main([str(a) for a in args])


@pytest.fixture(scope="module")
def lanky_run(tmp_path_factory, letter_file):
    """simulate-babbling (N = N_LANKY), fit, transfer and rollout of the lanky test arm."""
    d = tmp_path_factory.mktemp("lanky")
    demo = _write_demo(d / "demo_S.csv", _letter(letter_file))
    babble = d / "babble.csv"
    # the real console script, once
    proc = subprocess.run(
        [LPALFD, "simulate-babbling", "--urdf", LANKY, "--base", "base", "--tip", "tool",
         "--config", LANKY_TOML, "-n", str(N_LANKY), "-o", babble],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "written to" in proc.stdout
    assert _run("fit", "--robot-data", babble, "--config", LANKY_TOML, "--demos", demo,
                "-o", d / "model.npz", "--quiet") == 0  # fmt: skip
    assert _run("transfer", d / "model.npz", demo, "-o", d / "skill.json", "--quiet") == 0
    assert _run("rollout", d / "skill.json", "-o", d / "traj.csv") == 0
    return d


def test_rollout_draws_the_letter_where_transfer_said(lanky_run, capsys):
    skill = json.loads((lanky_run / "skill.json").read_text())
    assert skill["joints"] == ["turn", "lift", "twist", "bend"]
    assert np.asarray(skill["alignment"]).shape == (4, 4)
    assert skill["dmp"]["format"]
    demo = skill["demonstrations"][0]
    robot_path = np.asarray(demo["robot_path"])
    header = (lanky_run / "traj.csv").read_text().splitlines()[0]
    assert header == "t,turn,lift,twist,bend"
    traj = np.loadtxt(lanky_run / "traj.csv", delimiter=",", skiprows=1)
    lo = np.asarray(skill["joint_ranges"]["lower"])
    hi = np.asarray(skill["joint_ranges"]["upper"])
    assert np.all(traj[:, 1:] >= lo - 1e-12) and np.all(traj[:, 1:] <= hi + 1e-12)
    arm = load_arm(LANKY, base_link="base", tip_link="tool")
    drawn = arm.fk(traj[:, 1:])
    n = min(len(drawn), len(robot_path))
    err = np.linalg.norm(drawn[:n] - robot_path[:n], axis=1).mean()
    print(f"lanky: FK(rollout) vs predicted path: {err * 1000:.2f} mm")
    assert err < 0.01
    # the letter keeps its size (about 0.2 m) on the robot
    assert 0.15 < np.ptp(robot_path, axis=0).max() < 0.3


def _pin_fk(urdf: Path, q: np.ndarray, tip: str = "tool") -> np.ndarray:
    """The independent oracle: pinocchio's FK of the URDF (joints in the URDF's order)."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    fid = model.getFrameId(tip)
    out = []
    for row in q:
        pin.framesForwardKinematics(model, data, np.asarray(row, float))
        out.append(data.oMf[fid].translation.copy())
    return np.asarray(out)


def _printed_mm(text: str, label: str) -> list[float]:
    import re

    return [float(v) for v in re.findall(label + r" ([0-9.]+) mm mean", text)]


@pytest.mark.parametrize("refine", [True, False])
def test_printed_errors_agree_with_pinocchio(lanky_run, capsys, refine):
    """Every error `transfer` and `rollout` print is checked against the truth: pinocchio's
    FK of the arm's URDF at the joints they write (never seen by the method)."""
    skill_path = lanky_run / f"skill_{refine}.json"
    args = ["transfer", lanky_run / "model.npz", lanky_run / "demo_S.csv", "-o", skill_path]
    assert _run(*args, "--quiet", *([] if refine else ["--no-refine"])) == 0
    printed = _printed_mm(capsys.readouterr().out, "estimated error")
    skill = json.loads(skill_path.read_text())
    d = skill["demonstrations"][0]
    truth = np.linalg.norm(
        _pin_fk(LANKY, np.asarray(d["joints"])) - np.asarray(d["target_path"]), axis=1
    )
    assert printed and printed[0] == pytest.approx(d["estimated_error_m"] * 1000, abs=0.006)
    est = d["estimated_error_m"]
    print(f"refine={refine}: estimated {est * 1000:.2f} mm, true {truth.mean() * 1000:.2f} mm")
    assert abs(est - truth.mean()) <= max(0.3 * truth.mean(), 0.001)
    if refine:
        assert truth.mean() < 0.002 and d["refined"] is True
    # the rollout's printed estimate, against the truth of the trajectory it wrote
    traj_path = lanky_run / f"traj_{refine}.csv"
    assert _run("rollout", skill_path, "-o", traj_path) == 0
    printed = _printed_mm(capsys.readouterr().out, "demonstration 'demo_S':")
    traj = np.loadtxt(traj_path, delimiter=",", skiprows=1)
    tgt = np.asarray(d["target_path"])
    s_new = np.linspace(0, 1, len(traj))
    s_old = np.linspace(0, 1, len(tgt))
    tgt = np.column_stack([np.interp(s_new, s_old, tgt[:, i]) for i in range(3)])
    true_roll = np.linalg.norm(_pin_fk(LANKY, traj[:, 1:]) - tgt, axis=1).mean()
    assert printed, "rollout prints its estimated error"
    assert abs(printed[0] / 1000 - true_roll) <= max(0.3 * true_roll, 0.001), (printed, true_roll)


def test_fit_summary_in_model(lanky_run):
    from lpalfd.teach.model import TeachModel

    model = TeachModel.load(lanky_run / "model.npz")
    s = model.summary
    assert s["n_babbled"] == N_LANKY and 0 < s["n_used"] <= N_LANKY
    assert s["n_clusters"] >= 1
    assert s["held_out"]["ee_rmse_m"] < 0.02
    assert model.joints == ["turn", "lift", "twist", "bend"]


def test_plot_and_custom_rollout(lanky_run, capsys):
    assert _run("plot", lanky_run / "skill.json", "-o", lanky_run / "skill.png") == 0
    assert (lanky_run / "skill.png").stat().st_size > 1000
    traj = np.loadtxt(lanky_run / "traj.csv", delimiter=",", skiprows=1)
    goal = ",".join(str(v) for v in traj[-1, 1:] + 0.02)
    out = lanky_run / "traj2.csv"
    assert _run("rollout", lanky_run / "skill.json", f"--goal={goal}", "--duration", "3",
                "-o", out) == 0  # fmt: skip
    t2 = np.loadtxt(out, delimiter=",", skiprows=1)
    assert t2[-1, 0] == pytest.approx(3.0, abs=0.02)
    assert _run("rollout", lanky_run / "skill.json", "--goal", "9,9,9,9", "-o", out) == 2
    assert "outside the babbled range" in capsys.readouterr().err


# ------------------------------------------------------------------------ bad input
@pytest.fixture(scope="module")
def small(tmp_path_factory, letter_file):
    d = tmp_path_factory.mktemp("small")
    _write_demo(d / "demo.csv", _letter(letter_file))
    assert _run("simulate-babbling", "--urdf", LANKY, "--base", "base", "--tip", "tool",
                "--config", LANKY_TOML, "-n", "600", "-o", d / "babble.csv") == 0  # fmt: skip
    (d / "robot.toml").write_text(
        LANKY_TOML.read_text()
        .replace("n_min = 15", "n_min = 20")
        .replace("c_min = 0.005", "c_min = 0.02")
    )
    return d


def _fit(d: Path, babble: Path, *extra: str, config: Path | None = None) -> int:
    return _run("fit", "--robot-data", babble, "--config", config or d / "robot.toml",
                "--demos", d / "demo.csv", "-o", d / "out.npz", "--quiet", *extra)  # fmt: skip


def _edit(d: Path, name: str, fn) -> Path:
    lines = (d / "babble.csv").read_text().splitlines()
    (d / name).write_text("\n".join(fn(lines)) + "\n")
    return d / name


def test_small_fit_works_and_reports(small, capsys):
    assert _fit(small, small / "babble.csv") == 0
    out = capsys.readouterr().out
    assert "clusters:" in out and "held-out error" in out and "out.npz" in out
    (small / "out.npz").unlink()


def test_bad_cells_reported_with_line_numbers(small, capsys):
    def spoil(lines):
        lines[4] = lines[4].replace(lines[4].split(",")[1], "abc", 1)
        lines[9] = ",".join(["nan", *lines[9].split(",")[1:]])
        return lines

    bad = _edit(small, "bad.csv", spoil)
    assert _fit(small, bad) == 2
    err = capsys.readouterr().err
    assert "line 5" in err and "'abc' is not a number" in err and "line 10" in err
    assert not (small / "out.npz").exists()
    assert _fit(small, bad, "--drop-invalid") == 0
    assert "skipped 2 invalid row(s)" in capsys.readouterr().err
    (small / "out.npz").unlink()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda ls: [ls[0].replace(",z", ""), *(",".join(r.split(",")[:-1]) for r in ls[1:])], "missing column(s) ['z']"),
        (lambda ls: [ls[0].replace("turn", "tu"), *ls[1:]], "missing column(s) ['turn']"),
        (lambda ls: [*ls, ls[3]], "duplicated sample"),
        (lambda ls: ls[:30], "too few babbling samples"),
        (lambda ls: [ls[0], *ls[1:5], ls[6] + ",1", *ls[7:]], "line 6: 8 cells"),
    ],
)  # fmt: skip
def test_bad_babbling(small, capsys, edit, message):
    bad = _edit(small, "bad.csv", edit)
    assert _fit(small, bad) == 2
    assert message in capsys.readouterr().err
    assert not (small / "out.npz").exists()


def test_extra_babbling_columns_are_ignored(small, capsys):
    """Timestamps and joints that are not babbled may stay in the file."""
    extra = _edit(small, "extra.csv", lambda ls: [ls[0] + ",stamp", *(r + ",1.5" for r in ls[1:])])
    assert _fit(small, extra) == 0
    (small / "out.npz").unlink()


def test_mapping_size_mismatch(small, capsys):
    cfg = small / "wrong.toml"
    cfg.write_text(
        '[robot]\njoints = ["turn", "lift", "twist", "bend"]\n'
        "[posture_mapping]\nmatrix = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n"
        "[home]\nhuman = [0.3, 0.2, -0.5, 1.2]\n"
    )
    assert _fit(small, small / "babble.csv", config=cfg) == 2
    assert "the posture mapping gives 3 robot joints" in capsys.readouterr().err


def test_corrupt_and_foreign_model(small, capsys):
    (small / "junk.npz").write_bytes(b"not a zip file at all")
    assert _run("transfer", small / "junk.npz", small / "demo.csv", "-o", small / "s.json") == 2
    assert "not an lpalfd transfer model" in capsys.readouterr().err
    np.savez(small / "foreign.npz", a=np.arange(3))
    assert _run("transfer", small / "foreign.npz", small / "demo.csv", "-o", small / "s.json") == 2
    assert "not an lpalfd transfer model" in capsys.readouterr().err
    assert not (small / "s.json").exists()


def test_demo_far_outside_workspace_warns(small, capsys):
    # one policy for fit, transfer and the experiments: the teacher frame, spacing-aware
    far = _write_demo(small / "far.csv", _letter(None) + np.array([0.0, 0.0, 0.5]))
    # at the arms' size (the paper's): the far demonstration is outside, and said to be
    arms = small / "arms.toml"
    arms.write_text((small / "robot.toml").read_text() + '\n[placement]\nsize = "arms"\n')
    assert _run("fit", "--robot-data", small / "babble.csv", "--config", arms,
                "--demos", small / "demo.csv", far, "-o", small / "m.npz", "--quiet") == 0  # fmt: skip
    cap = capsys.readouterr()
    assert "outside the babbled region" in cap.err and "'far':" in cap.err
    assert "demonstration 'far': " in cap.out and "inside the babbled region" in cap.out
    # the default ("fit") shrinks the skill to bring it in, and says so
    assert _run("fit", "--robot-data", small / "babble.csv", "--config", small / "robot.toml",
                "--demos", small / "demo.csv", far, "-o", small / "m.npz", "--quiet") == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "skill size: 0." in out and "shrunk to fit what the robot babbled" in out


def test_permutation_config_and_tune(small, capsys):
    cfg = small / "perm.toml"
    cfg.write_text(
        '[robot]\njoints = ["turn", "lift", "twist", "bend"]\n'
        "[posture_mapping]\npermutation = [1, 0, 2, 3]\nsigns = [-1, -1, -1, -1]\n"
        "offsets = [0, 1.5707963267948966, 0, 0]\n"
        "[home]\nrobot = [-0.2, 1.2708, 0.5, -1.2]\n"
        "[lpa]\nn_min = 20\nc_min = 0.02\n[tune]\nn_min = [20, 60]\ncv = 2\n"
    )
    assert _fit(small, small / "babble.csv", "--tune", config=cfg) == 0
    out = capsys.readouterr().out
    assert "tuning (2-fold CV): chose n_min =" in out


def test_joint_space_demo_and_robot_teacher(small, tmp_path, letter_file, capsys):
    """A teacher robot with a known model (its URDF) teaches the Meka; the demo is given
    as teacher joint angles."""
    from lpalfd.correspondence.posture import PostureMapping

    lanky = load_arm(LANKY, base_link="base", tip_link="tool")
    human_to_lanky = PostureMapping(
        [
            [0, -1, 0, 0, 0],
            [-1, 0, 0, 0, np.pi / 2],
            [0, 0, -1, 0, 0],
            [0, 0, 0, -1, 0],
            [0, 0, 0, 0, 1],
        ]
    )
    lanky_to_meka = PostureMapping(DEFAULT_MATRICES["meka"]).compose(
        human_to_lanky.inverse_mapping()
    )
    lanky_home = human_to_lanky.forward([0.3, 0.2, -0.5, 1.2])[0]
    meka = load_arm("meka")
    cfg = tmp_path / "meka_from_lanky.toml"
    cfg.write_text(
        f"[robot]\njoints = {list(meka.joint_names)!r}\n".replace("'", '"')
        + f"[posture_mapping]\nmatrix = {lanky_to_meka.matrix.tolist()!r}\n"
        + f"[home]\nteacher = {lanky_home.tolist()!r}\n"
        + f'[teacher]\nurdf = "{LANKY}"\nbase = "base"\ntip = "tool"\n'
        + "[lpa]\nn_min = 20\nc_min = 0.01\n"
    )
    # the demo: a letter around the lanky hand at home, given as lanky joint angles
    from lpalfd.transfer.chain import trace

    hand = lanky.fk(lanky_home[None])[0]
    pts = _letter(None) - _letter(None).mean(axis=0) + hand
    q = trace(lanky, pts[None], lanky_home).q[0]
    t = np.arange(len(q)) * 0.01
    demo = tmp_path / "lanky_demo.csv"
    np.savetxt(demo, np.column_stack([t, q]), delimiter=",", comments="",
               header="t," + ",".join(lanky.joint_names))  # fmt: skip
    assert _run("simulate-babbling", "--urdf", "meka", "--config", cfg, "-n", "1500",
                "-o", tmp_path / "meka.csv") == 0  # fmt: skip
    assert _run("fit", "--robot-data", tmp_path / "meka.csv", "--config", cfg, "--demos", demo,
                "-o", tmp_path / "m.npz", "--quiet") == 0  # fmt: skip
    assert _run("transfer", tmp_path / "m.npz", demo, "-o", tmp_path / "s.json", "--quiet") == 0
    skill = json.loads((tmp_path / "s.json").read_text())
    d = skill["demonstrations"][0]
    assert d["kind"] == "joint"
    err = np.linalg.norm(meka.fk(np.asarray(d["joints"])) - np.asarray(d["robot_path"]), axis=1)
    assert err.mean() < 0.03


@pytest.mark.slow
def test_meka_urdf_workflow(tmp_path, letter_file):
    """The shipped Meka URDF, used as a robot nobody has a model of (N = 2,000: the guide's
    size; at 5,000 the rollout was 0.08 mm off the predicted path, 1% of the bound)."""
    urdf = Path(__file__).parents[2] / "src/lpalfd/kinematics/models/meka_left_arm.urdf"
    joints = [f"left_arm_j{i}" for i in range(4)]
    cfg = tmp_path / "meka.toml"
    cfg.write_text(
        f"[robot]\njoints = {joints!r}\n".replace("'", '"')
        + f"[posture_mapping]\nmatrix = {DEFAULT_MATRICES['meka'].tolist()!r}\n"
        + "[home]\nhuman = [0.3, 0.2, -0.5, 1.2]\n[lpa]\nn_min = 12\nc_min = 0.005\n"
    )
    demo = _write_demo(tmp_path / "demo.csv", _letter(letter_file))
    assert _run("simulate-babbling", "--urdf", urdf, "--base", "upper", "--tip", "palm_left",
                "--joints", *joints, "--config", cfg, "-n", "2000",
                "-o", tmp_path / "b.csv") == 0  # fmt: skip
    assert _run("fit", "--robot-data", tmp_path / "b.csv", "--config", cfg, "--demos", demo,
                "-o", tmp_path / "m.npz", "--quiet") == 0  # fmt: skip
    assert _run("transfer", tmp_path / "m.npz", demo, "-o", tmp_path / "s.json", "--quiet") == 0
    assert _run("rollout", tmp_path / "s.json", "-o", tmp_path / "t.csv") == 0
    skill = json.loads((tmp_path / "s.json").read_text())
    path = np.asarray(skill["demonstrations"][0]["robot_path"])
    traj = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    meka = load_arm(urdf, base_link="upper", tip_link="palm_left", active_joints=joints)
    n = min(len(traj), len(path))
    err = np.linalg.norm(meka.fk(traj[:n, 1:]) - path[:n], axis=1).mean()
    print(f"meka: FK(rollout) vs predicted path: {err * 1000:.2f} mm")
    assert err < 0.01


# ------------------------------------------------------------ robot teacher by babbling
@pytest.fixture(scope="module")
def pr2_teaches_meka(tmp_path_factory, letter_file):
    """The PR2 teaches the Meka; both known only by their babbling (N = N_PR2_MEKA each).

    The demonstration is the PR2's own joint trajectory of a 0.2 m letter, traced with
    the real PR2 arm's IK (a skill the PR2 has mastered)."""
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.transfer.chain import trace

    d = tmp_path_factory.mktemp("pr2_meka")
    pr2, meka = load_arm("pr2"), load_arm("meka")
    pr2_home = PostureMapping.for_robot("pr2").forward([0.3, 0.2, -0.5, 1.2])[0]
    pr2_to_meka = PostureMapping.for_robot("meka").compose(
        PostureMapping.for_robot("pr2").inverse_mapping()
    )
    # 1. the teacher's babbling (the user records it on the PR2)
    assert _run("simulate-babbling", "--urdf", "pr2", "--home=" + ",".join(map(str, pr2_home)),
                "-n", str(N_PR2_MEKA), "--seed", "1", "-o", d / "teacher_babble.csv") == 0  # fmt: skip
    cfg = d / "meka.toml"
    cfg.write_text(
        f'[robot]\nname = "meka"\njoints = {list(meka.joint_names)!r}\n'.replace("'", '"')
        + f"[posture_mapping]  # meka = M @ [pr2; 1]\nmatrix = {pr2_to_meka.matrix.tolist()!r}\n"
        + f"[home]\nteacher = {pr2_home.tolist()!r}\n"
        + '[teacher]\nname = "pr2"\nbabbling = "teacher_babble.csv"\n'
        + f"joints = {list(pr2.joint_names)!r}\n".replace("'", '"')
        + "[lpa]\nn_min = 12\nc_min = 0.005\n"
    )
    # 2. the learner's babbling, around f_post(teacher home)
    assert _run("simulate-babbling", "--urdf", "meka", "--config", cfg, "-n", str(N_PR2_MEKA),
                "-o", d / "meka_babble.csv") == 0  # fmt: skip
    # 3. the demonstration: a letter around the PR2 hand, as PR2 joint angles
    hand = pr2.fk(pr2_home[None])[0]
    letter = _letter(letter_file)
    pts = letter - letter.mean(axis=0) + hand
    tr = trace(pr2, pts[None], pr2_home)
    assert tr.converged.all()
    t = np.arange(len(pts)) * 0.01
    demo = d / "pr2_demo.csv"
    np.savetxt(demo, np.column_stack([t, tr.q[0]]), delimiter=",", comments="",
               header="t," + ",".join(pr2.joint_names))  # fmt: skip
    # 4. fit (teacher babbling, no teacher model), transfer, rollout
    assert _run("fit", "--robot-data", d / "meka_babble.csv", "--config", cfg, "--demos", demo,
                "-o", d / "model.npz", "--quiet") == 0  # fmt: skip
    assert _run("transfer", d / "model.npz", demo, "-o", d / "skill.json", "--quiet") == 0
    assert _run("rollout", d / "skill.json", "-o", d / "traj.csv") == 0
    return d, pts


def test_robot_teacher_by_babbling_end_to_end(pr2_teaches_meka):
    d, letter_pr2 = pr2_teaches_meka
    meka = load_arm("meka")
    skill = json.loads((d / "skill.json").read_text())
    demo = skill["demonstrations"][0]
    assert demo["kind"] == "joint" and skill["joints"] == list(meka.joint_names)
    robot_path = np.asarray(demo["robot_path"])
    traj = np.loadtxt(d / "traj.csv", delimiter=",", skiprows=1)
    n = min(len(traj), len(robot_path))
    drawn = meka.fk(traj[:n, 1:])
    err = np.linalg.norm(drawn - robot_path[:n], axis=1)
    # where T_R^H puts the PR2's true letter in the Meka frame
    a = np.asarray(skill["alignment"])
    true_target = letter_pr2 @ a[:3, :3].T + a[:3, 3]
    err_true = np.linalg.norm(drawn - true_target[:n], axis=1)
    print(f"PR2 -> Meka by babbling: FK(rollout) vs predicted path {err.mean() * 1e3:.2f} mm "
          f"mean ({err.max() * 1e3:.1f} max); vs T_R^H(true PR2 letter) "
          f"{err_true.mean() * 1e3:.2f} mm mean")  # fmt: skip
    assert err.mean() < 0.01 and err_true.mean() < 0.01
    assert 0.1 < np.ptp(robot_path, axis=0).max() < 0.3  # the letter keeps about its size


def test_robot_teacher_model_is_self_contained(pr2_teaches_meka, capsys):
    from lpalfd.kinematics.learned import BabbledArm
    from lpalfd.teach.model import TeachModel

    d, _ = pr2_teaches_meka
    model = TeachModel.load(d / "model.npz")
    assert model.teacher.kind == "babbling" and model.teacher.n_babbled == N_PR2_MEKA
    teacher = model.teacher.load()
    assert isinstance(teacher, BabbledArm) and teacher.q_.shape == (N_PR2_MEKA, 4)
    assert model.summary["teacher_model"]["kind"] == "babbling"
    # transfer does not need the teacher's babbling file any more
    (d / "teacher_babble.csv").rename(d / "moved.csv")
    try:
        assert _run("transfer", d / "model.npz", d / "pr2_demo.csv", "-o", d / "s2.json",
                    "--quiet") == 0  # fmt: skip
    finally:
        (d / "moved.csv").rename(d / "teacher_babble.csv")
    a = json.loads((d / "skill.json").read_text())["demonstrations"][0]["joints"]
    b = json.loads((d / "s2.json").read_text())["demonstrations"][0]["joints"]
    np.testing.assert_allclose(a, b)


def test_robot_teacher_task_space_demo(pr2_teaches_meka):
    """A t,x,y,z demonstration in the PR2 frame is traced with the learned PR2 model."""
    d, letter_pr2 = pr2_teaches_meka
    demo = _write_demo(d / "pr2_task_demo.csv", letter_pr2)
    assert _run("transfer", d / "model.npz", demo, "-o", d / "s3.json", "--quiet") == 0
    dm = json.loads((d / "s3.json").read_text())["demonstrations"][0]
    assert dm["kind"] == "task"
    err = np.linalg.norm(np.asarray(dm["robot_path"]) - np.asarray(dm["target_path"]), axis=1)
    assert err.mean() < 0.01


def test_robot_teacher_bad_babbling(pr2_teaches_meka, tmp_path, capsys):
    d, _ = pr2_teaches_meka
    # the first 1,500 rows of both babblings: the checks are about reading the teacher's
    # file (a bad cell, too few rows, a misplaced key); 1,500 rows still fit both arms
    # (the guide's examples babble 1,500-2,000), in a fraction of the 5,000 rows' time
    lines = (d / "teacher_babble.csv").read_text().splitlines()[:1501]
    lines[7] = lines[7].replace(lines[7].split(",")[2], "oops", 1)
    (tmp_path / "teacher_babble.csv").write_text("\n".join(lines) + "\n")
    learner = tmp_path / "meka_babble.csv"
    learner.write_text("\n".join((d / "meka_babble.csv").read_text().splitlines()[:1501]) + "\n")
    cfg = tmp_path / "meka.toml"
    cfg.write_text((d / "meka.toml").read_text())
    assert _run("fit", "--robot-data", learner, "--config", cfg, "--demos",
                d / "pr2_demo.csv", "-o", tmp_path / "m.npz", "--quiet") == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "teacher_babble.csv" in err and "line 8" in err and "'oops' is not a number" in err
    assert _run("fit", "--robot-data", learner, "--config", cfg, "--demos",
                d / "pr2_demo.csv", "-o", tmp_path / "m.npz", "--quiet", "--drop-invalid") == 0  # fmt: skip
    assert "skipped 1 invalid row(s) of the teacher babbling" in capsys.readouterr().err
    (tmp_path / "m.npz").unlink()
    (tmp_path / "teacher_babble.csv").write_text("\n".join(lines[:1] + lines[10:40]) + "\n")
    assert _run("fit", "--robot-data", learner, "--config", cfg, "--demos",
                d / "pr2_demo.csv", "-o", tmp_path / "m.npz", "--quiet") == 2  # fmt: skip
    assert "too few babbling samples" in capsys.readouterr().err
    cfg.write_text((d / "meka.toml").read_text().replace('babbling = "teacher_babble.csv"\n',
                   'babbling = "teacher_babble.csv"\nbase = "x"\n'))  # fmt: skip
    assert _run("fit", "--robot-data", learner, "--config", cfg, "--demos",
                d / "pr2_demo.csv", "-o", tmp_path / "m.npz", "--quiet") == 2  # fmt: skip
    assert "does not apply with babbling" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()


def test_pose_demo_is_read_and_its_orientation_said_unused(small, tmp_path, capsys):
    """A ``t,x,y,z,qx,qy,qz,qw`` demonstration (issue 27): fit and transfer read it, say in
    one line that the orientation is not used (the babbling has none: a position
    transfer), and give what its position-only twin gives, array for array."""
    from scipy.spatial.transform import Rotation

    pos = np.loadtxt(small / "demo.csv", delimiter=",", skiprows=1)
    quat = Rotation.from_rotvec(np.outer(np.linspace(0, 1.2, len(pos)), [0, 0, 1.0])).as_quat()
    cols = "t,x,y,z,qx,qy,qz,qw"
    pose = tmp_path / "demo.csv"  # the same name: the same demonstration name in the skill
    np.savetxt(pose, np.column_stack([pos, quat]), delimiter=",", header=cols, comments="")
    runs = {}
    for kind, demo in (("position", small / "demo.csv"), ("pose", pose)):
        d = tmp_path / kind
        d.mkdir()
        capsys.readouterr()
        assert _run("fit", "--robot-data", small / "babble.csv", "--config",
                    small / "robot.toml", "--demos", demo, "-o", d / "m.npz", "--quiet") == 0  # fmt: skip
        fit_err = capsys.readouterr().err
        assert _run("transfer", d / "m.npz", demo, "-o", d / "s.json", "--quiet") == 0
        runs[kind] = (d, fit_err, capsys.readouterr().err)
    said = "the hand's orientation (qx, qy, qz, qw) was read, but this transfer uses the hand's position only"
    for text, command in ((runs["pose"][1], "fit"), (runs["pose"][2], "transfer")):
        lines = [ln for ln in text.splitlines() if said in ln]
        assert len(lines) == 1 and lines[0].startswith(f"lpalfd {command}: warning: ")
    assert said not in runs["position"][1] + runs["position"][2]
    a, b = np.load(runs["position"][0] / "m.npz"), np.load(runs["pose"][0] / "m.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        if a[k].dtype.kind in "fiub":
            assert np.array_equal(a[k], b[k]), k
    sa = json.loads((runs["position"][0] / "s.json").read_text())
    sb = json.loads((runs["pose"][0] / "s.json").read_text())
    assert sa["demonstrations"] == sb["demonstrations"] and sa["dmp"] == sb["dmp"]
