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


# ------------------------------------------------------------------ live (issue 28)
def _pose_frames(demo: Demo) -> np.ndarray:
    """The demonstration as a stream's pose frames: x, y, z, qx, qy, qz, qw."""
    from scipy.spatial.transform import Rotation

    return np.hstack([demo.points, Rotation.from_matrix(demo.orientations).as_quat()])


@pytest.fixture(scope="module")
def streamed(setup):
    from lpalfd.transfer.retarget import Retargeter

    *_, demo, model = setup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        offline = make_skill(model, [demo], progress=False).demonstrations[0]
    r = Retargeter(model)
    cmds = [r.step(f, t) for t, f in zip(demo.t, _pose_frames(demo), strict=True)]
    return r, cmds, offline


def test_a_pose_model_streams_as_its_offline_transfer_by_pinocchio(setup, streamed):
    """The stream of a pose model follows the hand's pose as the offline transfer of the
    same clip does, once its first frames have passed (the filter and the warm starts
    settled): by pinocchio, in position and orientation."""
    *_, demo, _ = setup
    _, cmds, offline = streamed
    assert all(c.status == "ok" for c in cmds)
    late = demo.t - demo.t[0] >= 0.4
    q_s = np.array([c.q for c in cmds])
    p_s, r_s = _oracle_pose(q_s)
    p_o, r_o = _oracle_pose(offline.joints)
    tr = np.asarray(offline.extra["target_rotations"])
    mm_s = 1000 * np.linalg.norm(p_s - offline.target_path, axis=1)[late]
    mm_o = 1000 * np.linalg.norm(p_o - offline.target_path, axis=1)[late]
    deg_s = np.rad2deg(angle_between(r_s, tr))[late]
    deg_o = np.rad2deg(angle_between(r_o, tr))[late]
    # the rule: the true error within 1 mm of the offline transfer's (and here
    # within 0.5 deg; measured 3.1 vs 2.5 mm, 0.90 vs 0.89 deg), the commands themselves
    # close to the offline ones (the learned model of N = 1,500 misses by millimetres, and
    # the one-sided per-frame refinement takes another of its near-solutions: measured
    # up to 3.4 mm and 0.6 deg apart)
    assert abs(mm_s.mean() - mm_o.mean()) < 1.0 and abs(deg_s.mean() - deg_o.mean()) < 0.5
    assert 1000 * np.linalg.norm(p_s - p_o, axis=1)[late].max() < 5.0
    assert np.rad2deg(angle_between(r_s, r_o))[late].max() < 2.0
    # the targets are the offline ones (T_R^H and the tool offset), to the filter's lag
    tgt = np.array([c.target for c in cmds])
    rot = np.array([c.target_rotation for c in cmds])
    assert 1000 * np.abs(tgt - offline.target_path)[late].max() < 0.5
    assert np.rad2deg(angle_between(rot, tr))[late].max() < 0.1
    # the per-frame estimate in both units, of the order of the truth
    est_mm = 1000 * np.array([c.estimated_error_m for c in cmds])[late]
    est_deg = np.rad2deg([c.estimated_error_rad for c in cmds])[late]
    assert 0.3 < est_mm.mean() / max(mm_s.mean(), 1e-3) < 3, (est_mm.mean(), mm_s.mean())
    assert 0.3 < est_deg.mean() / max(deg_s.mean(), 1e-3) < 3, (est_deg.mean(), deg_s.mean())
    assert cmds[5].info["teacher_residual_m"] < 1e-5
    assert cmds[5].info["teacher_residual_deg"] < 0.01


def test_a_pose_frame_in_any_of_its_forms_gives_the_same_commands(setup, streamed):
    from lpalfd.transfer.retarget import Retargeter

    *_, demo, model = setup
    _, cmds, _ = streamed
    r = Retargeter(model)
    quat = _pose_frames(demo)[:, 3:]
    for i, t in enumerate(demo.t[:12]):
        if i % 3 == 0:
            frame = {"position": demo.points[i], "orientation": demo.orientations[i]}
        elif i % 3 == 1:
            frame = (demo.points[i], -quat[i])  # q and -q: the same rotation
        else:
            frame = list(demo.points[i]) + list(quat[i])
        c = r.step(frame, t)
        np.testing.assert_allclose(c.q, cmds[i].q, atol=1e-9)


def test_a_pose_frame_without_orientation_is_refused_in_one_line(setup):
    from lpalfd.exceptions import DataError
    from lpalfd.transfer.retarget import Retargeter

    *_, demo, model = setup
    r = Retargeter(model)
    first = r.step(_pose_frames(demo)[0], demo.t[0])
    for bad in (demo.points[1], {"position": demo.points[1]}, [*demo.points[1], 0, 0, 0, 2.0]):
        with pytest.raises(DataError) as exc:
            r.step(bad, demo.t[1])
        assert "\n" not in str(exc.value) and "malformed frame" in str(exc.value)
    assert r.last_cmd is first and r.last_frame_t == demo.t[0]  # nothing changed
    with pytest.raises(ConfigError, match="not 'keypoints'"):
        Retargeter(model, input="keypoints")


