"""Regenerate the example files in examples/lanky/ (they are committed; run this only to
change them): two wrist-path demonstrations of a small "S" in the human frame, the same
motion as a right-arm skeleton seen by a camera (mm, rotated and shifted, as a tracker
writes it) and as a BVH file.

    python examples/make_examples.py
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from lpalfd.data.skeleton import synthetic_skeleton, write_skeleton_csv
from lpalfd.io.tables import write_csv
from lpalfd.kinematics.registry import load_arm
from lpalfd.transfer.chain import trace

HERE = Path(__file__).resolve().parent / "lanky"
FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "fixtures"


def letter(n: int = 150, warp: float = 0.0) -> np.ndarray:
    """A 0.16 m "S" in the y-z plane in front of the human model's chest (human frame)."""
    human = load_arm("human")
    centre = human.fk(human.home[None])[0]
    u = np.linspace(0.0, 1.0, n) ** (1.0 + warp)
    s = u - np.sin(2 * np.pi * u) / (2 * np.pi)  # from rest to rest, as people move
    return centre + np.column_stack([0 * s, 0.05 * np.sin(2 * np.pi * s), 0.08 - 0.16 * s])


def main() -> None:
    HERE.mkdir(exist_ok=True)
    shutil.copy(FIXTURES / "lanky_arm.urdf", HERE / "arm.urdf")
    t = 0.01 * np.arange(150)
    for name, warp in (("demo1", 0.0), ("demo2", 0.3)):
        write_csv(
            HERE / f"{name}.csv", ["t", "x", "y", "z"], np.column_stack([t, letter(warp=warp)])
        )
    # the same motion as a demonstrator (0.30 / 0.27 m arm) seen by a camera
    human = load_arm("human")
    q = trace(human, letter()[None], human.home).q[0]
    pts = synthetic_skeleton(q, upper_length=0.30, forearm_length=0.27, arm="right")
    rot = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # camera axes
    cam = {k: 1000.0 * (v @ rot.T + np.array([0.1, 0.3, 2.0])) for k, v in pts.items()}
    names = {"shoulder": "right_shoulder", "elbow": "right_elbow", "wrist": "right_wrist",
             "other_shoulder": "left_shoulder", "left_hip": "left_hip", "right_hip": "right_hip"}  # fmt: skip
    write_skeleton_csv(
        HERE / "skeleton.csv", t, {names[k]: v for k, v in cam.items() if k in names}
    )
    write_bvh_demo(HERE / "demo.bvh", q)
    write_pr2_teaches_meka(HERE.parent / "pr2-teaches-meka")
    print(f"wrote the examples in {HERE.parent}")


def write_bvh_demo(path: Path, q: np.ndarray) -> None:
    """The same motion as a BVH file written by bvhio (a walking, turning subject whose
    left arm draws the "S"; 50 frames/s), with the BVH writer of lpalfd's own tests."""
    import sys

    sys.path.insert(0, str(FIXTURES.parent / "data"))
    from test_mocap import write_bvh  # the tests' BVH writer (bvhio)

    write_bvh(path, q)


def write_pr2_teaches_meka(folder: Path) -> None:
    """A robot as the teacher: the PR2's own joint trajectory of the "S", and the Meka's
    robot.toml with the PR2 known only by its babbling (made by the guide's first
    command)."""
    from lpalfd.correspondence.posture import PostureMapping

    folder.mkdir(exist_ok=True)
    pr2, meka = load_arm("pr2"), load_arm("meka")
    pr2_home = PostureMapping.for_robot("pr2").forward([0.3, 0.2, -0.5, 1.2])[0]
    pr2_to_meka = PostureMapping.for_robot("meka").compose(
        PostureMapping.for_robot("pr2").inverse_mapping()
    )
    hand = pr2.fk(pr2_home[None])[0]
    pts = letter() - letter().mean(axis=0) + hand
    q = trace(pr2, pts[None], pr2_home).q[0]
    t = 0.01 * np.arange(len(pts))
    write_csv(folder / "pr2_demo.csv", ["t", *pr2.joint_names], np.column_stack([t, q]))
    rows = ",\n  ".join(str([round(v, 12) for v in r]) for r in pr2_to_meka.matrix.tolist())
    quoted = ", ".join(f'"{j}"' for j in pr2.joint_names)
    (folder / "meka.toml").write_text(
        "# The Meka learns from the PR2; the PR2 is known only by its babbling\n"
        "# (teacher_babble.csv, recorded on the PR2: see docs/teach-your-robot.md).\n"
        f'[robot]\nname = "meka"\njoints = [{", ".join(f"{chr(34)}{j}{chr(34)}" for j in meka.joint_names)}]\n\n'
        f"[posture_mapping]  # meka = M @ [pr2; 1]: f_meka o f_pr2^-1\nmatrix = [\n  {rows},\n]\n\n"
        f"[home]\nteacher = {[round(v, 6) for v in pr2_home.tolist()]}\n\n"
        f'[teacher]\nname = "pr2"\nbabbling = "teacher_babble.csv"\njoints = [{quoted}]\n\n'
        "[lpa]\nn_min = 12\nc_min = 0.005\n"
    )


if __name__ == "__main__":
    main()
