"""BabbledArm.fk_without: the held-out check's forward model, without a refit's cost."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.correspondence.pose import pose_teacher
from lpalfd.exceptions import LpalfdError
from lpalfd.kinematics.learned import BabbledArm
from lpalfd.kinematics.registry import load_arm


def _babble(n_joints: int, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    arm = load_arm("human")
    if n_joints == 7:
        arm = pose_teacher(arm)
    rng = np.random.default_rng(seed)
    q = arm.home + rng.uniform(-0.8, 0.8, (n, arm.n_joints))
    return q, arm.fk(q)


def test_seven_joint_ridge_model_without_rows_is_the_refit_without_them() -> None:
    q, x = _babble(7, 4800)
    full = BabbledArm(q, x, basis="trig", local=False, trig_ridge=[1e-10])
    drop = np.zeros(q.shape[0], bool)
    drop[np.random.default_rng(1).choice(q.shape[0], 400, replace=False)] = True
    fast = full.fk_without(drop)
    refit = BabbledArm(q[~drop], x[~drop], **full.params())
    # the same fit up to rounding (the normal matrix downdated, a Cholesky solve), and
    # it never saw the dropped rows: its error there is the refit's, not ~0 by recall
    assert np.abs(fast.fk(q[drop]) - refit.fk(q[drop])).max() < 1e-9
    assert fast.q_.shape[0] == q.shape[0] - 400
    with pytest.raises(LpalfdError, match="FK only"):
        fast.predict(q[:2])


def test_other_models_without_rows_are_refitted_bit_for_bit() -> None:
    q, x = _babble(4, 1500)
    full = BabbledArm(q, x, basis="trig")
    drop = np.zeros(q.shape[0], bool)
    drop[::7] = True
    fast = full.fk_without(drop)
    refit = BabbledArm(q[~drop], x[~drop], **full.params())
    assert np.array_equal(fast.fk(q[drop]), refit.fk(q[drop]))
    with pytest.raises(LpalfdError, match="booleans"):
        full.fk_without(drop[:-1])
