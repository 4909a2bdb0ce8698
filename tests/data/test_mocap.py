"""Tests for lpalfd.data.mocap: BVH (bvhio) and C3D (ezc3d) files written by those libraries."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lpalfd.data.mocap import bvh_keypoints, c3d_hand_frames, read_bvh, read_c3d
from lpalfd.data.skeleton import read_skeleton, synthetic_skeleton, write_skeleton_csv
from lpalfd.exceptions import DataError

FPS = 50.0
# torso frame (x forward, y left, z up) -> BVH body frame (x left, y up, z forward)
TORSO_TO_BVH = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def motion(n: int = 100) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / FPS
    s = 2 * np.pi * t / t[-1]
    q = np.column_stack(
        [
            0.5 + 0.5 * np.sin(s),
            0.2 + 0.4 * np.sin(2 * s),
            -0.5 + 0.6 * np.cos(s),
            1.0 + 0.6 * np.sin(s),
        ]
    )
    return t, q


def body_points(q: np.ndarray) -> dict[str, np.ndarray]:
    """The demonstrator (0.30 / 0.27 m arm) in the BVH body frame, centimetres, hips at 0."""
    pts = synthetic_skeleton(q, upper_length=0.30, forearm_length=0.27)
    hip = 0.5 * (pts["left_hip"] + pts["right_hip"])
    return {k: 100 * (v - hip) @ TORSO_TO_BVH.T for k, v in pts.items()}


def root_motion(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The subject walks and turns: root rotation (quaternions x, y, z, w) and position (cm)."""
    yaw = np.linspace(0.0, 1.2, n)
    rot = Rotation.from_euler("yx", np.column_stack([yaw, 0.2 * np.sin(yaw)]))
    pos = np.column_stack([np.linspace(0, 80, n), 95 + 2 * np.sin(yaw), np.linspace(0, -40, n)])
    return rot, pos


def write_bvh(path, q: np.ndarray, prefix: str = "") -> None:
    bvhio = pytest.importorskip("bvhio")
    import glm

    pts = body_points(q)
    n = q.shape[0]
    root_rot, root_pos = root_motion(n)

    def J(name: str, position):
        return bvhio.Joint(prefix + name, position=position)

    root = J("Hips", position=glm.vec3(0, 95, 0))
    lleg, rleg = (
        J("LeftUpLeg", position=glm.vec3(10, 0, 0)),
        J("RightUpLeg", position=glm.vec3(-10, 0, 0)),
    )
    spine = J("Spine", position=glm.vec3(0, 50, 0))
    lcl, rcl = (
        J("LeftShoulder", position=glm.vec3(5, 0, 0)),
        J("RightShoulder", position=glm.vec3(-5, 0, 0)),
    )
    larm, rarm = (
        J("LeftArm", position=glm.vec3(15, 0, 0)),
        J("RightArm", position=glm.vec3(-15, 0, 0)),
    )
    fore = J("LeftForeArm", position=glm.vec3(30, 0, 0))
    hand = J("LeftHand", position=glm.vec3(27, 0, 0))
    root.attach(lleg, rleg, spine, keep=None)
    spine.attach(lcl, rcl, keep=None)
    lcl.attach(larm, keep=None)
    rcl.attach(rarm, keep=None)
    larm.attach(fore, keep=None)
    fore.attach(hand, keep=None)
    root.writeRestPose(recursive=True)
    x = glm.vec3(1, 0, 0)
    for f in range(n):
        qx, qy, qz, qw = root_rot[f].as_quat()
        root.Rotation = glm.quat(qw, qx, qy, qz)
        root.Position = glm.vec3(*root_pos[f])
        u = pts["elbow"][f] - pts["shoulder"][f]
        r_arm = glm.quat(x, glm.normalize(glm.vec3(*u)))
        larm.Rotation = r_arm
        fa = pts["wrist"][f] - pts["elbow"][f]
        fore.Rotation = glm.quat(x, glm.normalize(glm.inverse(r_arm) * glm.vec3(*fa)))
        # the hand turns about its own axes (it moves no point: it has no child)
        hx, hy, hz, hw = Rotation.from_rotvec([0.9 * np.sin(3.0 * f / n), 0.4, -0.3]).as_quat()
        hand.Rotation = glm.quat(hw, hx, hy, hz)
        root.writePose(f, recursive=True)
    bvhio.writeHierarchy(str(path), root, 1 / FPS)


