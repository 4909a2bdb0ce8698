"""Real files from the command line: a ROS bag with an unstamped pose topic, people's
motion whose keypoint names are given by flags or robot.toml, and every robot.toml key
of [babbling] and [demonstrations] documented (docs/demonstrations.md, --help)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import build_parser, main
from lpalfd.data.skeleton import synthetic_skeleton
from lpalfd.exceptions import ConfigError
from lpalfd.io.tables import write_csv
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach.config import _SECTIONS, BABBLING_KEYS, DEMONSTRATION_KEYS, parse_config
from lpalfd.transfer.model import TransferModel

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"
LANKY_TOML = (FIXTURES / "lanky.toml").read_text()
DOC = ROOT / "docs" / "demonstrations.md"
N_BABBLE = 500


# ------------------------------------------------------------------ the documentation
def _undocumented(text: str, keys: set[str]) -> list[str]:
    """Keys not named as `key` (code) in ``text``."""
    return sorted(k for k in keys if f"`{k}`" not in text)


def _doc_section(section: str) -> str:
    """The part of docs/demonstrations.md about robot.toml's ``[section]``."""
    text = DOC.read_text(encoding="utf-8")
    m = re.search(rf"^#+ [^\n]*`\[{section}\]`[^\n]*$(.*?)(?=^#+ |\Z)", text, flags=re.M | re.S)
    assert m, f"docs/demonstrations.md has no heading naming `[{section}]`"
    return m.group(1)


@pytest.mark.parametrize("section", ["babbling", "demonstrations"])
def test_every_key_the_parser_takes_is_documented(section, capsys) -> None:
    keys = _SECTIONS[section]
    assert keys == set(BABBLING_KEYS if section == "babbling" else DEMONSTRATION_KEYS)
    assert _undocumented(_doc_section(section), keys) == []
    for command in ("fit", "transfer"):
        with pytest.raises(SystemExit):
            build_parser().parse_args([command, "--help"])
        helptext = capsys.readouterr().out
        block = helptext.split(f"robot.toml [{section}] keys:")[1]
        named = set(re.findall(r"^  (\w+) ", block, flags=re.M))
        assert keys <= named, f"{command} --help misses {sorted(keys - named)}"


def test_the_doc_check_can_fail() -> None:
    text = "`pose_topic` and `tolerance`"
    assert _undocumented(text, {"pose_topic", "tolerance", "pairing"}) == ["pairing"]


