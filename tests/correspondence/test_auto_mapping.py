"""The posture mapping found from the babbling alone (issue 11)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd import PostureMapping, babble, load_arm
from lpalfd.correspondence import auto_mapping as am
from lpalfd.correspondence.auto_mapping import (
    auto_mapping,
    diagnose_mapping,
    mapping_to_toml,
    score_mapping,
)
from lpalfd.exceptions import LpalfdWarning, ResourceLimitError

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


@pytest.fixture(scope="module")
def human():
    return load_arm("human")


def _babbling(robot, mapping, human, n=600, seed=1):
    home = robot.clip(mapping.forward(human.home))[0]
    return babble(robot, home, n, spread=0.6, random_state=seed)


@pytest.fixture(scope="module")
def meka(human):
    robot = load_arm("meka")
    mapping = PostureMapping.for_robot("meka")
    q, x = _babbling(robot, mapping, human)
    return robot, mapping, q, x, auto_mapping(human, q, x, robot_names=robot.joint_names)


def test_recovers_the_paper_meka_matrix_exactly(meka) -> None:
    _, mapping, _, _, res = meka
    np.testing.assert_allclose(res.mapping.matrix, mapping.matrix, atol=1e-12)
    # clearly ahead of any other pairing
    assert res.runner_up is not None and res.margin > 1.0
    assert res.best.reach > 0.99 and res.best.relative_residual < 0.1
    assert "left_arm_j0 = -shoulder_pitch + 1.5708" in res.report()


def test_pr2_pairing_as_shipped_and_scores_at_least_as_well(human) -> None:
    robot = load_arm("pr2")
    mapping = PostureMapping.for_robot("pr2")
    q, x = _babbling(robot, mapping, human)
    res = auto_mapping(human, q, x)
    assert res.best.permutation == (1, 0, 2, 3)
    assert res.best.signs == (1.0, 1.0, 1.0, -1.0)
    shipped = score_mapping(human, mapping, q, x)
    found = score_mapping(human, res.mapping, q, x)
    assert found.score <= shipped.score + 1e-9


def test_recovers_the_lanky_test_arm_mapping(human) -> None:
    robot = load_arm(str(FIXTURES / "lanky_arm.urdf"), base_link="base", tip_link="tool")
    cfg = tomllib.loads((FIXTURES / "lanky.toml").read_text())
    mapping = PostureMapping(np.asarray(cfg["posture_mapping"]["matrix"], float))
    q, x = _babbling(robot, mapping, human)
    res = auto_mapping(human, q, x)
    np.testing.assert_allclose(res.mapping.matrix, mapping.matrix, atol=1e-12)


def test_a_swapped_mapping_is_flagged_and_points_to_the_found_one(human, meka) -> None:
    _, mapping, q, x, res = meka
    good = diagnose_mapping(human, mapping, q, x, auto=res)
    assert good.ok, good.message
    swapped = mapping.matrix.copy()
    swapped[[0, 1]] = swapped[[1, 0]]
    with pytest.warns(LpalfdWarning, match=r"looks wrong.*\[posture_mapping\] auto = true"):
        bad = diagnose_mapping(human, PostureMapping(swapped, name="hand"), q, x, auto=res)
    assert not bad.ok
    assert "looks wrong" in bad.message and "auto = true" in bad.message
    assert "[posture_mapping]" in bad.message
    assert bad.to_dict()["auto"]["best"]["score"] == res.best.score
    # without a search the verdict still comes from the workspace fit
    alone = diagnose_mapping(human, PostureMapping(swapped), q, x, search=False, warn=False)
    assert not alone.ok and alone.auto is None


def test_toml_section_round_trips(meka) -> None:
    _, mapping, _, _, res = meka
    text = res.to_toml()
    sec = tomllib.loads(text)["posture_mapping"]
    assert set(sec) == {"permutation", "signs", "offsets"}
    back = PostureMapping.from_permutation(sec["permutation"], sec["signs"], sec["offsets"], 4)
    np.testing.assert_allclose(back.matrix, mapping.matrix, atol=1e-9)
    general = PostureMapping(np.array([[0.5, 0.5, 0.1], [0, 0, 1]]))
    sec = tomllib.loads(mapping_to_toml(general, comment="x"))["posture_mapping"]
    np.testing.assert_allclose(sec["matrix"], general.matrix)


def test_fewer_robot_joints_hold_the_teacher_joint_at_home(human) -> None:
    """A 3-joint robot (the human arm with its elbow fixed): the elbow is held at home."""
    names = list(human.joint_names)
    robot = load_arm(
        "human", active_joints=names[:3], fixed_positions={names[3]: float(human.home[3])}
    )
    q, x = babble(robot, human.home[:3], 400, spread=0.4, random_state=0)
    res = auto_mapping(human, q, x)
    assert res.best.permutation == (0, 1, 2) and res.best.signs == (1.0, 1.0, 1.0)
    assert res.best.relative_residual < 1e-6
    back = res.mapping.inverse(q[:5])
    np.testing.assert_allclose(back[:, 3], human.home[3])
    np.testing.assert_allclose(back[:, :3], q[:5], atol=1e-12)
    assert "teacher_rest" in res.to_toml()


def test_more_robot_joints_than_teacher_joints(human) -> None:
    """A 4-joint robot for a 3-joint teacher: the extra joint is held or shared."""
    names = list(human.joint_names)
    teacher = load_arm(
        "human", active_joints=names[:3], fixed_positions={names[3]: float(human.home[3])}
    )
    q, x = babble(human, human.home, 400, spread=0.3, random_state=0)
    res = auto_mapping(teacher, q, x, teacher_home=human.home[:3])
    assert res.best.permutation[:3] == (0, 1, 2)
    assert res.mapping.n_source == 3 and res.mapping.n_target == 4


def test_search_size_is_bounded(human, monkeypatch) -> None:
    monkeypatch.setattr(am, "MAX_CANDIDATES", 10)
    q = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 4))
    with pytest.raises(ResourceLimitError, match="pairings"):
        auto_mapping(human, q, human.fk(q))


def test_score_mapping_takes_any_matrix(human, meka) -> None:
    _, mapping, q, x, _ = meka
    m = mapping.matrix.copy()
    m[0, 1] = 0.1  # not a signed pairing any more
    s = score_mapping(human, PostureMapping(m), q, x)
    assert s.permutation == () and 0 <= s.relative_residual < 1
    with pytest.raises(ValueError, match="columns"):
        score_mapping(human, mapping, q[:, :3], x)


# ----------------------------------------------------------------- chain order (issue 23)
def test_chain_segments_and_breaks(human) -> None:
    seg = am.chain_segments(human.joint_names)
    assert seg == (0, 0, 0, 1)  # three shoulder joints, then the elbow
    assert am.chain_segments(["a", "b", "c", "d"]) is None  # names that say nothing
    assert am.chain_breaks((1, 0, 2, 3), seg) == ()  # the Panda's hand mapping
    # the Panda walk's best score: elbow on joint 2, pitch on joint 4 -> broken
    assert am.chain_breaks((1, 3, 2, 0), seg) == ((0, 3), (2, 3))
    # a held robot joint (-1) and an unpaired teacher joint break nothing
    assert am.chain_breaks((-1, 0, 1, 3, 2), seg) == ((2, 3),)
    assert am.chain_breaks((3, 0, 1), seg) == ((0, 3), (1, 3))
    assert am.chain_breaks((0, 1, 2, 3), None) is None


@settings(max_examples=60, deadline=None)
@given(st.permutations([0, 1, 2, 3, -1, -1]))
def test_chain_order_kept_iff_the_elbow_comes_after_every_shoulder_joint(perm) -> None:
    """Any pairing of a 6-joint robot (two held) with the human arm's 4 joints."""
    seg = (0, 0, 0, 1)
    breaks = am.chain_breaks(perm, seg)
    at = {p: i for i, p in enumerate(perm) if p >= 0}
    assert (breaks == ()) == all(at[j] < at[3] for j in range(3))
    assert {a for a, _ in breaks} == {j for j in range(3) if at[j] > at[3]}
    assert all(b == 3 for _, b in breaks)


