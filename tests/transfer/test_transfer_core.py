"""The transfer core on data the tests make themselves (no ../shared needed)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lpalfd.correspondence.babbling import babble
from lpalfd.exceptions import DataError, FileFormatError, LpalfdError, LpalfdWarning
from lpalfd.io.archive import read_archive
from lpalfd.io.tables import Demo
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach.config import load_config
from lpalfd.transfer import chain
from lpalfd.transfer.model import TransferModel, TransferSettings, fit_transfer_model
from lpalfd.transfer.skill import Skill, make_skill

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
LANKY = FIXTURES / "lanky_arm.urdf"


def _letter(offset: float = 0.0, n: int = 120, phase: float = 0.0) -> np.ndarray:
    human = load_arm("human")
    centre = human.fk(human.home[None])[0]
    s = np.linspace(0, 1, n) ** (1.0 + phase)  # a re-timed copy when phase != 0
    pts = np.column_stack([np.zeros_like(s), 0.05 * np.sin(2 * np.pi * s), 0.08 - 0.16 * s])
    return centre + pts + np.array([0.0, 0.0, offset])


def _demo(name: str, pts: np.ndarray) -> Demo:
    return Demo(name, np.arange(len(pts)) * 0.01, points=pts)


@pytest.fixture(scope="module")
def lanky():
    cfg = load_config(FIXTURES / "lanky.toml")
    arm = load_arm(str(LANKY), base_link="base", tip_link="tool")
    q, x = babble(arm, cfg.robot_home, 2500, spread=0.6, random_state=0)
    return cfg, arm, q, x


@pytest.fixture(scope="module")
def model(lanky):
    cfg, _arm, q, x = lanky
    demos = [_demo("a", _letter()), _demo("b", _letter(phase=0.4))]
    return fit_transfer_model(
        q,
        x,
        demos,
        joints=cfg.joints,
        mapping=cfg.mapping,
        robot_home=cfg.robot_home,
        settings=cfg.settings(),
        progress=False,
    ), demos


def test_defaults_are_the_experiments(lanky) -> None:
    """One set of defaults: the teach path fits LPA with n_init 3 and re-times by DTW."""
    cfg = lanky[0]
    st = cfg.settings()
    assert st.lpa["n_init"] == 3 and st.time_alignment == "dtw"
    lpa = chain.make_mapping("lpa")
    assert lpa.get_params()["n_init"] == 3


def test_model_round_trip_is_exact(model, tmp_path) -> None:
    m, _ = model
    path = m.save(tmp_path / "m.npz")
    arc = read_archive(path)
    assert arc.format == "lpalfd.teach.model" and arc.version == 2
    back = TransferModel.load(path)
    src = np.random.default_rng(0).normal(size=(50, m.teacher_home.size + 3))
    assert np.array_equal(back.lpa.predict(src), m.lpa.predict(src))
    assert back.joints == m.joints and back.settings.to_dict() == m.settings.to_dict()
    assert np.array_equal(back.alignment.matrix, m.alignment.matrix)


def test_skill_maps_near_the_target_and_round_trips(model, lanky, tmp_path) -> None:
    m, demos = model
    arm = lanky[1]
    skill = make_skill(m, demos, progress=False)
    for d in skill.demonstrations:
        err = np.linalg.norm(arm.fk(d.joints) - d.target_path, axis=1).mean()
        assert err < 0.02, f"{d.name}: {err * 1000:.1f} mm"
        assert np.all(d.joints >= m.lower - 1e-12) and np.all(d.joints <= m.upper + 1e-12)
    p = skill.save(tmp_path / "skill.json")
    back = Skill.load(p)
    assert back.to_dict() == json.loads(p.read_text())
    _t, q = back.rollout()
    _t2, q2 = skill.rollout()
    assert np.array_equal(q, q2) and q.shape[1] == len(skill.joints)


def test_dtw_retiming_reproduces_the_first_demo_better(model, lanky) -> None:
    """The second demonstration is the first re-timed: without DTW the DMP averages two
    timings; with DTW it reproduces the first one."""
    m, demos = model
    arm = lanky[1]
    errs = {}
    for mode in ("none", "dtw"):
        skill = make_skill(m, demos, progress=False, time_alignment=mode)
        first = skill.demonstrations[0]
        _, q = skill.rollout(
            start=first.joints[0], goal=first.joints[-1], duration=float(first.t[-1]), dt=0.01
        )
        n = min(len(q), len(first.target_path))
        errs[mode] = np.linalg.norm(arm.fk(q[:n]) - first.target_path[:n], axis=1).mean()
    assert errs["dtw"] < 0.5 * errs["none"], errs


def test_outside_babbling_warns_the_same_in_fit_and_transfer(lanky) -> None:
    """A babbling box too small for the letter: fit and transfer name the same distance."""
    cfg, arm, _, _ = lanky
    q, x = babble(arm, cfg.robot_home, 600, spread=0.12, random_state=1)
    demo = _demo("big", 2.5 * (_letter() - _letter().mean(0)) + _letter().mean(0))
    with pytest.warns(LpalfdWarning, match="outside the babbled region.*'big':"):
        m = fit_transfer_model(
            q, x, [demo], joints=cfg.joints, mapping=cfg.mapping, robot_home=cfg.robot_home,
            progress=False,
        )  # fmt: skip
    dist = m.summary["demos"]["big"]["outside_workspace_m"]
    with pytest.warns(LpalfdWarning, match="'big':"):
        skill = make_skill(m, [demo], progress=False)
    assert skill.demonstrations[0].outside_workspace_m == pytest.approx(dist)
    assert dist > 0.02


def test_errors_are_lpalfd_errors(lanky) -> None:
    cfg, _, q, x = lanky
    with pytest.raises(DataError, match="too few babbling samples"):
        fit_transfer_model(
            q[:10], x[:10], [_demo("a", _letter())], joints=cfg.joints, mapping=cfg.mapping
        )
    with pytest.raises(LpalfdError, match="mapping must be one of"):
        chain.make_mapping("gpr")
    with pytest.raises(LpalfdError, match="time_alignment"):
        chain.fit_dmp([np.zeros((5, 2))], 0.01, time_alignment="warp")


def test_lpalfd_01_files_still_load(tmp_path) -> None:
    """A model and a skill written by lpalfd 0.1 (tests/fixtures/v0.1) load and work."""
    old = FIXTURES / "v0.1"
    m = TransferModel.load(old / "model.npz")
    assert m.settings.time_alignment == "none"  # what 0.1 did
    demo = np.loadtxt(old / "demo.csv", delimiter=",", skiprows=1)
    skill = make_skill(m, [_demo("demo", demo[:, 1:])], progress=False, refine=False)
    old_skill = Skill.load(old / "skill.json")
    assert np.allclose(skill.demonstrations[0].joints, old_skill.demonstrations[0].joints)
    t, q = old_skill.rollout()
    traj = np.loadtxt(old / "traj.csv", delimiter=",", skiprows=1)
    assert np.allclose(np.column_stack([t, q]), traj, atol=1e-12)


def test_foreign_files_are_refused(tmp_path) -> None:
    junk = tmp_path / "junk.npz"
    np.savez(junk, a=np.zeros(3))
    with pytest.raises(FileFormatError, match="not an lpalfd transfer model"):
        TransferModel.load(junk)
    with pytest.raises(FileNotFoundError):
        TransferModel.load(tmp_path / "missing.npz")
    bad = tmp_path / "s.json"
    bad.write_text(json.dumps({"format": "lpalfd.teach.skill", "version": 2}))
    with pytest.raises(FileFormatError, match="no 'joints' entry"):
        Skill.load(bad)


def test_settings_round_trip() -> None:
    st = TransferSettings(time_alignment="none", seed=3)
    assert TransferSettings.from_dict(st.to_dict()).to_dict() == st.to_dict()


def test_a_wide_motion_is_shrunk_into_the_babbled_region_and_reached() -> None:
    """A wave wider than the babbling: at the arms' size part of it lies outside the
    babbled region and the robot misses there; "fit" shrinks it until it is all inside
    (the summary says by how much), and the robot (its true FK) then follows it closer."""
    import warnings

    from lpalfd.correspondence.posture import PostureMapping

    human, meka = load_arm("human"), load_arm("meka")
    mapping = PostureMapping.for_robot("meka")
    q, x = babble(meka, mapping.forward(human.home)[0], 2000, random_state=0)
    s = np.linspace(0, 1, 150)
    qh = np.column_stack(
        [0.3 + 0.7 * np.sin(2 * np.pi * s), 0.2 + 0.5 * np.sin(4 * np.pi * s), -0.5 + 0 * s,
         1.2 + 0.6 * np.sin(2 * np.pi * s)]
    )  # fmt: skip
    demo = Demo("wave", 0.02 * np.arange(150), joints=qh)
    err, size = {}, {}
    for mode in ("arms", "fit"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LpalfdWarning)
            m = fit_transfer_model(
                q, x, [demo], joints=list(meka.joint_names), mapping=mapping,
                settings=TransferSettings(size=mode), progress=False,
            )  # fmt: skip
            d = make_skill(m, [demo], progress=False).demonstrations[0]
        err[mode] = np.linalg.norm(meka.fk(d.joints) - d.target_path, axis=1).mean()
        size[mode] = m.summary["alignment"]["size"]
    assert size["arms"]["factor"] == 1.0 and size["arms"]["inside_after"] < 1.0
    assert size["fit"]["factor"] < 1.0 and size["fit"]["inside_after"] == 1.0
    assert size["fit"]["scale_after"] == pytest.approx(
        size["fit"]["factor"] * size["fit"]["scale_before"]
    )
    assert err["fit"] < 0.5 * err["arms"], err


def test_a_segmented_skill_round_trips_and_its_rollout_is_checked(model, tmp_path) -> None:
    """A skill whose DMP is several joined (a long clip's, lpalfd.skills.segmented) is
    saved and loaded exactly, and a rollout that leaves the transferred path is a warning
    naming the form and what to do."""
    from lpalfd.skills.segmented import SegmentedDMP
    from lpalfd.transfer import skill as skill_module

    m, demos = model
    skill = make_skill(m, demos[:1], progress=False)
    q = skill.demonstrations[0].joints
    skill.dmp = SegmentedDMP(0.5, n_basis=30, derivatives="spline", oversample=4).fit(q, 0.01)
    assert skill.dmp.n_segments == 2
    p = skill.save(tmp_path / "skill.json")
    back = Skill.load(p)
    assert isinstance(back.dmp, SegmentedDMP) and back.to_dict() == json.loads(p.read_text())
    assert np.array_equal(back.rollout()[1], skill.rollout()[1])
    assert np.abs(skill.rollout()[1] - q).max() < 1e-3
    # two basis functions per segment cannot follow the letter: the check says so
    skill.dmp = SegmentedDMP(0.5, n_basis=2).fit(q, 0.01)
    with pytest.warns(LpalfdWarning, match=r"2 DMPs of about 0\.5 s joined.*crop the clip"):
        skill_module._check_rollout(skill, m.forward_model(), warn=True)
    assert skill.demonstrations[0].extra["dmp_segments"] == 2
    assert skill.demonstrations[0].extra["rollout_vs_transfer_m"] > 1e-3


def test_a_position_transfer_warns_of_its_estimate(model) -> None:
    """make_skill's warnings are every task's, not only a pose task's (they were lost
    for position transfers since the pose chain): an estimate above the threshold says so."""
    m, demos = model
    assert m.task == "position"
    with pytest.warns(LpalfdWarning, match="estimated to miss the target by"):
        make_skill(m, demos[:1], progress=False, error_threshold=1e-9)
