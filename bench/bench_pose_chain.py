"""Issue 27's "Done means" for the pose chain, measured: a 7-joint arm follows the hand's
pose.

For each arm (Panda, xArm7 from example-robot-data through ``bench/public_arms.py``, every
joint of the chain active) and babbling size N:

1. babbling: N postures uniform in ``home +- --spread`` rad (within the limits; home =
   ``f_post`` of the human home, the wrist joints in the middle of their ranges), their
   tool frames by **pinocchio** FK (position and orientation of the tip link);
2. a demonstration: the 7-joint human arm's hand moving about its home while it turns
   (forearm roll and wrist flexion), ``T`` = 200 samples; its size (largest extent, m)
   and turn (largest angle between two of its orientations) are printed;
3. ``fit_transfer_model`` (``[fit] task = "pose"``, the tool's orientations) and
   ``make_skill``, the skill rolled out (:meth:`Skill.rollout`);
4. checked by pinocchio FK of the rolled-out joints against the skill's target (the
   demonstration located by ``T_R^H`` and the tool offset): ``mm`` / ``deg`` mean and
   max; ``est`` the chain's estimate of the rollout (``rollout_estimate``, from the
   babbling alone); ``ok``: rollout <= 0.5 mm and <= 1 deg mean, <= 3 deg max, the
   estimate within 30 % (or 0.5 mm / 0.5 deg) of the truth;
5. the same demonstration position-only (``task = "position"``, the same 7-joint
   babbling): ``pos-only mm``;
6. times: ``fit`` and ``transfer`` (s) of the pose chain, the position-only chain, and
   today's 4-joint position chain (the spec's 4 joints babbled, the others held; the
   same N and demonstration points), the pose fit's and the pose fit and transfer's
   ratio to the 4-joint fit (and to its fit and transfer), and the LPA's predict
   throughput (samples/s, 10,000 samples) and peak memory of the pose and the 4-joint
   LPA.

Usage::

    python bench/bench_pose_chain.py                          # panda, xarm7; N = 5000, 20000
    python bench/bench_pose_chain.py --arms panda --n 5000 --spread 0.6
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tracemalloc
import warnings
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_real_clips import _BANDAI_R, CLIPS, DEFAULT_REALDATA
from lpalfd.correspondence.pose import pose_teacher
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.io.tables import Demo
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace.rotations import angle_between
from lpalfd.transfer.model import fit_transfer_model
from lpalfd.transfer.settings import TransferSettings
from lpalfd.transfer.skill import make_skill, rollout_estimate
from public_arms import ARMS, HUMAN_HOME

T = 200
DT = 0.01


class PinArm:
    """The full chain of a public arm: lpalfd's Arm (for the limits) and pinocchio's FK."""

    def __init__(self, name: str) -> None:
        import pinocchio as pin

        self.spec = spec = ARMS[name]
        self.arm = load_arm(spec.path, base_link=spec.base_link, tip_link=spec.tip_link, name=name)
        self.model = pin.buildModelFromUrdf(spec.path)
        self.data = self.model.createData()
        self.base = self.model.getFrameId(spec.base_link)
        self.tip = self.model.getFrameId(spec.tip_link)
        self.ids = [self.model.getJointId(j) for j in self.arm.joint_names]

    def fk_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import pinocchio as pin

        pos, rot = np.empty((len(q), 3)), np.empty((len(q), 3, 3))
        for i, qi in enumerate(q):
            cfg = pin.neutral(self.model)
            for c, jid in enumerate(self.ids):
                j = self.model.joints[jid]
                if j.nq == 1:
                    cfg[j.idx_q] = qi[c]
                else:  # continuous joint
                    cfg[j.idx_q], cfg[j.idx_q + 1] = np.cos(qi[c]), np.sin(qi[c])
            pin.framesForwardKinematics(self.model, self.data, cfg)
            b, t = self.data.oMf[self.base], self.data.oMf[self.tip]
            pos[i] = b.rotation.T @ (t.translation - b.translation)
            rot[i] = b.rotation.T @ t.rotation
        return pos, rot

    def mapping(self) -> PostureMapping:
        """The spec's 4-joint human mapping; the other joints held mid-range."""
        names = list(self.arm.joint_names)
        n = len(names)
        perm, signs = [-1] * n, [0.0] * n
        offs = list(0.5 * (self.arm.lower + self.arm.upper))
        for i, j in enumerate(self.spec.active_joints):
            c = names.index(j)
            perm[c], signs[c], offs[c] = (
                self.spec.permutation[i],
                self.spec.signs[i],
                self.spec.offsets[i],
            )
        return PostureMapping.from_permutation(perm, signs, offs, n_source=4)


