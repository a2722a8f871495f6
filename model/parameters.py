"""The closed loop's numeric parameter vector and state: names, SI units and layout.

The generated C code and the extension take the parameters of one scenario as a
flat ``float64`` vector ``p`` and the state as ``x``. Their layout depends on the plant
(:mod:`vibrissa.model.plants`) and is fixed by :class:`Layout` and nowhere else:

* ``p`` = (the plant's parameters in its order, the controller and signal scalars
  :data:`CONTROL`, the noise blocks), so that the rod's vector is what it always was;
* ``x`` = (q, q', k): the plant's generalized coordinates, their rates and the gain.

:mod:`vibrissa.codegen` writes a layout into ``generated/.../vib_model.h``
(``VIB_P_<NAME>`` indices) and :class:`vibrissa.Scenario` packs it. The module-level
names (``SCALARS``, ``NP``, ``INDEX``, ``NX``, ...) are the rod's layout, the default.

Units are SI; angles are in rad, ``kappa`` in s (it makes ``kappa d/dt`` a
dimensionless operator, as the paper says: "just guaranteeing dimensions").
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

from . import automaton as _A

if TYPE_CHECKING:
    from .plants import Plant

#: Maximum number of sinusoidal output-noise components a scenario may carry.
NOISE_MAX = 16

#: (name, unit) of the controller's and the signals' scalars, after the plant's.
CONTROL: tuple[tuple[str, str], ...] = (
    ("F_amp", "N"),         # permanent excitation amplitude
    ("F_omega", "rad/s"),   # permanent excitation angular frequency
    ("gust_amp", "N"),      # gust amplitude
    ("gust_time", "s"),     # gust centre
    ("gust_width", "s"),    # gust width
    ("ref_amp", "rad"),     # reference amplitude
    ("ref_freq", "Hz"),     # reference frequency
    ("lam", "rad"),         # tube radius lambda
    ("gamma", "N*m/(rad^3*s)"),  # adaptation gain of the square law (k in N*m/rad)
    ("sigma", "1/s"),       # decay rate of k
    ("t_d", "s"),           # dwell time inside the tube before decay
    ("dual_switch", "rad"), # distance from the tube where the dual law changes exponent
    ("kappa", "s"),         # derivative weight of the lambda-tracker
)


@dataclass(frozen=True)
class Layout:
    """Parameter vector and state layout of the closed loop of one plant.

    Attributes
    ----------
    plant : Plant
    scalars : tuple of (name, unit)
        The scalar parameters in vector order: the plant's, then :data:`CONTROL`.
    state : tuple of Signal
        x = (q, q', k): coordinates (rad), rates ``d<name>`` (rad/s), the gain.
    output_coordinate : int or None
        The index of the coordinate that is the output y (None if y is not one
        coordinate: the tube chart then does not apply).
    """

    plant: "Plant"
    scalars: tuple[tuple[str, str], ...] = field(init=False)
    state: tuple[_A.Signal, ...] = field(init=False)
    output_coordinate: int | None = field(init=False)

    def __post_init__(self) -> None:
        pl = self.plant
        clash = sorted(set(pl.parameter_names) & {n for n, _ in CONTROL})
        if clash:
            raise ValueError(f"plant {pl.name!r}: parameter names {clash} are the controller's")
        object.__setattr__(self, "scalars", tuple((p.name, p.unit) for p in pl.parameters) + CONTROL)
        names = pl.coordinate_names or tuple((f"coordinate {q}", f"rate of {q}") for q in pl.coordinates)
        coords = tuple(_A.Signal(q, "rad", n[0]) for q, n in zip(pl.coordinates, names))
        rates = tuple(_A.Signal(f"d{q}", "rad/s", n[1]) for q, n in zip(pl.coordinates, names))
        object.__setattr__(self, "state", coords + rates + (_A.GAIN_SIGNAL,))
        object.__setattr__(self, "output_coordinate", pl.output_coordinate())

    # --- parameters
    @property
    def scalar_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.scalars)

    @property
    def units(self) -> dict[str, str]:
        return dict(self.scalars)

    @property
    def index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.scalar_names)}

    @property
    def noise_amp(self) -> int:
        """Offset of the noise amplitudes (rad); angular frequencies (rad/s) and phases
        (rad) follow, NOISE_MAX entries each."""
        return len(self.scalars)

    @property
    def noise_omega(self) -> int:
        return self.noise_amp + NOISE_MAX

    @property
    def noise_phase(self) -> int:
        return self.noise_omega + NOISE_MAX

    @property
    def np(self) -> int:
        """Length of the parameter vector."""
        return self.noise_phase + NOISE_MAX

    def unpack(self, p):
        """The named scalars of a (symbolic or numeric) parameter vector ``p`` as a dict,
        and its noise blocks (amplitudes rad, angular frequencies rad/s, phases rad)."""
        par = {name: p[i] for i, name in enumerate(self.scalar_names)}
        a, w, f = self.noise_amp, self.noise_omega, self.noise_phase
        return par, (p[a:a + NOISE_MAX], p[w:w + NOISE_MAX], p[f:f + NOISE_MAX])

    # --- state
    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return len(self.plant.coordinates)

    @property
    def nx(self) -> int:
        return len(self.state)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.state)

    @property
    def gain_index(self) -> int:
        return self.nx - 1

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The signals a metric may reduce, in C index order: the state, then the
        closed-loop outputs (:data:`vibrissa.model.automaton.OUTPUTS`)."""
        return self.state_names + tuple(s.name for s in _A.OUTPUTS)

    def signal_index(self, name: str) -> int:
        """Index of a signal in :attr:`signal_names`; ``phi`` and ``dphi`` (the rod's
        names, used by the metric declarations) also name the output coordinate and its
        rate of any plant whose output is a coordinate."""
        names = self.signal_names
        if name in names:
            return names.index(name)
        j = self.output_coordinate
        if j is not None and name in ("phi", "dphi"):
            return j if name == "phi" else self.n + j
        raise ValueError(f"plant {self.plant.name!r} has no signal {name!r}; its signals are {list(names)}")


@lru_cache(maxsize=32)
def layout(plant: "Plant | None" = None) -> Layout:
    """The :class:`Layout` of ``plant`` (default: the rod)."""
    if plant is None:
        from .plants import rod

        plant = rod()
    return Layout(plant)


ROD = layout()

#: The rod's layout (the default plant), as plain names.
SCALARS: tuple[tuple[str, str], ...] = ROD.scalars
SCALAR_NAMES: tuple[str, ...] = ROD.scalar_names
UNITS: dict[str, str] = ROD.units
NOISE_AMP, NOISE_OMEGA, NOISE_PHASE, NP = ROD.noise_amp, ROD.noise_omega, ROD.noise_phase, ROD.np
INDEX: dict[str, int] = ROD.index
STATE_NAMES: tuple[str, ...] = ROD.state_names
NX = ROD.nx

#: Adaptor modes and adaptors (the index is the integer code of the generated C):
#: declared in :mod:`vibrissa.model.automaton`.
MODES: tuple[str, ...] = tuple(m.name for m in _A.MODES)
ADAPTORS: tuple[str, ...] = tuple(a.name for a in _A.AUTOMATA)


def unpack(p):
    """:meth:`Layout.unpack` of the rod's layout."""
    return ROD.unpack(p)
