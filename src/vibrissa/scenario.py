"""One simulation case: plant, excitation, reference, controller, adaptor, noise.

All quantities are SI; angles are in rad (the paper's "lambda = 0.2 deg" is read as
0.2 rad, see the README), ``kappa`` is in s. The defaults are the paper's numbers.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np

from vibrissa.model import parameters as P
from vibrissa.noise import NoiseComponents, check_noise
from vibrissa.options import as_choice, as_flag, as_real, show

if TYPE_CHECKING:
    from vibrissa.model.parameters import Layout
    from vibrissa.model.plants import Plant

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
        Initial angle (rad) and rate (rad/s) of the plant's first coordinate (the rod's
        angle; the base angle of a chain: the other coordinates start at rest, 0),
        horizon (s).
    plant
        The plant (:func:`vibrissa.plants.plant`): ``'rod'`` (eq. (1), the default),
        ``'elastic:N'`` (N segments), ``'elastic:N:tip'``, or the name of a plant given
        to :func:`vibrissa.compile`. Its parameters named like the fields above
        (m, c, d, L, a, g) take those fields' values.
    plant_params
        Values of the plant's other parameters, e.g. ``{'k_bend': 0.02}`` (SI); absent
        ones take the plant's defaults. They are also readable as attributes
        (``s.k_bend``) and are keywords of :meth:`paper` and :meth:`replace`.
    allow_not_class2
        Explicit opt-out of the class-(2) check of the plant (relative degree two,
        positive high-frequency gain, minimum phase) that :func:`vibrissa.simulate`
        makes, for studying what goes wrong without it.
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
    plant: str = "rod"
    plant_params: PlantParams = field(default=())
    allow_not_class2: bool = False

    def __post_init__(self) -> None:
        # every field converted to its type and range-checked here (the value checks of
        # vibrissa.options): Python floats, a str adaptor, a bool, the noise as a tuple
        for f in fields(self):
            if f.name in _NOT_REAL:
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
        object.__setattr__(self, "allow_not_class2", as_flag("Scenario.allow_not_class2", self.allow_not_class2))
        object.__setattr__(self, "plant_params", _check_plant(self))

    def __getattr__(self, name: str) -> float:
        # the plant's own parameters (plant_params, else the plant's default) as attributes
        if name.startswith("_") or "plant_params" not in self.__dict__:
            raise AttributeError(name)
        values = self.plant_values
        if name in values:
            return values[name]
        raise AttributeError(f"'Scenario' object has no attribute {name!r}")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls, mode: str, adaptor: str = "monotone", **changes: Any) -> "Scenario":
        """The paper's case for a mode of operation: ``passive`` (4), ``exploratory`` (5)
        or ``foveal`` (6), with the given adaptor and any further field changes."""
        ref_amp, ref_freq = PAPER_MODES[as_choice("mode", mode, tuple(PAPER_MODES))]
        return cls().replace(**{"ref_amp": ref_amp, "ref_freq": ref_freq, "adaptor": adaptor, **changes})

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some fields changed (validated again); the plant's own parameters
        (e.g. ``k_bend``) may be given by name too. A change of ``plant`` keeps
        ``plant_params`` (unless given), which the new plant must have."""
        known = _FIELD_NAMES
        plant_spec = changes.get("plant", self.plant)
        extra = {k: changes.pop(k) for k in list(changes) if k not in known}
        if extra:
            names = _plant_parameter_names(plant_spec)
            unknown = [k for k in extra if k not in names]
            if unknown:
                raise ValueError(f"Scenario has no field {show(unknown[0])}"
                                 + (f" (plant {plant_spec!r} has parameters {list(names)})" if names else ""))
            base = dict(changes.get("plant_params", self.plant_params))
            base.update(extra)
            changes["plant_params"] = base
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ the plant
    @property
    def plant_model(self) -> "Plant":
        """The :class:`vibrissa.plants.Plant` this scenario runs."""
        from vibrissa.model.plants import plant

        return plant(self.plant)

    @property
    def plant_values(self) -> dict[str, float]:
        """Every parameter of the plant (SI), by name: the fields m, c, d, L, a, g for
        those names, ``plant_params``, else the plant's defaults."""
        pl = self.plant_model
        out = pl.defaults
        out.update({k: getattr(self, k) for k in out if k in _FIELD_NAMES})
        out.update(dict(self.plant_params))
        return out

    @property
    def layout(self) -> "Layout":
        """The parameter and state layout of the plant's closed loop."""
        from vibrissa.model.parameters import layout

        return layout(self.plant_model)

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
        """The flat parameter vector (float64, length ``layout.np``) the C code takes."""
        lay = self.layout
        p = np.zeros(lay.np)
        values = self.plant_values
        for i, name in enumerate(lay.scalar_names):
            p[i] = values[name] if name in values else getattr(self, name)
        for j, (amp, omega, phase) in enumerate(self.noise):
            p[lay.noise_amp + j] = amp
            p[lay.noise_omega + j] = omega
            p[lay.noise_phase + j] = phase
        return p

    @property
    def x0(self) -> np.ndarray:
        """Initial closed-loop state x = (q, q', k): the first coordinate at phi0 (rad)
        with rate dphi0 (rad/s), the others at rest (0), the gain k0 (N m/rad)."""
        lay = self.layout
        x = np.zeros(lay.nx)
        x[0], x[lay.n], x[-1] = self.phi0, self.dphi0, self.k0
        return x

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready mapping of every field."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["noise"] = [list(c) for c in self.noise]
        out["plant_params"] = dict(self.plant_params)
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
        except RecursionError:
            raise ValueError("a Scenario JSON must be an object of field values, got arrays or "
                             "objects nested too deeply to read") from None
        return cls.from_dict(data)


