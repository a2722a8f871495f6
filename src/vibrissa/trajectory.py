"""The result of one closed-loop simulation, and the error a failed one raises."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import xarray


def is_netcdf(path: str) -> bool:
    """Whether :meth:`Trajectory.save` writes (and :meth:`Trajectory.load` reads) ``path``
    as netCDF: a ``.nc`` suffix, in any case."""
    return path.lower().endswith(".nc")


def save_target(path: str) -> str:
    """The file :meth:`Trajectory.save` writes for ``path``: ``path`` itself for a netCDF
    or ``.npz`` name, else ``path + ".npz"`` (as :func:`numpy.savez`)."""
    return path if is_netcdf(path) or path.endswith(".npz") else path + ".npz"


def check_save_path(path: str | os.PathLike[str]) -> str:
    """``path`` as a str if :meth:`Trajectory.save` can write a file there: not empty,
    not a folder (nor ending in a separator), not a bare ``.npz`` / ``.nc``, its target
    (:func:`save_target`) not a folder, in a folder that exists and where a file of that
    name can be created (tried: permissions, the length of the name); else a ValueError
    (a TypeError for a ``path`` of another type)."""
    try:
        text = os.fsdecode(os.fspath(path))
    except TypeError:
        raise TypeError(f"a trajectory is saved to a path (str or os.PathLike) or a file object, "
                        f"got {type(path).__name__}") from None
    try:
        return _check_save_path(text)
    except OSError as exc:  # a name too long for the file system, say
        raise ValueError(f"cannot write {text!r}: {exc.strerror or exc}") from None


def _check_save_path(text: str) -> str:
    import tempfile
    from pathlib import Path

    if not text or text.endswith(os.sep) or Path(text).is_dir() or Path(text).name.lower() in (".npz", ".nc"):
        raise ValueError(f"a trajectory is saved to a file FILE.npz or FILE.nc (.npz is appended "
                         f"to other names), got {text!r}")
    target = Path(save_target(text))
    folder = target.parent
    if not folder.is_dir():
        raise ValueError(f"the folder {str(folder)!r} of {text!r} does not exist (a trajectory is "
                         f"saved into an existing folder)")
    if target.is_dir():
        raise ValueError(f"{str(target)!r}, the file a trajectory saved as {text!r} is written to, "
                         f"is a folder")
    try:  # the temporary name _files.replacing writes first, then renames
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise ValueError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)
    return text


def _not_a_trajectory(where: str, writer: str, exc: BaseException) -> ValueError:
    return ValueError(f"{where} is not a trajectory written by {writer} ({type(exc).__name__}: {exc})")


def _refused(where: str, writer: str, exc: Exception) -> Exception:
    """What reading a trajectory from ``where`` raises for ``exc``: a ValueError, saying for
    a plant this process does not know how to make it known."""
    from vibrissa.model.plants import UnknownPlantError

    if isinstance(exc, UnknownPlantError):
        return ValueError(f"{where} holds a run of a plant this process does not know ({exc}); register "
                          f"that plant (vibrissa.plants.register or vibrissa.compile) before loading")
    if isinstance(exc, (KeyError, TypeError, AttributeError, IndexError, ValueError)):
        return _not_a_trajectory(where, writer, exc)
    return exc


def _package_version() -> str:
    from vibrissa.provenance import version

    return version()


def _columns(scenario: Any = None):
    """The signals phi, dphi, k: the output coordinate, its rate and the gain, with the
    plant's long names (the rod's when the scenario names no plant)."""
    from vibrissa.model import automaton as A
    from vibrissa.model import parameters as P

    lay = getattr(scenario, "layout", P.ROD)
    j = lay.output_coordinate if lay.output_coordinate is not None else 0
    q, dq = lay.state[j], lay.state[lay.n + j]
    return (A.Signal("phi", q.unit, q.long_name), A.Signal("dphi", dq.unit, dq.long_name), A.GAIN_SIGNAL)


class SimulationError(RuntimeError):
    """A run that could not go on to ``t_end``.

    Attributes
    ----------
    t : float
        Time (s) where the integration stopped.
    state : numpy.ndarray
        The closed-loop state x = (q, q', k) there: the plant's coordinates (rad), their
        rates (rad/s) and the gain (N m/rad); for the rod (phi, dphi, k).
    reason : str
        Short status name, one of the extension's ``STATUS_NAMES`` other than ``ok``:
        ``step_too_small``, ``max_steps``, ``nonfinite``, ``bad_input`` (the state or
        the vector field not finite at the start), ``k_max``, ``max_events``,
        ``model_error``, ``no_memory``; ``interrupted`` for a run that a Ctrl-C stopped
        (in :attr:`SimulationInterrupted.results`).
    message : str
        The integrator's explanation.
    trajectory : Trajectory or None
        What was computed up to ``t`` (values after it are NaN when ``t_eval`` was given).
    """

    def __init__(self, message: str, *, t: float, state: np.ndarray, reason: str,
                 trajectory: "Trajectory | None" = None) -> None:
        super().__init__(message)
        self.message = message
        self.t = float(t)
        self.state = np.asarray(state, dtype=float).copy()
        self.reason = reason
        self.trajectory = trajectory

    def __reduce__(self):
        # keyword-only fields: the default (args only) would not rebuild it in another
        # process (multiprocessing, concurrent.futures, dask send exceptions pickled)
        return (_rebuild, (type(self), self.message,
                           dict(t=self.t, state=self.state, reason=self.reason, trajectory=self.trajectory)))


class SimulationInterrupted(KeyboardInterrupt):
    """A Ctrl-C (SIGINT) during :func:`vibrissa.simulate` or :func:`vibrissa.simulate_many`:
    the runs stopped after their current step, and what they computed is kept. A
    KeyboardInterrupt, so that a script stops as it would otherwise.

    Attributes
    ----------
    trajectory : Trajectory or None
        ``simulate``: the run up to where it stopped (status ``'interrupted'``).
    results : list
        ``simulate_many``: per scenario, in order, a :class:`Trajectory` for each run that
        finished and a :class:`SimulationError` for the others (reason
        ``'interrupted'`` for the runs cut short, with their partial trajectories).
    """

    def __init__(self, message: str, *, trajectory: "Trajectory | None" = None,
                 results: "list[Trajectory | SimulationError] | None" = None) -> None:
        super().__init__(message)
        self.trajectory = trajectory
        self.results = list(results) if results is not None else []

    def __reduce__(self):
        return (_rebuild, (type(self), str(self), dict(trajectory=self.trajectory, results=self.results)))


def _rebuild(cls, message, fields):
    """An exception from its message and keyword fields (the unpickling of the two above)."""
    return cls(message, **fields)


@dataclass(frozen=True)
class Trajectory:
    """Closed-loop solution of one :class:`vibrissa.Scenario`.

    ``t`` (s) holds the accepted step points including every event point when the
    simulation ran with ``t_eval=None``, else the requested times. ``phi`` (rad), ``dphi``
    (rad/s), ``k`` (N m/rad) are the output coordinate (the rod's angle, the base angle
    of a chain), its rate and the gain; ``q`` (rad) and ``dq`` (rad/s), len(t) x n, hold
    all the plant's generalized coordinates (named by :attr:`coordinates`) and their
    rates (for the rod the one column phi). ``e`` (rad) is the tracking error
    y - y_ref + n and ``u`` (N m) the control torque M_u. At an event time, ``u`` is
    the value of the mode after the event (right limit; M_u jumps where kdot does:
    decay start, and exits from decay).

    Event times (s): ``entries`` (t = 0 is listed when the error starts inside the
    tube), ``exits``, ``decay_starts``, ``exponent_switches`` (dual adaptor, either
    direction), ``slide_starts`` and ``slide_ends`` (dual adaptor: where its integration
    stops and resumes resolving the oscillation about the sliding offset, docs/hybrid.md;
    empty in files written before they were recorded). ``status`` is ``'ok'`` for a finished run; ``stats`` counts accepted and
    rejected steps, right-hand sides (nfev), Jacobians (njev), LU decompositions (nlu),
    events and more (``floor_steps``: steps at the step floor 16 eps |t| taken above the
    tolerance, which the message then names; docs/hybrid.md "Step control"); ``options``
    are the integrator options used.

    The automaton's mode sequence: ``modes[i]`` (a mode name of
    :data:`vibrissa.model.automaton.MODES`) holds from ``mode_times[i]`` on
    (``mode_times[0] = 0``); :meth:`intervals` turns it into time intervals.
    ``metrics`` holds the run metrics of ``docs/metrics.md`` when the simulation was
    asked for them (``metrics=True``), computed during the integration by the same code
    as the sweeps'. ``vibrissa_version`` is the package version that computed it (None
    for a file written before versions were recorded). ``t_stop`` (s) is where the
    integration ended: t_end for a finished run, where it stopped otherwise (None for a
    file written before it was recorded).

    :meth:`save` writes ``.npz`` or (``.nc``) netCDF, :meth:`load` reads both, and
    :meth:`to_xarray` gives the solution as an :class:`xarray.Dataset` with units and
    long names on every variable.
    """

    t: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    k: np.ndarray
    e: np.ndarray
    u: np.ndarray
    entries: np.ndarray
    exits: np.ndarray
    decay_starts: np.ndarray
    exponent_switches: np.ndarray
    status: str
    stats: dict[str, int]
    scenario: Any
    options: dict[str, Any] = field(default_factory=dict)
    message: str = "ok"
    mode_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    modes: tuple[str, ...] = ()
    metrics: dict[str, float] | None = None
    vibrissa_version: str | None = field(default_factory=lambda: _package_version())
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    slide_starts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    slide_ends: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_stop: float | None = None

    def __post_init__(self) -> None:
        # q, dq: every generalized coordinate of the plant (len(t) x n; the rod: phi alone)
        for name, col in (("q", "phi"), ("dq", "dphi")):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.asarray(getattr(self, col), dtype=float)[:, None])

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the columns of ``q`` (the plant's coordinates; ``dq`` holds their rates)."""
        plant = getattr(self.scenario, "plant_model", None)
        return tuple(plant.coordinates) if plant is not None else ("phi",)

    @property
    def state(self) -> np.ndarray:
        """(len(t), 3) array of (phi, dphi, k)."""
        return np.column_stack([self.phi, self.dphi, self.k])

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def intervals(self, inside: bool | None = None, modes: Any = None,
                  t_end: float | None = None) -> list[tuple[float, float]]:
        """Time intervals [a, b] (s) of [0, t_end] spent in the selected modes.

        Select by ``inside`` (True: modes that count as inside the tube, False: outside,
        as :data:`vibrissa.model.automaton.MODES` declares) or by ``modes`` (names).
        ``t_end`` defaults to the end of the run, and the intervals never reach past it (a
        failed run's modes are known up to where it stopped). Adjacent intervals are
        merged.

        >>> tr = Trajectory.__new__(Trajectory)
        >>> object.__setattr__(tr, "mode_times", np.array([0.0, 0.5, 2.0, 3.0]))
        >>> object.__setattr__(tr, "modes", ("grow_sq", "hold", "grow_sq", "hold"))
        >>> tr.intervals(inside=False, t_end=4.0)
        [(0.0, 0.5), (2.0, 3.0)]
        >>> tr.intervals(inside=False, t_end=2.5)
        [(0.0, 0.5), (2.0, 2.5)]
        """
        from vibrissa.model import automaton as A

        if (inside is None) == (modes is None):
            raise ValueError("select the modes by exactly one of inside= or modes=")
        if modes is not None:
            if isinstance(modes, str):
                wanted = {modes}
            else:
                try:
                    wanted = set(modes)
                except TypeError:
                    raise TypeError(f"modes must be a mode name or a list of them, got {modes!r}") from None
            for m in wanted:
                A.mode(m)  # ValueError for an unknown name
        else:
            from vibrissa.options import as_flag

            wanted = {m.name for m in A.MODES if m.inside == as_flag("inside", inside)}
        run_end = self._run_end()
        if t_end is None:
            end = run_end
        else:
            from vibrissa.options import as_real

            end = as_real("t_end", t_end, "finite and >= 0 (s)")
            if not (math.isfinite(end) and end >= 0.0):
                raise ValueError(f"t_end must be finite and >= 0 (s), got {end!r}")
            end = min(end, run_end)
        starts = [float(x) for x in self.mode_times] + [end]
        out: list[tuple[float, float]] = []
        for name, a, b in zip(self.modes, starts[:-1], starts[1:]):
            b = min(b, end)
            if name not in wanted or not b > a:
                continue
            if out and out[-1][1] == a:
                out[-1] = (out[-1][0], b)
            else:
                out.append((a, b))
        return out

    def _run_end(self) -> float:
        """Where the mode sequence is known up to (s): where the integration ended
        (``t_stop``); for a trajectory without it (a file written before it was recorded),
        t_end for a finished run, else the last time with a computed state, inf when the
        trajectory holds neither."""
        if getattr(self, "t_stop", None) is not None:
            return float(self.t_stop)
        t_end = getattr(getattr(self, "scenario", None), "t_end", None)
        if getattr(self, "status", None) == "ok" and t_end is not None:
            return float(t_end)
        t = getattr(self, "t", None)
        if t is None or len(t) == 0:
            return math.inf
        done = np.isfinite(np.asarray(self.phi, dtype=float))
        return float(np.asarray(t)[done][-1]) if done.any() else 0.0

    ARRAYS = ("t", "phi", "dphi", "k", "e", "u", "entries", "exits", "decay_starts",
              "exponent_switches", "mode_times", "q", "dq", "slide_starts", "slide_ends")

    def save(self, path: str | os.PathLike[str] | Any) -> Any:
        """Write the trajectory to ``path`` and return the path written: netCDF for a
        ``.nc`` name (:meth:`to_xarray`, engine h5netcdf), else a compressed ``.npz`` of the
        arrays, the scenario (JSON), stats, options and the package version; like
        :func:`numpy.savez`, ``.npz`` is appended to a name that does not end in it (a file
        object is written to and returned)."""
        from pathlib import Path

        from vibrissa._files import netcdf_bytes, replacing, write_bytes

        if not hasattr(path, "write"):
            path = check_save_path(path)
            target = Path(save_target(path))
            if is_netcdf(path):
                write_bytes(target, netcdf_bytes(self.to_xarray()))
                return target
            with replacing(target) as tmp, open(tmp, "wb") as fh:
                self._write_npz(fh)
            return target
        self._write_npz(path)
        return path

    def _write_npz(self, fh: Any) -> None:
        import json

        np.savez_compressed(
            fh, **{name: getattr(self, name) for name in self.ARRAYS},
            scenario=np.array(self.scenario.to_json()), status=np.array(self.status),
            message=np.array(self.message), stats=np.array(json.dumps(self.stats)),
            options=np.array(json.dumps(self.options)),
            modes=np.array(json.dumps(list(self.modes))),
            metrics=np.array(json.dumps(self.metrics)),
            **({} if self.vibrissa_version is None else {"vibrissa_version": np.array(self.vibrissa_version)}),
            **({} if self.t_stop is None else {"t_stop": np.array(float(self.t_stop))}))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "Trajectory":
        """Read a file written by :meth:`save` (``.npz`` or ``.nc``). A file that is not
        such a trajectory (missing or malformed entries, arrays of inconsistent lengths)
        is a ValueError naming what is wrong; a missing file an OSError."""
        import zipfile

        try:
            where = repr(os.fsdecode(os.fspath(path)))
        except TypeError:
            raise TypeError(f"Trajectory.load needs a path (str or os.PathLike), got {type(path).__name__}") from None
        try:
            tr = cls._read(path)
        except (FileNotFoundError, PermissionError, IsADirectoryError):
            raise
        except (EOFError, zipfile.BadZipFile, OSError) as exc:  # OSError: h5py's for a file that is not HDF5
            raise _not_a_trajectory(where, "Trajectory.save", exc) from None
        except Exception as exc:
            raise _refused(where, "Trajectory.save", exc) from None
        tr._check_consistent(where)
        return tr

    def _check_consistent(self, where: str) -> None:
        """ValueError naming the first entry of a loaded trajectory that does not fit."""
        def bad(what: str) -> ValueError:
            return ValueError(f"{where} is not a consistent trajectory: {what}")

        n = np.shape(self.t)
        if len(n) != 1:
            raise bad(f"t has shape {n}, expected one dimension")
        for name in ("phi", "dphi", "k", "e", "u"):
            if np.shape(getattr(self, name)) != n:
                raise bad(f"{name} has shape {np.shape(getattr(self, name))}, t has {n}")
        for name in ("q", "dq"):
            shape = np.shape(getattr(self, name))
            if len(shape) != 2 or shape[0] != n[0]:
                raise bad(f"{name} has shape {shape}, expected ({n[0]}, coordinates)")
        if not isinstance(self.status, str) or not isinstance(self.message, str):
            raise bad("status and message must be text")
        if not isinstance(self.stats, dict) or not isinstance(self.options, dict):
            raise bad("stats and options must be JSON objects")
        if self.metrics is not None and not isinstance(self.metrics, dict):
            raise bad("metrics must be a JSON object or absent")
        if self.modes and len(self.modes) != len(self.mode_times):
            raise bad(f"{len(self.modes)} modes for {len(self.mode_times)} mode_times")
        if self.t_stop is not None and not (isinstance(self.t_stop, float) and self.t_stop >= 0.0):
            raise bad(f"t_stop must be a time >= 0 s or absent, got {self.t_stop!r}")

    @classmethod
    def _read(cls, path: str | os.PathLike[str]) -> "Trajectory":
        import json

        from vibrissa.scenario import Scenario

        if is_netcdf(os.fsdecode(os.fspath(path))):
            import xarray as xr

            with xr.open_dataset(path, engine="h5netcdf") as ds:
                return cls._from_xarray(ds.load())
        with np.load(path, allow_pickle=False) as f:
            optional: dict[str, Any] = {"vibrissa_version": None}
            if "modes" in f:  # files written before the mode sequence was recorded lack it
                optional["modes"] = tuple(json.loads(str(f["modes"])))
            if "metrics" in f:
                optional["metrics"] = json.loads(str(f["metrics"]))
            if "vibrissa_version" in f:  # nor had the version
                optional["vibrissa_version"] = str(f["vibrissa_version"])
            if "message" in f:  # nor the failure message
                optional["message"] = str(f["message"])
            if "t_stop" in f:  # nor where the run ended
                optional["t_stop"] = float(f["t_stop"])
            arrays = {name: f[name] for name in cls.ARRAYS if name in f}
            return cls(**arrays, status=str(f["status"]), stats=json.loads(str(f["stats"])),
                       scenario=Scenario.from_json(str(f["scenario"])),
                       options=json.loads(str(f["options"])), **optional)

    def to_xarray(self) -> "xarray.Dataset":
        """The trajectory as an :class:`xarray.Dataset` following the CF conventions.

        Variables over ``time`` (s): the state ``phi``, ``dphi``, ``k`` and the outputs
        ``e``, ``u``, each with ``units`` and ``long_name``; the event times
        (``entries``, ``exits``, ``decay_starts``, ``exponent_switches``, s) over their own
        dimensions; the mode sequence (``mode_times``, ``modes``); the run metrics, when
        computed, as scalars ``metric_<name>``. Global attributes: ``Conventions``,
        ``title``, ``history``, ``source`` (package version), ``scenario`` (JSON),
        ``status``, ``message``, ``stats`` (JSON) and the solver options one by one
        (``solver_rtol``, ...).

        Examples
        --------
        >>> import vibrissa
        >>> tr = vibrissa.simulate(vibrissa.Scenario.paper("passive", t_end=0.5))
        >>> ds = tr.to_xarray()
        >>> ds.k.attrs["units"], ds.time.attrs["units"]
        ('N m/rad', 's')
        """
        import json

        import xarray as xr

        from vibrissa import provenance
        from vibrissa.model import automaton as A
        from vibrissa.model import metrics as MET

        u = provenance.udunits
        data: dict[str, Any] = {}
        for sig in _columns(self.scenario) + A.OUTPUTS:
            data[sig.name] = xr.Variable(("time",), np.asarray(getattr(self, sig.name), dtype=float),
                                         {"long_name": sig.long_name, "units": u(sig.unit)})
        for name, unit, what in (("q", "rad", "generalized coordinates"), ("dq", "rad/s", "their rates")):
            data[name] = xr.Variable(("time", "coordinate"), np.asarray(getattr(self, name), dtype=float),
                                     {"long_name": f"the plant's {what}", "units": u(unit)})
        for ev in A.EVENTS:
            data[ev.record] = xr.Variable((f"{ev.name}_event",), np.asarray(getattr(self, ev.record), dtype=float),
                                          {"long_name": f"times of the {ev.name} events: {ev.description}",
                                           "units": "s"})
        data["mode_times"] = xr.Variable(("mode_change",), np.asarray(self.mode_times, dtype=float),
                                         {"long_name": "times from which modes[i] holds", "units": "s"})
        if len(self.modes) == len(self.mode_times):
            data["modes"] = xr.Variable(("mode_change",), np.array(list(self.modes), dtype=object),
                                        {"long_name": "automaton mode from mode_times[i] on"})
        for name, value in (self.metrics or {}).items():
            m = MET.BY_NAME.get(name)
            is_count = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
            data[f"metric_{name}"] = xr.Variable((), np.int64(value) if is_count else float(value),
                                                 {"long_name": m.long_name if m else name,
                                                  "units": u(m.units) if m else "1"})
        coords = {"time": xr.Variable(("time",), np.asarray(self.t, dtype=float),
                                      {"long_name": "time", "standard_name": "time", "units": "s",
                                       "axis": "T"}),
                  "coordinate": xr.Variable(("coordinate",), np.array(list(self.coordinates), dtype=object),
                                            {"long_name": "name of the generalized coordinate"})}
        sc = self.scenario
        where = f"{sc.mode} case" if getattr(sc, "mode", None) else "custom case"
        call = provenance.describe_call("vibrissa.simulate", ["scenario"])
        attrs = provenance.global_attrs(
            f"vibrissa closed-loop trajectory of the {where}, adaptor {sc.adaptor}", call,
            self.options, {"scenario": sc.to_json(), "status": self.status, "message": self.message,
                           "stats": json.dumps(self.stats),
                           "metrics_computed": int(self.metrics is not None)})
        if self.vibrissa_version is not None:  # the version that computed it, not the writer's
            attrs["vibrissa_version"] = self.vibrissa_version
        else:
            attrs.pop("vibrissa_version", None)
        if self.t_stop is not None:
            attrs["t_stop"] = float(self.t_stop)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    @classmethod
    def from_xarray(cls, ds: "xarray.Dataset") -> "Trajectory":
        """Inverse of :meth:`to_xarray` (e.g. of a netCDF file written by :meth:`save`); a
        dataset that is not such a trajectory is a ValueError naming what is wrong."""
        import xarray as xr

        if not isinstance(ds, xr.Dataset):
            raise TypeError(f"Trajectory.from_xarray needs an xarray.Dataset, got {type(ds).__name__}")
        try:
            tr = cls._from_xarray(ds)
        except Exception as exc:
            raise _refused("the dataset", "Trajectory.to_xarray", exc) from None
        tr._check_consistent("the dataset")
        return tr

    @classmethod
    def _from_xarray(cls, ds: "xarray.Dataset") -> "Trajectory":
        import json

        from vibrissa.model import automaton as A
        from vibrissa.options import option_names
        from vibrissa.scenario import Scenario

        if "time" not in ds.coords:  # else ds["time"] would be xarray's default index 0, 1, ...
            raise ValueError("the dataset has no 'time' coordinate")
        col = {sig.name: np.asarray(ds[sig.name].values, dtype=float) for sig in _columns() + A.OUTPUTS}
        col.update({n: np.asarray(ds[n].values, dtype=float) for n in ("q", "dq") if n in ds})
        times = {ev.record: np.asarray(ds[ev.record].values, dtype=float) for ev in A.EVENTS
                 if ev.record in ds}
        metrics = None
        if int(ds.attrs.get("metrics_computed", 0)):
            metrics = {}
            for name in ds.data_vars:
                if str(name).startswith("metric_"):
                    v = ds[name].values.item()
                    metrics[str(name)[len("metric_"):]] = int(v) if isinstance(v, int) else float(v)
        options = {n: ds.attrs[f"solver_{n}"] for n in option_names() if f"solver_{n}" in ds.attrs}
        options = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in options.items()}
        modes = tuple(str(m) for m in ds["modes"].values) if "modes" in ds else ()
        return cls(t=np.asarray(ds["time"].values, dtype=float), **col, **times,
                   status=str(ds.attrs["status"]), stats=json.loads(ds.attrs["stats"]),
                   scenario=Scenario.from_json(ds.attrs["scenario"]), options=options,
                   message=str(ds.attrs.get("message", "ok")),
                   mode_times=np.asarray(ds["mode_times"].values, dtype=float), modes=modes,
                   metrics=metrics, vibrissa_version=ds.attrs.get("vibrissa_version"),
                   t_stop=float(ds.attrs["t_stop"]) if "t_stop" in ds.attrs else None)
