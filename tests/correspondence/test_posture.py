"""Posture mappings f_post (Section 5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lpalfd.correspondence.posture import PAPER_MATRICES, PostureMapping


def test_paper_matrices_as_printed() -> None:
    pr2 = PostureMapping.for_robot("pr2", variant="paper")
    np.testing.assert_allclose(pr2.forward([[1, 2, 3, 4]]), [[2, 1, 3 + np.pi / 2, 4]])
    meka = PostureMapping.for_robot("MEKA")
    np.testing.assert_allclose(
        meka.forward([[1, 2, 3, 4]]), [[np.pi / 2 - 1, -2, 3 + np.pi / 2, 4]]
    )
    np.testing.assert_array_equal(meka.matrix, PAPER_MATRICES["meka"])


def test_default_pr2_flips_only_the_elbow() -> None:
    default = PostureMapping.for_robot("pr2").matrix
    paper = PAPER_MATRICES["pr2"]
    diff = np.argwhere(default != paper)
    assert diff.tolist() == [[3, 3]]
    assert default[3, 3] == -1


@settings(max_examples=50, deadline=None)
@given(q=arrays(np.float64, (5, 4), elements=st.floats(-3, 3)))
def test_inverse_roundtrip(q: np.ndarray) -> None:
    for robot in ("pr2", "meka"):
        m = PostureMapping.for_robot(robot)
        np.testing.assert_allclose(m.inverse(m.forward(q)), q, atol=1e-12)
        np.testing.assert_allclose(m.inverse_mapping().forward(m.forward(q)), q, atol=1e-12)


def test_compose_robot_to_robot() -> None:
    pr2, meka = PostureMapping.for_robot("pr2"), PostureMapping.for_robot("meka")
    pr2_to_meka = meka.compose(pr2.inverse_mapping())
    h = np.array([[0.3, 0.2, -0.5, 1.2]])
    np.testing.assert_allclose(pr2_to_meka.forward(pr2.forward(h)), meka.forward(h), atol=1e-12)


def test_from_permutation_and_dict_roundtrip() -> None:
    m = PostureMapping.from_permutation([1, 0, 2, 3], signs=[1, 1, 1, -1], offsets=[0, 0, 1.5, 0])
    np.testing.assert_allclose(m.forward([[1, 2, 3, 4]]), [[2, 1, 4.5, -4]])
    again = PostureMapping.from_dict(m.to_dict())
    np.testing.assert_array_equal(again.matrix, m.matrix)


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="known"):
        PostureMapping.for_robot("r2d2")
    with pytest.raises(ValueError, match="last row"):
        PostureMapping(np.ones((5, 5)))
    with pytest.raises(ValueError, match="columns"):
        PostureMapping.for_robot("pr2").forward(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="NaN"):
        PostureMapping.for_robot("pr2").forward([[np.nan, 0, 0, 0]])
    with pytest.raises(ValueError, match="permutation"):
        PostureMapping.from_permutation([0, 9])
