"""Sweep chunks as dask.distributed tasks: ``sweep(..., client=...)``.

Who does what:

- The calling process (the dask *client*) builds and validates the grid, holds the parts
  folder's lock and writes every finished chunk to ``OUT.parts`` the moment its task
  completes (:mod:`vibrissa.sweeps.store`, exactly as a local sweep). The workers need
  the same vibrissa installed, but no access to the output: nothing is written on them.
- A task is one chunk of points: their parameter arrays
  (:func:`vibrissa.sweeps.backend.point_arrays`, plain numpy, ~0.5 kB per point) go to
  :func:`evaluate_chunk`, which calls the extension in the worker on ``threads`` C threads
  and returns the metrics, status codes and messages (~0.2 kB per point).
- A task is a pure function of its inputs, and the extension is bitwise deterministic for
  any thread count and batch split, so a chunk recomputed after the loss of a worker (dask
  reschedules it) gives the same bits. Its key names the sweep (the first digits of its
  id), the run and the point range (``vibrissa-chunk-<sweep>-<run>-<start>-<stop>``, as
  shown on the dashboard); a new run never reuses a result or an error that the scheduler
  still holds from an earlier one.
- Tasks are submitted a few per worker thread at a time, not all at once, so a sweep of
  10^6 points keeps the scheduler's and the client's memory small and a Ctrl-C cancels
  little. The chunk size (``chunk``, default adaptive: about :data:`TARGET_SECONDS` of work
  per task as measured in the workers, never more than a quarter of the remaining points per
  worker thread, so that the tail is shared) changes no result.

Losing a participant: a worker -> its task is rerun elsewhere (a task that takes down
``distributed.scheduler.allowed-failures`` + 1 workers is given up, the sweep raises, the
saved chunks stay); the scheduler or the client -> the sweep stops (the scheduler's loss is
a RuntimeError naming it), every saved chunk stays in ``OUT.parts``, and ``resume=True``
(with a new cluster, or none) computes only what is missing.

This module is imported only when ``client`` is given: the local path needs no dask.
"""
from __future__ import annotations

import math
import os
import socket
import statistics
import time
import uuid
from typing import Any, Callable, Iterator

import numpy as np

from vibrissa import provenance
from vibrissa.options import SolverOptions, check_workers
from vibrissa.sweeps import backend

__all__ = ["ClusterChunks", "ClusterLost", "connect", "evaluate_chunk", "TARGET_SECONDS",
           "DEFAULT_THREADS"]

#: Work per task the adaptive chunk size aims at (s, as measured in the workers).
TARGET_SECONDS = 10.0

#: C threads per task unless ``workers`` is given: a dask worker runs one task per thread.
DEFAULT_THREADS = 1

#: Largest adaptive chunk (points); ``chunk=`` may be larger.
MAX_CHUNK = 4096

#: Tasks in flight per worker thread.
IN_FLIGHT_PER_THREAD = 2

_NEEDS = "sweep(client=...) needs dask.distributed: pip install 'vibrissa[distributed]'"


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(_NEEDS) from exc
    return distributed


def _check_address(distributed: Any, address: str) -> None:
    """ValueError for an address dask cannot parse (unknown scheme, a network address
    without its port), before a Client is made: a Client that fails in its constructor
    is closed only at interpreter exit, after a connect timeout."""
    from distributed.comm import get_address_host_port, parse_address

    try:
        scheme, _ = parse_address(address, strict=False)
        if scheme in ("tcp", "tls", "ws", "wss"):
            get_address_host_port(address)
        else:
            from distributed.comm.registry import get_backend

            get_backend(scheme)
    except ValueError as exc:
        raise ValueError(f"client {address!r} is not a dask scheduler address ({exc})") from None


def connect(client: Any, timeout: float | None = None) -> tuple[Any, bool]:
    """``(Client, owned)`` for ``client``: a ``distributed.Client`` (used as it is) or a
    scheduler address such as ``'tcp://host:8786'`` (connected here; ``owned``: close it
    after the sweep). A wrong address is a ConnectionError naming it, after ``timeout`` s
    (default: dask's ``distributed.comm.timeouts.connect``, 30 s)."""
    distributed = _distributed()
    if isinstance(client, distributed.Client):
        if client.status not in ("running", "connecting", "newly-created"):
            raise ValueError(f"the dask client is {client.status}, not running")
        return client, False
    if isinstance(client, str):
        if not client.strip():
            raise ValueError("client must be a dask.distributed.Client or a scheduler address "
                             "such as 'tcp://host:8786', got ''")
        _check_address(distributed, client)
        try:
            extra = {} if timeout is None else {"timeout": timeout}
            return distributed.Client(client, set_as_default=False, **extra), True
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"cannot connect to the dask scheduler at {client!r} "
                                  f"({type(exc).__name__}: {exc})") from None
        except ValueError as exc:  # e.g. an unknown protocol
            raise ValueError(f"client {client!r} is not a dask scheduler address ({exc})") from None
    raise TypeError(f"client must be a dask.distributed.Client or a scheduler address such as "
                    f"'tcp://host:8786', got {type(client).__name__}")


