"""The tool frame's orientation (issue 27): :meth:`Arm.fk_pose` against pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.kinematics.arm import Arm, JointSpec, transform_from_xyz_rpy
from lpalfd.kinematics.registry import load_arm
from lpalfd.kinematics.solver import LMOptions

pin = pytest.importorskip("pinocchio")


def _random_q(arm: Arm, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(arm.lower, arm.upper, size=(n, arm.n_joints))


def _pin_frames(model, frame: str, base: str, joint_names, q_rows):
    data = model.createData()
    fid, bid = model.getFrameId(frame), model.getFrameId(base)
    idx = [model.joints[model.getJointId(j)].idx_q for j in joint_names]
    q = pin.neutral(model)
    pos, rot = np.empty((len(q_rows), 3)), np.empty((len(q_rows), 3, 3))
    for k, row in enumerate(q_rows):  # the oracle is per configuration by design
        q[idx] = row
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        m = data.oMf[bid].inverse() * data.oMf[fid]
        pos[k], rot[k] = m.translation, m.rotation
    return pos, rot


def test_pr2_tool_frame_matches_pinocchio(shared_dir) -> None:
    urdf = shared_dir / "robots/reference/pr2/pr2.urdf"
    if not urdf.exists():
        pytest.skip("needs ../shared")
    arm = load_arm("pr2")
    model = pin.buildModelFromUrdf(str(urdf))
    q = _random_q(arm, 500, seed=3)
    p_ref, r_ref = _pin_frames(model, arm.tip_link, arm.base_link, arm.joint_names, q)
    pos, rot = arm.fk_pose(q)
    assert np.max(np.abs(pos - p_ref)) < 1e-9
    assert np.max(np.abs(rot - r_ref)) < 1e-9


def test_public_arm_tool_frames_match_pinocchio() -> None:
    """Panda and UR5 (``example-robot-data``, the bench extra), 4 active joints."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    public_arms = pytest.importorskip("public_arms")
    try:
        public_arms.robots_dir()
    except Exception:  # the bench extra (example-robot-data) is not installed
        pytest.skip("needs example-robot-data (the bench extra)")
    for name in ("panda", "ur5"):
        spec = public_arms.ARMS[name]
        arm = spec.load()
        model = pin.buildModelFromUrdf(spec.path)
        data = model.createData()
        q_full = pin.neutral(model)
        for j, v in arm.fixed_positions.items():
            if model.existJointName(j):
                q_full[model.joints[model.getJointId(j)].idx_q] = v
        idx = [model.joints[model.getJointId(j)].idx_q for j in arm.joint_names]
        fid, bid = model.getFrameId(spec.tip_link), model.getFrameId(spec.base_link)
        q = _random_q(arm, 200, seed=4)
        pos, rot = arm.fk_pose(q)
        for k, row in enumerate(q):
            q_full[idx] = row
            pin.forwardKinematics(model, data, q_full)
            pin.updateFramePlacements(model, data)
            m = data.oMf[bid].inverse() * data.oMf[fid]
            assert np.max(np.abs(pos[k] - m.translation)) < 1e-9, name
            assert np.max(np.abs(rot[k] - m.rotation)) < 1e-9, name


def test_pose_agrees_with_position_chain_and_is_a_rotation() -> None:
    joints = [
        JointSpec("rz", transform_from_xyz_rpy([0, 0, 0.1], [0.1, 0.2, 0.3]), [0, 0, 1]),
        JointSpec("slide", transform_from_xyz_rpy([0.2, 0, 0]), [1, 1, 0], "prismatic", 0, 0.5),
        JointSpec("ry", transform_from_xyz_rpy([0.3, 0, 0]), [0, 1, 0]),
    ]
    tip = transform_from_xyz_rpy([0.05, 0.0, 0.0], [0.4, -0.2, 0.9])
    arm = Arm(joints, tip_transform=tip, tool_offset=[0.1, 0.0, 0.05])
    q = _random_q(arm, 300, seed=5)
    pos, rot = arm.fk_pose(q)
    np.testing.assert_allclose(pos, arm.fk(q), atol=1e-14)
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    # One posture by hand: the chain of 4x4 transforms.
    t = np.eye(4)
    for j, v in zip(joints, q[7], strict=True):
        move = np.eye(4)
        if j.kind == "prismatic":
            move[:3, 3] = j.axis * v
        else:
            k = np.array(
                [[0, -j.axis[2], j.axis[1]], [j.axis[2], 0, -j.axis[0]], [-j.axis[1], j.axis[0], 0]]
            )
            move[:3, :3] = np.eye(3) + np.sin(v) * k + (1 - np.cos(v)) * (k @ k)
        t = t @ j.origin @ move
    t = t @ tip
    np.testing.assert_allclose(rot[7], t[:3, :3], atol=1e-14)
    p1, r1 = arm.fk_pose(q[7])
    assert p1.shape == (3,) and r1.shape == (3, 3)


def _chain7() -> Arm:
    """A 7-joint arm shaped like a Panda (shoulder 3, elbow 1, wrist 3), no URDF needed."""
    t = transform_from_xyz_rpy
    joints = [
        JointSpec("j1", t([0, 0, 0.33]), [0, 0, 1], lower=-2.9, upper=2.9),
        JointSpec("j2", t([0, 0, 0], [-1.5708, 0, 0]), [0, 0, 1], lower=-1.76, upper=1.76),
        JointSpec("j3", t([0, -0.316, 0], [1.5708, 0, 0]), [0, 0, 1], lower=-2.9, upper=2.9),
        JointSpec("j4", t([0.0825, 0, 0], [1.5708, 0, 0]), [0, 0, 1], lower=-3.07, upper=-0.07),
        JointSpec("j5", t([-0.0825, 0.384, 0], [-1.5708, 0, 0]), [0, 0, 1], lower=-2.9, upper=2.9),
        JointSpec("j6", t([0, 0, 0], [1.5708, 0, 0]), [0, 0, 1], lower=-0.02, upper=3.75),
        JointSpec("j7", t([0.088, 0, 0], [1.5708, 0, 0]), [0, 0, 1], lower=-2.9, upper=2.9),
    ]
    return Arm(joints, tip_transform=t([0, 0, 0.107]), name="chain7")


