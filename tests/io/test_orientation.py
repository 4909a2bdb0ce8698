"""The end-effector's orientation in babbling and demonstration tables (issue 27, step 2):
quaternion columns ``qx, qy, qz, qw`` (scalar last) beside ``x, y, z``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lpalfd.exceptions import DataError
from lpalfd.io.tables import crop_demo, read_babbling, read_demo, write_csv
from lpalfd.taskspace.rotations import QUAT_TOLERANCE, angle_between, from_quaternions

JOINTS = ["j1", "j2"]
POSE_COLS = ["x", "y", "z", "qx", "qy", "qz", "qw"]


def _babbling(n: int = 30, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, size=(n, 2))
    x = rng.uniform(-0.5, 0.5, size=(n, 3))
    quat = Rotation.random(n, random_state=seed).as_quat()
    return q, x, quat


def _write(path, q, x, quat, extra: dict | None = None):
    cols, data = [*JOINTS, *POSE_COLS], [q, x, quat]
    for k, v in (extra or {}).items():
        cols.append(k)
        data.append(np.asarray(v)[:, None])
    return write_csv(path, cols, np.column_stack(data))


def test_babbling_orientation_is_opt_in_and_equals_the_quaternions(tmp_path) -> None:
    q, x, quat = _babbling()
    quat[::3] *= -1  # the sign of a quaternion does not matter
    path = _write(tmp_path / "b.csv", q, x, quat, {"t": np.arange(q.shape[0]) * 0.1})
    out = read_babbling(path, JOINTS)
    assert len(out) == 3  # the default: today's result, the quaternion columns ignored
    q0, x0, _ = out
    q1, x1, rot, table = read_babbling(path, JOINTS, orientation=True)
    assert np.array_equal(q0, q1) and np.array_equal(x0, x1)
    assert rot.shape == (q.shape[0], 3, 3)
    truth = Rotation.from_quat(quat).as_matrix()
    assert np.abs(rot - truth).max() < 1e-12
    assert np.abs(rot @ np.swapaxes(rot, 1, 2) - np.eye(3)).max() < 1e-12
    assert table.columns[-1] == "t"


def test_position_only_file_reads_as_before(tmp_path) -> None:
    q, x, _ = _babbling()
    p = write_csv(tmp_path / "b.csv", [*JOINTS, "x", "y", "z"], np.column_stack([q, x]))
    qa, xa, _ = read_babbling(p, JOINTS)
    assert np.array_equal(qa, q) and np.array_equal(xa, x)
    with pytest.raises(DataError, match=r"missing column\(s\) \['qx', 'qy', 'qz', 'qw'\].*scalar"):
        read_babbling(p, JOINTS, orientation=True)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ([0.0, 0.0, 0.0, 0.0], "line 6: a zero quaternion"),
        ([0.0, 0.0, 0.0, 1.5], "line 6: a quaternion of norm 1.5"),
        ([90.0, 0.0, 45.0, 1.0], "line 6: a quaternion of norm 100.628"),
    ],
)
def test_bad_quaternion_is_one_line_naming_the_line(tmp_path, bad, match) -> None:
    q, x, quat = _babbling()
    quat[4] = bad  # the 5th data row: line 6 (the header is line 1)
    path = _write(tmp_path / "b.csv", q, x, quat)
    read_babbling(path, JOINTS)  # not read unless asked for
    with pytest.raises(DataError, match=match) as info:
        read_babbling(path, JOINTS, orientation=True)
    assert "\n" not in str(info.value) and "b.csv" in str(info.value)


def test_nearly_unit_quaternion_is_normalised(tmp_path) -> None:
    q, x, quat = _babbling()
    quat[2] *= 1 + 0.5 * QUAT_TOLERANCE
    quat = np.round(quat, 3)  # written with 3 decimals
    path = _write(tmp_path / "b.csv", q, x, quat)
    _, _, rot, _ = read_babbling(path, JOINTS, orientation=True)
    assert np.abs(np.linalg.det(rot) - 1).max() < 1e-12
    assert np.degrees(angle_between(rot, Rotation.from_quat(quat).as_matrix())).max() < 1e-9


def test_duplicates_dropped_keep_rotations_in_step(tmp_path) -> None:
    q, x, quat = _babbling()
    q[7], x[7] = q[3], x[3]
    path = _write(tmp_path / "b.csv", q, x, quat)
    with pytest.raises(DataError, match="line 9 repeats line 5"):
        read_babbling(path, JOINTS, orientation=True)
    qa, _, rot, table = read_babbling(path, JOINTS, orientation=True, drop_invalid=True)
    keep = np.r_[0:7, 8 : q.shape[0]]
    assert np.array_equal(qa, q[keep]) and table.dropped == [(9, "duplicated sample")]
    assert np.abs(rot - Rotation.from_quat(quat[keep]).as_matrix()).max() < 1e-12


def test_npz_quaternion_columns_and_array(tmp_path) -> None:
    q, x, quat = _babbling()
    truth = Rotation.from_quat(quat).as_matrix()
    cols = dict(zip(["qx", "qy", "qz", "qw"], quat.T, strict=True))
    np.savez(tmp_path / "a.npz", j1=q[:, 0], j2=q[:, 1], x=x, **cols)
    np.savez(tmp_path / "b.npz", q=q, joints=np.array(JOINTS), x=x, quat=quat)
    for name in ("a.npz", "b.npz"):
        _, xa, rot, _ = read_babbling(tmp_path / name, JOINTS, orientation=True)
        assert np.array_equal(xa, x) and np.abs(rot - truth).max() < 1e-12
    bad = quat.copy()
    bad[3] = 0
    np.savez(tmp_path / "c.npz", q=q, joints=np.array(JOINTS), x=x, quat=bad)
    with pytest.raises(DataError, match=r"c.npz: row 3: a zero quaternion"):
        read_babbling(tmp_path / "c.npz", JOINTS, orientation=True)
    np.savez(tmp_path / "d.npz", q=q, joints=np.array(JOINTS), x=x, quat=quat[:, :3])
    with pytest.raises(DataError, match="'quat' must have 4 columns"):
        read_babbling(tmp_path / "d.npz", JOINTS, orientation=True)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    sign=st.sampled_from([-1.0, 1.0]),
    scale=st.floats(1 - 0.9 * QUAT_TOLERANCE, 1 + 0.9 * QUAT_TOLERANCE),
)
def test_from_quaternions_sign_and_scale_do_not_matter(seed, sign, scale) -> None:
    quat = Rotation.random(5, random_state=seed).as_quat()
    ref = Rotation.from_quat(quat).as_matrix()
    got = from_quaternions(sign * scale * quat)
    assert np.abs(got - ref).max() < 1e-12


def _demo_file(tmp_path, n: int = 40, orientation: bool = True, name: str = "pen.csv"):
    t = np.arange(n) * 0.02
    pts = np.column_stack([0.3 + 0.1 * t, 0.2 * t, 0.1 + 0 * t])
    rot = Rotation.from_rotvec(np.outer(np.linspace(0, np.pi / 2, n), [1.0, 0, 0]))
    quat = rot.as_quat()
    if not orientation:
        return write_csv(tmp_path / name, ["t", "x", "y", "z"], np.column_stack([t, pts])), pts
    cols = ["t", "x", "y", "z", "qw", "qx", "qy", "qz"]  # any column order
    data = np.column_stack([t, pts, quat[:, 3], quat[:, :3]])
    return write_csv(tmp_path / name, cols, data), rot.as_matrix()


def test_pose_demonstration(tmp_path) -> None:
    path, truth = _demo_file(tmp_path)
    demo = read_demo(path, ["a", "b"])
    assert demo.kind == "task" and demo.has_orientation
    assert demo.points.shape == (40, 3) and demo.orientations.shape == (40, 3, 3)
    assert np.abs(demo.orientations - truth).max() < 1e-12
    cropped = crop_demo(demo, "5f", "14f")
    assert np.array_equal(cropped.orientations, demo.orientations[5:15])
    assert np.array_equal(cropped.points, demo.points[5:15])


def test_position_demonstration_has_no_orientation(tmp_path) -> None:
    path, pts = _demo_file(tmp_path, orientation=False)
    demo = read_demo(path, ["a", "b"])
    assert demo.orientations is None and not demo.has_orientation
    assert np.array_equal(demo.points, pts)
    assert crop_demo(demo, "1f").orientations is None


def test_partial_quaternion_names_the_pose_form(tmp_path) -> None:
    t = np.arange(10) * 0.02
    path = write_csv(
        tmp_path / "d.csv", ["t", "x", "y", "z", "qx", "qw"], np.column_stack([t] + [t * 0] * 5)
    )
    with pytest.raises(DataError, match=r"cannot tell.*'qx', 'qy', 'qz', 'qw'\].*scalar last"):
        read_demo(path, ["a", "b"])


def test_pose_demonstration_bad_quaternion_line(tmp_path) -> None:
    t = np.arange(10) * 0.02
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (10, 1))
    quat[6] = [0.0, 0.0, 0.0, 0.5]
    path = write_csv(
        tmp_path / "d.csv", ["t", "x", "y", "z", "qx", "qy", "qz", "qw"],
        np.column_stack([t, t, t, t, quat]),
    )  # fmt: skip
    with pytest.raises(DataError, match=r"d.csv: line 8: a quaternion of norm 0.5"):
        read_demo(path, ["a", "b"])
