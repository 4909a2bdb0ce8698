"""Pose samples (issue 27, step 2): rotation features and :class:`PoseSpace`."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lpalfd.alignment.rough import fit_similarity
from lpalfd.exceptions import ConfigError, DataError
from lpalfd.taskspace import ROTATION_FORMS, PoseSpace, from_features, task_space, to_features
from lpalfd.taskspace.rotations import angle_between

seeds = st.integers(0, 2**31 - 1)


def _rotations(seed: int, n: int = 20) -> np.ndarray:
    return Rotation.random(n, random_state=seed).as_matrix()


@settings(max_examples=25, deadline=None)
@given(seeds, st.sampled_from(ROTATION_FORMS))
def test_features_round_trip(seed: int, form: str) -> None:
    r = _rotations(seed)
    back = from_features(to_features(r, form), form)
    assert np.max(angle_between(back, r)) < 1e-7


@settings(max_examples=25, deadline=None)
@given(seeds, st.sampled_from(("6d", "matrix", "quat")))
def test_noisy_features_project_onto_a_rotation(seed: int, form: str) -> None:
    rng = np.random.default_rng(seed)
    f = to_features(_rotations(seed), form)
    r = from_features(f + rng.normal(0, 0.01, f.shape), form)
    np.testing.assert_allclose(
        r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-10
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-10)


def test_quaternion_hemisphere_and_names() -> None:
    q = to_features(_rotations(1, 200), "quat")
    assert np.all(q[:, 3] >= 0)
    assert PoseSpace("quat").columns == ("x", "y", "z", "qx", "qy", "qz", "qw")
    assert PoseSpace().dim == 12 and PoseSpace("6d").dim == 9
    assert task_space("pose-quat") == PoseSpace("quat")
    with pytest.raises(ConfigError, match="choose one of: 6d, matrix, rotvec, quat"):
        PoseSpace("euler")


@settings(max_examples=25, deadline=None)
@given(seeds, st.floats(0, 1))
def test_interpolation_is_the_shortest_rotation(seed: int, s: float) -> None:
    rng = np.random.default_rng(seed)
    space = PoseSpace()
    ra, rb = _rotations(seed, 5), _rotations(seed + 1, 5)
    a = space.from_frames(rng.normal(size=(5, 3)), ra)
    b = space.from_frames(rng.normal(size=(5, 3)), rb)
    m = space.interpolate(a, b, s)
    total = space.angle(a, b)
    np.testing.assert_allclose(space.angle(a, m) + space.angle(m, b), total, atol=1e-7)
    np.testing.assert_allclose(space.angle(a, m), s * total, atol=1e-7)
    np.testing.assert_allclose(
        space.distance(a, m) + space.distance(m, b), space.distance(a, b), atol=1e-9
    )


@settings(max_examples=20, deadline=None)
@given(seeds)
def test_a_similarity_turns_orientations_by_its_rotation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(30, 3))
    turn = Rotation.random(random_state=seed).as_matrix()
    t = fit_similarity(src, 1.7 * src @ turn.T + rng.normal(size=3))
    space = PoseSpace("6d")
    r = _rotations(seed, 8)
    x = space.from_frames(rng.normal(size=(8, 3)), r)
    y = space.transform(t, x)
    p, ry = space.to_frames(y)
    np.testing.assert_allclose(p, t.apply(x[:, :3]), atol=1e-12)
    assert np.max(angle_between(ry, turn @ r)) < 1e-8
    # the angle between two samples is kept; the distance scales with the similarity
    np.testing.assert_allclose(space.angle(y[:4], y[4:]), space.angle(x[:4], x[4:]), atol=1e-8)
    np.testing.assert_allclose(
        space.distance(y[:4], y[4:]), 1.7 * space.distance(x[:4], x[4:]), rtol=1e-9
    )


def test_bad_pose_input_is_one_line() -> None:
    space = PoseSpace()
    with pytest.raises(DataError, match="3x3 rotation"):
        space.from_frames(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(DataError, match="2 positions but 3 rotations"):
        space.from_frames(np.zeros((2, 3)), _rotations(0, 3))
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(DataError, match="must not mirror"):
        space.transform(mirror, space.from_frames(np.zeros((1, 3)), _rotations(0, 1)))
