"""Refinement and the error estimate on pose targets (issue 27 step 2), checked with
pinocchio's FK of the shipped 7-joint human arm (human.urdf, tool point = the hand frame).

The model is :class:`pose_standin.PoseStandIn`: the analytic arm behind the interface of
the pose forward model learned from babbling (``BabbledArm(task_space=PoseSpace())``).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pose_standin import PoseStandIn, demo_path, lpa_like, path_length, pin_pose
from scipy.spatial.transform import Rotation

import lpalfd
from lpalfd.exceptions import DataError
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace import POSITION
from lpalfd.taskspace.pose import PoseSpace
from lpalfd.transfer.estimate import error_warnings, estimate_error
from lpalfd.transfer.refine import (
    _not_worse,
    continuity_repair,
    joint_jumps,
    learned_ik_baseline,
    refine_trajectory,
    refine_warnings,
)

URDF = str(Path(lpalfd.__file__).parent / "kinematics" / "models" / "human.urdf")
SPACE = PoseSpace()


@pytest.fixture(scope="module")
def pose():
    arm = load_arm(URDF, base_link="torso", tip_link="hand")
    assert arm.n_joints == 7
    home = np.array([0.3, 0.2, -0.5, 1.2, 0.0, 0.0, 0.0])
    # the human's wrist centre is the hand frame: all three wrist joints turn it in place
    q_true, target = demo_path(arm, home, n=60, wrist_turn=1.1, wrist=(1.0, 0.8, 0.3))
    assert np.all(q_true >= arm.lower) and np.all(q_true <= arm.upper)
    lo = np.maximum(arm.lower, q_true.min(0) - 0.4)
    hi = np.minimum(arm.upper, q_true.max(0) + 0.4)
    model = PoseStandIn(arm, lo, hi, n_babble=1000)
    q_lpa = lpa_like(q_true, 0.15, seed=1)
    return SimpleNamespace(arm=arm, q_true=q_true, target=target, model=model, q_lpa=q_lpa)


def _truth(pose, q):
    """Pinocchio's position (m) and orientation (rad) errors against the target."""
    p, r = pin_pose(URDF, "torso", "hand", pose.arm.joint_names, q)
    y = SPACE.from_frames(p, r)
    return SPACE.distance(y, pose.target), SPACE.angle(y, pose.target)


def test_the_demonstration_moves_and_turns(pose):
    assert path_length(pose.target[:, :3]) == pytest.approx(0.12, rel=1e-6)
    assert np.degrees(SPACE.angle(pose.target[:1], pose.target[-1:]))[0] >= 60
    m, rad = _truth(pose, pose.q_true)  # the stand-in is the URDF's kinematics
    assert m.max() < 1e-12 and rad.max() < 1e-7


def test_refined_pose_reaches_position_and_orientation(pose):
    m0, rad0 = _truth(pose, pose.q_lpa)
    assert m0.mean() > 0.02 and np.degrees(rad0.mean()) > 5
    res = refine_trajectory(pose.model, pose.q_lpa, pose.target)
    m, rad = _truth(pose, res.q)
    assert res.accepted and res.unreached.size == 0
    assert m.max() < 1e-3 and np.degrees(rad.max()) < 0.5
    assert m.mean() < 2e-4 and np.degrees(rad.mean()) < 0.1
    # the estimate tracks pinocchio before and after (the stand-in is exact: the
    # estimate is the truth with the claimed uncertainty in quadrature)
    for est, tm, tr in ((res.before, m0, rad0), (res.after, m, rad)):
        assert est.has_orientation
        np.testing.assert_allclose(est.per_sample_rad, np.hypot(tr, pose.model.unc_rad), atol=1e-6)
        np.testing.assert_allclose(est.per_sample_m, np.hypot(tm, pose.model.unc_m), atol=1e-9)
    s = res.after.summary()
    assert s["estimated_error_deg"] == pytest.approx(np.degrees(res.after.mean_rad))
    assert s["estimated_error_max_deg"] == pytest.approx(np.degrees(res.after.max_rad))
    assert "estimated_error_uncertainty_deg" in s
    assert not refine_warnings(res) and not error_warnings(res.after)
    (msg,) = [w for w in error_warnings(res.before, name="pour") if "deg" in w]
    assert "pour" in msg and "turned away" in msg and "\n" not in msg


def test_orientation_weight_trades_orientation(pose):
    loose = refine_trajectory(pose.model, pose.q_lpa, pose.target, orientation_weight=0.003)
    tight = refine_trajectory(pose.model, pose.q_lpa, pose.target, orientation_weight=1.0)
    r_loose, r_tight = _truth(pose, loose.q)[1], _truth(pose, tight.q)[1]
    assert r_tight.mean() < 0.5 * r_loose.mean()
    # the loose one leaves orientation it cannot be bothered with: reported unreached
    assert loose.unreached.size > 0 and tight.unreached.size == 0
    assert any("deg" in w for w in refine_warnings(loose))


