"""Running the cases, and the numbers derived from each run.

:func:`run_cases` simulates the case table through the compiled extension; every run
then gets its metrics from :func:`case_metrics` (``docs/metrics.md``) and its derived
numbers from :func:`case_extras` (what the summary and the claims need beyond the
metrics). Units are SI: times in s, angles in rad, k in N m/rad, M_u in N m.
"""
from __future__ import annotations

import inspect
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from vibrissa import figures
from vibrissa import metrics as M
from vibrissa.noise import Noise
from vibrissa.reproduce.cases import Case, sample_times
from vibrissa.scenario import Scenario


@dataclass
class CaseResult:
    """One simulated case.

    Attributes
    ----------
    case : Case
        The case that was run.
    traj : Trajectory
        Its trajectory on the shared output grid (:func:`sample_times`).
    metrics : dict
        :func:`case_metrics` of the run.
    seconds : float
        Wall time of the simulation (s); in a batch, the wall time of the whole batch.
    extra : dict
        :func:`case_extras` of the run.
    """

    case: Case
    traj: Any
    metrics: dict
    seconds: float
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------- running
def _simulation():
    """The module with ``simulate`` / ``simulate_many`` (imported on first use)."""
    from vibrissa import simulation

    return simulation


def simulation_defaults() -> dict[str, Any]:
    """The integrator's keyword defaults (rtol, atol, hysteresis) as it declares them."""
    out = {}
    for name, p in inspect.signature(_simulation().simulate).parameters.items():
        if name in ("rtol", "atol", "hysteresis") and p.default is not inspect.Parameter.empty:
            out[name] = p.default
    return out


def case_metrics(traj: Any, scenario: Scenario) -> dict[str, Any]:
    """The run metrics of one case (``docs/metrics.md``): k, time outside the tube,
    max|e|, max|M_u|, effort, exits, the gust detectabilities D, ...

    They are the C observer's, computed during the integration (``metrics=True``), by
    the same code as the sweeps': every row of the summary and every claim reads these
    numbers.
    """
    if getattr(traj, "metrics", None) is None:
        raise ValueError("the trajectory carries no metrics: simulate it with metrics=True")
    return dict(traj.metrics)


def run_cases(selected: Sequence[Case], *, simulator: Callable | None = None,
              progress: Callable[[str], None] | None = None) -> list[CaseResult]:
    """Simulate every case with the integrator's defaults and compute its numbers.

    All cases share one output grid (:func:`sample_times`) and run in one call of
    ``simulate_many`` (threads in the extension), unless ``simulator`` (with the
    signature of :func:`vibrissa.simulate`) is given, which is then called per case.
    The integrator's defaults are used on purpose: a saved scenario JSON re-run by
    ``vibrissa simulate --scenario FILE`` integrates the very same solution.
    ``progress`` receives one line per case (default: the ``vibrissa.reproduce`` logger).
    """
    progress = progress or logging.getLogger("vibrissa.reproduce").info
    selected = list(selected)
    n = len(selected)
    t_eval = sample_times([c.scenario for c in selected])
    trajs, seconds = [], []
    if simulator is None:
        sim = _simulation()
        progress(f"simulating {n} cases in one batch ({t_eval.size} output samples each)")
        t0 = time.perf_counter()
        batch = sim.simulate_many([c.scenario for c in selected], t_eval=t_eval, metrics=True)
        wall = time.perf_counter() - t0
        for case, res in zip(selected, batch):
            if isinstance(res, Exception):
                raise _case_failed(case, res) from res
        trajs, seconds = list(batch), [wall] * n
    else:
        from vibrissa.trajectory import SimulationError

        for case in selected:
            t0 = time.perf_counter()
            try:
                trajs.append(simulator(case.scenario, t_eval=t_eval, metrics=True))
            except SimulationError as exc:
                raise _case_failed(case, exc) from exc
            seconds.append(time.perf_counter() - t0)
    results = []
    for i, (case, traj, sec) in enumerate(zip(selected, trajs, seconds), 1):
        res = CaseResult(case, traj, case_metrics(traj, case.scenario), sec)
        res.extra = case_extras(res)
        results.append(res)
        st = getattr(traj, "stats", {}) or {}
        how = f"in one batch of {n}, {sec:.2f} s" if simulator is None else f"in {sec:.2f} s"
        progress(f"[{i}/{n}] case {case.key} done {how}: {len(traj.entries)} entries, "
                 f"{len(traj.exits)} exits, {len(traj.decay_starts)} decay starts, "
                 f"{st.get('accepted', '?')} steps")
    return results


# ----------------------------------------------------------------------------- per-case numbers
def decay_intervals(traj: Any, t_end: float) -> list[tuple[float, float]]:
    """The decay phases (s): the intervals the automaton spends in the mode 'decay'
    (from a decay start to the next exit, or t_end)."""
    return traj.intervals(modes="decay", t_end=t_end)


