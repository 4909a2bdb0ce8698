"""Tests for lpalfd.data.rosbag: babbling from ROS 1 / ROS 2 (sqlite3, MCAP) bags."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.data.rosbag import pair_by_time, read_bag_babbling
from lpalfd.exceptions import ConfigError, DataError, LpalfdWarning
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach.io import read_babbling, write_csv

rosbags = pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ARM = load_arm("pr2")
NAMES = list(ARM.joint_names)
DURATION = 4.0
TOL = 0.006


def q_of(t: np.ndarray) -> np.ndarray:
    mid, half = (ARM.lower + ARM.upper) / 2, (ARM.upper - ARM.lower) / 3
    return mid + half * np.sin(np.outer(t, [0.7, 1.1, 1.3, 0.9]) + np.arange(4.0))


def write_bag(
    path,
    kind: str = "ros2",
    pose_type: str = "PoseStamped",
    *,
    zero_stamps: bool = False,
    static: bool = False,
    joint_clock: float = 0.0,
    derived_lag: float | None = None,
) -> None:
    """JointState at 100 Hz, end-effector pose at 30 Hz (clocks offset by 1.7 ms).

    ``joint_clock`` (s) is added to the joint header stamps only: a robot whose clock is
    not the recorder's (the Franka bag's joint stamps are 203.6 s ahead).
    An unstamped ``pose_type`` (``Pose``, ``Point``, ``Transform``) has no header.
    ``derived_lag`` (s): instead, every third joint sample's exact FK is published that
    much later (a node computing the pose from the joint states it received)."""
    store = get_typestore(Stores.ROS2_HUMBLE if kind != "ros1" else Stores.ROS1_NOETIC)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    tj = np.arange(0.0, DURATION, 0.01) + 100.0
    tp = np.arange(0.0, DURATION, 1 / 30) + 100.0017
    if derived_lag is not None:
        tp = tj[::3] + derived_lag
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        writer, ser = Writer(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, ser = Writer(path, version=8, storage_plugin=plugin), store.serialize_cdr

    def header(t: float, frame: str = "base"):
        t = 0.0 if zero_stamps else t
        sec = int(t)
        if kind == "ros1":
            return Header(
                seq=0, stamp=Time(sec=sec, nanosec=round((t - sec) * 1e9)), frame_id=frame
            )
        return Header(stamp=Time(sec=sec, nanosec=round((t - sec) * 1e9)), frame_id=frame)

    Point = T["geometry_msgs/msg/Point"]
    Quat = T["geometry_msgs/msg/Quaternion"]
    with writer:
        cj = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        mtype = f"geometry_msgs/msg/{pose_type}"
        cp = writer.add_connection("/ee", mtype, typestore=store)
        events = [(t, "j") for t in tj] + [(t, "p") for t in tp]
        for t, what in sorted(events):
            stamp_ns = round(t * 1e9) + 2_000_000  # log time: received 2 ms later
            if what == "j":
                # names in another order than NAMES: the reader must reorder them
                order = [3, 0, 2, 1]
                q = q_of(np.array([0.0 if static else t - 100.0]))[0]
                msg = T["sensor_msgs/msg/JointState"](
                    header=header(t + joint_clock),
                    name=[NAMES[i] for i in order],
                    position=q[order],
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                writer.write(cj, stamp_ns, ser(msg, "sensor_msgs/msg/JointState"))
            else:
                t_q = t - (derived_lag or 0.0)
                x = ARM.fk(q_of(np.array([0.0 if static else t_q - 100.0])))[0]
                point = Point(x=x[0], y=x[1], z=x[2])
                if pose_type == "Point":
                    msg = point
                elif pose_type == "Pose":
                    msg = T[mtype](position=point, orientation=Quat(x=0, y=0, z=0, w=1))
                elif pose_type == "Transform":
                    msg = T[mtype](
                        translation=T["geometry_msgs/msg/Vector3"](x=x[0], y=x[1], z=x[2]),
                        rotation=Quat(x=0, y=0, z=0, w=1),
                    )
                elif pose_type == "PoseStamped":
                    pose = T["geometry_msgs/msg/Pose"](
                        position=Point(x=x[0], y=x[1], z=x[2]), orientation=Quat(x=0, y=0, z=0, w=1)
                    )
                    msg = T[mtype](header=header(t), pose=pose)
                else:
                    tr = T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=x[0], y=x[1], z=x[2]),
                        rotation=Quat(x=0, y=0, z=0, w=1),
                    )
                    msg = T[mtype](header=header(t), child_frame_id="tool", transform=tr)
                writer.write(cp, stamp_ns, ser(msg, mtype))


@pytest.mark.parametrize(("kind", "name"), [("ros2", "bag2"), ("mcap", "bagm"), ("ros1", "b.bag")])
def test_bag_pairs_like_the_csv(tmp_path, kind, name) -> None:
    path = tmp_path / name
    write_bag(path, kind)
    q, x, names = read_bag_babbling(path, pose_topic="/ee", joints=NAMES, tolerance=TOL)
    assert names == NAMES
    assert q.shape[0] == pytest.approx(DURATION * 30, abs=1) and x.shape == (q.shape[0], 3)
    # the equivalent CSV: every joint message, x = fk(q)
    tj = np.arange(0.0, DURATION, 0.01)
    csv = write_csv(
        tmp_path / "b.csv", [*NAMES, "x", "y", "z"], np.column_stack([q_of(tj), ARM.fk(q_of(tj))])
    )
    qc, xc, _ = read_babbling(csv, NAMES)
    # same q: every paired q is one of the CSV's samples
    d = np.abs(q[:, None, :] - qc[None, :, :]).max(axis=2).min(axis=1)
    assert d.max() < 1e-12
    # x within the pairing tolerance: |fk(q) - x| <= end-effector speed * tolerance
    speed = np.linalg.norm(np.diff(xc, axis=0), axis=1).max() / 0.01
    err = np.linalg.norm(ARM.fk(q) - x, axis=1)
    assert err.max() <= speed * TOL
    assert err.max() > 0  # really paired across streams, not identical samples


def test_transform_stamped_and_log_time(tmp_path) -> None:
    path = tmp_path / "bagt"
    write_bag(path, "ros2", "TransformStamped")
    q, x, names = read_bag_babbling(path, pose_topic="/ee", tolerance=TOL, time_source="log")
    assert names == [NAMES[i] for i in (3, 0, 2, 1)]  # the messages' order by default
    assert q.shape[0] > 100
    q = q[:, [names.index(n) for n in NAMES]]
    assert np.linalg.norm(ARM.fk(q) - x, axis=1).max() < 0.01


@pytest.mark.parametrize("pose_type", ["Pose", "Point", "Transform"])
@pytest.mark.parametrize(("kind", "name"), [("ros1", "b.bag"), ("ros2", "bag2")])
def test_unstamped_pose_pairs_by_receive_time(tmp_path, kind, name, pose_type) -> None:
    """An unstamped pose is paired by receive time, and so is the joint stream: its header
    stamps are on another clock (203.6 s ahead) and would pair nothing."""
    path = tmp_path / name
    write_bag(path, kind, pose_type, joint_clock=203.6)
    with pytest.warns(
        LpalfdWarning, match=r"no header stamp\): pairing it with '/joint_states' by"
    ):
        q, x, names = read_bag_babbling(path, pose_topic="/ee", joints=NAMES, tolerance=TOL)
    assert names == NAMES
    assert q.shape[0] == pytest.approx(DURATION * 30, abs=1)
    err = np.linalg.norm(ARM.fk(q) - x, axis=1)
    assert 0 < err.max() < 0.01
    # stamped poses with joints on that clock pair nothing by header stamps (4 s of data)
    write_bag(tmp_path / "s2", "ros2", "PoseStamped", joint_clock=203.6)
    with pytest.raises(DataError, match=r"closest: 199.6 s"):
        read_bag_babbling(tmp_path / "s2", pose_topic="/ee", tolerance=TOL)


def test_unstamped_pose_with_log_time_given_does_not_warn(tmp_path) -> None:
    import warnings

    write_bag(tmp_path / "b.bag", "ros1", "Pose")
    with warnings.catch_warnings():
        warnings.simplefilter("error", LpalfdWarning)
        q, _, _ = read_bag_babbling(
            tmp_path / "b.bag", pose_topic="/ee", tolerance=TOL, time_source="log"
        )
    assert q.shape[0] > 100


def test_pairing_previous_takes_the_latest_joint_sample() -> None:
    tj = np.array([0.0, 0.1, 0.2, 0.3])
    tp = np.array([0.09, 0.19, 0.35, 0.31])
    ij, ip = pair_by_time(tj, tp, 0.1, "previous")
    # 0.09 -> 0.0 (not the nearer 0.1); 0.19 -> 0.1; 0.31 and 0.35 both claim 0.3: 0.31 keeps it
    assert ij.tolist() == [0, 1, 3] and ip.tolist() == [0, 1, 3]
    ij, ip = pair_by_time(tj, tp, 0.1, "nearest")
    assert ij.tolist() == [1, 2, 3] and ip.tolist() == [0, 1, 3]
    ij, _ = pair_by_time(np.array([0.5]), np.array([0.45]), 1.0, "previous")
    assert ij.size == 0  # no joint sample before the pose


def test_pairing_previous_in_a_bag(tmp_path) -> None:
    """Poses computed from a joint sample and received 7 ms later (joints at 100 Hz): the
    nearest joint sample is the next one, 'previous' takes the one the pose came from."""
    write_bag(tmp_path / "b.bag", "ros1", "Pose", derived_lag=0.007)
    opts = {"pose_topic": "/ee", "joints": NAMES, "tolerance": 0.009, "time_source": "log"}
    q, x, _ = read_bag_babbling(tmp_path / "b.bag", pairing="previous", **opts)
    qn, xn, _ = read_bag_babbling(tmp_path / "b.bag", **opts)
    assert q.shape[0] == qn.shape[0] == pytest.approx(DURATION * 100 / 3, abs=1)
    assert np.linalg.norm(ARM.fk(q) - x, axis=1).max() < 1e-12  # exact pairs
    # nearest: one sample late, but for the last pose (no later joint sample)
    assert np.sum(np.linalg.norm(ARM.fk(qn) - xn, axis=1) > 1e-3) == qn.shape[0] - 1
    with pytest.raises(ConfigError, match="pairing must be 'nearest' or 'previous'"):
        read_bag_babbling(tmp_path / "b.bag", pose_topic="/ee", pairing="latest")


def test_bag_errors(tmp_path) -> None:
    path = tmp_path / "bag2"
    write_bag(path, "ros2")
    with pytest.raises(DataError, match=r"no topic '/tool_pose' in the bag; topics: /ee") as exc:
        read_bag_babbling(path, pose_topic="/tool_pose")
    assert "\n" not in str(exc.value)
    with pytest.raises(DataError, match=r"topic '/ee' is geometry_msgs/msg/PoseStamped, expected"):
        read_bag_babbling(path, joint_topic="/ee", pose_topic="/ee")
    with pytest.raises(DataError, match=r"joint\(s\) \['elbow'\] not in"):
        read_bag_babbling(path, pose_topic="/ee", joints=[NAMES[0], "elbow"])
    with pytest.raises(DataError, match="no '/ee' message within 1e-05 s"):
        read_bag_babbling(path, pose_topic="/ee", tolerance=1e-5)
    with pytest.raises(FileNotFoundError):
        read_bag_babbling(tmp_path / "nope", pose_topic="/ee")


def test_pair_by_time_one_to_one() -> None:
    tj = np.array([0.0, 0.1, 0.2])
    tp = np.array([0.01, 0.02, 0.19, 0.5])
    ij, ip = pair_by_time(tj, tp, 0.05)
    assert ij.tolist() == [0, 2] and ip.tolist() == [0, 2]


def test_no_spurious_warnings(tmp_path) -> None:
    import warnings

    path = tmp_path / "bag2"
    write_bag(path, "ros2")
    with warnings.catch_warnings():
        warnings.simplefilter("error", LpalfdWarning)
        read_bag_babbling(path, pose_topic="/ee", tolerance=TOL)


def test_zero_stamps_fall_back_to_log_time(tmp_path) -> None:
    path = tmp_path / "bagz"
    write_bag(path, "ros2", zero_stamps=True)
    with pytest.warns(LpalfdWarning, match="header stamps of .* are all zero"):
        q, x, _ = read_bag_babbling(path, pose_topic="/ee", joints=NAMES, tolerance=TOL)
    assert q.shape[0] > 100
    assert np.linalg.norm(ARM.fk(q) - x, axis=1).max() < 0.01


def test_static_robot_duplicates_dropped(tmp_path) -> None:
    path = tmp_path / "bags"
    write_bag(path, "ros2", static=True)
    with pytest.warns(LpalfdWarning, match="repeat the joint values"):
        q, _, _ = read_bag_babbling(path, pose_topic="/ee", tolerance=TOL)
    assert q.shape[0] == 1


def test_bare_mcap_file(tmp_path) -> None:
    """An MCAP recording without the rosbag2 metadata.yaml (e.g. from Foxglove)."""
    write_bag(tmp_path / "bagm", "mcap")
    (tmp_path / "bagm" / "metadata.yaml").unlink()
    q, x, _ = read_bag_babbling(
        tmp_path / "bagm" / "bagm.mcap", pose_topic="/ee", joints=NAMES, tolerance=TOL
    )
    assert q.shape[0] == pytest.approx(DURATION * 30, abs=1)
    assert np.linalg.norm(ARM.fk(q) - x, axis=1).max() < 0.01


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(0, 10), min_size=1, max_size=40),
    st.lists(st.floats(0, 10), min_size=1, max_size=40),
    st.floats(0.001, 1.0),
)
def test_pairs_are_within_tolerance_and_one_to_one(tj, tp, tol) -> None:
    """Property: every pair is within the tolerance, no sample is used twice, pose order."""
    tj, tp = np.array(tj), np.array(tp)
    ij, ip = pair_by_time(tj, tp, tol)
    assert np.all(np.abs(tj[ij] - tp[ip]) <= tol)
    assert len(set(ij.tolist())) == ij.size and len(set(ip.tolist())) == ip.size
    assert np.all(np.diff(ip) > 0)


def test_damaged_bag_is_one_line(tmp_path) -> None:
    """Flipped bytes: rosbags' ReaderError / AnyReaderError / AssertionError /
    UnicodeDecodeError were tracebacks (issue 26; 23 of 40 such files before)."""
    from lpalfd.exceptions import LpalfdError

    write_bag(tmp_path / "b.bag", "ros1")
    good = (tmp_path / "b.bag").read_bytes()
    refused = 0
    for seed in range(12):
        data = bytearray(good)
        rng = np.random.default_rng(seed)
        for i in rng.integers(0, len(data), (1, 5, 50, 400)[seed % 4]):
            data[i] ^= 0xFF
        (tmp_path / "bad.bag").write_bytes(bytes(data))
        try:
            read_bag_babbling(tmp_path / "bad.bag", pose_topic="/ee", tolerance=TOL)
        except LpalfdError as exc:  # anything else fails the test with its traceback
            assert "bad.bag" in str(exc) and "\n" not in str(exc), str(exc)
            refused += 1
    assert refused >= 8


def test_absurd_joint_value_named(tmp_path, monkeypatch) -> None:
    """A 1e300 joint value fitted, then crashed at the save (issue 26)."""
    here = __import__(__name__)
    real = q_of

    def spiked(t):
        q = real(t)
        q[:, 2] = np.where(np.abs(t - 1.5) < 0.005, 1e300, q[:, 2])
        return q

    monkeypatch.setattr(here, "q_of", spiked)
    write_bag(tmp_path / "b2", "ros2")
    with pytest.raises(DataError, match=rf"joint position '{NAMES[2]}' = 1e\+300 is beyond"):
        read_bag_babbling(tmp_path / "b2", pose_topic="/ee", tolerance=TOL)


def test_still_bag_joint_named(tmp_path, monkeypatch) -> None:
    """A joint that never moves: named, not 'joint 1' (issue 26)."""
    from lpalfd.teach.workflow import read_robot_babbling

    here = __import__(__name__)
    real = q_of

    def still(t):
        q = real(t)
        q[:, 1] = 0.3
        return q

    monkeypatch.setattr(here, "q_of", still)
    write_bag(tmp_path / "b3", "ros2")
    with pytest.raises(DataError, match=rf"joint column '{NAMES[1]}' does not move"):
        read_robot_babbling(tmp_path / "b3", NAMES, bag={"pose_topic": "/ee", "tolerance": TOL})


def test_bag_message_bound(tmp_path, monkeypatch) -> None:
    """Messages are bounded while read (each is kept until the pairing)."""
    from lpalfd.data import rosbag
    from lpalfd.exceptions import ResourceLimitError

    monkeypatch.setattr(rosbag, "MAX_BAG_MESSAGES", 50)
    write_bag(tmp_path / "b4", "ros2")
    with pytest.raises(ResourceLimitError, match=r"messages of '/joint_states' = 51 exceeds"):
        read_bag_babbling(tmp_path / "b4", pose_topic="/ee", tolerance=TOL)


def test_a_bag_is_a_recording_its_pairs_keep_their_times(tmp_path) -> None:
    """Issue 24: a bag's pairs carry the time of their joint message, so fit treats the
    bag as a recording (lag, blocked hold-outs) as it does a CSV with a t column."""
    from lpalfd.teach.workflow import babbling_times, read_robot_babbling

    write_bag(tmp_path / "b.bag", "ros1", "Pose", derived_lag=0.007)
    opts = {"pose_topic": "/ee", "joints": NAMES, "tolerance": 0.009, "time_source": "log"}
    q, _, _, t = read_bag_babbling(tmp_path / "b.bag", pairing="previous", return_times=True,
                                   **opts)  # fmt: skip
    assert t.shape == (q.shape[0],) and np.all(np.diff(t) > 0)
    # a pose every third joint message (100 Hz): pairs 30 ms apart
    np.testing.assert_allclose(np.diff(t), 0.03, atol=1e-6)
    bag = {k: v for k, v in opts.items() if k != "joints"} | {"pairing": "previous"}
    q2, _, table = read_robot_babbling(tmp_path / "b.bag", NAMES, bag=bag)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(babbling_times(table), t)
    assert table.dropped == []
