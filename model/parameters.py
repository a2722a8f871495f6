"""The closed loop's numeric parameter vector: names, SI units and layout.

The generated C code and the extension take the parameters of one scenario as a
flat ``float64`` vector ``p`` of length :data:`NP`.  Its layout is fixed here and
nowhere else; :mod:`vibrissa.codegen` writes it into ``generated/vib_model.h``
(``VIB_P_<NAME>`` indices) and :class:`vibrissa.Scenario` packs it.

Units are SI; angles are in rad, ``kappa`` in s (it makes ``kappa d/dt`` a
dimensionless operator, as the paper says: "just guaranteeing dimensions").
"""
from __future__ import annotations

from . import automaton as _A

#: Maximum number of sinusoidal output-noise components a scenario may carry.
NOISE_MAX = 16

#: (name, unit) of each scalar parameter, in vector order.
SCALARS: tuple[tuple[str, str], ...] = (
    ("m", "kg"),            # mass of the rod
    ("c", "N/m"),           # horizontal spring at the support
    ("d", "N*s/m"),         # horizontal damper at the support
    ("L", "m"),             # rod length (pivot to tip)
    ("a", "m"),             # height of spring and damper above the pivot
    ("g", "m/s^2"),         # gravity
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

SCALAR_NAMES: tuple[str, ...] = tuple(name for name, _ in SCALARS)
UNITS: dict[str, str] = dict(SCALARS)

#: Offsets of the noise blocks (amplitude rad, angular frequency rad/s, phase rad).
NOISE_AMP = len(SCALARS)
NOISE_OMEGA = NOISE_AMP + NOISE_MAX
NOISE_PHASE = NOISE_OMEGA + NOISE_MAX

#: Length of the parameter vector.
NP = NOISE_PHASE + NOISE_MAX

#: Index of each scalar parameter.
INDEX: dict[str, int] = {name: i for i, name in enumerate(SCALAR_NAMES)}

#: Closed-loop state names and size, adaptor modes and adaptors (the index is the
#: integer code of the generated C): declared in :mod:`vibrissa.model.automaton`.
STATE_NAMES: tuple[str, ...] = tuple(s.name for s in _A.STATE)
NX = len(STATE_NAMES)
MODES: tuple[str, ...] = tuple(m.name for m in _A.MODES)
ADAPTORS: tuple[str, ...] = tuple(a.name for a in _A.AUTOMATA)


def unpack(p):
    """The named scalars of a (symbolic or numeric) parameter vector ``p`` as a dict, and
    its noise blocks (amplitudes rad, angular frequencies rad/s, phases rad)."""
    par = {name: p[i] for i, name in enumerate(SCALAR_NAMES)}
    return par, (p[NOISE_AMP:NOISE_AMP + NOISE_MAX], p[NOISE_OMEGA:NOISE_OMEGA + NOISE_MAX],
                 p[NOISE_PHASE:NOISE_PHASE + NOISE_MAX])
