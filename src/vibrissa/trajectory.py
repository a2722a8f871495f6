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

    @property
    def state(self) -> np.ndarray:
        """(len(t), 3) array of (phi, dphi, k)."""
        return np.column_stack([self.phi, self.dphi, self.k])

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def __len__(self) -> int:
        return int(self.t.shape[0])

    ARRAYS = ("t", "phi", "dphi", "k", "e", "u", "entries", "exits", "decay_starts",
              "exponent_switches")

    def save(self, path) -> None:
        """Write the arrays, the scenario (JSON), stats and options to an ``.npz`` file."""
        import json

        np.savez_compressed(
            path, **{name: getattr(self, name) for name in self.ARRAYS},
            scenario=np.array(self.scenario.to_json()), status=np.array(self.status),
            stats=np.array(json.dumps(self.stats)), options=np.array(json.dumps(self.options)))

    @classmethod
    def load(cls, path) -> "Trajectory":
        """Read a file written by :meth:`save`."""
        import json

        from vibrissa.scenario import Scenario

        with np.load(path, allow_pickle=False) as f:
            return cls(**{name: f[name] for name in cls.ARRAYS}, status=str(f["status"]),
                       stats=json.loads(str(f["stats"])), scenario=Scenario.from_json(str(f["scenario"])),
                       options=json.loads(str(f["options"])))
