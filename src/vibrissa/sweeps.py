"""Parameter sweeps: many closed-loop runs reduced to the metrics of ``docs/metrics.md``.

:func:`sweep` evaluates a full grid over Scenario fields (plus the paper ``mode`` and a
``noise_seed`` axis) and returns an :class:`xarray.Dataset` with one dimension per swept
field; :func:`sweep_points` does the same for an arbitrary list of scenarios along a
``point`` dimension. The points are integrated by :func:`vibrissa.sweep_backend.evaluate`,
which runs a chunk of points on C threads and keeps no trajectories.

Determinism: the points are evaluated in flat (C, row-major) grid order, chunk by chunk;
every result is put back at its point's index. The backend's results do not depend on the
worker count or on how a batch is split, so the Dataset is bitwise the same for every
``workers`` and ``chunk``, and a resumed sweep equals an uninterrupted one.

Persistence: with ``out=`` every finished chunk is stored at once (see
:mod:`vibrissa.sweep_store`), so an interruption loses at most the chunk being computed
(nothing at all on Ctrl-C, see :func:`sweep`); ``resume=True`` computes only what is missing.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from vibrissa import sweep_backend
from vibrissa.model import metrics as _MET
from vibrissa.model.parameters import UNITS
from vibrissa.noise import Noise
from vibrissa.scenario import PAPER_MODES, Scenario, scenario_fields
from vibrissa import sweep_store

__all__ = ["sweep", "sweep_points", "grid_scenarios", "SweepExistsError", "METRIC_INFO"]

#: Axes that are not Scenario fields: the paper mode (sets ref_amp and ref_freq from
#: ``PAPER_MODES``) and the seed of ``Noise.smooth`` (with the ``noise=`` keyword).
SPECIAL_AXES = ("mode", "noise_seed")

#: (units, description) of each metric column, written as variable attributes.
METRIC_INFO: dict[str, tuple[str, str]] = {m.name: (m.units, m.long_name) for m in _MET.METRICS}

_EXTRA_UNITS = {"phi0": "rad", "dphi0": "rad/s", "k0": "N m/rad", "t_end": "s"}

ProgressCallback = Callable[[int, int], None]


class SweepExistsError(FileExistsError):
    """The sweep output (or an interrupted sweep's parts) exists and may not be replaced."""


# ----------------------------------------------------------------------------- options
def _check_options(rtol: float, atol: float, hysteresis: float | None, transient: float,
                   max_steps: int | None = None, k_max: float | None = None,
                   max_events: int | None = None) -> dict[str, Any]:
    def real(name: str, value: Any, positive: bool, allow_inf: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a real number, got {value!r}")
        value = float(value)
        bad = (math.isnan(value) or (math.isinf(value) and not allow_inf)
               or (value <= 0 if positive else value < 0))
        if bad:
            raise ValueError(f"{name} must be {'finite and ' if not allow_inf else ''}"
                             f"{'> 0' if positive else '>= 0'}, got {value!r}")
        return value

    options = {
        "rtol": real("rtol", rtol, True),
        "atol": real("atol", atol, True),
        "hysteresis": None if hysteresis is None else real("hysteresis", hysteresis, False),
        "transient": real("transient", transient, False),
    }
    # Run limits: only passed on when given, so the backend's defaults apply otherwise.
    if max_steps is not None:
        options["max_steps"] = _check_count("max_steps", max_steps)
    if k_max is not None:
        options["k_max"] = real("k_max", k_max, True, allow_inf=True)
    if max_events is not None:
        options["max_events"] = _check_count("max_events", max_events)
    return options


def _check_count(name: str, value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _as_scenario(obj: Any, what: str) -> Scenario:
    if isinstance(obj, Scenario):
        return obj
    if isinstance(obj, Mapping):
        try:
            return Scenario.from_dict(obj)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{what}: {exc}") from None
    raise ValueError(f"{what} must be a Scenario (or a mapping of its fields), got {type(obj).__name__}")


# ----------------------------------------------------------------------------- axes
def _axis_list(name: str, values: Any) -> list[Any]:
    if isinstance(values, np.ndarray):
        if values.ndim != 1:
            raise ValueError(f"sweep axis {name!r} must be a 1-D list of values, got an array "
                             f"of shape {values.shape}")
        values = values.tolist()
    elif isinstance(values, range):
        values = list(values)
    elif isinstance(values, (list, tuple)):
        values = [v.item() if isinstance(v, np.generic) else v for v in values]
    else:
        raise ValueError(f"sweep axis {name!r} must be a list of values, got {values!r}")
    if not values:
        raise ValueError(f"sweep axis {name!r} is empty")
    return list(values)


def _noise_options(noise: Mapping[str, Any] | None) -> dict[str, Any] | None:
    if noise is None:
        return None
    if not isinstance(noise, Mapping):
        raise ValueError(f"noise must be dict(bound=..., band=(lo, hi), count=...), got {noise!r}")
    keys = {"bound", "band", "count"}
    unknown = sorted(set(noise) - keys)
    if unknown:
        raise ValueError(f"noise has no option {unknown[0]!r} (expected bound, band, count)")
    absent = sorted(keys - set(noise))
    if absent:
        raise ValueError(f"noise needs {absent[0]!r} (noise=dict(bound=..., band=(lo, hi), count=...))")
    try:
        band = [float(v) for v in noise["band"]]
    except (TypeError, ValueError):
        raise ValueError(f"noise band must be (omega_lo, omega_hi) rad/s, got {noise['band']!r}") from None
    if len(band) != 2:
        raise ValueError(f"noise band must be (omega_lo, omega_hi) rad/s, got {noise['band']!r}")
    opts = {"bound": noise["bound"], "band": band, "count": noise["count"]}
    if isinstance(opts["bound"], bool) or not isinstance(opts["bound"], (int, float, np.integer, np.floating)):
        raise ValueError(f"noise bound must be a real number (rad), got {opts['bound']!r}")
    opts["bound"] = float(opts["bound"])
    if isinstance(opts["count"], np.integer):
        opts["count"] = int(opts["count"])
    Noise.smooth(opts["bound"], tuple(band), opts["count"], seed=0)  # validates, names the rule
    return opts


def _axis_changes(base: Scenario, name: str, values: list[Any],
                  noise: dict[str, Any] | None) -> tuple[list[Any], list[dict[str, Any]]]:
    """Normalised coordinate values of one axis and the Scenario changes of each value."""
    coords: list[Any] = []
    changes: list[dict[str, Any]] = []
    for v in values:
        if name == "mode":
            if not isinstance(v, str) or v not in PAPER_MODES:
                raise ValueError(f"sweep axis 'mode': value {v!r} is not one of {', '.join(PAPER_MODES)}")
            ref_amp, ref_freq = PAPER_MODES[v]
            change = {"ref_amp": ref_amp, "ref_freq": ref_freq}
        elif name == "noise_seed":
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"sweep axis 'noise_seed': value {v!r} must be an integer >= 0")
            assert noise is not None
            change = {"noise": Noise.smooth(noise["bound"], tuple(noise["band"]), noise["count"], seed=v)}
        else:
            change = {name: v}
        try:
            s = base.replace(**change)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"sweep axis {name!r}: value {v!r} is invalid: {exc}") from None
        if name not in SPECIAL_AXES:
            v = getattr(s, name)  # numbers as float, as the Scenario stores them
        if v in coords:
            raise ValueError(f"sweep axis {name!r} repeats the value {v!r}")
        coords.append(v)
        changes.append(change)
    return coords, changes


def _check_axes(base: Scenario, axes: Mapping[str, Any], noise: Mapping[str, Any] | None
                ) -> tuple[list[tuple[str, list[Any]]], list[list[dict[str, Any]]], dict | None]:
    known = set(scenario_fields())
    for name in axes:
        if name not in known and name not in SPECIAL_AXES:
            raise ValueError(f"sweep axis {name!r} is not a Scenario field "
                             f"(fields: {', '.join(sorted(known - {'noise'}))}; also mode, noise_seed)")
    if "mode" in axes:
        for clash in ("ref_amp", "ref_freq"):
            if clash in axes:
                raise ValueError(f"sweep axes 'mode' and {clash!r} both set {clash}; sweep only one")
    opts = _noise_options(noise)
    if "noise_seed" in axes and opts is None:
        raise ValueError("sweep axis 'noise_seed' needs noise=dict(bound=..., band=(lo, hi), count=...)")
    if opts is not None and "noise_seed" not in axes:
        raise ValueError("noise= gives the noise of a 'noise_seed' axis; add noise_seed=[...] "
                         "(or set the base scenario's noise for a fixed noise)")
    order, changes = [], []
    for name, values in axes.items():
        coords, ch = _axis_changes(base, name, _axis_list(name, values), opts)
        order.append((name, coords))
        changes.append(ch)
    return order, changes, opts


def _describe_point(order: list[tuple[str, list[Any]]], index: tuple[int, ...]) -> str:
    return ", ".join(f"{name}={coords[i]!r}" for (name, coords), i in zip(order, index))


def grid_scenarios(base: Scenario, *, noise: Mapping[str, Any] | None = None,
                   **axes: Any) -> list[Scenario]:
    """The scenarios of the grid :func:`sweep` evaluates, in flat (row-major) order.

    Every scenario is constructed (and so validated) here; a value that fails is refused
    with a ValueError naming the axis and the value, or the grid point.
    """
    base = _as_scenario(base, "sweep base")
    order, changes, _ = _check_axes(base, axes, noise)
    return _build_grid(base, order, changes)


def _build_grid(base: Scenario, order: list[tuple[str, list[Any]]],
                changes: list[list[dict[str, Any]]]) -> list[Scenario]:
    scenarios = []
    for index in itertools.product(*(range(len(c)) for _, c in order)):
        merged: dict[str, Any] = {}
        for axis, i in enumerate(index):
            merged.update(changes[axis][i])
        try:
            scenarios.append(base.replace(**merged) if merged else base)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"sweep point {_describe_point(order, index)} is invalid: {exc}") from None
    return scenarios


