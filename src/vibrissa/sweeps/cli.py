"""Command line of the sweeps: ``vibrissa sweep`` and ``vibrissa plot-sweep``.

``vibrissa sweep`` takes any Scenario field as ``--field-name SPEC`` (underscores as
dashes), where SPEC is

- ``start:stop:count``: ``count`` values from ``start`` to ``stop`` inclusive (as
  ``numpy.linspace``);
- ``v1,v2,...``: a list;
- a single value: a change of the base scenario (no sweep dimension).

Ranges and lists become sweep dimensions in the order they appear on the command line.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib.util
import logging
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence, TextIO

from vibrissa.model.parameters import ADAPTORS
from vibrissa.options import (T_TRANSIENT, FloatRangeError, add_solver_arguments, check_count, cli_type,
                              float_text, solver_options_from_args)
from vibrissa.provenance import udunits
from vibrissa.scenario import PAPER_MODES, Scenario, read_scenario, scenario_fields
from vibrissa.sweeps.grid import AxisError, axis_units, check_axes

_log = logging.getLogger("vibrissa.sweeps")

#: Scenario fields that take no --field option: noise is given by --noise-* options.
_NO_OPTION = ("noise", "allow_noise_over_bound", "adaptor", "plant_params", "allow_not_class2")


def _plant_parameter_options() -> tuple[str, ...]:
    """The shipped plants' own parameters (not Scenario fields), e.g. k_bend, d_bend:
    options of `vibrissa sweep` like the fields (a user plant's come from --scenario)."""
    from vibrissa.codegen.emit import SHIPPED_PLANTS
    from vibrissa.model.plants import plant

    fields = set(scenario_fields())
    names: list[str] = []
    for spec in SHIPPED_PLANTS:
        names += [n for n in plant(spec).parameter_names if n not in fields and n not in names]
    return tuple(names)

#: Metrics drawn by plot-sweep unless --metric is given.
DEFAULT_PLOT_METRICS = ("e_rms", "fraction_outside", "k_max", "gust_k")


# ----------------------------------------------------------------------------- specs
def parse_spec(text: str, kind: type = float, name: str = "value") -> tuple[list[Any], bool]:
    """Parse a command-line value spec into ``(values, is_axis)``.

    ``start:stop:count`` (inclusive, like ``numpy.linspace``) and comma lists give
    ``is_axis=True``; a single value gives ``([value], False)``. ``kind`` is ``float``,
    ``int`` (values must be whole numbers) or ``str``.

    Examples
    --------
    >>> parse_spec("10:200:20")[0][:3]
    [10.0, 20.0, 30.0]
    >>> parse_spec("0.05,0.1")
    ([0.05, 0.1], True)
    >>> parse_spec("40")
    ([40.0], False)
    """
    import numpy as np

    text = text.strip()
    if not text:
        raise ValueError(f"--{_dashed(name)}: empty value")

    def one(tok: str) -> Any:
        tok = tok.strip()
        if kind is str:
            if not tok:
                raise ValueError(f"--{_dashed(name)}: empty item in {text!r}")
            return tok
        try:
            v = float_text(tok)
        except FloatRangeError as exc:
            raise ValueError(f"--{_dashed(name)}: {tok!r}: {exc}") from None
        except ValueError:
            raise ValueError(f"--{_dashed(name)}: {tok!r} is not a number (in {text!r})") from None
        if not math.isfinite(v):
            raise ValueError(f"--{_dashed(name)}: {tok!r} is not finite")
        if kind is int:
            try:
                return int(tok)  # exact, however large (through float it would be rounded)
            except ValueError:
                pass  # 1e3 and the like
            if v != int(v):
                raise ValueError(f"--{_dashed(name)}: {tok!r} is not an integer")
            return int(v)
        return v

    if ":" in text and kind is not str:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"--{_dashed(name)}: range {text!r} must be start:stop:count")
        start, stop = one(parts[0]), one(parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            raise ValueError(f"--{_dashed(name)}: count {parts[2]!r} in {text!r} must be an integer") from None
        if count < 1:
            raise ValueError(f"--{_dashed(name)}: count in {text!r} must be >= 1")
        count = check_count(f"--{_dashed(name)}: count in {text!r}", count, 10**7)
        if math.isfinite(float(stop) - float(start)):
            values = np.linspace(float(start), float(stop), count).tolist()
        else:  # -1e308:1e308: the span overflows; halved, it does not (and x 2 is exact)
            values = (2.0 * np.linspace(float(start) / 2.0, float(stop) / 2.0, count)).tolist()
        if kind is int:
            if any(v != round(v) for v in values):
                raise ValueError(f"--{_dashed(name)}: range {text!r} does not give whole numbers")
            values = [int(round(v)) for v in values]
        return values, True
    if "," in text:
        return [one(tok) for tok in text.split(",")], True
    return [one(text)], False


def _dashed(name: str) -> str:
    return name.replace("_", "-")


class _OrderedSpec(argparse.Action):
    """Collects (field, text) pairs in command-line order into ``namespace.sweep_specs``."""

    def __call__(self, parser, namespace, values, option_string=None):
        specs = list(getattr(namespace, "sweep_specs", None) or [])
        specs.append((self.dest, values))
        namespace.sweep_specs = specs


def _field_kind(name: str) -> type:
    if name in ("mode", "adaptor", "plant"):
        return str
    if name == "noise_seed":
        return int
    return float


# ----------------------------------------------------------------------------- parsers
def add_sweep_parsers(subparsers: Any, cmd_sweep: Callable[[argparse.Namespace], int],
                      cmd_plot_sweep: Callable[[argparse.Namespace], int]) -> None:
    """Add the ``sweep`` and ``plot-sweep`` subcommands to ``subparsers``."""
    p = subparsers.add_parser(
        "sweep", help="parameter sweep of the closed loop to a .zarr/.nc file",
        description="Full-grid parameter sweep. Every Scenario field is an option --field-name "
                    "taking start:stop:count (inclusive), a comma list, or a single value (a "
                    "change of the base scenario). Lists and ranges become dimensions in "
                    "command-line order.",
        allow_abbrev=False)
    p.set_defaults(sweep_specs=None)
    p.add_argument("--scenario", metavar="FILE", help="base scenario JSON (default: the paper's numbers)")
    p.add_argument("--mode", dest="mode", action=_OrderedSpec, metavar="MODE[,MODE...]",
                   help=f"paper mode(s) of operation: {', '.join(PAPER_MODES)} (default: passive, "
                        "or the --scenario file's reference)")
    p.add_argument("--adaptor", dest="adaptor", action=_OrderedSpec, metavar="NAME[,NAME...]",
                   help=f"adaptor(s): {', '.join(ADAPTORS)}")
    p.add_argument("--plant", dest="plant", action=_OrderedSpec, metavar="NAME[,NAME...]",
                   help="plant(s): rod (default), elastic:N, ...; their parameters (--k-bend, "
                        "--d-bend for elastic:N) are options like the fields, applied to every "
                        "plant of a list (each must have them)")
    plant_options = _plant_parameter_options()
    for name in tuple(scenario_fields()) + plant_options:
        if name in _NO_OPTION or name == "plant":
            continue
        unit = udunits(axis_units(name)) if axis_units(name) else None
        p.add_argument(f"--{_dashed(name)}", dest=name, action=_OrderedSpec, metavar="SPEC",
                       help=argparse.SUPPRESS if name not in ("gamma", "sigma", "t_d", "lam",
                                                              "dual_switch", "kappa", "t_end",
                                                              *plant_options)
                       else f"Scenario.{name}" + (f" ({unit})" if unit else ""))
    p.add_argument("--noise-seed", dest="noise_seed", action=_OrderedSpec, metavar="SPEC",
                   help="seeds of Noise.smooth (a dimension, also for one value); needs --noise-bound")
    p.add_argument("--noise-bound", type=cli_type("--noise-bound", float), metavar="RAD",
                   help="sum of noise amplitudes (rad)")
    p.add_argument("--noise-band", metavar="LO,HI", default="10,100",
                   help="noise angular frequency band (rad/s, default 10,100)")
    p.add_argument("--noise-count", type=cli_type("--noise-count", int), default=3, metavar="N",
                   help="noise components (default 3)")
    p.add_argument("--out", required=True, metavar="FILE", help="output .zarr or .nc")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="complete an interrupted sweep of FILE (computing only the missing points)")
    again.add_argument("--overwrite", action="store_true",
                       help="replace an existing FILE and discard its stored parts")
    p.add_argument("--workers", type=cli_type("--workers", int), metavar="N",
                   help="C threads (default: all available cores; with --scheduler or --cluster: "
                        "C threads per task, default 1, as a dask worker runs one task per thread)")
    dask = p.add_mutually_exclusive_group()
    dask.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                      help="run the chunks as tasks on this dask.distributed scheduler's workers "
                           "(needs vibrissa[distributed]; workers need the same vibrissa)")
    dask.add_argument("--cluster", metavar="local[:N]",
                      help="run the chunks on a dask LocalCluster of N worker processes with one "
                           "thread each (default N: all available cores)")
    from vibrissa.sweeps.api import LOCAL_CHUNK_SECONDS
    from vibrissa.sweeps.cluster import TARGET_SECONDS

    p.add_argument("--chunk", type=cli_type("--chunk", int), metavar="N",
                   help=f"points per batch and per saved part (default: about {LOCAL_CHUNK_SECONDS:g} s "
                        f"of work, {TARGET_SECONDS:g} s per task with --scheduler/--cluster)")
    p.add_argument("--transient", type=cli_type("--transient", float), default=T_TRANSIENT,
                   metavar="SECONDS",
                   help=f"transient T_tr of the metrics (s; default {T_TRANSIENT:g})")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_solver_arguments(p)
    p.epilog = ("All Scenario fields are accepted as options: "
                + ", ".join(f"--{_dashed(n)}" for n in scenario_fields() if n not in _NO_OPTION))
    p.set_defaults(func=cmd_sweep)

    q = subparsers.add_parser(
        "plot-sweep", help="heatmaps and the error/gain/detectability trade-off of a sweep",
        allow_abbrev=False)
    q.add_argument("path", metavar="SWEEP", help="a .zarr or .nc written by `vibrissa sweep`")
    q.add_argument("--x", help="dimension on the x axis (default: the first)")
    q.add_argument("--y", help="dimension on the y axis (default: the second)")
    q.add_argument("--metric", action="append", metavar="NAME",
                   help=f"metric to draw (repeatable; default: {', '.join(DEFAULT_PLOT_METRICS)})")
    q.add_argument("--fix", action="append", metavar="DIM=VALUE", default=[],
                   help="hold another dimension at a value (nearest) or at an index (DIM=#i)")
    q.add_argument("--reduce", choices=("mean", "min", "max", "first"), default="mean",
                   help="how the other, unfixed dimensions are reduced (default: mean)")
    q.add_argument("--error", choices=("e_rms", "fraction_outside"), default="e_rms",
                   help="tracking-error metric of the trade-off plot (default: e_rms)")
    q.add_argument("--out", metavar="DIR", help="output folder (default: SWEEP's name + '-plots')")
    q.set_defaults(func=cmd_plot_sweep)


