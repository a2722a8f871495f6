"""Simulate the closed loop through the compiled extension ``vibrissa._core``.

The extension integrates the hybrid automaton of ``docs/hybrid.md`` with a Radau IIA
method of order 5 (csrc/radau5.c) and locates every switching event on the step's
dense output (csrc/hybrid.c). This module packs scenarios into the extension's arrays,
passes it the values of a :class:`~vibrissa.options.SolverOptions` and wraps its results
as :class:`~vibrissa.trajectory.Trajectory`.
"""
from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from vibrissa.model import automaton as _A
from vibrissa.model import metrics as _MET
from vibrissa.model import parameters as P
from vibrissa.options import (SolverOptions, as_flag, as_real, check_transient, check_workers,
                              resolve_options, show, takes_solver_options)
from vibrissa.scenario import Scenario
from vibrissa._background import cancellable
from vibrissa.trajectory import SimulationError, SimulationInterrupted, Trajectory

if TYPE_CHECKING:  # pragma: no cover - annotations only
    from numpy.typing import ArrayLike

try:
    from vibrissa import _core
except ImportError as exc:  # pragma: no cover - only without a built extension
    _core = None
    _CORE_ERROR = exc


def _need_core(plant: str = "rod"):
    """The extension module of ``plant`` (a plant name; default the rod's ``_core``)."""
    if _core is None:
        raise ImportError(
            "vibrissa._core is not built; run `python setup.py build_ext --inplace`") from _CORE_ERROR
    if plant == "rod":
        return _core
    from vibrissa.runtime_build import core_for

    return core_for(plant)


_CLASS2: dict[tuple, "object"] = {}
_SIZE_OK: set[str] = set()  # plant names whose state the integrator holds


def check_plant(scenario: Scenario) -> None:
    """Refuse a scenario whose plant is not of class (2) at its parameter values
    (ValueError naming the failed conditions), unless ``allow_not_class2`` is set. The
    verdict is cached per plant and parameter values. A plant with more states than the
    integrator holds is refused first (its symbolic check would only take long)."""
    if scenario.plant == "rod":
        return
    if scenario.plant not in _SIZE_OK:
        from vibrissa.runtime_build import check_state_size

        check_state_size(scenario.plant, scenario.layout)
        _SIZE_OK.add(scenario.plant)
    if scenario.allow_not_class2:
        return
    values = scenario.plant_values
    key = (scenario.plant, tuple(sorted(values.items())))
    report = _CLASS2.get(key)
    if report is None:
        report = _CLASS2[key] = scenario.plant_model.check(values)
    if report.failed:
        raise ValueError(f"Scenario.plant {scenario.plant!r} is not of class (2) at these parameters: "
                         + "; ".join(report.failed)
                         + " (set Scenario.allow_not_class2=True to simulate it anyway)")


def core_options(options: SolverOptions) -> tuple[float, float, float, int, float, int]:
    """The options in the order ``_core.simulate_batch`` takes them after ``t_eval``:
    rtol, atol, hysteresis, max_steps, k_max, max_events."""
    return (options.rtol, options.atol, options.hysteresis, options.max_steps, options.k_max,
            options.max_events)


def core_keywords(options: SolverOptions) -> dict[str, int]:
    """The options ``_core.simulate_batch`` takes as keywords: ``chart``, the chart code
    of ``coordinates`` (-1: each automaton's own), ``events_off``, the bits of the
    event codes whose run option (:attr:`vibrissa.model.automaton.Event.option`) is off,
    ``floors``, 0 where the charts' rate floors are off (their run option
    :data:`vibrissa.model.charts.RATE_FLOOR_OPTION`), and ``stages``, the Radau IIA stage
    count of ``method``."""
    from .model.charts import CHART_INDEX, RATE_FLOOR_OPTION
    from .options import METHODS

    off = sum(1 << _A.EVENT_INDEX[ev.name] for ev in _A.EVENTS if ev.option and getattr(options, ev.option) == "off")
    return {"chart": -1 if options.coordinates == "auto" else CHART_INDEX[options.coordinates],
            "events_off": off, "floors": int(getattr(options, RATE_FLOOR_OPTION) != "off"),
            "stages": METHODS[options.method]}


