"""The reader registries: a file goes to the reader that claims it, and a file none
claims is refused in one line naming every format and its suffixes (issue 27)."""

from __future__ import annotations

from pathlib import Path

import pytest

from lpalfd.exceptions import DataError
from lpalfd.teach import workflow as tw
from lpalfd.teach.readers import BABBLING_READERS, DEMONSTRATION_READERS, reader_for

HUMAN = ("shoulder_pitch", "shoulder_yaw", "upper_arm_roll", "elbow_flex")


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_a_file_goes_to_the_reader_that_claims_it(tmp_path: Path) -> None:
    wrist = _write(tmp_path / "d.csv", "t,x,y,z\n0,0,0,0\n")
    skel = _write(tmp_path / "s.csv", "t,LSHO_x,LSHO_y,LSHO_z,LELB_x,LELB_y,LELB_z,LWRA_x,"
                  "LWRA_y,LWRA_z\n0,0,0,0,0,0,0,0,0,0\n")  # fmt: skip
    names = {p.name: reader_for(p, DEMONSTRATION_READERS, "demonstration").name
             for p in (wrist, skel, tmp_path / "c.bvh", tmp_path / "c.c3d")}  # fmt: skip
    assert names == {"d.csv": "table", "s.csv": "skeleton CSV", "c.bvh": "BVH", "c.c3d": "C3D"}
    (tmp_path / "bagdir").mkdir()
    assert reader_for(tmp_path / "bagdir", BABBLING_READERS, "babbling").name.startswith("ROS")
    assert reader_for(wrist, BABBLING_READERS, "babbling").name == "table"


def test_an_unknown_file_names_the_formats_and_suffixes(tmp_path: Path) -> None:
    f = _write(tmp_path / "demo.json", "{}")
    with pytest.raises(DataError) as exc:
        tw.read_demos([f], HUMAN)
    msg = str(exc.value)
    assert "\n" not in msg and "'.json' is not a demonstration format" in msg
    for r in DEMONSTRATION_READERS:
        assert r.name in msg and all(s in msg for s in r.suffixes if s)
    with pytest.raises(DataError, match=r"'\.json' is not a babbling format.*\.mcap, <folder>"):
        tw.read_robot_babbling(f, ["j0"])


def test_a_missing_file_is_said_to_be_missing(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="demonstration file not found"):
        tw.read_demos([tmp_path / "nothing.xyz"], HUMAN)


def test_a_csv_with_a_txt_suffix_is_still_a_table(tmp_path: Path) -> None:
    rows = "\n".join(f"{i * 0.01},{0.3 + i * 0.001},0.1,0.0" for i in range(10))
    (demo,) = tw.read_demos([_write(tmp_path / "d.txt", "t,x,y,z\n" + rows + "\n")], HUMAN)
    assert demo.points is not None and demo.points.shape == (10, 3)


def test_pose_demonstration_through_the_registry_and_its_warning(tmp_path: Path) -> None:
    import warnings

    import numpy as np

    from lpalfd.exceptions import LpalfdWarning

    rows = "".join(f"{0.01 * i},0.3,{0.01 * i},0.1,0,0,{np.sin(0.05 * i)},{np.cos(0.05 * i)}\n"
                   for i in range(10))  # fmt: skip
    pose = _write(tmp_path / "pen.csv", "t,x,y,z,qx,qy,qz,qw\n" + rows)
    wrist = _write(tmp_path / "w.csv", "t,x,y,z\n" + "".join(
        f"{0.01 * i},0.3,{0.01 * i},0.1\n" for i in range(10)))  # fmt: skip
    demos = tw.read_demos([pose, wrist], HUMAN)
    assert demos[0].orientations.shape == (10, 3, 3) and demos[1].orientations is None
    r9 = demos[0].orientations[9]  # qz = sin(a / 2), qw = cos(a / 2): a = 0.9 rad about z
    assert abs(np.arctan2(r9[1, 0], r9[0, 0]) - 0.9) < 1e-12 and abs(r9[2, 2] - 1) < 1e-12
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tw.warn_position_only(demos[1:])
        assert not caught
        tw.warn_position_only(demos)
    (w,) = caught
    assert issubclass(w.category, LpalfdWarning) and "'pen'" in str(w.message)
    assert "'w'" not in str(w.message) and "position only" in str(w.message)
