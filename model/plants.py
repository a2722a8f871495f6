"""Plants as data: a multi-body system with named parameters, one input, one output.

A :class:`Plant` describes a planar multi-body system (:mod:`vibrissa.model.mechanics`)
by

* its parameters (:class:`Parameter`: name, SI unit, default value, description);
* a *builder* ``build(par, F, M_u) -> MultibodySystem`` that places the links, springs,
  dampers, the disturbance F (N, the horizontal force at the tip) and the actuated input
  M_u (N m, the torque at the base joint), given the parameters ``par`` (name -> CasADi
  SX symbol or float);
* the names of its generalized coordinates, one per link in the order the builder adds
  the links (each a joint angle relative to the parent link, rad; see
  :mod:`~vibrissa.model.mechanics` for the conventions);
* the output map y(q, par) (default: the base angle, the first coordinate).

The rest point is q = 0 (every link upright), dq = 0, F = 0, M_u = 0; it must be an
equilibrium with y = 0 for the normal-form analysis (:func:`check_class2`).

Two plants are provided: :func:`rod` (the rigid rod of eq. (1), through the same
:func:`vibrissa.model.plant.vibrissa_system` as the rest of the package) and
:func:`elastic` (N rigid segments joined by rotational springs and dampers).

Examples
--------
A plant of your own is a :class:`Plant` with its :class:`Parameter` s and a builder;
the runnable example (described, checked, compiled and simulated) is in
:mod:`vibrissa.plants`.

The elastic two-segment whisker: base-angle output, non-empty zero dynamics (the
bending of the clamped whisker), minimum phase at the defaults; the tip angle as output
is not of class (2):

>>> report = elastic(links=2).check()
>>> report.zero_dynamics_dim, report.minimum_phase, report.failed
(2, True, ())
>>> [f.split(":")[0] for f in elastic(links=2, output="tip").check().failed]
['high-frequency gain G is not provably positive', 'zero dynamics not Hurwitz (not minimum phase)']
"""
from __future__ import annotations

import dataclasses
from functools import lru_cache
import math
import numbers
import re
import weakref
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .class2 import Class2Report, check_class2
from .mechanics import EquationsOfMotion, MultibodySystem, Scalar, link_chain
from .normal_form import IOModel
from .plant import PLANT_PARAMETERS, vibrissa_system
from .rational import NotRational, is_identically_zero

def _real(v) -> float | None:
    """v as a float if it is a real number (numpy scalars and 0-d arrays too, not bools
    or strings), else None."""
    if isinstance(v, (bool, np.bool_, str, bytes)):
        return None
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if not isinstance(v, numbers.Real):
        return None
    try:
        return float(v)
    except OverflowError:  # an int beyond double range
        return math.inf


#: ``build(par, F, M_u) -> MultibodySystem``: par maps parameter names to SX or floats,
#: F is the horizontal tip force (N), M_u the torque at the base joint (N m).
Builder = Callable[[Mapping[str, Scalar], Scalar, Scalar], MultibodySystem]

#: ``output(q, par) -> y``: the output (rad for an angle) from the coordinates q (SX
#: column, rad) and the parameters.
OutputMap = Callable[[ca.SX, Mapping[str, Scalar]], Scalar]


@dataclass(frozen=True)
class Parameter:
    """A named plant parameter.

    Attributes
    ----------
    name : str
        Identifier (used as the key of ``par`` in the builder).
    unit : str
        SI unit, written as in :mod:`vibrissa.model.parameters` (e.g. ``"N*m/rad"``).
    default : float
        Default value in that unit.
    description : str
        What it is.
    """

    name: str
    unit: str
    default: float
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"a parameter's name must be an identifier, got {self.name!r}")
        if not isinstance(self.unit, str):
            raise ValueError(f"parameter {self.name}: unit must be a string, got {self.unit!r}")
        d = self.default
        try:  # an int beyond double range (10**400) does not convert
            finite = math.isfinite(float(d))
        except (OverflowError, TypeError, ValueError):
            finite = False
        if isinstance(d, (bool, str, bytes)) or not isinstance(d, (int, float, np.integer, np.floating)) \
                or not finite:
            raise ValueError(f"parameter {self.name}: default must be a finite real number, got {d!r}")


def base_angle(q: ca.SX, par: Mapping[str, Scalar]) -> ca.SX:
    """Output map: the base joint's angle q[0] (rad) from the upright."""
    return q[0]


def tip_angle(q: ca.SX, par: Mapping[str, Scalar]) -> ca.SX:
    """Output map for a serial chain: the last link's absolute angle from the upright,
    the sum of all joint angles (rad)."""
    return ca.sum1(q)


