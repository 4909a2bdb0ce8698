"""The Franka Panda bag's recorded tool orientation against pinocchio (issue 27, step 2).

``../shared/realdata/recorded_data.bag`` (its SOURCES.md): the unstamped tool pose
``/control_arm_node/tool/current_pose`` beside ``/joint_states``. Its orientation must be
pinocchio's FK rotation of ``panda_hand_tcp`` in ``panda_link0`` (example-robot-data's
panda.urdf) at the paired joints, as its position is (bench/bench_franka_bag.py, step 5).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from lpalfd.data.rosbag import read_bag_babbling
from lpalfd.taskspace.rotations import angle_between

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def test_franka_bag_orientation_equals_pinocchio_fk(shared_dir) -> None:
    bag = shared_dir / "realdata" / "recorded_data.bag"
    if not bag.is_file():
        pytest.skip(f"needs ../shared ({bag})")
    pytest.importorskip("rosbags")
    pin = pytest.importorskip("pinocchio")
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    public_arms = pytest.importorskip("public_arms")
    try:
        urdf = public_arms.robots_dir() / "panda_description/urdf/panda.urdf"
    except Exception:  # the bench extra (example-robot-data) is not installed
        pytest.skip("needs example-robot-data (the bench extra)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unstamped: paired by receive time
        q, x, rot, _ = read_bag_babbling(
            bag, pose_topic="/control_arm_node/tool/current_pose", joints=JOINTS,
            tolerance=0.04, pairing="previous", orientation=True,
        )  # fmt: skip
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    frame = model.getFrameId("panda_hand_tcp")
    idx = [model.joints[model.getJointId(j)].idx_q for j in JOINTS]
    cfg = pin.neutral(model)
    pos, ref = np.empty((q.shape[0], 3)), np.empty((q.shape[0], 3, 3))
    for i, row in enumerate(q):  # the oracle, one configuration at a time
        cfg[idx] = row
        pin.framesForwardKinematics(model, data, cfg)
        pos[i], ref[i] = data.oMf[frame].translation, data.oMf[frame].rotation
    deg = np.degrees(angle_between(ref, rot))
    mm = np.linalg.norm(pos - x, axis=1) * 1000
    assert q.shape[0] > 1400
    # measured: median 0 deg (exact), 99.2 % below 0.01 deg, max 0.155 deg: the rare pair
    # whose pose was computed from a joint message other than the latest one
    assert np.median(deg) < 1e-4 and np.mean(deg < 0.01) > 0.98 and deg.max() < 0.5
    assert np.median(mm) < 0.01
