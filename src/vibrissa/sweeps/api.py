"""Parameter sweeps: many closed-loop runs reduced to the metrics of ``docs/metrics.md``.

:func:`sweep` evaluates a full grid over Scenario fields (plus the paper ``mode`` and a
``noise_seed`` axis, :mod:`vibrissa.sweeps.grid`) and returns an :class:`xarray.Dataset`
with one dimension per swept field; :func:`sweep_points` does the same for an arbitrary
list of scenarios along a ``point`` dimension. The points are integrated by
:func:`vibrissa.sweeps.backend.evaluate`, which runs a chunk of points on C threads and
keeps no trajectories.

Determinism: the points are evaluated in flat (C, row-major) grid order, chunk by chunk;
every result is put back at its point's index. The backend's results do not depend on the
worker count or on how a batch is split, so the Dataset is bitwise the same for every
``workers`` and ``chunk``, and a resumed sweep equals an uninterrupted one.

Persistence: with ``out=`` every finished chunk is stored at once (see
:mod:`vibrissa.sweeps.store`), so an interruption loses at most the chunk being computed
(nothing at all on Ctrl-C, see :func:`sweep`); ``resume=True`` computes only what is missing.
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - annotations only
    import xarray

from vibrissa import provenance
from vibrissa._background import in_background
from vibrissa._files import unwritable
from vibrissa.options import (T_TRANSIENT, SolverOptions, check_count, check_transient,
                              check_workers, resolve_options, split_option_overrides,
                              takes_solver_options)
from vibrissa._background import DeferredInterrupt
from vibrissa.scenario import Scenario, scenario_fields
from vibrissa.sweeps import backend, conventions, store
from vibrissa.sweeps.store import SweepAborted, SweepExistsError, SweepInterrupted, SweepStoreError
from vibrissa.sweeps.grid import as_scenario, build_grid, check_axes

__all__ = ["sweep", "sweep_points", "SweepExistsError", "SweepStoreError", "SweepInterrupted",
           "SweepAborted"]

ProgressCallback = Callable[[int, int], None]

#: What the sweep tells on a first Ctrl-C or SIGTERM (DeferredInterrupt's notice).
_SAVING_CHUNK = "vibrissa sweep: {what} received; saving the current chunk (press Ctrl-C again to stop at once)"


# ----------------------------------------------------------------------------- running


def _evaluate_chunk(scenarios: Sequence[Scenario], options: SolverOptions, transient: float,
                    workers: int) -> backend.BatchResult:
    res = backend.evaluate(scenarios, options=options, transient=transient, workers=workers)
    n, m = len(scenarios), len(backend.METRICS)
    metrics = np.asarray(res.metrics, dtype=np.float64)
    status = np.asarray(res.status)
    messages = [str(x) for x in res.messages]
    if metrics.shape != (n, m) or status.shape != (n,) or len(messages) != n:
        raise RuntimeError(f"sweep backend returned metrics {metrics.shape}, status {status.shape}, "
                           f"{len(messages)} messages for {n} points and {m} metrics")
    return backend.BatchResult(metrics=metrics, status=status.astype(np.int64), messages=messages)


#: Work per chunk (s) the adaptive chunk size of a local sweep aims at (a cluster's:
#: :data:`vibrissa.sweeps.cluster.TARGET_SECONDS`).
LOCAL_CHUNK_SECONDS = 8.0


class _ChunkSizer:
    """Points per backend call: the given ``chunk``, or (``None``) a size adapted to the
    measured throughput so that a chunk takes about ``target`` seconds: long enough to keep
    every worker busy and the per-call overhead small, short enough for frequent progress
    reports and a quick save on Ctrl-C. The size never changes any result."""

    def __init__(self, chunk: int | None, workers: int, target: float | None = None):
        self.fixed = chunk
        self.current = 4 * workers
        self.lo, self.hi = 2 * workers, 4096
        self.target = LOCAL_CHUNK_SECONDS if target is None else target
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
    return store.identity(manifest)


Chunk = tuple[int, int, backend.BatchResult]


class _LocalChunks:
    """Chunks evaluated one after the other in this process, each on ``workers`` C threads."""

    def __init__(self, workers: int, chunk: int | None):
        self.workers = workers
        self.sizer = _ChunkSizer(chunk, workers)

    def run(self, scenarios: list[Scenario], ranges: list[tuple[int, int]], options: SolverOptions,
            transient: float, stop: Callable[[], bool]) -> Iterator[Chunk]:
        sizer = self.sizer
        for a, b in ranges:
            start = a
            while start < b:
                if stop():
                    return
                end = min(start + sizer.size(), b)
                sizer.start()
                res = in_background(functools.partial(_evaluate_chunk, scenarios[start:end], options,
                                                      transient, self.workers))
                sizer.finished(end - start)
                yield start, end, res
                start = end

    #: errors of this runner after which the sweep stops with its chunks saved (none)
    lost_errors: tuple[type[BaseException], ...] = ()

    def close(self) -> None:
        pass


def _check_flag(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return value


def _check_run_arguments(out: Any, resume: Any, overwrite: Any, chunk: Any,
                         progress: Any) -> tuple[Path | None, int | None]:
    """Every check of the run's own arguments, before anything is created or computed."""
    chunk = None if chunk is None else check_count("chunk", chunk)
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be None or a function progress(done, total), "
                        f"got {type(progress).__name__}")
    _check_flag("resume", resume)
    _check_flag("overwrite", overwrite)
    if resume and overwrite:
        raise store.SweepStoreError.say("{resume} and {overwrite} exclude each other")
    if out is None:
        return None, chunk
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a path (str or os.PathLike) ending in .zarr or .nc, "
                        f"got {type(out).__name__}")
    out = Path(out)
    store.output_format(out)
    why = unwritable(store.parts_dir(out))  # where the parts, then the file, are written
    if why is not None:
        raise store.SweepStoreError.say("{out_arg} {path!r} cannot be used: {why}", path=str(out), why=why)
    return out, chunk


