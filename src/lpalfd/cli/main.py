"""Entry point of the ``lpalfd`` console script.

Each command group lives in its own module with a ``register(subparsers)`` function;
this module only assembles them and turns user errors into a message and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# modules that add sub-commands; a module that is missing is skipped
_COMMAND_MODULES = (
    "lpalfd.cli.demo",
    "lpalfd.cli.teach",
    "lpalfd.cli.reproduce",
)

EXIT_USAGE = 2


class CLIError(Exception):
    """A user-facing error: printed without a traceback, exit code 2."""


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
    except (CLIError, ValueError, FileNotFoundError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"lpalfd {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
