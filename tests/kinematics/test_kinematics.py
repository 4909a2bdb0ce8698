"""Tests of lpalfd.kinematics: arm models vs pinocchio, Jacobian, IK, input errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lpalfd.kinematics.arm import (
    Arm,
    IKResult,
    JointSpec,
    transform_from_xyz_rpy,
    warm_started_ik,
    warm_started_ik_many,
)
from lpalfd.kinematics.registry import KNOWN_ARMS, load_arm, model_text
from lpalfd.kinematics.solver import LMOptions, lm_step, solve_lm
from lpalfd.kinematics.urdf import arm_from_urdf

PR2_JOINTS = (
    "l_shoulder_pan_joint",
    "l_shoulder_lift_joint",
    "l_upper_arm_roll_joint",
    "l_elbow_flex_joint",
)
MEKA_JOINTS = tuple(f"left_arm_j{i}" for i in range(4))


@pytest.fixture(scope="module")
def arms() -> dict[str, Arm]:
    return {n: load_arm(n) for n in ("human", "pr2", "meka")}


def _random_q(arm: Arm, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(arm.lower, arm.upper, (n, arm.n_joints))


# ---------------------------------------------------------------- pinocchio oracle
pin = pytest.importorskip("pinocchio")


def _pin_positions(model, frame: str, base: str, joint_names, q_rows) -> np.ndarray:
    """Position of ``frame`` relative to ``base`` for each row (other joints at 0)."""
    data = model.createData()
    fid, bid = model.getFrameId(frame), model.getFrameId(base)
    assert fid < model.nframes and bid < model.nframes
    idx = [model.joints[model.getJointId(j)].idx_q for j in joint_names]
    q = pin.neutral(model)
    out = np.empty((len(q_rows), 3))
    for k, row in enumerate(q_rows):  # the oracle is per configuration by design
        q[idx] = row
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        out[k] = (data.oMf[bid].inverse() * data.oMf[fid]).translation
    return out


def _pin_joint_info(model, names):
    lo = np.array(
        [model.lowerPositionLimit[model.joints[model.getJointId(n)].idx_q] for n in names]
    )
    hi = np.array(
        [model.upperPositionLimit[model.joints[model.getJointId(n)].idx_q] for n in names]
    )
    return lo, hi


@pytest.fixture(scope="module")
def meka_reference_urdf(shared_dir: Path, tmp_path_factory) -> str:
    """Expand the reference Meka xacro (old macro syntax) into a flat URDF string."""
    xacro = pytest.importorskip("xacro")
    ref = shared_dir / "robots" / "reference" / "meka"
    tmp = tmp_path_factory.mktemp("meka")
    for stem in ("A2R4_arm_defs", "H2R4_hand_defs"):
        t = (ref / f"{stem}.urdf.xacro").read_text()
        t = re.sub(r'xmlns:xacro="[^"]*"', 'xmlns:xacro="http://www.ros.org/wiki/xacro"', t)
        t = re.sub(r"<(/?)(macro|insert_block)\b", r"<\1xacro:\2", t)
        t = re.sub(r"<(/?)(m3_\w+)\b", r"<\1xacro:\2", t)
        t = t.replace('<xacro:m3_arm_transmission lr="${lr}"/>', "")
        (tmp / f"{stem}.urdf.xacro").write_text(t)
    wrapper = tmp / "meka_left.urdf.xacro"
    wrapper.write_text(
        """<?xml version="1.0"?>
