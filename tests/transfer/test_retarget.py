"""Live retargeting (issue 28): a model of the lanky test arm fitted through the CLI, a
clip replayed frame by frame through :class:`lpalfd.transfer.retarget.Retargeter`, and
checked against the offline transfer (``make_skill``) with the arm's URDF FK (the truth)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.cli.main import main
from lpalfd.exceptions import DataError
from lpalfd.io.tables import Demo
from lpalfd.kinematics.registry import load_arm
from lpalfd.kinematics.urdf import arm_from_urdf
from lpalfd.transfer import retarget
from lpalfd.transfer.model import TransferModel
from lpalfd.transfer.retarget import OneEuroFilter, Retargeter, _OneRowForward, _OneRowLPA
from lpalfd.transfer.skill import make_skill

DATA = Path(__file__).parents[1] / "fixtures"
LANKY = DATA / "lanky_arm.urdf"
VEL, ACC = 3.0, 20.0  # rad/s, rad/s^2: the S below is within them once under way
DT = 0.01


def _run(*args: object) -> int:
    return main([str(a) for a in args])


def _s_path(n: int = 200) -> np.ndarray:
    """A 0.2 m "S" around the human hand at home, at 100 Hz (2 s)."""
    human = load_arm("human")
    centre = human.fk(human.home[None, :])[0]
    s = np.linspace(0, 1, n)
    return centre + np.column_stack([0 * s, 0.06 * np.sin(2 * np.pi * s), 0.1 - 0.2 * s])


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    d = tmp_path_factory.mktemp("stream")
    text = (
        (DATA / "lanky.toml")
        .read_text()
        .replace(
            'joints = ["turn", "lift", "twist", "bend"]\n',
            f'joints = ["turn", "lift", "twist", "bend"]\nvelocity_limits = {VEL}\n'
            f"acceleration_limits = {ACC}\n",
        )
    )
    (d / "robot.toml").write_text(text)
    pts = _s_path()
    t = DT * np.arange(pts.shape[0])
    np.savetxt(d / "demo.csv", np.column_stack([t, pts]), delimiter=",", header="t,x,y,z",
               comments="")  # fmt: skip
    assert _run("simulate-babbling", "--urdf", LANKY, "--base", "base", "--tip", "tool",
                "--config", d / "robot.toml", "-n", 2000, "-o", d / "b.csv") == 0  # fmt: skip
    assert _run("fit", "--robot-data", d / "b.csv", "--config", d / "robot.toml", "--demos",
                d / "demo.csv", "-o", d / "m.npz", "--quiet") == 0  # fmt: skip
    model = TransferModel.load(d / "m.npz")
    skill = make_skill(model, [Demo("S", t, points=pts)], progress=False)
    truth = arm_from_urdf(LANKY.read_text(), "base", "tool")
    return model, skill.demonstrations[0], t, pts, truth, d


def _replay(r: Retargeter, t, frames):
    return [r.step(f, tt) for tt, f in zip(t, frames, strict=True)]


def _check_limits(cmds, vel=VEL, acc=ACC) -> None:
    """No velocity beyond the limit, no velocity change beyond acc * dt, no position step
    beyond what the velocity allows (commands in time order)."""
    q = np.array([c.q for c in cmds])
    qd = np.array([c.qd for c in cmds])
    t = np.array([c.t for c in cmds])
    assert np.all(np.diff(t) > 0)
    dt = np.diff(t)[:, None]
    assert np.abs(qd).max() <= vel * (1 + 1e-9)
    assert np.all(np.abs(np.diff(q, axis=0)) <= vel * dt * (1 + 1e-9) + 1e-12)
    # a step after a gap is computed over at most 1.5 frame periods
    assert np.all(np.abs(np.diff(qd, axis=0)) <= acc * np.minimum(dt, 1.5 * DT) * (1 + 1e-9) + 1e-9)


def test_one_row_paths_equal_the_batched_ones(fitted, monkeypatch):
    model, *_ = fitted
    teacher = model.teacher.load()
    rng = np.random.default_rng(0)
    q_h = teacher.clip(model.teacher_home + 0.2 * rng.standard_normal((5, 4)))
    rows = np.hstack([q_h, teacher.fk(q_h)])
    one = _OneRowLPA(model.lpa)
    assert np.allclose(np.array([one(r) for r in rows]), model.lpa.predict(rows), atol=1e-10)
    fwd = model.forward_model()
    fast = _OneRowForward(fwd)
    q = model.robot_home + 0.05 * rng.standard_normal((5, 4))
    x, jac, unc = fwd.predict(q)
    for i in range(5):
        xi, ji = fast(q[i])
        assert np.allclose(xi, x[i], atol=1e-12) and np.allclose(ji, jac[i], atol=1e-10)
        assert np.isclose(fast.predict(q[i])[1], unc[i], rtol=1e-6, atol=1e-15)
    # a model with an error floor (a recording's): the one-row estimate keeps it
    monkeypatch.setattr(fwd, "error_floor", 0.002)  # the model's is shared: restored
    floored = _OneRowForward(fwd)
    unc_f = fwd.predict(q)[2]
    assert np.all(unc_f >= 0.002)
    for i in range(5):
        assert np.isclose(floored.predict(q[i])[1], unc_f[i], rtol=1e-6, atol=1e-15)


@pytest.mark.parametrize("kind", ["position", "joints"])
def test_stream_follows_as_the_offline_transfer_after_the_first_second(fitted, kind):
    model, off, t, pts, truth, _ = fitted
    if kind == "position":
        frames = pts
        offline = off
    else:  # teacher joints: the offline transfer of the same joint clip
        teacher = model.teacher.load()
        frames = teacher.ik_trajectory(pts, model.teacher_home, tol=1e-6).q
        offline = make_skill(model, [Demo("J", t, joints=frames)], progress=False).demonstrations[0]
    r = Retargeter(model, input=kind)
    cmds = _replay(r, t, frames)
    q = np.array([c.q for c in cmds])
    target = offline.target_path
    e_stream = np.linalg.norm(truth.fk(q) - target, axis=1)
    e_off = np.linalg.norm(truth.fk(offline.joints) - target, axis=1)
    late = t >= 1.0
    worst = np.abs(e_stream[late] - e_off[late]).max()
    assert worst <= 1e-3, (worst, int(np.argmax(np.abs(e_stream - e_off) * late)))
    assert e_stream[late].max() < 1e-3  # and both well under a millimetre
    _check_limits(cmds)
    # the per-frame estimate follows the truth and flags nothing inside the babbling
    est = np.array([c.estimated_error_m for c in cmds])
    assert np.all(np.abs(est[late] - e_stream[late]) < 1e-3)
    assert all(c.reliable and c.status == "ok" for c in cmds)


def test_huge_limits_are_no_limits(fitted):
    model, _, t, pts, _, _ = fitted
    huge = {"velocity": dict.fromkeys(model.joints, 1e6),
            "acceleration": dict.fromkeys(model.joints, 1e9)}  # fmt: skip
    a = _replay(Retargeter(model, limits=huge), t, pts)
    b = _replay(Retargeter(model, limits={}), t, pts)
    assert np.allclose([c.q for c in a], [c.q for c in b], atol=1e-9)


def test_limits_hold_when_the_person_is_too_fast(fitted):
    model, off, t, pts, truth, _ = fitted
    vel, acc = 0.5, 2.0  # the S needs 0.8 rad/s and 4 rad/s^2
    lim = {"velocity": dict.fromkeys(model.joints, vel),
           "acceleration": dict.fromkeys(model.joints, acc)}  # fmt: skip
    r = Retargeter(model, limits=lim, start=model.robot_home)
    cmds = _replay(r, t, pts)
    _check_limits(cmds, vel, acc)
    assert sum(c.limited for c in cmds) > 10
    # the robot is behind, and the estimate says so
    q = np.array([c.q for c in cmds])
    true = np.linalg.norm(truth.fk(q) - off.target_path, axis=1)
    est = np.array([c.estimated_error_m for c in cmds])
    assert true.max() > 0.01 and np.allclose(est, true, atol=1e-3)


def test_a_gap_of_half_a_second_never_jumps(fitted):
    model, off, t, pts, truth, _ = fitted
    keep = (t < 0.7) | (t >= 1.2)
    # without commands in between: the first frame after the gap is flagged and the
    # step is at most 1.5 frame periods at the velocity limit; the robot then catches up
    r = Retargeter(model)
    cmds = _replay(r, t[keep], pts[keep])
    i = int(np.argmax(t[keep] >= 1.2))
    assert cmds[i].status == "gap" and cmds[i].limited
    step = np.abs(cmds[i].q - cmds[i - 1].q).max()
    assert step <= VEL * 1.5 * DT * (1 + 1e-9)
    q_true = np.linalg.norm(truth.fk(cmds[-1].q) - off.target_path[-1])
    assert q_true < 1e-3  # caught up by the end
    # with a command every 10 ms during the gap (missing): extrapolated for 0.1 s, then
    # braked to a stop and held; every step within the limits
    r = Retargeter(model)
    cmds = []
    for tt, p, k in zip(t, pts, keep, strict=True):
        cmds.append(r.step(p, tt) if k else r.missing(tt))
    gap = [c for c, k in zip(cmds, keep, strict=True) if not k]
    assert [c.status for c in gap[:10]] == ["extrapolated"] * 10
    assert {c.status for c in gap[10:]} == {"held"}
    assert np.abs(gap[-1].qd).max() < 1e-9  # stopped
    _check_limits(cmds)


def test_repeated_and_late_frames_hold_the_last_command(fitted):
    model, _, t, pts, _, _ = fitted
    r = Retargeter(model)
    _replay(r, t[:50], pts[:50])
    last = r.last_cmd
    again = r.step(pts[60], t[49])  # the same time stamp, whatever the data
    assert again.status == "repeated" and np.array_equal(again.q, last.q)
    late = r.step(pts[10], t[10])
    assert late.status == "late" and np.array_equal(late.q, last.q) and late.t == last.t
    # a frame older than a command sent for a missing frame is late too
    held = r.missing(t[49] + 0.02)
    assert held.status == "extrapolated"
    assert r.step(pts[50], t[49] + 0.01).status == "late"
    r = Retargeter(model)
    _replay(r, t[:50], pts[:50])
    r.step(pts[60], t[49])
    # the stream goes on as if neither had come
    ref = Retargeter(model)
    a = _replay(ref, t[:52], pts[:52])[-1]
    b = _replay(r, t[50:52], pts[50:52])[-1]
    assert np.allclose(a.q, b.q, atol=1e-12)


@pytest.mark.parametrize(
    "bad", [[np.nan, 0.0, 0.0], [0.1, 0.2], "x,y,z", None, [[1.0, 2.0, 3.0, 4.0]]]
)
def test_a_malformed_frame_is_one_line_and_changes_nothing(fitted, bad):
    model, _, t, pts, _, _ = fitted
    r = Retargeter(model)
    _replay(r, t[:30], pts[:30])
    with pytest.raises(DataError, match="malformed frame") as exc:
        r.step(bad, t[30])
    assert "\n" not in str(exc.value)
    with pytest.raises(DataError, match="malformed frame"):
        r.step(pts[30], float("nan"))
    b = _replay(r, t[30:33], pts[30:33])[-1]
    a = _replay(Retargeter(model), t[:33], pts[:33])[-1]
    assert np.allclose(a.q, b.q, atol=1e-12)


def test_keypoint_frames_give_the_joint_frames_commands(fitted):
    from lpalfd.data.skeleton import synthetic_skeleton

    model, _, t, pts, _, _ = fitted
    teacher = model.teacher.load()
    q_h = teacher.ik_trajectory(pts[:40], model.teacher_home, tol=1e-6).q
    kp = synthetic_skeleton(q_h, arm="right")
    frames = [{role: v[i] for role, v in kp.items()} for i in range(40)]
    a = _replay(Retargeter(model, input="keypoints", arm="right"), t[:40], frames)
    b = _replay(Retargeter(model, input="joints"), t[:40], q_h)
    assert np.allclose([c.q for c in a], [c.q for c in b], atol=1e-7)
    with pytest.raises(DataError, match="missing keypoint"):
        Retargeter(model, input="keypoints").step({"shoulder": [0, 0, 0]}, 0.0)


def test_outside_the_babbled_region_is_flagged(fitted):
    model, _, t, pts, truth, _ = fitted
    far = pts[:30] + np.array([0.0, 0.3, 0.0])  # beside the babbled workspace
    cmds = _replay(Retargeter(model, start=model.robot_home), t[:30], far)
    _check_limits(cmds)  # the joints run into their babbled ranges: braked in time
    c = cmds[-1]
    assert not c.reliable  # the LPA's posture left the babbled ranges
    true = np.linalg.norm(truth.fk(c.q) - c.target)
    assert true > 0.01 and abs(c.estimated_error_m - true) < 1e-3  # and says how far
    inside = _replay(Retargeter(model), t[:30], pts[:30])[-1]
    assert inside.reliable


def _spy_descents(r: Retargeter, monkeypatch) -> list[str]:
    """Record each refinement descent of ``r``: ``"warm"`` when it starts at the LPA's
    posture plus the previous correction, ``"near"`` at the babbled posture whose hand is
    nearest the target, ``"prev"`` at the previous frame's posture, ``"ik"`` plain IK."""
    starts: list[str] = []
    real = r._descend
    babbled = r.forward.q_

    def spy(q_lpa, y, corr, *, ik=False):
        start = q_lpa + corr
        if ik:  # plain IK: from the previous posture, or on from the best result
            starts.append("ik")
        elif corr is r.correction:
            starts.append("warm")
        elif np.any(np.all(np.isclose(babbled, start, rtol=0, atol=1e-12), axis=1)):
            starts.append("near")
        else:
            starts.append("prev")
        return real(q_lpa, y, corr, ik=ik)

    monkeypatch.setattr(r, "_descend", spy)
    return starts


