"""One simulation case: plant, excitation, reference, controller, adaptor, noise.

All quantities are SI; angles are in rad (the paper's "lambda = 0.2 deg" is read as
0.2 rad, see the README), ``kappa`` is in s. The defaults are the paper's numbers.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any, Iterable, Mapping

import numpy as np

from vibrissa.model import parameters as P
from vibrissa.noise import NoiseComponents, check_noise
from vibrissa.options import as_choice, as_flag, as_real, show

#: References of the paper's modes of operation, eqs. (4)-(6): (ref_amp rad, ref_freq Hz).
PAPER_MODES: dict[str, tuple[float, float]] = {
    "passive": (0.0, 0.0),
    "exploratory": (0.8, 5.0),
    "foveal": (0.2, 25.0),
}

#: Key of the package version in a scenario's JSON (see vibrissa.provenance).
_VERSION_KEY = "vibrissa_version"

# Fields that must be > 0 and fields that must be >= 0.
_POSITIVE = ("m", "L", "a", "lam", "gamma", "sigma", "t_d", "kappa", "t_end",
             "dual_switch", "gust_width")
_NON_NEGATIVE = ("c", "d", "g", "ref_freq", "F_omega")
_RULES = {**{n: "finite and > 0" for n in _POSITIVE}, **{n: "finite and >= 0" for n in _NON_NEGATIVE}}


@dataclass(frozen=True)
class Scenario:
    """A closed-loop case in SI units (angles in rad).

    Parameters
    ----------
    m, c, d, L, a, g
        Rod mass (kg), support spring (N/m) and damper (N s/m) at height ``a`` (m)
        above the pivot, rod length (m), gravity (m/s^2).
    F_amp, F_omega, gust_amp, gust_time, gust_width
        Tip force F(t) = F_amp cos(F_omega t) + gust_amp exp(-((t - gust_time)/gust_width)^2),
        in N, rad/s and s.
    ref_amp, ref_freq
        Reference y_ref(t) = ref_amp sin(2 pi ref_freq t), rad and Hz.
    adaptor
        ``'monotone'`` (3), ``'decay'`` (9) or ``'dual'`` (two exponents).
    lam, gamma, sigma, t_d, dual_switch, kappa, k0
        Tube radius (rad), adaptation gain, decay rate (1/s), dwell time (s), distance
        from the tube where the dual law changes exponent (rad), derivative weight (s),
        initial gain (N m/rad).
    phi0, dphi0, t_end
        Initial angle (rad) and rate (rad/s), horizon (s).
    noise
        Output noise as ``((amplitude rad, omega rad/s, phase rad), ...)``; must satisfy
        eq. (8), sum |a_i| < lam, unless ``allow_noise_over_bound`` is set.
    allow_noise_over_bound
        Explicit opt-out of the bound check (8), to demonstrate what the paper warns
        about: the loop then lambda-tracks y_ref - n.

    Examples
    --------
    >>> s = Scenario.paper("foveal", adaptor="dual")
    >>> (s.ref_amp, s.ref_freq, s.adaptor)
    (0.2, 25.0, 'dual')
    >>> Scenario.from_dict(s.to_dict()) == s
    True
    """

    m: float = 0.003
    c: float = 5.7
    d: float = 0.2
    L: float = 0.04
    a: float = 0.004
    g: float = 9.81
    F_amp: float = 0.1
    F_omega: float = 1.0
    gust_amp: float = 2.0
    gust_time: float = 20.0
    gust_width: float = 1.0
    ref_amp: float = 0.0
    ref_freq: float = 0.0
    adaptor: str = "monotone"
    lam: float = 0.2
    gamma: float = 50.0
    sigma: float = 0.2
    t_d: float = 1.0
    dual_switch: float = 1.0
    kappa: float = 1.0
    k0: float = 0.0
    phi0: float = 0.0
    dphi0: float = 0.0
    t_end: float = 40.0
    noise: NoiseComponents = field(default=())
    allow_noise_over_bound: bool = False

    def __post_init__(self) -> None:
        # every field converted to its type and range-checked here (the value checks of
        # vibrissa.options): Python floats, a str adaptor, a bool, the noise as a tuple
        for f in fields(self):
            if f.name in ("adaptor", "noise", "allow_noise_over_bound"):
                continue
            rule = _RULES.get(f.name, "finite")
            value = as_real(f"Scenario.{f.name}", getattr(self, f.name), rule)
            if not math.isfinite(value):
                raise ValueError(f"Scenario.{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, value)
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"Scenario.{name} must be > 0, got {getattr(self, name)!r}")
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0.0:
                raise ValueError(f"Scenario.{name} must be >= 0, got {getattr(self, name)!r}")
        object.__setattr__(self, "adaptor", as_choice("Scenario.adaptor", self.adaptor, P.ADAPTORS))
        object.__setattr__(self, "allow_noise_over_bound",
                           as_flag("Scenario.allow_noise_over_bound", self.allow_noise_over_bound))
        noise = check_noise(self.noise, self.lam, allow_over_bound=self.allow_noise_over_bound,
                            field_name="Scenario.noise")
        object.__setattr__(self, "noise", noise)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls, mode: str, adaptor: str = "monotone", **changes: Any) -> "Scenario":
        """The paper's case for a mode of operation: ``passive`` (4), ``exploratory`` (5)
        or ``foveal`` (6), with the given adaptor and any further field changes."""
        ref_amp, ref_freq = PAPER_MODES[as_choice("mode", mode, tuple(PAPER_MODES))]
        return cls(**{"ref_amp": ref_amp, "ref_freq": ref_freq, "adaptor": adaptor, **changes})

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        _refuse_unknown(changes)
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ properties
    @property
    def mode(self) -> str | None:
        """The paper mode whose reference this scenario uses, or None."""
        for name, ref in PAPER_MODES.items():
            if (self.ref_amp, self.ref_freq) == ref or (name == "passive" and self.ref_amp == 0.0):
                return name
        return None

    @property
    def adaptor_code(self) -> int:
        """Integer code of the adaptor in the generated C code."""
        return P.ADAPTORS.index(self.adaptor)

    @property
    def J0(self) -> float:
        """Moment of inertia about the pivot, m L^2 / 3 (kg m^2)."""
        return self.m * self.L**2 / 3.0

    @property
    def noise_bound(self) -> float:
        """sum |a_i|, the bound on ||n||_inf used by eq. (8) (rad)."""
        return float(sum(abs(a) for a, _, _ in self.noise))

    def to_vector(self) -> np.ndarray:
        """The flat parameter vector (float64, length ``NP``) the C code takes."""
        p = np.zeros(P.NP)
        for i, name in enumerate(P.SCALAR_NAMES):
            p[i] = getattr(self, name)
        for j, (amp, omega, phase) in enumerate(self.noise):
            p[P.NOISE_AMP + j] = amp
            p[P.NOISE_OMEGA + j] = omega
            p[P.NOISE_PHASE + j] = phase
        return p

    @property
    def x0(self) -> np.ndarray:
        """Initial closed-loop state (phi rad, dphi rad/s, k N m/rad)."""
        return np.array([self.phi0, self.dphi0, self.k0])

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready mapping of every field."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["noise"] = [list(c) for c in self.noise]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Scenario":
        """Inverse of :meth:`to_dict`; absent fields take the defaults, unknown keys are
        refused by name, and anything but a mapping is refused (ValueError). The package
        version that :meth:`to_json` records (``vibrissa_version``) is provenance, not a
        field, and is ignored."""
        if not isinstance(data, Mapping):
            raise ValueError(f"a Scenario must be given as a mapping of its field names to values "
                             f"(a JSON object), got {show(data)}")
        if _VERSION_KEY in data:
            data = {k: v for k, v in data.items() if k != _VERSION_KEY}
        _refuse_unknown(data)
        return cls(**data)

    def to_json(self, **kwargs: Any) -> str:
        """The fields as JSON, with the writing package's version under ``vibrissa_version``
        (ignored by :meth:`from_json`; files without it load as well)."""
        from vibrissa.provenance import version

        return json.dumps({**self.to_dict(), _VERSION_KEY: version()}, **kwargs)

    @classmethod
    def from_json(cls, text: str | bytes) -> "Scenario":
        """Inverse of :meth:`to_json`: a JSON object of field names (ValueError for invalid
        JSON or anything but an object)."""
        if not isinstance(text, (str, bytes, bytearray)):
            raise ValueError(f"Scenario.from_json needs JSON text (str or bytes), got {show(text)}")
        try:
            data = json.loads(text)
        except ValueError as exc:  # JSONDecodeError, bad UTF-8, ints over 4300 digits
            raise ValueError(f"a Scenario JSON must be valid JSON: {exc}") from None
        return cls.from_dict(data)


def _refuse_unknown(names: Mapping[Any, Any]) -> None:
    known = {f.name for f in fields(Scenario)}
    unknown = [k for k in names if k not in known]
    if unknown:
        raise ValueError(f"Scenario has no field {show(unknown[0])}")


def scenario_fields() -> Iterable[str]:
    """Names of the Scenario fields."""
    return tuple(f.name for f in fields(Scenario))
