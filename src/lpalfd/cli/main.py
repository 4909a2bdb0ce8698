"""Entry point of the ``lpalfd`` console script.

Each command group lives in its own module with a ``register(subparsers)`` function;
this module only assembles them and applies one error policy:

* a user error (:class:`lpalfd.exceptions.LpalfdError`, a missing or unwritable file)
  is one line on stderr, exit code 2;
* Ctrl-C is one line, exit code 130; SIGTERM / SIGHUP clean up (temporary files are
  removed) and exit with ``128 + signal``; once a command is done (its outputs complete)
  the console script ignores them until the process has exited; a closed pipe
  (``lpalfd ... | head``) exits quietly;
* a ``MemoryError`` or ``RecursionError`` (a request far beyond the checked bounds) and a
  full disk are one line, exit code 2;
* anything else is a bug in lpalfd: its traceback is shown (exit code 1).
"""

from __future__ import annotations

import argparse
import errno
import importlib
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from lpalfd.exceptions import LpalfdError

# modules that add sub-commands; a module that is missing is skipped
_COMMAND_MODULES = (
    "lpalfd.cli.demo",
    "lpalfd.cli.teach",
    "lpalfd.cli.plan",
    "lpalfd.cli.animate",
    "lpalfd.cli.mapping",
    "lpalfd.cli.reproduce",
    "lpalfd.cli.stream",
)

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

# a user-facing error: printed without a traceback, exit code 2
CLIError = LpalfdError


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="lpalfd",
        description=(
            "Teach a robot with unknown kinematics a skill from human demonstrations "
            "(Local Procrustes Analysis + Dynamic Movement Primitives)."
        ),
    )
    from lpalfd import __version__

    parser.add_argument("--version", action="version", version=f"lpalfd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code.

    For callers inside a Python process (tests, scripts): the signal handlers the command
    installs are restored when it returns. The ``lpalfd`` console script is :func:`run`.
    """
    return _main(argv, at_exit=False)


def run() -> int:
    """Entry point of the ``lpalfd`` console script and of ``python -m lpalfd.cli.main``.

    As :func:`main`, but once the command is done its process is about to exit: from then
    on SIGINT / SIGTERM / SIGHUP are ignored instead of restored, so that a signal during
    the interpreter's shutdown cannot turn a finished command (its outputs complete) into
    a silent kill.
    """
    return _main(None, at_exit=True)


def _main(argv: Sequence[str] | None, *, at_exit: bool) -> int:
    from lpalfd.cli._signals import (
        Terminated,
        ignore_signals,
        install_signal_handlers,
        lost_signal,
        redeliver_swallowed,
    )

    restore = install_signal_handlers()
    unhook = redeliver_swallowed()  # a Ctrl-C swallowed by a finalizer is not lost
    command = "lpalfd"
    shown = warnings.showwarning

    def one_line(message: Warning | str, category: type[Warning], *_: Any, **__: Any) -> None:
        # a warning no command wraps (a library's, numpy's) is one line too, without the
        # two-line source excerpt Python prints
        print(f"{command}: warning: {' '.join(str(message).split())}", file=sys.stderr)

    if at_exit:  # the lpalfd process; in-process callers keep their warning machinery
        warnings.showwarning = one_line
    try:
        # inside the handlers: Ctrl-C while the modules load is one line too
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f"lpalfd {args.command}" if getattr(args, "command", None) else "lpalfd"
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_USAGE
        result = args.func(args)
        sys.stdout.flush()  # a closed pipe is seen here, inside the handlers below
        if at_exit:
            ignore_signals()  # done, outputs complete: nothing left for a signal to undo
        lost = lost_signal()
        if lost is not None:
            # a library dropped the signal's exception: the work went on to its end
            name = _signal_name(lost)
            print(
                f"{command}: {name} arrived while a library was loading and was lost there; "
                "the command finished and its outputs are complete",
                file=sys.stderr,
            )
            return 128 + lost
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except (LpalfdError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"{command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        if exc.errno not in _DEVICE_ERRNOS:
            raise
        print(f"{command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print(
            f"{command}: error: out of memory; use smaller inputs or options",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except RecursionError:
        print(
            f"{command}: error: an input is nested too deeply to be read",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except (Terminated, KeyboardInterrupt) as exc:
        return _signalled(command, exc)
    except Exception as exc:
        # a signal that lands while C code runs (e.g. a compiled module initialising on
        # import) can reach us wrapped: pybind11 turns it into "ImportError:
        # initialization failed", the signal's exception as its cause
        sig = _signal_in_chain(exc)
        if sig is None:
            raise
        return _signalled(command, sig)
    finally:
        unhook()
        warnings.showwarning = shown
        if at_exit:
            ignore_signals()  # also after an error line: the process only has to exit
        else:
            restore()
    return int(result or 0)


# errors of a device (disk full, quota, read-only file system, I/O): not bugs
_DEVICE_ERRNOS = frozenset(
    getattr(errno, n)
    for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EIO", "EACCES", "ENOTDIR", "ELOOP", "EISDIR")
    if hasattr(errno, n)
)


def _signalled(command: str, exc: BaseException) -> int:
    """The one line and exit code of a command stopped by a signal (or Ctrl-C)."""
    from lpalfd.cli._signals import Terminated

    if isinstance(exc, Terminated):
        print(f"{command}: {exc}", file=sys.stderr)
        return exc.exit_code
    print(f"{command}: interrupted; partial outputs were removed", file=sys.stderr)
    return EXIT_INTERRUPTED


def _signal_name(signum: int) -> str:
    import signal

    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _signal_in_chain(exc: BaseException) -> BaseException | None:
    """The Terminated / KeyboardInterrupt among ``exc``'s causes and contexts, if any."""
    from lpalfd.cli._signals import Terminated

    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, (Terminated, KeyboardInterrupt)):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.strerror}: {exc.filename}"
    return " ".join(str(exc).split())


def _quiet_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so the interpreter's final flush
    does not print a second error (Python's documented recipe)."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