<robot name="meka_left" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="M_PI" value="3.141592653589793"/>
  <xacro:property name="MESH" value="meka_description/meshes"/>
  <xacro:property name="MESH_COLL" value="meka_description/meshes"/>
  <xacro:macro name="inertial_cuboid_with_pose" params="mass x_length y_length z_length *origin">
    <inertial>
      <xacro:insert_block name="origin"/>
      <mass value="${mass}"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </xacro:macro>
  <xacro:macro name="m3_arm_transmission" params="lr"/>
  <xacro:macro name="m3_hand_transmission" params="lr"/>
  <xacro:include filename="A2R4_arm_defs.urdf.xacro"/>
  <xacro:include filename="H2R4_hand_defs.urdf.xacro"/>
  <link name="upper"/>
  <xacro:m3_arm side="L" lr="left" reflect="-1" rotate="1" parent="upper">
    <origin xyz="0.0 0.18465 0.2337" rpy="0 0 0"/>
  </xacro:m3_arm>
  <xacro:m3_hand lr="left" reflect="1" parent="handmount_left" use_mimic="false">
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </xacro:m3_hand>
</robot>
"""
    )
    return xacro.process_file(str(wrapper)).toprettyxml()


def test_pr2_fk_matches_pinocchio_reference(arms, shared_dir):
    model = pin.buildModelFromUrdf(str(shared_dir / "robots/reference/pr2/pr2.urdf"))
    arm = arms["pr2"]
    q = _random_q(arm, 10_000, seed=1)
    ref = _pin_positions(model, "l_wrist_flex_link", "torso_lift_link", PR2_JOINTS, q)
    assert np.max(np.abs(arm.fk(q) - ref)) < 1e-9
    lo, hi = _pin_joint_info(model, PR2_JOINTS)
    np.testing.assert_array_equal(arm.lower, lo)
    np.testing.assert_array_equal(arm.upper, hi)
    # Axes (in the joint frames) equal the reference ones.
    for spec in arm.joints:
        jid = model.getJointId(spec.name)
        if model.joints[jid].shortname().startswith("JointModelR"):
            np.testing.assert_allclose(spec.axis, _pin_axis(model, jid), atol=1e-15)


def _pin_axis(model, jid) -> np.ndarray:
    """Unit axis of a pinocchio revolute joint, in its joint frame."""
    short = model.joints[jid].shortname()
    if "Unaligned" in short:
        return np.asarray(model.joints[jid].extract().axis).ravel()
    # JointModelRX/RY/RZ and the continuous JointModelRUBX/RUBY/RUBZ: last letter.
    return np.eye(3)["XYZ".index(short[-1])]


def test_meka_fk_matches_pinocchio_reference(arms, meka_reference_urdf):
    model = pin.buildModelFromXML(meka_reference_urdf)
    arm = arms["meka"]
    q = _random_q(arm, 10_000, seed=2)
    ref = _pin_positions(model, "palm_left", "upper", MEKA_JOINTS, q)
    assert np.max(np.abs(arm.fk(q) - ref)) < 1e-9
    lo, hi = _pin_joint_info(model, MEKA_JOINTS)
    np.testing.assert_allclose(arm.lower, lo, rtol=0, atol=1e-15)
    np.testing.assert_allclose(arm.upper, hi, rtol=0, atol=1e-15)
    # All 7 joints (including the held ones) against the reference: axes and limits.
    all_names = [f"left_arm_j{i}" for i in range(7)]
    lo7, hi7 = _pin_joint_info(model, all_names)
    specs = {s.name: s for s in arm.joints}
    for k, n in enumerate(all_names):
        jid = model.getJointId(n)
        np.testing.assert_allclose(specs[n].axis, _pin_axis(model, jid), atol=1e-15)
        assert abs(specs[n].lower - lo7[k]) < 1e-15 and abs(specs[n].upper - hi7[k]) < 1e-15


def test_meka_reference_urdf_parses_with_our_loader(meka_reference_urdf):
    """Our URDF loader on the expanded reference agrees with the shipped model."""
    ref = arm_from_urdf(
        meka_reference_urdf, "upper", "palm_left", active_joints=MEKA_JOINTS, name="ref"
    )
    ours = load_arm("meka")
    q = _random_q(ours, 1000, seed=3)
    assert np.max(np.abs(ref.fk(q) - ours.fk(q))) < 1e-12


def test_human_model_matches_spec(arms):
    h = arms["human"]
    assert h.joint_names == ("shoulder_pitch", "shoulder_yaw", "upper_arm_roll", "elbow_flex")
    np.testing.assert_array_equal(h.home, [0.3, 0.2, -0.5, 1.2])
    np.testing.assert_array_equal(h.lower, [-2.0, -1.5, -2.6, 0.0])
    # people's ranges (AAOS): 60 deg of shoulder extension, 150 deg of elbow flexion
    np.testing.assert_allclose(h.upper, np.deg2rad([90 + 60, 126.05, 131.78, 150]), atol=1e-3)
    assert set(h.fixed_positions) == {"forearm_roll", "wrist_flex", "wrist_yaw"}
    np.testing.assert_allclose(h.fk(np.zeros(4)), [0.5, 0.2, 0.0], atol=1e-15)
    # Positive pitch: arm down; positive yaw: arm left; flexion bends toward -y.
    assert h.fk([0.5, 0, 0, 0])[2] < 0
    assert h.fk([0, 0.5, 0, 0])[1] > 0.2
    assert h.fk([0, 0, 0, 1.0])[1] < 0.2
    # The wrist joints do not move the tool (the wrist axes meet at the wrist centre).
    full = load_arm("human", active_joints=[j.name for j in h.joints])
    q7 = np.c_[np.tile(h.home, (50, 1)), np.random.default_rng(0).uniform(-0.5, 0.5, (50, 3))]
    np.testing.assert_allclose(full.fk(q7), np.tile(h.fk(h.home), (50, 1)), atol=1e-15)


def test_shipped_models_are_package_resources():
    for name in KNOWN_ARMS:
        text = model_text(name)
        assert text.lstrip().startswith("<?xml") and "<!--" in text


def test_load_arm_case_insensitive_and_overrides(arms):
    assert load_arm("MEKA").joint_names == MEKA_JOINTS
    a = load_arm("pr2", tool_offset=[0.1, 0, 0], name="pr2_tool")
    assert a.name == "pr2_tool"
    q = np.zeros((1, 4))
    np.testing.assert_allclose(a.fk(q) - arms["pr2"].fk(q), [[0.1, 0, 0]], atol=1e-15)
    b = load_arm("meka", fixed_positions={"left_arm_j4": 0.2})
    assert b.fixed_positions["left_arm_j4"] == 0.2


def test_load_arm_from_path(tmp_path):
    p = tmp_path / "m.urdf"
    p.write_text(model_text("pr2"))
    a = load_arm(
        p, base_link="torso_lift_link", tip_link="l_wrist_flex_link", active_joints=PR2_JOINTS
    )
    b = load_arm("pr2")
    q = _random_q(b, 100)
    np.testing.assert_allclose(a.fk(q), b.fk(q), atol=1e-15)
    # All movable joints on the path by default; the continuous one gets [-pi, pi].
    c = load_arm(str(p), base_link="torso_lift_link", tip_link="l_wrist_flex_link")
    assert c.n_joints == 6 and c.lower[4] == -np.pi and c.upper[4] == np.pi


# ------------------------------------------------------------- FK / Jacobian
@pytest.mark.parametrize("name", ["human", "pr2", "meka"])
def test_jacobian_matches_finite_differences(arms, name):
    arm = arms[name]
    q = _random_q(arm, 200, seed=4)
    jac = arm.jacobian(q)
    assert jac.shape == (200, 3, arm.n_joints)
    eps = 1e-6
    num = np.empty_like(jac)
    for i in range(arm.n_joints):
        d = np.zeros(arm.n_joints)
        d[i] = eps
        num[:, :, i] = (arm.fk(q + d) - arm.fk(q - d)) / (2 * eps)
    assert np.max(np.abs(jac - num)) < 1e-8


def test_prismatic_joint_and_jacobian():
    joints = [
        JointSpec("rz", transform_from_xyz_rpy([0, 0, 0.1], [0.1, 0.2, 0.3]), [0, 0, 1]),
        JointSpec("slide", transform_from_xyz_rpy([0.2, 0, 0]), [1, 1, 0], "prismatic", 0, 0.5),
        JointSpec("ry", transform_from_xyz_rpy([0.3, 0, 0]), [0, 1, 0]),
    ]
    arm = Arm(joints, tool_offset=[0.1, 0.0, 0.05])
    q = _random_q(arm, 100)
    eps = 1e-6
    jac = arm.jacobian(q)
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        np.testing.assert_allclose(
            jac[:, :, i], (arm.fk(q + d) - arm.fk(q - d)) / (2 * eps), atol=1e-8
        )
    # A prismatic joint at the tip.
    arm2 = Arm(joints[:2], tool_offset=[0.0, 0.1, 0.0])
    q2 = np.array([[0.3, 0.2]])
    t = transform_from_xyz_rpy([0, 0, 0.1], [0.1, 0.2, 0.3])
    rz = transform_from_xyz_rpy(rpy=[0, 0, 0.3])
    p = t @ rz @ np.r_[0.2 + 0.2 / np.sqrt(2), 0.2 / np.sqrt(2) + 0.1, 0, 1]
    np.testing.assert_allclose(arm2.fk(q2)[0], p[:3], atol=1e-15)


def test_link_positions_layout(arms):
    arm = arms["meka"]
    q = _random_q(arm, 300)
    pts = arm.link_positions(q)
    assert pts.shape == (300, 5, 3) and len(arm.point_names) == 5
    np.testing.assert_array_equal(pts[:, -1], arm.fk(q))
    # Segment lengths are posture independent.
    upper = np.linalg.norm(pts[:, 2] - pts[:, 0], axis=1)
    np.testing.assert_allclose(upper, np.hypot(0.27857, 0.03175), atol=1e-12)
    fore = np.linalg.norm(pts[:, 4] - pts[:, 3], axis=1)
    np.testing.assert_allclose(fore, 0.27747 + 0.04414, atol=1e-12)


def test_single_sample_shapes(arms):
    arm = arms["pr2"]
    q = np.zeros(4)
    assert arm.fk(q).shape == (3,)
    assert arm.jacobian(q).shape == (3, 4)
    assert arm.link_positions(q).shape == (5, 3)
    assert arm.fk(np.zeros((0, 4))).shape == (0, 3)


# ------------------------------------------------------------------------ IK
@pytest.mark.parametrize("name", ["human", "pr2", "meka"])
def test_ik_reachable_targets_converge(arms, name):
    arm = arms[name]
    rng = np.random.default_rng(5)
    q_true = _random_q(arm, 2000, seed=6)
    x = arm.fk(q_true)
    q0 = arm.clip(q_true + rng.uniform(-0.3, 0.3, q_true.shape))
    r = arm.ik(x, q0, tol=1e-6)
    assert isinstance(r, IKResult) and r.q.shape == (2000, arm.n_joints)
    assert np.all(r.q >= arm.lower) and np.all(r.q <= arm.upper)
    assert r.success_rate >= 0.995
    np.testing.assert_array_equal(r.converged, r.residual <= 1e-6)
    # Reported residuals are honest.
    np.testing.assert_allclose(np.linalg.norm(arm.fk(r.q) - x, axis=1), r.residual, atol=1e-12)
    # Biased toward the start: solutions stay close to the start posture.
    assert np.median(np.abs(r.q - q0)) < 0.3


def test_ik_far_targets_not_converged(arms):
    arm = arms["meka"]
    x = np.array([[10.0, 0, 0], [0, 10.0, 0], [0, 0, -10.0]])
    r = arm.ik(x, np.zeros(4))
    assert not r.converged.any()
    assert np.all(r.residual > 9.0)
    assert np.all(r.q >= arm.lower) and np.all(r.q <= arm.upper)


def test_ik_mixed_batch_and_default_start(arms):
    arm = arms["human"]
    x = np.vstack([arm.fk(arm.home + 0.1), [[5.0, 5.0, 5.0]]])
    r = arm.ik(x)  # default start: home
    np.testing.assert_array_equal(r.converged, [True, False])


def test_ik_clips_start_outside_limits(arms):
    arm = arms["pr2"]
    x = arm.fk(np.zeros(4))
    r = arm.ik(x[None], q0=np.array([0.0, 0.0, 0.0, 1.0]))  # elbow above its upper limit 0
    assert r.converged[0] and np.all(r.q <= arm.upper)


def test_ik_trajectory_circle_is_continuous(arms):
    arm = arms["meka"]
    q_c = np.array([1.2, -0.3, 0.9, 1.2])
    c = arm.fk(q_c)
    t = np.linspace(0, 2 * np.pi, 100)
    path = c + 0.05 * np.c_[np.zeros_like(t), np.cos(t), np.sin(t)] - [0, 0.05, 0]
    r = arm.ik_trajectory(path, q_c)
    assert r.converged.all()
    assert np.max(np.abs(np.diff(r.q, axis=0))) < 0.1


# ------------------------------------------------------------------ solver
def test_lm_step_push_through_equals_normal_equations():
    rng = np.random.default_rng(0)
    ja = rng.standard_normal((20, 3, 7))
    e = rng.standard_normal((20, 3))
    lam = rng.uniform(1e-6, 1e-2, 20)
    jt = np.swapaxes(ja, 1, 2)
    ref = np.linalg.solve(jt @ ja + lam[:, None, None] * np.eye(7), jt @ e[:, :, None])[..., 0]
    np.testing.assert_allclose(lm_step(ja, e, lam), ref, rtol=1e-8, atol=1e-12)
    # d >= n: the n x n form, the same formula
    jb = ja[:, :, :2]
    jbt = np.swapaxes(jb, 1, 2)
    ref2 = np.linalg.solve(jbt @ jb + lam[:, None, None] * np.eye(2), jbt @ e[:, :, None])[..., 0]
    np.testing.assert_allclose(lm_step(jb, e, lam), ref2, rtol=1e-10)


def test_solve_lm_options_and_arm_ik_agree(arms):
    arm = arms["meka"]
    rng = np.random.default_rng(1)
    q = rng.uniform(arm.lower, arm.upper, (50, arm.n_joints))
    x = arm.fk(q)
    q0 = arm.clip(q + rng.uniform(-0.3, 0.3, q.shape))
    r = solve_lm(arm._fk_jac, x, q0, arm.lower, arm.upper, arm.lm_options())
    ref = arm.ik(x, q0)
    np.testing.assert_array_equal(r.q, ref.q)
    assert r.converged.mean() > 0.95 and r.damping.shape == (50,)
    # far targets: the progress check stops them early, the default runs to the stall
    far = x * 5
    slow = solve_lm(arm._fk_jac, far, q0, arm.lower, arm.upper, LMOptions(max_iter=500))
    fast = solve_lm(
        arm._fk_jac, far, q0, arm.lower, arm.upper, LMOptions(max_iter=500, check_every=5)
    )
    assert not fast.converged.any() and fast.n_iter < slow.n_iter
    with pytest.raises(ValueError, match="check_every"):
        LMOptions(check_every=-1)


def test_warm_started_ik_many_equals_one_call_per_path(arms):
    arm = arms["meka"]
    q_c = np.array([1.2, -0.3, 0.9, 1.2])
    c = arm.fk(q_c)
    paths = []
    for n, r in ((60, 0.03), (80, 0.05), (60, 0.04)):
        t = np.linspace(0, 2 * np.pi, n)
        paths.append(c + r * np.c_[np.zeros_like(t), np.cos(t), np.sin(t)] - [0, r, 0])
    many = warm_started_ik_many(arm, paths, q_c)
    for p, (q, res, conv) in zip(paths, many, strict=True):
        one = warm_started_ik(arm, p[None], q_c)
        np.testing.assert_array_equal(q, one[0][0])
        assert conv.all() and res.max() <= 1e-6
    # the option that carries the damping from point to point solves the same paths
    q2, _, conv2, _ = warm_started_ik(arm, paths[0][None], q_c, carry_damping=True)
    assert conv2.all()
    np.testing.assert_allclose(q2[0], many[0][0], atol=1e-3)


# --------------------------------------------------------------- bad input
def test_bad_inputs_raise_value_error(arms):
    arm = arms["meka"]
    with pytest.raises(ValueError, match="q"):
        arm.fk(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        arm.fk([[np.nan, 0, 0, 0]])
    with pytest.raises(ValueError, match="q"):
        arm.jacobian([[np.inf, 0, 0, 0]])
    with pytest.raises(ValueError, match="targets"):
        arm.ik(np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ValueError, match="targets"):
        arm.ik([[np.nan, 0, 0]], np.zeros(4))
    with pytest.raises(ValueError, match="q0"):
        arm.ik(np.zeros((4, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="q0"):
        arm.ik(np.zeros((1, 3)), [[np.nan, 0, 0, 0]])
    with pytest.raises(ValueError, match="tol"):
        arm.ik(np.zeros((1, 3)), np.zeros(4), tol=-1)
    with pytest.raises(ValueError, match="path"):
        arm.ik_trajectory(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="pose"):
        arm.check_limits(np.array([[0, 0, 0, 5.0]]), "pose")
    with pytest.raises(ValueError, match="left_arm_j3"):
        arm.check_limits(np.array([0, 0, 0, 5.0]))
    np.testing.assert_array_equal(arm.check_limits(np.zeros(4)), np.zeros(4))


def test_registry_and_urdf_errors(tmp_path):
    with pytest.raises(ValueError, match="human"):
        load_arm("nao")
    with pytest.raises(FileNotFoundError):
        load_arm(tmp_path / "missing.urdf", base_link="a", tip_link="b")
    with pytest.raises(ValueError, match="base_link"):
        load_arm(tmp_path / "missing.urdf")
    with pytest.raises(ValueError, match="no_such_link") as exc:
        load_arm("pr2", tip_link="no_such_link")
    assert "l_wrist_flex_link" in str(exc.value)  # lists the available links
    with pytest.raises(ValueError, match="not below"):
        load_arm("pr2", base_link="l_elbow_flex_link", tip_link="l_shoulder_pan_link")
    with pytest.raises(ValueError, match="left_arm_j9"):
        load_arm("meka", active_joints=["left_arm_j0", "left_arm_j9"])
    with pytest.raises(ValueError, match="fixed_positions"):
        load_arm("meka", fixed_positions={"left_arm_j4": 10.0})
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j'")
    with pytest.raises(ValueError, match="parse"):
        load_arm(bad, base_link="a", tip_link="a")
    with pytest.raises(ValueError, match="parse"):
        arm_from_urdf("<robot><not closed>", "a", "b")


# --------------------------------------------------------------- properties
_meka = load_arm("meka")


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (7, 4), elements=st.floats(-1e3, 1e3, allow_nan=False)))
def test_property_clip_fk_and_link_positions(q):
    qc = _meka.clip(q)
    assert np.all(qc >= _meka.lower) and np.all(qc <= _meka.upper)
    x = _meka.fk(qc)
    assert np.all(np.isfinite(x))
    pts = _meka.link_positions(qc)
    np.testing.assert_allclose(pts[:, -1], x, atol=1e-15)
    # The tool stays within the arm's reach of the shoulder.
    reach = np.linalg.norm(x - pts[:, 0], axis=1)
    assert np.all(reach <= np.hypot(0.27857, 0.03175) + 0.00502 + 0.27747 + 0.04414 + 1e-12)


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, (5, 4), elements=st.floats(0, 1)))
def test_property_ik_recovers_fk(u):
    q = _meka.clip(_meka.lower + u * (_meka.upper - _meka.lower))
    r = _meka.ik(_meka.fk(q), q)  # starting at the answer: converged in 0 iterations
    assert r.converged.all() and r.n_iter == 0
    np.testing.assert_array_equal(r.q, q)


# ------------------------------------------------------- posture similarity
F_POST_PR2 = np.array(
    [
        [0, 1, 0, 0, 0],
        [1, 0, 0, 0, 0],
        [0, 0, 1, 0, np.pi / 2],
        [0, 0, 0, -1, 0],
        [0, 0, 0, 0, 1],
    ],
    dtype=float,
)
F_POST_MEKA = np.array(
    [
        [-1, 0, 0, 0, np.pi / 2],
        [0, -1, 0, 0, 0],
        [0, 0, 1, 0, np.pi / 2],
        [0, 0, 0, 1, 0],
        [0, 0, 0, 0, 1],
    ],
    dtype=float,
)


def _segment_directions(arm: Arm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit upper-arm (shoulder->elbow) and forearm (elbow->tool) directions.

    Shoulder = origin of the 2nd joint (where the first two axes meet for the human and
    the Meka; for the PR2 the pan and lift axes do not meet, and the lift joint, 0.1 m
    out, is the shoulder). Elbow = origin of the 4th joint.
    """
    p = arm.link_positions(q)
    up = p[:, 3] - p[:, 1]
    fo = p[:, -1] - p[:, 3]
    return (
        up / np.linalg.norm(up, axis=1, keepdims=True),
        fo / np.linalg.norm(fo, axis=1, keepdims=True),
    )


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


