"""A small dimension algebra (exponents of kg, m, s) and the dimension check of the
derived torque balance.

Every plant parameter carries its SI unit from :data:`vibrissa.model.parameters.UNITS`;
rad counts as dimensionless.  Two independent checks are provided:

* :func:`dimension_of` propagates dimensions through an SX expression's computational
  graph: sums must be homogeneous and arguments of sin/cos/exp dimensionless, products
  add exponents.  An inhomogeneous expression raises :class:`DimensionError`.
* :func:`scaling_dimension` measures the dimension numerically: it rescales each base
  unit (kg, m, s) and reads off how the expression's value scales; an expression that
  does not scale as a power of each unit is inhomogeneous (``None``).

:func:`torque_balance_units` applies both to every additive term of the derived
balance J0 phi'' = gravity + spring + damper + force + torque, and shows that the
support factor printed in the paper, L^2/a^2 with a a length, is dimensionless so the
spring and damper terms become N/m instead of N m.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Mapping

import casadi as ca
import numpy as np

from .parameters import UNITS
from .rational import is_identically_zero, pretty

_BASE = ("kg", "m", "s")


@dataclass(frozen=True)
class Dim:
    """Physical dimension kg^kg * m^m * s^s (rational exponents)."""

    kg: Fraction = Fraction(0)
    m: Fraction = Fraction(0)
    s: Fraction = Fraction(0)

    def __mul__(self, o: "Dim") -> "Dim":
        return Dim(self.kg + o.kg, self.m + o.m, self.s + o.s)

    def __truediv__(self, o: "Dim") -> "Dim":
        return Dim(self.kg - o.kg, self.m - o.m, self.s - o.s)

    def __pow__(self, e: Fraction | int) -> "Dim":
        e = Fraction(e)
        return Dim(self.kg * e, self.m * e, self.s * e)

    def exponents(self) -> tuple[Fraction, Fraction, Fraction]:
        return (self.kg, self.m, self.s)

    def is_dimensionless(self) -> bool:
        return self == DIMENSIONLESS

    def base_string(self) -> str:
        """E.g. ``kg*m^2/s^2``; ``1`` when dimensionless."""
        num, den = [], []
        for name, e in zip(_BASE, self.exponents()):
            if e == 0:
                continue
            target = num if e > 0 else den
            a = abs(e)
            target.append(name if a == 1 else f"{name}^{a}")
        s = "*".join(num) or "1"
        if den:
            s += "/" + ("*".join(den) if len(den) == 1 else "(" + "*".join(den) + ")")
        return s

    def __str__(self) -> str:
        """A familiar name (N*m, N/m, ...) when one is known, else base units."""
        for name, dim in _NAMED.items():
            if dim == self:
                return name
        return self.base_string()


DIMENSIONLESS = Dim()
KG, METRE, SECOND = Dim(kg=Fraction(1)), Dim(m=Fraction(1)), Dim(s=Fraction(1))
NEWTON = KG * METRE / SECOND**2

_ATOMS: dict[str, Dim] = {
    "1": DIMENSIONLESS, "rad": DIMENSIONLESS,
    "kg": KG, "m": METRE, "s": SECOND,
    "N": NEWTON, "J": NEWTON * METRE, "W": NEWTON * METRE / SECOND,
    "Hz": SECOND**-1,
}

_NAMED: dict[str, Dim] = {
    "1": DIMENSIONLESS, "N*m": NEWTON * METRE, "N": NEWTON, "N/m": NEWTON / METRE,
    "N*s/m": NEWTON * SECOND / METRE, "kg*m^2": KG * METRE**2,
    "m/s^2": METRE / SECOND**2, "1/s": SECOND**-1, "1/s^2": SECOND**-2,
    "kg": KG, "m": METRE, "s": SECOND, "m^2": METRE**2, "1/(kg*m^2)": (KG * METRE**2) ** -1,
}


class DimensionError(ValueError):
    """An expression is not dimensionally homogeneous."""


def parse_unit(text: str) -> Dim:
    """Parse a unit such as ``"N*s/m"``, ``"m/s^2"``, ``"N*m/(rad^3*s)"``.

    Grammar: products and quotients (left-associative) of atoms (kg, m, s, N, J, W,
    Hz, rad, 1) or parenthesised units, each optionally raised ``^`` to an integer.
    """
    tokens = re.findall(r"[A-Za-z]+|-?\d+|[*/^()]", text.replace(" ", ""))
    pos = 0

    def peek() -> str | None:
        return tokens[pos] if pos < len(tokens) else None

    def take() -> str:
        nonlocal pos
        tok = tokens[pos]
        pos += 1
        return tok

    def factor() -> Dim:
        tok = take()
        if tok == "(":
            d = product()
            if take() != ")":
                raise ValueError(f"unbalanced parentheses in {text!r}")
        elif tok in _ATOMS:
            d = _ATOMS[tok]
        else:
            raise ValueError(f"unknown unit {tok!r} in {text!r}")
        if peek() == "^":
            take()
            d = d ** int(take())
        return d

    def product() -> Dim:
        d = factor()
        while peek() in ("*", "/"):
            op = take()
            d = d * factor() if op == "*" else d / factor()
        return d

    result = product()
    if pos != len(tokens):
        raise ValueError(f"trailing tokens in {text!r}")
    return result


#: Dimensions of the plant parameters (from their SI units) and of the plant's
#: variables: phi (rad), dphi (rad/s), ddphi (rad/s^2), F (N), Mu (N m).
PLANT_DIMS: dict[str, Dim] = {
    **{k: parse_unit(UNITS[k]) for k in ("m", "c", "d", "L", "a", "g")},
    "phi": parse_unit("rad"), "dphi": parse_unit("rad/s"), "ddphi": parse_unit("rad/s^2"),
    "F": parse_unit("N"), "Mu": parse_unit("N*m"),
}


def dimension_of(expr: ca.SX, dims: Mapping[str, Dim]) -> Dim:
    """Dimension of a scalar SX expression, propagated through its graph.

    Parameters
    ----------
    expr : SX
        Scalar expression; every symbol must be a key of ``dims``.
    dims : mapping
        Symbol name -> :class:`Dim`.

    Raises
    ------
    DimensionError
        If a sum mixes dimensions or sin/cos/exp/log gets a dimensional argument.
    """
    expr = ca.SX(expr)
    syms = ca.symvar(expr)
    if not syms:
        return DIMENSIONLESS
    f = ca.Function("f", syms, [expr])
    work: dict[int, Dim] = {}
    consts: dict[int, float] = {}
    res = DIMENSIONLESS
    same = {ca.OP_ADD, ca.OP_SUB, ca.OP_FMIN, ca.OP_FMAX}
    unary_same = {ca.OP_NEG, ca.OP_FABS, ca.OP_TWICE, ca.OP_ASSIGN}
    transcendental = {ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_EXP, ca.OP_LOG, ca.OP_TANH,
                      ca.OP_ASIN, ca.OP_ACOS, ca.OP_ATAN, ca.OP_SINH, ca.OP_COSH}
    for k in range(f.n_instructions()):
        op, ins, out = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[out[0]] = dims[syms[ins[0]].name()]
        elif op == ca.OP_OUTPUT:
            res = work[ins[0]]
        elif op == ca.OP_CONST:
            work[out[0]] = DIMENSIONLESS
            consts[out[0]] = f.instruction_constant(k)
        elif op in same:
            a, b = work[ins[0]], work[ins[1]]
            if a != b:
                raise DimensionError(f"sum of {a} and {b}")
            work[out[0]] = a
        elif op in unary_same:
            work[out[0]] = work[ins[0]]
        elif op == ca.OP_MUL:
            work[out[0]] = work[ins[0]] * work[ins[1]]
        elif op == ca.OP_DIV:
            work[out[0]] = work[ins[0]] / work[ins[1]]
        elif op == ca.OP_INV:
            work[out[0]] = work[ins[0]] ** -1
        elif op == ca.OP_SQ:
            work[out[0]] = work[ins[0]] ** 2
        elif op == ca.OP_SQRT:
            work[out[0]] = work[ins[0]] ** Fraction(1, 2)
        elif op in (ca.OP_POW, ca.OP_CONSTPOW):
            if ins[1] not in consts:
                if not work[ins[0]].is_dimensionless():
                    raise DimensionError("dimensional base with a variable exponent")
                work[out[0]] = DIMENSIONLESS
            else:
                work[out[0]] = work[ins[0]] ** Fraction(consts[ins[1]]).limit_denominator(1000)
        elif op in transcendental:
            if not work[ins[0]].is_dimensionless():
                raise DimensionError(f"transcendental function of a quantity in {work[ins[0]]}")
            work[out[0]] = DIMENSIONLESS
        else:
            raise DimensionError(f"unsupported CasADi operation id {op}")
    return res


def scaling_dimension(expr: ca.SX, dims: Mapping[str, Dim],
                      values: Mapping[str, float], seed: int = 0) -> Dim | None:
    """Dimension of ``expr`` measured by rescaling the base units, or None if the
    expression does not scale homogeneously.

    A quantity of dimension kg^A m^B s^C has the numerical value x / (mu^A lam^B tau^C)
    when the units of mass, length and time are multiplied by (mu, lam, tau).  The
    symbols are set to ``values`` (times random factors in [0.5, 2] at several points)
    and the exponents are read off from the value ratios; they must agree at all
    points and for two different scale factors, and be integers or halves.

    Parameters
    ----------
    expr : SX
        Scalar expression.
    dims : mapping
        Symbol name -> :class:`Dim`.
    values : mapping
        Symbol name -> a typical value (in SI units) around which to test.
    """
    syms = ca.symvar(ca.SX(expr))
    f = ca.Function("f", syms, [expr])
    rng = np.random.default_rng(seed)
    names = [s.name() for s in syms]
    exps = np.array([[float(e) for e in dims[n].exponents()] for n in names]).reshape(len(names), 3)
    found: list[Fraction] = []
    for b in range(3):
        measured = []
        for factor in (3.0, 0.1):
            scale = np.ones(3)
            scale[b] = factor
            for _ in range(4):
                x = np.array([values[n] for n in names]) * rng.uniform(0.5, 2.0, len(names))
                v0 = float(f(*x))
                v1 = float(f(*(x / np.prod(scale ** exps, axis=1))))
                if v0 == 0.0 or v1 == 0.0 or np.sign(v0) != np.sign(v1):
                    return None
                measured.append(-np.log(v1 / v0) / np.log(factor))
        measured = np.array(measured)
        e = Fraction(float(np.round(2 * measured[0]) / 2))
        if np.max(np.abs(measured - float(e))) > 1e-8:
            return None
        found.append(e)
    return Dim(*found)


#: Typical values for the scaling test (paper defaults; a generic state).
TYPICAL: dict[str, float] = dict(m=0.003, c=5.7, d=0.2, L=0.04, a=0.004, g=9.81,
                                 phi=0.3, dphi=1.7, ddphi=-2.3, F=0.1, Mu=1e-3)


def printed_support_terms(par: Mapping[str, ca.SX], phi: ca.SX, dphi: ca.SX) -> dict[str, ca.SX]:
    """Spring and damper terms of eq. (1) as printed, with the factor L^2/a^2 and
    a the height of the support (a length)."""
    fac = par["L"] ** 2 / par["a"] ** 2
    return {
        "factor": fac,
        "spring": -fac * par["c"] * ca.sin(phi) * ca.cos(phi),
        "damper": -fac * par["d"] * ca.cos(phi) ** 2 * dphi,
    }


def torque_balance_units() -> dict[str, Any]:
    """Dimensions of every additive term of the derived torque balance of the rod.

    Returns
    -------
    dict
        ``terms``: list of {name, category, expression, unit, scaling_unit, ok};
        ``vanishing``: names of terms that are identically zero (for the single rod
        the velocity-dependent inertial term);
        ``passed``: all terms in N*m by both checks; ``printed_factor``: the units of
        the printed L^2/a^2 factor and of the spring/damper terms it gives, and
        whether the printed balance is homogeneous.
    """
    from .plant import plant_symbols, rod_equations

    par = plant_symbols()
    phi, dphi, F, Mu, ddphi = (ca.SX.sym(n) for n in ("phi", "dphi", "F", "Mu", "ddphi"))
    eom = rod_equations(phi, dphi, F, Mu, par)
    target = NEWTON * METRE
    rows = []
    items = [("inertia (J0 phi'')", "lhs", eom.M * ddphi)]
    items += [(name, eom.categories[name], term) for name, term in eom.terms.items()]
    vanishing = []
    for name, cat, term in items:
        term = ca.SX(term)
        if is_identically_zero(term):
            vanishing.append(name)
            continue
        try:
            dim: Dim | None = dimension_of(term, PLANT_DIMS)
        except DimensionError:
            dim = None
        sdim = scaling_dimension(term, PLANT_DIMS, TYPICAL)
        rows.append(dict(name=name, category=cat, expression=pretty(term),
                         unit=str(dim) if dim else "inhomogeneous",
                         scaling_unit=str(sdim) if sdim else "inhomogeneous",
                         ok=bool(dim == target and sdim == target)))
    try:
        rhs_dim = str(dimension_of(eom.rhs, PLANT_DIMS))
    except DimensionError:
        rhs_dim = "inhomogeneous"

    printed = printed_support_terms(par, phi, dphi)
    p_units = {}
    for key in ("factor", "spring", "damper"):
        try:
            p_units[key] = str(dimension_of(printed[key], PLANT_DIMS))
        except DimensionError:
            p_units[key] = "inhomogeneous"
    printed_rhs = (eom.terms["gravity"] + printed["spring"] + printed["damper"]
                   + eom.terms["tip_force"] + eom.terms["control_torque"])
    try:
        dimension_of(printed_rhs, PLANT_DIMS)
        printed_homogeneous = True
    except DimensionError:
        printed_homogeneous = False
    return dict(
        expected="N*m",
        terms=rows,
        vanishing=vanishing,
        rhs_unit=rhs_dim,
        passed=all(r["ok"] for r in rows) and rhs_dim == str(target),
        printed_factor=dict(
            factor="L^2/a^2",
            factor_unit=p_units["factor"],
            spring_unit=p_units["spring"],
            damper_unit=p_units["damper"],
            balance_homogeneous=printed_homogeneous,
        ),
    )