def _open_store(out: Path, manifest: dict[str, Any], n: int, *, resume: bool,
                overwrite: bool) -> tuple[store.PartsStore | None, bool, Any]:
    """Take the parts folder of ``out`` for this sweep: ``(parts, created, None)`` to run,
    or ``(None, False, dataset)`` when ``out`` holds this sweep complete (``resume``).

    Refuses (SweepExistsError / SweepStoreError, worded for API and CLI) what would
    discard or mix up stored work: another process running the sweep, a stored sweep
    without ``resume``/``overwrite``, a different stored sweep, damaged parts, parts
    without a manifest that cannot be shown to belong to this sweep."""
    n_metrics = len(backend.METRICS)
    sid = store.sweep_id(manifest)
    parts = store.PartsStore(out)
    if overwrite:
        parts.create(manifest)
        return parts, True, None
    if parts.dir.is_dir() and (parts.exists() or parts.part_files()):
        parts.acquire()  # refuses naming the other process, if one runs this sweep
        try:
            where = str(parts.dir)
            if parts.exists():
                diff = store.describe_differences(_identity(parts.manifest()), _identity(manifest))
                if diff and not resume:
                    raise store.SweepExistsError.say(
                        "{where!r} holds an interrupted sweep that differs from this one (in "
                        "{diff}); discard it with {overwrite} or write this sweep elsewhere",
                        where=where, diff="; ".join(diff))
                if diff:
                    raise store.SweepStoreError.say(
                        "refusing to resume {out!r}: the stored sweep differs in {diff}; discard "
                        "it with {overwrite} or write this sweep elsewhere",
                        out=str(out), diff="; ".join(diff))
                parts.verify(n, n_metrics, sid)
                if not resume:
                    done = n - sum(b - a for a, b in parts.missing(n))
                    if done == n:
                        raise store.SweepExistsError.say(
                            "the sweep is computed (all {n} points are stored in {where!r}) but "
                            "writing {out!r} was interrupted; pass {resume} to write it without "
                            "computing anything, or {overwrite} to discard it",
                            n=n, where=where, out=str(out))
                    raise store.SweepExistsError.say(
                        "an interrupted sweep is stored in {where!r} ({done} of {n} points "
                        "done); pass {resume} to complete it or {overwrite} to discard it",
                        where=where, done=done, n=n)
            else:
                k = len(parts.part_files())
                if not resume:
                    raise store.SweepExistsError.say(
                        "{where!r} holds {k} finished part(s) of a sweep but no manifest.json; "
                        "pass {resume} to check that they belong to this sweep and complete it, "
                        "or {overwrite} to discard them", where=where, k=k)
                parts.verify(n, n_metrics, sid, require_id=True)
                parts.write_manifest(manifest)  # every part is proven to be this sweep's
            parts.clean_temporaries()
        except BaseException:
            parts.release()
            raise
        return parts, False, None
    if out.exists():
        if not resume:
            raise store.SweepExistsError.say(
                "sweep output {out!r} exists; pass {resume} to reuse it or {overwrite} to "
                "replace it", out=str(out))
        try:
            ds = store.open_dataset(out)
            stored = json.loads(ds.attrs["sweep_manifest"])
        except Exception:  # noqa: BLE001 - any file that is not a readable sweep
            raise store.SweepStoreError.say(
                "{out!r} is not a readable vibrissa sweep (no sweep_manifest attribute); "
                "replace it with {overwrite} or write this sweep elsewhere", out=str(out)) from None
        diff = store.describe_differences(_identity(stored), _identity(manifest))
        if diff:
            raise store.SweepStoreError.say(
                "refusing to resume {out!r}: the stored sweep differs in {diff}; replace it "
                "with {overwrite} or write this sweep elsewhere", out=str(out), diff="; ".join(diff))
        store.check_digest(ds, out)
        return None, False, ds
    parts.create(manifest)
    return parts, True, None