def _where() -> tuple[str, int]:
    """(host, pid) of the process that runs it (a worker's, through Client.run)."""
    return socket.gethostname(), os.getpid()


def evaluate_chunk(start: int, stop: int, params: np.ndarray, codes: np.ndarray, x0: np.ndarray,
                   t_end: np.ndarray, options: dict[str, Any], transient: float, threads: int,
                   metrics: tuple[str, ...], plant: str = "rod") -> dict[str, Any]:
    """The task: integrate the points [start, stop) in this worker on ``threads`` C threads.

    ``metrics`` are the client's metric columns; a worker whose vibrissa computes other
    ones refuses (install the same vibrissa everywhere). Returns the results and, for
    the benchmarks, the time spent in the extension and the worker's identity."""
    import vibrissa

    where = f"{socket.gethostname()}:{os.getpid()}"
    if tuple(metrics) != tuple(backend.METRICS):
        raise RuntimeError(f"the worker {where} has vibrissa {vibrissa.__version__} with the metrics "
                           f"{list(backend.METRICS)}, the client expects {list(metrics)}: install the "
                           "same vibrissa wheel on the workers as on the client")
    t0 = time.perf_counter()
    res = backend.evaluate_arrays(params, codes, x0, t_end, SolverOptions.from_dict(options),
                                  transient=transient, workers=threads, plant=plant)
    return {"start": start, "stop": stop, "metrics": res.metrics, "status": res.status,
            "messages": res.messages, "seconds": time.perf_counter() - t0, "worker": where,
            "version": provenance.version()}


class ClusterLost(RuntimeError):
    """The cluster cannot go on with the sweep (the scheduler was lost, or a chunk took
    down every worker that ran it); the chunks saved so far stay saved."""


