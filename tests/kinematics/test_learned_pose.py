"""The forward model learned from pose babbling (issue 27, step 2), against pinocchio.

The shipped Meka arm (src/lpalfd/kinematics/models/meka_left_arm.urdf, its 4 shoulder and
elbow joints; the wrist held at 0 as :func:`load_arm` does) babbled +-0.6 rad around the
middle of its limits; its tool frames as ``pose-matrix`` samples. pinocchio, on the same
URDF, is the oracle of the frames and of their Jacobians.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lpalfd.exceptions import ConfigError, LpalfdError
from lpalfd.kinematics import learned
from lpalfd.kinematics.learned import BabbledArm, learn_forward_model
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace import POSITION
from lpalfd.taskspace.registry import task_space
from lpalfd.taskspace.rotations import angle_between, to_features

pin = pytest.importorskip("pinocchio")

URDF = Path(learned.__file__).parent / "models" / "meka_left_arm.urdf"
SPACE = task_space("pose-matrix")


@pytest.fixture(scope="module")
def meka():
    return load_arm("meka")


@pytest.fixture(scope="module")
def oracle(meka):
    """``frames(q) -> (p, R, J_position, J_rotation_features)`` by pinocchio, in the
    arm's base frame."""
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    fid, bid = model.getFrameId(meka.tip_link), model.getFrameId(meka.base_link)
    idx = [model.joints[model.getJointId(j)].idx_q for j in meka.joint_names]
    vidx = [model.joints[model.getJointId(j)].idx_v for j in meka.joint_names]

    def frames(q_rows: np.ndarray):
        m = len(q_rows)
        p, r = np.empty((m, 3)), np.empty((m, 3, 3))
        jp, jr = np.empty((m, 3, meka.n_joints)), np.empty((m, 9, meka.n_joints))
        q = pin.neutral(model)
        for k, row in enumerate(q_rows):  # the oracle is per configuration by design
            q[idx] = row
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            base = data.oMf[bid]
            rel = base.inverse() * data.oMf[fid]
            p[k], r[k] = rel.translation, rel.rotation
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, vidx]
            lin, ang = base.rotation.T @ jac[:3], base.rotation.T @ jac[3:]
            jp[k] = lin
            for j in range(meka.n_joints):  # dR/dq_j = [w_j]x R
                w = ang[:, j]
                skew = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
                jr[k, :, j] = to_features(skew @ r[k], "matrix")[0]
        return p, r, jp, jr

    return frames


def _babble(meka, n: int, seed: int) -> np.ndarray:
    home = 0.5 * (meka.lower + meka.upper)
    lo, hi = np.maximum(meka.lower, home - 0.6), np.minimum(meka.upper, home + 0.6)
    return np.random.default_rng(seed).uniform(lo, hi, (n, meka.n_joints))