def _overlap(spans: Sequence[tuple[float, float]], lo: float, hi: float) -> float:
    """Total length (s) of the parts of ``spans`` inside [lo, hi]."""
    return float(sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in spans))


def k_tolerance(traj: Any) -> float:
    """The accuracy (N m/rad) to which sampled k is meaningful: rtol max|k| + atol of the run.

    Between step points the output comes from the collocation polynomial, which may
    wiggle by that much even where k is monotone at every step point."""
    opts = dict(getattr(traj, "options", {}) or {})
    defaults = simulation_defaults()
    rtol = float(opts.get("rtol", defaults.get("rtol", 1e-6)))
    atol = float(opts.get("atol", defaults.get("atol", 1e-9)))
    return rtol * float(np.max(np.abs(traj.k))) + atol


@dataclass(frozen=True)
class _Samples:
    """The sampled signals and sorted event times of one run, with its windows (s)."""

    t: np.ndarray
    k: np.ndarray
    e: np.ndarray
    entries: np.ndarray
    exits: np.ndarray
    decay_starts: np.ndarray
    outside: list
    t_end: float
    gust_lo: float
    gust_hi: float

    @classmethod
    def of(cls, traj: Any, sc: Scenario) -> "_Samples":
        g_lo, g_hi = M.gust_window(sc.gust_time, sc.gust_width)
        return cls(t=np.asarray(traj.t, dtype=float), k=np.asarray(traj.k, dtype=float),
                   e=np.asarray(traj.e, dtype=float),
                   entries=np.sort(np.asarray(traj.entries, dtype=float)),
                   exits=np.sort(np.asarray(traj.exits, dtype=float)),
                   decay_starts=np.sort(np.asarray(traj.decay_starts, dtype=float)),
                   outside=traj.intervals(inside=False, t_end=float(sc.t_end)),
                   t_end=float(sc.t_end), gust_lo=g_lo, gust_hi=g_hi)

    @property
    def after_transient(self) -> np.ndarray:
        """Mask of the samples at t >= T_tr."""
        return self.t >= M.T_TRANSIENT

    @property
    def in_gust(self) -> np.ndarray:
        """Mask of the samples in the gust window G."""
        return (self.t >= self.gust_lo) & (self.t <= self.gust_hi)


def _case_failed(case: Case, exc: Exception) -> Exception:
    """The failure of ``case``'s simulation, its message naming the case (a
    SimulationError stays one, with its time, state, reason and partial trajectory)."""
    from vibrissa.trajectory import SimulationError

    text = f"case {case.key}: the simulation stopped early: {exc}"
    if isinstance(exc, SimulationError):
        return SimulationError(text, t=exc.t, state=exc.state, reason=exc.reason,
                               trajectory=exc.trajectory)
    return RuntimeError(text)


def _gain_numbers(s: _Samples, k_tol: float) -> dict[str, Any]:
    """k at 19 s and 1 s, where k peaks (s), its largest fall between samples, whether it
    never falls (to ``k_tol``), its maxima before and after T_tr (N m/rad)."""
    dk = np.diff(s.k)
    late = s.after_transient
    return {
        "k_19": M.value_at(s.t, s.k, 19.0) if s.t[-1] >= 19.0 else math.nan,
        "t_k_max": float(s.t[int(np.argmax(s.k))]),
        "k_tol": k_tol,
        "k_largest_fall": float(max(0.0, -dk.min())) if dk.size else 0.0,
        "k_nondecreasing": bool(np.all(dk >= -k_tol)),
        "k_at_1s": M.value_at(s.t, s.k, 1.0) if s.t[-1] >= 1.0 else math.nan,
        "k_max_transient": float(s.k[~late].max()) if np.any(~late) else math.nan,
        "k_max_after_transient": float(s.k[late].max()) if np.any(late) else math.nan,
    }


def _event_numbers(s: _Samples) -> dict[str, Any]:
    """Event counts, the last entry and exit (s), whether e ends inside the tube, and
    max|e| (rad) and the range of k from the last entry on."""
    entries, exits = s.entries, s.exits
    x: dict[str, Any] = {
        "n_entries": int(entries.size), "n_exits": int(exits.size), "n_decay_starts": int(s.decay_starts.size),
        "last_exit": float(exits[-1]) if exits.size else math.nan,
        "last_entry": float(entries[-1]) if entries.size else math.nan,
        "exits_after_transient": int(np.count_nonzero(exits >= M.T_TRANSIENT)),
    }
    x["inside_at_end"] = bool(entries.size and (not exits.size or entries[-1] > exits[-1]))
    if x["inside_at_end"]:
        sel = s.t >= entries[-1]
        x["e_max_after_last_entry"] = float(np.abs(s.e[sel]).max())
        x["k_var_after_last_entry"] = float(np.ptp(s.k[sel]))
    else:
        x["e_max_after_last_entry"] = math.nan
        x["k_var_after_last_entry"] = math.nan
    return x


