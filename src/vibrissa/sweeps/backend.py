"""Evaluate many scenarios to metrics in one call into the compiled extension.

The sweeps never store trajectories: the extension integrates each point and
accumulates the metrics of docs/metrics.md during the integration, on C threads with
the GIL released. Results are bitwise identical for any worker count and batch split.

:data:`METRICS` and :data:`METRIC_INFO` (the metric columns, their units and
descriptions) are declared here and only here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from vibrissa import simulation as sim
from vibrissa.model import parameters as P
from vibrissa.options import (T_TRANSIENT, SolverOptions, check_transient, check_workers,
                              resolve_options, takes_solver_options)
from vibrissa.scenario import Scenario

#: Metric columns, in the order the extension returns them (docs/metrics.md).
METRICS: tuple[str, ...] = (
    "k_final", "k_max", "fraction_outside", "e_max", "e_rms", "effort", "u_max", "exits",
    "gust_phi", "gust_u", "gust_k",
    "accepted", "rejected", "nfev", "njev", "nlu", "events",
)

#: (units, description) of each metric column, written as variable attributes.
METRIC_INFO: dict[str, tuple[str, str]] = {
    "k_final": ("N m/rad", "gain k at t_end"),
    "k_max": ("N m/rad", "max of k over [0, t_end]"),
    "fraction_outside": ("1", "fraction of [T_tr, t_end] spent outside the tube"),
    "e_max": ("rad", "max |e| over [T_tr, t_end]"),
    "e_rms": ("rad", "rms of e over [T_tr, t_end]"),
    "effort": ("N^2 m^2 s", "integral of M_u^2 over [0, t_end]"),
    "u_max": ("N m", "max |M_u| over [0, t_end]"),
    "exits": ("1", "number of tube exits"),
    "gust_phi": ("1", "gust detectability of phi"),
    "gust_u": ("1", "gust detectability of M_u"),
    "gust_k": ("1", "gust detectability of k"),
    "accepted": ("1", "accepted integrator steps"),
    "rejected": ("1", "rejected integrator steps"),
    "nfev": ("1", "right-hand side evaluations"),
    "njev": ("1", "Jacobian evaluations"),
    "nlu": ("1", "LU decompositions"),
    "events": ("1", "switching events located"),
}

#: Status codes of a point (0 = finished).
STATUS_OK = 0


@dataclass(frozen=True)
class BatchResult:
    """Metrics (N x len(METRICS)), status codes (N,) and messages ('' when ok)."""

    metrics: np.ndarray
    status: np.ndarray
    messages: list[str]


#: Metrics that describe the solution; NaN for a point that did not finish.
PHYSICAL = METRICS[:METRICS.index("accepted")]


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
    core = sim._need_core()
    n = len(scenarios)
    if core.MET_COUNT != len(METRICS):  # pragma: no cover - build mismatch
        raise RuntimeError(f"the extension computes {core.MET_COUNT} metrics, expected {len(METRICS)}")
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
    records = core.simulate_batch(params, codes, x0, t_end, np.empty(0), *sim.core_options(options),
                                  workers, transient=transient)
    n_phys = len(PHYSICAL)
    for i, rec in enumerate(records):
        metrics[i] = np.frombuffer(rec["metrics"], dtype=float)
        status[i] = rec["status"]
        if rec["status"] != STATUS_OK:
            metrics[i, :n_phys] = np.nan
            messages[i] = f"{rec['status_name']}: {rec['message']}"
    return BatchResult(metrics, status, messages)
