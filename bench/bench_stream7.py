"""Issue 28's 7-joint latency, measured: a position stream on a model fitted on all 7 joints.

For each arm (Panda, xArm7 from example-robot-data, every joint of the chain active, as
``bench/bench_pose_chain.py``) and babbling size N:

1. babbling: N postures uniform in ``home +- --spread`` rad (within the limits; home =
   ``f_post`` of the human home, the wrist joints in the middle of their ranges), their
   tool points by **pinocchio** FK;
2. the demonstration: the synthetic hand motion of ``bench_pose_chain.demonstration``
   (200 samples at 100 Hz), or with ``--clip`` the Bandai Namco wave (the clip's hand
   positions, babbled around its median posture); its positions only;
3. ``fit_transfer_model`` with ``[fit] task = "position"`` (the 7-joint revolute-chain
   basis, 2,187 terms) and the OFFLINE transfer (``make_skill``, refined);
4. the same positions replayed causally through :class:`lpalfd.transfer.retarget.Retargeter`
   on one core at their own time stamps: ``cpu`` median / p99 / max (ms, the thread's
   CPU time per frame: the robust figure on a shared machine), ``lat`` median / p99
   (wall clock, ``Command.latency_s``), ``evals`` mean / p99 (learned-model evaluations
   per frame); ``e_s`` / ``e_o`` the mean TRUE error (mm, pinocchio) of the stream and of
   the offline transfer after the first second, ``|de|`` the largest per-frame
   difference, ``de`` the mean of ``e_s - e_o``.

With ``--pose`` the model is a POSE model (``[fit] task = "pose"``, the babbling's tool
orientations by pinocchio, issue 27's chain: the 7-joint human arm with its wrist, LPA on
pose features, the learned model of the tool's pose) and the frames are the hand's pose
(``x, y, z, qx, qy, qz, qw``, the demonstration's orientations as quaternions): per frame
the teacher's pose IK warm-started from the previous frame, the LPA, the weighted pose
refinement, limits and the estimate in both units. Its columns: ``cpu`` / ``lat`` median /
p99 / max (ms); ``mm s / o`` and ``deg s / o`` the mean TRUE position and orientation
error (pinocchio) of the stream and of the offline pose transfer (``make_skill``) after
the first second; ``s-o`` the distance between the stream's tool and the offline
transfer's at the same frames (mean / max, mm and deg); ``est`` the stream's mean
per-frame estimate (``Command.estimated_error_m`` / ``_rad``); ``reached`` the frames
after the first second whose pose the offline transfer truly reaches (<= 1 mm and
<= 1 deg) and ``s-o there`` the largest stream-offline distance at those.

Issue 28's target for 7 joints: <= 2 ms median and <= 5 ms p99 per frame.

Usage::

    python bench/bench_stream7.py                    # panda, xarm7; N = 5000; the turn
    python bench/bench_stream7.py --clip --arms panda
    python bench/bench_stream7.py --pose             # a pose model, the 60-degree turn
    python bench/bench_stream7.py --pose --clip      # ... the Bandai wave with its hand frames
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _docblock import DocBlock, add_doc_args, publish
from bench_pose_chain import PinArm, bandai_demo, demonstration
from bench_stream import _one_core, replay
from lpalfd.io.tables import Demo
from lpalfd.transfer.model import fit_transfer_model
from lpalfd.transfer.retarget import Retargeter
from lpalfd.transfer.settings import TransferSettings
from lpalfd.transfer.skill import make_skill
from public_arms import HUMAN_HOME

#: The docs table's columns measured anew on every run (not compared by --check-docs).
VOLATILE = ("cpu med / p99 / max ms", "lat med / p99 ms", "lat med / p99 / max ms", "fit s")


def _babbled(name: str, n: int, spread: float, clip: bool, seed: int) -> tuple[Any, ...]:
    """The arm, its mapping, the demonstration and its centre, the robot home, the
    joint names and ``n`` postures uniform in home +- ``spread`` (within the limits)."""
    pa = PinArm(name)
    mapping = pa.mapping()
    if clip:
        demo, centre = bandai_demo()
    else:
        demo, centre = demonstration(0.67, 0.95), HUMAN_HOME
    home = pa.arm.clip(mapping.forward(centre[None]))[0]
    joints = list(pa.arm.joint_names)
    rng = np.random.default_rng(seed)
    lo = np.maximum(pa.arm.lower, home - spread)
    hi = np.minimum(pa.arm.upper, home + spread)
    return pa, mapping, demo, centre, home, joints, rng.uniform(lo, hi, size=(n, len(joints)))


def run_pose(name: str, n: int, spread: float, clip: bool, seed: int = 0) -> dict[str, Any]:
    """One pose-model row (the module docstring's ``--pose``)."""
    from scipy.spatial.transform import Rotation

    from lpalfd.taskspace.rotations import angle_between

    pa, mapping, demo, centre, home, joints, q = _babbled(name, n, spread, clip, seed)
    x, rot = pa.fk_pose(q)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        model = fit_transfer_model(
            q, x, [demo], joints=joints, mapping=mapping, robot_home=home,
            teacher_home=centre if clip else None, babble_rotations=rot,
            settings=TransferSettings(task="pose"), progress=False,
        )  # fmt: skip
        t_fit = time.perf_counter() - t0
        off = make_skill(model, [demo], progress=False).demonstrations[0]
    assert model.task == "pose"
    r = Retargeter(model, input="position")
    fw = r.forward
    t = np.asarray(demo.t, float)
    frames = np.hstack([demo.points, Rotation.from_matrix(demo.orientations).as_quat()])
    _one_core()  # as bench_stream
    cmds, cpu_ms, lat, evals, qs = replay(r, t, frames)
    late = t - t[0] >= 1.0
    tr = np.asarray(off.extra["target_rotations"])
    p_s, r_s = pa.fk_pose(qs)
    p_o, r_o = pa.fk_pose(off.joints)
    mm_s = 1000 * np.linalg.norm(p_s - off.target_path, axis=1)[late]
    mm_o = 1000 * np.linalg.norm(p_o - off.target_path, axis=1)[late]
    deg_s = np.rad2deg(angle_between(r_s, tr))[late]
    deg_o = np.rad2deg(angle_between(r_o, tr))[late]
    so_mm = 1000 * np.linalg.norm(p_s - p_o, axis=1)[late]
    so_deg = np.rad2deg(angle_between(r_s, r_o))[late]
    # the frames whose pose the offline transfer reaches (truly: <= 1 mm and <= 1 deg)
    reach = (mm_o <= 1.0) & (deg_o <= 1.0)
    est_mm = 1000 * np.array([c.estimated_error_m for c in cmds])[late]
    est_deg = np.rad2deg([c.estimated_error_rad for c in cmds])[late]
    return {
        "arm": name, "n": n, "demo": demo.name, "frames": int(t.size),
        "hz": float(1 / np.median(np.diff(t))), "joints": len(joints),
        "basis": f"{fw.basis}, {fw._coef.shape[0] if fw._coef is not None else 0} terms",
        "fit_s": t_fit, "cpu_med": float(np.median(cpu_ms)),
        "cpu_p99": float(np.percentile(cpu_ms, 99)), "cpu_max": float(cpu_ms.max()),
        "lat_med": float(np.median(lat)), "lat_p99": float(np.percentile(lat, 99)),
        "lat_max": float(lat.max()),
        "evals_mean": float(evals.mean()), "evals_p99": float(np.percentile(evals, 99)),
        "mm_s": float(mm_s.mean()), "mm_o": float(mm_o.mean()),
        "deg_s": float(deg_s.mean()), "deg_o": float(deg_o.mean()),
        "so_mm": float(so_mm.mean()), "so_mm_max": float(so_mm.max()),
        "so_deg": float(so_deg.mean()), "so_deg_max": float(so_deg.max()),
        "est_mm": float(est_mm.mean()), "est_deg": float(est_deg.mean()),
        "n_late": int(late.sum()), "n_reach": int(reach.sum()),
        "reach_mm": float(so_mm[reach].max()) if reach.any() else float("nan"),
        "reach_deg": float(so_deg[reach].max()) if reach.any() else float("nan"),
        "reach_es": float(mm_s[reach].max()) if reach.any() else float("nan"),
        "teacher_deg": float(max(c.info.get("teacher_residual_deg", 0.0) for c in cmds)),
        "statuses": sorted({c.status for c in cmds}),
    }  # fmt: skip


def table_pose(rows: list[dict[str, Any]]) -> list[str]:
    head = ["arm", "N", "demo", "frames", "Hz", "basis", "cpu med / p99 / max ms",
            "lat med / p99 / max ms", "evals", "mm s / o", "deg s / o",
            "s-o mm mean / max", "s-o deg mean / max", "reached", "s-o there mm / deg",
            "est mm / deg", "fit s"]  # fmt: skip
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append(
            f"| {r['arm']} | {r['n']} | {r['demo']} | {r['frames']} | {r['hz']:.0f} "
            f"| {r['basis']} | {r['cpu_med']:.2f} / {r['cpu_p99']:.2f} / {r['cpu_max']:.2f} "
            f"| {r['lat_med']:.2f} / {r['lat_p99']:.2f} / {r['lat_max']:.2f} "
            f"| {r['evals_mean']:.1f} / {r['evals_p99']:.0f} | {r['mm_s']:.3f} / {r['mm_o']:.3f} "
            f"| {r['deg_s']:.3f} / {r['deg_o']:.3f} | {r['so_mm']:.3f} / {r['so_mm_max']:.3f} "
            f"| {r['so_deg']:.3f} / {r['so_deg_max']:.3f} | {r['n_reach']} of {r['n_late']} "
            f"| {r['reach_mm']:.3f} / {r['reach_deg']:.3f} | {r['est_mm']:.3f} / {r['est_deg']:.3f} "
            f"| {r['fit_s']:.0f} |"
        )
    return out


def run(name: str, n: int, spread: float, clip: bool, seed: int = 0) -> dict[str, Any]:
    pa, mapping, demo, centre, home, joints, q = _babbled(name, n, spread, clip, seed)
    demo = Demo(name=demo.name, t=demo.t, points=demo.points)  # positions only
    x = pa.fk_pose(q)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        model = fit_transfer_model(
            q, x, [demo], joints=joints, mapping=mapping, robot_home=home,
            teacher_home=centre if clip else None,
            settings=TransferSettings(task="position"), progress=False,
        )  # fmt: skip
        t_fit = time.perf_counter() - t0
        off = make_skill(model, [demo], progress=False).demonstrations[0]
    r = Retargeter(model, input="position")
    fw = r.forward
    t = np.asarray(demo.t, float)
    _one_core()  # as bench_stream
    _, cpu_ms, lat, evals, qs = replay(r, t, demo.points)
    late = t - t[0] >= 1.0
    e_s = 1000 * np.linalg.norm(pa.fk_pose(qs)[0] - off.target_path, axis=1)
    e_o = 1000 * np.linalg.norm(pa.fk_pose(off.joints)[0] - off.target_path, axis=1)
    de = (e_s - e_o)[late]
    return {
        "arm": name, "n": n, "demo": demo.name, "frames": int(t.size),
        "hz": float(1 / np.median(np.diff(t))), "joints": len(joints),
        "basis": f"{fw.basis}, {fw._coef.shape[0] if fw._coef is not None else 0} terms",
        "compiled": r._fk_jac is not None and r._fk_jac.kernels is not None,
        "fit_s": t_fit, "cpu_med": float(np.median(cpu_ms)),
        "cpu_p99": float(np.percentile(cpu_ms, 99)), "cpu_max": float(cpu_ms.max()),
        "lat_med": float(np.median(lat)), "lat_p99": float(np.percentile(lat, 99)),
        "evals_mean": float(evals.mean()), "evals_p99": float(np.percentile(evals, 99)),
        "e_s": float(e_s[late].mean()), "e_o": float(e_o[late].mean()),
        "de_max": float(np.abs(de).max()), "de_mean": float(de.mean()),
    }  # fmt: skip


def table(rows: list[dict[str, Any]]) -> list[str]:
    head = ["arm", "joints", "N", "demo", "frames", "Hz", "basis", "cpu med / p99 / max ms",
            "lat med / p99 ms", "evals", "e_s", "e_o", "\\|de\\| max", "de", "fit s"]  # fmt: skip
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append(
            f"| {r['arm']} | {r['joints']} | {r['n']} | {r['demo']} | {r['frames']} "
            f"| {r['hz']:.0f} | {r['basis']} | {r['cpu_med']:.2f} / {r['cpu_p99']:.2f} / "
            f"{r['cpu_max']:.2f} | {r['lat_med']:.2f} / {r['lat_p99']:.2f} "
            f"| {r['evals_mean']:.1f} / {r['evals_p99']:.0f} | {r['e_s']:.3f} | {r['e_o']:.3f} "
            f"| {r['de_max']:.3f} | {r['de_mean']:+.3f} | {r['fit_s']:.0f} |"
        )
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["panda", "xarm7"])
    p.add_argument("--n", type=int, default=5000)
    p.add_argument("--spread", type=float, default=0.9)
    p.add_argument("--clip", action="store_true", help="the Bandai wave's hand positions")
    p.add_argument("--pose", action="store_true", help="a pose model, hand pose frames")
    add_doc_args(p)
    args = p.parse_args(argv)
    rows = []
    fmt = table_pose if args.pose else table
    for name in args.arms:
        rows.append((run_pose if args.pose else run)(name, args.n, args.spread, args.clip))
        print("\n".join(fmt(rows[-1:])), flush=True)
        if args.pose:
            print(f"statuses {rows[-1]['statuses']}; teacher pose IK's largest angle miss "
                  f"{rows[-1]['teacher_deg']:.2g} deg", flush=True)  # fmt: skip
    load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"\nN = {args.n}, home +- {args.spread} rad, pinocchio FK; one core; errors after "
          f"the first second; load average at the end {load}\n")  # fmt: skip
    lines = fmt(rows)
    print("\n".join(lines))
    if args.write_docs or args.check_docs:
        name = "bench_stream7" + (":pose" if args.pose else "") + (":clip" if args.clip else "")
        code = publish(args, [DocBlock("docs/benchmarks.md", name, "\n".join(lines),
                                       volatile=VOLATILE)])  # fmt: skip
        if code:
            raise SystemExit(code)


if __name__ == "__main__":
    main()
