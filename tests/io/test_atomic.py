"""atomic_write / check_output_path: permissions, special files, links, refusals, clean-up."""

from __future__ import annotations

import errno
import os
import signal
import stat
import threading
from pathlib import Path

import pytest

from lpalfd.cli._signals import Terminated, install_signal_handlers
from lpalfd.exceptions import LpalfdError
from lpalfd.io.atomic import atomic_write, check_output_path, resolve_output


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask():
    """Set a umask for one test and restore the previous one."""
    old = os.umask(0o022)
    os.umask(old)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(old)


def test_write_and_replace(tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    with atomic_write(out) as fh:
        fh.write("a,b\n1,2\n")
    assert out.read_bytes() == b"a,b\n1,2\n"  # newline="" : no translation
    with atomic_write(out, "wb") as fh:
        fh.write(b"\x00\x01")
    assert out.read_bytes() == b"\x00\x01"
    assert _leftovers(tmp_path) == []


def test_encoding_keyword(tmp_path: Path) -> None:
    out = tmp_path / "t.txt"
    with atomic_write(out, encoding="latin-1") as fh:
        fh.write("é")
    assert out.read_bytes() == b"\xe9"


def test_exception_keeps_old_file_and_removes_temp(tmp_path: Path) -> None:
    out = tmp_path / "out.txt"
    out.write_text("old")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_write(out) as fh:
                fh.write("new, half")
                raise exc
        assert out.read_text() == "old"
        assert _leftovers(tmp_path) == []


def test_bad_mode_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="mode"):
        with atomic_write(tmp_path / "x", "a"):
            pass


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_file_follows_umask(tmp_path: Path, umask, mask: int, expected: int) -> None:
    umask(mask)
    out = tmp_path / "new.txt"
    with atomic_write(out) as fh:
        fh.write("x")
    assert _mode(out) == expected


@pytest.mark.parametrize("existing", [0o644, 0o600, 0o640, 0o755])
def test_existing_file_keeps_its_mode(tmp_path: Path, umask, existing: int) -> None:
    umask(0o077)  # would give 0600 to a new file
    out = tmp_path / "kept.txt"
    out.write_text("old")
    os.chmod(out, existing)
    with atomic_write(out) as fh:
        fh.write("new")
    assert out.read_text() == "new"
    assert _mode(out) == existing


def test_dev_null_is_written_through() -> None:
    if not os.access("/dev/null", os.W_OK):
        pytest.skip("/dev/null not writable here")
    before = os.stat("/dev/null")
    with atomic_write("/dev/null") as fh:
        fh.write("discarded")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode)  # still the device, not replaced by a file
    assert (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)
    assert check_output_path("/dev/null") == Path("/dev/null")
    assert resolve_output("/dev/null") == (Path("/dev/null"), True)


