"""The orientation readers (issue 27, step 2) on real recordings, against independent code.

1. The Franka Panda ROS 1 bag (``/work/shared/realdata/recorded_data.bag``): the tool
   pose's orientation read by ``read_bag_babbling(..., orientation=True)`` vs pinocchio's
   FK rotation of ``panda_hand_tcp`` at the paired joints (bench_franka_bag.py step 5).
2. The Bandai Namco "bye" take (BVH, right arm): the hand joint's world rotation read by
   ``bvh_keypoints(..., rotations=True)`` vs bvhio's own hierarchy (``readAsHierarchy``,
   ``loadPose``, ``RotationWorld`` with the joint's rest frame taken out: bvhio turns a
   joint's rest frame toward its bone, a BVH joint's rest frame is the file's axes).

Usage::

    python bench/bench_orientation_readers.py [--write-docs | --check-docs]

The tables are docs/benchmarks.md's block ``bench_orientation_readers``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docblock import DocBlock, add_doc_args, publish
from bench_franka_bag import BAG, BANDAI, REALDATA, PinFK, orientation

BVH = REALDATA / "dataset-1_bye_normal_001.bvh"


def bvh_hand() -> list[str]:
    import bvhio
    from scipy.spatial.transform import Rotation

    from lpalfd.data.mocap import bvh_keypoints

    print(f"\n2. BVH hand rotation ({BVH.name}, {BANDAI['wrist']}) vs bvhio's hierarchy")
    t, _, frames = bvh_keypoints(BVH, arm="right", joints=BANDAI, rotations=True)
    root = bvhio.readAsHierarchy(str(BVH))

    def world(name: str) -> Rotation:
        w = root.filter(name)[0].RotationWorld
        return Rotation.from_quat([w.x, w.y, w.z, w.w])

    lines = [
        "| joint | frames | angle median (deg) | max (deg) | turn over the take (deg) |",
        "|---|---|---|---|---|",
    ]
    for role in ("wrist", "elbow"):
        name = BANDAI[role]
        root.loadRestPose(recursive=True)
        rest = world(name)
        err = []
        for f in range(t.size):
            root.loadPose(f, recursive=True)
            ref = world(name) * rest.inv()
            err.append((ref.inv() * Rotation.from_matrix(frames[role][f])).magnitude())
        deg = np.degrees(err)
        turn = Rotation.from_matrix(frames[role][0]).inv() * Rotation.from_matrix(frames[role])
        lines.append(f"| {name} | {t.size} | {np.median(deg):.1e} | {deg.max():.1e} | "
                     f"{np.degrees(turn.magnitude()).max():.1f} |")  # fmt: skip
    print("\n".join(f"   {ln}" for ln in lines))
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_doc_args(ap)
    args = ap.parse_args()
    if not (BAG.is_file() and BVH.is_file()):
        print(f"skipped: {BAG} or {BVH} not found")
        return 0
    bag = orientation(BAG, PinFK(), 0.04, step="1")
    bvh = bvh_hand()
    text = "\n".join(
        [f"Franka bag ({BAG.name}), tolerance 0.04 s:", "", *bag, "",
         f"BVH ({BVH.name}, right arm):", "", *bvh]
    )  # fmt: skip
    return publish(args, [DocBlock("docs/benchmarks.md", "bench_orientation_readers", text)])


if __name__ == "__main__":
    raise SystemExit(main())