@pytest.fixture(scope="module")
def lanky_elbow_first(human):
    """The lanky arm babbled with its columns reordered so that its bend (paired with the
    elbow) comes first: the right pairing then breaks the chain order."""
    robot = load_arm(str(FIXTURES / "lanky_arm.urdf"), base_link="base", tip_link="tool")
    cfg = tomllib.loads((FIXTURES / "lanky.toml").read_text())
    mapping = PostureMapping(np.asarray(cfg["posture_mapping"]["matrix"], float))
    q, x = _babbling(robot, mapping, human)
    return q[:, [3, 0, 1, 2]], x


def test_chain_order_decides_only_among_close_candidates(human, lanky_elbow_first) -> None:
    q, x = lanky_elbow_first
    res = auto_mapping(human, q, x)
    # far ahead of any chain-ordered pairing: the score decides, the order is broken
    assert res.best.permutation == (3, 1, 0, 2) and res.decided_by == "score"
    assert res.best.keeps_chain_order is False
    assert any(c.keeps_chain_order for c in res.ranking)  # they were carried to the end
    # the same search where every candidate counts as close: the chain order decides
    wide = auto_mapping(human, q, x, close_margin=10.0)
    assert wide.decided_by == "chain order"
    assert wide.best.keeps_chain_order is True
    ordered = [c for c in wide.ranking if c.keeps_chain_order]
    assert wide.best.score == min(c.score for c in ordered)  # the best-scoring of them
    assert wide.best.score > wide.top.score and wide.margin < 0
    assert wide.top.permutation == (3, 1, 0, 2)
    text = wide.report()
    assert "decided by: chain order" in text
    assert "elbow_flex on q0 comes before shoulder_pitch on q2" in text
    assert wide.summary()["decided_by"] == "chain order"
    assert "decided by chain order" in wide.to_toml()
