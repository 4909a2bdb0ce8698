"""The end-to-end chain (Fig. 4, Section 5) on a few 2Dletters letters."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpalfd import PostureMapping, load_arm
from lpalfd._checks import LpalfdWarning
from lpalfd.data.letters import load_2dletters
from lpalfd.experiments.pipeline import (
    PipelineConfig,
    evaluate_ik_baseline,
    evaluate_mapping,
    place_and_trace,
    robot_teacher,
    run_pipeline,
)
from lpalfd.experiments.setup import robot_setup, teacher_demonstrations

LETTERS = ["C", "L", "S"]


@pytest.fixture(scope="module")
def letters2d(letters_npz):
    return load_2dletters(letters_npz, letters=LETTERS, n_demos=3)


@pytest.fixture(scope="module")
def teacher(letters2d):
    return place_and_trace(letters2d, load_arm("human"), letter_size=0.2, seed=0)


def test_human_demonstrations_are_traced_exactly(teacher) -> None:
    human = teacher.arm
    for name in LETTERS:
        for q, x in zip(teacher.joints[name], teacher.points[name], strict=True):
            np.testing.assert_allclose(human.fk(q), x, atol=1e-5)
            assert np.all(np.abs(np.diff(q, axis=0)) < 0.2), "joint paths must be continuous"
        # letters are ~0.2 m tall in the human frame
        assert 0.15 < np.ptp(np.vstack(teacher.points[name]) @ teacher.info["up"][name]) < 0.25


@pytest.fixture(scope="module", params=["pr2", "meka"])
def robot_results(request, teacher):
    robot = request.param
    setup = robot_setup(
        teacher, load_arm(robot), PostureMapping.for_robot(robot), 3000, random_state=1
    )
    n_min = 15 if robot == "pr2" else 12
    lpa, _, mapped = evaluate_mapping(
        setup, teacher, "lpa", lpa_params={"n_min": n_min}, random_state=0
    )
    pa, _, _ = evaluate_mapping(setup, teacher, "pa")
    ik = evaluate_ik_baseline(setup, teacher)
    return robot, setup, lpa, pa, ik, mapped


def test_lpa_beats_pa_and_approaches_the_ik_baseline(robot_results) -> None:
    robot, setup, lpa, pa, ik, _ = robot_results
    assert lpa.mapping_error_mean < 0.5 * pa.mapping_error_mean, (
        robot,
        lpa.summary(),
        pa.summary(),
    )
    assert ik.mapping_error_mean < 1e-3
    # encoding adds the DMP's error; at this small N, LPA stays within 1 cm of the IK
    # baseline and below PA
    assert lpa.encoding_error_mean < ik.encoding_error_mean + 0.01
    assert lpa.encoding_error_mean < pa.encoding_error_mean
    for r in (lpa, pa, ik):
        assert np.isfinite(r.encoding_error_mean) and r.encoding_error_mean > 0
        assert 0 < r.relative("mapping") < 1
    # the robot joint trajectories stay within its limits
    arm = setup.robot
    for trajs in lpa.joints.values():
        for q in trajs:
            assert np.all(q >= arm.lower - 1e-12) and np.all(q <= arm.upper + 1e-12)


def test_result_summary_is_json(robot_results) -> None:
    text = json.dumps(robot_results[2].summary())
    assert "mapping_error_m" in text


def test_robot_to_robot_transfer(teacher) -> None:
    """PR2 as the teacher of the Meka: refined (IK-traced) and unrefined (cascade) skills."""
    pr2, meka = PostureMapping.for_robot("pr2"), PostureMapping.for_robot("meka")
    setup_pr2 = robot_setup(teacher, load_arm("pr2"), pr2, 3000, random_state=2)
    _, _, received = evaluate_mapping(setup_pr2, teacher, "lpa", random_state=0)
    pr2_teacher = robot_teacher(setup_pr2, teacher)
    setup_m = robot_setup(
        pr2_teacher, load_arm("meka"), meka.compose(pr2.inverse_mapping()), 3000, random_state=3
    )
    refined, _, _ = evaluate_mapping(setup_m, pr2_teacher, "lpa", random_state=0)
    unrefined, _, _ = evaluate_mapping(setup_m, pr2_teacher, "lpa", source=received, random_state=0)
    assert np.isfinite(refined.mapping_error_mean) and np.isfinite(unrefined.mapping_error_mean)
    # errors accumulate along the cascade
    assert refined.mapping_error_mean < unrefined.mapping_error_mean


def test_run_pipeline_one_call(letters2d) -> None:
    res = run_pipeline(
        letters2d, PipelineConfig(robot="meka", mapping="pa", n_samples=1500, letters=["S"])
    )
    assert res.result.name == "pa" and list(res.result.mapping_error) == ["S"]
    assert res.baseline is not None and res.baseline.mapping_error_mean < 1e-3
    json.dumps(res.summary())


def test_bad_input(letters2d, teacher) -> None:
    human = load_arm("human")
    with pytest.raises(ValueError, match="unknown letters"):
        run_pipeline(letters2d, PipelineConfig(letters=["Ä"]))
    good = teacher.points["S"][0]
    with pytest.raises(ValueError, match="NaN"):
        bad = good.copy()
        bad[5, 1] = np.nan
        teacher_demonstrations(human, {"S": [bad]})
    with pytest.raises(ValueError, match="at least 2 row"):
        teacher_demonstrations(human, {"S": [good[:1]]})
    with pytest.raises(ValueError, match="dt must be"):
        teacher_demonstrations(human, {"S": [good]}, dt=0.0)
    with pytest.raises(ValueError, match="no demonstrations"):
        teacher_demonstrations(human, {})
    # 5 rows, not the 200 of the letter: every row is out of reach and IK gives up on each
    # only after all its iterations; the error names the first one (sample 0) either way
    with pytest.raises(ValueError, match="cannot reach demonstration 'S' #0 at sample 0"):
        teacher_demonstrations(human, {"S": [good[:5] + 1.0]})


def test_demonstration_outside_babbling_warns(teacher) -> None:
    """A tiny babbling box: the letters leave the babbled region and the user is told."""
    setup = robot_setup(
        teacher,
        load_arm("meka"),
        PostureMapping.for_robot("meka"),
        300,
        spread=0.05,
        random_state=0,
    )
    with pytest.warns(LpalfdWarning, match="outside the babbled region"):
        evaluate_mapping(setup, teacher, "pa")
