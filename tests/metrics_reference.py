"""An independent reference for the run metrics (``docs/metrics.md``), on sampled signals.

The package computes the metrics once, in C during the integration (csrc/metrics.c,
driven by the table of vibrissa.model.metrics). This module evaluates the same
definitions independently, with the trapezoid rule on a dense output grid and the
event times, for the tests to compare against (tests/test_metrics.py); it is kept
separate on purpose, as tests/reference.py is for the integrator.

Everything here works on sampled signals: a time grid ``t`` (s, increasing) and the
values of an observable ``q`` on it, or on a trajectory object with the attributes of
:class:`vibrissa.Trajectory` (``t``, ``phi``, ``dphi``, ``k``, ``e``, ``u`` arrays and the
event-time arrays ``entries``, ``exits``, ``decay_starts``). Extrema and integrals are
evaluated on the samples, so the results agree with the definitions to the sampling
resolution; the time spent outside the tube is computed from the located event times,
not from the samples, and is exact up to the event location tolerance.

Units are SI, angles in rad, k in N m/rad, M_u in N m.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

#: Default transient T_tr (s): quantities "after the transient" are over [T_tr, t_end].
T_TRANSIENT = 5.0

#: A response to the gust is called *visible* when D >= VISIBLE, *hidden* otherwise.
VISIBLE = 2.0

#: Peak-to-peak ranges at or below this fraction of the observable's magnitude count as
#: zero, so that round-off in an observable that is constant by construction (k in the
#: hold mode) neither creates nor hides a response.
PTP_FLOOR = 1e-12

#: Names of the observables the detectability is evaluated for, with their attributes.
OBSERVABLES: dict[str, str] = {"phi": "phi", "u": "u", "k": "k", "e": "e"}


# ----------------------------------------------------------------------------- windows
def gust_window(gust_time: float, gust_width: float) -> tuple[float, float]:
    """The gust window G = [gust_time - 3 gust_width, gust_time + 3 gust_width] (s).

    >>> gust_window(20.0, 1.0)
    (17.0, 23.0)
    """
    if not (gust_width > 0 and math.isfinite(gust_width) and math.isfinite(gust_time)):
        raise ValueError(f"gust_width must be finite and > 0, gust_time finite; "
                         f"got {gust_width!r}, {gust_time!r}")
    return gust_time - 3.0 * gust_width, gust_time + 3.0 * gust_width


def comparison_windows(gust_time: float, gust_width: float, t_transient: float,
                       t_end: float) -> list[tuple[float, float]]:
    """Translates of G by nonzero whole multiples of its width W = 6 gust_width that lie
    entirely inside [t_transient, t_end], in increasing order.

    A relative slack of 1e-9 W absorbs round-off in the window ends, so a window that
    ends exactly at t_end (or starts exactly at t_transient) counts.

    >>> comparison_windows(20.0, 1.0, 5.0, 40.0)
    [(5.0, 11.0), (11.0, 17.0), (23.0, 29.0), (29.0, 35.0)]
    """
    lo, hi = gust_window(gust_time, gust_width)
    width = hi - lo
    slack = 1e-9 * width
    out = []
    j_min = math.floor((t_transient - lo) / width) - 1
    j_max = math.ceil((t_end - hi) / width) + 1
    for j in range(j_min, j_max + 1):
        if j == 0:
            continue
        a, b = lo + j * width, hi + j * width
        if a >= t_transient - slack and b <= t_end + slack:
            out.append((a, b))
    return out


def window_ptp(t: np.ndarray, q: np.ndarray, lo: float, hi: float) -> float:
    """Peak-to-peak range max - min of the samples of ``q`` with lo <= t <= hi.

    Raises ValueError when the window holds fewer than two samples (the grid is too
    coarse to say anything about q there).
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    sel = (t >= lo) & (t <= hi)
    if np.count_nonzero(sel) < 2:
        raise ValueError(f"window [{lo:g}, {hi:g}] s holds fewer than two samples; "
                         "use a denser time grid")
    w = q[sel]
    return float(w.max() - w.min())


