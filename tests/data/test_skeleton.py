"""Tests for lpalfd.data.skeleton: keypoints -> human-model joint angles."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lpalfd.data.skeleton import (
    HUMAN_JOINTS,
    joint_angles_from_directions,
    project_skeleton,
    read_skeleton,
    synthetic_skeleton,
    write_skeleton_csv,
)
from lpalfd.exceptions import DataError, LpalfdWarning
from lpalfd.kinematics.registry import load_arm

HUMAN = load_arm("human")
FPS = 60.0


def joint_trajectory(n: int = 360) -> tuple[np.ndarray, np.ndarray]:
    """A smooth human-model joint trajectory inside the limits (yaw < pi/2: unique)."""
    t = np.arange(n) / FPS
    s = 2 * np.pi * t / t[-1]
    q = np.column_stack(
        [
            0.4 + 0.6 * np.sin(s),
            0.3 + 0.5 * np.sin(2 * s + 0.3),
            -0.6 + 0.7 * np.cos(s),
            1.2 + 0.7 * np.sin(s + 1.0),
        ]
    )
    return t, q


def to_camera(points: dict, seed: int = 0, scale: float = 1.0) -> dict:
    """The keypoints seen by a camera: rotated, shifted, scaled (units)."""
    rot = Rotation.from_euler("zyx", [40, -25, 110], degrees=True).as_matrix()
    shift = np.array([0.3, -1.2, 2.5])
    return {k: (v @ rot.T + shift) * scale for k, v in points.items()}


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_projection_of_the_model_itself_is_exact() -> None:
    t, q = joint_trajectory()
    proj = project_skeleton(t, synthetic_skeleton(q))
    np.testing.assert_allclose(proj.joints, q, atol=1e-10)
    np.testing.assert_allclose(proj.wrist, HUMAN.fk(q), atol=1e-10)
    assert proj.joint_names == HUMAN_JOINTS == tuple(HUMAN.joint_names)
    demo = proj.to_demo("wave")
    assert demo.kind == "joint" and demo.name == "wave" and demo.joints.shape == (t.size, 4)


def test_other_scale_right_arm_camera_frame_reproduces_joints() -> None:
    """Issue 12: 0.30/0.27 m right arm, rotated + shifted camera, in mm -> same angles."""
    t, q = joint_trajectory()
    pts = to_camera(
        synthetic_skeleton(q, upper_length=0.30, forearm_length=0.27, arm="right"), scale=1000
    )
    proj = project_skeleton(t, pts, arm="right", units="mm")
    assert rms(proj.joints, q) < 0.02
    np.testing.assert_allclose(proj.joints, q, atol=1e-9)  # exact without noise
    np.testing.assert_allclose(np.median(proj.limb_lengths, axis=0), [0.30, 0.27], atol=1e-9)
    # the wrist path is rescaled to the model's arm
    np.testing.assert_allclose(
        np.linalg.norm(proj.wrist - [0, 0.2, 0], axis=1).max(), 0.5, atol=0.03
    )


def test_jitter_filtered_within_005_rad() -> None:
    t, q = joint_trajectory()
    rng = np.random.default_rng(1)
    clean = to_camera(synthetic_skeleton(q, upper_length=0.30, forearm_length=0.27, arm="right"))
    noisy = {k: v + rng.normal(0.0, 0.005, v.shape) for k, v in clean.items()}
    raw = project_skeleton(t, noisy, arm="right")
    filt = project_skeleton(t, noisy, arm="right", lowpass_hz=4.0)
    assert rms(filt.joints, q) < 0.05
    assert rms(filt.joints, q) < rms(raw.joints, q)  # the filter helps


def test_left_arm_and_mirror_agree() -> None:
    t, q = joint_trajectory(120)
    left = project_skeleton(t, synthetic_skeleton(q, arm="left"), arm="left")
    right = project_skeleton(t, synthetic_skeleton(q, arm="right"), arm="right")
    np.testing.assert_allclose(left.joints, right.joints, atol=1e-10)
    # a right arm read as a left arm is not the same motion
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LpalfdWarning)
        wrong = project_skeleton(
            t, {**synthetic_skeleton(q, arm="right")}, arm="left"
        )  # shoulders swapped
    assert rms(wrong.joints, q) > 0.1


def test_left_handed_frame() -> None:
    t, q = joint_trajectory(60)
    pts = synthetic_skeleton(q)
    flipped = {k: v * [1, 1, -1] for k, v in pts.items()}
    proj = project_skeleton(t, flipped, left_handed=True)
    np.testing.assert_allclose(proj.joints, q, atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_any_posture_is_reproduced(seed: int) -> None:
    """Property: any posture in the limits gives back the same arm (joint origins + wrist)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(HUMAN.lower, HUMAN.upper, (50, 4))
    q[:, 3] = np.maximum(q[:, 3], 0.02)
    pts = synthetic_skeleton(q, upper_length=rng.uniform(0.2, 0.4), forearm_length=0.3)
    qa = joint_angles_from_directions(pts["elbow"] - pts["shoulder"], pts["wrist"] - pts["elbow"])
    assert np.all(qa >= HUMAN.lower - 1e-9) and np.all(qa <= HUMAN.upper + 1e-9)
    np.testing.assert_allclose(HUMAN.link_positions(qa), HUMAN.link_positions(q), atol=1e-9)