def test_a_missed_target_is_also_tried_from_the_nearest_babbled_posture(fitted, monkeypatch):
    model, _, t, pts, _, _ = fitted
    r = Retargeter(model, limits={})
    starts = _spy_descents(r, monkeypatch)
    evals = []
    fk = r._fk_jac
    fk.kernels = None  # the numpy descent, whose evaluations can be counted here
    monkeypatch.setattr(r, "_fk_jac", lambda q: (evals.append(1), fk(q))[1])
    monkeypatch.setattr(r._fk_jac, "predict", fk.predict, raising=False)
    monkeypatch.setattr(r._fk_jac, "point", lambda q: r._fk_jac(q)[0], raising=False)
    monkeypatch.setattr(r._fk_jac, "kernels", None, raising=False)
    far = pts[:9] + np.array([0.0, 0.0, 1.0])  # a metre above the S: out of reach
    per_frame = []
    cmds = []
    for tt, f in zip(t[:9], far, strict=True):
        n0 = len(evals)
        cmds.append(r.step(f, tt))
        per_frame.append(len(evals) - n0)
    assert starts.count("warm") == 9  # the warm start every frame
    # and the nearest babbled posture on every missed frame
    assert starts.count("near") == 9
    assert all(c.estimated_error_m > 0.1 for c in cmds)  # honest: far from the target
    # the budget bounds a frame's evaluations (+1: the check of the LPA's posture)
    assert max(per_frame) <= retarget.MAX_EVALS + 1 + retarget.BRANCH_EVALS
    assert [c.info["model_evals"] for c in cmds] == per_frame  # the cost, reported
    # the compiled descent spends the same evaluations and gives the same commands
    rc = Retargeter(model, limits={})
    assert rc._fk_jac is not None and rc._fk_jac.kernels is not None
    cc = [rc.step(f, tt) for tt, f in zip(t[:9], far, strict=True)]
    assert [c.info["model_evals"] for c in cc] == per_frame
    np.testing.assert_allclose([c.q for c in cc], [c.q for c in cmds], rtol=0, atol=1e-9)
    # a reached target needs no other start
    r2 = Retargeter(model, limits={})
    starts2 = _spy_descents(r2, monkeypatch)
    _replay(r2, t[:40], pts[:40])
    assert starts2 == ["warm"] * 40


