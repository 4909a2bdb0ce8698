"""Malformed-input campaign of issue 26: 117 cases through the CLI and the API.

    PYTHONPATH=src python bench/bench_hardening_campaign.py [CLASS-SUBSTRING]
    PYTHONPATH=src python bench/bench_hardening_campaign.py --sigint-loop 120

Kinds no test had before issue 26 (BVH/C3D edge cases, more skill.json and robot.toml
edits, CSV demonstrations, API calls, command-line options). Prints one row per case
and a table per class. A case is handled when a refused input ends in one line on
stderr with exit code 2 (CLI) or an LpalfdError (API), no traceback, within 20 s, the
work folder byte-identical and no temporary file left; a legal input must succeed.
The teach files (lanky test arm: babbling, model, skill) are made first (~5 s).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FIXTURES = HERE.parent / "tests" / "fixtures"
WORK = Path(tempfile.mkdtemp(prefix="lpalfd-campaign-"))
TEACH = WORK / "teach"
ROOT = WORK / "run"


def make_teach_files() -> None:
    """babble.csv, demo.csv, robot.toml, arm.urdf, model.npz, skill.json (the lanky arm)."""
    from lpalfd.cli.main import main
    from lpalfd.kinematics.registry import load_arm

    d = TEACH
    d.mkdir(parents=True)
    shutil.copy(FIXTURES / "lanky.toml", d / "robot.toml")
    shutil.copy(FIXTURES / "lanky_arm.urdf", d / "arm.urdf")
    human = load_arm("human")
    centre = human.fk(human.home[None, :])[0]
    s = np.linspace(0, 1, 40)
    pts = centre + np.column_stack([np.zeros_like(s), 0.06 * np.sin(2 * np.pi * s), 0.1 - 0.2 * s])
    t = np.arange(40) * 0.01
    np.savetxt(d / "demo.csv", np.column_stack([t, pts]), delimiter=",", header="t,x,y,z",
               comments="")  # fmt: skip
    steps = [
        ["simulate-babbling", "--urdf", d / "arm.urdf", "--base", "base", "--tip", "tool",
         "--config", d / "robot.toml", "-n", "400", "-o", d / "babble.csv"],
        ["fit", "--robot-data", d / "babble.csv", "--config", d / "robot.toml",
         "--demos", d / "demo.csv", "-o", d / "model.npz", "--quiet"],
        ["transfer", d / "model.npz", d / "demo.csv", "-o", d / "skill.json", "--quiet"],
    ]  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        for args in steps:
            assert main([str(a) for a in args]) == 0, args


make_teach_files()


class Hang(Exception):
    pass


def _alarm(*_):
    raise Hang()


def snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def fresh(name: str) -> Path:
    d = ROOT / name
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    for p in TEACH.iterdir():
        shutil.copy(p, d / p.name)
    return d


def run_cli(d: Path, args: list, legal: bool = False, outputs: tuple = ()) -> tuple[bool, str]:
    from lpalfd.cli.main import main

    before = snapshot(d)
    err, out = io.StringIO(), io.StringIO()
    old = os.getcwd()
    os.chdir(d)
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(20)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                rc = main([str(a) for a in args])
            except SystemExit as exc:
                rc = int(exc.code or 0)
    except Hang:
        return False, "HANG (> 20 s)"
    except BaseException as exc:
        return False, f"TRACEBACK {type(exc).__name__}: {str(exc)[:120]}"
    finally:
        signal.alarm(0)
        os.chdir(old)
    text = err.getvalue()
    lines = [
        ln
        for ln in text.splitlines()
        if ln.strip()
        and "warning:" not in ln
        and not ln.startswith("usage:")
        and not ln.startswith(" ")
    ]
    if legal:
        return rc == 0, f"rc={rc} {text.strip()[-160:]}"
    tmp = [p for p in d.rglob("*") if p.name.endswith(".tmp")]
    after = snapshot(d)
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    ok = rc == 2 and len(lines) == 1 and "Traceback" not in text and not tmp and not changed
    return ok, f"rc={rc} changed={changed[:3]} | {lines[-1][:160] if lines else text.strip()[:160]}"


def run_api(fn, legal: bool = False) -> tuple[bool, str]:
    from lpalfd.exceptions import LpalfdError

    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(20)
    try:
        fn()
    except Hang:
        return False, "HANG (> 20 s)"
    except LpalfdError as exc:
        msg = str(exc)
        return (not legal) and "\n" not in msg, f"{type(exc).__name__}: {msg[:160]}"
    except BaseException as exc:
        return False, f"TRACEBACK {type(exc).__name__}: {str(exc)[:120]}"
    finally:
        signal.alarm(0)
    return legal, "accepted"


CASES: list[tuple[str, str, object]] = []


def case(cls: str, name: str):
    def deco(f):
        CASES.append((cls, name, f))
        return f

    return deco


# ------------------------------------------------------------------------ BVH
CH6 = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"


def bvh(
    n=30,
    *,
    declared=None,
    ch="CHANNELS 3 Zrotation Xrotation Yrotation",
    ft="0.02",
    rows=None,
    joints=("LeftArm", "LeftForeArm", "LeftHand"),
    sep="\n",
):
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0", CH6]
    # arm chain + other shoulder
    lines += [
        "JOINT RightArm",
        "{",
        "OFFSET -15 40 0",
        ch,
        "End Site",
        "{",
        "OFFSET -10 0 0",
        "}",
        "}",
    ]
    depth = 0
    for j in joints:
        lines += [f"JOINT {j}", "{", "OFFSET 15 0 0" if depth == 0 else "OFFSET 25 0 0", ch]
        depth += 1
    lines += ["End Site", "{", "OFFSET 5 0 0", "}"] + ["}"] * depth + ["}"]
    n_ch = 6 + 3 * (1 + len(joints))
    rng = np.random.default_rng(0)
    motion = (
        rows
        if rows is not None
        else [
            " ".join(f"{v:.3f}" for v in np.r_[0, 90, 0, rng.normal(0, 10, n_ch - 3)])
            for _ in range(n)
        ]
    )
    lines += [
        "MOTION",
        f"Frames: {n if declared is None else declared}",
        f"Frame Time: {ft}",
        *motion,
    ]
    return sep.join(lines) + sep


def demo_file_case(category, suffix):
    """A case factory: a demonstration file (``text``, or ``raw`` bytes) given to
    ``lpalfd transfer``, as ``d.<suffix>``, counted under ``category``."""

    def make(name, text, legal=False, raw=None):
        @case(category, name)
        def f():
            d = fresh(suffix)
            p = d / f"d.{suffix}"
            if raw is not None:
                p.write_bytes(raw)
            else:
                p.write_text(text)
            return run_cli(
                d, ["transfer", d / "model.npz", p, "-o", d / "out.json", "--quiet"], legal=legal
            )

    return make


bvh_case = demo_file_case("BVH files", "bvh")


GOODB = bvh()
bvh_case("crlf line endings (legal)", bvh(sep="\r\n"), legal=True)
bvh_case("tabs as separators (legal)", GOODB.replace(" ", "\t"), legal=True)
bvh_case("Frames: -5", bvh(declared=-5))
bvh_case("Frames: 2.5", bvh(declared="2.5"))
bvh_case("Frames: missing number", GOODB.replace("Frames: 30", "Frames:"))
bvh_case("Frame Time: -0.01", bvh(ft="-0.01"))
bvh_case("Frame Time: 1e-300", bvh(ft="1e-300"))
bvh_case("Frame Time: text", bvh(ft="fast"))
bvh_case("CHANNELS count too high", bvh(ch="CHANNELS 4 Zrotation Xrotation Yrotation"))
bvh_case("lowercase channel name", bvh(ch="CHANNELS 3 zrotation Xrotation Yrotation"))
bvh_case("OFFSET with 2 values", GOODB.replace("OFFSET -15 40 0", "OFFSET -15 40"))
bvh_case("End Site not closed", GOODB.replace("OFFSET -10 0 0\n}", "OFFSET -10 0 0", 1))
bvh_case("BOM at the start", "\ufeff" + GOODB)
bvh_case(
    "binary garbage", "", raw=bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8))
)
bvh_case(
    "latin-1 byte in a joint name",
    "",
    raw=GOODB.replace("RightArm", "RightArm\xe9").encode("latin-1"),
)
bvh_case("inf in a motion row", GOODB.replace("\n0.000 90.000", "\ninf 90.000", 1))
bvh_case(
    "blank lines inside the motion (legal)",
    GOODB.replace("\n0.000 90.000", "\n\n0.000 90.000"),
    legal=True,
)
bvh_case(
    "a 1 MB motion line", GOODB.replace("\n0.000 90.000", "\n" + "1 " * 500_000 + "0.000 90.000", 1)
)
bvh_case("second ROOT after the motion", GOODB + "ROOT Again\n{\n}\n")
bvh_case(
    "Frames: 10^12 with 0 channels",
    "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 1000000000000\nFrame Time: 0.01\n",
)
bvh_case("hierarchy without arm joints", bvh(joints=("A", "B", "C")))


# ------------------------------------------------------------------------ C3D
def c3d_file(path: Path, n=100, labels=("LSHO", "LELB", "LWRA", "RSHO"), rate=50.0, nan_at=None):
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    t = np.linspace(0, 1, n)
    base = {
        "LSHO": [0, 200, 1400],
        "LELB": [0, 250, 1100],
        "LWRA": [250, 250, 1100],
        "RSHO": [0, -200, 1400],
    }
    data = np.ones((4, len(labels), n))
    for i, l in enumerate(labels):
        b = np.array(base.get(l, [0, 0, 1000]), float)
        data[:3, i] = b[:, None] + 30 * np.sin(2 * np.pi * t + i)
    if nan_at is not None:
        data[:3, 1, nan_at] = np.nan
    c["data"]["points"] = data
    c.write(str(path))


def c3d_case(name, make, legal=False):
    @case("C3D files", name)
    def f():
        d = fresh("c3d")
        p = d / "d.c3d"
        make(p)
        return run_cli(
            d, ["transfer", d / "model.npz", p, "-o", d / "out.json", "--quiet"], legal=legal
        )


c3d_case("empty file", lambda p: p.write_bytes(b""))
c3d_case(
    "random bytes",
    lambda p: p.write_bytes(bytes(np.random.default_rng(2).integers(0, 256, 6000, dtype=np.uint8))),
)
c3d_case("text file named .c3d", lambda p: p.write_text("t,x,y,z\n0,1,2,3\n"))
c3d_case("header only (512 bytes)", lambda p: (c3d_file(p), p.write_bytes(p.read_bytes()[:512])))
c3d_case(
    "truncated at 90%",
    lambda p: (c3d_file(p), p.write_bytes(p.read_bytes()[: int(len(p.read_bytes()) * 0.9)])),
)
c3d_case("one frame", lambda p: c3d_file(p, n=1))


def _rate0(p):
    import struct

    c3d_file(p)
    b = bytearray(p.read_bytes())
    b[20:24] = struct.pack("<f", 0.0)  # header words 11-12: the point rate
    p.write_bytes(bytes(b))


c3d_case("rate 0 in the header", _rate0)
c3d_case("a gap at frame 7", lambda p: c3d_file(p, nan_at=7))
c3d_case("no arm markers", lambda p: c3d_file(p, labels=("A", "B", "C", "D")))
c3d_case(
    "bytes flipped in the data",
    lambda p: (
        c3d_file(p),
        p.write_bytes(
            bytes(
                b ^ (0xFF if i % 97 == 0 and i > 2048 else 0) for i, b in enumerate(p.read_bytes())
            )
        ),
    ),
)


# ---------------------------------------------------------------- skill.json
def skill_case(name, edit, legal=False, cmd="rollout"):
    @case("skill.json edits", name)
    def f():
        d = fresh("skill")
        doc = json.loads((d / "skill.json").read_text())
        edit(doc)
        (d / "bad.json").write_text(json.dumps(doc))
        out = d / ("t.csv" if cmd == "rollout" else "f.png")
        return run_cli(d, [cmd, d / "bad.json", "-o", out], legal=legal)


def setk(*path, value):
    def e(doc):
        t = doc
        for k in path[:-1]:
            t = t[k]
        t[path[-1]] = value

    return e


skill_case("joints holds a number", setk("joints", value=["turn", 3, "twist", "bend"]))
skill_case("dt = 0", setk("dt", value=0))
skill_case("dt = -0.01", setk("dt", value=-0.01))
skill_case("alignment 3x3", setk("alignment", value=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]))
skill_case("alignment all zeros", setk("alignment", value=[[0] * 4] * 4))
skill_case("joint_ranges.lower too short", setk("joint_ranges", "lower", value=[0, 0]))
skill_case("no dmp entry", lambda doc: doc.pop("dmp"))
skill_case("a demonstration is a string", setk("demonstrations", value=["demo"]))
skill_case(
    "demo t decreasing",
    lambda doc: doc["demonstrations"][0].update(t=doc["demonstrations"][0]["t"][::-1]),
)
skill_case(
    "demo t shorter than joints",
    lambda doc: doc["demonstrations"][0].update(t=doc["demonstrations"][0]["t"][:-3]),
)
skill_case("limits.velocity negative", setk("limits", value={"velocity": {"turn": -1}}))
skill_case("all_joints holds a number", setk("all_joints", value=["turn", "lift", "twist", 4]))
skill_case("model is a number", setk("model", value=5))
skill_case(
    "model absolute, missing (legal)", setk("model", value="/nonexistent/model.npz"), legal=True
)
skill_case("model_summary a list", setk("model_summary", value=[1, 2]))
skill_case("version 3", setk("version", value=3))
skill_case("version '2' (text)", setk("version", value="2"))
skill_case("format missing", lambda doc: doc.pop("format"))
skill_case("fixed_joints empty (legal)", setk("fixed_joints", value={}), legal=True)
skill_case("plot: fixed_joints as a list", setk("fixed_joints", value=[1]), cmd="plot")
skill_case(
    "plot: estimated_error_m true",
    lambda doc: doc["demonstrations"][0].update(estimated_error_m=True),
    cmd="plot",
)


# ---------------------------------------------------------------- robot.toml
BASE = (TEACH / "robot.toml").read_text()


def toml_case(name, edit, legal=False):
    @case("robot.toml values", name)
    def f():
        d = fresh("toml")
        (d / "bad.toml").write_text(edit(BASE))
        return run_cli(
            d,
            [
                "fit",
                "--robot-data",
                d / "babble.csv",
                "--config",
                d / "bad.toml",
                "--demos",
                d / "demo.csv",
                "-o",
                d / "m2.npz",
                "--quiet",
            ],
            legal=legal,
        )


def rep(a, b):
    return lambda t: t.replace(a, b, 1)


def add(section, line):
    return lambda t: t.replace(f"[{section}]\n", f"[{section}]\n{line}\n", 1)


def app(text):
    return lambda t: t + "\n" + text + "\n"


JOINTS = 'joints = ["turn", "lift", "twist", "bend"]'
toml_case("[robot] joints empty", rep(JOINTS, "joints = []"))
toml_case("[robot] joints repeated", rep(JOINTS, 'joints = ["turn", "turn", "twist", "bend"]'))
toml_case("[robot] joints numbers", rep(JOINTS, "joints = [1, 2, 3, 4]"))
toml_case(
    "velocity_limits missing a joint",
    add("robot", "velocity_limits = { turn = 1, lift = 1, twist = 1 }"),
)
toml_case("velocity_limits text", add("robot", 'velocity_limits = "fast"'))
toml_case("velocity_limits 2.0 for all (legal)", add("robot", "velocity_limits = 2.0"), legal=True)
toml_case("[home] human nan", rep("human = [0.3, 0.2, -0.5, 1.2]", "human = [nan, 0.2, -0.5, 1.2]"))
toml_case("[home] human 3 values", rep("human = [0.3, 0.2, -0.5, 1.2]", "human = [0.3, 0.2, -0.5]"))
toml_case("matrix wrong shape", rep("  [0, 0, 0, -1, 0],\n", ""))
toml_case("matrix last row wrong", rep("  [0, 0, 0, 0, 1],", "  [0, 0, 0, 0, 2],"))
toml_case("matrix entry text", rep("[0, -1, 0, 0, 0]", '[0, "-1", 0, 0, 0]'))
toml_case("[dmp] n_basis 0", app("[dmp]\nn_basis = 0"))
toml_case("[dmp] alpha_z -1", app("[dmp]\nalpha_z = -1"))
toml_case("[lpa] n_min 1", rep("n_min = 15", "n_min = 1"))
toml_case("[lpa] c_min nan", rep("c_min = 0.005", "c_min = nan"))
toml_case("[lpa] memory_limit_gb 0", add("lpa", "memory_limit_gb = 0"))
toml_case("[fit] holdout 0.5", app("[fit]\nholdout = 0.5"))
toml_case("[fit] seed -1", app("[fit]\nseed = -1"))
toml_case("[fit] unknown key", app("[fit]\ncolour = 1"))
toml_case("[fit] ik_tol 0.5 m", app("[fit]\nik_tol = 0.5"))
toml_case("acceleration_limits 1e-9", add("robot", "acceleration_limits = 1e-9"))
toml_case("not TOML at all", lambda t: "\x00\x01 binary")


# --------------------------------------------------------------------- CSV
DEMO = (TEACH / "demo.csv").read_text()


csv_case = demo_file_case("CSV demonstrations", "csv")


dl = DEMO.splitlines()
csv_case("empty file", "")
csv_case("header only", dl[0] + "\n")
csv_case("BOM + CRLF (legal)", "\ufeff" + "\r\n".join(dl) + "\r\n", legal=True)
csv_case("duplicated column", dl[0].replace("z", "y") + "\n" + "\n".join(dl[1:]))
csv_case("t decreasing", "\n".join([dl[0], *dl[1:][::-1]]))
csv_case("t constant", "\n".join([dl[0], *[",".join(["0", *r.split(",")[1:]]) for r in dl[1:]]]))
csv_case(
    "uneven t",
    "\n".join(
        [
            dl[0],
            *[
                ",".join([f"{(i * 0.01) ** 1.5:.5f}", *r.split(",")[1:]])
                for i, r in enumerate(dl[1:])
            ],
        ]
    ),
)
csv_case("3 rows", "\n".join(dl[:4]))
csv_case("value 1e7", "\n".join([dl[0], *dl[1:5], "0.04,1e7,0,0", *dl[6:]]))
csv_case(
    "a 'nan' cell",
    DEMO.replace(dl[3], ",".join([dl[3].split(",")[0], "nan", *dl[3].split(",")[2:]])),
)
csv_case("extra column", "\n".join([dl[0] + ",w", *[r + ",1" for r in dl[1:]]]))
csv_case("missing column", "\n".join([",".join(r.split(",")[:3]) for r in dl]))
csv_case("latin-1 bytes", "", raw=DEMO.replace("t,x", "t\xe9,x").encode("latin-1"))
csv_case("NUL bytes", DEMO.replace("\n", "\x00\n", 3))


@case("CSV demonstrations", "a folder given as the demo")
def _folder():
    d = fresh("csv")
    (d / "dir.csv").mkdir()
    return run_cli(d, ["transfer", d / "model.npz", d / "dir.csv", "-o", d / "out.json", "--quiet"])


# --------------------------------------------------------------------- API
def api_case(name, fn, legal=False):
    @case("API calls", name)
    def f():
        return run_api(fn, legal=legal)


from lpalfd.alignment import LocalProcrustesAnalysis as LPA  # noqa: E402
from lpalfd.alignment import ProcrustesAnalysis as PA  # noqa: E402
from lpalfd.skills.dmp import DMP  # noqa: E402

RX = np.random.default_rng(0).random((80, 3))
RY = RX @ np.diag([1.0, 2.0, 3.0])
api_case(
    "LPA on lists of lists (legal)", lambda: LPA(n_min=10).fit(RX.tolist(), RY.tolist()), legal=True
)
api_case("LPA on strings", lambda: LPA().fit([["a", "b"]] * 20, [["c", "d"]] * 20))
api_case("PA on complex", lambda: PA().fit(RX + 1j, RY))
api_case("PA on 3-D arrays", lambda: PA().fit(RX[None], RY[None]))
api_case("PA with 0 features", lambda: PA().fit(np.zeros((10, 0)), RY[:10]))
api_case("PA predict wrong width", lambda: PA().fit(RX, RY).predict(RX[:, :2]))
api_case("PA on int arrays (legal)", lambda: PA().fit((RX * 10).astype(int), RY), legal=True)
api_case(
    "PA on object arrays", lambda: PA().fit(np.array([[1, None, 2]] * 10, dtype=object), RY[:10])
)
api_case("DMP fit 1 sample", lambda: DMP(n_basis=5).fit(RX[:1], 0.01))
api_case(
    "DMP rollout duration nan", lambda: DMP(n_basis=5).fit(RX, 0.01).rollout(duration=float("nan"))
)
api_case("DMP rollout dt 0", lambda: DMP(n_basis=5).fit(RX, 0.01).rollout(dt=0.0))
api_case("DMP rollout goal wrong size", lambda: DMP(n_basis=5).fit(RX, 0.01).rollout(goal=[1, 2]))
api_case("DMP fit dt string", lambda: DMP(n_basis=5).fit(RX, "0.01"))
api_case("LPA n_min text", lambda: LPA(n_min="15").fit(RX, RY))
api_case("masked, nothing masked (legal)", lambda: PA().fit(np.ma.masked_array(RX), RY), legal=True)


def _skill_start():
    from lpalfd.transfer.skill import Skill

    s = Skill.load(TEACH / "skill.json")
    s.rollout(start=s.upper + 1.0)


api_case("Skill.rollout start outside the range", _skill_start)


# --------------------------------------------------------------- CLI options
def cli_case(name, extra, legal=False):
    @case("CLI options", name)
    def f():
        d = fresh("cli")
        args = ["rollout", d / "skill.json", *extra]
        if "-o" not in extra:
            args += ["-o", d / "t.csv"]
        return run_cli(d, args, legal=legal)


cli_case("--duration -1", ["--duration", "-1"])
cli_case("--duration inf", ["--duration", "inf"])
cli_case("--dt nan", ["--dt", "nan"])
cli_case("--goal 3 values", ["--goal", "0.1,0.2,0.3"])
cli_case("--goal-xyz 2 values", ["--goal-xyz", "0.1,0.2"])
cli_case("-o empty", ["-o", ""])
cli_case("-o an existing folder", ["-o", "/tmp"])
cli_case("-o in a missing folder", ["-o", "/nonexistent/dir/x.csv"])
cli_case("-o the skill itself", ["-o", "skill.json"])
cli_case("--start 1e300", ["--start", "1e300,0,0,0"])
cli_case("--duration 1e-9 (10^7 samples)", ["--duration", "100", "--dt", "1e-5"])
cli_case("--dt 0.005 (legal)", ["--dt", "0.005"], legal=True)


# ------------------------------------------------------- signals and OS limits
def run_proc(
    d: Path,
    args: list,
    *,
    sig: int | None = None,
    delay: float = 0.0,
    fsize: int | None = None,
    stdout_closed: bool = False,
) -> tuple[int, str]:
    """``python -m lpalfd.cli.main ARGS`` in ``d``: (exit code, stderr)."""
    import resource
    import subprocess
    import time

    def limits() -> None:
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "lpalfd.cli.main", *map(str, args)], cwd=d, env=env,
        stdout=subprocess.PIPE if stdout_closed else subprocess.DEVNULL,
        stderr=subprocess.PIPE, preexec_fn=limits,
    )  # fmt: skip
    if stdout_closed:
        proc.stdout.close()  # a reader that went away: `lpalfd ... | head -0`
    if sig is not None:
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        return -999, "HANG"
    return proc.returncode, err.decode(errors="replace")


def intact(d: Path, out: str, old: bytes) -> bool:
    """The output is the old file or a complete new one (it loads)."""
    p = d / out
    if not p.exists() or p.read_bytes() == old:
        return True
    try:
        if out.endswith(".json"):
            from lpalfd.transfer.skill import Skill

            Skill.load(p)
        elif out.endswith(".npz"):
            from lpalfd.transfer.model import TransferModel

            TransferModel.load(p)
        else:
            rows = p.read_text().splitlines()
            assert len(rows) > 2 and len({len(r.split(",")) for r in rows}) == 1
    except Exception:
        return False
    return True


SIGNAL_COMMANDS = {
    "fit": (lambda d: ["fit", "--robot-data", "babble.csv", "--config", "robot.toml",
                       "--demos", "demo.csv", "-o", "out.npz", "--quiet"], "out.npz", "model.npz"),
    "transfer": (lambda d: ["transfer", "model.npz", "demo.csv", "-o", "out.json", "--quiet"],
                 "out.json", "skill.json"),
    "rollout": (lambda d: ["rollout", "skill.json", "--dt", "2e-4", "-o", "out.csv"],
                "out.csv", None),
}  # fmt: skip
# handled: the exit code a shell expects and no temporary file; not handled by lpalfd
# (the default action, like SIGKILL): only the output's integrity is promised
HANDLED = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


def signal_case(command: str, sig: int, delay: float) -> None:
    @case("signals and OS limits", f"{command} + {signal.Signals(sig).name} at {delay:.1f} s")
    def f():
        d = fresh(f"sig-{command}-{sig}")
        make, out, src = SIGNAL_COMMANDS[command]
        if src:
            shutil.copy(d / src, d / out)
        old = (d / out).read_bytes() if (d / out).exists() else b""
        rc, err = run_proc(d, make(d), sig=sig, delay=delay)
        ok = intact(d, out, old) and "Traceback" not in err
        if sig in HANDLED:
            tmp = [p.name for p in d.iterdir() if p.name.endswith(".tmp")]
            ok = ok and rc in (0, HANDLED[sig], -sig) and not tmp
        return ok, f"rc={rc} {err.strip().splitlines()[-1][:120] if err.strip() else ''}"


for _cmd in SIGNAL_COMMANDS:
    for _sig, _delay in ((signal.SIGINT, 1.5), (signal.SIGHUP, 1.5), (signal.SIGINT, 0.3),
                         (signal.SIGUSR1, 1.5), (signal.SIGQUIT, 1.5)):  # fmt: skip
        signal_case(_cmd, _sig, _delay)


@case("signals and OS limits", "rollout with a file-size limit of 4 kB (EFBIG)")
def _fsize():
    d = fresh("fsize")
    rc, err = run_proc(d, ["rollout", "skill.json", "--dt", "1e-3", "-o", "out.csv"], fsize=4096)
    lines = [ln for ln in err.splitlines() if ln.strip() and "warning:" not in ln]
    tmp = [p.name for p in d.iterdir() if p.name.endswith(".tmp")]
    ok = rc == 2 and len(lines) == 1 and not (d / "out.csv").exists() and not tmp
    return ok, f"rc={rc} {lines[-1][:140] if lines else ''}"


@case("signals and OS limits", "rollout to a closed stdout pipe (-o /dev/stdout)")
def _pipe():
    d = fresh("pipe")
    rc, err = run_proc(d, ["rollout", "skill.json", "-o", "/dev/stdout"], stdout_closed=True)
    return rc in (0, 2) and "Traceback" not in err, f"rc={rc} {err.strip()[-140:]}"


@case("signals and OS limits", "transfer reading a FIFO as the demonstration")
def _fifo_in():
    d = fresh("fifo")
    os.mkfifo(d / "demo.fifo")
    rc, err = run_proc(d, ["transfer", "model.npz", "demo.fifo", "-o", "out.json", "--quiet"])
    lines = [ln for ln in err.splitlines() if ln.strip() and "warning:" not in ln]
    return rc == 2 and len(lines) == 1 and rc != -999, f"rc={rc} {err.strip()[-140:]}"


def sigint_loop(n: int) -> None:
    """SIGINT 0.25-0.45 s into ``lpalfd transfer`` (its imports), ``n`` times: how often
    the interrupt is lost (exit code 0), and with a traceback."""
    import collections
    import subprocess
    import time

    d = fresh("sigint-loop")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    counts: collections.Counter[tuple[int, bool]] = collections.Counter()
    for i in range(n):
        proc = subprocess.Popen(
            [sys.executable, "-m", "lpalfd.cli.main", "transfer", "model.npz", "demo.csv",
             "-o", "out.json", "--quiet"], cwd=d, env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )  # fmt: skip
        time.sleep(0.25 + 0.01 * (i % 20))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate()
        counts[(proc.returncode, "Traceback" in err.decode(errors="replace"))] += 1
    lost = sum(v for (rc, _tb), v in counts.items() if rc == 0)
    with_tb = sum(v for (rc, tb), v in counts.items() if rc == 0 and tb)
    print(f"SIGINT during start-up: {n} runs, lost (exit 0) {lost}, with a traceback {with_tb}")
    labels = {f"{rc}{' traceback' if tb else ''}": v for (rc, tb), v in sorted(counts.items())}
    print(f"exit codes: {labels}")
    shutil.rmtree(WORK, ignore_errors=True)


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--sigint-loop":
        sigint_loop(int(sys.argv[2]))
        return
    only = sys.argv[1] if len(sys.argv) > 1 else ""
    rows = []
    for cls, name, f in CASES:
        if only and only not in cls:
            continue
        ok, detail = f()
        rows.append((cls, name, ok, detail))
        print(f"{'ok ' if ok else 'BAD'} | {cls} | {name} | {detail}", flush=True)
    print()
    print("| class | cases | handled |")
    print("|---|---|---|")
    classes = dict.fromkeys(r[0] for r in rows)
    for c in classes:
        rs = [r for r in rows if r[0] == c]
        print(f"| {c} | {len(rs)} | {sum(r[2] for r in rs)} |")
    print(f"| all | {len(rows)} | {sum(r[2] for r in rows)} |")
    shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    import warnings

    warnings.simplefilter("ignore")
    main()
