"""The chain on a pose task (issue 27 step 2): fit, transfer, rollout, checked by pinocchio.

The robot is the shipped Meka arm with its 7 joints (a public description; the paper's
second robot), babbled with its tool's orientation; the demonstration is the 7-joint
human arm's hand turning while it moves. Small N keeps it fast: the bounds below are
what that N supports, the benchmark (bench/bench_pose_chain.py) measures the targets.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lpalfd.correspondence.pose import pose_teacher, widen_mapping
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.exceptions import ConfigError
from lpalfd.io.tables import Demo
from lpalfd.kinematics.registry import KNOWN_ARMS, load_arm, model_text
from lpalfd.kinematics.urdf import arm_from_urdf
from lpalfd.taskspace.rotations import angle_between
from lpalfd.transfer.model import TransferModel, fit_transfer_model
from lpalfd.transfer.settings import TransferSettings
from lpalfd.transfer.skill import make_skill

pin = pytest.importorskip("pinocchio")

N = 1500


def _meka7():
    e = KNOWN_ARMS["meka"]
    return arm_from_urdf(model_text("meka"), e.base_link, e.tip_link, name="meka7")


def _mapping(arm) -> PostureMapping:
    # the paper's Meka matrix on joints 0-3; the wrist held in the middle of its range
    mid = 0.5 * (arm.lower + arm.upper)
    return PostureMapping.from_permutation(
        [0, 1, 2, 3, -1, -1, -1],
        [-1.0, -1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        [np.pi / 2, 0.0, np.pi / 2, 0.0, *mid[4:]],
        n_source=4,
    )


def _oracle_pose(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool frame of the Meka by pinocchio (base frame ``upper``)."""
    e = KNOWN_ARMS["meka"]
    model = pin.buildModelFromXML(model_text("meka"))
    data = model.createData()
    base, tip = model.getFrameId(e.base_link), model.getFrameId(e.tip_link)
    ids = [model.getJointId(f"left_arm_j{i}") for i in range(7)]
    pos, rot = [], []
    for qi in q:
        cfg = pin.neutral(model)
        for c, jid in enumerate(ids):
            cfg[model.joints[jid].idx_q] = qi[c]
        pin.framesForwardKinematics(model, data, cfg)
        b, t = data.oMf[base], data.oMf[tip]
        pos.append(b.rotation.T @ (t.translation - b.translation))
        rot.append(b.rotation.T @ t.rotation)
    return np.asarray(pos), np.asarray(rot)


@pytest.fixture(scope="module")
def setup():
    arm = _meka7()
    mapping = _mapping(arm)
    human = load_arm("human")
    r_home = arm.clip(mapping.forward(human.home[None]))[0]
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(arm.lower, r_home - 0.7), np.minimum(arm.upper, r_home + 0.7)
    q = rng.uniform(lo, hi, size=(N, 7))
    x, rot = _oracle_pose(q)
    h7 = pose_teacher(human)
    t = np.linspace(0.0, 1.0, 60)
    qh = np.tile(h7.home, (t.size, 1))
    qh[:, 0] += 0.06 * np.sin(2 * np.pi * t)
    qh[:, 3] += 0.05 * np.sin(np.pi * t)
    qh[:, 4] += 0.5 * (t - 0.5)  # forearm roll and wrist flexion: the hand turns
    qh[:, 5] += 0.7 * (t - 0.5)
    p_d, r_d = h7.fk_pose(qh)
    demo = Demo(name="turn", t=t * 1.2, points=p_d, orientations=r_d)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = fit_transfer_model(
            q, x, [demo], joints=list(arm.joint_names), mapping=mapping, robot_home=r_home,
            babble_rotations=rot, progress=False, diagnose=False,
        )  # fmt: skip
    return arm, mapping, r_home, q, x, rot, demo, model