# ----------------------------------------------------------------------------- running
class _DeferredInterrupt:
    """While active, a first SIGINT is remembered (``pending``) instead of raised, so that the
    chunk being computed is still saved; the sweep raises KeyboardInterrupt after saving it.
    A second SIGINT raises at once. Only installed in the main thread and over Python's
    default handler (an application's own SIGINT handler is left alone)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.pending = False
        self._old: Any = None

    def __enter__(self) -> "_DeferredInterrupt":
        if (self.enabled and threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum: int, frame: Any) -> None:
        if self.pending:
            signal.signal(signal.SIGINT, self._old)
            raise KeyboardInterrupt
        self.pending = True
        print("vibrissa sweep: interrupt received; saving the current chunk "
              "(press Ctrl-C again to stop at once)", file=sys.stderr, flush=True)

    def __exit__(self, *exc: Any) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None


def _evaluate_chunk(scenarios: Sequence[Scenario], options: dict[str, Any],
                    workers: int) -> sweep_backend.BatchResult:
    res = sweep_backend.evaluate(scenarios, workers=workers, **options)
    n, m = len(scenarios), len(sweep_backend.METRICS)
    metrics = np.asarray(res.metrics, dtype=np.float64)
    status = np.asarray(res.status)
    messages = [str(x) for x in res.messages]
    if metrics.shape != (n, m) or status.shape != (n,) or len(messages) != n:
        raise RuntimeError(f"sweep backend returned metrics {metrics.shape}, status {status.shape}, "
                           f"{len(messages)} messages for {n} points and {m} metrics")
    return sweep_backend.BatchResult(metrics=metrics, status=status.astype(np.int64), messages=messages)


class _ChunkSizer:
    """Points per backend call: the given ``chunk``, or (``None``) a size adapted to the
    measured throughput so that a chunk takes about ``target`` seconds: long enough to keep
    every worker busy and the per-call overhead small, short enough for frequent progress
    reports and a quick save on Ctrl-C. The size never changes any result."""

    def __init__(self, chunk: int | None, workers: int, target: float = 8.0):
        self.fixed = chunk
        self.current = 4 * workers
        self.lo, self.hi = 2 * workers, 4096
        self.target = target
        self._t0 = 0.0

    def size(self) -> int:
        return self.fixed or self.current

    def start(self) -> None:
        self._t0 = time.perf_counter()

    def finished(self, n: int) -> None:
        elapsed = time.perf_counter() - self._t0
        if self.fixed is None and elapsed > 0:
            want = n / elapsed * self.target
            # at most double per step, so one fast chunk cannot create a huge next one
            self.current = int(min(max(want, self.lo), 2 * self.current, self.hi))


def _identity(manifest: dict[str, Any]) -> dict[str, Any]:
    """The manifest entries that determine the results (the chunk size does not)."""
    return {k: v for k, v in manifest.items() if k != "chunk"}


def _run(scenarios: list[Scenario], manifest: dict[str, Any], build: Callable[..., Any], *,
         out: str | Path | None, resume: bool, overwrite: bool, workers: int | None,
         chunk: int | None, progress: ProgressCallback | None, options: dict[str, Any]) -> Any:
    n = len(scenarios)
    n_metrics = len(sweep_backend.METRICS)
    workers = _check_count("workers", workers) or sweep_backend.default_workers()
    chunk = _check_count("chunk", chunk)
    manifest = json.loads(json.dumps({**manifest, "chunk": chunk or "auto"}))  # JSON-normal form
    report = progress or (lambda done, total: None)
    sizer = _ChunkSizer(chunk, workers)

    def chunks(ranges: list[tuple[int, int]]):
        for a, b in ranges:
            start = a
            while start < b:
                stop = min(start + sizer.size(), b)
                sizer.start()
                yield start, stop
                sizer.finished(stop - start)
                start = stop

    if out is None:
        metrics = np.empty((n, n_metrics))
        status = np.empty(n, dtype=np.int64)
        messages = [""] * n
        done = 0
        report(done, n)
        for a, b in chunks([(0, n)]):
            res = _evaluate_chunk(scenarios[a:b], options, workers)
            metrics[a:b], status[a:b], messages[a:b] = res.metrics, res.status, res.messages
            done += b - a
            report(done, n)
        return build(metrics, status, messages, manifest)

    out = Path(out)
    sweep_store.output_format(out)
    store = sweep_store.PartsStore(out)
    if not isinstance(resume, bool) or not isinstance(overwrite, bool):
        raise ValueError("resume and overwrite must be True or False")
    if resume and overwrite:
        raise ValueError("resume=True and overwrite=True exclude each other")

    if store.exists() and not overwrite:
        if not resume:
            raise SweepExistsError(
                f"an interrupted sweep is stored in {str(store.dir)!r}; pass resume=True to complete "
                "it or overwrite=True to discard it")
        store.acquire()
        try:
            diff = sweep_store.describe_differences(_identity(store.manifest()), _identity(manifest))
            if diff:
                raise ValueError(f"refusing to resume {str(out)!r}: the stored sweep differs in "
                                 + "; ".join(diff))
            store.clean_temporaries()
        except BaseException:
            store.release()
            raise
    elif out.exists() and not overwrite:
        if not resume:
            raise SweepExistsError(f"sweep output {str(out)!r} exists; pass resume=True to reuse "
                                   "it or overwrite=True to replace it")
        ds = sweep_store.open_dataset(out)
        try:
            stored = json.loads(ds.attrs["sweep_manifest"])
        except (KeyError, ValueError):
            raise ValueError(f"{str(out)!r} is not a vibrissa sweep (no sweep_manifest attribute)") from None
        diff = sweep_store.describe_differences(_identity(stored), _identity(manifest))
        if diff:
            raise ValueError(f"refusing to resume {str(out)!r}: the stored sweep differs in "
                             + "; ".join(diff))
        report(n, n)
        return ds  # complete already
    else:
        store.create(manifest)

    try:
        todo = store.missing(n)
        done = n - sum(b - a for a, b in todo)
        report(done, n)
        with _DeferredInterrupt(enabled=True) as guard:
            for a, b in chunks(todo):
                res = _evaluate_chunk(scenarios[a:b], options, workers)
                store.write_part(a, b, res.metrics, res.status, res.messages)
                done += b - a
                report(done, n)
                if guard.pending:
                    raise KeyboardInterrupt(
                        f"sweep interrupted; {done} of {n} points are saved in {str(store.dir)!r}; "
                        "call again with resume=True to complete it")
        metrics, status, messages = store.assemble(n, n_metrics)
        ds = build(metrics, status, messages, manifest)
        sweep_store.write_dataset(ds, out)
        store.remove()
    finally:
        store.release()
    return ds


def _metric_vars(dims: tuple[str, ...], shape: tuple[int, ...], metrics: np.ndarray,
                 status: np.ndarray, messages: list[str]) -> dict[str, Any]:
    import xarray as xr

    out = {}
    for j, name in enumerate(sweep_backend.METRICS):
        units, desc = METRIC_INFO.get(name, ("", name))
        out[name] = xr.Variable(dims, metrics[:, j].reshape(shape), {"units": units, "long_name": desc})
    out["status"] = xr.Variable(dims, status.astype(np.int64).reshape(shape),
                                {"long_name": f"point status ({sweep_backend.STATUS_OK} = finished)"})
    out["message"] = xr.Variable(dims, np.array(messages, dtype=object).reshape(shape),
                                 {"long_name": "failure message ('' when finished)"})
    return out


def _common_attrs(manifest: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    return {
        "rtol": options["rtol"], "atol": options["atol"], "transient": options["transient"],
        "hysteresis": "default" if options["hysteresis"] is None else options["hysteresis"],
        "solver": json.dumps(options),
        "metrics": json.dumps(list(sweep_backend.METRICS)),
        "sweep_manifest": json.dumps(_identity(manifest), sort_keys=True),
    }


def _units(name: str) -> str:
    return UNITS.get(name, _EXTRA_UNITS.get(name, ""))


# ----------------------------------------------------------------------------- public API
def sweep(base: Scenario, *, workers: int | None = None, chunk: int | None = None,
          out: str | Path | None = None, resume: bool = False, overwrite: bool = False,
          progress: ProgressCallback | None = None, rtol: float = 1e-6, atol: float = 1e-9,
          hysteresis: float | None = None, transient: float = 5.0,
          noise: Mapping[str, Any] | None = None, max_steps: int | None = None,
          k_max: float | None = None, max_events: int | None = None,
          **axes: Sequence[Any]) -> "xarray.Dataset":
    """Evaluate the full grid of ``axes`` around ``base`` and return the metrics.

    Parameters
    ----------
    base
        The scenario every grid point starts from.
    **axes
        ``field=[values]`` for any Scenario field (e.g. ``gamma``, ``sigma``, ``t_d``, ``lam``,
        ``dual_switch``, ``kappa``, ``adaptor``), ``mode=[...]`` with values among
        ``passive``, ``exploratory``, ``foveal`` (sets ``ref_amp`` and ``ref_freq`` from
        :data:`vibrissa.scenario.PAPER_MODES`), and ``noise_seed=[...]`` (integers >= 0).
        The Dataset has one dimension per axis, in the order given, with the values (in
        the order given) as coordinates.
    noise
        ``dict(bound=rad, band=(omega_lo, omega_hi), count=n)``: the arguments of
        :meth:`vibrissa.Noise.smooth` besides the seed; required with a ``noise_seed`` axis.
    workers
        C threads per chunk (default :func:`vibrissa.sweep_backend.default_workers`).
    chunk
        Points per backend call and per stored part (default: adapted to the measured
        throughput, about 8 s of work per chunk, at least ``2 * workers`` points).
        Neither ``workers`` nor ``chunk`` changes any result.
    out
        ``*.zarr`` or ``*.nc``: store each finished chunk at once (in ``out + '.parts'``)
        and write the assembled Dataset there when the sweep is complete.
    resume
        Complete an interrupted sweep stored at ``out``, computing only the missing points
        (the stored sweep must have the same base, axes, noise and solver options; a
        different chunk size or worker count is fine). A complete ``out`` of the same sweep
        is returned without any computation; with nothing stored the sweep starts afresh.
    overwrite
        Discard an existing ``out`` (and its parts) instead of refusing.
    progress
        Called as ``progress(points_done, points_total)`` at the start and after every chunk.
    rtol, atol, hysteresis, transient
        Integrator tolerances, tube-exit hysteresis (rad; ``None``: the backend's default)
        and the transient T_tr (s) of the metrics.
    max_steps, k_max, max_events
        Limits of one run (step attempts, |k| in N m/rad, switching events); a point that
        reaches one stops with a failure status. ``None``: the backend's defaults.

    Returns
    -------
    xarray.Dataset
        One float64 variable per metric (:data:`vibrissa.sweep_backend.METRICS`), ``status``
        (int, 0 = finished) and ``message`` (str, '' when finished), over the grid. Attributes:
        ``base`` (scenario JSON), ``axes`` (JSON list of the dimension names), ``noise``,
        ``solver`` (JSON of the options), ``rtol``, ``atol``, ``hysteresis``, ``transient``,
        ``sweep_manifest``.

    Raises
    ------
    ValueError
        Before any point is integrated: an unknown field, an empty or non-list axis, a
        repeated value, a value (or a grid point) that fails Scenario validation, invalid
        options; also a resume whose stored sweep differs (naming what differs).
    SweepExistsError
        ``out`` (or its parts) exists and neither ``resume`` nor ``overwrite`` is set.
    KeyboardInterrupt
        On Ctrl-C with ``out``: the chunk being computed is finished and saved first (a second
        Ctrl-C stops at once, losing that chunk only). Without ``out`` nothing is kept.

    Notes
    -----
    A point whose integration fails gets its status and message; the sweep goes on.

    Examples
    --------
    >>> ds = sweep(Scenario.paper("foveal", adaptor="dual"), gamma=[10, 50], sigma=[0.1, 0.2])
    ... # doctest: +SKIP
    >>> ds.e_rms.sel(gamma=50.0, sigma=0.2)  # doctest: +SKIP
    """
    import xarray as xr

    base = _as_scenario(base, "sweep base")
    options = _check_options(rtol, atol, hysteresis, transient, max_steps, k_max, max_events)
    order, changes, noise_opts = _check_axes(base, axes, noise)
    scenarios = _build_grid(base, order, changes)
    dims = tuple(name for name, _ in order)
    shape = tuple(len(c) for _, c in order)
    manifest = {
        "format": sweep_store.FORMAT, "kind": "grid", "base": base.to_dict(),
        "axes": [[name, coords] for name, coords in order], "noise": noise_opts,
        "options": options, "metrics": list(sweep_backend.METRICS), "n_points": len(scenarios),
    }

    def build(metrics, status, messages, manifest):
        coords = {}
        for name, values in order:
            attrs = {"units": _units(name)} if _units(name) else {}
            if name == "mode":
                attrs = {"long_name": "paper mode (sets ref_amp, ref_freq)"}
            elif name == "noise_seed":
                attrs = {"long_name": "seed of Noise.smooth (see the noise attribute)"}
            coords[name] = xr.Variable((name,), np.array(values, dtype=object if isinstance(values[0], str)
                                                         else None), attrs)
        attrs = {"base": base.to_json(), "axes": json.dumps(list(dims)),
                 "noise": json.dumps(noise_opts), **_common_attrs(manifest, options)}
        return xr.Dataset(_metric_vars(dims, shape, metrics, status, messages), coords=coords, attrs=attrs)

    return _run(scenarios, manifest, build, out=out, resume=resume, overwrite=overwrite,
                workers=workers, chunk=chunk, progress=progress, options=options)


def sweep_points(scenarios: Sequence[Scenario], *, workers: int | None = None,
                 chunk: int | None = None, out: str | Path | None = None, resume: bool = False,
                 overwrite: bool = False, progress: ProgressCallback | None = None,
                 rtol: float = 1e-6, atol: float = 1e-9, hysteresis: float | None = None,
                 transient: float = 5.0, max_steps: int | None = None, k_max: float | None = None,
                 max_events: int | None = None) -> "xarray.Dataset":
    """Evaluate an arbitrary list of scenarios; the Dataset has a ``point`` dimension.

    Parameters are those of :func:`sweep` (without axes). The fields that differ between
    the scenarios become coordinates along ``point`` (``noise`` as a JSON string); the
    attribute ``base`` is the first scenario's JSON, so every point can be rebuilt as
    ``Scenario.from_json(ds.base).replace(**fields at that point)``. ``resume`` checks the
    SHA-256 of the scenarios' JSON.

    Returns
    -------
    xarray.Dataset
        The metric variables, ``status`` and ``message`` over ``point``.
    """
    import xarray as xr

    if isinstance(scenarios, (Scenario, str, bytes, Mapping)) or not isinstance(scenarios, Sequence):
        raise ValueError("sweep_points needs a list of Scenario objects")
    scenarios = [_as_scenario(s, f"scenarios[{i}]") for i, s in enumerate(scenarios)]
    if not scenarios:
        raise ValueError("sweep_points needs at least one scenario")
    options = _check_options(rtol, atol, hysteresis, transient, max_steps, k_max, max_events)
    dicts = [s.to_dict() for s in scenarios]
    digest = hashlib.sha256(json.dumps(dicts, sort_keys=True).encode()).hexdigest()
    manifest = {
        "format": sweep_store.FORMAT, "kind": "points", "scenarios_sha256": digest,
        "options": options, "metrics": list(sweep_backend.METRICS), "n_points": len(scenarios),
    }
    varying = [f for f in scenario_fields() if any(d[f] != dicts[0][f] for d in dicts)]

    def build(metrics, status, messages, manifest):
        n = len(scenarios)
        coords: dict[str, Any] = {"point": np.arange(n)}
        for f in varying:
            if f == "noise":
                vals = np.array([json.dumps(d["noise"]) for d in dicts], dtype=object)
            else:
                vals = np.array([d[f] for d in dicts], dtype=object if f == "adaptor" else None)
            coords[f] = xr.Variable(("point",), vals, {"units": _units(f)} if _units(f) else {})
        attrs = {"base": scenarios[0].to_json(), "axes": json.dumps(["point"]),
                 "varying": json.dumps(varying), **_common_attrs(manifest, options)}
        return xr.Dataset(_metric_vars(("point",), (n,), metrics, status, messages),
                          coords=coords, attrs=attrs)

    return _run(scenarios, manifest, build, out=out, resume=resume, overwrite=overwrite,
                workers=workers, chunk=chunk, progress=progress, options=options)