def _tube_time_numbers(s: _Samples) -> dict[str, Any]:
    """Time outside the tube after T_tr, split into the gust window G (s) and the rest
    (as the fraction inside), max|e| (rad) in G and outside it, the excursions outside G."""
    T_tr, t_end, g_lo, g_hi = M.T_TRANSIENT, s.t_end, s.gust_lo, s.gust_hi
    spans = s.outside
    in_g = _overlap(spans, max(g_lo, T_tr), min(g_hi, t_end))
    total = _overlap(spans, T_tr, t_end)
    rest_len = (t_end - T_tr) - max(0.0, min(g_hi, t_end) - max(g_lo, T_tr))
    late, gust = s.after_transient, s.in_gust
    rest = [(a, b) for a, b in spans if a >= T_tr and (b < g_lo or a > g_hi)]
    return {
        "outside_in_gust": in_g,
        "inside_excl_gust": 1.0 - (total - in_g) / rest_len if rest_len > 0 else math.nan,
        "e_max_gust": float(np.abs(s.e[gust]).max()) if np.any(gust) else math.nan,
        "e_max_excl_gust": float(np.abs(s.e[late & ~gust]).max()) if np.any(late & ~gust) else math.nan,
        "n_excursions_excl_gust": len(rest),
        "longest_excursion_excl_gust": float(max((b - a for a, b in rest), default=0.0)),
    }


def _decay_numbers(s: _Samples, traj: Any, k_tol: float) -> dict[str, Any]:
    """The dwell inside before each decay start (s), where k falls on the grid and
    whether inside a decay phase, exits during decay, excursions after the first decay."""
    entries, exits, ds = s.entries, s.exits, s.decay_starts
    # Dwell before each decay start (from the latest entry before it).
    dwell = []
    for d in ds:
        before = entries[entries <= d]
        dwell.append(float(d - before[-1]) if before.size else math.nan)
    # Where k falls on the grid (by more than the integration accuracy), and whether each
    # such sample interval lies in a decay phase [decay start, next exit].
    phases = decay_intervals(traj, s.t_end)
    falling = np.nonzero(np.diff(s.k) < -k_tol)[0]
    t = s.t
    slack = t[1] - t[0] if t.size > 1 else 0.0
    stray = [j for j in falling
             if not any(a - slack <= t[j] and t[j + 1] <= b + slack for a, b in phases)]
    first_decay = float(ds[0]) if ds.size else math.inf
    excursions = [b - a for a, b in s.outside
                  if a >= first_decay and b < s.t_end and np.any(exits == a)]
    return {
        "dwell_before_decay": np.asarray(dwell),
        "k_falls": int(falling.size),
        "k_falls_outside_decay": int(len(stray)),
        "exits_while_decaying": int(sum(1 for xt in exits if any(a < xt <= b for a, b in phases))),
        "excursions_after_decay": np.asarray(excursions, dtype=float),
    }


def _before_gust_numbers(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """D of k and M_u against the windows before the gust only (the later windows hold
    the aftermath of the gust itself, e.g. the decay of k that the gust's growth of k
    started): the metrics gust_k_before and gust_u_before."""
    return {f"D_{q}_before": metrics[f"gust_{q}_before"] for q in ("k", "u")}


def _noise_numbers(s: _Samples, traj: Any, sc: Scenario) -> dict[str, Any]:
    """With noise: max|n|, and outside G after T_tr the true error phi - y_ref (its max
    (rad) and the fraction of samples outside the tube) and max|phi - (y_ref - n)| (rad)."""
    if not sc.noise:
        return {}
    n, _, _ = Noise.evaluate(sc.noise, s.t)
    true_e = np.asarray(traj.phi, dtype=float) - figures.reference(s.t, sc)
    rest = s.after_transient & ~s.in_gust
    if not np.any(rest):  # a horizon that ends before T_tr: nothing to measure there
        return {"noise_max": float(np.abs(n).max()), "true_e_max_excl_gust": math.nan,
                "true_e_outside_excl_gust": math.nan, "tracks_minus_n_excl_gust": math.nan}
    return {
        "noise_max": float(np.abs(n).max()),
        "true_e_max_excl_gust": float(np.abs(true_e[rest]).max()),
        "true_e_outside_excl_gust": float(np.mean(np.abs(true_e[rest]) >= sc.lam)),
        "tracks_minus_n_excl_gust": float(np.abs(true_e[rest] + n[rest]).max()),
    }


def case_extras(res: CaseResult) -> dict[str, Any]:
    """Derived numbers of one case that the summary and the claims use (beyond
    :func:`case_metrics`); keys and units in the helpers' docstrings."""
    traj, sc = res.traj, res.case.scenario
    s = _Samples.of(traj, sc)
    k_tol = k_tolerance(traj)
    x: dict[str, Any] = {}
    x.update(_gain_numbers(s, k_tol))
    x.update(_event_numbers(s))
    x.update(_tube_time_numbers(s))
    x.update(_decay_numbers(s, traj, k_tol))
    x.update(_before_gust_numbers(res.metrics))
    x.update(_noise_numbers(s, traj, sc))
    return x
