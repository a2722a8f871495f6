"""The result of one closed-loop simulation, and the error a failed one raises."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


class SimulationError(RuntimeError):
    """A run that could not go on to ``t_end``.

    Attributes
    ----------
    t : float
        Time (s) where the integration stopped.
    state : numpy.ndarray
        State (phi rad, dphi rad/s, k N m/rad) there.
    reason : str
        Short status name: ``step_too_small``, ``max_steps``, ``nonfinite``, ``k_max``,
        ``max_events``, ``model_error``, ``no_memory``.
    message : str
        The integrator's explanation.
    trajectory : Trajectory or None
        What was computed up to ``t`` (values after it are NaN when ``t_eval`` was given).
    """

    def __init__(self, message: str, *, t: float, state: np.ndarray, reason: str,
                 trajectory: "Trajectory | None" = None):
        super().__init__(message)
        self.message = message
        self.t = float(t)
        self.state = np.asarray(state, dtype=float).copy()
        self.reason = reason
        self.trajectory = trajectory


@dataclass(frozen=True)
class Trajectory:
    """Closed-loop solution of one :class:`vibrissa.Scenario`.

    ``t`` (s) holds the accepted step points including every event point when the
    simulation ran with ``t_eval=None``, else the requested times. ``phi`` (rad), ``dphi``
    (rad/s), ``k`` (N m/rad) are the state, ``e`` (rad) the tracking error
    y - y_ref + n and ``u`` (N m) the control torque M_u. At an event time, ``u`` is
    the value of the mode after the event (right limit; M_u jumps where kdot does:
    decay start, and exits from decay).

    Event times (s): ``entries`` (t = 0 is listed when the error starts inside the
    tube), ``exits``, ``decay_starts`` and ``exponent_switches`` (dual adaptor, either
    direction). ``status`` is ``'ok'`` for a finished run; ``stats`` counts accepted and
    rejected steps, right-hand sides (nfev), Jacobians (njev), LU decompositions (nlu),
    events and more; ``options`` are the integrator options used.

    The automaton's mode sequence: ``modes[i]`` (a mode name of
    :data:`vibrissa.model.automaton.MODES`) holds from ``mode_times[i]`` on
    (``mode_times[0] = 0``); :meth:`intervals` turns it into time intervals.
    ``metrics`` holds the run metrics of ``docs/metrics.md`` when the simulation was
    asked for them (``metrics=True``), computed during the integration by the same code
    as the sweeps'.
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
        ``t_end`` defaults to the end of the run. Adjacent intervals are merged.

        >>> tr = Trajectory.__new__(Trajectory)
        >>> object.__setattr__(tr, "mode_times", np.array([0.0, 0.5, 2.0, 3.0]))
        >>> object.__setattr__(tr, "modes", ("grow_sq", "hold", "grow_sq", "hold"))
        >>> tr.intervals(inside=False, t_end=4.0)
        [(0.0, 0.5), (2.0, 3.0)]
        """
        from vibrissa.model import automaton as A

        if (inside is None) == (modes is None):
            raise ValueError("select the modes by exactly one of inside= or modes=")
        if modes is not None:
            wanted = {modes} if isinstance(modes, str) else set(modes)
            for m in wanted:
                A.mode(m)  # ValueError for an unknown name
        else:
            wanted = {m.name for m in A.MODES if m.inside == bool(inside)}
        end = float(self.t[-1]) if t_end is None else float(t_end)
        starts = [float(x) for x in self.mode_times] + [end]
        out: list[tuple[float, float]] = []
        for name, a, b in zip(self.modes, starts[:-1], starts[1:]):
            if name not in wanted or not b > a:
                continue
            if out and out[-1][1] == a:
                out[-1] = (out[-1][0], b)
            else:
                out.append((a, b))
        return out

    ARRAYS = ("t", "phi", "dphi", "k", "e", "u", "entries", "exits", "decay_starts",
              "exponent_switches", "mode_times")

    def save(self, path) -> Any:
        """Write the arrays, the scenario (JSON), stats and options to an ``.npz`` file.

        Returns the path written: like :func:`numpy.savez`, ``.npz`` is appended to a
        path that does not end in it (a file object is written to and returned)."""
        import json
        import os
        from pathlib import Path

        if not hasattr(path, "write"):
            path = os.fsdecode(os.fspath(path))
            path = Path(path if path.endswith(".npz") else path + ".npz")
        np.savez_compressed(
            path, **{name: getattr(self, name) for name in self.ARRAYS},
            scenario=np.array(self.scenario.to_json()), status=np.array(self.status),
            stats=np.array(json.dumps(self.stats)), options=np.array(json.dumps(self.options)),
            modes=np.array(json.dumps(list(self.modes))),
            metrics=np.array(json.dumps(self.metrics)))
        return path

    @classmethod
    def load(cls, path) -> "Trajectory":
        """Read a file written by :meth:`save`."""
        import json

        from vibrissa.scenario import Scenario

        with np.load(path, allow_pickle=False) as f:
            optional = {}
            if "modes" in f:  # files written before the mode sequence was recorded lack it
                optional["modes"] = tuple(json.loads(str(f["modes"])))
            if "metrics" in f:
                optional["metrics"] = json.loads(str(f["metrics"]))
            arrays = {name: f[name] for name in cls.ARRAYS if name in f}
            return cls(**arrays, status=str(f["status"]), stats=json.loads(str(f["stats"])),
                       scenario=Scenario.from_json(str(f["scenario"])),
                       options=json.loads(str(f["options"])), **optional)
