"""The run metrics of ``docs/metrics.md``: their table, and how to read and print them.

The metrics are declared once in :mod:`vibrissa.model.metrics` and computed once, in C,
during the integration (``csrc/metrics.c``): ask :func:`vibrissa.simulate` for them with
``metrics=True`` (they land in ``Trajectory.metrics``), or run :func:`vibrissa.sweep`.
This module re-exports the declaration and holds the helpers the summaries and figures
use to present them. Units are SI, angles in rad, k in N m/rad, M_u in N m.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from vibrissa.model.metrics import (BY_NAME, GUST_SPAN, METRICS, NAMES, PTP_FLOOR, T_TRANSIENT,
                                    VISIBLE, Metric)

__all__ = ["METRICS", "NAMES", "BY_NAME", "Metric", "T_TRANSIENT", "VISIBLE", "PTP_FLOOR",
           "gust_window", "is_visible", "describe", "format_D", "value_at", "as_row"]


def gust_window(gust_time: float, gust_width: float) -> tuple[float, float]:
    """The gust window G (s): GUST_SPAN gust widths centred on the gust.

    >>> gust_window(20.0, 1.0)
    (17.0, 23.0)
    """
    if not (gust_width > 0 and math.isfinite(gust_width) and math.isfinite(gust_time)):
        raise ValueError(f"gust_width must be finite and > 0, gust_time finite; "
                         f"got {gust_width!r}, {gust_time!r}")
    half = 0.5 * GUST_SPAN * gust_width
    return gust_time - half, gust_time + half


def is_visible(D: float) -> bool:
    """Whether a detectability counts as a visible response (D >= ``VISIBLE``)."""
    return bool(D >= VISIBLE)  # NaN compares False: no evidence, not visible


def describe(D: float) -> str:
    """'visible' / 'hidden' / 'n/a' for a detectability value."""
    if math.isnan(D):
        return "n/a"
    return "visible" if is_visible(D) else "hidden"


def format_D(D: float) -> str:
    """A detectability for tables: 3 significant digits, 'inf', 'nan'.

    >>> format_D(2.4971), format_D(float('inf')), format_D(float('nan'))
    ('2.5', 'inf', 'nan')
    """
    if math.isnan(D):
        return "nan"
    if math.isinf(D):
        return "inf"
    return f"{D:.3g}"


def value_at(t: np.ndarray, q: np.ndarray, when: float) -> float:
    """q at time ``when`` by linear interpolation of the samples (ValueError outside)."""
    t = np.asarray(t, dtype=float)
    if not (t[0] <= when <= t[-1]):
        raise ValueError(f"t = {when!r} s is outside the sampled range [{t[0]!r}, {t[-1]!r}] s")
    return float(np.interp(when, t, np.asarray(q, dtype=float)))


def as_row(metrics: Mapping[str, float]) -> dict[str, float]:
    """A copy with plain Python numbers (for CSV / JSON writers)."""
    return {key: (int(v) if isinstance(v, (int, np.integer)) else float(v)) for key, v in metrics.items()}
