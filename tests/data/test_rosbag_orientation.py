"""The end-effector's orientation from ROS bags (issue 27, step 2): Pose, PoseStamped,
PoseWithCovarianceStamped, Transform, TransformStamped and TF messages keep it when asked."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.data.rosbag import read_bag_babbling
from lpalfd.exceptions import DataError
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace.rotations import angle_between

rosbags = pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ARM = load_arm("pr2")
NAMES = list(ARM.joint_names)


def q_of(t: np.ndarray) -> np.ndarray:
    mid, half = (ARM.lower + ARM.upper) / 2, (ARM.upper - ARM.lower) / 3
    return mid + half * np.sin(np.outer(t, [0.7, 1.1, 1.3, 0.9]) + np.arange(4.0))


def write_bag(path, kind: str, pose_type: str, *, bad_quat_at: int | None = None) -> None:
    """Joint states at 100 Hz; the tool pose (position and orientation: the arm's FK) of
    every third joint sample, stamped (and logged) at that sample's time. Every other
    quaternion has its sign flipped (the same rotation)."""
    from scipy.spatial.transform import Rotation

    store = get_typestore(Stores.ROS2_HUMBLE if kind != "ros1" else Stores.ROS1_NOETIC)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    tj = np.arange(0.0, 0.6, 0.01) + 100.0
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        writer, ser = Writer(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer

        writer, ser = Writer(path, version=8), store.serialize_cdr

    def header(t: float):
        sec = int(t)
        stamp = Time(sec=sec, nanosec=round((t - sec) * 1e9))
        if kind == "ros1":
            return Header(seq=0, stamp=stamp, frame_id="base")
        return Header(stamp=stamp, frame_id="base")

    Vec, Quat = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    tf_kind = pose_type == "TFMessage"
    mtype = "tf2_msgs/msg/TFMessage" if tf_kind else f"geometry_msgs/msg/{pose_type}"
    with writer:
        cj = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        cp = writer.add_connection("/ee", mtype, typestore=store)
        for i, t in enumerate(tj):
            q = q_of(np.array([t - 100.0]))[0]
            msg = T["sensor_msgs/msg/JointState"](
                header=header(t), name=NAMES, position=q, velocity=np.zeros(0),
                effort=np.zeros(0),
            )  # fmt: skip
            ns = round(t * 1e9)
            writer.write(cj, ns, ser(msg, "sensor_msgs/msg/JointState"))
            if i % 3:
                continue
            pos, rot = ARM.fk_pose(q)
            xyzw = Rotation.from_matrix(rot).as_quat() * (-1.0 if i % 2 else 1.0)
            if bad_quat_at is not None and i // 3 == bad_quat_at:
                xyzw = np.zeros(4)
            point = T["geometry_msgs/msg/Point"](x=pos[0], y=pos[1], z=pos[2])
            quat = Quat(x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])
            pose = T["geometry_msgs/msg/Pose"](position=point, orientation=quat)
            tr = T["geometry_msgs/msg/Transform"](
                translation=Vec(x=pos[0], y=pos[1], z=pos[2]), rotation=quat
            )
            if pose_type == "Pose":
                m = pose
            elif pose_type == "Transform":
                m = tr
            elif pose_type == "Point":
                m = point
            elif pose_type == "PoseStamped":
                m = T[mtype](header=header(t), pose=pose)
            elif pose_type == "PoseWithCovarianceStamped":
                cov = T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36))
                m = T[mtype](header=header(t), pose=cov)
            else:
                ts = T["geometry_msgs/msg/TransformStamped"]
                m = ts(header=header(t), child_frame_id="tool", transform=tr)
                if tf_kind:  # another frame first: the reader must pick the child frame
                    other = T["geometry_msgs/msg/Transform"](
                        translation=Vec(x=9.0, y=9.0, z=9.0), rotation=Quat(x=1, y=0, z=0, w=0)
                    )
                    m = T[mtype](
                        transforms=[
                            ts(header=header(t), child_frame_id="other", transform=other),
                            m,
                        ]
                    )
            writer.write(cp, ns, ser(m, mtype))


TYPES = ["PoseStamped", "PoseWithCovarianceStamped", "TransformStamped", "TFMessage",
         "Pose", "Transform"]  # fmt: skip


@pytest.mark.parametrize("pose_type", TYPES)
def test_bag_orientation_equals_the_arms_frame(tmp_path, pose_type) -> None:
    path = tmp_path / "bag2"
    write_bag(path, "ros2", pose_type)
    opts = {"pose_topic": "/ee", "tolerance": 0.004, "time_source": "log"}
    if pose_type == "TFMessage":
        opts["child_frame"] = "tool"
    q0, x0, names0 = read_bag_babbling(path, **opts)  # the default: position only
    q, x, rot, names, t = read_bag_babbling(path, orientation=True, return_times=True, **opts)
    assert np.array_equal(q0, q) and np.array_equal(x0, x) and names0 == names == NAMES
    assert q.shape[0] == 20 and rot.shape == (20, 3, 3) and t.shape == (20,)
    pos, truth = ARM.fk_pose(q)
    assert np.abs(pos - x).max() < 1e-12
    assert np.degrees(angle_between(truth, rot)).max() < 1e-6


def test_ros1_bag_orientation(tmp_path) -> None:
    path = tmp_path / "b.bag"
    write_bag(path, "ros1", "PoseStamped")
    q, _, rot, _ = read_bag_babbling(path, pose_topic="/ee", tolerance=0.004, orientation=True)
    assert np.degrees(angle_between(ARM.fk_pose(q)[1], rot)).max() < 1e-6


def test_point_topic_has_no_orientation(tmp_path) -> None:
    path = tmp_path / "bag2"
    write_bag(path, "ros2", "Point")
    read_bag_babbling(path, pose_topic="/ee", tolerance=0.004, time_source="log")
    with pytest.raises(DataError, match=r"is geometry_msgs/msg/Point, which has no orientation"):
        read_bag_babbling(path, pose_topic="/ee", time_source="log", orientation=True)


def test_zero_quaternion_names_the_message(tmp_path) -> None:
    path = tmp_path / "bag2"
    write_bag(path, "ros2", "PoseStamped", bad_quat_at=5)
    read_bag_babbling(path, pose_topic="/ee", tolerance=0.004)  # position only: read
    with pytest.raises(DataError, match=r"'/ee' message 5 \(orientation\): a zero quaternion"):
        read_bag_babbling(path, pose_topic="/ee", tolerance=0.004, orientation=True)


def test_registry_reads_a_bags_orientation(tmp_path) -> None:
    from lpalfd.teach.workflow import read_robot_babbling

    path = tmp_path / "bag2"
    write_bag(path, "ros2", "PoseStamped")
    bag = {"pose_topic": "/ee", "tolerance": 0.004}
    q0, x0, table0 = read_robot_babbling(path, NAMES, bag=bag)
    q, x, rot, table = read_robot_babbling(path, NAMES, bag=bag, orientation=True)
    assert np.array_equal(q0, q) and np.array_equal(x0, x)
    assert table.columns == ["t"] and np.array_equal(table0.data, table.data)
    assert np.degrees(angle_between(ARM.fk_pose(q)[1], rot)).max() < 1e-6
