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
    write_pour(HERE.parent / "pour")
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


def write_pour(folder: Path) -> None:
    """A pose task (issue 27): the human hand carries a cup 10 cm and pours, turning the
    forearm by 60 degrees at the end; ``t, x, y, z, qx, qy, qz, qw`` in the human frame
    (the hand frame of the shipped human arm with its 7 joints). The robot is the shipped
    Meka arm with all 7 of its joints (robot.toml)."""
    from scipy.spatial.transform import Rotation

    from lpalfd.correspondence.pose import pose_teacher

    folder.mkdir(exist_ok=True)
    human = pose_teacher(load_arm("human"))
    n = 150
    u = np.linspace(0.0, 1.0, n)

    def rest_to_rest(a: float, b: float) -> np.ndarray:  # 0 -> 1 between u = a and u = b
        v = np.clip((u - a) / (b - a), 0.0, 1.0)
        return v - np.sin(2 * np.pi * v) / (2 * np.pi)

    q = np.tile(human.home, (n, 1))
    carry, pour = rest_to_rest(0.0, 0.6), rest_to_rest(0.55, 1.0)
    q[:, 0] -= 0.12 * carry  # the arm raised a little
    q[:, 1] += 0.15 * carry  # and carried sideways
    q[:, 3] -= 0.10 * carry  # the elbow opening
    q[:, 4] += 1.05 * pour  # the forearm rolls: the cup tips over (60 deg)
    p, r = human.fk_pose(q)
    quat = Rotation.from_matrix(r).as_quat()  # x, y, z, w
    t = 0.01 * np.arange(n)
    write_csv(
        folder / "pour.csv",
        ["t", "x", "y", "z", "qx", "qy", "qz", "qw"],
        np.column_stack([t, p.round(6), quat.round(8)]),
    )
    joints = ", ".join(f'"left_arm_j{i}"' for i in range(7))
    (folder / "robot.toml").write_text(
        "# The shipped Meka arm with all 7 joints learns a pour: the hand's pose, not only\n"
        '# its position (docs/teach-your-robot.md, "A pose task").\n'
        f'[robot]\nname = "meka7"\njoints = [{joints}]\n\n'
        "[posture_mapping]  # the paper's Meka matrix on joints 0-3; the wrist held mid-range\n"
        "matrix = [\n"
        "  [-1, 0, 0, 0, 1.5707963267948966],\n"
        "  [0, -1, 0, 0, 0],\n"
        "  [0, 0, 1, 0, 1.5707963267948966],\n"
        "  [0, 0, 0, 1, 0],\n"
        "  [0, 0, 0, 0, -1.495],\n"
        "  [0, 0, 0, 0, 0],\n"
        "  [0, 0, 0, 0, 0],\n"
        "  [0, 0, 0, 0, 1],\n"
        "]\n\n"
        "[home]\nhuman = [0.3, 0.2, -0.5, 1.2]\n\n"
        '[fit]\ntask = "pose"  # position and orientation (default "auto": the pose when the\n'
        "              # babbling and every demonstration have an orientation)\n"
    )


if __name__ == "__main__":
    main()