#: id(plant) -> (a weak reference to it, its acceleration as a Function of (q, dq, its
#: parameters, F, Mu)): Lagrange's equations are derived once per plant, not at every call
#: (the generated C is the same, byte for byte; elastic:4's code is generated in 1.7 s
#: instead of 2.8 s)
_ACCELERATIONS: dict[int, tuple] = {}


@dataclass(frozen=True)
class Plant:
    """A plant: a multi-body system with named parameters, input M_u, disturbance F and
    an output map (module docstring).

    Attributes
    ----------
    name : str
        Identifier, e.g. ``"rod"`` or ``"elastic:3"``.
    parameters : tuple of Parameter
        In the order of the parameter vector p.
    build : Builder
        ``build(par, F, M_u) -> MultibodySystem``.
    coordinates : tuple of str
        Names of the generalized coordinates (joint angles, rad), one per link in the
        order the builder adds them.
    output : OutputMap or None
        ``y = output(q, par)``; ``None`` is the base angle q[0].
    output_unit : str
        Unit of y.
    description : str
        One line on what the plant is.
    validate : callable or None
        ``validate(values)`` raises ``ValueError`` for a numeric parameter set that is
        outside the model's domain (called by :meth:`resolve`).
    coordinate_names : tuple of (str, str)
        Long names of each coordinate and of its rate (for the state's metadata, e.g.
        netCDF ``long_name``); default "coordinate <name>", "rate of <name>".
    """

    name: str
    parameters: tuple[Parameter, ...]
    build: Builder
    coordinates: tuple[str, ...]
    output: OutputMap | None = None
    output_unit: str = "rad"
    description: str = ""
    validate: Callable[[Mapping[str, float]], None] | None = field(default=None, compare=False)
    coordinate_names: tuple[tuple[str, str], ...] = ()

    #: Name and unit of the actuated input and of the disturbance.
    input_name = "M_u"
    input_unit = "N*m"
    disturbance_name = "F"
    disturbance_unit = "N"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"a plant's name must be a non-empty string, got {self.name!r}")
        if isinstance(self.parameters, (str, bytes)) or not isinstance(self.parameters, Iterable):
            raise ValueError(f"plant {self.name!r}: parameters must be a list of Parameter objects")
        object.__setattr__(self, "parameters", tuple(self.parameters))  # a generator read once
        if not all(isinstance(p, Parameter) for p in self.parameters):
            raise ValueError(f"plant {self.name!r}: parameters must be Parameter objects")
        if not callable(self.build):
            raise ValueError(f"plant {self.name!r}: build must be a function build(par, F, M_u)")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"plant {self.name!r}: duplicate parameter names in {names}")
        if isinstance(self.coordinates, (str, bytes)) or not isinstance(self.coordinates, Iterable):
            raise ValueError(f"plant {self.name!r}: coordinates must be a list of names, e.g. "
                             f"('phi',), got {self.coordinates!r}")
        object.__setattr__(self, "coordinates", tuple(self.coordinates))
        if not all(isinstance(c, str) and c.strip() for c in self.coordinates):
            raise ValueError(f"plant {self.name!r}: coordinate names must be non-empty strings, "
                             f"got {self.coordinates}")
        if not self.coordinates or len(set(self.coordinates)) != len(self.coordinates):
            raise ValueError(f"plant {self.name!r}: coordinate names must be non-empty and "
                             f"unique, got {self.coordinates}")
        pairs = self.coordinate_names
        rule = (f"plant {self.name!r}: coordinate_names needs one (name, rate name) pair of strings "
                f"per coordinate ({len(self.coordinates)}), got {pairs!r}")
        if isinstance(pairs, (str, bytes)) or not isinstance(pairs, Iterable):
            raise ValueError(rule)
        pairs = tuple(pairs)
        if pairs and (len(pairs) != len(self.coordinates) or not all(
                not isinstance(p, (str, bytes)) and isinstance(p, Iterable) and len(tuple(p)) == 2
                and all(isinstance(n, str) and n.strip() for n in p) for p in pairs)):
            raise ValueError(rule)
        object.__setattr__(self, "coordinate_names", tuple(tuple(p) for p in pairs))

    # -- parameters ------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of generalized coordinates (the state has 2 n entries)."""
        return len(self.coordinates)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Parameter names in vector order."""
        return tuple(p.name for p in self.parameters)

    @property
    def defaults(self) -> dict[str, float]:
        """Default parameter values (SI), by name."""
        return {p.name: float(p.default) for p in self.parameters}

    @property
    def units(self) -> dict[str, str]:
        """SI unit of each parameter, by name."""
        return {p.name: p.unit for p in self.parameters}

    def resolve(self, values: Mapping[str, float] | None = None) -> dict[str, float]:
        """The defaults updated by ``values`` (SI), checked: unknown names and
        non-finite values raise ``ValueError``, as does :attr:`validate`."""
        out = self.defaults
        if values is not None and not isinstance(values, Mapping):
            raise ValueError(f"plant {self.name!r}: parameter values must be a mapping of names "
                             f"to numbers (a dict), got {type(values).__name__}")
        for k, v in (values or {}).items():
            if k not in out:
                raise ValueError(f"plant {self.name!r} has no parameter {k!r}; "
                                 f"its parameters are {list(out)}")
            x = _real(v)
            if x is None:
                raise ValueError(f"plant {self.name!r}: parameter {k} must be a real number (SI), got {v!r}")
            if not math.isfinite(x):
                raise ValueError(f"plant {self.name!r}: parameter {k} = {v} is not finite")
            out[k] = x
        if self.validate is not None:
            self.validate(out)
        return out

    def symbols(self) -> dict[str, ca.SX]:
        """Fresh SX symbols for the parameters, by name (in vector order)."""
        return {name: ca.SX.sym(name) for name in self.parameter_names}

    # -- derived variants --------------------------------------------------------------
    def with_defaults(self, **values: float) -> "Plant":
        """A copy with changed default values (SI)."""
        self.resolve(values)
        params = tuple(dataclasses.replace(p, default=float(values[p.name]))
                       if p.name in values else p for p in self.parameters)
        return dataclasses.replace(self, parameters=params)

    def with_output(self, output: OutputMap, name: str, unit: str = "rad") -> "Plant":
        """A copy with another output map ``y = output(q, par)``."""
        return dataclasses.replace(self, output=output, name=name, output_unit=unit)

    # -- mechanics ---------------------------------------------------------------------
    def system(self, par: Mapping[str, Scalar] | None = None, F: Scalar = 0.0,
               Mu: Scalar = 0.0) -> MultibodySystem:
        """The multi-body system for parameters ``par`` (default: the defaults),
        tip force ``F`` (N) and base torque ``Mu`` (N m)."""
        par = self.defaults if par is None else par
        self._check_parameters(par)
        try:
            sys = self.build(par, F, Mu)
        except Exception as exc:  # noqa: BLE001 - a user's builder: report it as the plant's
            raise ValueError(f"plant {self.name!r}: its builder failed ({type(exc).__name__}: "
                             f"{exc})") from exc
        if not isinstance(sys, MultibodySystem):
            raise ValueError(f"plant {self.name!r}: the builder must return a MultibodySystem, "
                             f"got {type(sys).__name__}")
        if len(sys.links) != self.n:
            raise ValueError(f"plant {self.name!r}: the builder made {len(sys.links)} links "
                             f"but {self.n} coordinates are declared")
        return sys

    def equations(self, par: Mapping[str, Scalar] | None = None, q: ca.SX | None = None,
                  dq: ca.SX | None = None, F: Scalar = 0.0,
                  Mu: Scalar = 0.0) -> EquationsOfMotion:
        """Lagrange's equations ``M(q) qdd = rhs`` as derived by
        :meth:`MultibodySystem.derive` (for :func:`rod`: the same expressions as
        :func:`vibrissa.model.plant.rod_equations`).

        Parameters
        ----------
        par : mapping, optional
            Parameter name -> SX or float (SI); default: the defaults.
        q, dq : SX, optional
            Coordinates (rad) and rates (rad/s); default: fresh symbols named after
            :attr:`coordinates` (and ``"d" + name``).
        F, Mu : SX or float
            Tip force (N) and base torque (N m); default 0.
        """
        q = ca.vertcat(*(ca.SX.sym(c) for c in self.coordinates)) if q is None else q
        dq = ca.vertcat(*(ca.SX.sym("d" + c) for c in self.coordinates)) if dq is None else dq
        return self.system(par, F, Mu).derive(q, dq)

    def _check_parameters(self, par: Mapping[str, Scalar]) -> None:
        missing = [k for k in self.parameter_names if k not in par]
        if missing:
            raise ValueError(f"plant {self.name!r}: missing parameters {missing}")

    def acceleration(self, par: Mapping[str, Scalar], q, dq, F: Scalar, Mu: Scalar) -> ca.SX:
        """q'' (rad/s^2) from M(q) q'' = rhs at the coordinates ``q`` and rates ``dq`` (SX
        expressions, not necessarily symbols), tip force F (N), base torque Mu (N m).
        Lagrange's equations are derived once per plant on fresh symbols (the parameters,
        F and Mu too), then evaluated at these arguments."""
        self._check_parameters(par)
        names = self.parameter_names
        cached = _ACCELERATIONS.get(id(self))
        if cached is None or cached[0]() is not self:
            q0 = ca.vertcat(*(ca.SX.sym(c) for c in self.coordinates))
            dq0 = ca.vertcat(*(ca.SX.sym("d" + c) for c in self.coordinates))
            p0 = {n: ca.SX.sym(n) for n in names}
            F0, Mu0 = ca.SX.sym("F"), ca.SX.sym("Mu")
            eom = self.equations(p0, q0, dq0, F0, Mu0)
            acc = eom.rhs / eom.M if self.n == 1 else ca.solve(eom.M, eom.rhs)
            fn = ca.Function("acceleration", [q0, dq0, ca.vertcat(*p0.values()), F0, Mu0], [acc])
            cached = _ACCELERATIONS[id(self)] = (weakref.ref(self), fn)
            weakref.finalize(self, _ACCELERATIONS.pop, id(self), None)
        return cached[1](q, dq, ca.vertcat(*(par[n] for n in names)), F, Mu)

    def output_expr(self, q: ca.SX, par: Mapping[str, Scalar]) -> ca.SX:
        """The output y (``output_unit``) as an SX expression of q and ``par``."""
        if self.output is None:
            return ca.SX(q[0])
        try:
            y = self.output(q, par)
        except Exception as exc:  # noqa: BLE001 - a user's output map: report it as the plant's
            raise ValueError(f"plant {self.name!r}: its output map failed ({type(exc).__name__}: "
                             f"{exc})") from None
        try:
            y = ca.SX(y)
        except (NotImplementedError, TypeError, RuntimeError):
            raise ValueError(f"plant {self.name!r}: its output map must return an expression of q, "
                             f"got {type(y).__name__}") from None
        if y.numel() != 1:
            raise ValueError(f"plant {self.name!r}: its output map must return one scalar (a single "
                             f"output), got shape {y.shape}")
        return y

    def output_coordinate(self) -> int | None:
        """The index j if the output is the coordinate q[j] itself (for every parameter
        value), else None."""
        if self.output is None:
            return 0
        q = ca.vertcat(*(ca.SX.sym(c) for c in self.coordinates))
        y = self.output_expr(q, self.symbols())
        for j in range(self.n):
            if ca.is_equal(ca.simplify(y - q[j]), ca.SX(0), 10):
                return j
        return None

    def symbolic(self, seed: int = 0) -> "SymbolicPlant":
        """The plant's equations on fresh symbols, ready for the normal-form analysis
        (:class:`SymbolicPlant`)."""
        par = self.symbols()
        q = ca.vertcat(*(ca.SX.sym(c) for c in self.coordinates))
        dq = ca.vertcat(*(ca.SX.sym("d" + c) for c in self.coordinates))
        F, Mu = ca.SX.sym(self.disturbance_name), ca.SX.sym(self.input_name)
        eom = self.system(par, F, Mu).derive(q, dq)
        p = ca.vertcat(*par.values())
        M, rhs, free = _reduced(eom, p, np.random.default_rng(seed))
        return SymbolicPlant(self, par, p, q, dq, F, Mu, eom, M, rhs,
                             self.output_expr(q, par), free)

    def check(self, values: Mapping[str, float] | None = None) -> Class2Report:
        """:func:`check_class2` of this plant at the defaults updated by ``values``."""
        return check_class2(self, values)


@dataclass(frozen=True)
class SymbolicPlant:
    """A plant's equations on SX symbols.

    Attributes
    ----------
    plant : Plant
    par : dict
        Parameter symbols by name; ``p`` is the same as a column in vector order.
    q, dq : SX (n x 1)
        Coordinates (rad) and rates (rad/s).
    F, Mu : SX
        Tip force (N) and base torque (N m).
    eom : EquationsOfMotion
        As derived (mass matrix, generalized forces per element, energies).
    M, rhs : SX
        The same equations ``M qdd = rhs`` in a shorter form: the coordinates that M
        provably does not depend on (e.g. the base angle of a chain: T is invariant
        under rotating the whole system) are set to 0 in M, and the inertial part of
        rhs is recomputed from that M (T = dq' M dq / 2, so the inertial term is a
        function of M alone).  Equal to ``eom.M`` and ``eom.rhs`` as functions; the
        exact decisions of :func:`vibrissa.model.normal_form.analyze` are much faster on
        it.
    y : SX
        The output.
    M_free_of : tuple of str
        The coordinates proven absent from M.
    """

    plant: Plant
    par: dict[str, ca.SX]
    p: ca.SX
    q: ca.SX
    dq: ca.SX
    F: ca.SX
    Mu: ca.SX
    eom: EquationsOfMotion
    M: ca.SX
    rhs: ca.SX
    y: ca.SX
    M_free_of: tuple[str, ...] = ()

    def acceleration(self) -> ca.SX:
        """qdd = M^-1 rhs (rad/s^2)."""
        return self.rhs / self.M if self.q.numel() == 1 else ca.solve(self.M, self.rhs)

    def io_model(self) -> IOModel:
        """The input-output model for :func:`vibrissa.model.normal_form.analyze`:
        states x = (q, dq), input M_u, output y, disturbance F, positive parameters."""
        return IOModel(x=ca.vertcat(self.q, self.dq), u=self.Mu,
                       f=ca.vertcat(self.dq, self.acceleration()), h=self.y, p=self.p,
                       w=self.F, name=self.plant.name)

    def evaluator(self, values: Mapping[str, float] | None = None) -> ca.Function:
        """Numeric function ``(q, dq, F, Mu) -> (qdd, M, rhs, y, T, V)`` at the
        defaults updated by ``values`` (SI units; T, V in J)."""
        vals = self.plant.resolve(values)
        pv = ca.DM([vals[k] for k in self.plant.parameter_names])
        outs = [self.acceleration(), self.M, self.rhs, self.y, self.eom.T, self.eom.V]
        outs = [ca.substitute(e, self.p, pv) for e in outs]
        return ca.Function("plant_equations", [self.q, self.dq, self.F, self.Mu],  # any plant name
                           outs, ["q", "dq", "F", "Mu"], ["qdd", "M", "rhs", "y", "T", "V"])


def _reduced(eom: EquationsOfMotion, p: ca.SX,
             rng: np.random.Generator) -> tuple[ca.SX, ca.SX, tuple[str, ...]]:
    """Mass matrix without the coordinates it provably does not depend on, and rhs with
    the inertial part recomputed from it (see :class:`SymbolicPlant`)."""
    q, dq, M = eom.q, eom.dq, eom.M
    n = q.numel()
    free: list[str] = []
    # numeric screen at random points: only coordinates M shows no dependence on are
    # candidates for the exact test (which is slow to say "no")
    fdM = ca.Function("dM", [q, p], [ca.jacobian(ca.vec(M), q)])
    candidates = set(range(n))
    for _ in range(3):
        dM = np.abs(np.asarray(fdM(rng.uniform(-np.pi, np.pi, n),
                                   np.exp(rng.uniform(-1, 1, p.numel())))))
        candidates -= {j for j in range(n) if dM[:, j].max() > 1e-9 * (1 + dM.max())}
    for j in sorted(candidates):
        if not ca.depends_on(M, q[j]):
            continue
        M0 = ca.substitute(M, q[j], ca.DM(0))
        try:
            proven = all(is_identically_zero(M[a, b] - M0[a, b])
                         for a in range(n) for b in range(n))
        except NotRational:
            proven = False
        if proven:
            M = M0
            free.append(q[j].name())
    T = 0.5 * ca.dot(dq, M @ dq)
    rhs = ca.gradient(T, q) - ca.jacobian(M @ dq, q) @ dq
    for name, term in eom.terms.items():
        if eom.categories[name] != "inertial":
            rhs = rhs + term
    return M, rhs, tuple(free)


# -- the shipped plants ---------------------------------------------------------------

#: The paper's plant parameters (as :class:`vibrissa.Scenario`'s defaults).
_ROD_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("m", "kg", 0.003, "mass of the vibrissa"),
    Parameter("c", "N/m", 5.7, "horizontal support spring at height a"),
    Parameter("d", "N*s/m", 0.2, "horizontal support damper at height a"),
    Parameter("L", "m", 0.04, "length, base to tip"),
    Parameter("a", "m", 0.004, "height of the support spring and damper (skin level)"),
    Parameter("g", "m/s^2", 9.81, "gravitational acceleration"),
)
assert tuple(p.name for p in _ROD_PARAMETERS) == PLANT_PARAMETERS


@lru_cache(maxsize=None)
def rod() -> Plant:
    """The rigid rod of eq. (1) (:func:`vibrissa.model.plant.vibrissa_system`): one
    coordinate phi (rad), parameters m, c, d, L, a, g at the paper's values, output
    y = phi."""
    return Plant("rod", _ROD_PARAMETERS, vibrissa_system, ("phi",),
                 description="rigid rod on a viscoelastic support (eq. (1))",
                 coordinate_names=(("rod angle", "rod angular rate"),))


#: Material data of a rat macrovibrissa used for the elastic defaults (SI):
#: Young's modulus (Pa; Hartmann et al. 2003 fit 3-4 GPa), base radius (m; 50-100 um),
#: density (kg/m^3; keratin, about 1.3-1.5 g/cm^3), damping ratio (isolated whiskers
#: 0.11-0.17, Hartmann et al. 2003).
WHISKER_E = 3.5e9
WHISKER_RADIUS = 75e-6
WHISKER_DENSITY = 1.4e3
WHISKER_DAMPING_RATIO = 0.14


def clamped_mass_matrix(links: int, m: float = 0.003, L: float = 0.04) -> np.ndarray:
    """Mass matrix (kg m^2) of the joint angles theta1 .. theta{N-1} of a straight chain
    of ``links`` uniform segments (total mass ``m``, length ``L``) whose base segment is
    held, at the rest configuration.

    In absolute angles, segment k's centre moves by s_jk l per unit rate of segment j
    (s = 1 below k, 1/2 at k, l = L/N), so M_abs[i, j] = sum_{k >= max(i, j)} m_s l^2
    s_ik s_jk + delta_ij m_s l^2 / 12; the relative angles are th = S q with S the
    lower-triangular matrix of ones, M = S' M_abs S, of which the joint block is kept.
    """
    ms, l = m / links, L / links
    s = np.tril(np.ones((links, links))) - 0.5 * np.eye(links)   # s[k, j] = s_jk
    M_abs = ms * l**2 * (s.T @ s + np.eye(links) / 12)
    S = np.tril(np.ones((links, links)))
    return (S.T @ M_abs @ S)[1:, 1:]


def bending_defaults(links: int, m: float = 0.003, L: float = 0.04) -> tuple[float, float]:
    """Default joint stiffness k_bend (N m/rad) and damping d_bend (N m s/rad) of an
    ``links``-segment chain of total mass ``m`` (kg) and length ``L`` (m); (0, 0) for a
    single segment.

    Reasoning (see :func:`elastic`): a whisker of base radius r, Young's modulus E and
    density rho has EI / mu = E r^2 / (4 rho) (EI = E pi r^4 / 4 the bending stiffness,
    mu = rho pi r^2 the mass per length).  That ratio sets the bending frequencies and
    the stiffness relative to the whisker's own weight; it is kept, with the mass per
    length mu = m / L of the model, so EI = mu E r^2 / (4 rho).  A joint then stands for
    the bending of one segment length, k_bend = EI / (L / links).  The dampers are of
    Kelvin-Voigt type, d_bend = tau k_bend, with tau chosen so that the lowest bending
    mode of the whisker clamped at its base (gravity neglected) has the measured damping
    ratio zeta: with the base held, K = k_bend I and the modes are the eigenvectors of the
    joint mass matrix M_J (:func:`clamped_mass_matrix`), omega_1^2 = k_bend / mu_max(M_J),
    so tau = 2 zeta / omega_1 and d_bend = 2 zeta sqrt(k_bend mu_max(M_J)); higher modes
    get zeta omega_i / omega_1.  For two segments this is 2 zeta sqrt(k_bend J_seg),
    J_seg = (m/2) (L/2)^2 / 3.
    """
    if links < 2:
        return 0.0, 0.0
    EI = (m / L) * WHISKER_E * WHISKER_RADIUS**2 / (4 * WHISKER_DENSITY)
    k = EI / (L / links)
    mu_max = float(np.linalg.eigvalsh(clamped_mass_matrix(links, m, L)).max())
    return k, 2 * WHISKER_DAMPING_RATIO * math.sqrt(k * mu_max)


@dataclass(frozen=True)
class _ElasticBuilder:
    """Builder of :func:`elastic` (a dataclass, so that equal plants compare equal)."""

    links: int

    def __call__(self, par: Mapping[str, Scalar], F: Scalar, Mu: Scalar) -> MultibodySystem:
        n = self.links
        # segments link0 (base) .. link{n-1} (tip), each of mass m/n and length L/n
        sys = link_chain(n, par["m"], par["L"], gravity=par["g"])
        for i in range(1, n):
            sys.add_joint_spring(f"bend_spring{i}", f"link{i}", par["k_bend"])
            sys.add_joint_damper(f"bend_damper{i}", f"link{i}", par["d_bend"])
        sys.add_ground_spring("support_spring", "link0", par["a"], par["c"])
        sys.add_ground_damper("support_damper", "link0", par["a"], par["d"])
        sys.add_point_force("tip_force", f"link{n - 1}", par["L"] / n, F, 0.0)
        sys.add_joint_torque("control_torque", "link0", Mu)
        return sys


@dataclass(frozen=True)
class _ElasticDomain:
    """Parameter check of :func:`elastic`: positive sizes, non-negative coefficients,
    the support on the first segment."""

    links: int

    def __call__(self, v: Mapping[str, float]) -> None:
        n = self.links
        bad = [k for k in ("m", "L", "a") if v[k] <= 0]
        bad += [k for k in ("c", "d", "g", "k_bend", "d_bend") if v[k] < 0]
        if bad:
            raise ValueError(f"elastic:{n}: parameters {bad} out of range "
                             "(m, L, a > 0; the others >= 0)")
        if v["a"] > v["L"] / n:
            raise ValueError(f"elastic:{n}: the support height a = {v['a']} m must lie "
                             f"on the first segment (a <= L/{n} = {v['L'] / n} m)")


#: Most segments of an elastic chain: the symbolic derivation and its class-(2) check
#: grow steeply with N (minutes beyond ~8 segments), and N x N defaults are built eagerly.
MAX_LINKS = 64


@lru_cache(maxsize=64)
def elastic(links: int = 2, output: str = "base") -> Plant:
    """An elastic vibrissa: ``links`` rigid uniform segments in series.

    The segments split the rod's mass m and length L equally.  Neighbouring segments
    are joined by a rotational spring k_bend (N m/rad) and damper d_bend (N m s/rad);
    the first segment carries the rod's support spring c and damper d at skin level
    (height a, which must lie on it: a <= L / links), the last segment the horizontal
    tip force F at its tip, the base joint the torque M_u; gravity g.  Coordinates:
    phi, the base segment's angle from the upright, and theta1 .. theta{N-1}, each
    segment's angle relative to the one below (rad).

    Parameters
    ----------
    links : int
        Number of segments, 1 <= N <= :data:`MAX_LINKS` (N = 1 is the rigid rod,
        without bending elements acting).
    output : {"base", "tip"}
        y = phi (the base angle, collocated with M_u), or the tip segment's absolute
        angle phi + theta1 + ... (not of class (2): a counter-example).

    Notes
    -----
    Defaults (:func:`bending_defaults`).  Rat macrovibrissae: Young's modulus
    E ~ 3-4 GPa, first-mode damping ratio 0.11-0.17 and first-mode frequencies 27-260 Hz
    of isolated whiskers clamped at the base (Hartmann et al., J. Neurosci. 23:6510,
    2003); base radius 50-100 um.  Assumed: E = 3.5 GPa, r = 75 um, density
    1400 kg/m^3, zeta = 0.14.

    Stiffness.  Taken literally, EI = E pi r^4 / 4 = 8.7e-8 N m^2 (1.5e-8 to 3.9e-7 for
    E = 3-5 GPa, r = 50-100 um).  With the paper's m = 3 g (about 3000 times a real
    whisker's mass) the joint springs N EI / L (4.4e-6 N m/rad for N = 2) would be about
    34 times weaker than the gravity torque per radian of the upper segment
    (m g L / 8 = 1.5e-4 N m/rad for N = 2): the upright chain would buckle under its
    own weight (zero dynamics unstable, not minimum phase).  So the whisker's ratio
    EI / mu = E r^2 / (4 rho) = 3.5e-3 m^3/s^2 is kept instead (the same bending
    frequencies and stiffness-to-weight ratio as a real whisker of this length), with
    the model's mu = m / L: EI = 2.6e-4 N m^2 and k_bend = N EI / L (1.32e-2 N m/rad
    for N = 2, 1.98e-2 for N = 3), about 90 times the gravity torque per radian for
    N = 2.  The continuous uniform cantilever then has its first mode at
    3.516 sqrt(EI / (mu L^4)) / (2 pi) = 21 Hz, at the low end of the measured range
    (long whiskers lowest); the clamped chain's lowest mode is at 41, 31 and 26 Hz for
    N = 2, 3 and 5 (the zero dynamics of the base-angle output).

    Damping.  Kelvin-Voigt joints, d_bend = tau k_bend, with tau such that that lowest
    clamped mode has zeta = 0.14 (gravity neglected in choosing tau; with gravity it
    is 0.141): d_bend = 1.44e-5 N m s/rad for N = 2, 2.84e-5 for N = 3.

    The defaults are numbers for the default m and L; changing m or L leaves them as
    they are.
    """
    if isinstance(links, numbers.Integral) and not isinstance(links, bool):
        links = int(links)  # numpy integers too
    if not isinstance(links, int) or isinstance(links, bool) or not 1 <= links <= MAX_LINKS:
        raise ValueError(f"links must be an integer in 1..{MAX_LINKS}, got {links!r}")
    if output not in ("base", "tip"):
        raise ValueError(f"output must be 'base' or 'tip', got {output!r}")
    k, d = bending_defaults(links)
    params = _ROD_PARAMETERS + (
        Parameter("k_bend", "N*m/rad", k, "rotational spring between neighbouring segments"),
        Parameter("d_bend", "N*m*s/rad", d, "rotational damper between neighbouring segments"),
    )
    coords = ("phi",) + tuple(f"theta{i}" for i in range(1, links))
    name = f"elastic:{links}" + (":tip" if output == "tip" else "")
    long = (("base segment angle", "base segment angular rate"),) + tuple(
        (f"angle of segment {i + 1} relative to segment {i}", f"rate of the angle of segment {i + 1} relative to segment {i}")
        for i in range(1, links))
    return Plant(name, params, _ElasticBuilder(links), coords,
                 output=tip_angle if output == "tip" else None,
                 description=f"{links} rigid segments joined by rotational springs and dampers",
                 validate=_ElasticDomain(links), coordinate_names=long)


#: Plants known by name to :func:`plant` besides the shipped ones (:func:`register`).
_REGISTERED: dict[str, Plant] = {}

#: The plant specifications :func:`plant` understands, for messages.
SPEC_FORMS = (f"'rod', 'elastic:N' (N = 1..{MAX_LINKS} segments, written without leading zeros), "
              "'elastic:N:tip' or the name of a registered plant")
_ELASTIC_NAME = re.compile(r"elastic:([1-9][0-9]*)(:tip)?")


class UnknownPlantError(ValueError):
    """A plant name that is neither built in nor registered in this process."""


def plant(spec: "str | Plant") -> Plant:
    """The plant named by ``spec``: ``"rod"``, ``"elastic:N"`` (:func:`elastic` with N
    links, base-angle output), ``"elastic:N:tip"`` (tip-angle output) or the name of a
    plant passed to :func:`register`; a :class:`Plant` is returned as it is.

    >>> plant("elastic:3").coordinates
    ('phi', 'theta1', 'theta2')
    """
    if isinstance(spec, Plant):
        return spec
    if not isinstance(spec, str):
        raise ValueError(f"plant must be a Plant or a name ({SPEC_FORMS}), got {type(spec).__name__}")
    if spec == "rod":
        return rod()
    if spec in _REGISTERED:
        return _REGISTERED[spec]
    m = _ELASTIC_NAME.fullmatch(spec) if spec.isascii() else None
    if m and len(m.group(1)) <= 4 and int(m.group(1)) <= MAX_LINKS:
        return elastic(int(m.group(1)), "tip" if m.group(2) else "base")
    raise UnknownPlantError(f"unknown plant {spec!r}: use {SPEC_FORMS}")


def register(p: Plant) -> Plant:
    """Make ``p`` known to :func:`plant` (and to :class:`vibrissa.Scenario`) by its name.
    The shipped names cannot be taken; registering an equal plant again is a no-op."""
    if not isinstance(p, Plant):
        raise ValueError(f"register needs a Plant, got {type(p).__name__}")
    if p.name == "rod" or p.name.startswith("elastic:"):
        raise ValueError(f"plant name {p.name!r} is taken by a shipped plant; choose another name")
    old = _REGISTERED.get(p.name)
    if old is not None and old != p:
        raise ValueError(f"another plant is registered as {p.name!r} (a name holds one plant per "
                         f"process: a changed or re-run definition, whose functions are new objects, "
                         f"needs a new name)")
    _REGISTERED[p.name] = p
    return p


def registered_names() -> tuple[str, ...]:
    """Names of the plants registered in this process (:func:`register`)."""
    return tuple(_REGISTERED)


def unregister(p: Plant | str) -> None:
    """Forget the registration of ``p`` (if ``p`` is what its name is registered as), or of
    the plant registered under the name ``p`` (if any)."""
    if isinstance(p, str):
        _REGISTERED.pop(p, None)
        return
    if not isinstance(p, Plant):
        raise ValueError(f"unregister needs a Plant or a registered plant's name, got {type(p).__name__}")
    if _REGISTERED.get(p.name) == p:
        del _REGISTERED[p.name]


__all__ = ["plant", "UnknownPlantError", "register", "unregister", "registered_names", "Parameter", "Plant", "SymbolicPlant", "Builder", "OutputMap", "rod", "elastic",
           "bending_defaults", "clamped_mass_matrix", "base_angle", "tip_angle", "check_class2", "Class2Report"]
