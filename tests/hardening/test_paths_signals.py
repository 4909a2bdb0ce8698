"""Output paths, special files, modes, pipes and signals (issue 14, "paths and signals").

Every refused output is refused before the work (nothing printed on stdout, no file
touched); special files and symbolic links are handled deliberately; outputs keep the
umask / the replaced file's mode; Ctrl-C and SIGTERM are one line with no temporary file
left; a closed pipe is no traceback.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import assert_user_error, snapshot

ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _lpalfd_env() -> dict[str, str]:
    src = str(Path(__file__).parents[2] / "src")
    return {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}


def _commands(d: Path, out: str | Path) -> dict[str, list[object]]:
    return {
        "fit": ["fit", "--robot-data", d / "babble.csv", "--config", d / "robot.toml",
                "--demos", d / "demo.csv", "-o", out, "--quiet"],
        "transfer": ["transfer", d / "model.npz", d / "demo.csv", "-o", out, "--quiet"],
        "rollout": ["rollout", d / "skill.json", "-o", out],
        "plot": ["plot", d / "skill.json", "-o", out],
        "simulate": ["simulate-babbling", "--urdf", d / "arm.urdf", "--base", "base", "--tip",
                     "tool", "--config", d / "robot.toml", "-n", "50", "-o", out],
    }  # fmt: skip


SAME_AS_INPUT = [
    ("fit", "babble.csv"),
    ("fit", "demo.csv"),
    ("fit", "robot.toml"),
    ("transfer", "model.npz"),
    ("transfer", "demo.csv"),
    ("rollout", "skill.json"),
    ("plot", "skill.json"),
    ("simulate", "arm.urdf"),
    ("simulate", "robot.toml"),
]


@pytest.mark.parametrize(
    ("command", "name"), SAME_AS_INPUT, ids=[f"{c}-o-{n}" for c, n in SAME_AS_INPUT]
)
def test_output_equal_to_an_input_is_refused(workdir, cli, command, name):
    before = snapshot(workdir)
    _rc, out, _err = res = cli(*_commands(workdir, workdir / name)[command])
    assert_user_error(res, name, "input")
    assert out == ""  # refused before the work
    assert snapshot(workdir) == before


def test_output_through_a_link_to_an_input_is_refused(workdir, cli):
    (workdir / "alias.csv").symlink_to(workdir / "babble.csv")
    before = snapshot(workdir)
    assert_user_error(cli(*_commands(workdir, workdir / "alias.csv")["fit"]), "input")
    assert snapshot(workdir) == before


BAD_OUTPUTS = [
    ("dir", lambda d: d, "is a directory"),
    ("empty", lambda d: "", "empty"),
    ("blank", lambda d: "  ", "empty"),
    ("missing-folder", lambda d: d / "no" / "such" / "x.out", "does not exist"),
    ("file-as-folder", lambda d: d / "demo.csv" / "x.out", "not a folder"),
]


@pytest.mark.parametrize("command", ["fit", "transfer", "rollout", "simulate"])
@pytest.mark.parametrize(
    ("out", "needle"), [c[1:] for c in BAD_OUTPUTS], ids=[c[0] for c in BAD_OUTPUTS]
)
def test_unusable_output_is_refused_before_the_work(workdir, cli, command, out, needle):
    before = snapshot(workdir)
    _rc, stdout, _err = res = cli(*_commands(workdir, out(workdir))[command])
    assert_user_error(res, needle)
    assert stdout == ""
    assert snapshot(workdir) == before


def test_plot_unknown_format_is_refused_before_the_work(workdir, cli):
    assert_user_error(cli(*_commands(workdir, workdir / "p.xyz")["plot"]), "'xyz'", "png")
    assert not (workdir / "p.xyz").exists()


@pytest.mark.skipif(ROOT, reason="root may write anywhere")
def test_read_only_folder_and_unreadable_input(workdir, cli):
    ro = workdir / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert_user_error(cli(*_commands(workdir, ro / "t.csv")["rollout"]), "not writable")
    finally:
        ro.chmod(0o755)
    (workdir / "skill.json").chmod(0)
    try:
        assert_user_error(cli(*_commands(workdir, workdir / "t.csv")["rollout"]), "skill.json")
    finally:
        (workdir / "skill.json").chmod(0o644)


@pytest.mark.parametrize("what", ["fig14", "all"])
def test_reproduce_out_must_be_a_folder(workdir, cli, what):
    before = snapshot(workdir)
    res = cli("reproduce", what, "--quick", "--dataset", "lasa", "--out", workdir / "demo.csv")
    assert_user_error(res, "demo.csv", "not a folder")
    res = cli("reproduce", what, "--quick", "--dataset", "lasa", "--out", workdir)
    assert_user_error(res, "not an lpalfd output folder")
    res = cli("demo", "--out", workdir / "demo.csv")
    assert_user_error(res, "demo.csv", "not a folder")
    assert snapshot(workdir) == before


def _device(workdir: Path, name: str, minor: int) -> Path:
    """``/dev/NAME``, or as root a private node of the same device in ``workdir``: a
    regression run as root must not replace the system's /dev/null (it did, in 0.1)."""
    if ROOT:
        node = workdir / name
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, minor))
        return node
    if not os.path.exists(f"/dev/{name}"):
        pytest.skip(f"no /dev/{name}")
    return Path(f"/dev/{name}")


def test_full_disk_is_one_line(workdir, cli):
    full = _device(workdir, "full", 7)
    assert_user_error(cli(*_commands(workdir, full)["rollout"]), "No space left")
    assert stat.S_ISCHR(os.stat(full).st_mode)


