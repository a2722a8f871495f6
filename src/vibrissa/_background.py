"""Long extension calls that a Ctrl-C can interrupt at once.

Python runs signal handlers (and raises KeyboardInterrupt) only in the main thread,
between bytecodes: during one long call into the extension a Ctrl-C would wait until
the call returns. Either the extension catches SIGINT itself during the call
(:func:`cancellable` under Python's default handler), or the main thread runs the call
in a daemon thread and waits in short slices, so that any Python handler runs at once.
"""
from __future__ import annotations

import logging
import signal
import threading
from typing import Any, Callable

import numpy as np

#: How long the waiting thread sleeps between checks for signals (s).
WAIT_SLICE = 0.1


class _Call:
    """``fn()`` started in a daemon thread; :meth:`wait` returns its result or raises its
    exception, waiting in slices (a KeyboardInterrupt there leaves the call running)."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self._fn = fn
        self._done = threading.Event()
        self._box: dict[str, Any] = {}
        threading.Thread(target=self._run, name="vibrissa-run", daemon=True).start()

    def _run(self) -> None:
        try:
            self._box["value"] = self._fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            self._box["error"] = exc
        finally:
            self._done.set()

    def wait(self) -> Any:
        while not self._done.wait(WAIT_SLICE):
            pass
        if "error" in self._box:
            raise self._box["error"]
        return self._box["value"]


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def in_background(fn: Callable[[], Any]) -> Any:
    """``fn()``; from the main thread in a daemon thread, with the result or exception
    ``fn``'s. A KeyboardInterrupt while waiting abandons the call (its thread ends with
    the process). From any other thread, where no signal arrives, a plain call."""
    return _Call(fn).wait() if _on_main_thread() else fn()


def cancellable(fn: Callable[[np.ndarray, bool], Any]) -> tuple[Any, bool]:
    """``fn(cancel, sigint)`` with a fresh int32 flag ``cancel`` (``cancel[0] = 0``) that
    the extension reads between steps; returns (its result, whether a Ctrl-C interrupted
    it). A Ctrl-C sets the flag, and the call returns after its current steps with what
    it computed.

    From the main thread with Python's default SIGINT handler (and no Python handler of
    SIGTERM), the extension catches the signal itself for the call's duration
    (``sigint=True``: no thread). Under another handler (a sweep's, an application's,
    :class:`TerminateAsInterrupt`'s) the call runs in a daemon thread and the handler runs
    as usual; a KeyboardInterrupt it raises sets the flag, a second one
    abandons the call. From any other thread, a plain call."""
    cancel = np.zeros(1, dtype=np.int32)
    if not _on_main_thread():
        return fn(cancel, False), False
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler and \
            not callable(signal.getsignal(signal.SIGTERM)):  # no Python handler waits to run
        value = fn(cancel, True)
        return value, bool(cancel[0])
    call = _Call(lambda: fn(cancel, False))
    try:
        return call.wait(), False
    except KeyboardInterrupt:
        cancel[0] = 1
        return call.wait(), True


class _SignalGuard:
    """While active, ``_handler`` handles the signals of :attr:`SIGNALS` (signal -> the
    default disposition it replaces). Installed in the main thread only, and only over a
    signal's default disposition (an application's own handlers are left alone);
    restored on exit. Subclasses give SIGNALS and ``_handler(signum, frame)``."""

    SIGNALS: dict[int, Any] = {}

    def __enter__(self):
        self._old: dict[int, Any] = {}
        if _on_main_thread():
            for sig, default in self.SIGNALS.items():
                if signal.getsignal(sig) is default:
                    self._old[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum: int, frame: Any) -> None:
        raise NotImplementedError

    def _restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    def __exit__(self, *exc: Any) -> None:
        self._restore()


class DeferredInterrupt(_SignalGuard):
    """While active, a first SIGINT or SIGTERM is remembered (``pending``) instead of acted
    on, and ``notice`` (with ``{what}``, the signal) is logged to ``logger``, so that the
    work under way is finished (a sweep's chunk saved, a trajectory written); the caller
    then checks ``pending`` and raises KeyboardInterrupt itself. A second signal raises
    KeyboardInterrupt at once. Only installed in the main thread and over Python's default
    handlers (an application's own handlers are left alone). Work in a background thread
    (:func:`in_background`) lets the handler run within ~0.1 s of the signal."""

    SIGNALS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}

    def __init__(self, notice: str, logger: str = "vibrissa"):
        self.notice = notice
        self.logger = logger
        self.pending = False

    def _handler(self, signum: int, frame: Any) -> None:
        if self.pending:
            self._restore()
            raise KeyboardInterrupt
        self.pending = True
        what = "interrupt" if signum == signal.SIGINT else signal.Signals(signum).name
        logging.getLogger(self.logger).warning(self.notice.format(what=what))


class TerminateAsInterrupt(_SignalGuard):
    """While active, a SIGTERM raises KeyboardInterrupt as a Ctrl-C does, so that a run
    under :func:`cancellable` stops after its current step and keeps what it computed
    (a batch system's SIGTERM before its kill, say). Only installed in the main thread and
    over the default disposition (an application's own handler is left alone)."""

    SIGNALS = {signal.SIGTERM: signal.SIG_DFL}

    def _handler(self, signum: int, frame: Any) -> None:
        raise KeyboardInterrupt