def test_pose_jacobian_is_the_derivative_of_the_pose() -> None:
    from scipy.spatial.transform import Rotation

    arm = _chain7()
    q = _random_q(arm, 50, seed=6)
    pos, rot, jac = arm.fk_pose_jac(q)
    np.testing.assert_allclose(pos, arm.fk(q), atol=1e-14)
    np.testing.assert_allclose(rot, arm.fk_pose(q)[1], atol=1e-15)
    eps = 1e-6
    for i in range(arm.n_joints):
        d = np.zeros(arm.n_joints)
        d[i] = eps
        p1, r1 = arm.fk_pose(q + d)
        p0, r0 = arm.fk_pose(q - d)
        np.testing.assert_allclose(jac[:, :3, i], (p1 - p0) / (2 * eps), atol=1e-8)
        # angular velocity: log(R(q + d) R(q - d)^T) / (2 eps), in the base frame
        w = Rotation.from_matrix(r1 @ np.swapaxes(r0, 1, 2)).as_rotvec() / (2 * eps)
        np.testing.assert_allclose(jac[:, 3:, i], w, atol=1e-8)


def test_pose_ik_reaches_poses_of_a_7_joint_arm() -> None:
    from lpalfd.taskspace.rotations import angle_between

    arm = _chain7()
    rng = np.random.default_rng(7)
    q_true = _random_q(arm, 200, seed=8)
    p, r = arm.fk_pose(q_true)
    q0 = np.clip(q_true + rng.normal(0, 0.3, q_true.shape), arm.lower, arm.upper)
    res = arm.ik_pose(p, r, q0, tol=1e-7)
    assert res.success_rate > 0.95
    ok = res.converged
    p2, r2 = arm.fk_pose(res.q[ok])
    assert np.max(np.linalg.norm(p2 - p[ok], axis=1)) < 1e-6
    assert np.max(angle_between(r2, r[ok])) < 1e-5
    assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper)
    # position-only IK from the same starts leaves the orientation free: it differs
    pos_only = arm.ik(p, q0)
    assert np.median(angle_between(arm.fk_pose(pos_only.q)[1], r)) > 1e-3


def test_pose_ik_on_a_4_joint_arm_reports_how_far() -> None:
    from scipy.spatial.transform import Rotation

    arm = load_arm("human")  # 4 joints: most orientations are out of reach
    q = _random_q(arm, 20, seed=9)
    p, r = arm.fk_pose(q)
    turned = Rotation.from_rotvec([0.0, 0.0, 0.8]).as_matrix() @ r
    res = arm.ik_pose(p, turned, q)
    assert not res.converged.any()
    assert np.all(res.residual > 1e-3)
    with pytest.raises(Exception, match="proper rotation"):
        arm.ik_pose(p, 2 * r, q)


def test_pose_ik_give_up_stops_poses_out_of_reach_and_leaves_the_others() -> None:
    from lpalfd.correspondence.pose import (
        POSE_GIVE_UP_EVERY,
        POSE_GIVE_UP_M,
        POSE_GIVE_UP_PROGRESS,
        POSE_IK_WEIGHT,
        pose_teacher,
        teacher_pose_path,
    )

    arm = pose_teacher(load_arm("human"))  # the 7-joint teacher of the pose chain
    rng = np.random.default_rng(3)
    q_true = _random_q(arm, 60, seed=4)
    p, r = arm.fk_pose(q_true)
    p[30:] += [1.5, 0.0, 0.0]  # half of the targets 1.5 m away: out of the arm's reach
    q0 = np.clip(q_true + rng.normal(0, 0.2, q_true.shape), arm.lower, arm.upper)
    kw = {"weight": POSE_IK_WEIGHT, "tol": 1e-7, "max_iter": 200}
    full = arm.ik_pose(p, r, q0, **kw)
    stop = arm.ik_pose(
        p, r, q0, **kw, check_every=POSE_GIVE_UP_EVERY, min_progress=POSE_GIVE_UP_PROGRESS,
        stall_above=POSE_GIVE_UP_M,
    )  # fmt: skip
    assert full.converged[:30].mean() > 0.9 and not full.converged[30:].any()
    # the far targets stop at the second check instead of running every iteration
    assert full.n_iter == 200 and stop.n_iter == 2 * POSE_GIVE_UP_EVERY
    # the reached ones are the same postures, bit for bit
    np.testing.assert_array_equal(stop.converged, full.converged)
    np.testing.assert_array_equal(stop.q[full.converged], full.q[full.converged])
    # stall_above: no row is stopped below it (here: every row is above 1 km)
    never = arm.ik_pose(p, r, q0, **kw, check_every=POSE_GIVE_UP_EVERY, stall_above=1e3)
    np.testing.assert_array_equal(never.q, full.q)
    # through teacher_pose_path: the reached flags and postures as without giving up
    a = teacher_pose_path(arm, p, r, q0, tol=1e-5)
    b = teacher_pose_path(arm, p, r, q0, tol=1e-5, give_up=True)
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[0][a[1]], b[0][a[1]])
    with pytest.raises(ValueError, match="stall_above"):
        LMOptions(stall_above=-1.0)
