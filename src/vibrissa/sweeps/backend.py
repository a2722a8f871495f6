"""Evaluate many scenarios to metrics in one call into the compiled extension.

The sweeps never store trajectories: the extension integrates each point and
accumulates the metrics of docs/metrics.md during the integration, on C threads with
the GIL released. Results are bitwise identical for any worker count and batch split.

:data:`METRICS` and :data:`METRIC_INFO` (the metric columns, their units and
descriptions) come from the declaration in :mod:`vibrissa.model.metrics`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from vibrissa import simulation as sim
from vibrissa.model import metrics as _MET
from vibrissa.model import parameters as P
from vibrissa.model import plants as _plants
from vibrissa.options import (T_TRANSIENT, SolverOptions, check_transient, check_workers,
                              resolve_options, takes_solver_options)
from vibrissa.scenario import Scenario

#: Metric columns (docs/metrics.md): the declaration of :mod:`vibrissa.model.metrics`.
METRICS: tuple[str, ...] = _MET.NAMES

#: (units, description) of each metric column, written as variable attributes.
METRIC_INFO: dict[str, tuple[str, str]] = {m.name: (m.units, m.long_name) for m in _MET.METRICS}

#: Status codes of a point (0 = finished).
STATUS_OK = 0


@dataclass(frozen=True)
class BatchResult:
    """Metrics (N x len(METRICS)), status codes (N,) and messages ('' when ok)."""

    metrics: np.ndarray
    status: np.ndarray
    messages: list[str]


#: Metrics that describe the solution; NaN for a point that did not finish.
PHYSICAL = tuple(m.name for m in _MET.METRICS if m.physical)


@takes_solver_options
def evaluate(scenarios: Sequence[Scenario], options: SolverOptions | None = None, *,
             transient: float = T_TRANSIENT, workers: int | None = None,
             **option_overrides: Any) -> BatchResult:
    """Integrate ``scenarios`` and return their metrics; one extension call.

    Options as for :func:`vibrissa.simulate` (a SolverOptions and/or its fields as
    keywords); ``transient`` (s) starts the after-transient metrics; ``workers`` threads
    (default: all available cores). A point that stops early gets its status code (the
    extension's ``STATUS_NAMES``) and message; its physical metrics are NaN, its solver
    counters are kept.
    """
    options = resolve_options(options, option_overrides, "evaluate")
    transient = check_transient(transient)
    workers = check_workers(workers)
    scenarios = list(scenarios)
    groups = sim._by_plant(scenarios)
    if len(groups) <= 1:
        return evaluate_arrays(*point_arrays(scenarios), options, transient=transient, workers=workers,
                               plant=scenarios[0].plant if scenarios else "rod")
    n = len(scenarios)
    out = BatchResult(np.full((n, len(METRICS)), np.nan), np.zeros(n, dtype=np.int32), [""] * n)
    for plant, idx in groups.items():
        res = evaluate_arrays(*point_arrays([scenarios[i] for i in idx]), options, transient=transient,
                              workers=workers, plant=plant)
        out.metrics[idx] = res.metrics
        out.status[idx] = res.status
        for i, msg in zip(idx, res.messages):
            out.messages[i] = msg
    return out


def point_arrays(scenarios: Sequence[Scenario]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The extension's inputs for ``scenarios`` (all of one plant; the arrays' layout is
    that plant's, :attr:`vibrissa.Scenario.layout`): parameter vectors (N x NP), adaptor codes
    (N,), initial states (N x NX) and stop times (N,). Plain arrays: what a chunk sent to
    another process (:mod:`vibrissa.sweeps.cluster`) carries."""
    return sim.batch_arrays(scenarios)


def evaluate_arrays(params: np.ndarray, codes: np.ndarray, x0: np.ndarray, t_end: np.ndarray,
                    options: SolverOptions, *, transient: float = T_TRANSIENT,
                    workers: int | None = None, plant: str = "rod") -> BatchResult:
    """:func:`evaluate` on the arrays of :func:`point_arrays` of scenarios of ``plant``
    (a plant name); one extension call."""
    if not isinstance(options, SolverOptions):
        raise TypeError(f"options must be a SolverOptions, got {type(options).__name__}")
    transient = check_transient(transient)
    workers = check_workers(workers)
    core = sim._need_core(plant)
    lay = P.layout(_plants.plant(plant))
    if core.MET_COUNT != len(_MET.OBSERVED):  # pragma: no cover - build mismatch
        raise RuntimeError(f"the extension computes {core.MET_COUNT} metrics, expected {len(_MET.OBSERVED)}")
    params = np.ascontiguousarray(params, dtype=np.float64)
    codes = np.ascontiguousarray(codes, dtype=np.int32)
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    t_end = np.ascontiguousarray(t_end, dtype=np.float64)
    n = len(t_end)
    if params.shape != (n, lay.np) or codes.shape != (n,) or x0.shape != (n, lay.nx):
        raise ValueError(f"point arrays of shapes {params.shape}, {codes.shape}, {x0.shape}, "
                         f"{t_end.shape} do not describe {n} points of {lay.np} parameters and "
                         f"{lay.nx} states (plant {plant!r})")
    metrics = np.full((n, len(METRICS)), np.nan)
    status = np.zeros(n, dtype=np.int32)
    messages = [""] * n
    if n == 0:
        return BatchResult(metrics, status, messages)
    records = core.simulate_batch(params, codes, x0, t_end, np.empty(0), *sim.core_options(options),
                                  workers, transient=transient, **sim.core_keywords(options))
    for i, rec in enumerate(records):
        metrics[i] = list(sim.metrics_of(rec).values())
        status[i] = rec["status"]
        if rec["status"] != STATUS_OK:
            messages[i] = f"{rec['status_name']}: {rec['message']}"
    return BatchResult(metrics, status, messages)