@settings(max_examples=30, deadline=None)
@given(st.floats(0.2, 5.0), st.floats(10.0, 1000.0), st.floats(-2.0, 2.0), st.floats(0.001, 0.05))
def test_one_euro_filter_lag_is_bounded(min_cutoff, beta, speed, dt):
    f = OneEuroFilter(min_cutoff=min_cutoff, beta=beta)
    x = np.array([0.3])
    assert f(x, 0.0)[0] == 0.3  # the first sample passes as it is
    for _ in range(5):
        assert f(x, dt)[0] == pytest.approx(0.3)  # a still signal stays still
    y = None
    for k in range(1, 400):
        y = f(x + speed * k * dt, dt)[0]
    lag = abs(0.3 + speed * 399 * dt - y)
    assert lag <= 1.0 / (2 * np.pi * beta) + 1e-9 or lag <= abs(speed) * 1.0 / (
        2 * np.pi * min_cutoff
    )


# ------------------------------------------------------------------ the command line
def _stream(monkeypatch, capsys, lines, *args):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("".join(lines)))
    code = main(["stream", *map(str, args)])
    out, err = capsys.readouterr()
    return code, [json.loads(x) for x in out.splitlines()], err


def test_stream_command_reads_csv_rows_and_json_lines(fitted, monkeypatch, capsys):
    model, _, t, pts, _, d = fitted
    rows = ["t,x,y,z\n"] + [f"{tt},{p[0]},{p[1]},{p[2]}\n" for tt, p in zip(t, pts, strict=True)]
    rows.insert(60, "0.595,oops,1,2\n")  # a malformed row
    code, cmds, err = _stream(monkeypatch, capsys, rows, d / "m.npz")
    assert code == 0
    assert "line 61" in err and "warning" in err and err.count("\n") == 2  # + the summary
    assert len(cmds) == t.size + 1 and cmds[59]["status"] == "malformed"
    assert list(cmds[0]["positions"]) == model.order
    ref = _replay(Retargeter(model), t, pts)
    got = [c for c in cmds if c["status"] != "malformed"]
    q = np.array([[c["positions"][j] for j in model.joints] for c in got])
    # the malformed row's hold changes the next few commands within the limits only
    assert np.allclose(q[:59], [c.q for c in ref[:59]], atol=1e-8)
    assert np.abs(q[-1] - ref[-1].q).max() < 1e-6
    js = [
        json.dumps({"t": tt, "position": p.tolist()}) + "\n" for tt, p in zip(t, pts, strict=True)
    ]
    code, cmds_j, _ = _stream(monkeypatch, capsys, js, d / "m.npz", "--format", "json")
    assert code == 0 and len(cmds_j) == t.size
    assert all(c["reliable"] and c["error_mm"] < 1 for c in cmds_j[100:])


