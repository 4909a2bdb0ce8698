"""Turn SIGTERM (and SIGHUP) into an exception, so a killed command cleans up after itself.

Python's default for SIGTERM is to die at once: ``finally`` blocks and ``except
BaseException`` clean-ups never run, so an interrupted atomic write leaves its
``.name.XXXX.tmp`` file behind. :func:`install_signal_handlers` makes those signals raise
:class:`Terminated`, a subclass of ``KeyboardInterrupt``: code that already cleans up
on Ctrl-C (``except BaseException``, ``finally``, context managers) does the same on
``kill``, while ``except Exception`` handlers do not swallow it.

The command line installs the handlers around a command and turns :class:`Terminated`
into the shell's convention, exit code ``128 + signal number``::

    restore = install_signal_handlers()
    try:
        return run(args)
    except Terminated as exc:
        print(f"lpalfd: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        restore()

Only the first signal raises: a second one that arrives while the first is being
handled (during the clean-up) is ignored, so it cannot interrupt the removal of a
temporary file half-way. ``SIGKILL`` cannot be caught; what survives it is described in
:mod:`lpalfd.io.atomic`.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = [
    "Terminated",
    "handled_signals",
    "ignore_signals",
    "install_signal_handlers",
    "lost_signal",
    "redeliver_swallowed",
    "restore_signal_handlers",
]

#: The signals turned into :class:`Terminated` by default (``kill``; a closed terminal).
DEFAULT_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Terminated(KeyboardInterrupt):
    """The process received a termination signal (``kill``, a closed terminal).

    Attributes
    ----------
    signum : int
        The signal number.
    exit_code : int
        ``128 + signum``, what a shell reports for a process killed by that signal.
    """

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        try:
            name = signal.Signals(self.signum).name
        except ValueError:
            name = f"signal {self.signum}"
        super().__init__(f"terminated by {name}; partial outputs were removed")


#: A restore function: puts back the handlers that were active before the install.
Restore = Callable[[], None]

#: Lets the latest installed handler raise again (see :func:`redeliver_swallowed`).
_rearm: Callable[[], None] = lambda: None  # noqa: E731
#: The signals received since the last :func:`install_signal_handlers` (see
#: :func:`lost_signal`).
_received: list[int] = []


def install_signal_handlers(signals: Iterable[int] = DEFAULT_SIGNALS) -> Restore:
    """Make ``signals`` raise :class:`Terminated` in the main thread.

    Parameters
    ----------
    signals : iterable of int
        The signals to handle (default: SIGTERM and SIGHUP). SIGINT keeps raising
        ``KeyboardInterrupt`` (Python's handler, behind one that notes it for
        :func:`lost_signal`). A signal that is ignored (``SIG_IGN``, as ``nohup`` sets
        SIGHUP) stays ignored.

    Returns
    -------
    callable
        A function without arguments that restores the previous handlers (call it in a
        ``finally``). Outside the main thread nothing is installed (Python allows signal
        handlers only there) and the function does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    fired = False

    def handler(signum: int, frame: FrameType | None) -> None:
        nonlocal fired
        _received.append(int(signum))
        if fired:
            # Already terminating: let the clean-up of the first signal finish.
            return
        fired = True
        raise Terminated(signum)

    def rearm() -> None:
        nonlocal fired
        fired = False

    global _rearm
    _rearm = rearm

    def interrupt(signum: int, frame: FrameType | None) -> None:
        # Python's own KeyboardInterrupt, noted first (see lost_signal)
        _received.append(int(signum))
        signal.default_int_handler(signum, frame)

    _received.clear()
    previous: dict[int, Any] = {}
    for sig in signals:
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue  # ignored on purpose (``nohup`` ignores SIGHUP): keep it so
        previous[int(sig)] = signal.signal(sig, handler)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[int(signal.SIGINT)] = signal.signal(signal.SIGINT, interrupt)
    return lambda: restore_signal_handlers(previous)


def lost_signal() -> int | None:
    """A signal received since the handlers were installed, when nothing it raised
    reached the caller (call it once the work is done without :class:`Terminated` or
    ``KeyboardInterrupt``): a compiled library that clears every error (``PyErr_Clear``
    in an optional import) drops the signal's exception silently, and the work goes on
    to its end. ``None`` when no signal came."""
    return _received[0] if _received else None


def redeliver_swallowed() -> Restore:
    """Re-deliver an interrupt that a finalizer swallowed; returns the restore function.

    A signal's exception (``KeyboardInterrupt``, :class:`Terminated`) raised while a
    ``__del__`` or a weakref callback runs cannot propagate: Python prints "Exception
    ignored in ..." with a traceback and goes on, so the Ctrl-C or ``kill`` is lost and
    the command finishes with exit code 0 (seen: SIGINT while an import's module-lock
    callback ran, 1 run in 60). The ``sys.unraisablehook`` installed here raises the
    same signal again instead, so it lands in ordinary code, where the command's clean-up
    and exit code apply. Other unraisable exceptions go to the previous hook.
    """
    previous = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, KeyboardInterrupt):
            signum = int(getattr(exc, "signum", signal.SIGINT))
            _rearm()
            # sent from a thread a moment later: raised here, in the hook, it would be
            # swallowed again ("Exception ignored in sys.unraisablehook")
            timer = threading.Timer(0.01, os.kill, (os.getpid(), signum))
            timer.daemon = True
            timer.start()
            return
        previous(unraisable)

    sys.unraisablehook = hook

    def restore() -> None:
        sys.unraisablehook = previous

    return restore


def restore_signal_handlers(previous: dict[int, Any]) -> None:
    """Put back the handlers in ``previous`` (signal number -> handler, as returned by
    ``signal.signal``); a ``None`` handler (installed from C) becomes the default."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig, old in previous.items():
        signal.signal(sig, signal.SIG_DFL if old is None else old)


def ignore_signals(signals: Iterable[int] = (*DEFAULT_SIGNALS, signal.SIGINT)) -> None:
    """Ignore ``signals`` (default: SIGTERM, SIGHUP and SIGINT) from now on.

    For the end of a process whose work is done and whose outputs are complete: the
    interpreter's own shutdown takes a noticeable time (0.2 s with numpy, scipy and
    scikit-learn loaded), and a signal that lands in it would otherwise turn a finished
    command into a silent kill (exit code -15, no message) or a traceback. Nothing is left
    to clean up then, so the command exits with the code of its work. Outside the main
    thread nothing is changed.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in signals:
        signal.signal(sig, signal.SIG_IGN)


@contextmanager
def handled_signals(signals: Iterable[int] = DEFAULT_SIGNALS) -> Iterator[None]:
    """``with handled_signals(): run()``: :func:`install_signal_handlers` for the block,
    the previous handlers restored after it (also when it raises)."""
    restore = install_signal_handlers(signals)
    try:
        yield
    finally:
        restore()
