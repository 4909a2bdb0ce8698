"""Babbling, workspace alignment (Fig. 9) and correspondence generation (Section 4.2)."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd import PostureMapping, babble, generate_correspondences, load_arm
from lpalfd._checks import LpalfdWarning
from lpalfd.alignment.rough import AffineTransform
from lpalfd.correspondence.workspace import WorkspaceAlignment


@pytest.fixture(scope="module")
def human():
    return load_arm("human")


@pytest.fixture(scope="module")
def demo_cloud(human):
    """Task-space points the human reaches around its home posture (a stand-in for letters)."""
    rng = np.random.default_rng(3)
    q = human.home + rng.uniform(-0.25, 0.25, size=(800, 4))
    return human.fk(human.clip(q))


@pytest.mark.parametrize("robot_name", ["pr2", "meka"])
def test_babbling_is_reproducible_and_within_limits(robot_name: str, human) -> None:
    robot = load_arm(robot_name)
    home = PostureMapping.for_robot(robot_name).forward(human.home)[0]
    q1, x1 = babble(robot, home, 500, spread=0.5, random_state=7)
    q2, _ = babble(robot, home, 500, spread=0.5, random_state=7)
    np.testing.assert_array_equal(q1, q2)
    assert np.all(q1 >= robot.lower) and np.all(q1 <= robot.upper)
    assert np.all(np.abs(q1 - home) <= 0.5 + 1e-12)
    np.testing.assert_allclose(x1, robot.fk(q1))


def test_babbling_bad_input(human) -> None:
    robot = load_arm("meka")
    with pytest.raises(ValueError, match="outside the joint limits"):
        babble(robot, [10.0, 0, 0, 0], 10)
    with pytest.raises(ValueError, match="joints"):
        babble(robot, [0.0, 0.0], 10)
    with pytest.raises(ValueError, match="n must be"):
        babble(robot, PostureMapping.for_robot("meka").forward(human.home)[0], 0)


def test_workspace_alignment_recovers_a_known_offset(human, demo_cloud) -> None:
    """Robot = the human arm itself, moved by a known rigid transform.

    T_aux is then that transform exactly, and the rough alignment onto demonstrations drawn
    from the same distribution is close to the identity, so T_R^H is the known transform.
    """
    angle = 0.3
    c, s = np.cos(angle), np.sin(angle)
    known = AffineTransform.from_parts([[c, -s, 0], [s, c, 0], [0, 0, 1]], [0.5, -0.2, 0.8])
    rng = np.random.default_rng(0)
    q = human.clip(human.home + rng.uniform(-0.25, 0.25, size=(4000, 4)))
    x_robot = known(human.fk(q))
    demos = human.fk(human.clip(human.home + rng.uniform(-0.25, 0.25, size=(40000, 4))))
    wa = WorkspaceAlignment(human, PostureMapping.identity(4)).fit(q, x_robot, demos)
    np.testing.assert_allclose(wa.aux_.matrix, known.inverse().matrix, atol=1e-9)
    # on the workspace the demonstrations occupy, T_R^H agrees with the known map
    err = np.linalg.norm(wa.to_robot(demos) - known(demos), axis=1)
    assert np.median(err) < 0.005 and err.max() < 0.02, (np.median(err), err.max())
    # both directions are available and inverse to each other
    p = demo_cloud[:5]
    np.testing.assert_allclose(wa.to_teacher(wa.to_robot(p)), p, atol=1e-12)


@pytest.mark.parametrize("robot_name", ["pr2", "meka"])
def test_generate_correspondences_pairs_reach_the_same_point(
    robot_name: str, human, demo_cloud
) -> None:
    robot = load_arm(robot_name)
    mapping = PostureMapping.for_robot(robot_name)
    home = mapping.forward(human.home)[0]
    q, x = babble(robot, home, 1500, spread=0.5, random_state=1)
    wa = WorkspaceAlignment(human, mapping).fit(q, x, demo_cloud)
    corr = generate_correspondences(human, q, x, mapping, wa)
    assert corr.source.shape[1] == 7 and corr.target.shape[1] == 7
    assert corr.n_samples + corr.n_dropped == 1500
    assert corr.n_samples > 0.8 * 1500, corr.summary()
    # source end-effector == aligned robot end-effector (same point, one frame)
    np.testing.assert_allclose(corr.source[:, 4:], wa.to_teacher(corr.target[:, 4:]), atol=1e-5)
    # the biased IK keeps postures similar: human postures stay near f_post^-1(robot)
    dq = corr.source[:, :4] - human.clip(mapping.inverse(corr.target[:, :4]))
    assert np.median(np.abs(dq)) < 0.3


def test_generate_correspondences_bad_input(human) -> None:
    mapping = PostureMapping.for_robot("meka")
    fixed = WorkspaceAlignment.from_matrix(np.eye(4))
    with pytest.raises(ValueError, match="rows"):
        generate_correspondences(human, np.zeros((3, 4)), np.zeros((2, 3)), mapping, fixed)
    with pytest.raises(ValueError, match="NaN"):
        generate_correspondences(human, np.full((3, 4), np.nan), np.zeros((3, 3)), mapping, fixed)
    with pytest.raises(ValueError, match="teacher joints"):
        generate_correspondences(
            human, np.zeros((3, 3)), np.zeros((3, 3)), PostureMapping.identity(3), fixed
        )


def test_unreachable_samples_are_dropped_and_reported(human) -> None:
    mapping = PostureMapping.identity(4)
    q = np.tile(human.home, (10, 1))
    x = human.fk(q)
    x[:4] += 5.0  # far out of the human's reach
    with pytest.warns(LpalfdWarning, match="could be reached"):
        corr = generate_correspondences(
            human, q, x, mapping, WorkspaceAlignment.from_matrix(np.eye(4)), min_kept_fraction=0.9
        )
    assert corr.n_dropped == 4 and corr.n_samples == 6
    assert not corr.kept[:4].any() and corr.kept[4:].all()