def test_stream_replay_and_ctrl_c(fitted, monkeypatch, capsys):
    model, _, t, pts, _, d = fitted
    code, cmds, err = _stream(monkeypatch, capsys, [], d / "m.npz", "--replay", d / "demo.csv",
                              "--speed", 4, "--no-drop")  # fmt: skip
    assert code == 0 and len(cmds) == t.size and "0 frames dropped" in err
    ref = _replay(Retargeter(model), t, pts)
    assert np.allclose([[c["positions"][j] for j in model.joints] for c in cmds],
                       [c.q for c in ref], atol=1e-8)  # fmt: skip

    class Interrupted:
        def __init__(self):
            self.lines = iter(
                [f"{tt},{p[0]},{p[1]},{p[2]}\n" for tt, p in zip(t[:20], pts[:20], strict=True)]
            )

        def __iter__(self):
            return self

        def __next__(self):
            try:
                return next(self.lines)
            except StopIteration:
                raise KeyboardInterrupt from None

    monkeypatch.setattr("sys.stdin", Interrupted())
    code = main(["stream", str(d / "m.npz")])
    out, err = capsys.readouterr()
    assert code == 130 and "stopped (Ctrl-C)" in err and "20 commands" in err
    assert len([json.loads(x) for x in out.splitlines()]) == 20  # every line complete