def _noisy(x: np.ndarray, mm: float, deg: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p, r = SPACE.to_frames(x)
    turn = Rotation.from_rotvec(rng.normal(0.0, np.radians(deg), (len(p), 3))).as_matrix()
    return SPACE.from_frames(p + rng.normal(0.0, mm * 1e-3, p.shape), r @ turn)


@pytest.fixture(scope="module")
def babbling(meka):
    q = _babble(meka, 2000, seed=0)
    return q, SPACE.from_frames(*meka.fk_pose(q))


def test_pose_model_matches_pinocchio(meka, oracle, babbling):
    q, x = babbling
    qt = _babble(meka, 100, seed=1)
    p_ref, r_ref, jp_ref, jr_ref = oracle(qt)
    # the babbling's own frames are pinocchio's (the samples are what they claim)
    p_arm, r_arm = meka.fk_pose(qt)
    assert np.abs(p_arm - p_ref).max() < 1e-9 and np.abs(r_arm - r_ref).max() < 1e-9
    model = learn_forward_model(q, x, task_space="pose-matrix")
    assert model.task_space == SPACE and model.basis == "trig"
    xt, jac = model.fk(qt), model.jacobian(qt)
    assert xt.shape == (100, 12) and jac.shape == (100, 12, 4)
    pos, rot = SPACE.to_frames(xt)
    assert np.linalg.norm(pos - p_ref, axis=1).max() < 1e-6
    assert angle_between(rot, r_ref).max() < 1e-6
    assert np.abs(jac[:, :3] - jp_ref).max() < 1e-5
    assert np.abs(jac[:, 3:] - jr_ref).max() < 1e-5
    # the local fits alone (pure interpolation): an approximation, but a close one
    local = BabbledArm(q, x, task_space=SPACE)
    pos, rot = SPACE.to_frames(local.fk(qt))
    assert np.linalg.norm(pos - p_ref, axis=1).mean() < 2e-3
    assert np.degrees(angle_between(rot, r_ref)).mean() < 0.5
    assert local.link_positions(qt).shape == (100, 1, 3)


@pytest.mark.parametrize("kw", [{}, {"basis": "trig", "local": False}])
def test_predict_pose_uncertainty_tracks_the_true_error(meka, babbling, kw):
    """On noisy babbling (1 mm / 0.5 deg per axis) the model's own estimates are within a
    factor 2 of the true held-out errors: they are estimates, not the truth."""
    q, x = babbling
    noisy = _noisy(x, 1.0, 0.5, seed=2)
    model = BabbledArm(q, noisy, task_space=SPACE, k=120, **kw)
    qt = _babble(meka, 400, seed=3)
    p_true, r_true = meka.fk_pose(qt)
    xp, jac, unc_m, unc_rad = model.predict_pose(qt)
    pos, rot = SPACE.to_frames(xp)
    err_m = np.linalg.norm(pos - p_true, axis=1).mean()
    err_rad = angle_between(rot, r_true).mean()
    assert 0.5 < unc_m.mean() / err_m < 2.0
    assert 0.5 < unc_rad.mean() / err_rad < 2.0
    # predict: the same samples, Jacobians and position uncertainty
    x2, jac2, unc2 = model.predict(qt)
    np.testing.assert_array_equal(x2, xp)
    np.testing.assert_array_equal(jac2, jac)
    np.testing.assert_array_equal(unc2, unc_m)
    np.testing.assert_allclose(model.fk(qt), xp, atol=1e-12)


def test_orientation_residual_angle_is_the_projected_rotation(meka, babbling):
    """The closed form of the orientation part of a residual (``_loo_norm``, matrix
    features) against the exact angle between a sample's rotation and the projection
    of its features plus the residual."""
    q, x = babbling
    model = BabbledArm(q, x, task_space=SPACE)
    rng = np.random.default_rng(4)
    idx = rng.integers(0, q.shape[0], (5, 40))
    r = rng.normal(0.0, 1e-4, (5, 40, 12))
    fast = model._loo_norm(idx, r)
    moved = SPACE.to_frames(x[idx.ravel()] + r.reshape(-1, 12))[1]
    exact = angle_between(model._rot[idx.ravel()], moved).reshape(5, 40)
    np.testing.assert_allclose(fast[..., 1], exact, rtol=1e-3)
    np.testing.assert_allclose(fast[..., 0], np.linalg.norm(r[..., :3], axis=2))


def test_params_round_trip(meka, babbling):
    q, x = babbling
    noisy = _noisy(x, 1.0, 0.5, seed=5)
    model = learn_forward_model(q, noisy, task_space=SPACE, trig_ridge="gcv")
    params = json.loads(json.dumps(model.params()))  # as a saved model holds them
    assert params["task_space"] == "pose-matrix" and len(params["trig_ridge"]) == 2
    again = BabbledArm(q, noisy, **params)  # what TransferModel.forward_model does
    assert again.task_space == SPACE
    qt = _babble(meka, 50, seed=6)
    np.testing.assert_array_equal(again.fk(qt), model.fk(qt))
    np.testing.assert_array_equal(again.predict_pose(qt)[3], model.predict_pose(qt)[3])
    # a position model's parameters name no task space (saved models stay as they were)
    plain = BabbledArm(q, x[:, :3])
    assert "task_space" not in plain.params() and plain.task_space is POSITION


def test_blocked_normal_equations_equal_the_whole_design(meka, babbling, monkeypatch):
    q, x = babbling
    whole = BabbledArm(q, x, task_space=SPACE, basis="trig", local=False)
    monkeypatch.setattr(learned, "_DESIGN_BYTES", 2**16)
    monkeypatch.setattr(learned, "_DESIGN_BLOCK", 2**14)
    blocked = BabbledArm(q, x, task_space=SPACE, basis="trig", local=False)
    qt = _babble(meka, 300, seed=7)
    a, b = whole.predict_pose(qt), blocked.predict_pose(qt)
    for u, v in zip(a, b, strict=True):
        np.testing.assert_allclose(u, v, rtol=1e-6, atol=1e-10)


def test_bad_input(babbling):
    q, x = babbling
    with pytest.raises(LpalfdError, match=r"12 columns \(a pose-matrix sample: x, y, z, r11"):
        BabbledArm(q, x[:, :3], task_space="pose-matrix")
    with pytest.raises(LpalfdError, match=r"3 columns \(a position sample: x, y, z\), got 12"):
        BabbledArm(q, x)
    with pytest.raises(LpalfdError, match="pose-matrix sample"):
        learn_forward_model(q, x[:, :9], task_space="pose-matrix")
    with pytest.raises(ConfigError, match="unknown task space 'pose-euler'"):
        BabbledArm(q, x, task_space="pose-euler")
    with pytest.raises(LpalfdError, match="predict_pose needs a pose model"):
        BabbledArm(q, x[:, :3]).predict_pose(q[:2])
    with pytest.raises(LpalfdError, match="trig_ridge needs basis='trig'"):
        BabbledArm(q, x, task_space=SPACE, trig_ridge="gcv")
    with pytest.raises(LpalfdError, match="trig_ridge must be"):
        BabbledArm(q, x, task_space=SPACE, basis="trig", trig_ridge=[1e-3, 1e-3, 1e-3])
    with pytest.raises(LpalfdError, match="error_floor_rad"):
        BabbledArm(q, x, task_space=SPACE, error_floor_rad=-1.0)