def demonstration(scale: float, turn: float) -> Demo:
    """The human hand about its home, turning by ``turn`` x (forearm roll, wrist flex)."""
    h7 = pose_teacher(load_arm("human"))
    s = np.linspace(0.0, 1.0, T)
    qh = np.tile(h7.home, (T, 1))
    qh[:, 0] += scale * 0.25 * np.sin(2 * np.pi * s)
    qh[:, 1] += scale * 0.2 * (s - 0.5)
    qh[:, 3] += scale * 0.2 * np.sin(np.pi * s)
    qh[:, 4] += turn * 0.6 * (s - 0.5)
    qh[:, 5] += turn * 0.9 * (s - 0.5)
    p, r = h7.fk_pose(qh)
    return Demo(name="turn", t=np.arange(T) * DT, points=p, orientations=r)


BANDAI = os.path.join(DEFAULT_REALDATA, CLIPS["bandai_bvh"].file)


def bandai_demo(path: str = BANDAI) -> tuple[Demo, np.ndarray]:
    """The Bandai Namco actor's wave (right arm, ../shared/realdata) with the hand's
    orientation: its BVH hand frames (bvhio's, as lpalfd.data.mocap.bvh_keypoints reads
    them) through :func:`lpalfd.data.skeleton.hand_pose_demo`; and the clip's median
    4-joint human posture (the babbling's centre)."""
    from lpalfd.data.mocap import bvh_keypoints
    from lpalfd.data.skeleton import hand_pose_demo, project_skeleton

    t, points, frames = bvh_keypoints(path, arm="right", joints=_BANDAI_R, rotations=True)
    proj = project_skeleton(t, points, arm="right", units="cm", source=path)
    demo = hand_pose_demo(proj, points, frames["wrist"], name="bandai_wave")
    return demo, np.median(proj.joints, axis=0)


def _size_turn(demo: Demo) -> tuple[float, float]:
    r = demo.orientations
    n = len(r)
    ang = max(float(angle_between(r[i : i + 1].repeat(n, 0), r).max()) for i in range(0, n, 5))
    return float(np.ptp(demo.points, axis=0).max()), float(np.rad2deg(ang))


def _chain(
    q, x, rot, demo, joints, mapping, home, task, oracle, plan=0, t_home=None, rounds=1
) -> dict[str, Any]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0, c0 = time.perf_counter(), time.process_time()
        model = fit_transfer_model(
            q, x, [demo], joints=joints, mapping=mapping, robot_home=home, teacher_home=t_home,
            settings=TransferSettings(task=task), progress=False, babble_rotations=rot,
        )  # fmt: skip
        t_fit, c_fit = time.perf_counter() - t0, time.process_time() - c0
        for r in range(rounds if plan else 0):
            # a planned round (lpalfd plan-babbling's API), fitted with the ones before
            from lpalfd.transfer.planning import plan_babbling

            q2 = plan_babbling(model, [demo], plan, random_state=r).q
            x2, r2 = oracle(q2)
            q, x = np.vstack([q, q2]), np.vstack([x, x2])
            rot = None if rot is None else np.concatenate([rot, r2])
            model = fit_transfer_model(
                q, x, [demo], joints=joints, mapping=mapping, robot_home=home, teacher_home=t_home,
                settings=TransferSettings(task=task), progress=False, babble_rotations=rot,
            )  # fmt: skip
        t0, c0 = time.perf_counter(), time.process_time()
        skill = make_skill(model, [demo], progress=False)
        t_tr, c_tr = time.perf_counter() - t0, time.process_time() - c0
        _, q_roll = skill.rollout(duration=float(demo.t[-1] - demo.t[0]), dt=float(demo.dt))
        est = rollout_estimate(skill, model, q_roll)
    sd = skill.demonstrations[0]
    n = min(len(q_roll), len(sd.t))
    pos, r = oracle(q_roll[:n])
    tgt = np.column_stack(
        [np.interp(np.linspace(0, 1, n), np.linspace(0, 1, len(sd.t)), sd.target_path[:, i])
         for i in range(3)]
    )  # fmt: skip
    mm = 1000 * np.linalg.norm(pos - tgt, axis=1)
    out = {"fit": t_fit, "transfer": t_tr, "fit_cpu": c_fit, "transfer_cpu": c_tr, "mm": mm.mean(), "mm_max": mm.max(),
           "est_mm": 1000 * est.mean_m, "model": model, "n_used": model.summary["n_used"]}  # fmt: skip
    if task == "pose":
        tr = np.asarray(sd.extra["target_rotations"])[:n] if n == len(sd.t) else None
        if tr is None:  # the rollout's length differs: nearest sample in normalised time
            idx = np.round(np.linspace(0, len(sd.t) - 1, n)).astype(int)
            tr = np.asarray(sd.extra["target_rotations"])[idx]
        deg = np.rad2deg(angle_between(r, tr))
        out |= {"deg": deg.mean(), "deg_max": deg.max(), "est_deg": np.rad2deg(est.mean_rad),
                "size": model.summary["alignment"].get("size", {}).get("factor")}  # fmt: skip
    return out