def read_scenario(path: str | os.PathLike[str], what: str = "scenario file") -> "Scenario":
    """The Scenario in the JSON file ``path``; every failure (unreadable, not UTF-8,
    not a valid scenario) is a ValueError starting with ``what`` and the path (the
    command line passes its flag, ``--scenario``)."""
    where = f"{what} {os.fspath(path)!r}"
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{where} is not UTF-8 text") from None
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    try:
        return Scenario.from_json(text)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


#: ``plant_params`` as stored: (name, value) pairs in the plant's parameter order.
PlantParams = tuple[tuple[str, float], ...]

_NOT_REAL = ("adaptor", "noise", "allow_noise_over_bound", "plant", "plant_params", "allow_not_class2")


def _plant_parameter_names(spec: Any) -> tuple[str, ...]:
    """The names a scenario's plant_params may hold for plant ``spec`` (() if unknown)."""
    from vibrissa.model.plants import plant

    try:
        return tuple(n for n in plant(spec).parameter_names if n not in _FIELD_NAMES)
    except ValueError:
        return ()


def check_parameter_names(pl: Any) -> None:
    """Refuse (ValueError) a plant whose parameters are named like Scenario fields other
    than the rod's physical ones (m, c, d, L, a, g, which take those fields' values): the
    field's value would replace the parameter's silently (a parameter ``k0`` would be the
    initial gain, ``t_end`` the horizon)."""
    from vibrissa.model.plant import PLANT_PARAMETERS

    clash = sorted(set(pl.parameter_names) & (_FIELD_NAMES - set(PLANT_PARAMETERS)))
    if clash:
        raise ValueError(f"plant {pl.name!r}: parameter names {clash} are Scenario fields; rename "
                         f"them (only {', '.join(PLANT_PARAMETERS)} are shared with the Scenario)")


def _check_plant(sc: "Scenario") -> PlantParams:
    """Scenario.plant and Scenario.plant_params checked; plant_params normalised."""
    from vibrissa.model.plants import SPEC_FORMS, plant

    if not isinstance(sc.plant, str):
        raise ValueError(f"Scenario.plant must be a plant name ({SPEC_FORMS}), got {show(sc.plant)}")
    try:
        pl = plant(sc.plant)
    except ValueError as exc:  # the type kept: an UnknownPlantError stays one
        raise type(exc)(f"Scenario.plant: {exc}") from None
    check_parameter_names(pl)
    raw = sc.plant_params
    if isinstance(raw, Mapping):
        items = list(raw.items())
    else:
        try:
            items = [tuple(kv) for kv in raw]
        except TypeError:
            raise ValueError(f"Scenario.plant_params must be a mapping of parameter names to values, "
                             f"got {show(raw)}") from None
        if any(len(kv) != 2 for kv in items):
            raise ValueError("Scenario.plant_params must be a mapping of parameter names to values")
    own = tuple(n for n in pl.parameter_names if n not in _FIELD_NAMES)
    values = {}
    for name, v in items:
        if not isinstance(name, str):
            raise ValueError(f"Scenario.plant_params: parameter names must be strings, got {show(name)}")
        if name not in own:
            hint = (f"; {name} is the Scenario field Scenario.{name}" if name in _FIELD_NAMES
                    else f"; plant {pl.name!r} has {list(own) if own else 'no such parameters'}")
            raise ValueError(f"Scenario.plant_params: unknown parameter {show(name)}{hint}")
        values[name] = as_real(f"Scenario.plant_params[{name!r}]", v, "finite")
        if not math.isfinite(values[name]):
            raise ValueError(f"Scenario.plant_params[{name!r}] must be finite, got {v!r}")
    full = pl.defaults
    full.update({k: getattr(sc, k) for k in full if k in _FIELD_NAMES})
    full.update(values)
    try:
        pl.resolve(full)
    except ValueError as exc:
        raise ValueError(f"Scenario (plant {pl.name!r}): {exc}") from None
    return tuple((n, values[n]) for n in own if n in values)


def _refuse_unknown(names: Mapping[Any, Any]) -> None:
    known = {f.name for f in fields(Scenario)}
    unknown = [k for k in names if k not in known]
    if unknown:
        raise ValueError(f"Scenario has no field {show(unknown[0])}")


_FIELD_NAMES = frozenset(f.name for f in fields(Scenario))


def scenario_fields() -> Iterable[str]:
    """Names of the Scenario fields."""
    return tuple(f.name for f in fields(Scenario))