def test_a_biased_orientation_model_is_not_caught(pose):
    # The estimate knows only the model: one that turns every orientation by 5 deg
    # while claiming 0.11 deg of uncertainty is refined onto its own (wrong) target and
    # then claims the target reached; pinocchio refutes it by the bias. (The position,
    # which the bias leaves alone, is right.)
    biased = PoseStandIn(
        pose.arm, pose.model.lower, pose.model.upper, bias_rad=np.radians(5),
        bias_axis=(1.0, 1.0, 0.0), n_babble=1000,
    )  # fmt: skip
    res = refine_trajectory(biased, pose.q_lpa, pose.target)
    m, rad = _truth(pose, res.q)
    assert np.degrees(res.after.mean_rad) < 0.2  # what the estimate claims
    assert np.degrees(rad.mean()) > 4.5  # what the robot does
    assert not [w for w in error_warnings(res.after) if "deg" in w]  # no warning either
    assert m.max() < 1e-3
    # at the true joints the estimate reports the bias as the error (the model's
    # disagreement with the target, not with the robot)
    est = estimate_error(biased, pose.q_true, pose.target)
    assert np.degrees(est.residual_rad) == pytest.approx(np.full(60, 5.0), abs=1e-6)


def test_accept_rule_weighs_the_orientation(pose):
    good = estimate_error(pose.model, pose.q_true, pose.target)
    # the same positions, every orientation 3 deg off: worse only in orientation
    turned = pose.target.copy()
    p, r = SPACE.to_frames(turned)
    tilt = np.array([[1, 0, 0], [0, np.cos(0.05), -np.sin(0.05)], [0, np.sin(0.05), np.cos(0.05)]])
    bad = estimate_error(pose.model, pose.q_true, SPACE.from_frames(p, r @ tilt))
    assert bad.mean_m == good.mean_m and bad.mean_rad > good.mean_rad
    assert _not_worse(good, bad, 0.1) and not _not_worse(bad, good, 0.1)
    assert _not_worse(bad, good, 0.0)  # weight 0: the orientation does not count


def test_learned_ik_baseline_and_continuity_repair_on_poses(pose):
    base = learned_ik_baseline(pose.model, pose.target, pose.q_true[0])
    m, rad = _truth(pose, base.q)
    assert m.max() < 1e-3 and np.degrees(rad.max()) < 0.5
    q = pose.q_true.copy()
    q[30:, 0] += 0.8  # a jump (off the target from there on)
    assert joint_jumps(q).tolist() == [29]
    fixed, n_rep, n_left = continuity_repair(pose.model, q, pose.target)
    assert n_rep == 30 and n_left == 0
    m, rad = _truth(pose, fixed)
    assert m.max() < 1e-3 and np.degrees(rad.max()) < 0.5


def test_residual_weights_make_metres_of_radians():
    rng = np.random.default_rng(0)
    r0 = Rotation.random(50, random_state=1).as_matrix()
    axis = rng.normal(size=(50, 3))
    theta = 1e-3
    d = Rotation.from_rotvec(theta * axis / np.linalg.norm(axis, axis=1, keepdims=True))
    for form in ("matrix", "quat"):
        sp = PoseSpace(form)
        a = sp.from_frames(np.zeros((50, 3)), r0)
        b = sp.from_frames(np.zeros((50, 3)), d.as_matrix() @ r0)
        cost = np.linalg.norm((a - b) * sp.residual_weights(0.3), axis=1)
        np.testing.assert_allclose(cost, 0.3 * theta, rtol=1e-3)
    np.testing.assert_array_equal(POSITION.residual_weights(0.3), np.ones(3))
    w = SPACE.residual_weights(0.3)
    assert w.shape == (12,) and np.all(w[:3] == 1)


def test_position_refinement_ignores_the_orientation_keywords(case):
    a = refine_trajectory(case.model, case.q_lpa, case.target)
    b = refine_trajectory(case.model, case.q_lpa, case.target, orientation_weight=7.0)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.after.per_sample_m, b.after.per_sample_m)
    assert a.after.per_sample_rad is None and "estimated_error_deg" not in a.after.summary()


def test_pose_warnings_and_bad_weights(pose):
    est = estimate_error(pose.model, pose.q_lpa, pose.target)
    deg = np.degrees(est.mean_rad)
    assert not [w for w in error_warnings(est, threshold_deg=deg + 0.1) if "deg" in w]
    assert [w for w in error_warnings(est, threshold_deg=deg - 0.1) if "deg" in w]
    with pytest.raises(ValueError, match="threshold_deg"):
        error_warnings(est, threshold_deg=0.0)
    with pytest.raises(DataError, match="orientation_weight"):
        refine_trajectory(pose.model, pose.q_lpa, pose.target, orientation_weight=-1.0)
    with pytest.raises(ValueError, match="12 columns"):  # a position target on a pose model
        estimate_error(pose.model, pose.q_lpa, pose.target[:, :3])
