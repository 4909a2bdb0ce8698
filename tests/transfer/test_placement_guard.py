"""align_and_correspond keeps a moved placement only where the teacher keeps its
correspondences (issue 23: the Franka bag's recording, moved, kept 66 of 1,455)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.sizing import TEACHER_KEEP
from lpalfd.kinematics.registry import load_arm
from lpalfd.transfer import chain


@pytest.fixture(scope="module")
def setup():
    human, robot = load_arm("human"), load_arm("meka")
    mapping = PostureMapping.for_robot("meka")
    q, x = babble(robot, mapping.forward(human.home[None])[0], 2000, spread=0.6,
                  random_state=0)  # fmt: skip
    s = np.linspace(0, 6, 80)
    demo = human.fk(human.home + 0.15 * np.column_stack([np.sin(s), np.cos(s), 0 * s, 0 * s]))
    return human, q, x, mapping, demo


def _ball(centre, radius):
    def reach_miss(p):
        d = p - centre
        r = np.linalg.norm(d, axis=1)
        ok = r <= radius
        miss = np.zeros_like(p)
        miss[~ok] = -d[~ok] * (1 - radius / r[~ok])[:, None]
        return ok, miss

    return reach_miss


@pytest.mark.parametrize("kept_share", [0.1, 0.95])
def test_a_move_that_loses_the_teachers_correspondences_is_undone(setup, monkeypatch, kept_share):
    human, q, x, mapping, demo = setup
    # where the robot reaches: a ball beside the placed demonstration (a move is needed)
    al = chain.WorkspaceAlignment(human, mapping).fit(q, x, demo)
    placed = al.to_robot(demo)
    radius = np.linalg.norm(placed - placed.mean(axis=0), axis=1).max() + 0.005
    reach_miss = _ball(placed.mean(axis=0) + np.array([0.03, 0.0, 0.0]), radius)

    # the teacher IK's count: the moved placement keeps kept_share of the unmoved one's
    def fake_corr(teacher, robot_q, robot_x, mapping, alignment, tol):
        moved = alignment.size_.moved is not None
        return SimpleNamespace(n_samples=int(1000 * (kept_share if moved else 1.0)), moved=moved)

    monkeypatch.setattr(chain, "generate_correspondences", fake_corr)
    alignment, corr = chain.align_and_correspond(
        human, q, x, mapping, demo, size="fit", aux_transform="similarity",
        reach=lambda p: reach_miss(p)[0], reach_miss=reach_miss,
    )  # fmt: skip
    if kept_share < TEACHER_KEEP:  # undone: the unmoved placement and its pairs
        assert alignment.size_.moved is None and not corr.moved and corr.n_samples == 1000
    else:  # kept
        assert alignment.size_.moved is not None and corr.moved
    # without a reach_miss there is no move and nothing to compare
    alignment, corr = chain.align_and_correspond(
        human, q, x, mapping, demo, size="fit", aux_transform="similarity",
        reach=lambda p: reach_miss(p)[0],
    )  # fmt: skip
    assert alignment.size_.moved is None and not corr.moved
