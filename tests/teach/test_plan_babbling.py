"""``lpalfd plan-babbling``, as a user runs it: a first babbling round too narrow for the
demonstration, the planned round recorded by the robot (the URDF's FK), a fit on both
rounds; checked with pinocchio FK on the URDF."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main
from lpalfd.kinematics.registry import load_arm
from lpalfd.skills.joint_trajectory import read_joint_trajectory
from lpalfd.skills.timing import check_limits
from lpalfd.skills.tour import through_postures, tour

DATA = Path(__file__).parents[1] / "fixtures"
LANKY = DATA / "lanky_arm.urdf"
JOINTS = ["turn", "lift", "twist", "bend"]
LIMITS = {"turn": (-2.2, 1.5), "lift": (-0.5, 3.0), "twist": (-2.3, 2.6), "bend": (-2.5, 0.0)}
VEL, ACC = 1.0, 2.0


def _run(*args: object) -> int:
    return main([str(a) for a in args])


def _toml(d: Path, *, limits: bool = True) -> Path:
    text = (DATA / "lanky.toml").read_text()
    extra = f"velocity_limits = {VEL}\nacceleration_limits = {ACC}\n"
    if limits:
        table = ", ".join(f"{j} = [{lo}, {hi}]" for j, (lo, hi) in LIMITS.items())
        extra += f"position_limits = {{ {table} }}\n"
    text = text.replace('joints = ["turn", "lift", "twist", "bend"]\n',
                        'joints = ["turn", "lift", "twist", "bend"]\n' + extra)  # fmt: skip
    p = d / ("robot.toml" if limits else "robot_nolimits.toml")
    p.write_text(text)
    return p


def _demo(d: Path) -> Path:
    """A 0.2 m synthetic "S" around the human hand at home (the teach tests' letter)."""
    human = load_arm("human")
    centre = human.fk(human.home[None, :])[0]
    s = np.linspace(0, 1, 150)
    pts = centre + np.column_stack([np.zeros_like(s), 0.06 * np.sin(2 * np.pi * s), 0.1 - 0.2 * s])
    p = d / "demo.csv"
    np.savetxt(p, np.column_stack([np.arange(150) * 0.01, pts]), delimiter=",",
               header="t,x,y,z", comments="")  # fmt: skip
    return p


def _pin_fk(q: np.ndarray) -> np.ndarray:
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(LANKY))
    data = model.createData()
    fid = model.getFrameId("tool")
    out = []
    for qq in q:
        pin.framesForwardKinematics(model, data, qq)
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


def _record(plan: Path, out: Path, cfg: Path) -> Path:
    """The robot records its tool position at the planned postures (the URDF's FK, as
    ``simulate-babbling --postures`` simulates it)."""
    assert _run("simulate-babbling", "--urdf", LANKY, "--base", "base", "--tip", "tool",
                "--config", cfg, "--postures", plan, "-o", out) == 0  # fmt: skip
    return out


