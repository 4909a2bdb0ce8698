"""A pose task through the command line (issue 27): babbling with the tool's orientation,
a demonstration with the hand's, ``fit`` -> ``transfer`` -> ``rollout``; the printed
estimate is checked against pinocchio's FK of the rolled-out joints."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lpalfd.cli.main import main
from lpalfd.correspondence.pose import pose_teacher
from lpalfd.io.tables import write_csv
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace.rotations import angle_between

pin = pytest.importorskip("pinocchio")

MEKA = Path(__file__).parents[2] / "src/lpalfd/kinematics/models/meka_left_arm.urdf"
JOINTS = [f"left_arm_j{i}" for i in range(7)]


def _run(*args: object) -> int:
    return main([str(a) for a in args])


def _toml(path: Path) -> Path:
    # the paper's Meka matrix on joints 0-3, the wrist held in the middle of its range
    m = np.zeros((8, 5))
    m[0, 0], m[0, 4] = -1.0, np.pi / 2
    m[1, 1] = -1.0
    m[2, 2], m[2, 4] = 1.0, np.pi / 2
    m[3, 3] = 1.0
    m[4, 4] = -1.495
    m[7, 4] = 1.0
    path.write_text(
        f"[robot]\njoints = {JOINTS!r}\n".replace("'", '"')
        + f"[posture_mapping]\nmatrix = {m.tolist()!r}\n"
        + "[home]\nhuman = [0.3, 0.2, -0.5, 1.2]\n"
        + "[babbling]\n"
    )
    return path


def _pin_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    model = pin.buildModelFromUrdf(str(MEKA))
    data = model.createData()
    base, tip = model.getFrameId("upper"), model.getFrameId("palm_left")
    pos, rot = [], []
    for qi in q:
        cfg = pin.neutral(model)
        for c, j in enumerate(JOINTS):
            cfg[model.joints[model.getJointId(j)].idx_q] = qi[c]
        pin.framesForwardKinematics(model, data, cfg)
        b, t = data.oMf[base], data.oMf[tip]
        pos.append(b.rotation.T @ (t.translation - b.translation))
        rot.append(b.rotation.T @ t.rotation)
    return np.asarray(pos), np.asarray(rot)


def _floats(pattern: str, text: str) -> list[float]:
    m = re.search(pattern, text)
    assert m, (pattern, text)
    return [float(v) for v in m.groups()]


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("pose")
    cfg = _toml(d / "robot.toml")
    assert _run("simulate-babbling", "--urdf", MEKA, "--base", "upper", "--tip", "palm_left",
                "--config", cfg, "-n", "1500", "--spread", "0.7", "--orientation",
                "-o", d / "b.csv") == 0  # fmt: skip
    h7 = pose_teacher(load_arm("human"))
    s = np.linspace(0.0, 1.0, 60)
    qh = np.tile(h7.home, (s.size, 1))
    qh[:, 0] += 0.06 * np.sin(2 * np.pi * s)
    qh[:, 3] += 0.05 * np.sin(np.pi * s)
    qh[:, 4] += 0.5 * (s - 0.5)
    qh[:, 5] += 0.7 * (s - 0.5)
    p, r = h7.fk_pose(qh)
    quat = Rotation.from_matrix(r).as_quat()
    write_csv(d / "demo.csv", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"],
              np.column_stack([s * 1.2, p, quat]))  # fmt: skip
    return d, cfg


def test_fit_transfer_rollout_of_a_pose_and_its_estimate(pose_run, capsys):
    d, cfg = pose_run
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert _run("fit", "--robot-data", d / "b.csv", "--config", cfg, "--demos",
                    d / "demo.csv", "-o", d / "m.npz", "--quiet") == 0  # fmt: skip
        capsys.readouterr()
        assert _run("transfer", d / "m.npz", d / "demo.csv", "-o", d / "s.json", "--quiet") == 0
        out = capsys.readouterr()
        assert "orientation (qx, qy, qz, qw) was read, but" not in out.err  # it is used
        mm, mm_max = _floats(r"estimated error ([\d.]+) mm mean, ([\d.]+) mm max", out.out)
        deg, deg_max = _floats(r"orientation ([\d.]+) deg mean, ([\d.]+) deg max", out.out)
        assert _run("rollout", d / "s.json", "-o", d / "t.csv") == 0
    skill = json.loads((d / "s.json").read_text())
    sd = skill["demonstrations"][0]
    traj = np.loadtxt(d / "t.csv", delimiter=",", skiprows=1)
    q = traj[:, 1 : 1 + 7]
    assert np.ptp(q, axis=0).min() > 1e-3  # all 7 joints move in the rollout
    n = min(len(q), len(sd["target_path"]))
    pos, rot = _pin_pose(q[:n])
    true_mm = 1000 * np.linalg.norm(pos - np.asarray(sd["target_path"])[:n], axis=1)
    true_deg = np.rad2deg(angle_between(rot, np.asarray(sd["target_rotations"])[:n]))
    assert true_mm.mean() < 10 and true_deg.mean() < 3, (true_mm.mean(), true_deg.mean())
    # the printed estimate is of the oracle's order, in millimetres and in degrees
    assert 0.3 < mm / max(true_mm.mean(), 1e-3) < 3, (mm, true_mm.mean())
    assert 0.3 < deg / max(true_deg.mean(), 1e-3) < 3, (deg, true_deg.mean())
    assert mm_max >= mm and deg_max >= deg


def test_the_orientation_is_read_where_the_babbling_has_it_and_said_where_unused(
    pose_run, tmp_path
):
    from lpalfd.exceptions import LpalfdWarning
    from lpalfd.io.tables import read_demo
    from lpalfd.teach import workflow as tw

    d, _ = pose_run
    table = np.loadtxt(d / "b.csv", delimiter=",", skiprows=1)
    write_csv(tmp_path / "b3.csv", [*JOINTS, "x", "y", "z"], table[:50, :10])
    assert tw.babbling_has_orientation(d / "b.csv", None)
    assert not tw.babbling_has_orientation(tmp_path / "b3.csv", None)
    demo = read_demo(d / "demo.csv", list(pose_teacher(load_arm("human")).joint_names))
    assert demo.orientations is not None
    with pytest.warns(LpalfdWarning, match="this transfer uses the hand's position only"):
        tw.warn_position_only([demo], "position")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tw.warn_position_only([demo], "pose")  # a pose transfer uses it: nothing said
