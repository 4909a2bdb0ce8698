"""URDF inputs: mimic joints, encodings and parse errors give one line naming the file
(issue 14, "URDF" class)."""

from __future__ import annotations

import pytest

from conftest import LANKY_URDF, assert_user_error, snapshot
from lpalfd.exceptions import LpalfdError
from lpalfd.kinematics.urdf import arm_from_urdf

TEXT = LANKY_URDF.read_text()


def _simulate(cli, d, urdf):
    return cli("simulate-babbling", "--urdf", urdf, "--base", "base", "--tip", "tool",
               "-n", "50", "-o", d / "b.csv")  # fmt: skip


def test_mimic_joint_in_the_chain_is_refused(workdir, cli):
    i = TEXT.index('<joint name="twist"')
    j = TEXT.index("</joint>", i)
    (workdir / "mimic.urdf").write_text(
        TEXT[:j] + '<mimic joint="lift" multiplier="2" offset="0"/>' + TEXT[j:]
    )
    before = snapshot(workdir)
    assert_user_error(_simulate(cli, workdir, workdir / "mimic.urdf"), "'twist'", "mimic", "'lift'")
    assert snapshot(workdir) == before
    with pytest.raises(LpalfdError, match="mimics joint 'lift'"):
        arm_from_urdf(workdir / "mimic.urdf", "base", "tool")


def test_latin1_urdf_names_the_file(workdir, cli):
    (workdir / "latin.urdf").write_bytes(TEXT.replace("lanky", "lank\xe9").encode("latin-1"))
    before = snapshot(workdir)
    assert_user_error(_simulate(cli, workdir, workdir / "latin.urdf"), "latin.urdf", "UTF-8")
    assert snapshot(workdir) == before


def test_latin1_teacher_urdf_in_config_names_the_file(workdir, cli):
    (workdir / "latin.urdf").write_bytes(TEXT.replace("lanky", "lank\xe9").encode("latin-1"))
    cfg = workdir / "t.toml"
    cfg.write_text(
        (workdir / "robot.toml").read_text()
        + '\n[teacher]\nurdf = "latin.urdf"\nbase = "base"\ntip = "tool"\n'
    )
    res = cli("fit", "--robot-data", workdir / "babble.csv", "--config", cfg,
              "--demos", workdir / "demo.csv", "-o", workdir / "m.npz", "--quiet")  # fmt: skip
    assert_user_error(res, "latin.urdf", "UTF-8")


@pytest.mark.parametrize(
    "text",
    [
        TEXT[: len(TEXT) // 2],  # truncated
        TEXT.replace('<joint name="lift" type="revolute">', '<joint name="lift" type="warp">'),
        TEXT.replace("<robot", "<robot><robot", 1),
        "<robot name='x'>\n<link name='a'/>\n<joint name='j' type='revolute'>\n</robot>",
    ],
    ids=["truncated", "joint-type", "nested-robot", "bad-joint"],
)
def test_parse_errors_are_one_line(workdir, cli, text):
    (workdir / "bad.urdf").write_text(text)
    before = snapshot(workdir)
    line = assert_user_error(_simulate(cli, workdir, workdir / "bad.urdf"))
    assert "bad.urdf" in line or "URDF" in line
    assert snapshot(workdir) == before


def test_parse_error_message_is_one_line_in_the_api(tmp_path):
    (tmp_path / "bad.urdf").write_text(TEXT[: len(TEXT) // 2])
    with pytest.raises(LpalfdError) as info:
        arm_from_urdf(tmp_path / "bad.urdf", "base", "tool")
    assert "\n" not in str(info.value) and "bad.urdf" in str(info.value)
