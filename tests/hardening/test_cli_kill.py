"""Kill real commands at seeded random moments (issue 14, kill tests).

````fit``, ``transfer``, ``rollout``, ``reproduce`` and the API saves are started over an
existing good output and killed with SIGTERM or SIGKILL at a random time: the output is
the old file or a complete new one (it loads), never partial; after SIGTERM no temporary
file remains; a reproduce output folder holds one run's files, never a mix. The cases run
concurrently (each in its own folder) to keep the wall time to a few seconds.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")

SRC = str(Path(__file__).parents[2] / "src")
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
LPALFD = [sys.executable, "-m", "lpalfd.cli.main"]

# The API user's script. Its imports run with SIGTERM/SIGHUP blocked: a signal that lands
# while a compiled module initialises (numpy's, on a loaded machine) reaches Python
# wrapped in an ImportError whose traceback is the import machinery's, not the saves'
# under test (the command line unwraps it: cli.main._signal_in_chain). A signal before
# the first line gets the default action (-SIGTERM, nothing written); one during the
# imports is delivered when they are done, inside the try: exit 143. Either way the
# checks on disk apply.
API_SAVER = textwrap.dedent(
    """
    import signal
    import sys

    held = {signal.SIGTERM, signal.SIGHUP}
    signal.pthread_sigmask(signal.SIG_BLOCK, held)
    from lpalfd.cli._signals import Terminated, install_signal_handlers
    from lpalfd.transfer.model import TransferModel
    from lpalfd.transfer.skill import Skill

    install_signal_handlers()
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, held)  # a pending signal raises here
        model = TransferModel.load(sys.argv[1])
        skill = Skill.load(sys.argv[2])
        for i in range(10_000):
            model.summary["iteration"] = i
            model.save(sys.argv[3])
            skill.model = f"run {i}"
            skill.save(sys.argv[4])
            model.lpa.save(sys.argv[5])
    except Terminated as exc:
        sys.exit(exc.exit_code)
    """
)


@dataclass
class Case:
    name: str
    folder: Path
    cmd: list[str]
    sig: int
    delay: float
    outputs: list[str]
    proc: subprocess.Popen | None = None


def _check_file(path: Path, old: bytes) -> None:
    """The old bytes, or a complete new file that loads."""
    data = path.read_bytes()
    if data == old:
        return
    name = path.name
    if name.endswith(".json"):
        from lpalfd.transfer.skill import Skill

        Skill.load(path)
    elif name == "lpa.npz":
        from lpalfd.alignment import LocalProcrustesAnalysis

        LocalProcrustesAnalysis.load(path)
    elif name.endswith(".npz"):
        from lpalfd.transfer.model import TransferModel

        TransferModel.load(path)
    else:
        lines = data.decode().splitlines()
        assert lines[0] == "t,turn,lift,twist,bend"
        assert len(lines) > 2 and all(len(r.split(",")) == 5 for r in lines[1:])


REPRODUCE = ["reproduce", "fig14", "--quick", "--dataset", "lasa", "--sizes", "200", "--runs",
             "1", "--shapes", "Sshape", "--demos", "1", "--robots", "pr2", "--no-progress"]  # fmt: skip
# what a complete run writes (one figure per protocol: ours and the paper's)
FIG14 = ("fig14_ours.png", "fig14_paper.png", "fig14.json", "fig14.csv")


def _old_output_folder(target: Path) -> dict[str, bytes]:
    """A previous output folder (marker + the files of an earlier run)."""
    from lpalfd.io.outdir import atomic_output_dir

    with atomic_output_dir(target) as tmp:
        for name in FIG14:
            (tmp / name).write_bytes(f"old {name}\n".encode())
    return _folder(target)


def _folder(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lpalfd-output"}


def _check_folder(target: Path, old: dict[str, bytes], sig: int) -> None:
    """The old folder, or one complete new run: never a mix, never a partial file."""
    import json

    now = _folder(target)
    assert set(now) == set(old), (sig, sorted(now))
    same = [k for k in old if now[k] == old[k]]
    assert len(same) in (0, len(old)), (sig, same)
    if not same:
        json.loads(now["fig14.json"])
        for name in FIG14:
            if name.endswith(".png"):
                assert now[name].startswith(b"\x89PNG"), name
    if sig == signal.SIGTERM:
        left = [p.name for p in target.parent.iterdir() if p.name.startswith(f".{target.name}.")]
        assert not left, left


def _cases(teach: Path, root: Path, rng: random.Random) -> list[Case]:
    cases = []
    for sig in (signal.SIGTERM, signal.SIGKILL):
        target = root / f"reproduce-{sig.name}" / "out"
        target.parent.mkdir()
        _old_output_folder(target)
        cmd = [*LPALFD, *REPRODUCE, "--out", str(target)]
        cases.append(Case(f"reproduce-{sig.name}", target, cmd, sig, rng.uniform(2.0, 5.0), []))
    for name in ("fit", "transfer", "rollout", "api"):
        for sig in (signal.SIGTERM, signal.SIGKILL):
            d = root / f"{name}-{sig.name}"
            d.mkdir()
            for p in teach.iterdir():
                shutil.copy(p, d / p.name)
            shutil.copy(d / "model.npz", d / "out.npz")
            shutil.copy(d / "skill.json", d / "out.json")
            shutil.copy(d / "traj.csv", d / "out.csv")
            cmd = {
                "fit": [*LPALFD, "fit", "--robot-data", d / "babble.csv", "--config",
                        d / "robot.toml", "--demos", d / "demo.csv", "-o", d / "out.npz",
                        "--quiet"],
                "transfer": [*LPALFD, "transfer", d / "model.npz", d / "demo.csv", "-o",
                             d / "out.json", "--quiet"],
                "rollout": [*LPALFD, "rollout", d / "skill.json", "--dt", "2e-4", "-o",
                            d / "out.csv"],
                "api": [sys.executable, "-c", API_SAVER, d / "model.npz", d / "skill.json",
                        d / "out.npz", d / "out.json", d / "lpa.npz"],
            }[name]  # fmt: skip
            outputs = {"fit": ["out.npz"], "transfer": ["out.json"], "rollout": ["out.csv"],
                       "api": ["out.npz", "out.json"]}[name]  # fmt: skip
            delay = rng.uniform(1.2, 3.5)
            cases.append(Case(f"{name}-{sig.name}", d, [str(c) for c in cmd], sig, delay, outputs))
    return cases


# -SIGTERM: the signal came before the interpreter reached lpalfd's handlers (a loaded
# machine): the default action, with nothing written yet; the checks on disk still apply.


def _run_all(cases: list[Case]) -> None:
    t0 = time.monotonic()
    for c in cases:
        c.proc = subprocess.Popen(c.cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV)
    for c in sorted(cases, key=lambda c: c.delay):
        time.sleep(max(0.0, t0 + c.delay - time.monotonic()))
        if c.proc.poll() is None:
            c.proc.send_signal(c.sig)
    for c in cases:
        c.proc.wait(timeout=120)


def test_kill_commands_and_api_saves(teach_files, tmp_path):
    rng = random.Random(14)
    cases = _cases(teach_files, tmp_path, rng)
    _run_all(cases)
    for c in cases:
        err = c.proc.stderr.read().decode() if c.proc.stderr else ""
        assert "Traceback" not in err, (c.name, err)
        if c.name.startswith("reproduce"):
            _check_folder(c.folder, {n: f"old {n}\n".encode() for n in FIG14}, c.sig)
            if c.sig == signal.SIGTERM:
                assert c.proc.returncode in (0, 143, -signal.SIGTERM), (
                    c.name,
                    c.proc.returncode,
                    err,
                )
            continue
        for out in c.outputs:
            src = {"out.npz": "model.npz", "out.json": "skill.json", "out.csv": "traj.csv"}[out]
            _check_file(c.folder / out, (c.folder / src).read_bytes())
        lpa = c.folder / "lpa.npz"
        if lpa.exists() and lpa.stat().st_size:
            _check_file(lpa, b"")
        if c.sig == signal.SIGTERM:
            assert c.proc.returncode in (0, 143, -signal.SIGTERM), (c.name, c.proc.returncode, err)
            left = [p.name for p in c.folder.iterdir() if p.name.endswith(".tmp")]
            assert not left, (c.name, left)