def write_c3d(path, q: np.ndarray) -> None:
    ezc3d = pytest.importorskip("ezc3d")
    pts = body_points(q)
    rot, pos = root_motion(q.shape[0])
    world = {k: rot.apply(v) * 10 + pos * 10 for k, v in pts.items()}  # mm, moving subject
    along = world["wrist"] - world["elbow"]
    side = np.cross(along, [0.0, 1.0, 0.0])
    side = 20 * side / np.linalg.norm(side, axis=1, keepdims=True)
    markers = {
        "LSHO": world["shoulder"],
        "LELB": world["elbow"],
        "LWRA": world["wrist"] + side,
        "LWRB": world["wrist"] - side,
        "RSHO": world["other_shoulder"],
        "LASI": world["left_hip"] + [0, 0, 60],
        "LPSI": world["left_hip"] - [0, 0, 60],
        "RASI": world["right_hip"] + [0, 0, 60],
        "RPSI": world["right_hip"] - [0, 0, 60],
    }
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [FPS]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(f"Sub:{m}" for m in markers)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, len(markers), q.shape[0]))
    data[:3] = np.stack([v.T for v in markers.values()], axis=1)
    c3d["data"]["points"] = data
    c3d.write(str(path))


def csv_projection(tmp_path, t, q):
    pts = {k: v / 100 for k, v in body_points(q).items()}
    return read_skeleton(write_skeleton_csv(tmp_path / "skel.csv", t, pts))


def test_bvh_matches_csv(tmp_path) -> None:
    t, q = motion()
    write_bvh(tmp_path / "m.bvh", q)
    proj = read_bvh(tmp_path / "m.bvh")
    ref = csv_projection(tmp_path, t, q)
    np.testing.assert_allclose(proj.t, t, atol=1e-9)
    np.testing.assert_allclose(proj.joints, ref.joints, atol=1e-5)  # BVH text: 9 digits
    np.testing.assert_allclose(proj.joints, q, atol=1e-5)
    np.testing.assert_allclose(np.median(proj.limb_lengths, axis=0), [0.30, 0.27], atol=1e-6)


def test_bvh_world_positions_agree_with_bvhio_hierarchy(tmp_path) -> None:
    """Our chain composition equals bvhio's own world poses (readAsHierarchy + loadPose)."""
    bvhio = pytest.importorskip("bvhio")
    _t, q = motion(12)
    write_bvh(tmp_path / "m.bvh", q)
    _, pts = bvh_keypoints(tmp_path / "m.bvh")
    root = bvhio.readAsHierarchy(str(tmp_path / "m.bvh"))
    for f in (0, 5, 11):
        root.loadPose(f, recursive=True)
        w = root.filter("LeftHand")[0].PositionWorld
        np.testing.assert_allclose(pts["wrist"][f], [w.x, w.y, w.z], atol=1e-4)


def _bvhio_world(joint) -> Rotation:
    w = joint.RotationWorld
    return Rotation.from_quat([w.x, w.y, w.z, w.w])


