"""The one Levenberg-Marquardt driver (issue 27, step 1): IK and refinement share it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.exceptions import DataError
from lpalfd.kinematics.solver import LMOptions, minimize_lm


class _Quadratic:
    """Rows ``i``: minimise ``|A q - b_i|^2`` (a linear least-squares problem)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, singular_first: int = 0) -> None:
        self.a, self.b, self.singular = a, b, singular_first
        self.steps = 0

    def evaluate(self, q, rows):
        b = self.b if rows is None else self.b[rows]
        e = b - q @ self.a.T
        return np.einsum("ij,ij->i", e, e), (e,)

    def step(self, q, state, lam, lower, upper):
        self.steps += 1
        if self.steps <= self.singular:
            raise np.linalg.LinAlgError("singular")
        (e,) = state
        h = self.a.T @ self.a
        return np.stack(
            [
                np.linalg.solve(h + lam_i * np.eye(h.shape[0]), self.a.T @ e_i)
                for e_i, lam_i in zip(e, lam, strict=True)
            ]
        )


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_merit_never_rises_and_the_optimum_is_found(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(5, 3))
    q_true = rng.uniform(-1, 1, size=(1, 3))
    prob = _Quadratic(a, q_true @ a.T)
    hist: list[float] = []
    lo, hi = np.full(3, -2.0), np.full(3, 2.0)
    res = minimize_lm(
        prob, np.zeros((1, 3)), lo, hi, LMOptions(tol=1e-20, max_iter=200), history=hist
    )
    assert all(b < a for a, b in itertools.pairwise(hist))  # only accepted steps are recorded
    np.testing.assert_allclose(res.q, q_true, atol=1e-6)


def test_bounds_hold_and_rows_are_independent() -> None:
    a = np.eye(2)
    b = np.array([[5.0, 0.2], [0.1, -0.3]])  # row 0 wants x = 5, beyond the bound 1
    res = minimize_lm(
        _Quadratic(a, b), np.zeros((2, 2)), -np.ones(2), np.ones(2), LMOptions(tol=1e-16)
    )
    assert np.all(res.q <= 1.0) and np.all(res.q >= -1.0)
    np.testing.assert_allclose(res.q[0], [1.0, 0.2], atol=1e-6)
    np.testing.assert_allclose(res.q[1], b[1], atol=1e-6)
    assert res.converged.tolist() == [False, True]


def test_min_gain_stops_early_and_singular_systems_are_damped() -> None:
    a = np.diag([1.0, 1e-3])
    b = np.array([[1.0, 1.0]])
    lo, hi = np.full(2, -1e6), np.full(2, 1e6)
    full = minimize_lm(_Quadratic(a, b), np.zeros((1, 2)), lo, hi, LMOptions(tol=0.0, max_iter=80))
    early = minimize_lm(
        _Quadratic(a, b), np.zeros((1, 2)), lo, hi, LMOptions(tol=0.0, max_iter=80, min_gain=0.5)
    )
    assert early.n_iter < full.n_iter
    with pytest.raises(np.linalg.LinAlgError):
        minimize_lm(_Quadratic(a, b, singular_first=1), np.zeros((1, 2)), lo, hi)
    damped = minimize_lm(
        _Quadratic(a, b, singular_first=2),
        np.zeros((1, 2)),
        lo,
        hi,
        LMOptions(tol=0.0, max_iter=80, on_singular="damp"),
    )
    assert damped.residual[0] < 1.0  # went on after two singular systems


def test_options_are_checked() -> None:
    with pytest.raises(DataError, match="on_singular"):
        LMOptions(on_singular="ignore")  # type: ignore[arg-type]
    with pytest.raises(DataError, match="damping_min"):
        LMOptions(damping_min=0.0)
    with pytest.raises(DataError, match="history needs a problem of one row"):
        minimize_lm(
            _Quadratic(np.eye(2), np.zeros((2, 2))),
            np.ones((2, 2)),
            -np.ones(2),
            np.ones(2),
            history=[],
        )