@pytest.mark.parametrize(
    ("robot", "f_post", "limit_deg"),
    [("pr2", F_POST_PR2, 10.0), ("meka", F_POST_MEKA, 10.0)],
)
def test_posture_mapping_gives_similar_postures(arms, robot, f_post, limit_deg):
    """Mapped postures point the arm segments the same way as the human's.

    2,000 human postures uniform within +-0.4 rad of the home posture; medians reached
    (seed 7): PR2 upper arm 0.5 deg, forearm 2.1 deg; Meka upper arm 5.6 deg (the
    0.03175 m lateral offset of the Meka elbow, atan(0.03175/0.27857) = 6.5 deg at
    most), forearm 0.0 deg. With the printed PR2 matrix (elbow +1) the forearm median
    is 136 deg (and the postures leave the PR2 limits).
    """
    human, arm = arms["human"], arms[robot]
    rng = np.random.default_rng(7)
    hq = human.check_limits(human.home + rng.uniform(-0.4, 0.4, (2000, 4)))
    rq = arm.check_limits((np.c_[hq, np.ones(len(hq))] @ f_post.T)[:, :4], "mapped")
    hu, hf = _segment_directions(human, hq)
    ru, rf = _segment_directions(arm, rq)
    assert np.median(_angle_deg(hu, ru)) < limit_deg
    assert np.median(_angle_deg(hf, rf)) < limit_deg
    assert np.percentile(_angle_deg(hf, rf), 95) < 3 * limit_deg


def test_reference_pr2_that_urdf_parser_py_rejects_gives_value_error(shared_dir):
    """urdf_parser_py rejects the flattened PR2 (a <geometry> with two children)."""
    path = shared_dir / "robots/reference/pr2/pr2.urdf"
    with pytest.raises(ValueError, match=r"could not parse URDF .*pr2\.urdf"):
        arm_from_urdf(path, "torso_lift_link", "l_wrist_flex_link")