def gust_detectability(t: Sequence[float], q: Sequence[float], *, gust_time: float,
                       gust_width: float, t_transient: float = T_TRANSIENT,
                       t_end: float | None = None) -> float:
    """Gust detectability D_q of the observable ``q`` sampled at times ``t``.

    D_q = ptp(q on G) / max over the comparison windows of ptp(q on window), with G
    from :func:`gust_window`, the windows from :func:`comparison_windows` and
    ``t_end`` defaulting to the last sample time. D_q > 1: the gust moves q more than
    anything else after the transient does in a window of the same length.

    Special values: NaN when no comparison window fits into [t_transient, t_end];
    inf when q is constant in every comparison window but not in G; 0 when q is
    constant in G and in every comparison window (the gust does not move q). A
    range counts as constant when it is at most ``PTP_FLOOR`` times the largest
    |q| over the windows.

    Examples
    --------
    A Gaussian bump of height 3 at t = 20 s on cos(2 pi t): in G the range runs from
    about -1 (cos = -1 where the bump has decayed to 3 exp(-6.25) = 0.006) to
    1 + 3 = 4 at t = 20 s; every comparison window's range is 2; so D = 2.497.

    >>> t = np.linspace(0.0, 40.0, 40001)
    >>> q = np.cos(2 * np.pi * t) + 3 * np.exp(-(t - 20.0) ** 2)
    >>> round(gust_detectability(t, q, gust_time=20.0, gust_width=1.0), 3)
    2.497
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.ndim != 1 or t.shape != q.shape:
        raise ValueError(f"t and q must be 1-D arrays of equal length, got {t.shape} and {q.shape}")
    if t.size and not np.all(np.isfinite(q)):
        raise ValueError("q contains non-finite values")
    t_end = float(t[-1]) if t_end is None else float(t_end)
    windows = comparison_windows(gust_time, gust_width, t_transient, t_end)
    if not windows:
        return math.nan
    g_lo, g_hi = gust_window(gust_time, gust_width)
    if g_hi > t_end + 1e-9 * (g_hi - g_lo):
        raise ValueError(f"the gust window [{g_lo:g}, {g_hi:g}] s does not fit into the "
                         f"horizon t_end = {t_end:g} s")
    ranges = [window_ptp(t, q, a, b) for a, b in windows]
    in_gust = window_ptp(t, q, g_lo, g_hi)
    sel = np.zeros(t.shape, dtype=bool)
    for a, b in windows + [(g_lo, g_hi)]:
        sel |= (t >= a) & (t <= b)
    floor = PTP_FLOOR * float(np.max(np.abs(q[sel])))
    reference = max(ranges)
    if in_gust <= floor:
        in_gust = 0.0
    if reference <= floor:
        return 0.0 if in_gust == 0.0 else math.inf
    return in_gust / reference


def is_visible(D: float) -> bool:
    """Whether a detectability counts as a visible response (D >= ``VISIBLE``)."""
    return bool(D >= VISIBLE)  # NaN compares False: no evidence, not visible


def detectability(traj: Any, scenario: Any, observable: str, *,
                  t_transient: float = T_TRANSIENT) -> float:
    """D of one observable (``'phi'``, ``'u'`` (= M_u), ``'k'`` or ``'e'``) of a trajectory,
    with the gust time and width and the horizon of ``scenario``."""
    if observable not in OBSERVABLES:
        raise ValueError(f"observable must be one of {', '.join(OBSERVABLES)}, got {observable!r}")
    t = np.asarray(traj.t, dtype=float)
    return gust_detectability(t, getattr(traj, OBSERVABLES[observable]),
                              gust_time=scenario.gust_time, gust_width=scenario.gust_width,
                              t_transient=t_transient, t_end=float(scenario.t_end))


# ----------------------------------------------------------------------------- tube
def outside_intervals(entries: Sequence[float], exits: Sequence[float],
                      t_end: float) -> list[tuple[float, float]]:
    """Intervals of [0, t_end] the automaton spends outside the tube (grow modes).

    The automaton starts outside unless t = 0 is listed as an entry (``docs/hybrid.md``);
    each entry switches it inside and each exit outside. Entries and exits must
    alternate in time; anything else is refused.

    >>> outside_intervals([0.5, 3.0], [2.0], 4.0)
    [(0.0, 0.5), (2.0, 3.0)]
    >>> outside_intervals([0.0, 3.0], [2.0], 4.0)
    [(2.0, 3.0)]
    """
    ent = np.sort(np.asarray(entries, dtype=float))
    ext = np.sort(np.asarray(exits, dtype=float))
    for time in np.concatenate([ent, ext]):
        if time < 0 or time > t_end * (1 + 1e-12) + 1e-12:
            raise ValueError(f"event time {time!r} outside [0, {t_end!r}]")
    # Walk the two sorted lists alternately: outside, the next event must be an entry;
    # inside, an exit. Events at the same instant (an exit detected right at an entry
    # point) are thereby taken in the only order the automaton allows.
    inside = False
    start = 0.0
    i = j = 0
    out = []
    while i < ent.size or j < ext.size:
        if not inside:
            if i == ent.size or (j < ext.size and ext[j] < ent[i]):
                raise ValueError(f"two exits without an entry between them (t = {float(ext[j])!r})")
            if ent[i] > start:
                out.append((start, float(ent[i])))
            inside = True
            i += 1
        else:
            if j == ext.size:
                if i < ent.size:
                    raise ValueError(f"two entries without an exit between them (t = {float(ent[i])!r})")
                break
            if i < ent.size and ent[i] < ext[j]:
                raise ValueError(f"two entries without an exit between them (t = {float(ent[i])!r})")
            start = float(ext[j])
            inside = False
            j += 1
    if not inside and t_end > start:
        out.append((start, float(t_end)))
    return out


def time_outside(intervals: Sequence[tuple[float, float]], lo: float, hi: float) -> float:
    """Total length of the parts of ``intervals`` inside [lo, hi] (s)."""
    return float(sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in intervals))


def fraction_outside(entries: Sequence[float], exits: Sequence[float], t_end: float,
                     t_transient: float = T_TRANSIENT) -> float:
    """Time outside the tube over [t_transient, t_end], divided by t_end - t_transient."""
    if not t_end > t_transient:
        raise ValueError(f"t_end = {t_end!r} s must exceed the transient {t_transient!r} s")
    spans = outside_intervals(entries, exits, t_end)
    return time_outside(spans, t_transient, t_end) / (t_end - t_transient)


def excursions(entries: Sequence[float], exits: Sequence[float], t_end: float,
               after: float = 0.0) -> np.ndarray:
    """Durations (s) of the stays outside the tube that begin with an exit at t >= after
    and end with an entry (an excursion still open at t_end is not counted)."""
    spans = outside_intervals(entries, exits, t_end)
    exit_set = np.asarray(exits, dtype=float)
    out = [b - a for a, b in spans
           if a >= after and b < t_end and np.any(exit_set == a)]
    return np.asarray(out, dtype=float)


# ----------------------------------------------------------------------------- runs
def _trapezoid(y: np.ndarray, x: np.ndarray) -> float:
    if x.size < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def value_at(t: np.ndarray, q: np.ndarray, when: float) -> float:
    """q at time ``when`` by linear interpolation of the samples (ValueError outside)."""
    t = np.asarray(t, dtype=float)
    if not (t[0] <= when <= t[-1]):
        raise ValueError(f"t = {when!r} s is outside the sampled range [{t[0]!r}, {t[-1]!r}] s")
    return float(np.interp(when, t, np.asarray(q, dtype=float)))


def run_metrics(traj: Any, scenario: Any, *, t_transient: float = T_TRANSIENT) -> dict[str, float]:
    """The metrics of ``docs/metrics.md`` for one trajectory of ``scenario``.

    Returns a dict with ``k_final``, ``k_max``, ``fraction_outside``, ``e_max``,
    ``e_rms``, ``effort`` (N^2 m^2 s), ``u_max``, ``exits`` and ``gust_phi``,
    ``gust_u``, ``gust_k`` (and ``gust_e`` for the plotted error). The time grid must
    cover [0, scenario.t_end].
    """
    t = np.asarray(traj.t, dtype=float)
    t_end = float(scenario.t_end)
    if t.size < 2 or t[0] > 1e-12 or abs(t[-1] - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"the trajectory must be sampled on [0, t_end = {t_end:g}] s, "
                         f"got [{t[0] if t.size else float('nan'):g}, "
                         f"{t[-1] if t.size else float('nan'):g}] s")
    if not t_end > t_transient:
        raise ValueError(f"t_end = {t_end:g} s must exceed the transient {t_transient:g} s")
    e = np.asarray(traj.e, dtype=float)
    u = np.asarray(traj.u, dtype=float)
    k = np.asarray(traj.k, dtype=float)
    late = t >= t_transient
    out: dict[str, float] = {
        "k_final": float(k[-1]),
        "k_max": float(k.max()),
        "fraction_outside": fraction_outside(traj.entries, traj.exits, t_end, t_transient),
        "e_max": float(np.abs(e[late]).max()),
        "e_rms": math.sqrt(_trapezoid(e[late] ** 2, t[late]) / (t[late][-1] - t[late][0])),
        "effort": _trapezoid(u ** 2, t),
        "u_max": float(np.abs(u).max()),
        "exits": int(len(traj.exits)),
    }
    for name in ("phi", "u", "k", "e"):
        out[f"gust_{name}"] = detectability(traj, scenario, name, t_transient=t_transient)
    return out


def describe(D: float) -> str:
    """'visible' / 'hidden' / 'n/a' for a detectability value."""
    if math.isnan(D):
        return "n/a"
    return "visible" if is_visible(D) else "hidden"


def format_D(D: float) -> str:
    """A detectability for tables: 3 significant digits, 'inf', 'nan'."""
    if math.isnan(D):
        return "nan"
    if math.isinf(D):
        return "inf"
    return f"{D:.3g}"


def as_row(metrics: Mapping[str, float]) -> dict[str, float]:
    """A copy with plain Python numbers (for CSV / JSON writers)."""
    return {key: (int(v) if isinstance(v, (int, np.integer)) else float(v)) for key, v in metrics.items()}