def _manifest_common(options: SolverOptions, transient: float, n_points: int) -> dict[str, Any]:
    """The manifest entries of every sweep besides what it sweeps: the store format, the
    solver options, the transient, the metric columns, the size, the vibrissa version and
    the engine's fingerprint (a sweep interrupted under one version or build is not
    completed under another)."""
    from vibrissa.runtime_build import engine_fingerprint

    return {"format": store.FORMAT, "options": options.to_dict(), "transient": transient,
            "metrics": list(backend.METRICS), "n_points": n_points,
            "vibrissa_version": provenance.version(), "engine": engine_fingerprint()}


def _warn_short_runs(scenarios: list[Scenario], transient: float) -> None:
    """Log a warning when points end at or before the transient (their metrics over
    [T_tr, t_end] are NaN): once, when the sweep starts computing."""
    short = sum(1 for sc in scenarios if sc.t_end <= transient)
    if short:
        from vibrissa.model.metrics import METRICS as declared

        late = ", ".join(m.name for m in declared if m.window == "late")
        logging.getLogger("vibrissa.sweeps").warning(
            f"vibrissa sweep: {short} of {len(scenarios)} points end at or before the transient "
            f"T_tr = {transient:g} s: their metrics after the transient ({late}) are NaN; "
            "pass a smaller transient= (--transient)")


