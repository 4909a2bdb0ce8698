"""The one task-space type (issue 27, step 1): what a sample is, for every layer."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lpalfd.alignment.rough import AffineTransform, fit_similarity
from lpalfd.exceptions import ConfigError, DataError
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace import POSITION, TaskSpace, task_space

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


def points(n: int = 5):
    return arrays(np.float64, (n, 3), elements=finite)


def test_position_is_the_default_of_every_model() -> None:
    assert POSITION.dim == 3 and POSITION.columns == ("x", "y", "z")
    arm = load_arm("human")
    assert arm.task_space is POSITION
    x = arm.fk(arm.home[None, :])
    assert x.shape == (1, POSITION.dim)
    assert arm.jacobian(arm.home[None, :]).shape == (1, POSITION.dim, arm.n_joints)


def test_unknown_space_names_the_known_ones() -> None:
    assert task_space("position") is POSITION
    assert task_space(POSITION) is POSITION
    with pytest.raises(ConfigError, match="choose one of: position"):
        task_space("pose6d")


@settings(max_examples=50, deadline=None)
@given(points(), points())
def test_distance_is_a_metric_on_samples(a: np.ndarray, b: np.ndarray) -> None:
    d = POSITION.distance(a, b)
    assert d.shape == (5,)
    np.testing.assert_array_equal(d, POSITION.distance(b, a))
    np.testing.assert_array_equal(POSITION.distance(a, a), 0.0)
    # the same numbers as the norm every layer computed before (bitwise)
    np.testing.assert_array_equal(d, np.linalg.norm(a - b, axis=1))


@settings(max_examples=50, deadline=None)
@given(points(), points(), st.floats(0, 1))
def test_interpolation_runs_between_the_samples(a: np.ndarray, b: np.ndarray, s: float) -> None:
    np.testing.assert_allclose(POSITION.interpolate(a, b, 0.0), a)
    np.testing.assert_allclose(POSITION.interpolate(a, b, 1.0), b, atol=1e-12)
    m = POSITION.interpolate(a, b, s)
    total = POSITION.distance(a, b)
    np.testing.assert_allclose(
        POSITION.distance(a, m) + POSITION.distance(m, b), total, atol=1e-9 * (1 + total.max())
    )
    # one fraction per sample
    sv = np.linspace(0, 1, 5)
    np.testing.assert_allclose(POSITION.interpolate(a, b, sv)[-1], b[-1], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(points(8), st.integers(0, 2**31 - 1))
def test_transform_is_the_alignment_s_arithmetic(x: np.ndarray, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = fit_similarity(rng.normal(size=(20, 3)), rng.normal(size=(20, 3)))
    assert isinstance(t, AffineTransform)
    np.testing.assert_array_equal(POSITION.transform(t, x), t.apply(x))
    np.testing.assert_array_equal(POSITION.transform(t.matrix, x[0]), t.apply(x[0]))


def test_split_and_join_are_inverse() -> None:
    rng = np.random.default_rng(0)
    q, x = rng.normal(size=(6, 4)), rng.normal(size=(6, 3))
    z = POSITION.join(q, x)
    assert z.shape == (6, POSITION.width(4))
    q2, x2 = POSITION.split(z)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(x2, x)
    np.testing.assert_array_equal(POSITION.task_part(z), x)
    assert POSITION.n_joints(7) == 4


def test_bad_samples_are_one_line_errors() -> None:
    with pytest.raises(DataError, match=r"target"):
        POSITION.check(np.zeros((4, 2)), "target")
    with pytest.raises(DataError, match="cannot hold a position sample"):
        POSITION.n_joints(2)
    with pytest.raises(DataError, match=r"\(4, 4\) matrix"):
        POSITION.transform(np.eye(3), np.zeros((2, 3)))
    assert POSITION.points([1.0, 2.0, 3.0], "p").shape == (1, 3)


def test_a_new_space_needs_only_its_geometry() -> None:
    """The base class is the contract a pose space will fill (issue 27, step 2)."""

    class Plane(TaskSpace):
        name = "plane"
        columns = ("x", "y")

        def distance(self, a, b):
            return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)

        def interpolate(self, a, b, s):
            return np.asarray(a) + s * (np.asarray(b) - np.asarray(a))

        def transform(self, matrix, x):
            m = np.asarray(matrix)
            return np.asarray(x) @ m[:2, :2].T + m[:2, 2]

    p = Plane()
    q, x = p.split(np.ones((3, 5)))
    assert q.shape == (3, 3) and x.shape == (3, 2) and p.dim == 2
    with pytest.raises(TypeError):
        TaskSpace()  # abstract: distance, interpolate and transform are required
