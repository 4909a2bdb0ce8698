"""A real robot's recording from the command line: the Franka Emika Panda ROS 1 bag.

``/work/shared/realdata/recorded_data.bag`` (see its SOURCES.md; never copied into the
repository) has ``/joint_states`` (sensor_msgs/JointState, 30 Hz, header stamps on
another clock: 203.6 s ahead of the bag's receive times) and the tool position
``/control_arm_node/tool/current_pose`` (an **unstamped** geometry_msgs/Pose, 25 Hz).
This runs what a user runs::

    lpalfd fit --robot-data recorded_data.bag --config robot.toml --demos demo.csv -o model.npz

with the pose topic in robot.toml's ``[babbling]`` and ``[posture_mapping] auto = true``
(7 arm joints from the 4 of the human model), and checks two numbers against pinocchio's
forward kinematics of ``panda_hand_tcp`` in ``panda_link0`` (example-robot-data's
panda.urdf; never seen by lpalfd):

1. the babbling read from the bag: the paired pose vs FK of its paired joints
   (``pairing = "nearest"`` and ``"previous"``);
2. the held-out error that ``fit`` prints (the learned forward model at the held-out
   predicted joints vs the measured positions) against pinocchio FK of the same
   predicted joints vs the same positions;
3. ``lpalfd transfer`` of a real take of people's motion (Bandai Namco "bye", right
   arm) as a keypoint CSV (``time``, ``Name_pos.x``; names by ``--keypoint``) and as the
   BVH it was exported from (names by ``--bvh-joint``): the two readers' projected
   wrist paths must agree (no refit; the model is the bag's). The robot's errors are
   large there: the bag is a lab exercise, not babbling, and the wave lies outside it;
4. the lag of the pose stream behind the joint stream (issue 24): by
   :func:`lpalfd.data.recording.estimate_lag` on the raw streams (not measurable: no
   clear minimum, 13 % of the joint box visited) and by the pinocchio oracle (best fixed
   lag 7.5 ms, RMS 21.7 -> 6.5 mm; sample-and-hold pairing, "previous", gives 0.21 mm);
5. the recorded tool **orientation** (issue 27: ``read_bag_babbling(...,
   orientation=True)``) against pinocchio's FK rotation of ``panda_hand_tcp`` at the
   paired joints: the angle of ``R_pin^T R_bag`` (median / p95 / max, degrees).

Usage::

    python bench/bench_franka_bag.py [--bag PATH] [--tolerance 0.04] [--orientation-only]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from lpalfd.cli.main import main
from lpalfd.data.rosbag import read_bag_babbling
from lpalfd.io.tables import write_csv
from lpalfd.kinematics.registry import load_arm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from public_arms import robots_dir

REALDATA = Path("/work/shared/realdata")
BAG = REALDATA / "recorded_data.bag"
BANDAI = {"shoulder": "UpperArm_R", "elbow": "LowerArm_R", "wrist": "Hand_R",
          "other_shoulder": "UpperArm_L"}  # fmt: skip
POSE_TOPIC = "/control_arm_node/tool/current_pose"
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
TOML = """\
[robot]
name = "panda"
joints = [{joints}]

[babbling]                 # the ROS bag's topics
pose_topic = "{pose_topic}"   # unstamped geometry_msgs/Pose: paired by receive time
tolerance = {tolerance}
pairing = "{pairing}"

[posture_mapping]
auto = true

[home]
human = [0.3, 0.2, -0.5, 1.2]
"""


class PinFK:
    """pinocchio FK of ``panda_hand_tcp`` in ``panda_link0`` (the fingers at 0)."""

    def __init__(self) -> None:
        import pinocchio as pin

        self.pin = pin
        urdf = robots_dir() / "panda_description/urdf/panda.urdf"
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId("panda_hand_tcp")
        self.idx = [self.model.joints[self.model.getJointId(j)].idx_q for j in JOINTS]

    def __call__(self, q: np.ndarray) -> np.ndarray:
        return self.pose(q)[0]

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool points (N, 3) and rotations (N, 3, 3)."""
        out, rot = np.empty((q.shape[0], 3)), np.empty((q.shape[0], 3, 3))
        cfg = self.pin.neutral(self.model)
        for i, row in enumerate(q):
            cfg[self.idx] = row
            self.pin.framesForwardKinematics(self.model, self.data, cfg)
            out[i] = self.data.oMf[self.frame].translation
            rot[i] = self.data.oMf[self.frame].rotation
        return out, rot