# ------------------------------------------------------------------ special files, modes
def test_dev_null_stays_a_device(workdir, cli):
    null = _device(workdir, "null", 3)
    before = os.stat(null)
    assert cli(*_commands(workdir, null)["rollout"])[0] == 0
    after = os.stat(null)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev


def test_fifo_output_is_written_through(workdir, cli):
    fifo = workdir / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    rc = cli(*_commands(workdir, fifo)["rollout"])[0]
    reader.join(10)
    assert rc == 0
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got and got[0].startswith(b"t,turn,lift,twist,bend")


def test_symlink_output_replaces_its_target_and_stays(workdir, cli):
    (workdir / "real.csv").write_text("old\n")
    (workdir / "link.csv").symlink_to("real.csv")
    assert cli(*_commands(workdir, workdir / "link.csv")["rollout"])[0] == 0
    assert (workdir / "link.csv").is_symlink()
    assert (workdir / "real.csv").read_text().startswith("t,turn")


def test_modes_follow_the_umask_and_the_replaced_file(workdir, cli):
    old = os.umask(0o022)
    try:
        assert cli(*_commands(workdir, workdir / "new.csv")["rollout"])[0] == 0
        assert stat.S_IMODE(os.stat(workdir / "new.csv").st_mode) == 0o644
        for mode in (0o644, 0o640, 0o664):
            (workdir / "old.csv").write_text("x\n")
            (workdir / "old.csv").chmod(mode)
            assert cli(*_commands(workdir, workdir / "old.csv")["rollout"])[0] == 0
            assert stat.S_IMODE(os.stat(workdir / "old.csv").st_mode) == mode
        os.umask(0o077)
        assert cli(*_commands(workdir, workdir / "private.csv")["rollout"])[0] == 0
        assert stat.S_IMODE(os.stat(workdir / "private.csv").st_mode) == 0o600
    finally:
        os.umask(old)


# -------------------------------------------------------------------- pipes and signals
def test_interrupt_is_one_line_and_leaves_no_temporary_file(workdir):
    """Ctrl-C (SIGINT) and SIGTERM during a fit, and a closed pipe (``| head -c 10``),
    run side by side. The pipe is named /proc/self/fd/1, not /dev/stdout: a regression run
    as root must not replace the system's /dev/stdout link (0.1 did)."""
    pipe_cmd = [sys.executable, "-m", "lpalfd.cli.main", "rollout", str(workdir / "skill.json"),
                "--dt", "1e-3", "-o", "/proc/self/fd/1"]  # fmt: skip
    pipe = subprocess.Popen(
        pipe_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_lpalfd_env()
    )
    runs = []
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        out = workdir / f"m-{int(sig)}.npz"
        cmd = [
            sys.executable,
            "-m",
            "lpalfd.cli.main",
            *map(str, _commands(workdir, out)["fit"]),
            "--tune",
        ]
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_lpalfd_env()
        )
        runs.append((sig, code, out, proc))
    # the fit takes ~2 s here, its imports ~0.8 s: the signals land in the work on most
    # machines. One that lands after the work (a fast machine) must be ignored: the
    # outputs are complete, the command exits 0 (a kill in the interpreter's 0.2 s
    # shutdown was a silent exit -15 before run() ignored late signals).
    from lpalfd.transfer.model import TransferModel

    time.sleep(1.2)
    for sig, _code, _out, proc in runs:
        proc.send_signal(sig)
    for sig, code, out, proc in runs:
        _, err = proc.communicate(timeout=60)
        text = err.decode()
        assert "Traceback" not in text, text
        if proc.returncode == 0:  # finished before the signal: a complete model
            TransferModel.load(out)
            continue
        # -sig: after the one line, Python re-raised SIGINT at exit (a Ctrl-C that hit an
        # import run by C code marks the interpreter): a shell reports it as 128 + sig too
        assert proc.returncode in (code, -sig), (proc.returncode, text)
        assert len(text.strip().splitlines()) == 1, text
        if out.exists():  # the signal came after the atomic rename: complete, never partial
            TransferModel.load(out)
    assert not [p for p in workdir.iterdir() if p.name.endswith(".tmp")]
    assert pipe.stdout is not None
    pipe.stdout.read(10)
    pipe.stdout.close()
    _, err = pipe.communicate(timeout=60)
    assert b"Traceback" not in err, err
    assert pipe.returncode in (0, 2), err
    assert len(err.decode().strip().splitlines()) <= 1


def test_signal_after_the_work_is_ignored(workdir):
    """The console script's entry (``run``): once a command is done, a signal during the
    interpreter's shutdown does not turn it into a silent kill. The command below
    finishes, then sends itself SIGTERM and SIGINT from an exit hook (as a late ``kill``
    would land): the exit code stays 0 and nothing is printed."""
    code = (
        "import atexit, os, signal, sys, time\n"
        "from lpalfd.cli.main import run\n"
        "def late():\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    time.sleep(0.2)\n"
        "atexit.register(late)\n"
        "sys.argv[1:] = ['rollout', sys.argv[1], '-o', sys.argv[2]]\n"
        "sys.exit(run())\n"
    )
    out = workdir / "late.csv"
    proc = subprocess.run(
        [sys.executable, "-c", code, str(workdir / "skill.json"), str(out)],
        capture_output=True,
        env=_lpalfd_env(),
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr.decode()
    assert proc.stderr.decode().strip() == ""
    assert out.read_bytes() == (workdir / "traj.csv").read_bytes()
