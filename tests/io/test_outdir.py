"""atomic_output_dir / check_output_dir: one run's files or the old ones, never the user's."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

import lpalfd.io.outdir as outdir
from lpalfd.cli._signals import Terminated, install_signal_handlers
from lpalfd.exceptions import LpalfdError
from lpalfd.io.outdir import MARKER, atomic_output_dir, check_output_dir, is_output_dir


def _hidden(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def _run(dest: Path, run: str, files: tuple[str, ...] = ("a.txt", "b.txt")) -> None:
    with atomic_output_dir(dest) as tmp:
        for name in files:
            (tmp / name).write_text(run)


def test_new_folder_then_replaced(tmp_path: Path) -> None:
    dest = tmp_path / "results"
    _run(dest, "1", ("a.txt", "b.txt", "only-in-1.txt"))
    assert is_output_dir(dest)
    assert sorted(p.name for p in dest.iterdir()) == [MARKER, "a.txt", "b.txt", "only-in-1.txt"]
    _run(dest, "2")
    # the whole folder is from run 2: no file of run 1 survives
    assert sorted(p.name for p in dest.iterdir()) == [MARKER, "a.txt", "b.txt"]
    assert {(dest / n).read_text() for n in ("a.txt", "b.txt")} == {"2"}
    assert _hidden(tmp_path) == []


def test_failure_keeps_old_folder(tmp_path: Path) -> None:
    dest = tmp_path / "results"
    _run(dest, "1")
    for exc in (RuntimeError("fit failed"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_output_dir(dest) as tmp:
                (tmp / "a.txt").write_text("2")
                raise exc
        assert (dest / "a.txt").read_text() == "1" and (dest / "b.txt").read_text() == "1"
        assert _hidden(tmp_path) == []


def test_sigterm_keeps_old_folder(tmp_path: Path) -> None:
    dest = tmp_path / "results"
    _run(dest, "1")
    restore = install_signal_handlers()
    try:
        with pytest.raises(Terminated):
            with atomic_output_dir(dest) as tmp:
                (tmp / "a.txt").write_text("2")
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):
                    pass
    finally:
        restore()
    assert (dest / "a.txt").read_text() == "1"
    assert _hidden(tmp_path) == []


def test_foreign_folder_never_replaced(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    with pytest.raises(LpalfdError, match="not an lpalfd output folder"):
        check_output_dir(home)
    with pytest.raises(LpalfdError, match="not an lpalfd output folder"):
        with atomic_output_dir(home):
            pytest.fail("must not start")  # pragma: no cover
    assert (home / "thesis.tex").read_text() == "years of work"
    assert _hidden(tmp_path) == []


def test_empty_existing_folder_accepted(tmp_path: Path) -> None:
    dest = tmp_path / "empty"
    dest.mkdir()
    _run(dest, "1")
    assert (dest / "a.txt").read_text() == "1"


def test_refusals(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(LpalfdError, match="not a folder"):
        check_output_dir(tmp_path / "file")
    with pytest.raises(LpalfdError, match="empty"):
        check_output_dir("")
    with pytest.raises(LpalfdError, match="does not exist"):
        check_output_dir(tmp_path / "missing" / "out")


def test_input_inside_output_refused(tmp_path: Path) -> None:
    dest = tmp_path / "results"
    _run(dest, "1")
    inp = dest / "a.txt"
    with pytest.raises(LpalfdError, match="would delete it"):
        check_output_dir(dest, inputs=[tmp_path / "robot.toml", inp], what="--out")
    with pytest.raises(LpalfdError, match="would delete it"):
        check_output_dir(dest, inputs=[dest])
    assert check_output_dir(tmp_path / "other", inputs=[inp]) == tmp_path / "other"


def test_symlinked_output_folder(tmp_path: Path) -> None:
    real = tmp_path / "real"
    _run(real, "1")
    link = tmp_path / "link"
    link.symlink_to(real)
    _run(link, "2")
    assert link.is_symlink() and (real / "a.txt").read_text() == "2"


DEAD = 2**22 + 12345  # above the default pid_max: never a live process


def test_stale_temp_of_dead_process_cleaned(tmp_path: Path) -> None:
    dest = tmp_path / "results"
    _run(dest, "1")
    marker = (dest / MARKER).read_text()
    # what SIGKILL-ed runs leave: a temp folder with the marker, an empty one
    stale = tmp_path / f".results.{DEAD}-{'0' * 16}.tmp"
    stale.mkdir()
    (stale / MARKER).write_text(marker)
    (stale / "a.txt").write_text("half")
    empty = tmp_path / f".results.{DEAD}-{'4' * 16}.tmp"
    empty.mkdir()
    # left alone: a live process's temp folder, a folder without marker, another name
    live = tmp_path / f".results.{os.getppid()}-{'1' * 16}.tmp"
    live.mkdir()
    (live / MARKER).write_text(marker)
    foreign = tmp_path / f".results.{DEAD}-{'2' * 16}.tmp"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("user data")
    other = tmp_path / f".other.{DEAD}-{'5' * 16}.tmp"
    other.mkdir()
    (other / MARKER).write_text(marker)
    _run(dest, "2")
    assert not stale.exists() and not empty.exists()
    assert live.exists() and (foreign / "mine.txt").exists() and other.exists()


def test_fallback_swap_and_recovery(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dest = tmp_path / "results"
    _run(dest, "1")
    monkeypatch.setattr(outdir, "_exchange", lambda a, b: False)  # no renameat2
    _run(dest, "2")
    assert (dest / "a.txt").read_text() == "2"
    assert _hidden(tmp_path) == []
    # killed between the two renames: no `results`, the old one under .results.X.old
    old = tmp_path / f".results.{DEAD}-{'3' * 16}.old"
    os.rename(dest, old)
    with pytest.raises(RuntimeError):
        with atomic_output_dir(dest):
            # before the new run starts, the old folder is back
            assert (dest / "a.txt").read_text() == "2"
            raise RuntimeError("stop")
    assert (dest / "a.txt").read_text() == "2"
    assert _hidden(tmp_path) == []


def test_rename_failure_in_fallback_puts_old_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dest = tmp_path / "results"
    _run(dest, "1")
    monkeypatch.setattr(outdir, "_exchange", lambda a, b: False)
    real_rename = os.rename
    calls = []

    def rename(a: object, b: object) -> None:
        calls.append((a, b))
        if len(calls) == 2:
            raise KeyboardInterrupt  # between the two renames
        real_rename(a, b)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(KeyboardInterrupt):
        _run(dest, "2")
    monkeypatch.setattr(os, "rename", real_rename)
    assert (dest / "a.txt").read_text() == "1"
    assert _hidden(tmp_path) == []


def test_new_folder_follows_umask(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        _run(tmp_path / "r", "1")
    finally:
        os.umask(old)
    assert (tmp_path / "r").stat().st_mode & 0o777 == 0o750


def test_symlink_loop_refused(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(LpalfdError, match="loop"):
        check_output_dir(a)


def test_dangling_symlink_creates_target(tmp_path: Path) -> None:
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "made")
    _run(link, "1")
    assert link.is_symlink() and (tmp_path / "made" / "a.txt").read_text() == "1"
