"""Shared helpers of the benchmark scripts: median timing and relative deviations."""
from __future__ import annotations

import statistics
import time

import numpy as np


def timed(fn, repeat):
    """Median wall time (s) of ``repeat`` calls of ``fn`` and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def deviation(a, b, signals=("phi", "k", "u")):
    """max over ``signals`` of |a - b| / max|b| (relative to b's largest magnitude)."""
    return max(float(np.abs(np.asarray(getattr(a, n)) - getattr(b, n)).max()
                     / max(np.abs(getattr(b, n)).max(), 1e-300)) for n in signals)
