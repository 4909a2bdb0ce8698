"""Refinement on a pose target (issue 27 step 2): which ``orientation_weight``, measured.

For the Panda and the xArm7 with all 7 joints of their chains active
(``example-robot-data`` URDFs, ``bench_pose_features.full_arm``), a reachable pose
demonstration: FK of a smooth joint path whose tool point travels 0.12 m while the
tool turns by 70-80 deg (``tests/transfer/pose_standin.demo_path``). The starting
trajectory is the true joint path off by a smooth offset of ``--amps`` rad per joint
(an LPA's miss; 3 seeds each). It is refined on the stand-in of the pose forward model
(``tests/transfer/pose_standin.PoseStandIn``: the analytic arm through the
``BabbledArm(task_space=PoseSpace())`` interface, babbled box = the path's joint range
+- 0.5 rad) with :func:`lpalfd.transfer.refine.refine_trajectory` for each weight, and
the result is scored by pinocchio's FK on the URDF: position error (mm) and orientation
error (deg), mean over the samples (averaged over the seeds) and max (over samples and
seeds), before and after; ``time`` is the mean wall time of one refinement;
``unreached`` the samples the refinement reports as not reached (summed over seeds).

The stand-in is exact (no model error), so what is measured is the refinement's own
trade: the orientation against the posture prior (``posture_weight`` 0.003 m/rad) and
the stopping rule, not the learned model's accuracy.

Run: ``python bench/bench_pose_refine.py [--weights 0.01 0.03 0.1 0.3 1 3] [--amps 0.1 0.2]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "transfer"))

from pose_standin import PoseStandIn, demo_path, lpa_like, path_length, pin_pose  # noqa: E402

from bench_pose_features import full_arm  # noqa: E402
from lpalfd.kinematics.registry import load_arm  # noqa: E402
from lpalfd.taskspace.pose import PoseSpace  # noqa: E402
from lpalfd.transfer.refine import refine_trajectory  # noqa: E402
from public_arms import ARMS  # noqa: E402

SPACE = PoseSpace()


def _errors(spec, arm, q, target, fixed) -> tuple[np.ndarray, np.ndarray]:
    p, r = pin_pose(spec.path, spec.base_link, spec.tip_link, arm.joint_names, q, fixed)
    y = SPACE.from_frames(p, r)
    return SPACE.distance(y, target) * 1000, np.degrees(SPACE.angle(y, target))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--arms", nargs="+", default=["panda", "xarm7"])
    ap.add_argument("--weights", nargs="+", type=float, default=[0.01, 0.03, 0.1, 0.3, 1.0, 3.0])
    ap.add_argument("--amps", nargs="+", type=float, default=[0.1, 0.2])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--active", nargs="+", type=int, default=[7, 5])
    args = ap.parse_args()
    print(
        f"{'arm':8} {'amp':>4} {'weight':>6} | {'before mm':>13} {'before deg':>11} | "
        f"{'after mm':>13} {'after deg':>13} | {'unreached':>9} {'time s':>6}"
    )
    for name, k in ((a, k) for a in args.arms for k in args.active):
        spec, full = ARMS[name], full_arm(name)
        home = np.clip(0.5 * (full.lower + full.upper), full.lower, full.upper)
        q_full, target = demo_path(full, home)
        # k < 7: the last joints held at home, the demonstration (made with all 7) is
        # then not reachable in full: the weight decides the trade
        fixed = {j: float(v) for j, v in zip(full.joint_names[k:], home[k:], strict=True)}
        arm = (
            full
            if k == full.n_joints
            else load_arm(spec.path, base_link=spec.base_link, tip_link=spec.tip_link,
                          active_joints=full.joint_names[:k], fixed_positions=fixed)
        )  # fmt: skip
        q_true = q_full[:, :k]
        lo = np.maximum(arm.lower, q_true.min(0) - 0.5)
        hi = np.minimum(arm.upper, q_true.max(0) + 0.5)
        model = PoseStandIn(arm, lo, hi)
        turn = np.degrees(SPACE.angle(target[:1], target[-1:]))[0]
        label = f"{name}/{k}"
        print(
            f"# {label}: {k} joints active; path {path_length(target[:, :3]):.3f} m, "
            f"the tool turns {turn:.1f} deg"
        )
        for amp in args.amps:
            starts = [lpa_like(q_true, amp, seed=s) for s in range(args.seeds)]
            before = [_errors(spec, arm, np.clip(q, lo, hi), target, fixed) for q in starts]
            bm = np.mean([b[0].mean() for b in before]), max(b[0].max() for b in before)
            bd = np.mean([b[1].mean() for b in before]), max(b[1].max() for b in before)
            for w in args.weights:
                errs, times, unr = [], [], 0
                for q0 in starts:
                    t0 = time.perf_counter()
                    res = refine_trajectory(model, q0, target, orientation_weight=w)
                    times.append(time.perf_counter() - t0)
                    errs.append(_errors(spec, arm, res.q, target, fixed))
                    unr += res.unreached.size
                am = np.mean([e[0].mean() for e in errs]), max(e[0].max() for e in errs)
                ad = np.mean([e[1].mean() for e in errs]), max(e[1].max() for e in errs)
                print(
                    f"{label:8} {amp:4.2f} {w:6.2f} | {bm[0]:6.1f}/{bm[1]:6.1f} "
                    f"{bd[0]:5.1f}/{bd[1]:5.1f} | {am[0]:6.3f}/{am[1]:6.3f} "
                    f"{ad[0]:6.3f}/{ad[1]:6.3f} | {unr:9d} {np.mean(times):6.3f}"
                )


if __name__ == "__main__":
    main()
