"""The orientation readers (issue 27, step 2) on real recordings, against independent code.

1. The Franka Panda ROS 1 bag (``/work/shared/realdata/recorded_data.bag``): the tool
   pose's orientation read by ``read_bag_babbling(..., orientation=True)`` vs pinocchio's
   FK rotation of ``panda_hand_tcp`` at the paired joints (bench_franka_bag.py step 5).
2. The Bandai Namco "bye" take (BVH, right arm): the hand joint's world rotation read by
   ``bvh_keypoints(..., rotations=True)`` vs bvhio's own hierarchy (``readAsHierarchy``,
   ``loadPose``, ``RotationWorld`` with the joint's rest frame taken out: bvhio turns a
   joint's rest frame toward its bone, a BVH joint's rest frame is the file's axes).

Usage::

    python bench/bench_orientation_readers.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_franka_bag import BAG, BANDAI, REALDATA, PinFK, orientation

BVH = REALDATA / "dataset-1_bye_normal_001.bvh"


def bvh_hand() -> None:
    import bvhio
    from scipy.spatial.transform import Rotation

    from lpalfd.data.mocap import bvh_keypoints

    print(f"\n2. BVH hand rotation ({BVH.name}, {BANDAI['wrist']}) vs bvhio's hierarchy")
    t, _, frames = bvh_keypoints(BVH, arm="right", joints=BANDAI, rotations=True)
    root = bvhio.readAsHierarchy(str(BVH))

    def world(name: str) -> Rotation:
        w = root.filter(name)[0].RotationWorld
        return Rotation.from_quat([w.x, w.y, w.z, w.w])

    print("   | joint | frames | angle median (deg) | max (deg) | hand turn over the take (deg) |")
    print("   |---|---|---|---|---|")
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
        print(f"   | {name} | {t.size} | {np.median(deg):.2g} | {deg.max():.2g} | "
              f"{np.degrees(turn.magnitude()).max():.1f} |")  # fmt: skip


def main() -> int:
    if BAG.is_file():
        orientation(BAG, PinFK(), 0.04, step="1")
    else:
        print(f"1. skipped: {BAG} not found")
    if BVH.is_file():
        bvh_hand()
    else:
        print(f"2. skipped: {BVH} not found")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
