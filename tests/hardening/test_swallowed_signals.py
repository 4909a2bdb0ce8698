"""A signal whose exception lands in a finalizer is not lost (issue 26 campaign).

Python swallows an exception raised in a ``__del__`` or a weakref callback ("Exception
ignored in ..."): a Ctrl-C that arrived while an import's module-lock callback ran let
``lpalfd transfer`` finish with exit code 0 and a traceback on stderr (1 run in 60).
"""

from __future__ import annotations

import signal
import time

import pytest

from lpalfd.cli._signals import Terminated, install_signal_handlers, redeliver_swallowed

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGTERM"), reason="POSIX signals")


class _Finalizer:
    def __init__(self, sig: int) -> None:
        self.sig = sig

    def __del__(self) -> None:
        signal.raise_signal(self.sig)  # the handler's exception is raised in here
        _ = self.sig  # (a next bytecode: where Python runs the handler)


def _spin(seconds: float = 2.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        pass


@pytest.mark.parametrize(("sig", "exc"), [(signal.SIGINT, KeyboardInterrupt),
                                          (signal.SIGTERM, Terminated)])  # fmt: skip
def test_interrupt_swallowed_by_a_finalizer_is_redelivered(sig, exc):
    restore = install_signal_handlers()
    unhook = redeliver_swallowed()
    try:
        with pytest.raises(exc):
            f = _Finalizer(sig)
            del f
            _spin()  # the re-delivered signal lands here, in ordinary code
    finally:
        unhook()
        restore()


def test_other_unraisable_exceptions_go_to_the_previous_hook(monkeypatch):
    import sys

    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(type(u.exc_value)))
    unhook = redeliver_swallowed()
    try:

        class Bad:
            def __del__(self):
                raise ValueError("in a finalizer")

        b = Bad()
        del b
    finally:
        unhook()
    assert seen == [ValueError]


def test_signal_dropped_by_a_library_is_reported(tmp_path):
    """A compiled library that clears every error (PyErr_Clear) drops the signal's
    exception: the command ran on to exit code 0 (2 runs in 120 with SIGINT during
    start-up); now its exit code is the signal's, with one line."""
    import subprocess
    import sys
    import textwrap
    from pathlib import Path

    code = textwrap.dedent(
        """
        import argparse, signal, sys
        import lpalfd.cli.main as m

        def swallow(args):
            try:  # what a library's blanket error handling does
                signal.raise_signal(signal.SIGTERM)
                sum(range(1000))
            except BaseException:
                pass
            return 0

        def build():
            p = argparse.ArgumentParser()
            p.set_defaults(command="x", func=swallow)
            return p

        m.build_parser = build
        sys.argv = ["lpalfd"]
        sys.exit(m.run())
        """
    )
    src = str(Path(__file__).parents[2] / "src")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={"PYTHONPATH": src, "PATH": "/usr/bin:/bin"})  # fmt: skip
    assert r.returncode == 143, r.stderr
    assert r.stderr.count("\n") == 1 and "SIGTERM arrived" in r.stderr, r.stderr
    assert "outputs are complete" in r.stderr
