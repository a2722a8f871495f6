"""Evaluate many scenarios to metrics in one call into the compiled extension.

The sweeps never store trajectories: the extension integrates each point and
accumulates the metrics of docs/metrics.md during the integration, on C threads with
the GIL released. Results are bitwise identical for any worker count and batch split.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vibrissa.model import parameters as P
from vibrissa.scenario import Scenario

from vibrissa.model import metrics as _MET

#: Metric columns (docs/metrics.md), declared in :mod:`vibrissa.model.metrics`.
METRICS: tuple[str, ...] = _MET.NAMES

#: Status codes of a point (0 = finished).
STATUS_OK = 0


@dataclass(frozen=True)
class BatchResult:
    """Metrics (N x len(METRICS)), status codes (N,) and messages ('' when ok)."""

    metrics: np.ndarray
    status: np.ndarray
    messages: list[str]


def default_workers() -> int:
    """The machine's cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


#: Metrics that describe the solution; NaN for a point that did not finish.
PHYSICAL = tuple(m.name for m in _MET.METRICS if m.physical)
_PHYS = np.array([m.physical for m in _MET.METRICS])
_OBSERVED = [i for i, m in enumerate(_MET.METRICS) if m.kind != "counter"]
_COUNTERS = [(i, m.counter) for i, m in enumerate(_MET.METRICS) if m.kind == "counter"]


def evaluate(scenarios: Sequence[Scenario], *, rtol: float = 1e-6, atol: float = 1e-9,
             hysteresis: float | None = None, transient: float = 5.0,
             workers: int | None = None, max_steps: int | None = None,
             k_max: float | None = None, max_events: int | None = None) -> BatchResult:
    """Integrate ``scenarios`` and return their metrics; one extension call.

    Options as for :func:`vibrissa.simulate`; ``transient`` (s) starts the
    after-transient metrics. A point that stops early gets its status code (the
    extension's ``STATUS_NAMES``) and message; its physical metrics are NaN, its
    solver counters are kept.
    """
    from vibrissa import simulation as sim

    core = sim._need_core()
    options = sim._check_options(rtol, atol, hysteresis,
                                 sim.DEFAULT_MAX_STEPS if max_steps is None else max_steps,
                                 sim.DEFAULT_K_MAX if k_max is None else k_max,
                                 sim.DEFAULT_MAX_EVENTS if max_events is None else max_events)
    transient = sim._real("transient", transient)
    if not (math.isfinite(transient) and transient >= 0.0):
        raise ValueError(f"transient must be finite and >= 0 s, got {transient!r}")
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    n = len(scenarios)
    if core.MET_COUNT != len(_OBSERVED):  # pragma: no cover - build mismatch
        raise RuntimeError(f"the extension computes {core.MET_COUNT} metrics, expected {len(_OBSERVED)}")
    params = np.zeros((n, P.NP))
    codes = np.zeros(n, dtype=np.int32)
    x0 = np.zeros((n, P.NX))
    t_end = np.zeros(n)
    for i, sc in enumerate(scenarios):
        params[i], codes[i], x0[i], t_end[i] = sim._scenario_arrays(sc)
    metrics = np.full((n, len(METRICS)), np.nan)
    status = np.zeros(n, dtype=np.int32)
    messages = [""] * n
    if n == 0:
        return BatchResult(metrics, status, messages)
    records = core.simulate_batch(params, codes, x0, t_end, np.empty(0), options["rtol"],
                                  options["atol"], options["hysteresis"], options["max_steps"],
                                  options["k_max"], options["max_events"], int(workers),
                                  transient=transient)
    for i, rec in enumerate(records):
        metrics[i, _OBSERVED] = np.frombuffer(rec["metrics"], dtype=float)
        for j, name in _COUNTERS:
            metrics[i, j] = rec["stats"][name]
        status[i] = rec["status"]
        if rec["status"] != STATUS_OK:
            metrics[i, _PHYS] = np.nan
            messages[i] = f"{rec['status_name']}: {rec['message']}"
    return BatchResult(metrics, status, messages)
