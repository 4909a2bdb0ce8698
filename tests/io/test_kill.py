"""Kill a writer at random moments: the old output is intact or the new one complete.

A child process rewrites a file (or an output folder) in a loop through
``atomic_write`` / ``atomic_output_dir`` with the CLI's signal handlers installed; the
test kills it with SIGTERM or SIGKILL at seeded random times and checks what is on disk.
After SIGTERM no temporary file or folder may remain; after SIGKILL leftovers are
allowed (nothing can catch SIGKILL) but the output is never partial, and the next run
removes a dead run's temporary folder.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import lpalfd

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")

SRC = str(Path(lpalfd.__file__).resolve().parents[1])
SIZE = 1024 * 1024  # bytes per version of the file
N_FILES = 8  # files per output folder

FILE_WRITER = textwrap.dedent(
    """
    import sys
    from lpalfd.cli._signals import Terminated, install_signal_handlers
    from lpalfd.io.atomic import atomic_write

    out, size = sys.argv[1], int(sys.argv[2])
    install_signal_handlers()
    try:
        i = 0
        while True:
            i += 1
            block = bytes([1 + i % 250]) * 65536
            with atomic_write(out, "wb") as fh:
                for _ in range(size // 65536):
                    fh.write(block)
            if i == 1:
                print("ready", flush=True)  # one version written: the kills come now
    except Terminated as exc:
        sys.exit(exc.exit_code)
    """
)

DIR_WRITER = textwrap.dedent(
    """
    import os, sys
    from lpalfd.cli._signals import Terminated, install_signal_handlers
    from lpalfd.io.outdir import atomic_output_dir

    dest, n_files = sys.argv[1], int(sys.argv[2])
    install_signal_handlers()
    try:
        run = 0
        while True:
            run += 1
            with atomic_output_dir(dest) as tmp:
                for k in range(n_files):
                    (tmp / f"f{k:02d}.txt").write_text(f"{os.getpid()}-{run}\\n" * 2000)
            if run == 1:
                print("ready", flush=True)
    except Terminated as exc:
        sys.exit(exc.exit_code)
    """
)


def _start(script: str, *args: str) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-c", script, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if line.strip() != "ready":  # pragma: no cover - diagnostic
        proc.kill()
        pytest.fail(f"writer did not start: {proc.communicate()[1]}")
    return proc


def _kill(proc: subprocess.Popen[str], sig: int, delay: float) -> int:
    time.sleep(delay)
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=10)
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM, err
    else:
        assert proc.returncode == -signal.SIGKILL
    return proc.returncode


def _check_file(path: Path) -> None:
    data = path.read_bytes()
    assert len(data) == SIZE, "a partial file"
    assert data.count(data[:1]) == SIZE, "a mix of two versions"


def _temp_files(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_atomic_write_killed(tmp_path: Path, sig: int) -> None:
    rng = random.Random(1234 + sig)
    out = tmp_path / "model.bin"
    out.write_bytes(b"\xff" * SIZE)  # the "old" file
    versions = set()
    for _ in range(4):
        proc = _start(FILE_WRITER, str(out), str(SIZE))
        _kill(proc, sig, rng.uniform(0.02, 0.25))
        _check_file(out)
        versions.add(out.read_bytes()[:1])
        leftovers = _temp_files(tmp_path)
        if sig == signal.SIGTERM:
            assert leftovers == [], "SIGTERM left a temporary file"
        for p in leftovers:  # SIGKILL: allowed, never read; remove for the next round
            p.unlink()
    assert b"\xff" not in versions  # every writer replaced the old file at least once


def _check_dir(dest: Path) -> str:
    files = sorted(p.name for p in dest.iterdir())
    assert files == [".lpalfd-output"] + [f"f{k:02d}.txt" for k in range(N_FILES)]
    contents = {(dest / n).read_text() for n in files[1:]}
    assert len(contents) == 1, "files of two runs mixed in one folder"
    return contents.pop()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_atomic_output_dir_killed(tmp_path: Path, sig: int) -> None:
    from lpalfd.io.outdir import atomic_output_dir

    rng = random.Random(99 + sig)
    dest = tmp_path / "results"
    with atomic_output_dir(dest) as tmp:  # the "old" folder
        for k in range(N_FILES):
            (tmp / f"f{k:02d}.txt").write_text("old\n")
    runs = set()
    for _ in range(3):
        proc = _start(DIR_WRITER, str(dest), str(N_FILES))
        _kill(proc, sig, rng.uniform(0.02, 0.25))
        runs.add(_check_dir(dest))
        hidden = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
        if sig == signal.SIGTERM:
            assert hidden == [], "SIGTERM left a temporary folder"
    assert "old\n" not in runs and len(runs) == 3  # each writer replaced the folder
    # the next run cleans up what a SIGKILL-ed run left
    with atomic_output_dir(dest) as tmp:
        for k in range(N_FILES):
            (tmp / f"f{k:02d}.txt").write_text("last\n")
    assert _check_dir(dest) == "last\n"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
