"""BabbledArm: an arm model learned from babbling alone, checked against the true Meka.

Measured here (5,000 samples, +-0.6 rad around the Meka home, seed 0; 2,000 held-out
postures uniform in the babbled box): fk error median 0.15 mm, 95th percentile 0.5 mm,
max 1.6 mm (degree 2, k = 60); the local linear fit (degree 1, k = 20): median 2.6 mm,
max 11 mm. Jacobian relative error (Frobenius) median about 1 %.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lpalfd.correspondence.babbling import babble, babble_box
from lpalfd.correspondence.generate import generate_correspondences
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.workspace import WorkspaceAlignment
from lpalfd.kinematics.arm import IKResult
from lpalfd.kinematics.learned import BabbledArm
from lpalfd.kinematics.registry import load_arm

HUMAN_HOME = [0.3, 0.2, -0.5, 1.2]


@pytest.fixture(scope="module")
def meka():
    return load_arm("meka")


@pytest.fixture(scope="module")
def setup(meka):
    home = PostureMapping.for_robot("meka").forward(HUMAN_HOME)[0]
    q, x = babble(meka, home, 5000, spread=0.6, random_state=0)
    lo, hi = babble_box(meka, home, 0.6)
    arm = BabbledArm(q, x, joint_names=meka.joint_names, name="meka-babbled")
    return SimpleNamespace(arm=arm, q=q, x=x, lo=lo, hi=hi, home=home)


def _held_out(lo, hi, n, seed, margin=0.0):
    rng = np.random.default_rng(seed)
    return lo + (hi - lo) * (margin + (1 - 2 * margin) * rng.random((n, lo.size)))


def test_attributes(setup, meka):
    arm = setup.arm
    q = setup.q
    assert arm.joint_names == meka.joint_names and arm.n_joints == 4
    np.testing.assert_allclose(arm.lower, q.min(0))
    np.testing.assert_allclose(arm.upper, q.max(0))
    np.testing.assert_allclose(arm.home, np.median(q, axis=0))
    assert arm.k == 60 and arm.degree == 2
    assert arm.fk(q[0]).shape == (3,) and arm.fk(q[:7]).shape == (7, 3)
    assert arm.jacobian(q[:7]).shape == (7, 3, 4) and arm.jacobian(q[0]).shape == (3, 4)
    assert arm.link_positions(q[:7]).shape == (7, 1, 3)
    np.testing.assert_allclose(arm.link_positions(q[:7])[:, 0], arm.fk(q[:7]))
    assert np.all(arm.clip(q[:5] + 5.0) == arm.upper)
    with pytest.raises(ValueError, match="outside the babbled range"):
        arm.check_limits(arm.upper + 0.1)
    assert "BabbledArm" in repr(arm)


def test_fk_matches_true_fk(setup, meka):
    arm = setup.arm
    lo = setup.lo
    hi = setup.hi
    qt = _held_out(lo, hi, 2000, 1)
    err = np.linalg.norm(arm.fk(qt) - meka.fk(qt), axis=1)
    med, p95, mx = np.median(err), np.percentile(err, 95), err.max()
    print(
        f"BabbledArm fk error: median {med * 1e3:.2f} mm, p95 {p95 * 1e3:.2f}, max {mx * 1e3:.2f}"
    )
    assert med < 0.5e-3 and p95 < 1.5e-3 and mx < 5e-3


def test_local_linear_is_a_few_mm(setup, meka):
    q, x, lo, hi = setup.q, setup.x, setup.lo, setup.hi
    arm = BabbledArm(q, x, degree=1)
    assert arm.k == 20
    qt = _held_out(lo, hi, 1000, 2)
    err = np.linalg.norm(arm.fk(qt) - meka.fk(qt), axis=1)
    print(f"degree 1: median {np.median(err) * 1e3:.2f} mm, max {err.max() * 1e3:.2f}")
    assert np.median(err) < 5e-3 and err.max() < 2e-2


def test_jacobian_matches_roughly(setup, meka):
    arm = setup.arm
    lo = setup.lo
    hi = setup.hi
    qt = _held_out(lo, hi, 500, 3, margin=0.1)
    jt = meka.jacobian(qt)
    rel = np.linalg.norm(arm.jacobian(qt) - jt, axis=(1, 2)) / np.linalg.norm(jt, axis=(1, 2))
    print(f"jacobian relative error: median {np.median(rel):.3f}, max {rel.max():.3f}")
    assert np.median(rel) < 0.05 and np.percentile(rel, 95) < 0.1


def test_ik_reaches_held_out_targets(setup, meka):
    arm = setup.arm
    lo = setup.lo
    hi = setup.hi
    rng = np.random.default_rng(4)
    qg = _held_out(lo, hi, 300, 5, margin=0.1)
    targets = meka.fk(qg)
    q0 = np.clip(qg + rng.normal(scale=0.2, size=qg.shape), lo, hi)
    res = arm.ik(targets, q0, tol=2e-4)
    assert isinstance(res, IKResult)
    assert res.success_rate > 0.97
    assert np.all(res.residual[res.converged] <= 2e-4)
    assert np.all((res.q >= arm.lower) & (res.q <= arm.upper))
    # the learned model's solutions reach the targets on the real arm to about a mm
    true_err = np.linalg.norm(meka.fk(res.q[res.converged]) - targets[res.converged], axis=1)
    print(
        f"ik: true-arm error median {np.median(true_err) * 1e3:.2f} mm, max {true_err.max() * 1e3:.2f}"
    )
    assert np.median(true_err) < 1e-3 and true_err.max() < 5e-3


def test_tol_floor_and_unreachable(setup, meka):
    arm = setup.arm
    home = setup.home
    target = meka.fk(home)
    res = arm.ik(target, home + 0.1, tol=1e-9)  # analytic-arm tolerances are raised
    assert res.converged[0] and res.residual[0] <= arm.min_tol
    assert arm.effective_tol(1e-5) == arm.min_tol and arm.effective_tol(1e-3) == 1e-3
    far = arm.ik(target + np.array([2.0, 0.0, 0.0]), home, tol=1e-4)
    assert not far.converged[0] and far.residual[0] > 1.0


def test_ik_trajectory(setup, meka):
    arm = setup.arm
    home = setup.home
    hand = meka.fk(home)
    s = np.linspace(0, 1, 40)
    path = hand + 0.05 * np.column_stack([np.zeros_like(s), np.sin(2 * np.pi * s), s - 0.5])
    res = arm.ik_trajectory(path, home, tol=2e-4)
    assert res.q.shape == (40, 4) and res.converged.all()
    assert np.max(np.abs(np.diff(res.q, axis=0))) < 0.2  # continuous
    assert np.linalg.norm(meka.fk(res.q) - path, axis=1).max() < 3e-3
    with pytest.raises(ValueError, match="unknown keyword"):
        arm.ik_trajectory(path, home, foo=1)


def test_usable_as_teacher(setup, meka):
    """WorkspaceAlignment and generate_correspondences with their default tolerances."""
    arm = setup.arm
    home = setup.home
    mapping = PostureMapping.identity(4)
    rq, rx = babble(meka, home, 400, spread=0.4, random_state=7)
    al = WorkspaceAlignment(arm, mapping).fit(rq, rx, rx[:50])
    corr = generate_correspondences(arm, rq, rx, mapping, al)  # tol=1e-5 by default
    assert corr.n_samples > 0.9 * 400
    assert corr.summary()["max_ik_residual_kept_m"] <= arm.min_tol


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"q": np.full((300, 4), np.nan)}, "NaN"),
        ({"x": np.zeros((300, 2))}, "3 columns"),
        ({"q": np.zeros(300)}, "2-D"),
        ({"x": np.zeros((299, 3))}, "rows"),
        ({"q": "abc"}, "numeric"),
        ({"n": 50}, "too few babbling samples"),
        ({"k": 3}, "k must be an integer"),
        ({"k": 2.5}, "k must be an integer"),
        ({"degree": 3}, "degree"),
        ({"kernel": "box"}, "kernel"),
        ({"joint_names": ["a", "b"]}, "joint_names"),
        ({"joint_names": "abcd"}, "not a string"),
        ({"home": [9.0, 0, 0, 0]}, "outside the babbled range"),
        ({"const": True}, "does not move"),
    ],
)
def test_bad_input(meka, kwargs, message):
    rng = np.random.default_rng(0)
    n = kwargs.pop("n", 300)
    q = rng.uniform(-0.5, 0.5, (n, 4))
    if kwargs.pop("const", False):
        q[:, 2] = 0.1
    x = meka.fk(q)
    args = {"q": q, "x": x} | kwargs
    with pytest.raises(ValueError, match=message):
        BabbledArm(args.pop("q"), args.pop("x"), **args)


def test_bad_queries(setup):
    arm = setup.arm
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        arm.fk(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="NaN"):
        arm.fk([np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="q0 must have shape"):
        arm.ik(np.zeros((2, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="targets"):
        arm.ik(np.zeros((2, 2)))


# ------------------------------------------------- one learned forward model (issue 10)
def test_is_a_kinematic_model(setup):
    from lpalfd.kinematics.base import KinematicModel
    from lpalfd.kinematics.learned import LearnedArm

    assert isinstance(setup.arm, KinematicModel)
    assert LearnedArm is BabbledArm


def test_predict_matches_fk_and_uncertainty_tracks_error(setup, meka):
    q = _held_out(setup.lo, setup.hi, 500, seed=3)
    x, jac, unc = setup.arm.predict(q)
    np.testing.assert_allclose(x, setup.arm.fk(q))
    np.testing.assert_allclose(jac, setup.arm.jacobian(q))
    np.testing.assert_allclose(unc, setup.arm.fk_uncertainty(q))
    err = np.linalg.norm(x - meka.fk(q), axis=1)
    # the model's own error estimate is of the size of its true error (conservative)
    assert 0.8 * err.mean() < unc.mean() < 3.0 * err.mean()
    # and grows with measurement noise
    noisy = BabbledArm(setup.q, setup.x + np.random.default_rng(0).normal(0, 2e-3, setup.x.shape))
    assert noisy.fk_uncertainty(q).mean() > 5 * unc.mean()


def test_distance_to_babbling_flags_outside(setup):
    arm = setup.arm
    inside = _held_out(setup.lo, setup.hi, 200, seed=4)
    assert arm.spacing > 0
    assert np.max(arm.distance_to_babbling(inside)) < 3.0
    outside = setup.hi + 0.3
    assert arm.distance_to_babbling(outside) > 3.0


def test_learn_forward_model_picks_degree(setup, meka):
    from lpalfd.kinematics.learned import learn_forward_model

    full = learn_forward_model(setup.q, setup.x)
    assert full.degree == 2 and full.k == 60
    small = learn_forward_model(setup.q[:80], setup.x[:80])
    assert small.degree == 1
    q = _held_out(setup.lo, setup.hi, 50, seed=5)
    assert np.linalg.norm(small.fk(q) - meka.fk(q), axis=1).mean() < 0.05
    with pytest.raises(ValueError, match="too few babbling samples"):
        learn_forward_model(setup.q[:30], setup.x[:30])


def test_trig_basis_is_exact_on_a_revolute_chain(setup, meka):
    from lpalfd.kinematics.learned import learn_forward_model

    # 1,000 samples: the local fits alone miss by about 0.6 mm; the revolute-chain basis
    # spans the FK of a serial revolute arm exactly
    q, x = setup.q[:1000], setup.x[:1000]
    model = learn_forward_model(q, x)
    assert model.basis == "trig" and not model.local
    qt = _held_out(setup.lo, setup.hi, 200, seed=7)
    assert np.linalg.norm(model.fk(qt) - meka.fk(qt), axis=1).max() < 1e-6
    assert np.abs(model.jacobian(qt) - meka.jacobian(qt)).max() < 1e-5
    assert np.all(model.fk_uncertainty(qt) < 1e-6)
    # the saved parameters rebuild the same model (TransferModel.forward_model does)
    again = BabbledArm(q, x, **model.params())
    np.testing.assert_allclose(again.fk(qt), model.fk(qt), atol=1e-12)
    # the local fits carry what the basis cannot (a position quadratic in one angle)
    bent = x + 0.01 * np.column_stack([q[:, 0] ** 2, np.zeros((1000, 2))])
    local = learn_forward_model(q, bent, basis="none")
    auto = learn_forward_model(q, bent)
    want = meka.fk(qt) + 0.01 * np.column_stack([qt[:, 0] ** 2, np.zeros((200, 2))])
    e_auto = np.linalg.norm(auto.fk(qt) - want, axis=1).mean()
    assert e_auto <= 1.05 * np.linalg.norm(local.fk(qt) - want, axis=1).mean()


def test_trig_basis_averages_noise(setup, meka):
    from lpalfd.kinematics.learned import learn_forward_model

    noisy = setup.x + np.random.default_rng(3).normal(0.0, 0.002, setup.x.shape)
    model = learn_forward_model(setup.q, noisy)
    plain = learn_forward_model(setup.q, noisy, basis="none")
    qt = _held_out(setup.lo, setup.hi, 200, seed=8)
    err = np.linalg.norm(model.fk(qt) - meka.fk(qt), axis=1)
    assert model.basis == "trig"
    assert err.mean() < 0.5e-3 < np.linalg.norm(plain.fk(qt) - meka.fk(qt), axis=1).mean()
    # its own uncertainty tracks the error (standard error of the global fit)
    unc = model.fk_uncertainty(qt).mean()
    assert 0.5 * err.mean() < unc < 2.0 * err.mean()


def test_trig_basis_bad_input(setup):
    with pytest.raises(ValueError, match="basis must be"):
        BabbledArm(setup.q, setup.x, basis="poly")
    with pytest.raises(ValueError, match="local=False needs"):
        BabbledArm(setup.q, setup.x, local=False)
    with pytest.raises(ValueError, match="basis 'trig' needs"):
        BabbledArm(setup.q[:150], setup.x[:150], basis="trig")


def test_reachable_agrees_with_the_true_arm(setup, meka):
    """Positions of held-out babbling-box postures are reachable; points pushed 5 cm
    beyond the babbled cloud (away from its centre) are not."""
    model = setup.arm
    q_in = _held_out(setup.lo, setup.hi, 200, seed=5, margin=0.05)
    x_in = meka.fk(q_in)
    assert model.reachable(x_in).mean() >= 0.97
    centre = model.x_.mean(axis=0)
    far_dir = (x_in - centre) / np.linalg.norm(x_in - centre, axis=1, keepdims=True)
    x_far = model.x_[np.argmax(model.x_ @ far_dir.T, axis=0)] + 0.05 * far_dir
    assert not model.reachable(x_far).any()
