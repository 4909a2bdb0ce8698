"""Atomic output folders: a command's files all come from one run, or the old ones stay.

A command that writes several files (a report, figures, a model) writes them into a
temporary folder ``.NAME.PID-XXXXXXXXXXXXXXXX.tmp`` beside the destination, inside
:func:`atomic_output_dir`. When the ``with`` block ends without an exception the
temporary folder replaces the old output folder in one step:

- on Linux with ``renameat2(RENAME_EXCHANGE)`` (glibc >= 2.28, most local file systems)
  the two folders swap names atomically: at every instant ``NAME`` is the complete old
  folder or the complete new one; the old one is then deleted;
- elsewhere the old folder is renamed to ``.NAME.PID-XXXX.old``, the new one to ``NAME``, and
  the old one deleted. A kill between the two renames leaves no ``NAME``; the next run
  puts the old folder back before it starts (never a mix of two runs).

On an exception (also ``KeyboardInterrupt`` and SIGTERM turned into an exception by
:func:`lpalfd.cli._signals.install_signal_handlers`) the temporary folder is removed and
the old folder is untouched. After SIGKILL the temporary folder stays; the next run with
the same destination deletes it: its name holds the id of a process that no longer runs
and it holds the marker (removed last) or nothing.

Every output folder holds a marker file :data:`MARKER` (``.lpalfd-output``). An existing
destination folder without the marker that is not empty (say the user's home folder
given by mistake) is refused, never deleted; only folders with a marker are replaced or
cleaned up.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import secrets
import shutil
import socket
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from lpalfd.exceptions import LpalfdError
from lpalfd.io.atomic import StrPath, fsync_dir

__all__ = ["MARKER", "atomic_output_dir", "check_output_dir", "is_output_dir"]

#: The marker file that makes a folder an lpalfd output folder.
MARKER = ".lpalfd-output"
#: Its format tag.
MARKER_FORMAT = "lpalfd-output-folder"


def _marker(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((path / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != MARKER_FORMAT:
        return None
    return data


def is_output_dir(path: StrPath) -> bool:
    """True if ``path`` is a folder written by :func:`atomic_output_dir` (has the marker)."""
    p = Path(path)
    return p.is_dir() and _marker(p) is not None


def _resolve_dir(path: StrPath, what: str) -> Path:
    raw = os.fspath(path)
    if not str(raw).strip():
        raise LpalfdError(f"{what} path is empty; give a folder name")
    p = Path(raw)
    if p.exists():
        target = Path(os.path.realpath(p))
        if not target.is_dir():
            raise LpalfdError(f"{what} {raw!r} exists and is not a folder")
        try:
            empty = not any(target.iterdir())
        except OSError as exc:
            raise LpalfdError(f"{what} {raw!r} cannot be read: {exc.strerror}") from None
        if _marker(target) is None and not empty:
            raise LpalfdError(
                f"{what} {raw!r} exists and is not an lpalfd output folder (no {MARKER} "
                "file); it is never replaced: choose a new or empty folder"
            )
        if target.parent == target:
            raise LpalfdError(f"{what} {raw!r} is the file system root")
    else:
        target = Path(os.path.realpath(p)) if os.path.islink(p) else Path(os.path.abspath(p))
        if os.path.islink(target):
            raise LpalfdError(f"{what} {raw!r} is a loop of symbolic links")
    parent = target.parent
    if not parent.is_dir():
        why = "is not a folder" if parent.exists() else "does not exist"
        raise LpalfdError(f"{what} {raw!r}: the folder {str(parent)!r} {why}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise LpalfdError(f"{what} {raw!r}: the folder {str(parent)!r} is not writable")
    return target


def check_output_dir(
    out: StrPath, *, inputs: Iterable[StrPath] = (), what: str = "output folder"
) -> Path:
    """Check, before any work starts, that ``out`` can be an output folder.

    Refused (:class:`~lpalfd.exceptions.LpalfdError`, one line naming the path): an empty
    path, an existing file, an existing non-empty folder without the lpalfd marker, a
    missing or non-writable parent folder, and an output folder that is or contains one
    of ``inputs`` (replacing the folder would delete the input).

    Returns
    -------
    Path
        ``Path(out)``, unchanged.
    """
    target = _resolve_dir(out, what)
    for inp in inputs:
        if inp is None or not os.fspath(inp):
            continue
        real = Path(os.path.realpath(inp))
        if real == target or target in real.parents:
            raise LpalfdError(
                f"{what} {os.fspath(out)!r} holds the input {os.fspath(inp)!r}; replacing "
                "the folder would delete it: choose another output folder"
            )
    return Path(out)


# --------------------------------------------------------------------- stale folders
def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError):
        return False
    return True


def _temp_dir(target: Path, suffix: str) -> Path:
    # The creating process's id is in the name: a leftover is stale once it is gone.
    return target.parent / f".{target.name}.{os.getpid()}-{secrets.token_hex(8)}{suffix}"


def _leftover_pattern(target: Path) -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(target.name)}\.(\d+)-[0-9a-f]{{16}}\.(tmp|old)$")


def _stale(path: Path, pid: int) -> bool:
    """A leftover of a dead process of this host: ours (marker) or empty."""
    if pid == os.getpid() or _pid_alive(pid):
        return False
    data = _marker(path)
    if data is None:
        # Not ours, unless empty (killed between mkdir and the marker, or at the very
        # end of a removal): an empty folder loses nothing.
        with contextlib.suppress(OSError):
            return not any(path.iterdir())
        return False
    return data.get("host") == socket.gethostname()


def _rmtree(path: Path) -> None:
    """Remove an output folder, the marker last, so a kill half-way leaves a folder that
    is still recognised (marker) or empty, which the next run removes.

    A ``KeyboardInterrupt`` (or SIGTERM's ``Terminated``) arriving during the removal does
    not stop it; it is raised again once the folder is gone.
    """
    pending: BaseException | None = None
    for _ in range(5):
        try:
            with contextlib.suppress(FileNotFoundError):
                for child in path.iterdir():
                    if child.name == MARKER:
                        continue
                    if child.is_dir() and not child.is_symlink():
                        shutil.rmtree(child, ignore_errors=True)
                    else:
                        with contextlib.suppress(OSError):
                            child.unlink()
                with contextlib.suppress(FileNotFoundError):
                    (path / MARKER).unlink()
                path.rmdir()
            break
        except KeyboardInterrupt as exc:
            pending = exc
        except OSError:
            shutil.rmtree(path, ignore_errors=True)
            break
    if pending is not None:
        raise pending


def _clean_stale(target: Path) -> None:
    pattern = _leftover_pattern(target)
    stale = []
    for p in target.parent.iterdir():
        m = pattern.match(p.name)
        if m and p.is_dir() and not p.is_symlink() and _stale(p, int(m.group(1))):
            stale.append(p)
    olds = [p for p in stale if p.name.endswith(".old") and _marker(p) is not None]
    if not target.exists() and olds:
        # Killed between the two renames of the fallback swap: put the old folder back.
        newest = max(olds, key=lambda p: p.stat().st_mtime)
        os.rename(newest, target)
        stale.remove(newest)
    for p in stale:
        _rmtree(p)


# ------------------------------------------------------------------------ the swap
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _renameat2() -> Any:
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names of ``a`` and ``b`` atomically; False if the system cannot."""
    fn = _renameat2()
    if fn is None:
        return False
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _fsync_tree(root: Path) -> None:
    # The files must be on disk before the folder's new name is (power loss).
    for dirpath, _dirs, files in os.walk(root):
        for name in files:
            with contextlib.suppress(OSError):
                fd = os.open(os.path.join(dirpath, name), os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
        fsync_dir(dirpath)


def _replace(tmp: Path, target: Path) -> None:
    if not target.exists():
        os.rename(tmp, target)
        return
    if _exchange(tmp, target):
        _rmtree(tmp)  # now the old folder
        return
    old = _temp_dir(target, ".old")
    os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        if not target.exists():
            os.rename(old, target)  # interrupted between the renames: the old one is back
        raise
    _rmtree(old)


@contextlib.contextmanager
def atomic_output_dir(path: StrPath, *, what: str = "output folder") -> Iterator[Path]:
    """A temporary folder that replaces the output folder ``path`` on success only.

    Parameters
    ----------
    path : path
        The output folder: missing, empty, or an earlier lpalfd output folder (with the
        :data:`MARKER` file). A symbolic link is followed (the folder it points to is
        replaced, the link stays).
    what : str
        How the folder is called in messages (e.g. ``"--out"``).

    Yields
    ------
    Path
        The temporary folder (same parent as ``path``): write every output file in it.
        It already holds the marker file; do not remove it.

    Raises
    ------
    LpalfdError
        See :func:`check_output_dir`.
    """
    target = _resolve_dir(path, what)
    _clean_stale(target)
    tmp = _temp_dir(target, ".tmp")
    try:
        os.mkdir(tmp, 0o777)  # the umask applies, as for any folder the user makes
        marker = {
            "format": MARKER_FORMAT,
            "version": 1,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        (tmp / MARKER).write_text(json.dumps(marker) + "\n", encoding="utf-8")
        yield tmp
        _fsync_tree(tmp)
        _replace(tmp, target)
    except BaseException:
        _rmtree(tmp)
        raise
    fsync_dir(target.parent)
