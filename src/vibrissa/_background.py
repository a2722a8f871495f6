"""Long extension calls in a background thread, so that Ctrl-C is handled at once.

Python runs signal handlers (and raises KeyboardInterrupt) only in the main thread,
between bytecodes: during one long call into the extension a Ctrl-C would wait until
the call returns. Either the extension catches SIGINT itself during the call
(:func:`cancellable` under Python's default handler), or the main thread hands the call
to a runner thread and waits in short slices, so that any Python handler runs at once.
The runner is kept between calls (starting a thread per call cost ~0.15 ms, a tenth of
a short simulation); a call abandoned by a second Ctrl-C keeps its runner, and the next
call gets a new one.
"""
from __future__ import annotations

import queue
import signal
import threading
from typing import Any, Callable

import numpy as np

#: How long the waiting thread sleeps between checks for signals (s).
WAIT_SLICE = 0.1


class _Call:
    """``fn()`` to be run once by a runner; :meth:`wait` returns its result or raises its
    exception, waiting in slices (a KeyboardInterrupt there leaves the call running)."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self._fn = fn
        self._done = threading.Event()
        self._box: dict[str, Any] = {}

    def run(self) -> None:
        try:
            self._box["value"] = self._fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            self._box["error"] = exc
        finally:
            self._done.set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self) -> Any:
        while not self._done.wait(WAIT_SLICE):
            pass
        if "error" in self._box:
            raise self._box["error"]
        return self._box["value"]


class _Runner:
    """A daemon thread that runs the calls put to it, one at a time."""

    def __init__(self) -> None:
        self.calls: queue.SimpleQueue[_Call] = queue.SimpleQueue()
        self.current: _Call | None = None
        threading.Thread(target=self._loop, name="vibrissa-run", daemon=True).start()

    def _loop(self) -> None:
        while True:
            self.calls.get().run()


_runner: _Runner | None = None


def _start(fn: Callable[[], Any]) -> _Call:
    """``fn`` handed to the runner (called from the main thread only)."""
    global _runner
    if _runner is None or (_runner.current is not None and not _runner.current.done):
        _runner = _Runner()  # the first call, or the previous one was abandoned and still runs
    call = _Call(fn)
    _runner.current = call
    _runner.calls.put(call)
    return call


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def in_background(fn: Callable[[], Any]) -> Any:
    """``fn()``; from the main thread in the runner, with the result or exception
    ``fn``'s. A KeyboardInterrupt while waiting abandons the call (its thread ends with
    the process). From any other thread, where no signal arrives, a plain call."""
    return _start(fn).wait() if _on_main_thread() else fn()


def cancellable(fn: Callable[[np.ndarray, bool], Any]) -> tuple[Any, bool]:
    """``fn(cancel, sigint)`` with a fresh int32 flag ``cancel`` (``cancel[0] = 0``) that
    the extension reads between steps; returns (its result, whether a Ctrl-C interrupted
    it). A Ctrl-C sets the flag, and the call returns after its current steps with what
    it computed.

    From the main thread with Python's default SIGINT handler, the extension catches the
    signal itself for the call's duration (``sigint=True``: no thread, no cost). Under
    another handler (a sweep's, an application's) the call runs in the runner and the
    handler runs as usual; a KeyboardInterrupt it raises sets the flag, a second one
    abandons the call. From any other thread, a plain call."""
    cancel = np.zeros(1, dtype=np.int32)
    if not _on_main_thread():
        return fn(cancel, False), False
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        value = fn(cancel, True)
        return value, bool(cancel[0])
    call = _start(lambda: fn(cancel, False))
    try:
        return call.wait(), False
    except KeyboardInterrupt:
        cancel[0] = 1
        return call.wait(), True