class ClusterChunks:
    """Runs a sweep's chunks on a dask cluster; the interface of the local runner:
    :meth:`run` yields ``(start, stop, BatchResult)`` as tasks complete."""

    def __init__(self, client: Any, *, workers: int | None, chunk: int | None, sweep: str):
        self.threads = DEFAULT_THREADS if workers is None else check_workers(workers)
        self.chunk = chunk
        self.sweep = sweep
        self.client, self.owned = connect(client)
        try:
            self.address = self.client.scheduler.address
        except AttributeError:  # pragma: no cover
            self.address = "?"
        #: errors of this runner after which the sweep stops with its chunks saved
        self.lost_errors = (ClusterLost,)
        #: per finished task: (start, stop, seconds in the extension, worker)
        self.log: list[tuple[int, int, float, str]] = []
        self._slots, self._slots_at = 1, -math.inf
        #: part of every task key: this run's tasks never pick up a result (or an error)
        #: that the scheduler still holds from an earlier run of the same sweep
        self.token = uuid.uuid4().hex[:8]

    # ------------------------------------------------------------------ sizing
    def worker_threads(self) -> int:
        """Threads of the connected workers (at least 1; for sizing, asked of the scheduler
        at most every 2 s)."""
        now = time.monotonic()
        if now - self._slots_at > 2.0:
            try:
                self._slots = max(1, sum(self.client.nthreads().values()))
            except Exception:  # noqa: BLE001 - sizing only; the scheduler's loss shows elsewhere
                pass
            self._slots_at = now
        return self._slots

    def _size(self, remaining: int, slots: int) -> int:
        if self.chunk is not None:
            return self.chunk
        spread = math.ceil(remaining / (4 * slots))  # the tail spreads over every worker thread
        per_point = [s / (b - a) for a, b, s, _ in self.log[-64:] if b > a]
        if not per_point:
            want = min(8, math.ceil(remaining / (4 * slots)))  # a first, short measurement
        else:
            cost = statistics.median(per_point)
            want = TARGET_SECONDS / cost if cost > 0 else MAX_CHUNK
        return int(max(1, min(want, spread, MAX_CHUNK)))

    # ------------------------------------------------------------------ running
    def check_plants(self, scenarios: list[Any]) -> None:
        """Refuse (ValueError) plants registered in this process only (``plants.compile``
        of a Plant of one's own) when some worker runs in another process: a worker knows
        the shipped plants and ``elastic:N`` by name, not a registration it never saw."""
        from vibrissa.model.plants import registered_names

        own = sorted({sc.plant for sc in scenarios} & set(registered_names()))
        if not own:
            return
        here = (socket.gethostname(), os.getpid())
        away = [addr for addr, where in self.client.run(_where).items() if tuple(where) != here]
        if away:
            raise ValueError(f"plant {own[0]!r} is registered in this process only, and the cluster's "
                             f"workers run in other processes ({away[0]}, ...): sweep it without "
                             f"client= (workers=N threads), or on a LocalCluster(processes=False)")

    def run(self, scenarios: list[Any], ranges: list[tuple[int, int]], options: SolverOptions,
            transient: float, stop: Callable[[], bool]) -> Iterator[tuple[int, int, backend.BatchResult]]:
        distributed = _distributed()
        self.check_plants(scenarios)
        opts = options.to_dict()
        todo = [list(r) for r in ranges if r[1] > r[0]]
        pending: dict[Any, tuple[int, int]] = {}
        # a task integrates points of one plant (one extension): run_end[i] is where the
        # run of points of scenarios[i]'s plant that holds i ends
        run_end = [len(scenarios)] * len(scenarios)
        for i in range(len(scenarios) - 2, -1, -1):
            if scenarios[i + 1].plant == scenarios[i].plant:
                run_end[i] = run_end[i + 1]
            else:
                run_end[i] = i + 1

        def remaining() -> int:
            return sum(b - a for a, b in todo)

        def submit_more() -> None:
            slots = self.worker_threads()
            while todo and len(pending) < IN_FLIGHT_PER_THREAD * slots + 1:
                first = todo[0]
                a = first[0]
                b = min(a + self._size(remaining(), slots), first[1], run_end[a])
                first[0] = b
                if first[0] >= first[1]:
                    todo.pop(0)
                params, codes, x0, t_end = backend.point_arrays(scenarios[a:b])
                key = f"vibrissa-chunk-{self.sweep[:12]}-{self.token}-{a}-{b}"
                fut = self.client.submit(evaluate_chunk, a, b, params, codes, x0, t_end, opts,
                                         transient, self.threads, tuple(backend.METRICS),
                                         scenarios[a].plant, key=key)
                pending[fut] = (a, b)

        cancelled = (distributed.client.FutureCancelledError, distributed.client.FuturesCancelledError)
        gone = (distributed.comm.CommClosedError, OSError)

        def lost() -> ClusterLost:
            return ClusterLost(f"the connection to the dask scheduler {self.address} was lost")

        def collect(done: list[Any]) -> Iterator[tuple[int, int, backend.BatchResult]]:
            """The results of finished futures, fetched in one call, in point order."""
            done = sorted(done, key=lambda f: pending[f])
            for fut in done:
                if fut.status == "error":
                    a, b = pending.pop(fut)
                    try:
                        fut.result()  # the task's own exception, raised as in a local sweep
                    except distributed.KilledWorker:
                        raise ClusterLost(f"the points {a}..{b} took down every worker that ran "
                                          "them (dask gave them up after "
                                          "distributed.scheduler.allowed-failures retries)") from None
                if fut.status != "finished":
                    raise lost()  # cancelled: the scheduler forgot it
            try:
                outs = self.client.gather(done)
            except cancelled + gone:
                raise lost() from None
            for fut, out in zip(done, outs):
                a, b = pending.pop(fut)
                n = b - a
                res = backend.BatchResult(np.asarray(out["metrics"], dtype=np.float64),
                                          np.asarray(out["status"]).astype(np.int64),
                                          [str(m) for m in out["messages"]])
                if ((out["start"], out["stop"]) != (a, b) or res.status.shape != (n,)
                        or res.metrics.shape != (n, len(backend.METRICS)) or len(res.messages) != n):
                    raise RuntimeError(f"the worker {out.get('worker')} returned a result of the "
                                       f"wrong shape for the points {a}..{b}")
                if out.get("version") != provenance.version():
                    raise RuntimeError(f"the worker {out.get('worker')} has vibrissa {out.get('version')}, "
                                       f"the client {provenance.version()}: install the same vibrissa "
                                       "wheel on the workers as on the client")
                self.log.append((a, b, float(out["seconds"]), str(out["worker"])))
                yield a, b, res

        try:
            try:
                submit_more()
            except gone:
                raise lost() from None
            while pending:
                if stop():
                    yield from collect([f for f in pending if f.status in ("finished", "error")])
                    return  # the rest is cancelled below
                try:
                    with self.client.as_current():
                        done, _ = distributed.wait(list(pending), timeout=0.25,
                                                   return_when="FIRST_COMPLETED")
                except TimeoutError:
                    continue
                except cancelled + gone:
                    raise lost() from None
                yield from collect(list(done))
                if not stop():
                    try:
                        submit_more()
                    except gone:
                        raise lost() from None
        finally:
            if pending:
                try:
                    self.client.cancel(list(pending))
                except Exception:  # noqa: BLE001 - the scheduler may be gone already
                    pass
            pending.clear()

    def close(self) -> None:
        if self.owned:
            try:
                self.client.close()
            except Exception:  # noqa: BLE001
                pass