def test_a_pose_stream_is_causal(setup, streamed):
    """A later frame never changes an earlier command: the same clip with its second half
    moved elsewhere gives the same commands up to there, and other ones after."""
    from lpalfd.transfer.retarget import Retargeter

    *_, demo, model = setup
    _, cmds, _ = streamed
    frames = _pose_frames(demo)
    k = len(frames) // 2
    frames[k:, :3] += 0.02
    r = Retargeter(model)
    other = [r.step(f, t) for t, f in zip(demo.t, frames, strict=True)]
    for a, b in zip(cmds[:k], other[:k], strict=True):
        np.testing.assert_array_equal(a.q, b.q)
        assert a.estimated_error_rad == b.estimated_error_rad
    assert (
        np.abs(np.array([c.q for c in other[k + 5 :]]) - [c.q for c in cmds[k + 5 :]]).max() > 1e-3
    )


def test_a_pose_models_joints_frames_follow_the_teachers_hand(setup, streamed):
    """Teacher-joint frames (the 7 joints with the wrist): the target is the teacher's
    hand pose at them, so the commands are those of the hand pose frames it reaches."""
    from lpalfd.transfer.pose import teacher_pose_trajectory
    from lpalfd.transfer.retarget import Retargeter

    *_, demo, model = setup
    _, cmds, _ = streamed
    q_h = teacher_pose_trajectory(demo, model.teacher.load(), model.teacher_home)
    r = Retargeter(model, input="joints")
    got = [r.step(q, t) for t, q in zip(demo.t, q_h, strict=True)]
    late = slice(len(got) // 3, None)
    dq = np.abs(np.array([c.q for c in got]) - [c.q for c in cmds])[late].max()
    assert dq < 0.05, dq
    assert all(np.isfinite(c.estimated_error_rad) for c in got)


def test_stream_command_takes_a_pose_models_json_frames(setup, tmp_path, monkeypatch, capsys):
    import io
    import json

    from lpalfd.cli.main import main

    *_, demo, model = setup
    path = model.save(tmp_path / "pose.npz")
    frames = _pose_frames(demo)[:5]
    lines = [
        json.dumps({"t": float(t), "position": f[:3].tolist(), "orientation": f[3:].tolist()})
        for t, f in zip(demo.t[:5], frames, strict=True)
    ]
    lines.append(json.dumps({"t": 9.0, "position": frames[0, :3].tolist()}))  # no orientation
    monkeypatch.setattr("sys.stdin", io.StringIO("\n".join(lines) + "\n"))
    assert main(["stream", str(path), "--quiet"]) == 0
    out, err = capsys.readouterr()
    docs = [json.loads(line) for line in out.splitlines()]
    assert [d["status"] for d in docs] == ["ok"] * 5 + ["malformed"]
    assert "needs the hand's 'orientation'" in err and len(err.strip().splitlines()) == 1
    assert all(d["error_deg"] is not None and d["error_deg"] >= 0 for d in docs)
    assert list(docs[0]["positions"]) == list(model.order or model.joints)
    # CSV rows t,x,y,z,qx,qy,qz,qw (the header says they are a pose, not 7 joints), and a
    # replay of the same rows as a pose demonstration file: the same commands
    rows = np.column_stack([demo.t[:5], frames])
    header = "t,x,y,z,qx,qy,qz,qw"
    text = header + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows) + "\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    assert main(["stream", str(path), "--quiet"]) == 0
    csv_docs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    (tmp_path / "clip.csv").write_text(text)
    assert main(["stream", str(path), "--quiet", "--replay", str(tmp_path / "clip.csv"),
                 "--no-drop", "--speed", "20"]) == 0  # fmt: skip
    replayed = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    for a, b, c in zip(docs[:5], csv_docs, replayed, strict=True):
        assert a["positions"] == b["positions"] == c["positions"]
    # without a header, 7 numbers are a pose or the 7 teacher joints: said in one line
    monkeypatch.setattr("sys.stdin", io.StringIO(text.split("\n", 1)[1]))
    assert main(["stream", str(path), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert not out and "name the columns in a header line or give --input" in err


def test_the_streams_compiled_pose_ik_is_the_batched_one():
    """The one-target pose IK of a stream's teacher (compiled) takes the batched solver's
    steps: the same postures, and its frame chain is ``fk_pose_jac``'s."""
    from lpalfd.transfer.retarget import _OneRowArm

    h7 = pose_teacher(load_arm("human"))
    one = _OneRowArm(h7)
    assert one.pose_constants() is not None
    rng = np.random.default_rng(4)
    for _ in range(5):
        q0 = h7.clip(h7.home + 0.4 * rng.standard_normal(7))
        q_t = h7.clip(q0 + 0.1 * rng.standard_normal(7))
        p_t, r_t = h7.fk_pose(q_t)
        p0, r0 = one.fk_pose(q0)
        pb, rb = h7.fk_pose(q0)
        np.testing.assert_allclose(p0, pb, atol=1e-14)
        np.testing.assert_allclose(r0, rb, atol=1e-14)
        q, pos, rot, dp, ang = one.ik_pose(p_t, r_t, q0, tol=1e-6, max_iter=200, weight=0.1)
        ref = h7.ik_pose(p_t[None], r_t[None], q0[None], weight=0.1, tol=1e-6, max_iter=200)
        np.testing.assert_allclose(q, ref.q[0], atol=1e-9)
        assert np.hypot(dp, 0.1 * ang) <= 1e-6
        np.testing.assert_allclose(pos, h7.fk_pose(q)[0], atol=1e-12)
        np.testing.assert_allclose(rot, h7.fk_pose(q)[1], atol=1e-12)