@pytest.fixture(scope="module")
def rounds(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    cfg, demo = _toml(d), _demo(d)
    assert _run("simulate-babbling", "--urdf", LANKY, "--base", "base", "--tip", "tool",
                "--config", cfg, "-n", 1000, "--spread", 0.1, "-o", d / "b1.csv") == 0  # fmt: skip
    assert _run("fit", "--robot-data", d / "b1.csv", "--config", cfg, "--demos", demo,
                "-o", d / "m1.npz", "--quiet") == 0  # fmt: skip
    assert _run("plan-babbling", d / "m1.npz", demo, "-n", 1000, "-o", d / "plan.csv",
                "--trajectory", d / "plan.json") == 0  # fmt: skip
    _record(d / "plan.csv", d / "b2.csv", cfg)
    assert _run("fit", "--robot-data", d / "b1.csv", d / "b2.csv", "--config", cfg,
                "--demos", demo, "-o", d / "m2.npz", "--quiet") == 0  # fmt: skip
    for m in ("m1", "m2"):
        assert _run("transfer", d / f"{m}.npz", demo, "-o", d / f"s_{m}.json", "--quiet") == 0
    return d


def _size(model: Path) -> dict:
    from lpalfd.transfer.model import TransferModel

    return TransferModel.load(model).summary["alignment"]["size"]


def test_plan_covers_the_demonstration_at_full_size(rounds):
    first, both = _size(rounds / "m1.npz"), _size(rounds / "m2.npz")
    # the first round is too narrow: the skill was shrunk to fit it (inside the babbled
    # region and within the reach the babbling shows)
    assert first["factor"] < 0.8 and first["inside_before"] < 0.8
    assert first["reach_before"] < 0.5 and first["reach_after"] == 1.0
    # with the planned round, the full-size demonstration is babbled and within reach
    assert both["inside_before"] >= 0.95 and both["reach_before"] == 1.0
    assert both["factor"] == 1.0


def test_fit_on_both_rounds_is_accurate_at_full_size_by_pinocchio(rounds):
    errs = {}
    for m in ("m1", "m2"):
        d = json.loads((rounds / f"s_{m}.json").read_text())["demonstrations"][0]
        true = np.linalg.norm(_pin_fk(np.asarray(d["joints"])) - np.asarray(d["target_path"]),
                              axis=1)  # fmt: skip
        errs[m] = (float(true.mean()), float(true.max()), d["estimated_error_m"])
    # at full size as accurate as the shrunk first skill (both well under 0.1 mm)
    assert errs["m2"][0] < 1e-4 and errs["m2"][1] < 1e-3 and errs["m1"][0] < 1e-4
    # the printed estimate is not an echo of the truth by construction only: it follows it
    assert abs(errs["m2"][2] - errs["m2"][0]) <= max(0.3 * errs["m2"][0], 1e-4)


def test_plan_respects_the_position_limits(rounds):
    header = (rounds / "plan.csv").read_text().splitlines()[0].split(",")
    assert header == JOINTS
    q = np.loadtxt(rounds / "plan.csv", delimiter=",", skiprows=1)
    assert q.shape == (1000, 4)
    lo = np.array([LIMITS[j][0] for j in JOINTS])
    hi = np.array([LIMITS[j][1] for j in JOINTS])
    assert np.all(q >= lo) and np.all(q <= hi)


def test_trajectory_is_limited_and_passes_every_posture(rounds):
    t, q, names, qd, _ = read_joint_trajectory(rounds / "plan.json")
    assert names == JOINTS
    plan = np.loadtxt(rounds / "plan.csv", delimiter=",", skiprows=1)
    # home first and last, every planned posture in between
    assert q.shape[0] == plan.shape[0] + 2
    np.testing.assert_allclose(q[0], q[-1])
    assert np.allclose(qd[0], 0) and np.allclose(qd[-1], 0)
    assert {tuple(np.round(r, 9)) for r in q[1:-1]} == {tuple(np.round(r, 9)) for r in plan}
    # the controller's cubic Hermite segments, sampled finely, stay within 0.5 x limits
    from scipy.interpolate import CubicHermiteSpline

    spline = CubicHermiteSpline(t, q, qd, axis=0)
    fine = np.linspace(t[0], t[-1], 40 * t.size)
    check = check_limits(fine, spline(fine), velocity_limits=0.5 * VEL * 1.03,
                         acceleration_limits=0.5 * ACC * 1.03)  # fmt: skip
    assert check.ok, check.message()
    lo = np.array([LIMITS[j][0] for j in JOINTS])
    hi = np.array([LIMITS[j][1] for j in JOINTS])
    path = spline(fine)
    assert np.all(path >= lo - 1e-9) and np.all(path <= hi + 1e-9)


def test_without_position_limits_the_plan_stays_in_the_babbled_ranges(rounds, capsys):
    d = rounds
    cfg = _toml(d, limits=False)
    assert _run("fit", "--robot-data", d / "b1.csv", "--config", cfg, "--demos", d / "demo.csv",
                "-o", d / "m_nolim.npz", "--quiet") == 0  # fmt: skip
    capsys.readouterr()
    assert _run("plan-babbling", d / "m_nolim.npz", d / "demo.csv", "-n", 200,
                "-o", d / "plan_nolim.csv") == 0  # fmt: skip
    assert "WITHIN THE BABBLED RANGES ONLY" in capsys.readouterr().out
    b1 = np.loadtxt(d / "b1.csv", delimiter=",", skiprows=1)[:, :4]
    q = np.loadtxt(d / "plan_nolim.csv", delimiter=",", skiprows=1)
    assert np.all(q >= b1.min(0) - 1e-12) and np.all(q <= b1.max(0) + 1e-12)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-n", "0"], "-n must be >= 1"),
        (["--spread", "nan"], "--spread must be a finite number > 0"),
        (["--speed", "2"], "--speed is a fraction"),
        (["--trajectory", "plan.csv"], "--trajectory"),
        (["--trajectory", "t.txt"], "JointTrajectory is written as .json or .yaml"),
    ],
)
def test_bad_options_are_one_line(rounds, tmp_path, capsys, args, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    code = _run("plan-babbling", rounds / "m1.npz", rounds / "demo.csv", "-o", "plan.csv", *args)
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "t.txt").exists()


