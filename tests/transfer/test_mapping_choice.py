"""Close posture mappings decided by the transfer of the demonstrations (issue 23)."""

from __future__ import annotations

import tomllib
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lpalfd import PostureMapping, babble, load_arm
from lpalfd.correspondence.auto_mapping import auto_mapping
from lpalfd.io.tables import Demo
from lpalfd.kinematics.learned import learn_forward_model
from lpalfd.transfer import mapping_choice as mc
from lpalfd.transfer.model import TransferSettings

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


@pytest.fixture(scope="module")
def lanky():
    human = load_arm("human")
    robot = load_arm(str(FIXTURES / "lanky_arm.urdf"), base_link="base", tip_link="tool")
    cfg = tomllib.loads((FIXTURES / "lanky.toml").read_text())
    mapping = PostureMapping(np.asarray(cfg["posture_mapping"]["matrix"], float))
    home = robot.clip(mapping.forward(human.home))[0]
    q, x = babble(robot, home, 1500, spread=0.6, random_state=1)
    # a joint demonstration of the teacher: a small loop around its home
    t = np.linspace(0.0, 1.0, 60)[:, None]
    qh = human.home + 0.15 * np.hstack(
        [np.sin(2 * np.pi * t), np.cos(2 * np.pi * t) - 1, 0 * t, 0.5 * np.sin(2 * np.pi * t)]
    )
    demo = Demo("loop", t.ravel(), joints=qh)
    found = auto_mapping(human, q, x, close_margin=10.0)  # every candidate is close
    forward = learn_forward_model(q, x, random_state=0)
    return human, robot, mapping, q, x, demo, found, forward


def test_the_estimated_error_decides_and_matches_the_truth(lanky) -> None:
    human, robot, mapping, q, x, demo, found, forward = lanky
    right = found.best
    np.testing.assert_allclose(right.mapping(4).matrix, mapping.matrix, atol=1e-9)
    # the search's choice made a wrong one: the transfer must bring the right one back
    wrong_first = found.chosen(1, "score")
    st = TransferSettings(refine=False)  # the LPA's transfer: the mappings differ more
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, trials = mc.choose_mapping(wrong_first, human, q, x, [demo], settings=st,
                                        forward=forward)  # fmt: skip
    assert len(trials) == mc.MAX_CONTENDERS
    assert res.decided_by == "estimated transfer error"
    assert res.best.key == right.key
    errs = [t.error_m for t in trials]
    assert errs[1] + mc.ERROR_TIE_M < min(errs[0], errs[2])  # trial 1 is the right one
    # the estimate is the robot's real error (the lanky arm's URDF is the truth here)
    for t in trials:
        true = np.linalg.norm(robot.fk(t.joints[0]) - t.targets[0], axis=1).mean()
        assert t.error_m == pytest.approx(true, rel=0.3, abs=1e-3)
    text = res.report()
    assert "decided by: estimated transfer error" in text
    assert "#1: estimated transfer error" in text and "has the lowest" in text
    assert res.summary()["decided_by"] == "estimated transfer error"


def test_ties_keep_the_search_choice_and_one_candidate_runs_nothing(lanky, monkeypatch) -> None:
    human, _, _, q, x, demo, found, forward = lanky
    # every error ties: the posture distance may decide, else the search's choice stays
    monkeypatch.setattr(mc, "ERROR_TIE_M", 10.0)
    monkeypatch.setattr(mc, "POSTURE_TIE_RAD", 10.0)
    st = TransferSettings(refine=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, trials = mc.choose_mapping(found, human, q, x, [demo], settings=st,
                                        forward=forward, max_contenders=2)  # fmt: skip
    assert len(trials) == 2 and res.best.key == found.best.key
    assert "tie" in res.report()
    # a search with no close candidate: nothing is run, nothing changes
    alone = replace(found, close_margin=0.0)
    assert alone.contenders == [found.best]
    same, none = mc.choose_mapping(alone, human, q, x, [demo], forward=forward)
    assert same is alone and none == []
    # a chain that fails gives an infinite error, not an exception
    bad = mc.evaluate_mapping(
        human, q[:25], x[:25], found.best.mapping(4), [demo], settings=st, forward=forward
    )
    assert "only" in bad.failed and not np.isfinite(bad.error_m)
    assert bad.to_dict()["estimated_error_m"] is None


def test_a_lower_error_overrules_the_chain_order_and_says_so(lanky) -> None:
    """The lanky arm with its bend first: the right pairing breaks the chain order, the
    search (every candidate close) prefers a chain-ordered one, the transfer brings the
    right one back and says what the order would cost."""
    human, _, _, q, x, demo, _, _ = lanky
    qp = q[:, [3, 0, 1, 2]]
    found = auto_mapping(human, qp, x, close_margin=10.0, n_keep=4)
    assert found.decided_by == "chain order" and found.top.permutation == (3, 1, 0, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, _ = mc.choose_mapping(found, human, qp, x, [demo],
                                   settings=TransferSettings(refine=False))  # fmt: skip
    assert res.decided_by == "estimated transfer error"
    assert res.best.permutation == (3, 1, 0, 2) and res.best.keeps_chain_order is False
    text = res.report()
    assert "#1 breaks the human arm's chain order (elbow_flex on q0 comes before" in text
    assert "if you prefer the human-like order" in text
