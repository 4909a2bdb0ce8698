"""Hardening at the Python API (issue 14): what the command line refuses, the functions
it calls refuse too, with one line naming the argument, file or entry, never a traceback
from inside numpy (an OverflowError, a TypeError, NaN results)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from conftest import LANKY_URDF, demo_points
from lpalfd.exceptions import (
    ConfigError,
    DataError,
    FileFormatError,
    LpalfdError,
    LpalfdWarning,
    ResourceLimitError,
)


def _one_line(exc_info: pytest.ExceptionInfo, *needles: str) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


# ---------------------------------------------------------------------- Skill.rollout
@pytest.fixture(scope="module")
def skill(teach_files):
    from lpalfd.transfer.skill import Skill

    return Skill.load(teach_files / "skill.json")


SKILL_ROLLOUTS = [
    ({"duration": 1e9}, ResourceLimitError, "duration / dt = "),
    ({"dt": 1e-12}, ResourceLimitError, "exceeds the limit"),
    ({"duration": 1e300, "dt": 1e-300}, ResourceLimitError, "exceeds the limit"),
    ({"dt": 10.0, "duration": 1.0}, ConfigError, "dt 10 s is longer than the duration 1 s"),
    ({"dt": 10.0}, ConfigError, "longer than the duration"),
    ({"dt": float("nan")}, ConfigError, "dt must be > 0 seconds"),
    ({"duration": -1.0}, ConfigError, "duration must be > 0 seconds"),
    ({"duration": "2"}, ConfigError, "duration must be > 0 seconds, got '2'"),
    ({"dt": True}, ConfigError, "dt must be > 0 seconds, got True"),
    ({"goal": [1.0, 2.0]}, ConfigError, "goal needs 4 joint values"),
    ({"start": [np.nan] * 4}, DataError, "start"),
]


@pytest.mark.parametrize(("kw", "cls", "needle"), SKILL_ROLLOUTS)
def test_skill_rollout_refuses(skill, kw, cls, needle):
    with pytest.raises(cls) as info:
        skill.rollout(**kw)
    _one_line(info, needle)


def test_skill_rollout_of_a_damaged_dmp_is_an_error_not_nan(skill):
    from lpalfd.skills.dmp import DMP
    from lpalfd.transfer.skill import Skill

    doc = skill.to_dict()
    broken = Skill.from_dict(doc)
    broken.dmp = DMP.from_dict(doc["dmp"])
    broken.dmp.weights_ = np.full_like(broken.dmp.weights_, 1e307)  # finite, but diverges
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning either
        with pytest.raises(DataError) as info:
            broken.rollout()
    _one_line(info, "not finite")
    t, q = skill.rollout(duration=0.5, dt=0.01)
    assert len(t) == 51 and np.isfinite(q).all()


# ---------------------------------------------------------------- DMP files (API)
@pytest.fixture
def dmp_doc(skill):
    return json.loads(json.dumps(skill.dmp.to_dict()))


DMP_EDITS = [
    (lambda d: d["params"].update(colour="red"), "unknown DMP parameter(s) ['colour']"),
    (lambda d: d["params"].update(n_basis=10**12), "n_basis must be in [1, 10000]"),
    (lambda d: d["params"].update(n_basis="50"), "n_basis must be an integer"),
    (lambda d: d["fitted"].update(weights=[[0.0]]), "weights have shape (1, 1)"),
    (lambda d: d["fitted"].update(scaled="no"), "scaled must be a list"),
    (lambda d: d["fitted"].pop("duration"), "missing the entries ['duration']"),
    (lambda d: d.update(format="lpalfd.GMM"), "not a serialised DMP"),
]


@pytest.mark.parametrize(("edit", "needle"), DMP_EDITS)
def test_dmp_load_refuses_an_edited_file(tmp_path, dmp_doc, edit, needle):
    from lpalfd.skills.dmp import DMP

    edit(dmp_doc)
    path = tmp_path / "dmp.json"
    path.write_text(json.dumps(dmp_doc))
    with pytest.raises(FileFormatError) as info:
        DMP.load(path)
    _one_line(info, "dmp.json", needle)


@pytest.mark.parametrize(
    ("replace", "needle"),
    [
        ('"duration": NaN, "duration_": ', "NaN is not a JSON number"),
        ('"duration": 1e400, "duration_": ', "too large"),
        ('"duration": 1.0, "duration": ', "'duration' appears twice"),
    ],
)
def test_dmp_load_is_strict_json(tmp_path, dmp_doc, replace, needle):
    from lpalfd.skills.dmp import DMP

    raw = json.dumps(dmp_doc)
    assert '"duration": ' in raw
    path = tmp_path / "dmp.json"
    path.write_text(raw.replace('"duration": ', replace, 1))
    with pytest.raises(FileFormatError) as info:
        DMP.load(path)
    _one_line(info, "dmp.json", needle)


def test_dmp_fit_on_timestamps_times_1e300(skill):
    from lpalfd.skills.dmp import DMP

    q = skill.demonstrations[0].joints
    t = skill.demonstrations[0].t * 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DataError) as info:
            DMP(10).fit(q, float(np.mean(np.diff(t))))
    _one_line(info, "not finite", "seconds")
    with pytest.raises(DataError) as info:
        DMP(10).fit(q, 1e-300)
    _one_line(info, "dt = 1e-300 s is below 1e-09 s")


# --------------------------------------------------------------------- make_skill
@pytest.fixture(scope="module")
def model(teach_files):
    from lpalfd.transfer.model import TransferModel

    return TransferModel.load(teach_files / "model.npz")


def _demo(name, pts, dt=0.01):
    from lpalfd.io.tables import Demo

    return Demo(name, np.arange(len(pts)) * dt, points=pts)


@pytest.mark.parametrize(
    ("dt", "needle"), [(1e298, "sampling period is 1e+298 s"), (1e-302, "is 1e-302 s")]
)
def test_make_skill_refuses_a_demo_timed_out_of_range_before_the_work(model, dt, needle):
    from lpalfd.transfer.skill import make_skill

    with pytest.raises(DataError) as info:
        make_skill(model, [_demo("letter", demo_points(), dt)], progress=False)
    _one_line(info, "'letter'", needle, "seconds")


def test_make_skill_refuses_times_that_do_not_increase(model):
    from lpalfd.io.tables import Demo
    from lpalfd.transfer.skill import make_skill

    pts = demo_points(10)
    t = np.arange(10) * 0.01
    t[5] = t[4]
    with pytest.raises(DataError) as info:
        make_skill(model, [Demo("stutter", t, points=pts)], progress=False)
    _one_line(info, "'stutter'", "increase strictly")


def test_make_skill_warns_on_a_demonstration_that_does_not_move(model):
    from lpalfd.transfer.skill import make_skill

    still = np.repeat(demo_points()[:1], 30, axis=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        skill = make_skill(model, [_demo("dot", still), _demo("s", demo_points())],
                           progress=False)  # fmt: skip
    mine = [w for w in caught if "does not move" in str(w.message)]
    assert len(mine) == 1 and issubclass(mine[0].category, LpalfdWarning)
    assert str(mine[0].message) == (
        "demonstration 'dot' does not move (all 30 samples are the same): the skill will "
        "stand still"
    )
    assert skill.n_joints == 4


# -------------------------------------------------------------- simulate_babbling
@pytest.fixture(scope="module")
def arm():
    from lpalfd.kinematics.registry import load_arm

    return load_arm(str(LANKY_URDF), base_link="base", tip_link="tool")


SIM = [
    ({"n": 0}, ConfigError, "n (the number of babbling samples) must be an integer >= 1"),
    ({"n": 2.5}, ConfigError, "got 2.5"),
    ({"n": True}, ConfigError, "got True"),
    ({"n": "100"}, ConfigError, "got '100'"),
    ({"n": 10**9}, ResourceLimitError, "exceeds the limit of 2_000_000 samples"),
    ({"noise": -0.1}, ConfigError, "noise (metres) must be a finite number >= 0"),
    ({"noise": float("nan")}, ConfigError, "got nan"),
    ({"noise": float("inf")}, ConfigError, "got inf"),
    ({"noise": "0.1"}, ConfigError, "got '0.1'"),
    ({"spread": float("nan")}, ConfigError, "spread (radians) must be finite and > 0"),
    ({"spread": 0.0}, ConfigError, "spread"),
    ({"spread": [0.3, 0.3, np.nan, 0.3]}, ConfigError, "spread"),
    ({"spread": "wide"}, ConfigError, "spread"),
    ({"home": [0.0, np.inf, 0.0, 0.0]}, LpalfdError, "home"),
]


@pytest.mark.parametrize(("kw", "cls", "needle"), SIM)
def test_simulate_babbling_refuses(arm, kw, cls, needle):
    from lpalfd.teach import workflow as tw

    args = {"n": 20} | kw
    n = args.pop("n")
    with pytest.raises(cls) as info:
        tw.simulate_babbling(arm, n, random_state=0, **args)
    _one_line(info, needle)


def test_simulate_babbling_accepts_numpy_integers_and_zero_noise(arm):
    from lpalfd.teach import workflow as tw

    q, x = tw.simulate_babbling(arm, np.int64(25), noise=0, random_state=1)
    assert q.shape == (25, 4) and x.shape == (25, 3) and np.isfinite(x).all()
    q2, x2 = tw.simulate_babbling(arm, 25, noise=np.float64(0.001), random_state=1)
    assert np.array_equal(q, q2) and 0 < np.abs(x2 - x).max() < 0.01