def test_clipping_warns_with_count() -> None:
    t, q = joint_trajectory(60)
    pts = synthetic_skeleton(q)
    # arm pointing backward and up: pitch beyond -2 rad
    pts["elbow"] = pts["shoulder"] + [-0.1, 0.0, 0.2]
    pts["wrist"] = pts["elbow"] + [-0.1, 0.0, 0.2]
    with pytest.warns(LpalfdWarning, match=r"\d+ joint value\(s\).*clipped"):
        proj = project_skeleton(t, pts)
    assert proj.n_clipped > 0
    assert np.all(proj.joints >= HUMAN.lower) and np.all(proj.joints <= HUMAN.upper)


def test_walking_arm_swing_fits_peoples_ranges() -> None:
    """An arm swinging 55 deg behind the torso (walking) is a human posture: no clipping."""
    t = np.arange(120) / FPS
    swing = np.deg2rad(55.0) * np.sin(2 * np.pi * t / t[-1])  # +-55 deg about hanging down
    q = np.column_stack([np.pi / 2 + swing, 0.05 + 0 * t, -0.3 + 0 * t, 0.3 + 0.2 * np.abs(swing)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", LpalfdWarning)
        proj = project_skeleton(t, synthetic_skeleton(q))
    assert proj.n_clipped == 0
    np.testing.assert_allclose(
        HUMAN.link_positions(proj.joints), HUMAN.link_positions(q), atol=1e-9
    )


def test_clipping_names_joint_frames_and_cause() -> None:
    """Beyond 60 deg of extension in a run of frames: the joint, the frames, the posture."""
    t, q = joint_trajectory(60)
    q[20:31, 0] = np.pi / 2 + np.deg2rad(75.0)  # 75 deg behind the torso, frames 20-30
    q[20:31, 1] = 0.1
    with pytest.warns(LpalfdWarning) as rec:
        proj = project_skeleton(t, synthetic_skeleton(q))
    msg = " ".join(str(w.message) for w in rec)
    assert "shoulder_pitch above 2.618 rad in frame(s) 20-30" in msg, msg
    assert "behind the torso" in msg and "11 frame(s)" in msg
    assert proj.n_clipped == 11
    # one glitch frame: a tracking glitch, not a posture
    t, q = joint_trajectory(60)
    q[40, 0], q[40, 1] = np.pi / 2 + np.deg2rad(75.0), 0.1
    with pytest.warns(LpalfdWarning, match=r"frame\(s\) 40 .*tracking glitch"):
        project_skeleton(t, synthetic_skeleton(q))
    # most of the clip: a set-up error
    q[:, 0], q[:, 1] = np.pi / 2 + np.deg2rad(75.0), 0.1
    with pytest.warns(LpalfdWarning, match=r"set-up error.*arm="):
        project_skeleton(t, synthetic_skeleton(q))


def test_length_jump_warning() -> None:
    t, q = joint_trajectory(60)
    pts = synthetic_skeleton(q)
    pts["wrist"][30] += [0.2, 0.0, 0.0]
    with pytest.warns(LpalfdWarning, match="limb lengths jump.*forearm"):
        project_skeleton(t, pts)


def test_csv_round_trip_with_mediapipe_names(tmp_path) -> None:
    t, q = joint_trajectory(90)
    pts = to_camera(synthetic_skeleton(q, upper_length=0.3, forearm_length=0.27, arm="right"))
    names = {
        "shoulder": "right_shoulder",
        "elbow": "right_elbow",
        "wrist": "right_wrist",
        "other_shoulder": "left_shoulder",
        "left_hip": "left_hip",
        "right_hip": "right_hip",
    }
    path = write_skeleton_csv(tmp_path / "mp.csv", t, {names[k]: pts[k] for k in names})
    proj = read_skeleton(path, arm="right")
    np.testing.assert_allclose(proj.joints, q, atol=1e-9)
    # Kinect / OpenPose spellings, and explicit names with an averaged wrist
    kin = {
        "ShoulderRight": pts["shoulder"],
        "ElbowRight": pts["elbow"],
        "WristRight": pts["wrist"],
        "ShoulderLeft": pts["other_shoulder"],
        "Pelvis": 0.5 * (pts["left_hip"] + pts["right_hip"]),
    }
    proj2 = read_skeleton(write_skeleton_csv(tmp_path / "k.csv", t, kin), arm="right")
    np.testing.assert_allclose(proj2.joints, q, atol=1e-9)
    mk = {
        "RSHO": pts["shoulder"],
        "RELB": pts["elbow"],
        "RWRA": pts["wrist"] + [0, 0.02, 0],
        "RWRB": pts["wrist"] - [0, 0.02, 0],
        "LSHO": pts["other_shoulder"],
        "LASI": pts["left_hip"],
        "RASI": pts["right_hip"],
    }
    proj3 = read_skeleton(
        write_skeleton_csv(tmp_path / "m.csv", t, mk),
        arm="right",
        keypoints={"wrist": ["RWRA", "RWRB"], "left_hip": "LASI", "right_hip": "RASI"},
    )
    np.testing.assert_allclose(proj3.joints, q, atol=1e-9)


@pytest.mark.parametrize(
    ("time", "spell", "upper"),
    [
        ("t", "{}_{}", False),
        ("time", "{}.{}", False),
        ("Time", "{}_{}", False),
        ("time", "{} {}", True),
        ("t", "{} {}", False),
        ("time", "{}_pos.{}", False),
    ],
)
def test_keypoint_column_spellings(tmp_path, time, spell, upper) -> None:
    """``time``/``t`` and ``Name_x``, ``Name.x``, ``Name X``, ``Name_pos.x`` columns."""
    from lpalfd.io.tables import write_csv

    t, q = joint_trajectory(30)
    pts = synthetic_skeleton(q, arm="right")
    names = {"shoulder": "Shoulder_R", "elbow": "Elbow_R", "wrist": "Wrist_R",
             "other_shoulder": "Shoulder_L", "left_hip": "Hip_L", "right_hip": "Hip_R"}  # fmt: skip
    cols = [time] + [
        spell.format(names[r], a.upper() if upper else a) for r in names for a in "xyz"
    ]
    data = np.column_stack([t, *[pts[r] for r in names]])
    path = write_csv(tmp_path / "k.csv", cols, data)
    # the Bandai-style names (Shoulder_R) are no default: named per role
    proj = read_skeleton(path, arm="right", keypoints=names)
    np.testing.assert_allclose(proj.joints, q, atol=1e-9)
    np.testing.assert_allclose(proj.t, t)
    # the default names (MediaPipe's) in the same spelling need no keypoints=
    mp = {"shoulder": "right_shoulder", "elbow": "right_elbow", "wrist": "right_wrist",
          "other_shoulder": "left_shoulder", "left_hip": "left_hip", "right_hip": "right_hip"}  # fmt: skip
    cols = [time] + [spell.format(mp[r], a.upper() if upper else a) for r in mp for a in "xyz"]
    path2 = write_csv(tmp_path / "mp.csv", cols, data)
    np.testing.assert_allclose(read_skeleton(path2, arm="right").joints, q, atol=1e-9)
    if spell == "{}_pos.{}":  # the full prefix names it too
        full = {r: f"{n}_pos" for r, n in names.items()}
        np.testing.assert_allclose(read_skeleton(path, arm="right", keypoints=full).joints, q,
                                   atol=1e-9)  # fmt: skip


def test_csv_without_a_time_column(tmp_path) -> None:
    from lpalfd.io.tables import write_csv

    _t, q = joint_trajectory(10)
    pts = synthetic_skeleton(q)
    cols = [f"{r}_{a}" for r in pts for a in "xyz"]
    path = write_csv(
        tmp_path / "s.csv", ["frame", *cols], np.column_stack([np.arange(10), *pts.values()])
    )
    with pytest.raises(DataError, match="missing the time column 't' or 'time'"):
        read_skeleton(path)


def test_missing_column_is_one_line_error(tmp_path) -> None:
    t, q = joint_trajectory(20)
    pts = synthetic_skeleton(q)
    del pts["elbow"]
    path = write_skeleton_csv(tmp_path / "s.csv", t, pts)
    with pytest.raises(DataError, match=r"missing keypoint column\(s\) for 'elbow'") as exc:
        read_skeleton(path)
    assert "\n" not in str(exc.value) and "s.csv" in str(exc.value)
    assert "--keypoint elbow=<name>" in str(exc.value)
    assert "[demonstrations] keypoints = { elbow = " in str(exc.value)


def test_nan_frame_is_error_or_interpolated(tmp_path) -> None:
    t, q = joint_trajectory(40)
    pts = synthetic_skeleton(q)
    pts["wrist"][7] = np.nan
    path = write_skeleton_csv(tmp_path / "s.csv", t, pts)
    with pytest.raises(DataError, match=r"line 9: keypoint 'wrist' is empty/NaN") as exc:
        read_skeleton(path)
    assert "\n" not in str(exc.value)
    with pytest.warns(LpalfdWarning, match="1 frame"):
        proj = read_skeleton(path, missing="interpolate")
    assert proj.t.size == 40 and np.isfinite(proj.joints).all()
    with pytest.raises(DataError, match=r"keypoint 'wrist' is NaN/inf.*frame 7"):
        project_skeleton(t, pts)


def test_millimetres_declared_as_metres_warn() -> None:
    t, q = joint_trajectory(20)
    pts = {k: v * 1000 + 1500 for k, v in synthetic_skeleton(q).items()}
    with pytest.warns(LpalfdWarning, match="look like millimetres"):
        project_skeleton(t, pts)


def test_bad_options() -> None:
    t, q = joint_trajectory(20)
    pts = synthetic_skeleton(q)
    with pytest.raises(ValueError, match="arm must be"):
        project_skeleton(t, pts, arm="both")
    with pytest.raises(ValueError, match="lowpass_hz must be in"):
        project_skeleton(t, pts, lowpass_hz=100.0)
    with pytest.raises(ValueError, match="units must be"):
        project_skeleton(t, pts, units="furlong")
    with pytest.raises(DataError, match="hips"):
        project_skeleton(t, {k: pts[k] for k in ("shoulder", "elbow", "wrist", "other_shoulder")})