def test_fifo_is_written_through(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received: list[bytes] = []

    def reader() -> None:
        with open(fifo, "rb") as fh:
            received.append(fh.read())

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    check_output_path(fifo)
    with atomic_write(fifo, "wb") as fh:
        fh.write(b"streamed")
    thread.join(timeout=5)
    assert received == [b"streamed"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert _leftovers(tmp_path) == []


def test_symlink_target_replaced_link_kept(tmp_path: Path) -> None:
    real_dir = tmp_path / "real"
    real_dir.mkdir()
    target = real_dir / "model.npz"
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.npz"
    link.symlink_to(target)
    with atomic_write(link) as fh:
        fh.write("new")
    assert link.is_symlink()
    assert os.readlink(link) == str(target)
    assert target.read_text() == "new"
    assert _mode(target) == 0o640
    assert _leftovers(tmp_path) == [] and _leftovers(real_dir) == []


def test_dangling_symlink_creates_target(tmp_path: Path) -> None:
    link = tmp_path / "link.txt"
    link.symlink_to(tmp_path / "created.txt")
    with atomic_write(link) as fh:
        fh.write("x")
    assert link.is_symlink() and (tmp_path / "created.txt").read_text() == "x"


def test_symlink_loop_refused(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(LpalfdError, match=r"'.*a'"):
        check_output_path(a)
    with pytest.raises(LpalfdError):
        with atomic_write(a):
            pass


@pytest.mark.parametrize("bad", ["", "   "])
def test_empty_path_refused(bad: str) -> None:
    with pytest.raises(LpalfdError, match="empty"):
        check_output_path(bad)


def test_directory_refused(tmp_path: Path) -> None:
    with pytest.raises(LpalfdError, match="is a directory"):
        check_output_path(tmp_path)
    with pytest.raises(LpalfdError, match="is a directory"):
        with atomic_write(tmp_path):
            pass


def test_missing_parent_refused(tmp_path: Path) -> None:
    out = tmp_path / "nope" / "out.txt"
    with pytest.raises(LpalfdError, match="does not exist") as info:
        check_output_path(out, what="--out")
    msg = str(info.value)
    assert "\n" not in msg and "--out" in msg and "out.txt" in msg
    (tmp_path / "file").write_text("")
    with pytest.raises(LpalfdError, match="is not a folder"):
        check_output_path(tmp_path / "file" / "out.txt")


def test_unwritable_parent_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # os.access is what decides (root passes every permission bit, so simulate).
    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda p, m: False if Path(p) == tmp_path else real_access(p, m)
    )
    with pytest.raises(LpalfdError, match="not writable"):
        check_output_path(tmp_path / "out.txt")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_unwritable_parent_refused_for_real(tmp_path: Path) -> None:  # pragma: no cover
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        with pytest.raises(LpalfdError, match="not writable"):
            check_output_path(locked / "out.txt")
        with pytest.raises(LpalfdError, match="not writable"):
            with atomic_write(locked / "out.txt"):
                pass
    finally:
        os.chmod(locked, 0o700)


def test_block_device_refused() -> None:
    for dev in ("/dev/loop0", "/dev/sda", "/dev/vda", "/dev/nvme0n1"):
        if os.path.exists(dev) and stat.S_ISBLK(os.stat(dev).st_mode):
            with pytest.raises(LpalfdError, match="block device"):
                check_output_path(dev)
            return
    pytest.skip("no block device to test with")


def test_output_equal_to_input_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    inp = tmp_path / "babbling.csv"
    inp.write_bytes(b"q1,x\n0.1,0.2\n")
    original = inp.read_bytes()
    hard = tmp_path / "hard.csv"
    os.link(inp, hard)
    soft = tmp_path / "soft.csv"
    soft.symlink_to(inp)
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    same = [
        inp,
        str(inp),
        hard,
        soft,
        Path("..") / "babbling.csv",
        tmp_path / "sub/../babbling.csv",
    ]
    for out in same:
        with pytest.raises(LpalfdError, match="is the input file"):
            check_output_path(out, inputs=[tmp_path / "other.toml", inp], what="--out")
    assert inp.read_bytes() == original
    # a new file with a different name, and None inputs, are fine
    assert check_output_path(tmp_path / "model.npz", inputs=[inp, None]) == tmp_path / "model.npz"
    # an input given by a name that does not exist yet is compared by resolved name
    with pytest.raises(LpalfdError):
        check_output_path(tmp_path / "x.npz", inputs=[Path("..") / "x.npz"])


def test_read_only_existing_file_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "ro.txt"
    out.write_text("keep")
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if Path(p) == out else real_access(p, m))
    with pytest.raises(LpalfdError, match="read-only"):
        check_output_path(out)


def test_sigterm_inside_write_removes_temp(tmp_path: Path) -> None:
    out = tmp_path / "out.bin"
    out.write_bytes(b"old")
    restore = install_signal_handlers()
    try:
        with pytest.raises(Terminated) as info:
            with atomic_write(out, "wb") as fh:
                fh.write(b"half")
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):  # the handler runs at the next bytecode
                    fh.write(b"more")
        assert info.value.exit_code == 128 + signal.SIGTERM
        assert isinstance(info.value, KeyboardInterrupt)
    finally:
        restore()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert out.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_second_signal_ignored_during_cleanup() -> None:
    restore = install_signal_handlers([signal.SIGTERM])
    try:
        with pytest.raises(Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
        os.kill(os.getpid(), signal.SIGTERM)  # already terminating: no second raise
        for _ in range(1000):
            pass
    finally:
        restore()


def test_handlers_not_installed_off_main_thread() -> None:
    results: list[object] = []
    t = threading.Thread(target=lambda: results.append(install_signal_handlers()()))
    t.start()
    t.join()
    assert results == [None]
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_fd_aliases_are_written_through(tmp_path: Path) -> None:
    f = tmp_path / "redirected.txt"
    f.write_text("shell truncates, then we write")
    fd = os.open(f, os.O_WRONLY)
    try:
        alias = f"/proc/self/fd/{fd}"
        if not os.path.exists(alias):
            pytest.skip("no /proc here")
        assert resolve_output(alias) == (Path(alias), True)
        with atomic_write(alias) as fh:
            fh.write("via the descriptor")
    finally:
        os.close(fd)
    # the same inode was written (no rename): what the shell's redirection points to
    assert f.read_text() == "via the descriptor"
    assert _leftovers(tmp_path) == []
    if os.path.exists("/dev/stdout"):
        assert resolve_output("/dev/stdout")[1] is True


def test_disk_full_is_one_line_and_keeps_old_file(tmp_path: Path) -> None:
    out = tmp_path / "model.npz"
    out.write_bytes(b"old")
    with pytest.raises(LpalfdError, match="No space left on device; the previous file"):
        with atomic_write(out, "wb") as fh:
            fh.write(b"new")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert out.read_bytes() == b"old"
    assert _leftovers(tmp_path) == []
    with pytest.raises(OSError, match="unrelated") as info:  # other errors are not hidden
        with atomic_write(out, "wb"):
            raise OSError(errno.EACCES, "unrelated")
    assert not isinstance(info.value, LpalfdError)


def test_dev_full_written_through_reports_one_line() -> None:
    if not os.access("/dev/full", os.W_OK):
        pytest.skip("no /dev/full")
    with pytest.raises(LpalfdError, match=r"'/dev/full'.*the output is incomplete"):
        with atomic_write("/dev/full", "wb") as fh:
            fh.write(b"x" * 100_000)


def test_handled_signals_context_restores() -> None:
    from lpalfd.cli._signals import handled_signals

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated):
        with handled_signals():
            assert signal.getsignal(signal.SIGTERM) is not before
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
    assert signal.getsignal(signal.SIGTERM) is before


def test_ignored_signal_stays_ignored() -> None:
    """Under ``nohup`` SIGHUP is ignored: installing the handlers must not undo that."""
    old = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        restore = install_signal_handlers()
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, signal.SIG_IGN)
        restore()
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, old)