def _check_t_eval(t_eval, t_end: float) -> np.ndarray | None:
    """``t_eval`` as a C-contiguous float64 array (or None), or a ValueError naming the rule.

    It must be None or a 1-D sequence or array of real numbers (s): sorted, finite, inside
    [0, t_end]. Refused: scalars, strings (also numeric ones) and bools, complex values
    (even with a zero imaginary part), masked arrays (the masked times would be
    integrated regardless), nested or ragged sequences, ints beyond the float range.
    """
    if t_eval is None:
        return None
    rule = "t_eval must be None or a 1-D sequence of real times (s)"
    if isinstance(t_eval, np.ma.MaskedArray):
        raise ValueError(f"{rule}, got a masked array (pass t_eval.compressed() for the unmasked times)")
    if isinstance(t_eval, (str, bytes, bytearray, Mapping, set, frozenset, Iterator)):
        # an iterator (a generator) would be read once and numpy makes a 0-d object of it
        raise ValueError(f"{rule}, got {show(t_eval)}"
                         + (" (pass list(...) or an array)" if isinstance(t_eval, Iterator) else ""))
    try:
        raw = np.asarray(t_eval)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged nesting
        raise ValueError(f"{rule}: {exc}") from None
    if raw.ndim != 1:
        raise ValueError(f"t_eval must be 1-D, got shape {raw.shape}")
    kind = raw.dtype.kind
    if kind == "O":  # e.g. ints beyond int64: each element as a number, by the one rule
        try:
            arr = np.array([as_real(f"t_eval[{i}]", v) for i, v in enumerate(raw)], dtype=float)
        except ValueError as exc:
            raise ValueError(f"{rule}: {exc}") from None
    elif kind in "iuf":
        arr = raw.astype(float)
    else:
        what = {"b": "bools", "c": "complex numbers", "U": "strings", "S": "bytes"}.get(kind, str(raw.dtype))
        raise ValueError(f"{rule}, got an array of {what}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("t_eval must be finite")
    if arr.size and np.any(np.diff(arr) < 0.0):
        raise ValueError("t_eval must be sorted (non-decreasing)")
    if arr.size and (arr[0] < 0.0 or arr[-1] > t_end):
        raise ValueError(f"t_eval must lie in [0, t_end] = [0, {t_end!r}] s, "
                         f"got values from {float(arr.min())!r} to {float(arr.max())!r} s")
    return np.ascontiguousarray(arr)


def check_coordinates(scenario: Scenario, options: SolverOptions) -> None:
    """Refuse ``options.coordinates`` naming a chart that the scenario's plant has not
    (a plant whose output is not one of its coordinates has only the physical chart):
    a ValueError naming ``coordinates`` and the charts there are."""
    if options.coordinates == "auto":
        return
    from .model.charts import chart, charts_of

    have = charts_of(scenario.layout)
    if chart(options.coordinates) not in have:
        raise ValueError(f"coordinates={options.coordinates!r}: plant {scenario.plant!r} has no "
                         f"{options.coordinates} chart (its output is not one of its coordinates); "
                         f"use 'auto' or one of {', '.join(repr(c.name) for c in have)}")


def _scenario_arrays(scenario) -> tuple[np.ndarray, int, np.ndarray, float]:
    if not isinstance(scenario, Scenario):
        hint = " (Scenario.from_dict makes one from a dict)" if isinstance(scenario, Mapping) else ""
        raise ValueError(f"scenario must be a vibrissa.Scenario, got {type(scenario).__name__}{hint}")
    check_plant(scenario)
    p = np.ascontiguousarray(scenario.to_vector(), dtype=float)
    x0 = np.ascontiguousarray(scenario.x0, dtype=float)
    return p, scenario.adaptor_code, x0, float(scenario.t_end)


def _scenario_list(scenarios: Any) -> list[Scenario]:
    if isinstance(scenarios, Scenario):
        raise TypeError("simulate_many() takes a sequence of scenarios, got one Scenario "
                        "(pass [scenario], or use simulate())")
    if isinstance(scenarios, (str, bytes, Mapping)) or not isinstance(scenarios, Iterable):
        raise TypeError(f"simulate_many() scenarios must be a sequence of vibrissa.Scenario, "
                        f"got {show(scenarios)}")
    out = list(scenarios)
    for i, sc in enumerate(out):
        if not isinstance(sc, Scenario):
            raise ValueError(f"scenarios[{i}] must be a vibrissa.Scenario, got {type(sc).__name__}")
    return out


def batch_arrays(scenarios: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The extension's inputs for ``scenarios`` (all of one plant): parameter vectors
    (N x NP), adaptor codes (N,), initial states (N x NX) and stop times (N,)."""
    n = len(scenarios)
    lay = scenarios[0].layout if n else P.ROD
    if any(sc.plant != scenarios[0].plant for sc in scenarios):
        raise ValueError("batch_arrays needs scenarios of one plant (group them by Scenario.plant)")
    params = np.zeros((n, lay.np))
    codes = np.zeros(n, dtype=np.int32)
    x0 = np.zeros((n, lay.nx))
    t_end = np.zeros(n)
    for i, sc in enumerate(scenarios):
        params[i], codes[i], x0[i], t_end[i] = _scenario_arrays(sc)
    return params, codes, x0, t_end


def metrics_of(rec: dict) -> dict[str, float] | None:
    """The run metrics of one extension record, in the order of
    :data:`vibrissa.model.metrics.METRICS` (observer metrics and solver counters; the
    physical ones NaN for a run that stopped early), or None if none were asked for."""
    if "metrics" not in rec:
        return None
    observed = dict(zip((m.name for m in _MET.OBSERVED), np.frombuffer(rec["metrics"], dtype=float).tolist()))
    out = {}
    for m in _MET.METRICS:
        v = observed[m.name] if m.kind != "counter" else rec["stats"][m.counter]
        out[m.name] = int(v) if m.kind in ("counter", "event_count") else v
    if rec["status"] != 0:
        out.update({m.name: math.nan for m in _MET.METRICS if m.physical})
    return out


def _wrap(scenario, rec: dict, t_eval: np.ndarray | None, options: SolverOptions) -> Trajectory:
    t = np.frombuffer(rec["t"], dtype=float).copy() if rec["t"] is not None else t_eval.copy()
    lay = scenario.layout
    x = np.frombuffer(rec["x"], dtype=float).reshape(-1, lay.nx)
    y = np.frombuffer(rec["y"], dtype=float).reshape(-1, len(_A.OUTPUTS))
    if x.shape[0] != t.shape[0]:  # no rows recorded (allocation failure)
        x = np.full((t.shape[0], lay.nx), np.nan)
        y = np.full((t.shape[0], len(_A.OUTPUTS)), np.nan)
    times = {ev.record: np.frombuffer(rec[ev.record], dtype=float).copy() for ev in _A.EVENTS}
    j = lay.output_coordinate if lay.output_coordinate is not None else 0
    # phi, dphi: the output coordinate (the rod's angle, a chain's base angle) and its rate
    columns = {"phi": x[:, j].copy(), "dphi": x[:, lay.n + j].copy(), "k": x[:, lay.gain_index].copy()}
    columns.update({s.name: y[:, i].copy() for i, s in enumerate(_A.OUTPUTS)})
    columns["q"] = x[:, :lay.n].copy()
    columns["dq"] = x[:, lay.n:2 * lay.n].copy()
    modes = tuple(P.MODES[i] for i in np.frombuffer(rec["mode_seq"], dtype=np.intc))
    return Trajectory(
        t=t, **columns, status=rec["status_name"], stats=dict(rec["stats"]),
        scenario=scenario, options=options.to_dict(), message=rec["message"], **times,
        mode_times=np.frombuffer(rec["mode_t"], dtype=float).copy(), modes=modes,
        metrics=metrics_of(rec), t_stop=float(rec["t_stop"]))


def _failure(traj: Trajectory, rec: dict) -> SimulationError:
    return SimulationError(rec["message"], t=rec["t_stop"],
                           state=np.frombuffer(rec["x_stop"], dtype=float),
                           reason=rec["status_name"], trajectory=traj)


@takes_solver_options
def simulate_many(scenarios: Sequence[Any], t_eval: ArrayLike | None = None,
                  options: SolverOptions | None = None, *,
                  workers: int | None = None, metrics: bool = False,
                  transient: float = _MET.T_TRANSIENT,
                  **option_overrides: Any) -> list[Trajectory | SimulationError]:
    """Simulate many scenarios in one call into the extension, on ``workers`` threads.

    Options as for :func:`simulate` (a :class:`~vibrissa.options.SolverOptions` and/or its
    fields as keywords, ``metrics`` and ``transient``); ``workers`` (default: all available cores) does not change any
    result. ``t_eval`` is shared and must lie inside every scenario's horizon
    (``t_eval=[]`` keeps no trajectory, only events and stats).
    Returns, in order, a :class:`Trajectory` for each finished point and a
    :class:`SimulationError` (not raised; its ``trajectory`` holds the partial result)
    for each point that stopped early. A Ctrl-C stops every run after its current step
    and raises :class:`~vibrissa.trajectory.SimulationInterrupted` holding these results.
    """
    options = resolve_options(options, option_overrides, "simulate_many")
    workers = check_workers(workers)
    metrics = as_flag("metrics", metrics)
    transient = check_transient(transient)
    scenarios = _scenario_list(scenarios)
    n = len(scenarios)
    tev = _check_t_eval(t_eval, min((sc.t_end for sc in scenarios), default=math.inf))
    out: list[Trajectory | SimulationError | None] = [None] * n
    # every group's inputs checked (class (2), size) and its extension loaded (compiled)
    # before any run: a refusal must not come after other groups were integrated
    batches = []
    for plant, idx in _by_plant(scenarios).items():
        group = [scenarios[i] for i in idx]
        arrays = batch_arrays(group)
        check_coordinates(group[0], options)
        batches.append((idx, group, arrays, _need_core(plant)))
    for idx, group, (params, codes, x0, t_end), core in batches:
        records, interrupted = cancellable(lambda cancel, sigint: core.simulate_batch(
            params, codes, x0, t_end, tev, *core_options(options), workers,
            transient=transient if metrics else None, cancel=cancel, sigint=sigint, **core_keywords(options)))
        for i, sc, rec in zip(idx, group, records):
            traj = _wrap(sc, rec, tev, options)
            out[i] = traj if rec["status"] == 0 else _failure(traj, rec)
        if interrupted:
            for i in range(n):  # the plants' groups not started
                if out[i] is None:
                    out[i] = SimulationError("interrupted before it started", t=0.0, state=scenarios[i].x0,
                                             reason="interrupted")
            finished = sum(isinstance(r, Trajectory) for r in out)
            raise SimulationInterrupted(f"simulate_many interrupted: {finished} of {n} runs finished; "
                                        "every result is in .results", results=out)
    return out


def _by_plant(scenarios: Sequence[Scenario]) -> dict[str, list[int]]:
    """Indices of the scenarios per plant, in first-appearance order."""
    groups: dict[str, list[int]] = {}
    for i, sc in enumerate(scenarios):
        groups.setdefault(sc.plant, []).append(i)
    return groups


def _positional_tolerances(options: Any, tolerances: tuple, overrides: dict[str, Any]
                           ) -> tuple[SolverOptions | None, dict[str, Any]]:
    """``simulate(sc, t_eval, rtol, atol)``: numbers in the places of ``options`` and after it
    are rtol and atol (the signature before SolverOptions existed)."""
    if not isinstance(options, (numbers.Real, np.ndarray, np.generic)):
        if tolerances:
            raise TypeError("simulate() takes positional tolerances only as (scenario, t_eval, rtol"
                            "[, atol]); pass them as keywords together with options=")
        return options, overrides  # a SolverOptions, None, or refused by resolve_options
    positional = (options, *tolerances)
    if len(positional) > 2:
        raise TypeError(f"simulate() takes at most 2 positional tolerances (rtol, atol) after "
                        f"t_eval, got {len(positional)}")
    merged = dict(overrides)
    for name, value in zip(("rtol", "atol"), positional):
        if name in merged:
            raise TypeError(f"simulate() got multiple values for {name!r}")
        merged[name] = value
    return None, merged


@takes_solver_options
def simulate(scenario: Scenario, t_eval: ArrayLike | None = None, options: SolverOptions | None = None,
             *tolerances: float,
             metrics: bool = False, transient: float = _MET.T_TRANSIENT,
             **option_overrides: Any) -> Trajectory:
    """Integrate one :class:`vibrissa.Scenario` on [0, t_end].

    Parameters
    ----------
    t_eval
        None: return the accepted step points, every event point included (where the
        step was cut). Otherwise sorted times in [0, t_end] (s), filled from the dense
        output (the collocation polynomial of the step containing each time; in a step
        cut at an event, that of the cut step). The stepping does not depend on t_eval.
    options
        A :class:`vibrissa.SolverOptions` (default ``SolverOptions()``). For compatibility,
        ``simulate(scenario, t_eval, rtol, atol)`` with numbers in these places still works.
    **option_overrides
        Fields of :class:`~vibrissa.options.SolverOptions` as keywords, applied on top of
        ``options``; any other keyword is a TypeError. They are (the default ``hysteresis``
        is a resolution floor chosen by measurement, ``python benchmarks/hysteresis.py
        MODE``: docs/hybrid.md, "Exit hysteresis"):
    {solver_options}
    metrics
        Also compute the run metrics of ``docs/metrics.md`` during the integration
        (``Trajectory.metrics``: the same code, hence the same numbers, as
        :func:`vibrissa.sweep`); ``transient`` (s) starts their after-transient window.

    Returns
    -------
    Trajectory
        Its ``options`` are ``SolverOptions.to_dict()`` of the options used.

    Raises
    ------
    SimulationError
        The run stopped early (step size below the floor, non-finite state, |k| over
        k_max, too many steps or events); it carries ``t``, ``state``, ``reason`` and the
        partial ``trajectory``.
    SimulationInterrupted
        A Ctrl-C (a KeyboardInterrupt): the run stopped after its current step; the
        trajectory up to there is its ``trajectory``.
    ValueError
        An invalid option (named in the message).
    TypeError
        An unknown keyword (named in the message).
    """
    options, option_overrides = _positional_tolerances(options, tolerances, option_overrides)
    options = resolve_options(options, option_overrides, "simulate")
    metrics = as_flag("metrics", metrics)
    transient = check_transient(transient)
    p, code, x0, t_end = _scenario_arrays(scenario)
    check_coordinates(scenario, options)
    tev = _check_t_eval(t_eval, t_end)
    core = _need_core(scenario.plant)
    records, interrupted = cancellable(lambda cancel, sigint: core.simulate_batch(
        p[None, :], np.array([code], dtype=np.int32), x0[None, :], np.array([t_end]), tev,
        *core_options(options), 1, transient=transient if metrics else None, cancel=cancel,
        sigint=sigint, **core_keywords(options)))
    rec = records[0]
    traj = _wrap(scenario, rec, tev, options)
    if interrupted:  # the Ctrl-C goes on, with the run (finished if it ended meanwhile)
        what = rec["message"] if rec["status_name"] == "interrupted" else "interrupted as it ended"
        raise SimulationInterrupted(f"simulation {what}; the trajectory is in .trajectory", trajectory=traj)
    if rec["status"] != 0:
        raise _failure(traj, rec)
    return traj