def _run(scenarios: list[Scenario], manifest: dict[str, Any], build: Callable[..., Any], *,
         out: str | Path | None, resume: bool, overwrite: bool, workers: int | None,
         chunk: int | None, progress: ProgressCallback | None, options: SolverOptions,
         transient: float, client: Any = None) -> Any:
    n = len(scenarios)
    n_metrics = len(backend.METRICS)
    out, chunk = _check_run_arguments(out, resume, overwrite, chunk, progress)
    from vibrissa.simulation import check_coordinates, check_plant

    for i, sc in enumerate(scenarios):  # every point's plant, before anything is integrated
        try:
            check_plant(sc)  # (verdicts cached per plant and parameter values)
            check_coordinates(sc, options)
        except ValueError as exc:
            raise ValueError(f"sweep point {i}: {exc}") from None
    if client is None:
        # every plant's extension built or loaded before any point runs: a plant that
        # cannot be compiled fails the sweep here, not after the other plants' chunks
        from vibrissa.simulation import _need_core

        for name in sorted({sc.plant for sc in scenarios}):
            _need_core(name)
    manifest = json.loads(json.dumps({**manifest, "chunk": chunk or "auto"}))  # JSON-normal form
    sid = store.sweep_id(manifest)
    report = progress or (lambda done, total: None)
    if client is None:
        executor: Any = _LocalChunks(check_workers(workers), chunk)
    else:
        from vibrissa.sweeps import cluster  # needs dask.distributed

        executor = cluster.ClusterChunks(client, workers=workers, chunk=chunk, sweep=sid)
    try:
        if out is None:
            metrics = np.empty((n, n_metrics))
            status = np.empty(n, dtype=np.int64)
            messages = [""] * n
            done = 0
            report(done, n)
            _warn_short_runs(scenarios, transient)
            for a, b, res in executor.run(scenarios, [(0, n)], options, transient, lambda: False):
                metrics[a:b], status[a:b], messages[a:b] = res.metrics, res.status, res.messages
                done += b - a
                report(done, n)
            return _sealed(build(metrics, status, messages, manifest))

        parts, created, complete = _open_store(out, manifest, n, resume=resume, overwrite=overwrite)
        if parts is None:
            report(n, n)
            return complete
        try:
            todo = parts.missing(n)
            done = n - sum(b - a for a, b in todo)
            report(done, n)
            if todo:
                _warn_short_runs(scenarios, transient)
            with DeferredInterrupt(_SAVING_CHUNK, "vibrissa.sweeps") as guard:
                try:
                    for a, b, res in executor.run(scenarios, todo, options, transient,
                                                  lambda: guard.pending):
                        parts.write_part(a, b, res.metrics, res.status, res.messages, sid)
                        done += b - a
                        report(done, n)
                except executor.lost_errors as exc:
                    raise SweepAborted.say(
                        "the sweep stopped: {why}; {done} of {n} points are saved in {where!r}; "
                        "run again with {resume} to complete it", why=exc, done=done, n=n,
                        where=str(parts.dir)) from None
                if guard.pending and parts.missing(n):
                    raise store.SweepInterrupted.say(
                        "sweep interrupted; {done} of {n} points are saved in {where!r}; run "
                        "again with {resume} to complete it", done=done, n=n, where=str(parts.dir))
            metrics, status, messages = parts.assemble(n, n_metrics)
            ds = _sealed(build(metrics, status, messages, manifest))
            try:
                store.write_dataset(ds, out, scratch=parts.dir)
            except OSError as exc:  # a full disk, a folder made read-only: the parts stay
                raise SweepAborted.say(
                    "writing {out!r} failed ({why}); all {n} points are saved in {where!r}: run "
                    "again with {resume} to write it", out=str(out), why=exc.strerror or exc, n=n,
                    where=str(parts.dir)) from None
            parts.remove()
        except BaseException:
            if created and parts.created_nothing():
                parts.remove()  # nothing computed yet: leave no trace of this attempt
            raise
        finally:
            parts.release()
        return ds
    finally:
        executor.close()


def _metric_vars(dims: tuple[str, ...], shape: tuple[int, ...], metrics: np.ndarray,
                 status: np.ndarray, messages: list[str]) -> dict[str, Any]:
    return conventions.metric_variables(dims, shape, metrics, status, messages)


def _sealed(ds: Any) -> Any:
    """``ds`` with the digest of its values (:func:`store.data_digest`) as an attribute,
    which resuming a finished sweep file checks."""
    ds.attrs[store.DIGEST_ATTR] = store.data_digest(ds)
    return ds


