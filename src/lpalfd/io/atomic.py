"""Atomic file output: a reader sees the old file or the new one, never a half-written one.

:func:`atomic_write` writes to a temporary file ``.NAME.XXXXXXXX.tmp`` in the
destination's folder, flushes it to disk (``fsync``) and renames it over the
destination only when the ``with`` block ends without an exception. On any exception,
including ``KeyboardInterrupt`` and the :class:`~lpalfd.cli._signals.Terminated` raised
for SIGTERM once :func:`lpalfd.cli._signals.install_signal_handlers` is active, the
temporary file is removed and the old file is left untouched. SIGKILL cannot be caught:
the old file is still intact (or the new one complete), but a ``.NAME.*.tmp`` file may
remain; it is never read by lpalfd and may be deleted.

Decisions about what the output path may be (:func:`check_output_path` checks them
before the work starts; :func:`atomic_write` applies the same rules):

- **Permissions.** A new file gets the permissions ``open()`` would give it (``0666``
  minus the umask); a replaced file keeps its mode (and, when allowed, its owner and
  group). ``tempfile.mkstemp`` alone would make every output ``0600``.
- **Symbolic links** are followed: the file the link points to is replaced atomically
  and the link itself stays, as a shell redirection ``> link`` would write to the
  target. A dangling link creates its target; a link loop is refused.
- **Character devices and FIFOs** (``/dev/null``, a named pipe, ``/dev/stdout``,
  ``/dev/fd/N`` from a shell's ``>(...)``) are *written through*: opened and written
  directly, since they cannot be renamed over and a reader of a pipe wants the stream.
  Such a write is not atomic (an interrupted write leaves a partial stream, which is the
  nature of a pipe). ``/dev/stdout``, ``/dev/stderr``, ``/dev/fd/N`` and
  ``/proc/*/fd/N`` are always written through, even when they point to a regular
  file, so the output goes where the shell redirected it.
- **Refused** (:class:`~lpalfd.exceptions.LpalfdError`, one line naming the path): an
  empty path, a directory, a block device, a socket, a missing or non-writable
  destination folder, a read-only existing file, and (in :func:`check_output_path`) an
  output that is the same file as one of the inputs.
- **Hard links:** the rename gives the destination name a new inode, so other hard links
  to the old file keep the old content (as with every atomic-rename writer).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from lpalfd.exceptions import LpalfdError

__all__ = ["atomic_write", "check_output_path", "resolve_output"]

StrPath = str | os.PathLike[str]

_TEXT_MODES = ("w", "wt")
_BINARY_MODES = ("wb",)
# Paths that name a file descriptor of a process: the shell decided where they go.
_FD_ALIAS = re.compile(r"^/(dev/(stdout|stderr|fd/\d+)|proc/(self|thread-self|\d+)/fd/\d+)$")


def _describe(path: StrPath) -> str:
    return repr(os.fspath(path))


def resolve_output(path: StrPath, what: str = "output") -> tuple[Path, bool]:
    """Where an output named ``path`` is written, and whether it is written through.

    Returns
    -------
    target : Path
        The file to replace (symbolic links resolved) or the special file to write to.
    through : bool
        True for a character device, a FIFO or a file-descriptor alias (written directly,
        not atomically), False for a regular file (existing or new, written atomically).

    Raises
    ------
    LpalfdError
        For an empty path, a directory, a block device, a socket, a link loop, or a
        destination folder that is missing or not a folder.
    """
    raw = os.fspath(path)
    if not str(raw).strip():
        raise LpalfdError(f"{what} path is empty; give a file name")
    if str(raw).endswith(("/", os.sep)) and not os.path.isdir(raw):
        # Path() drops the slash: "-o newdir/" wrote a file named "newdir"
        raise LpalfdError(
            f"{what} {_describe(raw)} ends with '/' (a folder) but no such folder exists; "
            "give a file name (or create the folder and name a file in it)"
        )
    p = Path(raw)
    if _FD_ALIAS.match(os.path.abspath(p)) and os.path.exists(p):
        return p, True
    try:
        st: os.stat_result | None = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        st = None  # the parent check below says which folder is missing or not a folder
    except OSError as exc:  # ELOOP, EACCES: one line, not a traceback
        raise LpalfdError(f"{what} {_describe(p)} cannot be used: {exc.strerror}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise LpalfdError(f"{what} {_describe(p)} is a directory; give a file name")
        if stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode):
            return p, True
        if not stat.S_ISREG(st.st_mode):
            kind = "block device" if stat.S_ISBLK(st.st_mode) else "special file"
            raise LpalfdError(f"{what} {_describe(p)} is a {kind}; give a regular file name")
        return Path(os.path.realpath(p)), False
    # A missing file; a dangling symbolic link creates its target.
    target = Path(os.path.realpath(p)) if os.path.islink(p) else p
    parent = target.parent
    if not parent.is_dir():
        why = "is not a folder" if parent.exists() else "does not exist"
        raise LpalfdError(f"{what} {_describe(p)}: the folder {str(parent)!r} {why}")
    return target, False


def _check_writable(target: Path, through: bool, what: str, shown: StrPath) -> None:
    if through:
        if not os.access(target, os.W_OK):
            raise LpalfdError(f"{what} {_describe(shown)} is not writable")
        return
    parent = target.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise LpalfdError(f"{what} {_describe(shown)}: the folder {str(parent)!r} is not writable")
    if target.exists() and not os.access(target, os.W_OK):
        raise LpalfdError(
            f"{what} {_describe(shown)} exists and is read-only; make it writable or "
            "choose another name"
        )


def _same_file(a: Path, b: StrPath) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        # One of them does not exist (yet): compare the resolved names.
        return os.path.realpath(a) == os.path.realpath(b)


def check_output_path(
    out: StrPath, *, inputs: Iterable[StrPath] = (), what: str = "output"
) -> Path:
    """Check, before any work starts, that ``out`` can be written; return it as a Path.

    Call this when the command line is parsed, so a long computation never ends on an
    unwritable output or overwrites its own input.

    Parameters
    ----------
    out : path
        The output file the command will write with :func:`atomic_write`.
    inputs : iterable of path
        The files the command reads. ``out`` must not be any of them: same path, a hard
        link or a symbolic link to one of them (compared with ``os.path.samefile``, or by
        resolved name for files that do not exist). ``None`` entries are skipped.
    what : str
        How the output is called in messages (e.g. ``"--out"``).

    Returns
    -------
    Path
        ``Path(out)``, unchanged (messages keep the name the user gave).

    Raises
    ------
    LpalfdError
        One line naming the path: empty, a directory, a block device or socket, the same
        file as an input, a destination folder that does not exist or is not writable, or
        an existing file that is read-only.
    """
    target, through = resolve_output(out, what)
    if not through:
        for inp in inputs:
            if inp is None or not os.fspath(inp):
                continue
            if _same_file(target, inp):
                raise LpalfdError(
                    f"{what} {_describe(out)} is the input file {os.fspath(inp)!r}; writing "
                    "it would destroy the input; choose another output name"
                )
    _check_writable(target, through, what, out)
    return Path(out)


# ----------------------------------------------------------------------------- helpers
def temp_name(dest: Path, suffix: str = ".tmp") -> Path:
    """A fresh name ``.NAME.XXXXXXXXXXXXXXXX<suffix>`` next to ``dest`` (not created)."""
    return dest.parent / f".{dest.name}.{secrets.token_hex(8)}{suffix}"


def create_temp_file(dest: Path) -> tuple[int, Path]:
    """Create an empty temporary file next to ``dest`` with ``open()``'s default mode.

    Mode ``0o666`` is passed to ``os.open`` so the kernel applies the umask (and a
    folder's default ACL) exactly as for a file opened with ``open(dest, "w")``.
    If an exception (a signal) interrupts the creation, the file is removed.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = temp_name(dest)
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
        except BaseException:
            # Interrupted after the file was created but before we got its descriptor.
            remove_quietly(tmp)
            raise
    raise LpalfdError(f"cannot create a temporary file next to {str(dest)!r}")  # pragma: no cover


def remove_quietly(path: StrPath) -> None:
    """Remove a file, ignoring a missing file; retried when a signal interrupts it.

    Used in ``except BaseException`` clean-ups: a ``KeyboardInterrupt`` (or SIGTERM's
    ``Terminated``) arriving during the removal does not stop it; it is raised again
    once the file is gone.
    """
    pending: BaseException | None = None
    for _ in range(5):
        try:
            os.unlink(path)
            break
        except OSError:  # missing already, or not ours to remove
            break
        except KeyboardInterrupt as exc:
            pending = exc
    if pending is not None:
        raise pending


def fsync_dir(directory: StrPath) -> None:
    """Flush a folder's entries to disk (a rename is durable only then); best effort."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _copy_metadata(fd: int, old: os.stat_result) -> None:
    # Keep the replaced file's mode; its owner/group when we may (root, or our group).
    os.fchmod(fd, stat.S_IMODE(old.st_mode))
    if hasattr(os, "fchown"):
        with contextlib.suppress(OSError):
            if (old.st_uid, old.st_gid) != (os.geteuid(), os.getegid()):
                os.fchown(fd, old.st_uid, old.st_gid)


def _open_kwargs(mode: str, encoding: str) -> dict[str, Any]:
    if mode in _BINARY_MODES:
        return {}
    if mode in _TEXT_MODES:
        # newline="": "\n" is written as is (the csv module relies on it), on every OS.
        return {"encoding": encoding, "newline": ""}
    raise ValueError(
        f"atomic_write mode must be one of {_TEXT_MODES + _BINARY_MODES}, got {mode!r}"
    )


# Errors of the output's device, not bugs: one line, and say what happened to the file.
_OUTPUT_ERRNOS = frozenset(
    getattr(errno, name)
    for name in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EPIPE")
    if hasattr(errno, name)
)


@contextlib.contextmanager
def _output_errors(path: StrPath, through: bool) -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        if exc.errno not in _OUTPUT_ERRNOS:
            raise
        state = "the output is incomplete" if through else "the previous file (if any) is unchanged"
        raise LpalfdError(f"cannot write {_describe(path)}: {exc.strerror}; {state}") from None


@contextlib.contextmanager
def atomic_write(path: StrPath, mode: str = "w", *, encoding: str = "utf-8") -> Iterator[IO[Any]]:
    """Open ``path`` for writing; the file appears complete or not at all.

    Parameters
    ----------
    path : path
        The destination. See the module docstring for symbolic links, devices and FIFOs
        (written through) and what is refused.
    mode : {"w", "wt", "wb"}
        Text (``encoding``, ``newline=""``) or binary.
    encoding : str
        Text encoding (text modes only).

    Yields
    ------
    file object
        Write to it inside the ``with`` block. When the block ends normally the data are
        flushed, ``fsync``-ed and renamed over ``path`` (mode and owner of an existing
        file kept; a new file gets ``0666 & ~umask``). On any exception (also
        ``KeyboardInterrupt`` / SIGTERM turned into an exception) the temporary file is
        removed, ``path`` is unchanged, and the exception propagates.

    Raises
    ------
    LpalfdError
        If the path cannot be an output (see :func:`check_output_path`), or the device
        fails (disk full, quota, file too large, read-only file system, closed pipe):
        one line saying the old file is unchanged (or, written through, incomplete).
    """
    kwargs = _open_kwargs(mode, encoding)
    target, through = resolve_output(path)
    with _output_errors(path, through):
        if through:
            with open(target, mode, **kwargs) as fh:
                yield fh
            return
        try:
            old: os.stat_result | None = os.stat(target)
        except FileNotFoundError:
            old = None
        try:
            fd, tmp = create_temp_file(target)
        except PermissionError:
            raise LpalfdError(
                f"output {_describe(path)}: the folder {str(target.parent)!r} is not writable"
            ) from None
        try:
            try:
                if old is not None:
                    _copy_metadata(fd, old)
                fh = os.fdopen(fd, mode, **kwargs)
            except BaseException:
                # a signal can land inside fdopen after the file object took the
                # descriptor (and closed it while unwinding): the close may find it gone
                with contextlib.suppress(OSError):
                    os.close(fd)
                raise
            with fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            remove_quietly(tmp)
            raise
        fsync_dir(target.parent)