def test_udp_lines_and_a_late_header_is_malformed():
    import socket
    import threading

    from lpalfd.cli.stream import _lines_udp, _Parser

    port = 20000 + np.random.default_rng().integers(0, 20000)
    lines = _lines_udp(int(port))

    def send():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(50):  # until the generator listens
            s.sendto(b"0.0,0.1,0.2,0.3\n0.01,0.1,0.2,0.3\n", ("127.0.0.1", int(port)))
            if done.wait(0.05):
                break

    done = threading.Event()
    threading.Thread(target=send, daemon=True).start()
    got = [next(lines), next(lines)]
    done.set()
    lines.close()
    assert got == ["0.0,0.1,0.2,0.3", "0.01,0.1,0.2,0.3"]
    parser = _Parser(None, ["a", "b", "c", "d"])
    frame, t = parser.parse(got[0])
    assert t == 0.0 and parser.kind == "position" and np.allclose(frame, [0.1, 0.2, 0.3])
    with pytest.raises(DataError, match="not a number"):
        parser.parse("garbage")


def test_hold_rate_writes_commands_while_no_frame_comes(fitted):
    """A live stream that stops: with --hold-rate the command line keeps writing
    commands (extrapolated, then held at rest) until the input ends."""
    import subprocess
    import sys
    import time

    model, _, t, pts, _, d = fitted
    env = {"PYTHONPATH": str(Path(__file__).parents[2] / "src"), "PATH": "/usr/bin:/bin"}
    p = subprocess.Popen(
        [sys.executable, "-m", "lpalfd.cli.main", "stream", str(d / "m.npz"), "--hold-rate", "50"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    assert p.stdin is not None
    for tt, q in zip(t[:30], pts[:30], strict=True):
        p.stdin.write(f"{tt},{q[0]},{q[1]},{q[2]}\n")
    p.stdin.flush()
    assert p.stdout is not None
    first = [p.stdout.readline() for _ in range(30)]  # the frames' commands (after start-up)
    time.sleep(0.8)  # silence: about 40 hold periods
    out, err = p.communicate(input="", timeout=60)  # then the input ends
    out = "".join(first) + out
    assert p.returncode == 0, err
    cmds = [json.loads(x) for x in out.splitlines()]
    status = [c["status"] for c in cmds]
    assert status[:30] == ["ok"] * 30 and "extrapolated" in status and status[-1] == "held"
    times = [c["t"] for c in cmds]
    assert all(b > a for a, b in itertools.pairwise(times))
    q = np.array([[c["positions"][j] for j in model.joints] for c in cmds])
    assert np.abs(np.diff(q, axis=0)).max() <= VEL * 1.5 * 0.02 + 1e-9  # never a jump


@pytest.mark.parametrize("n", [1, 4, 7])
def test_the_compiled_revolute_basis_is_trig_features(n):
    from lpalfd.kinematics.learned import trig_features
    from lpalfd.transfer import _retarget_kernels as k

    rng = np.random.default_rng(n)
    centre, coef = rng.normal(size=n), rng.normal(size=(3**n, 5))
    buf, out = np.empty((n + 1, 3**n)), np.empty((n + 1, 5))
    for q in rng.uniform(-3, 3, size=(4, n)):
        feats, d = trig_features(q[None], centre, jacobian=True)
        k.trig_rows(q, centre, coef, buf, out, True)
        np.testing.assert_allclose(out[0], feats[0] @ coef, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out[1:], d[0] @ coef, rtol=1e-12, atol=1e-12)
        k.trig_rows(q, centre, coef, buf, out, False)
        np.testing.assert_allclose(buf[0], feats[0], rtol=1e-13, atol=1e-15)
        # the contraction without the features (the descent's)
        work, out2 = np.empty((n + 1, 3 ** (n - 1), 5)), np.empty((n + 1, 5))
        k.trig_fk_jac(q, centre, coef, work, out2)
        np.testing.assert_allclose(out2[0], feats[0] @ coef, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out2[1:], d[0] @ coef, rtol=1e-12, atol=1e-12)


def test_the_compiled_descent_gives_the_numpy_commands(fitted):
    """The S in reach and a stretch out of reach (a joint against its range limit), with
    limits: the compiled descent (_retarget_kernels) and the numpy one agree."""
    model, _, t, pts, _, _ = fitted
    frames = np.vstack([pts[:60], pts[60:90] + np.array([0.0, 0.3, 0.5])])
    runs = []
    for compiled in (True, False):
        r = Retargeter(model)
        assert r._fk_jac is not None and r._fk_jac.kernels is not None
        if not compiled:
            r._fk_jac.kernels = None
        runs.append(_replay(r, t[:90], frames))
    a, b = runs
    assert any(c.info["model_evals"] > 10 for c in a)  # the far frames work hard
    assert [c.info["model_evals"] for c in a] == [c.info["model_evals"] for c in b]
    np.testing.assert_allclose([c.q for c in a], [c.q for c in b], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        [c.estimated_error_m for c in a], [c.estimated_error_m for c in b], rtol=1e-9
    )


@pytest.mark.parametrize("ridge", [False, True])
def test_the_amortised_leverage_is_the_exact_one_of_a_past_posture(fitted, monkeypatch, ridge):
    """Above _LEV_EXACT_MAX basis terms (7 joints) the leverage is summed over
    _LEV_CHUNKS frames: each value is the exact leverage of a posture at most two chunks
    back (the first frame's whole)."""
    model, *_ = fitted
    fwd = model.forward_model()
    if ridge:  # the 7-joint fit's form: W = diag(sqrt w) V^T
        s_, v = np.linalg.eigh(np.linalg.inv(fwd._ginv))
        monkeypatch.setattr(fwd, "_eigv", v, raising=False)
        monkeypatch.setattr(fwd, "_levw", (1.0 / s_)[:, None], raising=False)
    exact = _OneRowForward(fwd)
    rng = np.random.default_rng(3)
    qs = model.robot_home + 0.3 * rng.standard_normal((3 * retarget._LEV_CHUNKS + 1, 4))
    truth = [exact.predict(q)[1] for q in qs]
    monkeypatch.setattr(retarget, "_LEV_EXACT_MAX", 0)
    amort = _OneRowForward(fwd)
    got = [amort.predict(q)[1] for q in qs]
    k = retarget._LEV_CHUNKS
    assert got[0] == pytest.approx(truth[0], rel=1e-9)  # the first frame whole
    # then posture 1's leverage, complete after frames 1..k; posture k + 1's after 2k
    assert got[1:k] == pytest.approx([truth[0]] * (k - 1), rel=1e-9)
    assert got[k : 2 * k] == pytest.approx([truth[1]] * k, rel=1e-9)
    assert got[2 * k : 3 * k] == pytest.approx([truth[k + 1]] * k, rel=1e-9)
    assert len(set(np.round(truth, 15))) > 3  # the postures' leverages differ


def test_a_branch_change_only_where_it_gains_more_than_the_reach_tolerance(fitted):
    """_pick: the descent that follows on from the previous posture is kept unless a
    jumping one misses by more than the reach tolerance less (the offline
    continuity_repair's rule); without a previous posture, the closest."""
    model, *_ = fitted
    r = Retargeter(model, limits={})
    q0 = model.robot_home.copy()
    on, jump = q0 + 0.01, q0 + np.array([2.0, 0.0, 0.0, 0.0])
    assert r._pick([(on, 1.0), (jump, 0.0)])[0] is jump  # no previous posture: the closest
    r.q_des = q0
    r._steps.extend([0.01] * 10)  # the jump size: max(10 x 0.01, JUMP_MIN_RAD) = 0.2 rad
    assert r._jump_limit() == pytest.approx(retarget.JUMP_MIN_RAD)
    tol = retarget.DEFAULT_REACH_TOL
    assert r._pick([(jump, 0.0), (on, (0.9 * tol) ** 2)])[0] is on
    assert r._pick([(jump, (5 * tol) ** 2), (on, (5.9 * tol) ** 2)])[0] is on  # out of reach
    assert r._pick([(jump, (5 * tol) ** 2), (on, (6.1 * tol) ** 2)])[0] is jump
    assert r._pick([(on, (2 * tol) ** 2), (jump, (1.5 * tol) ** 2)])[0] is on


def test_a_branch_change_is_taken_only_within_the_limits(fitted):
    """_within_limits: a posture 2 rad away this step is beyond 3 rad/s at 100 Hz, one a
    step within them is not; without limits any posture is."""
    model, _, t, pts, _, _ = fitted
    still = np.repeat(pts[:1], 5, axis=0)  # the person still: the robot at rest
    r = Retargeter(model)
    for tt, f in zip(t[:5], still, strict=True):
        r.step(f, tt)
    assert r.last_cmd is not None and not r.last_cmd.limited
    assert np.abs(r.last_cmd.qd).max() < 1e-2
    near = r.last_cmd.q + 1e-4  # 0.01 rad/s from (nearly) rest: within the limits
    far = r.last_cmd.q + np.array([2.0, 0.0, 0.0, 0.0])
    assert r._within_limits(near, t[5], DT)
    assert not r._within_limits(far, t[5], DT)
    free = Retargeter(model, limits={})
    for tt, f in zip(t[:5], still, strict=True):
        free.step(f, tt)
    assert free._within_limits(far, t[5], DT)


def test_a_jump_of_the_lpa_is_not_followed_where_the_previous_posture_reaches(fitted):
    """The LPA's posture jumps (1.5 rad on two joints) at a target the previous posture
    reaches: plain IK from the previous posture runs and its continuous solution is
    kept (the causal continuity repair), not the jumped warm start's."""
    model, _, t, pts, _, _ = fitted
    r = Retargeter(model, limits={})
    _replay(r, t[:30], pts[:30])
    assert r.q_des is not None and r._fk_jac is not None
    y = r._fk_jac.point(r.q_des)  # reached exactly at the previous posture
    calls = []
    real = r._descend

    def spy(q_lpa, y, corr, *, ik=False):
        calls.append(ik)
        return real(q_lpa, y, corr, ik=ik)

    r._descend = spy
    q_lpa = np.clip(r.q_des + np.array([1.5, -1.5, 0.0, 0.0]), r.lower, r.upper)
    r.correction = np.zeros(4)
    q = r._refine(q_lpa, y)
    assert calls[:2] == [False, True]  # the warm start, then IK from the previous posture
    assert np.abs(q - r.q_des).max() < 1e-3  # the continuous solution kept
    assert r._miss < 1e-6