def demo_csv(path: Path) -> Path:
    """A 4 s wrist path of the human model: 15 cm sideways with a 5 cm arc (teacher frame)."""
    w = load_arm("human").fk(np.array([[0.3, 0.2, -0.5, 1.2]]))[0]
    t = np.linspace(0.0, 4.0, 200)
    pts = w + np.column_stack([0 * t, 0.15 * (t / 4 - 0.5), 0.05 * np.sin(np.pi * t / 4)])
    return write_csv(path, ["t", "x", "y", "z"], np.column_stack([t, pts]))


def stats_mm(err_m: np.ndarray) -> str:
    e = err_m * 1000
    return (
        f"median {np.median(e):.4f}, p95 {np.percentile(e, 95):.3f}, max {e.max():.3f}, "
        f"RMS {np.sqrt(np.mean(e**2)):.3f} mm; exact (< 0.01 mm) {np.mean(e < 0.01):.1%}"
    )


def fit_and_record(work: Path, bag: Path, pairing: str, tolerance: float) -> dict:
    """Run ``lpalfd fit`` in-process, recording the held-out fit's predictions."""
    import lpalfd.transfer.model as tm

    toml = TOML.format(
        joints=", ".join(f'"{j}"' for j in JOINTS),
        pose_topic=POSE_TOPIC,
        tolerance=tolerance,
        pairing=pairing,
    )
    (work / "robot.toml").write_text(toml)
    demo_csv(work / "demo.csv")
    rec: dict = {"fits": [], "predict": [], "clip": []}
    real_make, real_clip = tm.make_mapping, tm.robot_q_clip

    def make(*a, **k):
        lpa = real_make(*a, **k)
        fit, predict = lpa.fit, lpa.predict

        def fit_rec(src, tgt, *fa, **fk):
            rec["fits"].append((np.array(src), np.array(tgt)))
            return fit(src, tgt, *fa, **fk)

        def predict_rec(src, *pa, **pk):
            out = predict(src, *pa, **pk)
            rec["predict"].append((np.array(src), np.array(out)))
            return out

        lpa.fit, lpa.predict = fit_rec, predict_rec
        return lpa

    def clip(q, babbled):
        out = real_clip(q, babbled)
        rec["clip"].append(np.array(out))
        return out

    tm.make_mapping, tm.robot_q_clip = make, clip
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(
                ["fit", "--robot-data", str(bag), "--config", str(work / "robot.toml"),
                 "--demos", str(work / "demo.csv"), "-o", str(work / "model.npz"), "--quiet"]
            )  # fmt: skip
    finally:
        tm.make_mapping, tm.robot_q_clip = real_make, real_clip
    rec["stdout"], rec["stderr"], rec["code"] = out.getvalue(), err.getvalue(), code
    rec["model"] = work / "model.npz"
    return rec