def test_a_pose_demonstration_makes_a_pose_model_that_saves(setup, tmp_path):
    *_, demo, model = setup
    assert model.task == "pose"
    assert model.teacher.load().n_joints == 7  # the human arm with its wrist
    assert model.lpa.n_features_in_ == 7 + 12 and model.lpa.n_targets_ == 7 + 12
    turn = np.rad2deg(angle_between(demo.orientations[:1].repeat(60, 0), demo.orientations))
    assert turn.max() > 40  # the hand really turns
    back = TransferModel.load(model.save(tmp_path / "m.npz"))
    assert back.task == "pose"
    np.testing.assert_array_equal(back.tool_offset, model.tool_offset)
    np.testing.assert_array_equal(back.rotations, model.rotations)


def test_the_pose_skill_follows_position_and_orientation_by_pinocchio(setup):
    *_, demo, model = setup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skill = make_skill(model, [demo], progress=False)
    sd = skill.demonstrations[0]
    assert skill.n_joints == 7 and np.ptp(sd.joints, axis=0).min() > 1e-3  # every joint moves
    _, q_roll = skill.rollout(duration=float(sd.t[-1] - sd.t[0]), dt=float(sd.t[1] - sd.t[0]))
    n = min(len(q_roll), len(sd.t))
    p, r = _oracle_pose(q_roll[:n])
    pos_mm = 1000 * np.linalg.norm(p - sd.target_path[:n], axis=1)
    deg = np.rad2deg(angle_between(r, np.asarray(sd.extra["target_rotations"])[:n]))
    # N = 1,500 on 7 joints: millimetres and a degree or two (the benchmark's N reaches
    # the 0.5 mm / 1 deg)
    assert pos_mm.mean() < 10 and deg.mean() < 3, (pos_mm.mean(), deg.mean())
    # the estimate is of the same order as the oracle's error, in both units
    est_mm = 1000 * sd.extra["estimated_error_m"]
    est_deg = sd.extra["estimated_error_deg"]
    assert 0.3 < est_mm / max(pos_mm.mean(), 1e-3) < 3, (est_mm, pos_mm.mean())
    assert 0.3 < est_deg / max(deg.mean(), 1e-3) < 3, (est_deg, deg.mean())


def test_position_task_on_the_same_data_is_the_paper_chain(setup):
    arm, mapping, r_home, q, x, rot, demo, _ = setup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # a third of the babbling is enough to see which chain it took
        model = fit_transfer_model(
            q[:500], x[:500], [demo], joints=list(arm.joint_names), mapping=mapping,
            robot_home=r_home, babble_rotations=rot[:500],
            settings=TransferSettings(task="position"), progress=False,
            diagnose=False,
        )  # fmt: skip
    assert model.task == "position" and model.lpa.n_features_in_ == 4 + 3


def test_pose_task_without_orientations_is_one_line(setup):
    arm, mapping, r_home, q, x, rot, demo, _ = setup
    bare = Demo(name="bare", t=demo.t, points=demo.points)
    with pytest.raises(ConfigError, match="'bare' has none"):
        fit_transfer_model(
            q, x, [bare], joints=list(arm.joint_names), mapping=mapping, robot_home=r_home,
            babble_rotations=rot, settings=TransferSettings(task="pose"), progress=False,
        )  # fmt: skip
    with pytest.raises(ConfigError, match="needs the babbling's tool orientations"):
        fit_transfer_model(
            q, x, [demo], joints=list(arm.joint_names), mapping=mapping, robot_home=r_home,
            settings=TransferSettings(task="pose"), progress=False,
        )  # fmt: skip


def test_widened_mapping_holds_the_wrist_at_home():
    human = load_arm("human")
    full = pose_teacher(human)
    m = widen_mapping(PostureMapping.for_robot("meka"), human, full)
    back = m.inverse(m.forward(full.home[None]))
    np.testing.assert_allclose(back, full.home[None], atol=1e-12)
    assert m.n_source == 7 and m.n_target == 4


def test_live_retargeting_refuses_a_pose_model_in_one_line(setup):
    from lpalfd.transfer.retarget import Retargeter

    *_, model = setup
    with pytest.raises(ConfigError, match="follows the hand's position"):
        Retargeter(model)