def _lpa_predict(model: Any, demo: Demo, rng: np.random.Generator) -> tuple[float, float]:
    """The LPA's predict throughput (samples/s) and peak memory (MB, tracemalloc) on 10,000
    teacher samples about the demonstration's (its source vectors, jittered)."""
    from lpalfd.transfer.model import teacher_trajectory
    from lpalfd.transfer.pose import SPACE, teacher_pose_trajectory

    teacher = model.teacher.load()
    if model.task == "pose":
        q_h = teacher_pose_trajectory(demo, teacher, model.teacher_home)
        src = SPACE.join(q_h, SPACE.from_frames(*teacher.fk_pose(q_h)))
    else:
        q_h = teacher_trajectory(demo, teacher, model.teacher_home)
        src = np.hstack([q_h, teacher.fk(q_h)])
    x = src[rng.integers(0, len(src), 10_000)] + rng.normal(scale=1e-3, size=(10_000, src.shape[1]))
    model.lpa.predict(x[:100])  # compiled kernels warmed up
    tracemalloc.start()
    t0 = time.perf_counter()
    model.lpa.predict(x)
    dt = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return 10_000 / dt, peak / 1e6


def _ok(est: float, true: float, floor: float) -> bool:
    return abs(est - true) <= max(0.3 * true, floor)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--arms", nargs="+", default=["panda", "xarm7"])
    p.add_argument("--n", nargs="+", type=int, default=[5000, 20000])
    p.add_argument("--spread", type=float, default=0.9)
    p.add_argument("--scale", type=float, default=0.67, help="the demonstration's motion")
    p.add_argument("--turn", type=float, default=0.95, help="the demonstration's turn")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-4joint", action="store_true", help="skip the 4-joint timing peer")
    p.add_argument("--plan", type=int, default=0, help="a planned round of this many postures")
    p.add_argument("--rounds", type=int, default=1, help="planned rounds (with --plan)")
    p.add_argument(
        "--clip", action="store_true",
        help="the Bandai Namco wave (../shared/realdata) with its hand frames instead of the "
        "synthetic turn; babbled around the clip's median posture",
    )  # fmt: skip
    p.add_argument(
        "--noise", type=float, default=0.0, help="position noise std of the babbling (m)"
    )
    p.add_argument(
        "--noise-deg", type=float, default=0.0, help="orientation noise of the babbling (deg)"
    )
    args = p.parse_args(argv)
    demo = demonstration(args.scale, args.turn)
    centre = HUMAN_HOME
    if args.clip:
        demo, centre = bandai_demo()
    size, turn = _size_turn(demo)
    print(f"demonstration {demo.name!r}: {len(demo.t)} samples, {size:.3f} m largest extent, hand turns {turn:.1f} deg; "
          f"babbling home +- {args.spread} rad, pinocchio FK; noise {args.noise * 1000:g} mm, "
          f"{args.noise_deg:g} deg; planned rounds {args.rounds if args.plan else 0} x {args.plan}; seed {args.seed}\n")  # fmt: skip
    rows = []
    for name in args.arms:
        pa = PinArm(name)
        mapping = pa.mapping()
        home = pa.arm.clip(mapping.forward(centre[None]))[0]
        joints = list(pa.arm.joint_names)
        for n in args.n:
            rng = np.random.default_rng(args.seed)
            lo = np.maximum(pa.arm.lower, home - args.spread)
            hi = np.minimum(pa.arm.upper, home + args.spread)
            q = rng.uniform(lo, hi, size=(n, len(joints)))
            x, rot = pa.fk_pose(q)
            if args.noise:
                x = x + rng.normal(scale=args.noise, size=x.shape)
            if args.noise_deg:  # a random turn about a random axis, angle ~ N(0, sigma)
                from scipy.spatial.transform import Rotation

                turn = rng.normal(size=(n, 3))
                turn *= np.deg2rad(args.noise_deg) / np.sqrt(3)
                rot = Rotation.from_rotvec(turn).as_matrix() @ rot
            th = centre if args.clip else None
            pose = _chain(
                q,
                x,
                rot,
                demo,
                joints,
                mapping,
                home,
                "pose",
                pa.fk_pose,
                args.plan,
                th,
                args.rounds,
            )
            posonly = _chain(
                q,
                x,
                None,
                demo,
                joints,
                mapping,
                home,
                "position",
                pa.fk_pose,
                args.plan,
                th,
                args.rounds,
            )
            row = {"arm": name, "n": n, "pose": pose, "posonly": posonly}
            row["lpa7"] = _lpa_predict(pose["model"], demo, rng)
            if not args.no_4joint:
                spec = pa.spec
                a4 = spec.load()
                h4 = a4.clip(spec.mapping.forward(HUMAN_HOME[None]))[0]
                q4 = rng.uniform(np.maximum(a4.lower, h4 - args.spread),
                                 np.minimum(a4.upper, h4 + args.spread), size=(n, 4))  # fmt: skip
                x4 = spec.pin_fk(q4)
                four = _chain(q4, x4, None, demo, list(a4.joint_names), spec.mapping, h4,
                              "position", lambda qq, s=spec: (s.pin_fk(qq), None))  # fmt: skip
                row["four"] = four
                row["lpa4"] = _lpa_predict(four["model"], demo, rng)
            rows.append(row)
            print_rows([row])
    print("\nall rows:")
    print_rows(rows)


