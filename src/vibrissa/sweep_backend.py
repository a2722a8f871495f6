"""Evaluate many scenarios to metrics in one call into the compiled extension.

The sweeps never store trajectories: the extension integrates each point and
accumulates the metrics of docs/metrics.md during the integration, on C threads with
the GIL released. Results are bitwise identical for any worker count and batch split.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vibrissa.scenario import Scenario

#: Metric columns, in the order the extension returns them (docs/metrics.md).
METRICS: tuple[str, ...] = (
    "k_final", "k_max", "fraction_outside", "e_max", "e_rms", "effort", "u_max", "exits",
    "gust_phi", "gust_u", "gust_k",
    "accepted", "rejected", "nfev", "njev", "nlu", "events",
)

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


def evaluate(scenarios: Sequence[Scenario], *, rtol: float = 1e-6, atol: float = 1e-9,
             hysteresis: float | None = None, transient: float = 5.0,
             workers: int | None = None) -> BatchResult:
    """Integrate ``scenarios`` and return their metrics; one extension call."""
    raise NotImplementedError("the extension's metric accumulators are not built yet")
