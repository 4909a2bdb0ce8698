"""Robot joints the posture mapping holds (no teacher joint): every joint of a 7-joint arm
babbled, the 4-joint human arm teaching (bench_real_clips --joints all)."""

from __future__ import annotations

import numpy as np

from lpalfd.correspondence.posture import PostureMapping
from lpalfd.kinematics.solver import LMOptions, solve_lm
from lpalfd.transfer.chain import hold_unmapped
from lpalfd.transfer.planning import HELD_WEIGHT, _held_at_seed

# a 6-joint robot from the 4-joint human: joints 4 and 5 have no human counterpart
SIX = PostureMapping.from_permutation(
    [1, 0, 2, 3, -1, -1], [1.0, 1.0, 1.0, -1.0, 0.0, 0.0], [0.0, 0.8, 0.0, 0.0, 0.3, -0.2],
    n_source=4,
)  # fmt: skip
FOUR = PostureMapping.from_permutation([1, 0, 2, 3], [1.0, 1.0, 1.0, -1.0], [0.0, 0.8, 0.0, 0.0])


def test_held_are_the_rows_no_teacher_joint_moves():
    assert SIX.held.tolist() == [False, False, False, False, True, True]
    assert not FOUR.held.any()


def test_hold_unmapped_sets_the_held_joints_to_f_post_and_keeps_the_others():
    rng = np.random.default_rng(0)
    q_h = rng.uniform(-1, 1, (50, 4))
    q_r = rng.uniform(-3, 3, (50, 6))  # the LPA's output: noise in the held joints
    out = hold_unmapped(q_r, q_h, SIX, lower=np.full(6, -1.0), upper=np.r_[np.ones(5), -0.5])
    np.testing.assert_array_equal(out[:, :4], q_r[:, :4])
    np.testing.assert_array_equal(out[:, 4], 0.3)
    np.testing.assert_array_equal(out[:, 5], -0.5)  # f_post's -0.2, clipped to the limit
    assert np.abs(q_r[:, 4:] - out[:, 4:]).max() > 1.0  # the input is not modified
    # no held joint (every 4-joint arm): the same array, bit for bit
    q4 = rng.uniform(-1, 1, (50, 4))
    assert hold_unmapped(q4, q_h, FOUR) is q4


def _planar(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A planar 3-link arm (links 0.4, 0.3, 0.2 m): 3 joints for a 2-D point."""
    lengths = np.array([0.4, 0.3, 0.2])
    a = np.cumsum(q, axis=1)
    x = np.stack([(lengths * np.cos(a)).sum(1), (lengths * np.sin(a)).sum(1)], axis=1)
    jac = np.zeros((q.shape[0], 2, 3))
    for j in range(3):
        jac[:, 0, j] = -(lengths[j:] * np.sin(a[:, j:])).sum(1)
        jac[:, 1, j] = (lengths[j:] * np.cos(a[:, j:])).sum(1)
    return x, jac


def test_the_plans_ik_keeps_a_held_joint_at_its_seed_and_still_reaches():
    rng = np.random.default_rng(1)
    seeds = rng.uniform(-0.5, 0.5, (40, 3)) + np.array([0.3, 0.6, 0.4])
    # targets that need the first two joints to move ~0.4 rad
    targets = _planar(seeds + rng.uniform(-0.4, 0.4, (40, 3)))[0]
    lo, hi = np.full(3, -np.pi), np.full(3, np.pi)
    opt = LMOptions(tol=1e-3, max_iter=30, damping=1e-3, max_step=0.1)
    free = solve_lm(_planar, targets, seeds, lo, hi, opt).q
    held = np.array([False, False, True])
    fk_aug, t_aug = _held_at_seed(_planar, targets, seeds, held, HELD_WEIGHT)
    kept = solve_lm(fk_aug, t_aug, seeds, lo, hi, opt).q
    moved_free = np.abs(free[:, 2] - seeds[:, 2]).mean()
    moved_kept = np.abs(kept[:, 2] - seeds[:, 2]).mean()
    assert moved_kept < 0.5 * moved_free
    miss = np.linalg.norm(_planar(kept)[0] - targets, axis=1)
    assert np.median(miss) < 5e-3  # the other joints still reach (a weight of 1 cm/rad)