def print_rows(rows: list[dict[str, Any]]) -> None:
    print("| arm | N | used | size | mm mean | mm max | est mm | deg mean | deg max | est deg | "
          "ok | pos-only mm | est mm |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        p, o = r["pose"], r["posonly"]
        ok = (p["mm"] <= 0.5 and p["deg"] <= 1 and p["deg_max"] <= 3
              and _ok(p["est_mm"], p["mm"], 0.5) and _ok(p["est_deg"], p["deg"], 0.5))  # fmt: skip
        print(f"| {r['arm']} | {r['n']} | {p['n_used']} | {p['size']:.2f} | {p['mm']:.3f} | "
              f"{p['mm_max']:.3f} | {p['est_mm']:.3f} | {p['deg']:.3f} | {p['deg_max']:.2f} | "
              f"{p['est_deg']:.3f} | {'yes' if ok else 'no'} | {o['mm']:.3f} | {o['est_mm']:.3f} |")  # fmt: skip
    # "fit + transfer": the line (fit and transfer on 7 joints within 3x the
    # 4-joint fit), against the 4-joint fit alone and against its fit and transfer
    print("\n| arm | N | pose fit s | pose transfer s | pos-only 7 fit s | 4-joint fit s | "
          "4-joint transfer s | pose / 4-joint fit | pose fit + transfer / 4-joint fit | "
          "... / 4-joint fit + transfer | LPA predict 19-d /s | MB | LPA predict 7-d /s | "
          "MB |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    nan = float("nan")
    for r in rows:
        p, o, f = r["pose"], r["posonly"], r.get("four")
        l7, l4 = r["lpa7"], r.get("lpa4", (nan,) * 2)
        f_fit, f_tr = (f["fit"], f["transfer"]) if f else (nan, nan)
        both = p["fit"] + p["transfer"]
        print(f"| {r['arm']} | {r['n']} | {p['fit']:.1f} | {p['transfer']:.1f} | {o['fit']:.1f} | "
              f"{f_fit:.1f} | {f_tr:.1f} | {p['fit'] / f_fit:.2f} | {both / f_fit:.2f} | "
              f"{both / (f_fit + f_tr):.2f} | {l7[0]:,.0f} | {l7[1]:.0f} | {l4[0]:,.0f} | "
              f"{l4[1]:.0f} |")  # fmt: skip
    # the same in CPU seconds of this process (time.process_time: every thread's), which
    # other jobs on the machine change less than wall time
    print("\n| arm | N | pose fit CPU s | pose transfer CPU s | pos-only 7 fit CPU s | "
          "4-joint fit CPU s | 4-joint transfer CPU s | pose / 4-joint fit (CPU) | "
          "pose fit + transfer / 4-joint fit (CPU) | ... / 4-joint fit + transfer (CPU) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        p, o, f = r["pose"], r["posonly"], r.get("four")
        f_cpu, f_tr = (f["fit_cpu"], f["transfer_cpu"]) if f else (nan, nan)
        both = p["fit_cpu"] + p["transfer_cpu"]
        print(f"| {r['arm']} | {r['n']} | {p['fit_cpu']:.1f} | {p['transfer_cpu']:.1f} | "
              f"{o['fit_cpu']:.1f} | {f_cpu:.1f} | {f_tr:.1f} | {p['fit_cpu'] / f_cpu:.2f} | "
              f"{both / f_cpu:.2f} | {both / (f_cpu + f_tr):.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
