"""Tests for lpalfd.skills.joint_trajectory: JointTrajectory-shaped JSON/YAML."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpalfd.exceptions import FileFormatError
from lpalfd.skills.joint_trajectory import (
    joint_trajectory_message,
    read_joint_trajectory,
    write_joint_trajectory,
)
from lpalfd.skills.timing import joint_derivatives

NAMES = ["j1", "j2", "j3"]


def traj() -> tuple[np.ndarray, np.ndarray]:
    t = 0.5 + np.arange(50) * 0.02
    return t, np.column_stack([np.sin(t), np.cos(t), t])


def test_message_shape() -> None:
    t, q = traj()
    msg = joint_trajectory_message(t, q, NAMES, frame_id="base")
    assert msg["joint_names"] == NAMES and msg["header"]["frame_id"] == "base"
    assert len(msg["points"]) == 50
    p = msg["points"][-1]
    assert set(p) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    assert p["time_from_start"] == {"sec": 0, "nanosec": 980_000_000}
    qd, qdd = joint_derivatives(t, q)
    np.testing.assert_allclose(p["velocities"], qd[-1])
    np.testing.assert_allclose(p["accelerations"], qdd[-1])
    none = joint_trajectory_message(t, q, NAMES, derivatives=False)
    assert none["points"][0]["velocities"] == []


def test_nanosecond_carry() -> None:
    msg = joint_trajectory_message([0.0, 1.9999999999], [[0.0], [1.0]], ["j"])
    assert msg["points"][1]["time_from_start"] == {"sec": 2, "nanosec": 0}


@pytest.mark.parametrize("name", ["traj.json", "traj.yaml"])
def test_round_trip(tmp_path, name) -> None:
    if name.endswith("yaml"):
        pytest.importorskip("yaml")
    t, q = traj()
    path = write_joint_trajectory(tmp_path / name, t, q, NAMES)
    t2, q2, names, qd, qdd = read_joint_trajectory(path)
    assert names == NAMES
    np.testing.assert_allclose(t2, t - t[0], atol=1e-9)
    np.testing.assert_allclose(q2, q)
    np.testing.assert_allclose(qd, joint_derivatives(t, q)[0])
    np.testing.assert_allclose(qdd, joint_derivatives(t, q)[1])
    if name.endswith("json"):
        assert json.loads(path.read_text())["joint_names"] == NAMES


def test_bad_shapes_and_files(tmp_path) -> None:
    t, q = traj()
    with pytest.raises(ValueError, match="joint_names"):
        joint_trajectory_message(t, q, ["a", "b"])
    bad = tmp_path / "x.json"
    bad.write_text('{"points": []}')
    with pytest.raises(FileFormatError, match="not a JointTrajectory"):
        read_joint_trajectory(bad)
    bad.write_text("{")
    with pytest.raises(FileFormatError, match="not valid JSON"):
        read_joint_trajectory(bad)
