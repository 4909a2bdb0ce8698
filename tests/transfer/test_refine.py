"""refine_trajectory and the learned-model IK peer, checked against the arm's true FK."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lpalfd.exceptions import DataError
from lpalfd.transfer.estimate import estimate_error
from lpalfd.transfer.refine import learned_ik_baseline, refine_trajectory, refine_warnings


def _true(case, q):
    return np.linalg.norm(case.arm.fk(q) - case.target, axis=1)


def test_refinement_fixes_a_missing_trajectory(case):
    before = _true(case, case.q_lpa)
    assert before.mean() > 5e-3
    res = refine_trajectory(case.model, case.q_lpa, case.target)
    after = _true(case, res.q)
    assert res.accepted and after.mean() < 2e-3 and after.mean() < 0.1 * before.mean()
    # the estimate tracks the true error, before and after
    assert abs(res.before.mean_m - before.mean()) <= max(0.3 * before.mean(), 1e-3)
    assert abs(res.after.mean_m - after.mean()) <= max(0.3 * after.mean(), 1e-3)
    assert res.unreached.size == 0
    # close to the LPA postures and smooth (the posture prior)
    assert res.posture_change_rad < 0.05
    assert np.abs(np.diff(res.q - res.q_init, axis=0)).max() < 0.01
    assert res.cost[-1] < res.cost[0]


def test_respects_ranges(case):
    lo = case.model.lower + 0.1
    hi = case.model.upper - 0.1
    res = refine_trajectory(case.model, case.q_lpa, case.target, lower=lo, upper=hi)
    assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)
    # wider than the babbling: held to the babbled ranges
    res = refine_trajectory(
        case.model, case.q_lpa + 0.5, case.target, lower=lo - 1.0, upper=hi + 1.0
    )
    assert np.all(res.q >= case.model.lower) and np.all(res.q <= case.model.upper)


def test_unreachable_target_is_reported(case):
    far = case.target.copy()
    far[100:120] += np.array([0.0, 0.0, 0.5])  # half a metre off: outside the workspace
    res = refine_trajectory(case.model, case.q_lpa, far)
    assert set(range(100, 120)) <= set(res.unreached.tolist())
    assert len(res.unreached) < 40
    (msg,) = refine_warnings(res, name="letter B")
    assert "letter B" in msg and "not reachable" in msg and "\n" not in msg
    assert not refine_warnings(refine_trajectory(case.model, case.q_lpa, case.target))


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    amp=st.floats(0.0, 0.1),
    phase=st.floats(0.0, 6.0),
    pw=st.sampled_from([0.0, 0.003, 0.03, 1.0]),
    sw=st.sampled_from([0.0, 0.1, 1.0]),
)
def test_never_worse(case, amp, phase, pw, sw):
    t = np.linspace(0.0, 1.0, 200)[:, None]
    q0 = case.q_path + amp * np.sin(2 * np.pi * t + phase + np.arange(4))
    res = refine_trajectory(case.model, q0, case.target, posture_weight=pw, smooth_weight=sw)
    assert res.after.mean_m <= res.before.mean_m + 1e-12
    assert res.after.max_m <= res.before.max_m + 1e-12
    assert np.all(res.q >= case.model.lower) and np.all(res.q <= case.model.upper)
    q0c = case.model.clip(q0)
    assert _true(case, res.q).mean() <= _true(case, q0c).mean() + 2e-4


def test_learned_ik_baseline(case):
    res = learned_ik_baseline(case.model, case.target, case.home)
    assert res.q.shape == case.q_path.shape
    assert _true(case, res.q).mean() < 1e-3
    est = estimate_error(case.model, res.q, case.target)
    assert abs(est.mean_m - _true(case, res.q).mean()) < 1e-3


def test_bad_input(case):
    with pytest.raises(DataError, match="one target point per joint sample"):
        refine_trajectory(case.model, case.q_lpa, case.target[:10])
    with pytest.raises(DataError, match="posture_weight"):
        refine_trajectory(case.model, case.q_lpa, case.target, posture_weight=-1.0)
    with pytest.raises(DataError, match="lower"):
        refine_trajectory(
            case.model, case.q_lpa, case.target, lower=case.model.upper, upper=case.model.lower
        )


# ------------------------------------------------------------ continuity (issue 23)
def _planar(q):
    """A planar two-link arm (0.5 m, 0.4 m) in the z = 0 plane: two IK branches."""
    a, b = q[:, 0], q[:, 0] + q[:, 1]
    return np.column_stack([0.5 * np.cos(a) + 0.4 * np.cos(b), 0.5 * np.sin(a) + 0.4 * np.sin(b),
                            np.zeros_like(a)])  # fmt: skip


def _planar_ik(x, elbow):
    c2 = (x[:, 0] ** 2 + x[:, 1] ** 2 - 0.25 - 0.16) / (2 * 0.5 * 0.4)
    q2 = elbow * np.arccos(np.clip(c2, -1, 1))
    q1 = np.arctan2(x[:, 1], x[:, 0]) - np.arctan2(0.4 * np.sin(q2), 0.5 + 0.4 * np.cos(q2))
    return np.column_stack([q1, q2])


@pytest.fixture(scope="module")
def planar():
    from lpalfd.kinematics.learned import learn_forward_model

    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-0.5, 2.5, 6000), rng.uniform(-2.6, 2.6, 6000)])
    model = learn_forward_model(q, _planar(q), joint_names=["a", "b"], random_state=0)
    s = np.linspace(0, 1, 120)
    target = np.column_stack([0.3 + 0.25 * s, 0.45 + 0.1 * np.sin(3 * s), np.zeros_like(s)])
    return model, target


def test_a_branch_flip_is_repaired(planar):
    from lpalfd.transfer.refine import continuity_repair, joint_jumps

    model, target = planar
    up, down = _planar_ik(target, 1.0), _planar_ik(target, -1.0)
    q = np.vstack([up[:60], down[60:]])  # the hand stays on the path, the elbow flips
    assert np.abs(_planar(q) - target).max() < 1e-9
    assert joint_jumps(q).tolist() == [59]
    fixed, n_rep, n_left = continuity_repair(model, q, target)
    assert n_left == 0 and n_rep == 60 and joint_jumps(fixed).size == 0
    np.testing.assert_array_equal(fixed[:60], q[:60])  # before the flip: untouched
    # the repaired half is the other branch, continuous with the first, on the target
    # (by the true kinematics, not the learned model)
    assert np.abs(fixed[60:] - up[60:]).max() < 0.01
    assert np.linalg.norm(_planar(fixed) - target, axis=1).max() < 1e-3


def test_a_branch_that_ends_at_a_joint_limit_is_replaced_backwards(planar):
    """The elbow-down branch reaches the elbow's limit at sample 60: no continuous
    posture follows it there, so the forward pass keeps the flip; the elbow-up branch
    after the flip reaches every sample before it, and the backward pass puts the whole
    path on it (issue 23: a serve on the Panda, joint 3 at its limit)."""
    from lpalfd.transfer.refine import continuity_repair, joint_jumps

    model, target = planar
    target = target[::-1].copy()  # the hand comes closer: the elbow bends more and more
    up, down = _planar_ik(target, 1.0), _planar_ik(target, -1.0)
    assert down[:60, 1].min() > down[60:, 1].max()
    lower = np.array([model.lower[0], 0.5 * (down[:60, 1].min() + down[60:, 1].max())])
    q = np.vstack([down[:60], up[60:]])
    assert joint_jumps(q).tolist() == [59] and np.all(q >= lower)
    fixed, n_rep, n_left = continuity_repair(model, q, target, lower=lower)
    # the 60 samples before the flip re-solved (and the forward pass's few at the limit)
    assert n_left == 0 and n_rep >= 60 and joint_jumps(fixed).size == 0
    assert np.abs(fixed - up).max() < 0.01  # the elbow-up branch throughout
    assert np.linalg.norm(_planar(fixed) - target, axis=1).max() < 1e-3
    assert np.all(fixed >= lower - 1e-12)


def test_a_jump_of_the_target_itself_is_kept_and_counted(planar):
    from lpalfd.transfer.refine import continuity_repair

    model, target = planar
    jumped = target.copy()
    jumped[60:, 1] -= 0.15  # a tracking glitch: the hand teleports 15 cm and stays there
    q = _planar_ik(jumped, 1.0)
    fixed, n_rep, n_left = continuity_repair(model, q, jumped)
    # no continuous posture follows a teleport: the trajectory is kept and the jump counted
    assert n_left == 1 and n_rep == 0
    np.testing.assert_array_equal(fixed, q)


@settings(max_examples=30, deadline=None)
@given(
    freq=st.floats(0.2, 3.0),
    rate=st.sampled_from([10.0, 30.0, 120.0]),
    amp=st.floats(0.05, 2.0),
)
def test_smooth_motion_has_no_jumps(freq, rate, amp):
    from lpalfd.transfer.refine import joint_jumps

    t = np.arange(0, 4, 1 / rate)
    q = amp * np.column_stack([np.sin(2 * np.pi * freq * t), np.cos(2 * np.pi * freq * t)])
    assert joint_jumps(q).size == 0


def test_unreached_samples_are_started_again_where_the_babbling_reaches_them(planar):
    """The refinement from the elbow-down branch stops at the elbow's limit, where the
    path goes on only elbow-up; reseed_unreached solves those samples from babbled
    postures that reach them (issue 23: a serve on a 4-joint xArm7, 32 % of its samples
    left centimetres off), and the continuity repair then joins the branches."""
    from lpalfd.transfer.refine import continuity_repair, joint_jumps, reseed_unreached

    model, target = planar
    target = target[::-1].copy()
    up, down = _planar_ik(target, 1.0), _planar_ik(target, -1.0)
    lower = np.array([model.lower[0], 0.5 * (down[:60, 1].min() + down[60:, 1].max())])
    res = refine_trajectory(model, down, target, lower=lower)
    assert res.unreached.size > 20  # held at the limit on the wrong branch
    again = reseed_unreached(model, res, target, lower=lower)
    assert again.unreached.size < 0.2 * res.unreached.size
    assert again.before is res.before and again.q_init is res.q_init
    # by the true kinematics: the reseeded samples reach their targets
    true = np.linalg.norm(_planar(again.q) - target, axis=1)
    assert true[res.unreached].mean() < 2e-3 and true.mean() < 1e-3
    assert np.all(again.q >= lower - 1e-12)
    # the branches are joined afterwards, on the target
    fixed, _, n_left = continuity_repair(model, again.q, target, lower=lower)
    assert n_left == 0 and joint_jumps(fixed).size == 0
    assert np.linalg.norm(_planar(fixed) - target, axis=1).max() < 2e-3
    # nothing to do: the result comes back as it was
    ok = refine_trajectory(model, up, target, lower=lower)
    assert ok.unreached.size == 0 and reseed_unreached(model, ok, target, lower=lower) is ok