def main_bench() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", type=Path, default=BAG)
    ap.add_argument("--tolerance", type=float, default=0.04)
    ap.add_argument("--orientation-only", action="store_true", help="step 5 only (no fits)")
    args = ap.parse_args()
    if not args.bag.is_file():
        print(f"skipped: {args.bag} not found")
        return 0
    fk = PinFK()
    if args.orientation_only:
        orientation(args.bag, fk, args.tolerance)
        return 0
    print(f"bag: {args.bag}; pose topic {POSE_TOPIC} (unstamped Pose); oracle: pinocchio FK")
    print("\n1. babbling read from the bag vs pinocchio FK of panda_hand_tcp at its joints")
    for pairing in ("nearest", "previous"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            q, x, _ = read_bag_babbling(
                args.bag, pose_topic=POSE_TOPIC, joints=JOINTS, tolerance=args.tolerance,
                pairing=pairing,
            )  # fmt: skip
        print(
            f"   pairing={pairing!r}: {q.shape[0]} pairs; {stats_mm(np.linalg.norm(fk(q) - x, axis=1))}"
        )
        for w in caught:
            print(f"     warning: {w.message}")
    print("\n2. lpalfd fit --robot-data <bag> --config robot.toml: printed held-out error vs")
    print("   pinocchio FK of the same predicted joints")
    keep = Path(tempfile.mkdtemp(prefix="franka_"))
    for pairing in ("nearest", "previous"):
        work = keep / pairing
        work.mkdir()
        rec = fit_and_record(work, args.bag, pairing, args.tolerance)
        if rec["code"] != 0:
            print(rec["stdout"], rec["stderr"])
            return 1
        line = next(ln for ln in rec["stdout"].splitlines() if ln.startswith("held-out"))
        printed = float(re.search(r"task-space RMS ([\d.]+) mm", line).group(1))
        # the held-out fit is the first; its predict call the first; the final fit (all
        # correspondences) gives the measured positions of the held-out rows
        src_test = rec["predict"][0][0]
        src_all, tgt_all = rec["fits"][-1]
        rows = {r.tobytes(): i for i, r in enumerate(src_all)}
        test = np.array([rows[r.tobytes()] for r in src_test])
        q_pred = rec["clip"][0]
        x_meas = tgt_all[test, len(JOINTS) :]
        pin_rms = float(np.sqrt(np.mean(np.sum((fk(q_pred) - x_meas) ** 2, axis=1)))) * 1000
        print(f"   pairing={pairing!r}: {line}")
        print(
            f"     pinocchio FK of the same {len(test)} predicted joints: task-space RMS "
            f"{pin_rms:.2f} mm (printed {printed:.2f} mm; difference {pin_rms - printed:+.2f} mm)"
        )
    print(f"   (robot.toml and model.npz of each run in {keep})")
    transfer_people(keep / "previous" / "model.npz")
    stream_lag(args.bag, fk)
    orientation(args.bag, fk, args.tolerance)
    return 0


def orientation(bag: Path, fk: PinFK, tolerance: float, step: str = "5") -> list[str]:
    """Step 5: the bag's tool orientation (read with ``orientation=True``) vs pinocchio's
    FK rotation of the paired joints, per pairing (the table's lines, printed)."""
    from lpalfd.taskspace.rotations import angle_between

    print(f"\n{step}. tool orientation read from the bag (orientation=True) vs pinocchio FK")
    lines = [
        "| pairing | pairs | angle median (deg) | p95 | max | < 0.01 deg | position median (mm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for pairing in ("nearest", "previous"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the unstamped pose's warning: printed in step 1
            q, x, rot, _ = read_bag_babbling(
                bag, pose_topic=POSE_TOPIC, joints=JOINTS, tolerance=tolerance,
                pairing=pairing, orientation=True,
            )  # fmt: skip
        pos, ref = fk.pose(q)
        deg = np.degrees(angle_between(ref, rot))
        mm = np.linalg.norm(pos - x, axis=1) * 1000
        lines.append(
            f"| {pairing} | {q.shape[0]} | {np.median(deg):.4f} | "
            f"{np.percentile(deg, 95):.4f} | {deg.max():.3f} | {np.mean(deg < 0.01):.1%} | "
            f"{np.median(mm):.4f} |"
        )
    print("\n".join(f"   {ln}" for ln in lines))
    return lines


def stream_lag(bag: Path, fk: PinFK) -> None:
    """Step 4: the lag of the pose stream behind the joint stream (issue 24), found by
    :func:`lpalfd.data.recording.estimate_lag` on the two raw streams (every joint message
    interpolated at the pose's receive time minus the lag) and, independently, by the
    pinocchio oracle (the lag minimising |FK(q(t - lag)) - x|)."""
    from rosbags.highlevel import AnyReader

    from lpalfd.data import rosbag as rb
    from lpalfd.data.recording import estimate_lag, repair

    print("\n4. lag of the pose stream behind the joint stream (bag receive times)")
    with AnyReader([bag], default_typestore=rb._typestore("ros2_humble")) as reader:
        _, qs, _, tj = rb._read_joints(reader, "/joint_states", JOINTS, bag)
        xs, _, tp, _ = rb._read_poses(reader, POSE_TOPIC, None, bag)
    o = np.argsort(tj, kind="stable")
    tj, qs = tj[o], qs[o]
    first = np.r_[True, np.diff(tj) > 0]  # one joint sample per receive time
    tj, qs = tj[first], qs[first]
    o = np.argsort(tp, kind="stable")
    tp, xs = tp[o], xs[o]
    firstp = np.r_[True, np.diff(tp) > 0]
    tp, xs = tp[firstp], xs[firstp]
    est = estimate_lag(tj, qs, xs, t_x=tp, max_lag=0.1)
    print(f"   joint stream {tj.size} messages ({1 / np.median(np.diff(tj)):.1f} Hz), pose "
          f"stream {tp.size} ({1 / np.median(np.diff(tp)):.1f} Hz), {tp[-1] - tp[0]:.1f} s")  # fmt: skip
    print(f"   estimate_lag: {est.lag_s * 1000:.1f} ms (measured: {est.measured}); blocked "
          f"held-out residual {est.residual_zero_m * 1000:.2f} mm at 0 -> "
          f"{est.residual_m * 1000:.2f} mm")  # fmt: skip
    for note in est.notes:
        print(f"     note: {note}")
    grid = np.linspace(-0.1, 0.1, 81)
    rms = []
    for lag in grid:
        q_at, keep = repair(tj, qs, lag, tp)
        rms.append(np.sqrt(np.mean(np.sum((fk(q_at[keep]) - xs[keep]) ** 2, axis=1))))
    i = int(np.argmin(rms))
    print(f"   pinocchio oracle: RMS |FK(q(t - lag)) - x| smallest at {grid[i] * 1000:.1f} ms "
          f"({rms[i] * 1000:.2f} mm; at 0: {rms[40] * 1000:.2f} mm)")  # fmt: skip


def transfer_people(model: Path) -> None:
    """Step 3: the Bandai take as keypoint CSV and as BVH, names from the flags."""
    import json

    csv, bvh = (
        REALDATA / "dataset-1_bye_normal_001_pos.csv",
        REALDATA / "dataset-1_bye_normal_001.bvh",
    )
    if not (csv.is_file() and bvh.is_file()):
        print("\n3. skipped: the Bandai Namco files are not there")
        return
    print("\n3. lpalfd transfer model.npz <Bandai take> --arm right (names by flags, no refit)")
    paths = []
    for path, flag, extra in ((csv, "--keypoint", ["--units", "cm"]), (bvh, "--bvh-joint", [])):
        out = model.with_name(f"{path.suffix[1:]}.json")
        flags = [a for r, n in BANDAI.items() for a in (flag, f"{r}={n}")]
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code = main(["transfer", str(model), str(path), "-o", str(out), "--quiet",
                         "--arm", "right", *extra, *flags])  # fmt: skip
        if code != 0:
            print(f"   {path.name}: exit {code}")
            return
        paths.append(np.asarray(json.loads(out.read_text())["demonstrations"][0]["demo_path"]))
        print(f"   {path.name}: {paths[-1].shape[0]} samples ({flag} ...)")
    d = np.linalg.norm(paths[0] - paths[1], axis=1).max() * 1000
    print(f"   projected wrist paths, CSV vs BVH reader: max difference {d:.4f} mm")


if __name__ == "__main__":
    raise SystemExit(main_bench())