def test_bvh_hand_orientation_agrees_with_bvhio_hierarchy(tmp_path) -> None:
    """The hand's world rotation (issue 27) is bvhio's ``RotationWorld`` with its rest
    frame taken out: bvhio's hierarchy turns each joint's rest frame toward its bone
    (the forearm's by -90 deg here); a BVH joint's rest frame is the file's axes."""
    bvhio = pytest.importorskip("bvhio")
    _t, q = motion(12)
    write_bvh(tmp_path / "m.bvh", q)
    _, pts, frames = bvh_keypoints(tmp_path / "m.bvh", rotations=True)
    _, pts0 = bvh_keypoints(tmp_path / "m.bvh")
    assert all(np.array_equal(pts[k], pts0[k]) for k in pts0)
    assert frames["wrist"].shape == (12, 3, 3)
    root = bvhio.readAsHierarchy(str(tmp_path / "m.bvh"))
    names = {"wrist": "LeftHand", "elbow": "LeftForeArm", "shoulder": "LeftArm"}
    root.loadRestPose(recursive=True)
    rest = {role: _bvhio_world(root.filter(n)[0]) for role, n in names.items()}
    assert np.degrees(rest["elbow"].magnitude()) == pytest.approx(90, abs=1e-3)
    for f in range(12):
        root.loadPose(f, recursive=True)
        for role, name in names.items():
            ref = _bvhio_world(root.filter(name)[0]) * rest[role].inv()
            err = (ref.inv() * Rotation.from_matrix(frames[role][f])).magnitude()
            assert np.degrees(err) < 1e-3, (role, f)  # bvhio keeps float32
    # the hand turned about its own axes, not only with the forearm
    rel = Rotation.from_matrix(frames["elbow"]).inv() * Rotation.from_matrix(frames["wrist"])
    assert np.ptp(rel.magnitude()) > 0.3


def test_c3d_matches_csv(tmp_path) -> None:
    t, q = motion()
    write_c3d(tmp_path / "m.c3d", q)
    proj = read_c3d(tmp_path / "m.c3d")
    ref = csv_projection(tmp_path, t, q)
    np.testing.assert_allclose(proj.t, t, atol=1e-9)
    # C3D stores float32: ~1e-4 mm on metre-sized coordinates
    np.testing.assert_allclose(proj.joints, ref.joints, atol=1e-4)
    np.testing.assert_allclose(np.median(proj.limb_lengths, axis=0), [0.30, 0.27], atol=1e-4)


def test_c3d_missing_marker_and_gap(tmp_path) -> None:
    ezc3d = pytest.importorskip("ezc3d")
    _t, q = motion(30)
    write_c3d(tmp_path / "m.c3d", q)
    with pytest.raises(DataError, match=r"no marker for 'elbow' of the right arm") as exc:
        read_c3d(tmp_path / "m.c3d", arm="right")
    assert "\n" not in str(exc.value)
    # names the flag and the robot.toml key a command-line user has
    assert "--marker elbow=<name>" in str(exc.value)
    assert "[demonstrations] markers = { elbow = " in str(exc.value)
    with pytest.raises(DataError, match=r"no marker \['LWRX'\]"):
        read_c3d(tmp_path / "m.c3d", markers={"wrist": "LWRX"})
    c3d = ezc3d.c3d(str(tmp_path / "m.c3d"))
    pts = c3d["data"]["points"]
    pts[:3, 1, 12] = np.nan  # LELB lost at frame 12
    c3d["data"]["points"] = pts
    c3d.write(str(tmp_path / "gap.c3d"))
    with pytest.raises(
        DataError, match=r"keypoint 'elbow' is NaN/inf in 1 frame\(s\), first at frame 12"
    ):
        read_c3d(tmp_path / "gap.c3d")


def test_bvh_missing_joint(tmp_path) -> None:
    _t, q = motion(10)
    write_bvh(tmp_path / "m.bvh", q)
    with pytest.raises(DataError, match=r"no joint for 'elbow' of the right arm") as exc:
        read_bvh(tmp_path / "m.bvh", arm="right")
    assert "--bvh-joint elbow=<name>" in str(exc.value)
    assert "[demonstrations] joints = { elbow = " in str(exc.value)


def test_mixamo_names(tmp_path) -> None:
    _t, q = motion(40)
    write_bvh(tmp_path / "mixamo.bvh", q, prefix="mixamorig:")
    proj = read_bvh(tmp_path / "mixamo.bvh")
    np.testing.assert_allclose(proj.joints, q, atol=1e-5)
    explicit = read_bvh(
        tmp_path / "mixamo.bvh", joints={"elbow": "mixamorig:LeftForeArm", "hips": "Hips"}
    )
    np.testing.assert_allclose(explicit.joints, q, atol=1e-5)