def test_fit_refuses_a_round_given_twice(rounds, capsys):
    d = rounds
    code = _run("fit", "--robot-data", d / "b1.csv", d / "b1.csv", "--config", d / "robot.toml",
                "--demos", d / "demo.csv", "-o", d / "twice.npz", "--quiet")  # fmt: skip
    assert code == 2 and "names a file twice" in capsys.readouterr().err
    assert not (d / "twice.npz").exists()


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("{ turn = [-2.2, 1.5] }", "must give every joint"),
        ("{ turn = [1.5, -2.2], lift = [0, 1], twist = [0, 1], bend = [-1, 0] }", "lower < upper"),
        ("{ turn = [-200, 200], lift = [0, 1], twist = [0, 1], bend = [-1, 0] }", "radians"),
        ("[1, 2]", "must be a table"),
    ],
)
def test_bad_position_limits(tmp_path, value, message):
    from lpalfd.exceptions import ConfigError
    from lpalfd.teach.config import load_config

    text = (
        (DATA / "lanky.toml")
        .read_text()
        .replace(
            'joints = ["turn", "lift", "twist", "bend"]\n',
            f'joints = ["turn", "lift", "twist", "bend"]\nposition_limits = {value}\n',
        )
    )
    (tmp_path / "r.toml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(tmp_path / "r.toml")


def test_recorded_postures_are_the_urdf_fk(rounds):
    q = np.loadtxt(rounds / "plan.csv", delimiter=",", skiprows=1)
    rec = np.loadtxt(rounds / "b2.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rec[:, :4], q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rec[:, 4:], _pin_fk(q), rtol=0, atol=1e-9)


def test_tour_and_timing_properties():
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (300, 3))
    order = tour(q, np.zeros(3), [1.0, 0.5, 2.0])
    assert sorted(order.tolist()) == list(range(300))

    # a nearest-neighbour tour is much shorter than a random order
    def length(p):
        return float(np.abs(np.diff(p, axis=0)).max(axis=1).sum())

    assert length(q[order]) < 0.5 * length(q)
    t, qq, qd = through_postures(q[order], velocity_limits=1.0, acceleration_limits=3.0)
    assert np.all(np.diff(t) > 0) and np.allclose(qd[[0, -1]], 0)
    np.testing.assert_array_equal(qq, q[order])


def test_placement_rotation_from_robot_toml_reaches_the_model(tmp_path):
    from lpalfd.exceptions import ConfigError
    from lpalfd.teach.config import load_config
    from lpalfd.transfer.model import TransferSettings

    text = (DATA / "lanky.toml").read_text() + "\n[placement]\nrotation = [0, 0, 30]\n"
    (tmp_path / "r.toml").write_text(text)
    st = load_config(tmp_path / "r.toml").settings()
    assert st.rotation == [0.0, 0.0, 30.0]
    assert TransferSettings.from_dict(st.to_dict()).rotation == [0.0, 0.0, 30.0]
    (tmp_path / "bad.toml").write_text(text.replace("[0, 0, 30]", "[0, 30]"))
    with pytest.raises(ConfigError, match=r"\[placement\] rotation must be 3 angles"):
        load_config(tmp_path / "bad.toml")


def test_rounds_with_time_stamps_join_into_one_recording():
    from lpalfd.cli.teach import _joined_times

    a, b = np.arange(0, 1, 0.01), np.arange(5, 5.5, 0.01)  # b's clock restarted elsewhere
    t = _joined_times([a, np.arange(0, 0.5, 0.01)])
    assert t.size == a.size + 50 and np.all(np.diff(t) > 0)
    assert t[a.size] - t[a.size - 1] > 1.0  # a gap: each round its own segment
    assert _joined_times([a, None]) is None and _joined_times([]) is None
    np.testing.assert_array_equal(_joined_times([b]), b)