# ----------------------------------------------------------------------------- progress
class ProgressBar:
    """``progress(done, total)`` callback for :func:`vibrissa.sweep`: points done, points/s
    and the ETA, counted from this session (a resumed sweep's stored points do not count).

    On a terminal it is a :mod:`tqdm` bar; otherwise (a log file, CI) it writes a plain
    line at most every ``interval`` seconds, and at the end.
    """

    def __init__(self, stream: TextIO | None = None, *, tty: bool | None = None,
                 interval: float = 5.0):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.interval = interval
        self._t0: float | None = None
        self._done0 = 0
        self._last_print = -math.inf
        self._bar: Any = None

    @staticmethod
    def _clock(seconds: float) -> str:
        if not math.isfinite(seconds):
            return "--:--"
        seconds = int(round(seconds))
        h, rem = divmod(seconds, 3600)
        m, s = divmod(rem, 60)
        return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"

    def line(self, done: int, total: int, now: float) -> str:
        """The plain progress line at time ``now`` (s, ``time.perf_counter``)."""
        elapsed = now - (self._t0 if self._t0 is not None else now)
        rate = (done - self._done0) / elapsed if elapsed > 0 else math.nan
        eta = (total - done) / rate if rate and rate > 0 else (0.0 if done >= total else math.inf)
        frac = done / total if total else 1.0
        rate_txt = f"{rate:.1f} points/s" if math.isfinite(rate) else "- points/s"
        return f"sweep: {done}/{total} points ({100 * frac:.1f}%), {rate_txt}, ETA {self._clock(eta)}"

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0, self._done0 = now, done
        if self.tty:
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(total=total, initial=done, desc="sweep", unit="point",
                                 file=self.stream, dynamic_ncols=True, smoothing=0.3)
            self._bar.update(done - self._bar.n)
            if done >= total:
                self.close()
        elif done >= total or now - self._last_print >= self.interval:
            self.stream.write(self.line(done, total, now) + "\n")
            self.stream.flush()
            self._last_print = now

    def close(self) -> None:
        """End the bar (after an interruption too)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


# ----------------------------------------------------------------------------- commands
def sweep_request(args: argparse.Namespace) -> tuple[Scenario, dict[str, list[Any]], dict | None]:
    """The base scenario, the ordered axes and the noise options of a parsed command line."""
    base = read_scenario(args.scenario, "--scenario") if args.scenario else Scenario()
    axes: dict[str, list[Any]] = {}
    changes: dict[str, Any] = {}
    given = [name for name, _ in args.sweep_specs or []]
    clash = [n for n in ("ref_amp", "ref_freq") if n in given]
    if "mode" in given and clash:
        raise ValueError(f"--mode sets ref_amp and ref_freq (the paper's modes) and cannot be combined "
                         f"with --{_dashed(clash[0])}; give one or the other")
    for name, text in args.sweep_specs or []:
        values, is_axis = parse_spec(text, _field_kind(name), name)
        if name in axes or name in changes:
            raise ValueError(f"--{_dashed(name)} is given twice")
        if name == "adaptor":
            for v in values:
                if v not in ADAPTORS:
                    raise ValueError(f"--adaptor: {v!r} is not one of {', '.join(ADAPTORS)}")
        if is_axis or name == "noise_seed":
            axes[name] = values
        elif name == "mode":
            if values[0] not in PAPER_MODES:
                raise ValueError(f"--mode: {values[0]!r} is not one of {', '.join(PAPER_MODES)}")
            changes["ref_amp"], changes["ref_freq"] = PAPER_MODES[values[0]]
        else:
            changes[name] = values[0]
    base = _changed_base(base, changes, axes, dict(args.sweep_specs or []))
    noise = None
    if "noise_seed" in axes:
        if args.noise_bound is None:
            raise ValueError("--noise-seed needs --noise-bound")
        band, _ = parse_spec(args.noise_band, float, "noise_band")
        if len(band) != 2:
            raise ValueError(f"--noise-band must be LO,HI, got {args.noise_band!r}")
        noise = {"bound": args.noise_bound, "band": tuple(band), "count": args.noise_count}
        from vibrissa.sweeps.grid import check_noise_options

        try:
            check_noise_options(noise)
        except ValueError as exc:
            raise ValueError(f"--noise-bound / --noise-band / --noise-count: {exc}") from None
    elif args.noise_bound is not None:
        raise ValueError("--noise-bound needs --noise-seed (the seeds of the noise dimension)")
    try:  # before a dask cluster starts, naming the flag (sweep() checks again, for the API)
        check_axes(base, axes, noise)
    except AxisError as exc:
        raise ValueError(f"--{_dashed(exc.axis)}{exc.detail}") from None
    return base, axes, noise


def _changed_base(base: Scenario, changes: dict[str, Any], axes: dict[str, list[Any]],
                  texts: dict[str, str]) -> Scenario:
    """``base`` with the single-value flags' changes; a refusal names the flag and its value.

    A plant parameter (``--k-bend 1e-5``) applies to the plant the points run, on a
    ``--plant`` axis to every plant there (each must have it)."""
    if not changes:
        return base
    params = [n for n in changes if n not in scenario_fields()]
    if params:
        plants = axes.get("plant") or [changes.get("plant", base.plant)]
        for name in params:
            for p in plants:
                try:
                    names = Scenario(plant=p).plant_values
                except (TypeError, ValueError):
                    continue  # an unknown plant: refused, naming it, by its own check
                if name not in names:
                    where = "on the --plant axis" if "plant" in axes else "the scenario's plant"
                    raise ValueError(f"--{_dashed(name)}: the plant {p!r} ({where}) has no parameter "
                                     f"{name!r}" + ("; sweep the plants that have it separately"
                                                    if "plant" in axes else ""))
        if "plant" in axes:
            changes = {"plant": axes["plant"][0], **changes}  # each point then sets its own plant
    try:
        return base.replace(**changes)
    except (TypeError, ValueError) as exc:
        text = str(exc)
        named = [n for n in changes if n in texts
                 and re.search(rf"Scenario\.{re.escape(n)}\b|'{re.escape(n)}'", text)]
        flags = ", ".join(f"--{_dashed(n)} {texts[n]}" for n in (named or [n for n in changes if n in texts]))
        raise ValueError(f"{flags}: {text}" if flags else text) from None


def parse_cluster(text: str) -> int:
    """Worker processes of ``--cluster local[:N]`` (default: all available cores)."""
    from vibrissa.options import default_workers

    kind, _, count = text.strip().partition(":")
    if kind != "local":
        raise ValueError(f"--cluster {text!r}: only local[:N] (a LocalCluster of N worker processes "
                         "on this machine) is built in; for other clusters start a dask scheduler "
                         "and workers and pass --scheduler tcp://HOST:PORT")
    if not count:
        return default_workers()
    try:
        n = int(count)
    except ValueError:
        n = 0
    if not 1 <= n <= 4096:
        raise ValueError(f"--cluster {text!r}: N must be an integer from 1 to 4096")
    return n


@contextlib.contextmanager
def dask_client(args: argparse.Namespace, stream: TextIO | None = None) -> Iterator[Any]:
    """The dask client of ``--scheduler`` / ``--cluster`` (None without either), with the
    scheduler, its workers and the dashboard address printed to ``stream`` (stderr)."""
    stream = stream if stream is not None else sys.stderr
    scheduler, cluster = getattr(args, "scheduler", None), getattr(args, "cluster", None)
    if scheduler is None and cluster is None:
        yield None
        return
    n_local = parse_cluster(cluster) if cluster is not None else 0
    if importlib.util.find_spec("distributed") is None:
        raise ValueError(f"--{'scheduler' if scheduler is not None else 'cluster'} needs "
                         "dask.distributed: pip install 'vibrissa[distributed]'")
    import logging

    from vibrissa.sweeps.cluster import connect

    # The sweep reports a lost scheduler itself, in one line; dask's own tracebacks of its
    # reconnection attempts would bury it. Warnings of the scheduler and nannies stay.
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    for name in ("distributed.scheduler", "distributed.nanny"):
        logging.getLogger(name).setLevel(logging.WARNING)
    local = None
    if cluster is not None:
        from distributed import LocalCluster

        local = LocalCluster(n_workers=n_local, threads_per_worker=1, processes=True,
                             dashboard_address=":8787", preload=["vibrissa.sweeps.worker_setup"])
        client, _ = connect(local.scheduler_address)
    else:
        client, _ = connect(scheduler)
    try:
        workers = client.nthreads()
        board = client.dashboard_link
        if importlib.util.find_spec("bokeh") is None:
            board += " (install bokeh for it to be served)"
        what = f"a LocalCluster of {n_local} worker processes" if local is not None else \
            f"the scheduler {client.scheduler.address}"
        print(f"vibrissa sweep: dask: {what}, {len(workers)} workers with {sum(workers.values())} "
              f"threads now; dashboard {board}", file=stream, flush=True)
        yield client
    finally:
        client.close()
        if local is not None:
            local.close()


def run_sweep_command(args: argparse.Namespace) -> int:
    """``vibrissa sweep``: run (or resume) a sweep and write it to ``--out``."""
    import numpy as np

    from vibrissa.sweeps.api import sweep
    from vibrissa.sweeps.store import (SweepAborted, SweepExistsError, SweepStoreError, cli_message,
                                       parts_dir)

    base, axes, noise = sweep_request(args)
    if getattr(args, "cluster", None) is not None:
        parse_cluster(args.cluster)  # a bad --cluster before anything starts
    options = solver_options_from_args(args)
    # --quiet, or -q on the vibrissa command (the log level), turns the progress off
    progress = None if args.quiet or not _log.isEnabledFor(logging.INFO) else ProgressBar()
    t0 = time.perf_counter()
    try:
        with dask_client(args) as client:
            ds = sweep(base, workers=args.workers, chunk=args.chunk, out=args.out,
                       resume=args.resume, overwrite=args.overwrite, progress=progress,
                       options=options, transient=args.transient, noise=noise, client=client,
                       **axes)
    except (SweepExistsError, SweepStoreError) as exc:
        print(f"vibrissa sweep: error: {cli_message(exc)}", file=sys.stderr)
        return 2
    except SweepAborted as exc:
        if progress is not None and progress.tty:
            print(file=sys.stderr)  # end the progress line
        print(f"vibrissa sweep: error: {cli_message(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        if progress is not None:
            progress.close()
        msg = cli_message(exc) or (f"sweep interrupted; run the same command again with --resume "
                                   f"to keep what is saved in {str(parts_dir(Path(args.out)))!r} (if "
                                   "it exists), or without it to start over")
        print(f"vibrissa sweep: {msg}", file=sys.stderr)
        raise
    elapsed = time.perf_counter() - t0
    n = int(np.prod([ds.sizes[d] for d in ds.status.dims])) if ds.status.dims else 1
    failed = int((ds.status.values != 0).sum())
    shape = " x ".join(f"{d}({ds.sizes[d]})" for d in ds.status.dims) or "1 point"
    print(f"wrote {args.out}: {shape} = {n} points, {failed} failed, {elapsed:.1f} s")
    if failed:
        first = next(m for s, m in zip(ds.status.values.ravel(), ds.message.values.ravel()) if s != 0)
        print(f"first failure: {first}", file=sys.stderr)
    return 0


def _parse_fix(items: Sequence[str]) -> dict[str, Any]:
    fix: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--fix {item!r} must be DIM=VALUE or DIM=#INDEX")
        dim, value = item.split("=", 1)
        dim, value = dim.strip(), value.strip()
        if dim in fix:
            raise ValueError(f"--fix {item!r}: {dim} is fixed twice")
        if value.startswith("#"):
            try:
                fix[dim] = ("index", int(value[1:]))
            except ValueError:
                raise ValueError(f"--fix {item!r}: index {value[1:]!r} is not an integer") from None
        else:
            try:
                number = float(value)
            except ValueError:
                fix[dim] = ("value", value)
            else:
                if not math.isfinite(number):
                    raise ValueError(f"--fix {item!r}: the value must be finite")
                fix[dim] = ("value", number)
    return fix


def run_plot_sweep_command(args: argparse.Namespace) -> int:
    """``vibrissa plot-sweep``: heatmaps and the trade-off plot of a stored sweep."""
    from vibrissa.sweeps.plot import plot_sweep

    from vibrissa._files import output_folder

    path = Path(args.path)
    if args.out is not None:
        inside = Path(os.path.abspath(args.out)) if args.out.strip() else None
        if inside is not None and (inside == Path(os.path.abspath(path))
                                   or Path(os.path.abspath(path)) in inside.parents):
            raise ValueError(f"--out {args.out!r} is inside the sweep {str(path)!r}; write the "
                             "plots elsewhere")
        out = output_folder(args.out, "--out", create=False)  # plot_sweep creates it
    else:
        out = path.with_name(path.stem + "-plots")
    files = plot_sweep(path, out, x=args.x, y=args.y,
                       metrics=args.metric or list(DEFAULT_PLOT_METRICS),
                       fix=_parse_fix(args.fix), reduce=args.reduce, error=args.error)
    for f in files:
        print(f"wrote {f}")
    return 0
