"""The command line's error policy (lpalfd.cli.main): what reaches the user and the exit
code, for each kind of failure a command can meet."""

from __future__ import annotations

import errno
import signal

import pytest

from lpalfd.cli import main as cli_main
from lpalfd.cli._signals import Terminated
from lpalfd.exceptions import ConfigError


def _run_raising(monkeypatch, capsys, exc: BaseException) -> tuple[int, str, str]:
    parser = cli_main.build_parser()

    def boom(args):
        raise exc

    real = parser.parse_args

    def parse(argv):
        ns = real(argv)
        ns.func = boom
        return ns

    monkeypatch.setattr(parser, "parse_args", parse)
    monkeypatch.setattr(cli_main, "build_parser", lambda: parser)
    rc = cli_main.main(["rollout", "skill.json", "-o", "x.csv"])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    ("exc", "code", "needle"),
    [
        (ConfigError("robot.toml [fit] seed must be an integer"), 2, "[fit] seed"),
        (FileNotFoundError(2, "No such file or directory", "skill.json"), 2, "skill.json"),
        (PermissionError(13, "Permission denied", "out.csv"), 2, "Permission denied"),
        (OSError(errno.ENOSPC, "No space left on device", "out.csv"), 2, "No space left"),
        (OSError(errno.EROFS, "Read-only file system", "out.csv"), 2, "Read-only"),
        (MemoryError(), 2, "out of memory"),
        (RecursionError(), 2, "nested too deeply"),
        (KeyboardInterrupt(), 130, "interrupted"),
        (Terminated(signal.SIGTERM), 143, "SIGTERM"),
        (BrokenPipeError(errno.EPIPE, "Broken pipe"), 0, ""),
    ],
    ids=lambda v: type(v).__name__ if isinstance(v, BaseException) else None,
)
def test_error_policy(monkeypatch, capsys, exc, code, needle):
    rc, _out, err = _run_raising(monkeypatch, capsys, exc)
    assert rc == code
    assert "Traceback" not in err
    if needle:
        assert len(err.strip().splitlines()) == 1
        assert err.startswith("lpalfd rollout: ")
        assert needle in err
    else:
        assert err == ""


@pytest.mark.parametrize(
    ("sig", "code", "needle"),
    [
        (Terminated(signal.SIGTERM), 128 + signal.SIGTERM, "SIGTERM"),
        (KeyboardInterrupt(), 130, "interrupted"),
    ],
)
def test_a_signal_wrapped_by_c_code_is_still_one_line(monkeypatch, capsys, sig, code, needle):
    """A signal that lands while a compiled module initialises reaches the command as
    pybind11's "ImportError: initialization failed", the signal as its cause (seen in a
    kill test on a clean clone): one line and the signal's exit code, no traceback."""
    try:
        raise ImportError("initialization failed") from sig
    except ImportError as wrapped:
        rc, _out, err = _run_raising(monkeypatch, capsys, wrapped)
    assert rc == code
    assert needle in err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_a_bug_still_shows_its_traceback(monkeypatch, capsys):
    with pytest.raises(ZeroDivisionError):
        _run_raising(monkeypatch, capsys, ZeroDivisionError("bug"))


def test_signal_handlers_are_restored_after_a_command(monkeypatch, capsys):
    before = signal.getsignal(signal.SIGTERM)
    _run_raising(monkeypatch, capsys, ConfigError("x"))
    assert signal.getsignal(signal.SIGTERM) is before
