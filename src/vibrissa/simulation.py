"""Simulate the closed loop through the compiled extension ``vibrissa._core``.

The extension integrates the hybrid automaton of ``docs/hybrid.md`` with a Radau IIA
method of order 5 (csrc/radau5.c) and locates every switching event on the step's
dense output (csrc/hybrid.c). This module validates options, packs scenarios into the
extension's arrays and wraps its results as :class:`~vibrissa.trajectory.Trajectory`.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from vibrissa.model import automaton as _A
from vibrissa.model import metrics as _MET
from vibrissa.model import parameters as P
from vibrissa.trajectory import SimulationError, Trajectory

try:
    from vibrissa import _core
except ImportError as exc:  # pragma: no cover - only without a built extension
    _core = None
    _CORE_ERROR = exc

#: Exit hysteresis (rad) used when none is given; see :func:`simulate`.
DEFAULT_HYSTERESIS: float = 1e-10
#: Step attempts allowed per run.
DEFAULT_MAX_STEPS: int = 10_000_000
#: Events (entries, exits, decay starts, exponent switches) allowed per run.
DEFAULT_MAX_EVENTS: int = 1_000_000
#: A run stops when |k| exceeds this (N m/rad).
DEFAULT_K_MAX: float = 1e12


def _need_core():
    if _core is None:
        raise ImportError(
            "vibrissa._core is not built; run `python setup.py build_ext --inplace`") from _CORE_ERROR
    return _core


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def _check_options(rtol, atol, hysteresis, max_steps, k_max, max_events) -> dict[str, Any]:
    rtol = _real("rtol", rtol)
    if not (10 * np.finfo(float).eps <= rtol < 1.0):
        raise ValueError(f"rtol must lie in [{10 * np.finfo(float).eps:.3g}, 1), got {rtol!r}")
    atol = _real("atol", atol)
    if not (math.isfinite(atol) and atol > 0.0):
        raise ValueError(f"atol must be finite and > 0, got {atol!r}")
    hysteresis = DEFAULT_HYSTERESIS if hysteresis is None else _real("hysteresis", hysteresis)
    if not (math.isfinite(hysteresis) and hysteresis >= 0.0):
        raise ValueError(f"hysteresis must be finite and >= 0 (rad), got {hysteresis!r}")
    k_max = _real("k_max", k_max)
    if not k_max > 0.0:
        raise ValueError(f"k_max must be > 0 (may be inf), got {k_max!r}")
    for name, value in (("max_steps", max_steps), ("max_events", max_events)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return {"rtol": rtol, "atol": atol, "hysteresis": hysteresis, "max_steps": int(max_steps),
            "k_max": k_max, "max_events": int(max_events)}


def _check_transient(transient) -> float:
    transient = _real("transient", transient)
    if not (math.isfinite(transient) and transient >= 0.0):
        raise ValueError(f"transient must be finite and >= 0 s, got {transient!r}")
    return transient


def _check_t_eval(t_eval, t_end: float) -> np.ndarray | None:
    if t_eval is None:
        return None
    try:
        arr = np.array(t_eval, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("t_eval must be None or a 1-D sequence of times (s)") from None
    if arr.ndim != 1:
        raise ValueError(f"t_eval must be 1-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("t_eval must be finite")
    if arr.size and (arr[0] < 0.0 or arr[-1] > t_end or np.any(np.diff(arr) < 0.0)):
        if np.any(np.diff(arr) < 0.0):
            raise ValueError("t_eval must be sorted (non-decreasing)")
        raise ValueError(f"t_eval must lie in [0, t_end] = [0, {t_end!r}] s, "
                         f"got [{arr.min()!r}, {arr.max()!r}]")
    return np.ascontiguousarray(arr)


def _scenario_arrays(scenario) -> tuple[np.ndarray, int, np.ndarray, float]:
    try:
        p = np.ascontiguousarray(scenario.to_vector(), dtype=float)
        code = int(scenario.adaptor_code)
        x0 = np.array([scenario.phi0, scenario.dphi0, scenario.k0], dtype=float)
        t_end = float(scenario.t_end)
    except AttributeError as exc:
        raise ValueError(f"scenario must be a vibrissa.Scenario, got {type(scenario).__name__} "
                         f"({exc})") from None
    if p.shape != (P.NP,):
        raise ValueError(f"scenario.to_vector() must have length {P.NP}, got shape {p.shape}")
    return p, code, x0, t_end


def _metrics_of(rec: dict) -> dict[str, float] | None:
    """The run metrics of one record (observer metrics and counters), or None."""
    if "metrics" not in rec:
        return None
    observed = np.frombuffer(rec["metrics"], dtype=float)
    values = dict(zip((m.name for m in _MET.OBSERVED), observed.tolist()))
    out = {}
    for m in _MET.METRICS:
        v = values[m.name] if m.kind != "counter" else rec["stats"][m.counter]
        out[m.name] = int(v) if m.kind in ("counter", "event_count") else v
    if rec["status"] != 0:
        out.update({m.name: math.nan for m in _MET.METRICS if m.physical})
    return out


def _wrap(scenario, rec: dict, t_eval: np.ndarray | None, options: dict) -> Trajectory:
    t = np.frombuffer(rec["t"], dtype=float).copy() if rec["t"] is not None else t_eval.copy()
    x = np.frombuffer(rec["x"], dtype=float).reshape(-1, P.NX)
    y = np.frombuffer(rec["y"], dtype=float).reshape(-1, len(_A.OUTPUTS))
    if x.shape[0] != t.shape[0]:  # no rows recorded (allocation failure)
        x = np.full((t.shape[0], P.NX), np.nan)
        y = np.full((t.shape[0], len(_A.OUTPUTS)), np.nan)
    times = {ev.record: np.frombuffer(rec[ev.record], dtype=float).copy() for ev in _A.EVENTS}
    columns = {s.name: x[:, i].copy() for i, s in enumerate(_A.STATE)}
    columns.update({s.name: y[:, i].copy() for i, s in enumerate(_A.OUTPUTS)})
    modes = tuple(P.MODES[i] for i in np.frombuffer(rec["mode_seq"], dtype=np.intc))
    return Trajectory(
        t=t, **columns, status=rec["status_name"], stats=dict(rec["stats"]),
        scenario=scenario, options=dict(options), message=rec["message"], **times,
        mode_times=np.frombuffer(rec["mode_t"], dtype=float).copy(), modes=modes,
        metrics=_metrics_of(rec))


def _failure(traj: Trajectory, rec: dict) -> SimulationError:
    return SimulationError(rec["message"], t=rec["t_stop"],
                           state=np.frombuffer(rec["x_stop"], dtype=float),
                           reason=rec["status_name"], trajectory=traj)


def simulate_many(scenarios: Sequence[Any], t_eval=None, rtol: float = 1e-6, atol: float = 1e-9, *,
                  hysteresis: float | None = None, max_steps: int = DEFAULT_MAX_STEPS,
                  k_max: float = DEFAULT_K_MAX, max_events: int = DEFAULT_MAX_EVENTS,
                  workers: int | None = None, metrics: bool = False,
                  transient: float = _MET.T_TRANSIENT) -> list[Trajectory | SimulationError]:
    """Simulate many scenarios in one call into the extension, on ``workers`` threads.

    Options as for :func:`simulate`; ``t_eval`` is shared and must lie inside every
    scenario's horizon (``t_eval=[]`` keeps no trajectory, only events and stats).
    Returns, in order, a :class:`Trajectory` for each finished point and a
    :class:`SimulationError` (not raised; its ``trajectory`` holds the partial result)
    for each point that stopped early. Results do not depend on ``workers``.
    """
    core = _need_core()
    options = _check_options(rtol, atol, hysteresis, max_steps, k_max, max_events)
    scenarios = list(scenarios)
    if workers is None:
        from vibrissa.sweep_backend import default_workers

        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    n = len(scenarios)
    params = np.zeros((n, P.NP))
    codes = np.zeros(n, dtype=np.int32)
    x0 = np.zeros((n, P.NX))
    t_end = np.zeros(n)
    for i, sc in enumerate(scenarios):
        params[i], codes[i], x0[i], t_end[i] = _scenario_arrays(sc)
    tev = _check_t_eval(t_eval, float(t_end.min()) if n else math.inf)
    records = core.simulate_batch(params, codes, x0, t_end, tev, options["rtol"], options["atol"],
                                  options["hysteresis"], options["max_steps"], options["k_max"],
                                  options["max_events"], int(workers),
                                  transient=_check_transient(transient) if metrics else None)
    out: list[Trajectory | SimulationError] = []
    for sc, rec in zip(scenarios, records):
        traj = _wrap(sc, rec, tev, options)
        out.append(traj if rec["status"] == 0 else _failure(traj, rec))
    return out


def simulate(scenario, t_eval=None, rtol: float = 1e-6, atol: float = 1e-9, *,
             hysteresis: float | None = DEFAULT_HYSTERESIS, max_steps: int = DEFAULT_MAX_STEPS,
             k_max: float = DEFAULT_K_MAX, max_events: int = DEFAULT_MAX_EVENTS,
             metrics: bool = False, transient: float = _MET.T_TRANSIENT) -> Trajectory:
    """Integrate one :class:`vibrissa.Scenario` on [0, t_end].

    Parameters
    ----------
    t_eval
        None: return the accepted step points, every event point included (where the
        step was cut). Otherwise sorted times in [0, t_end] (s), filled from the dense
        output (the collocation polynomial of the step containing each time; in a step
        cut at an event, that of the cut step). The stepping does not depend on t_eval.
    rtol, atol
        Tolerances of the Radau IIA error control (mixed norm, atol for every state
        component in its own unit). The global error comes out near rtol.
    hysteresis
        Exit hysteresis h >= 0 (rad): inside the tube, an exit is recognised once
        |e| - lam reaches h. Default 1e-10 rad, chosen by measurement
        (``python benchmarks/hysteresis.py``; passive dual, 40 s, rtol 1e-6): the
        square-root law keeps the error in a quasi-steady sliding state just outside
        the tube. With h above that offset every exit overshoots back in and the loop
        chatters (h = 1e-7: ~54 000 entries, ~3 s); at or below it the sliding is one
        excursion (h = 1e-10: 559 entries, ~0.05 s). k(40 s) and max k agree between
        h = 1e-8, 1e-10 and 0 to ~1e-4 relative; the results converge as h -> 0
        (tests/test_hysteresis.py). h = 0 is the paper's adaptor exactly but produces
        numerically induced exit/entry pairs. See docs/hybrid.md.
    max_steps, k_max, max_events
        Limits: step attempts, |k| (N m/rad), number of events.
    metrics
        Also compute the run metrics of ``docs/metrics.md`` during the integration
        (``Trajectory.metrics``; the same code and numbers as :func:`vibrissa.sweep`);
        ``transient`` (s) starts their after-transient window.

    Returns
    -------
    Trajectory

    Raises
    ------
    SimulationError
        The run stopped early (step size below the floor, non-finite state, |k| over
        k_max, too many steps or events); it carries ``t``, ``state``, ``reason`` and the
        partial ``trajectory``.
    ValueError
        An invalid option (named in the message).
    """
    p, code, x0, t_end = _scenario_arrays(scenario)
    options = _check_options(rtol, atol, hysteresis, max_steps, k_max, max_events)
    tev = _check_t_eval(t_eval, t_end)
    core = _need_core()
    rec = core.simulate_batch(p[None, :], np.array([code], dtype=np.int32), x0[None, :],
                              np.array([t_end]), tev, options["rtol"], options["atol"],
                              options["hysteresis"], options["max_steps"], options["k_max"],
                              options["max_events"], 1,
                              transient=_check_transient(transient) if metrics else None)[0]
    traj = _wrap(scenario, rec, tev, options)
    if rec["status"] != 0:
        raise _failure(traj, rec)
    return traj
