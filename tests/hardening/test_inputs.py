"""Malformed data inputs and sizes: exit code 2, one line naming the file/column/option,
no traceback, every existing file unchanged (issue 14, "inputs" class)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import assert_user_error, demo_points, snapshot, write_demo


def _babble(workdir, transform) -> None:
    text = (workdir / "babble.csv").read_text().splitlines()
    header, rows = text[0], [list(map(float, r.split(","))) for r in text[1:]]
    data = np.asarray(rows)
    data = transform(data)
    np.savetxt(workdir / "bad.csv", data, delimiter=",", header=header, comments="", fmt="%.17g")


def _fit(cli, d, babble="bad.csv", demo="demo.csv"):
    return cli("fit", "--robot-data", d / babble, "--config", d / "robot.toml",
               "--demos", d / demo, "-o", d / "new_model.npz", "--quiet")  # fmt: skip


def _const(j, eps=0.0):
    def f(a):
        a = a.copy()
        a[:, j] = 0.5 + eps * np.arange(a.shape[0])
        return a

    return f


@pytest.mark.parametrize(
    ("transform", "needle"),
    [
        (_const(1), "'lift' does not move"),
        (_const(2, 1e-15), "'twist' does not move"),
        (lambda a: a * np.where(np.arange(a.shape[1]) >= 4, 1e300, 1.0), "beyond"),
    ],
    ids=["constant-joint", "joint-varies-1e-12", "positions-1e300"],
)
def test_bad_babbling_values(workdir, cli, transform, needle):
    _babble(workdir, transform)
    before = snapshot(workdir)
    assert_user_error(_fit(cli, workdir), "bad.csv", needle)
    assert snapshot(workdir) == before


def test_underscore_number_is_not_ten(workdir, cli):
    lines = (workdir / "babble.csv").read_text().splitlines()
    cells = lines[5].split(",")
    cells[0] = "1_0"
    lines[5] = ",".join(cells)
    (workdir / "bad.csv").write_text("\n".join(lines) + "\n")
    before = snapshot(workdir)
    assert_user_error(_fit(cli, workdir), "bad.csv", "line 6", "'1_0' is not a number")
    assert snapshot(workdir) == before


def test_complex_npz_column(workdir, cli):
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (100, 4)).astype(complex)
    np.savez(workdir / "bad.npz", q=q, x=rng.uniform(size=(100, 3)),
             joints=np.array(["turn", "lift", "twist", "bend"]))  # fmt: skip
    before = snapshot(workdir)
    assert_user_error(_fit(cli, workdir, babble="bad.npz"), "bad.npz", "'q'", "complex")
    assert snapshot(workdir) == before


@pytest.mark.parametrize(
    ("dt", "scale", "needle"),
    [(0.01, 1e300, "beyond"), (1e-200, 1.0, "sampling period"), (1e4, 1.0, "sampling period")],
    ids=["t-times-1e300", "dt-1e-200", "dt-1e4"],
)
def test_bad_demo_time(workdir, cli, dt, scale, needle):
    pts = demo_points()
    t = np.arange(len(pts)) * dt * scale
    np.savetxt(workdir / "bad_demo.csv", np.column_stack([t, pts]), delimiter=",",
               header="t,x,y,z", comments="", fmt="%.17g")  # fmt: skip
    before = snapshot(workdir)
    assert_user_error(_fit(cli, workdir, babble="babble.csv", demo="bad_demo.csv"),
                      "bad_demo.csv", needle)  # fmt: skip
    res = cli("transfer", workdir / "model.npz", workdir / "bad_demo.csv",
              "-o", workdir / "s.json", "--quiet")  # fmt: skip
    assert_user_error(res, "bad_demo.csv", needle)
    assert snapshot(workdir) == before


def test_still_demonstration_warns(workdir, cli):
    pts = np.repeat(demo_points()[:1], 30, axis=0)
    write_demo(workdir / "still.csv", pts)
    rc, _out, err = cli("transfer", workdir / "model.npz", workdir / "still.csv",
                        "-o", workdir / "s.json", "--quiet")  # fmt: skip
    assert "does not move" in err and "still" in err and err.count("does not move") == 1
    assert "Traceback" not in err
    assert rc in (0, 2)


ROLLOUT_CASES = [
    (["--duration", "1e9"], "exceeds the limit"),
    (["--dt", "1e-12"], "exceeds the limit"),
    (["--dt", "10", "--duration", "1"], "single sample"),
    (["--dt", "nan"], "--dt"),
    (["--duration", "-1"], "--duration"),
    (["--start", "nan,0,0,0"], "--start"),
    (["--goal", "1,2"], "goal"),
]


@pytest.mark.parametrize(
    ("args", "needle"), ROLLOUT_CASES, ids=[" ".join(a) for a, _ in ROLLOUT_CASES]
)
def test_rollout_bounds(workdir, cli, args, needle):
    before = snapshot(workdir)
    res = cli("rollout", workdir / "skill.json", *args, "-o", workdir / "traj.csv")
    assert_user_error(res, needle)
    assert snapshot(workdir) == before


SIM_CASES = [
    (["-n", "100000000"], "exceeds the limit"),
    (["--noise=-1"], "--noise"),
    (["--noise", "nan"], "--noise"),
    (["--spread", "inf"], "--spread"),
    (["--seed", "-3"], "--seed"),
]


@pytest.mark.parametrize(("args", "needle"), SIM_CASES, ids=[" ".join(a) for a, _ in SIM_CASES])
def test_simulate_bounds(workdir, cli, args, needle):
    before = snapshot(workdir)
    res = cli("simulate-babbling", "--urdf", workdir / "arm.urdf", "--base", "base", "--tip",
              "tool", *args, "-o", workdir / "babble.csv")  # fmt: skip
    assert_user_error(res, needle)
    assert snapshot(workdir) == before


def test_joint_demo_outside_teacher_limits_clips_with_a_warning_in_fit_and_transfer(workdir, cli):
    from lpalfd.kinematics.registry import load_arm

    human = load_arm("human")
    n = 30
    q = np.tile(human.home, (n, 1))
    q[:, 3] = np.linspace(human.home[3], human.upper[3] + 0.3, n)  # past the elbow's limit
    t = np.arange(n) * 0.01
    cols = ",".join(["t", *human.joint_names])
    np.savetxt(workdir / "jdemo.csv", np.column_stack([t, q]), delimiter=",", header=cols,
               comments="")  # fmt: skip
    res = cli("transfer", workdir / "model.npz", workdir / "jdemo.csv", "-o",
              workdir / "js.json", "--quiet")  # fmt: skip
    assert res[0] == 0, res[2]
    assert "clipped" in res[2]
    res = _fit(cli, workdir, babble="babble.csv", demo="jdemo.csv")
    assert "clipped" in res[2] and "Traceback" not in res[2]