def _write_hand_c3d(path, rot: Rotation, origin: np.ndarray, names=("LWRA", "LWRB", "LFIN")):
    """Wrist bar (6 cm) and hand marker (8 cm along the hand) of a hand frame, in mm; the
    bar rolled 0.35 rad about the hand's x axis and leaning toward the hand (the lean is
    taken out: y is the bar made orthogonal to x)."""
    ezc3d = pytest.importorskip("ezc3d")
    bar = np.array([10.0, 30.0 * np.cos(0.35), 30.0 * np.sin(0.35)])
    back = np.array([-5.0, 0.0, 0.0])
    local = {"a": bar + back, "b": back - bar, "h": np.array([80.0, 0, 0])}
    world = [origin + rot.apply(local[k]) for k in ("a", "b", "h")]
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [FPS]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(f"Sub:{m}" for m in names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, len(names), len(origin)))
    data[:3] = np.stack([v.T for v in world], axis=1)
    c3d["data"]["points"] = data
    c3d.write(str(path))


def test_c3d_hand_frame_from_three_markers(tmp_path) -> None:
    n = 30
    rot = Rotation.from_rotvec(np.outer(np.linspace(0, 1.5, n), [0.3, 0.8, -0.5]))
    origin = np.column_stack(
        [np.linspace(0, 300, n), 1000 + 0 * np.arange(n), 50 + 0 * np.arange(n)]
    )
    _write_hand_c3d(tmp_path / "h.c3d", rot, origin)
    t, o, frames = c3d_hand_frames(tmp_path / "h.c3d")
    np.testing.assert_allclose(t, np.arange(n) / FPS)
    np.testing.assert_allclose(o, origin + rot.apply([-5.0, 0, 0]), atol=1e-3)  # float32
    truth = rot * Rotation.from_rotvec([0.35, 0.0, 0.0])  # the bar's roll about x stays
    err = (truth.inv() * Rotation.from_matrix(frames)).magnitude()
    assert np.degrees(err).max() < 1e-3
    _write_hand_c3d(tmp_path / "r.c3d", rot, origin, names=("RWRA", "RWRB", "RFIN"))
    with pytest.raises(DataError, match=r"no marker\(s\) \['LWRA', 'LWRB', 'LFIN'\] for the left"):
        c3d_hand_frames(tmp_path / "r.c3d")
    _, _, right = c3d_hand_frames(tmp_path / "r.c3d", arm="right")
    assert np.abs(right - frames).max() < 1e-6
    _, _, named = c3d_hand_frames(
        tmp_path / "r.c3d", markers={"wrist_a": "RWRA", "wrist_b": "RWRB", "hand": "RFIN"}
    )
    assert np.array_equal(named, right)


def test_c3d_markers_missing_for_the_hand_are_named(tmp_path) -> None:
    q = motion(20)[1]
    write_c3d(tmp_path / "m.c3d", q)  # Plug-in Gait arm markers, no LFIN
    with pytest.raises(DataError, match=r"no marker\(s\) \['LFIN'\] for the left hand's frame"):
        c3d_hand_frames(tmp_path / "m.c3d")


def test_real_bvh_hand_rotation_agrees_with_bvhio(shared_dir) -> None:
    """The Bandai Namco take (../shared/realdata, right arm): the hand's world rotation
    vs bvhio's hierarchy, every frame (bench/bench_orientation_readers.py: max 4e-5 deg)."""
    bvhio = pytest.importorskip("bvhio")
    path = shared_dir / "realdata" / "dataset-1_bye_normal_001.bvh"
    if not path.is_file():
        pytest.skip(f"needs ../shared ({path})")
    joints = {"shoulder": "UpperArm_R", "elbow": "LowerArm_R", "wrist": "Hand_R",
              "other_shoulder": "UpperArm_L"}  # fmt: skip
    t, _, frames = bvh_keypoints(path, arm="right", joints=joints, rotations=True)
    root = bvhio.readAsHierarchy(str(path))
    root.loadRestPose(recursive=True)
    rest = _bvhio_world(root.filter("Hand_R")[0])
    err = []
    for f in range(0, t.size, 5):
        root.loadPose(f, recursive=True)
        ref = _bvhio_world(root.filter("Hand_R")[0]) * rest.inv()
        err.append((ref.inv() * Rotation.from_matrix(frames["wrist"][f])).magnitude())
    assert np.degrees(max(err)) < 1e-3