def _common_attrs(manifest: dict[str, Any], options: SolverOptions, transient: float,
                  title: str = "vibrissa sweep", call: str = "vibrissa.sweep(...)") -> dict[str, Any]:
    return {
        **conventions.dataset_attrs(title, call, options, transient),
        "rtol": options.rtol, "atol": options.atol, "hysteresis": options.hysteresis,
        "transient": transient,
        "solver": json.dumps(options.to_dict()),
        "metrics": json.dumps(list(backend.METRICS)),
        "sweep_manifest": json.dumps(_identity(manifest), sort_keys=True),
    }


# ----------------------------------------------------------------------------- public API
@takes_solver_options
def sweep(base: Scenario, *, workers: int | None = None, chunk: int | None = None,
          out: str | Path | None = None, resume: bool = False, overwrite: bool = False,
          progress: ProgressCallback | None = None, options: SolverOptions | None = None,
          transient: float = T_TRANSIENT, noise: Mapping[str, Any] | None = None,
          client: Any = None, **axes_and_options: Any) -> "xarray.Dataset":
    """Evaluate the full grid of ``axes`` around ``base`` and return the metrics.

    Parameters
    ----------
    base
        The scenario every grid point starts from.
    **axes_and_options
        The solver options by name ({solver_option_names}: fields of
        :class:`vibrissa.SolverOptions`, applied on top of ``options``) and the axes: ``field=[values]`` for any Scenario field (e.g.
        ``gamma``, ``sigma``, ``t_d``, ``lam``, ``dual_switch``, ``kappa``, ``adaptor``),
        ``mode=[...]`` with values among ``passive``, ``exploratory``, ``foveal`` (sets
        ``ref_amp`` and ``ref_freq`` from :data:`vibrissa.scenario.PAPER_MODES`), and
        ``noise_seed=[...]`` (integers >= 0). The Dataset has one dimension per axis, in
        the order given, with the values (in the order given) as coordinates.
    options
        A :class:`vibrissa.SolverOptions` for every point (default ``SolverOptions()``);
        see :func:`vibrissa.simulate`. A point that reaches a limit (``max_steps``,
        ``k_max``, ``max_events``) stops with a failure status.
    transient
        The transient T_tr (s, finite >= 0) of the metrics (docs/metrics.md).
    noise
        ``dict(bound=rad, band=(omega_lo, omega_hi), count=n)``: the arguments of
        :meth:`vibrissa.Noise.smooth` besides the seed; required with a ``noise_seed`` axis.
    workers
        C threads per chunk (default :func:`vibrissa.options.default_workers`, all
        available cores; with ``client``, C threads per task, default 1, since a dask
        worker runs one task per thread).
    chunk
        Points per backend call (or dask task) and per stored part (default: adapted to
        the measured throughput, about 8 s of work per chunk, at least ``2 * workers``
        points; with ``client`` about 10 s per task, see :mod:`vibrissa.sweeps.cluster`).
        Neither ``workers`` nor ``chunk`` nor ``client`` changes any result.
    client
        ``None`` (default): the chunks run on this machine's C threads, no dask needed.
        A ``dask.distributed.Client``, or a scheduler address (``'tcp://host:8786'``,
        connected for the sweep and closed after it): every chunk is a dask task that calls
        the extension in a worker (the workers need the same vibrissa installed, no
        access to ``out``); this process writes the results to the same store as a local
        sweep as each task completes, so ``resume=True`` works after the loss of the
        client, a worker or the scheduler, with or without a cluster. Needs
        ``pip install 'vibrissa[distributed]'``.
    out
        ``*.zarr`` or ``*.nc``: store each finished chunk at once (in ``out + '.parts'``)
        and write the assembled Dataset there when the sweep is complete.
    resume
        Complete an interrupted sweep stored at ``out``, computing only the missing points
        (the stored sweep must have the same base, axes, noise, solver options and
        transient; a different chunk size, worker count or ``client`` is fine). Every
        stored part is checked first. A complete ``out`` of the same sweep is returned
        without any computation; parts whose manifest was lost are used only if each one
        records this sweep's id; with nothing stored the sweep starts afresh.
    overwrite
        Discard an existing ``out`` (and its parts) instead of refusing.
    progress
        Called as ``progress(points_done, points_total)`` at the start and after every chunk
        (opt-in; ``vibrissa.sweeps.cli.ProgressBar()`` is the command line's tqdm bar;
        with ``client``: as every task completes).

    Returns
    -------
    xarray.Dataset
        One variable per metric (:data:`vibrissa.sweeps.backend.METRICS`; float64, the solver
        counters int64), ``status``
        (int, 0 = finished) and ``message`` (str, '' when finished), over the grid. Attributes:
        ``base`` (scenario JSON), ``axes`` (JSON list of the dimension names), ``noise``,
        ``solver`` (JSON of ``SolverOptions.to_dict()``), ``rtol``, ``atol``, ``hysteresis``,
        ``transient``, ``sweep_manifest``, ``sweep_digest`` (SHA-256 of the values, which
        ``resume`` checks on a finished file), and the CF provenance (``Conventions``, ``title``,
        ``history``, ``source``, ``date_created``, ``vibrissa_version``, ``solver_<option>``);
        every variable and coordinate has ``long_name`` and, when numeric, UDUNITS ``units``
        (:mod:`vibrissa.sweeps.conventions`); counters are int64, ``status`` a flag variable.

    Raises
    ------
    ValueError
        Before any point is integrated: an unknown field, an empty or non-list axis, a
        repeated value, a value (or a grid point) that fails Scenario validation, invalid
        options; also a resume whose stored sweep differs (naming what differs).
    TypeError
        ``options`` is not a SolverOptions, ``progress`` is not callable, ``out`` is not a
        path, ``client`` is neither a Client nor an address.
    SweepExistsError
        ``out`` (or its parts) exists and neither ``resume`` nor ``overwrite`` is set; the
        message says what is stored (an interrupted sweep, a different one, a computed one
        whose final write was interrupted, parts without a manifest).
    SweepStoreError
        (a ValueError) The store cannot be used as asked: another process runs this sweep
        (named by pid and host), a stored part is damaged (named, to delete), the stored
        sweep differs (``resume``), parts without a manifest are not this sweep's. Checked
        before anything is computed; ``exc.cli`` is the message in the CLI's flags.
    SweepAborted
        (a RuntimeError) With ``client``: the scheduler was lost, or a chunk took down every
        worker that ran it; the saved chunks stay, ``resume=True`` completes the sweep.
    ConnectionError
        ``client`` is an address no scheduler answers at.
    KeyboardInterrupt
        On Ctrl-C with ``out`` (a :class:`SweepInterrupted`): the chunk being computed is
        finished and saved first (with ``client``: the finished tasks are saved, the others
        cancelled); a second Ctrl-C stops at once, losing that chunk only. Without ``out``
        nothing is kept. A Ctrl-C during the last chunk raises nothing: the sweep is then
        complete, and is written and returned as usual.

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

    overrides, axes = split_option_overrides(axes_and_options)
    options = resolve_options(options, overrides, "sweep")
    transient = check_transient(transient)
    base = as_scenario(base, "sweep base")
    order, changes, noise_opts = check_axes(base, axes, noise)
    scenarios = build_grid(base, order, changes)
    dims = tuple(name for name, _ in order)
    shape = tuple(len(c) for _, c in order)
    manifest = {
        "kind": "grid", "base": base.to_dict(),
        "axes": [[name, coords] for name, coords in order], "noise": noise_opts,
        **_manifest_common(options, transient, len(scenarios)),
    }

    def build(metrics, status, messages, manifest):
        coords = {}
        for name, values in order:
            array = np.array(values, dtype=object if isinstance(values[0], str) else None)
            coords[name] = xr.Variable((name,), array, conventions.coord_attrs(name, array))
        call = provenance.describe_call("vibrissa.sweep", ["base"], dict(order))
        attrs = {"base": base.to_json(), "axes": json.dumps(list(dims)),
                 "noise": json.dumps(noise_opts),
                 **_common_attrs(manifest, options, transient, conventions.title_of(base, order), call)}
        return xr.Dataset(_metric_vars(dims, shape, metrics, status, messages), coords=coords, attrs=attrs)

    return _run(scenarios, manifest, build, out=out, resume=resume, overwrite=overwrite,
                workers=workers, chunk=chunk, progress=progress, options=options, transient=transient,
                client=client)


@takes_solver_options
def sweep_points(scenarios: Sequence[Scenario], *, workers: int | None = None,
                 chunk: int | None = None, out: str | Path | None = None, resume: bool = False,
                 overwrite: bool = False, progress: ProgressCallback | None = None,
                 options: SolverOptions | None = None, transient: float = T_TRANSIENT,
                 client: Any = None, **option_overrides: Any) -> "xarray.Dataset":
    """Evaluate an arbitrary list of scenarios; the Dataset has a ``point`` dimension.

    Parameters are those of :func:`sweep` (without axes; a keyword that is not a solver
    option is a TypeError). The fields that differ between the scenarios become
    coordinates along ``point`` (``noise`` as a JSON string); the attribute ``base`` is the
    first scenario's JSON, so every point can be rebuilt as
    ``Scenario.from_json(ds.base).replace(**fields at that point)``. ``resume`` checks the
    SHA-256 of the scenarios' JSON.

    Returns
    -------
    xarray.Dataset
        The metric variables, ``status`` and ``message`` over ``point``.
    """
    import xarray as xr

    options = resolve_options(options, option_overrides, "sweep_points")
    transient = check_transient(transient)
    if isinstance(scenarios, (Scenario, str, bytes, Mapping)) or not isinstance(scenarios, Sequence):
        raise ValueError("sweep_points needs a list of Scenario objects")
    scenarios = [as_scenario(s, f"scenarios[{i}]") for i, s in enumerate(scenarios)]
    if not scenarios:
        raise ValueError("sweep_points needs at least one scenario")
    dicts = [s.to_dict() for s in scenarios]
    digest = hashlib.sha256(json.dumps(dicts, sort_keys=True).encode()).hexdigest()
    manifest = {"kind": "points", "scenarios_sha256": digest,
                **_manifest_common(options, transient, len(scenarios))}
    varying = [f for f in scenario_fields() if any(d[f] != dicts[0][f] for d in dicts)]

    def build(metrics, status, messages, manifest):
        n = len(scenarios)
        coords: dict[str, Any] = {"point": xr.Variable(("point",), np.arange(n),
                                                       conventions.coord_attrs("point", np.arange(n)))}
        for f in varying:
            if f in ("noise", "plant_params"):
                vals = np.array([json.dumps(d[f], sort_keys=True) for d in dicts], dtype=object)
            else:
                vals = np.array([d[f] for d in dicts], dtype=object if f in ("adaptor", "plant") else None)
            coords[f] = xr.Variable(("point",), vals, conventions.coord_attrs(f, vals))
        title = f"vibrissa sweep of {n} scenarios" + (f" varying {', '.join(varying)}" if varying else "")
        call = provenance.describe_call("vibrissa.sweep_points", [f"<{n} scenarios>"])
        attrs = {"base": scenarios[0].to_json(), "axes": json.dumps(["point"]),
                 "varying": json.dumps(varying), **_common_attrs(manifest, options, transient, title, call)}
        return xr.Dataset(_metric_vars(("point",), (n,), metrics, status, messages),
                          coords=coords, attrs=attrs)

    return _run(scenarios, manifest, build, out=out, resume=resume, overwrite=overwrite,
                workers=workers, chunk=chunk, progress=progress, options=options, transient=transient,
                client=client)