def test_robot_data_help_names_bags(capsys) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["fit", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "ROS 1/2 bag" in out and ".bag" in out


# ------------------------------------------------------------------------ robot.toml
def _config(extra: str):
    import tomllib

    return parse_config(tomllib.loads(LANKY_TOML + extra), source="robot.toml")


def test_babbling_and_demonstrations_keys_are_checked() -> None:
    cfg = _config(
        '[babbling]\npose_topic = "/tool"\npairing = "previous"\ntolerance = 0.02\n'
        'time_source = "log"\ntypestore = "ros2_foxy"\n'
        '[demonstrations]\narm = "right"\nunits = 0.001\nmissing = "interpolate"\n'
        'keypoints = { elbow = "RELB", wrist = ["RWRA", "RWRB"] }\n'
        'joints = { shoulder = "UpperArm_R" }\nmarkers = { hips = "PELV" }\n'
    )
    assert cfg.bag == {
        "pose_topic": "/tool", "pairing": "previous", "tolerance": 0.02, "time_source": "log",
        "typestore": "ros2_foxy",
    }  # fmt: skip
    assert cfg.people["keypoints"] == {"elbow": "RELB", "wrist": ["RWRA", "RWRB"]}
    assert cfg.people["units"] == 0.001 and cfg.people["joints"] == {"shoulder": "UpperArm_R"}
    bad = [
        ('[babbling]\npairing = "latest"\n', r"\[babbling\] pairing must be one of"),
        ('[babbling]\ntime_source = "clock"\n', r"\[babbling\] time_source must be one of"),
        ("[babbling]\ntolerance = 0\n", r"\[babbling\] tolerance must be"),
        ('[demonstrations]\nunits = "furlong"\n', r"\[demonstrations\] units must be one of"),
        ('[demonstrations]\nkeypoints = { elbo = "X" }\n', r"unknown role 'elbo'; roles:"),
        ("[demonstrations]\njoints = { elbow = 3 }\n", r"joints\.elbow must be a name"),
        ('[demonstrations]\nmarkers = "LELB"\n', r"markers must be a table role = name"),
    ]
    for extra, needle in bad:
        with pytest.raises(ConfigError, match=needle) as exc:
            _config(extra)
        assert "\n" not in str(exc.value)


# ------------------------------------------------------------- the command line, bags
@pytest.fixture(scope="module")
def babbling(tmp_path_factory):
    """Simulated babbling of the lanky test arm (CSV) and its folder."""
    d = tmp_path_factory.mktemp("real")
    (d / "robot.toml").write_text(LANKY_TOML)
    args = ["simulate-babbling", "--urdf", FIXTURES / "lanky_arm.urdf", "--base", "base",
            "--tip", "tool", "--config", d / "robot.toml", "-n", N_BABBLE, "-o", d / "b.csv"]  # fmt: skip
    assert main([str(a) for a in args]) == 0
    data = np.loadtxt(d / "b.csv", delimiter=",", skiprows=1)
    return d, data[:, :4], data[:, 4:7]


def _write_unstamped_bag(path: Path, q: np.ndarray, x: np.ndarray) -> None:
    """ROS 1 bag: JointState (header stamps 203.6 s ahead of the recorder) at 50 Hz, and
    each sample's tool position as an unstamped geometry_msgs/Pose received 3 ms later."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    names = ["bend", "turn", "lift", "twist"]  # another order than robot.toml's
    order = [3, 0, 1, 2]
    with Writer(path) as w:
        cj = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        cp = w.add_connection("/tool", "geometry_msgs/msg/Pose", typestore=store)
        for i, (qi, xi) in enumerate(zip(q, x, strict=True)):
            t = 10.0 + 0.02 * i
            st = t + 203.6
            head = T["std_msgs/msg/Header"](
                seq=i,
                stamp=T["builtin_interfaces/msg/Time"](sec=int(st), nanosec=int(st % 1 * 1e9)),
                frame_id="",
            )
            js = T["sensor_msgs/msg/JointState"](
                header=head, name=names, position=qi[order], velocity=np.zeros(0),
                effort=np.zeros(0),
            )  # fmt: skip
            w.write(cj, round(t * 1e9), store.serialize_ros1(js, "sensor_msgs/msg/JointState"))
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=xi[0], y=xi[1], z=xi[2]),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0, y=0, z=0, w=1),
            )
            w.write(
                cp, round((t + 0.003) * 1e9), store.serialize_ros1(pose, "geometry_msgs/msg/Pose")
            )


def _demo(d: Path) -> Path:
    human = load_arm("human")
    c = human.fk(human.home[None, :])[0]
    s = np.linspace(0, 1, 80)
    pts = c + np.column_stack([0 * s, 0.04 * np.sin(2 * np.pi * s), 0.06 - 0.12 * s])
    return write_csv(d / "demo.csv", ["t", "x", "y", "z"], np.column_stack([s * 2, pts]))


def test_fit_from_a_bag_with_an_unstamped_pose(babbling, tmp_path, capsys) -> None:
    _, q, x = babbling
    _write_unstamped_bag(tmp_path / "rec.bag", q, x)
    (tmp_path / "robot.toml").write_text(
        LANKY_TOML + '[babbling]\npose_topic = "/tool"\npairing = "previous"\n'
    )
    args = ["fit", "--robot-data", tmp_path / "rec.bag", "--config", tmp_path / "robot.toml",
            "--demos", _demo(tmp_path), "-o", tmp_path / "model.npz", "--quiet"]  # fmt: skip
    assert main([str(a) for a in args]) == 0
    out = capsys.readouterr()
    assert f"samples: {N_BABBLE} babbled" in out.out and "held-out error" in out.out
    # the pairing by receive time is said once, as one line of the CLI
    lines = [ln for ln in out.err.splitlines() if "receive time" in ln]
    assert len(lines) == 1 and lines[0].startswith("lpalfd fit: warning:")
    model = TransferModel.load(tmp_path / "model.npz")
    # every babbled sample paired with its own joints (bag reordered to robot.toml's)
    np.testing.assert_allclose(np.sort(model.babble_q, axis=0), np.sort(q, axis=0))
    # without the topic in robot.toml: a one-line error naming the key
    (tmp_path / "plain.toml").write_text(LANKY_TOML)
    args[4] = tmp_path / "plain.toml"
    assert main([str(a) for a in args]) == 2
    assert "[babbling] pose_topic" in capsys.readouterr().err


# --------------------------------------------------- the command line, name overrides
BANDAI = {  # Bandai Namco's joint names (the keypoint columns of a per-joint export)
    "shoulder": "UpperArm_R",
    "elbow": "LowerArm_R",
    "wrist": "Hand_R",
    "other_shoulder": "UpperArm_L",
    "left_hip": "UpperLeg_L",
    "right_hip": "UpperLeg_R",
}


def _skeleton(
    path: Path, names: dict[str, str], spell: str = "{}_pos.{}"
) -> tuple[Path, np.ndarray]:
    """A right-arm demonstrator (cm) whose projection is the human model's ``q``."""
    s = np.linspace(0, 1, 60)
    q = np.column_stack(
        [0.4 + 0.3 * np.sin(2 * np.pi * s), 0.2 + 0.1 * s, -0.5 + 0.2 * s, 1.2 + 0.3 * s]
    )
    pts = synthetic_skeleton(q, arm="right")
    cols = ["time"] + [spell.format(names[r], a) for r in names for a in "xyz"]
    data = np.column_stack([2 * s, *[100 * pts[r] for r in names]])
    return write_csv(path, cols, data), q


def _flags(names: dict[str, str], flag: str = "--keypoint") -> list[str]:
    return [a for r, n in names.items() for a in (flag, f"{r}={n}")]


def test_keypoint_names_from_flags_kept_for_transfer(babbling, tmp_path, capsys) -> None:
    d, _, _ = babbling
    demo, q = _skeleton(tmp_path / "wave.csv", BANDAI)
    fit = ["fit", "--robot-data", d / "b.csv", "--config", d / "robot.toml", "--demos", demo,
           "-o", tmp_path / "model.npz", "--quiet", "--arm", "right", "--units", "cm"]  # fmt: skip
    # without the names: one line naming the flag and the robot.toml key
    assert main([str(a) for a in fit]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "--keypoint shoulder=<name>" in err and "[demonstrations] keypoints" in err
    assert main([str(a) for a in [*fit, *_flags(BANDAI)]]) == 0
    model = TransferModel.load(tmp_path / "model.npz")
    opts = model.summary["demonstration_options"]
    assert opts["keypoints"] == BANDAI and opts["arm"] == "right" and opts["units"] == "cm"
    # transfer reads the same file with the model's names, no flags, no refit
    tr = ["transfer", tmp_path / "model.npz", demo, "-o", tmp_path / "s.json", "--quiet"]
    assert main([str(a) for a in tr]) == 0
    from lpalfd.transfer.skill import Skill

    skill = Skill.load(tmp_path / "s.json")
    np.testing.assert_allclose(skill.demonstrations[0].demo_path, load_arm("human").fk(q),
                               atol=1e-9)  # fmt: skip
    # another tracker's names: flags over the model's, per role (the rest kept)
    other = dict(BANDAI, wrist="RWRI", elbow="RELB")
    demo2, _ = _skeleton(tmp_path / "wave2.csv", other, spell="{} {}")
    tr2 = ["transfer", tmp_path / "model.npz", demo2, "-o", tmp_path / "s2.json", "--quiet"]
    assert main([str(a) for a in tr2]) == 2
    assert "--keypoint" in capsys.readouterr().err
    flags = ["--keypoint", "wrist=RWRI", "--keypoint", "elbow=RELB"]
    assert main([str(a) for a in [*tr2, *flags]]) == 0
    skill2 = Skill.load(tmp_path / "s2.json")
    np.testing.assert_allclose(skill2.demonstrations[0].demo_path, load_arm("human").fk(q),
                               atol=1e-9)  # fmt: skip


def test_name_flags_parse_and_refuse(capsys) -> None:
    p = build_parser()
    a = p.parse_args(["transfer", "m.npz", "d.csv", "-o", "s.json", "--keypoint",
                      "wrist=LWRA+LWRB,elbow=LELB", "--bvh-joint", "shoulder=UpperArm_R",
                      "--marker", "hips=PELV"])  # fmt: skip
    assert a.keypoints == [{"wrist": ["LWRA", "LWRB"], "elbow": "LELB"}]
    assert a.joints == [{"shoulder": "UpperArm_R"}] and a.markers == [{"hips": "PELV"}]
    for bad, needle in [("wrist", "expected role=name"), ("wirst=X", "unknown role 'wirst'"),
                        ("wrist=A+", "expected role=name")]:  # fmt: skip
        with pytest.raises(SystemExit):
            p.parse_args(["transfer", "m.npz", "d.csv", "-o", "s.json", "--keypoint", bad])
        assert needle in capsys.readouterr().err


def test_bvh_joint_names_from_robot_toml_and_flags(babbling, tmp_path, capsys) -> None:
    """BVH joints named in robot.toml [demonstrations] joints, then by --bvh-joint."""
    d, _, _ = babbling
    bvh = (ROOT / "examples" / "lanky" / "demo.bvh").read_text()
    renamed = bvh.replace("LeftForeArm", "Codo_I").replace("LeftHand", "Mano_I")
    (tmp_path / "r.bvh").write_text(renamed)
    (tmp_path / "ref.bvh").write_text(bvh)
    (tmp_path / "robot.toml").write_text(
        LANKY_TOML + '[demonstrations]\njoints = { elbow = "Codo_I" }\n'
    )
    fit = ["fit", "--robot-data", d / "b.csv", "--config", tmp_path / "robot.toml", "--demos",
           tmp_path / "r.bvh", "-o", tmp_path / "model.npz", "--quiet", "--arm", "left"]  # fmt: skip
    assert main([str(a) for a in fit]) == 2  # the wrist is not named yet
    err = capsys.readouterr().err
    assert "no joint for 'wrist'" in err and "--bvh-joint wrist=<name>" in err
    assert main([str(a) for a in [*fit, "--bvh-joint", "wrist=Mano_I"]]) == 0
    opts = TransferModel.load(tmp_path / "model.npz").summary["demonstration_options"]
    assert opts["joints"] == {"elbow": "Codo_I", "wrist": "Mano_I"}
    out = []
    # the renamed file with the model's names; the original with its own names by flags
    for name, flags in (("r.bvh", []), ("ref.bvh", ["--bvh-joint", "elbow=LeftForeArm",
                                                     "--bvh-joint", "wrist=LeftHand"])):  # fmt: skip
        tr = ["transfer", tmp_path / "model.npz", tmp_path / name, "-o", tmp_path / f"{name}.json",
              "--quiet", *flags]  # fmt: skip
        assert main([str(a) for a in tr]) == 0, capsys.readouterr().err
        out.append(json_path(tmp_path / f"{name}.json"))
    np.testing.assert_allclose(out[0], out[1], atol=1e-12)  # the same motion either way
    assert out[0].shape == (150, 3)


def json_path(path: Path) -> np.ndarray:
    import json

    return np.asarray(json.loads(path.read_text())["demonstrations"][0]["demo_path"])
