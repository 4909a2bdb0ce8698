"""estimate_error: where the robot will be, from its babbling only, checked against its FK."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.exceptions import DataError
from lpalfd.transfer.estimate import (
    direction_angles,
    error_warnings,
    estimate_error,
    posture_distance,
)


def test_estimate_tracks_true_error(case):
    est = estimate_error(case.model, case.q_lpa, case.target)
    true = np.linalg.norm(case.arm.fk(case.q_lpa) - case.target, axis=1)
    assert true.mean() > 5e-3
    assert abs(est.mean_m - true.mean()) <= max(0.3 * true.mean(), 1e-3)
    assert abs(est.max_m - true.max()) <= max(0.3 * true.max(), 1e-3)
    assert est.reliable and est.n_clipped == 0 and est.outside.size == 0
    assert 0 < est.uncertainty_m < 2e-3
    # at the true joints the estimate is small, within its own uncertainty (or below a
    # micrometre: the revolute-chain basis makes the model exact to numerical precision)
    exact = estimate_error(case.model, case.q_path, case.target)
    assert exact.mean_m < 3 * exact.uncertainty_m + 1e-6
    assert not error_warnings(est, threshold_m=0.02)
    (msg,) = error_warnings(est, name="letter A", threshold_m=0.005)
    assert "letter A" in msg and "mm" in msg and "\n" not in msg


def test_estimate_can_disagree_with_a_different_robot(case):
    # the babbling is the only truth the estimate knows: a robot that differs from its
    # babbling (a changed link) is not what the estimate predicts
    other = case.arm.fk(case.q_lpa) + np.array([0.01, 0.0, 0.0])
    est = estimate_error(case.model, case.q_lpa, case.target)
    true_other = np.linalg.norm(other - case.target, axis=1).mean()
    assert abs(est.mean_m - true_other) > 1e-3


def test_estimate_flags_path_outside_babbled_region(case):
    q_out = case.q_lpa.copy()
    q_out[150:] += np.array([0.0, 0.0, 0.0, 0.5])  # leaves the babbled box
    est = estimate_error(case.model, q_out, case.target)
    assert not est.reliable
    assert est.n_clipped > 0 and set(range(150, 200)) & set(est.outside.tolist())
    assert set(est.outside.tolist()) <= set(range(150, 200))
    assert 0 < est.fraction_outside <= 0.25
    msgs = error_warnings(est)
    assert any("clipped" in m for m in msgs) and any("unreliable" in m for m in msgs)
    summary = est.summary()
    assert summary["estimate_reliable"] is False and summary["n_clipped"] == est.n_clipped


def test_bad_input(case):
    with pytest.raises(DataError, match="one target point per joint sample"):
        estimate_error(case.model, case.q_lpa, case.target[:-1])
    with pytest.raises(ValueError, match="q"):
        estimate_error(case.model, case.q_lpa[:, :3], case.target)


def test_posture_metrics():
    q = np.zeros((5, 4))
    d = posture_distance(q + 0.1, q)
    assert d["mean_rad"] == pytest.approx(0.1) and d["per_joint_rad"] == pytest.approx([0.1] * 4)
    links = np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0]]] * 3, float)
    bent = np.array([[[0, 0, 0], [0, 1, 0], [0, 1, 1]]] * 3, float)
    ang = direction_angles(links, bent)
    np.testing.assert_allclose(ang, np.pi / 2)
    with pytest.raises(DataError):
        posture_distance(q, q[:3])
