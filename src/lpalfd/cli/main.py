"""Entry point of the ``lpalfd`` console script.

Each command group lives in its own module with a ``register(subparsers)`` function;
this module only assembles them and applies one error policy:

* a user error (:class:`lpalfd.exceptions.LpalfdError`, a missing or unwritable file)
  is one line on stderr, exit code 2;
* Ctrl-C is one line, exit code 130; a closed pipe (``lpalfd ... | head``) exits quietly;
* anything else is a bug in lpalfd: its traceback is shown (exit code 1).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from lpalfd.exceptions import LpalfdError

# modules that add sub-commands; a module that is missing is skipped
_COMMAND_MODULES = (
    "lpalfd.cli.demo",
    "lpalfd.cli.teach",
    "lpalfd.cli.animate",
    "lpalfd.cli.mapping",
    "lpalfd.cli.reproduce",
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
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        result = args.func(args)
    except (LpalfdError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"lpalfd {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"lpalfd {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    return int(result or 0)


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
    sys.exit(main())
