"""Exact normal form of CasADi SX expressions that are rational in their symbols and
in sines/cosines.

CasADi's ``simplify`` does not decide identities such as ``sin^2 + cos^2 = 1`` inside
larger expressions.  This module reads an expression's computational graph (the
instructions of a CasADi Function) and evaluates it with exact rational arithmetic in
a ring of polynomials with rational coefficients:

* every symbol is an indeterminate;
* ``sin(t)`` and ``cos(t)`` of an integer combination t = sum n_i x_i of symbols are
  expanded by the addition theorems into indeterminates ``S[x_i]``, ``C[x_i]``; any
  other argument t gets its own pair ``S[t]``, ``C[t]`` (keyed by t's printed normal
  form); the relation ``S^2 + C^2 = 1`` is applied by rewriting ``C^2 -> 1 - S^2``;
* an expression is a quotient ``num / den`` of such polynomials (no cancellation
  needed for the decisions below).

Two expressions are then identical as functions (wherever both are defined) iff
``num1 * den2 - num2 * den1`` reduces to the zero polynomial: the reduction modulo
``C^2 - 1 + S^2`` is a normal form of the quotient ring, and a polynomial vanishing on
the real circle lies in that (prime) ideal.  A positive answer is always a proof; a
negative one is definitive when every trigonometric argument is an integer combination
of symbols (otherwise relations between different arguments are not known).  Constants are read as the exact binary
values of their floats.  Operations other than + - * /, integer powers, sin and cos
raise :class:`NotRational`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca

Monomial = tuple[tuple[str, int], ...]   # sorted (indeterminate, exponent>0)
Poly = dict[Monomial, Fraction]


class NotRational(ValueError):
    """The expression uses an operation outside the rational/trigonometric class."""


def _mono_mul(a: Monomial, b: Monomial) -> Monomial:
    d = dict(a)
    for v, e in b:
        d[v] = d.get(v, 0) + e
    return tuple(sorted((v, e) for v, e in d.items() if e != 0))


def _reduce(p: Poly) -> Poly:
    """Rewrite every C_t^k (k >= 2) as C_t^(k-2) (1 - S_t^2) until C-degrees are <= 1."""
    out: Poly = {}
    stack = list(p.items())
    while stack:
        mono, coef = stack.pop()
        if coef == 0:
            continue
        hit = next(((v, e) for v, e in mono if v.startswith("C[") and e >= 2), None)
        if hit is None:
            out[mono] = out.get(mono, Fraction(0)) + coef
            if out[mono] == 0:
                del out[mono]
            continue
        v, e = hit
        s = "S[" + v[2:]
        rest = tuple((w, f) for w, f in mono if w != v)
        if e - 2 > 0:
            rest = _mono_mul(rest, ((v, e - 2),))
        stack.append((rest, coef))
        stack.append((_mono_mul(rest, ((s, 2),)), -coef))
    return out


def _padd(a: Poly, b: Poly, sign: int = 1) -> Poly:
    out = dict(a)
    for m, c in b.items():
        out[m] = out.get(m, Fraction(0)) + sign * c
        if out[m] == 0:
            del out[m]
    return out


def _pmul(a: Poly, b: Poly) -> Poly:
    out: Poly = {}
    for ma, ca_ in a.items():
        for mb, cb in b.items():
            m = _mono_mul(ma, mb)
            out[m] = out.get(m, Fraction(0)) + ca_ * cb
    return _reduce({m: c for m, c in out.items() if c != 0})


def _pstr(p: Poly) -> str:
    if not p:
        return "0"
    parts = []
    for mono, coef in sorted(p.items(), key=lambda kv: (-sum(e for _, e in kv[0]), kv[0])):
        fac = "*".join(v if e == 1 else f"{v}^{e}" for v, e in mono)
        if not fac:
            parts.append(str(coef))
        elif coef == 1:
            parts.append(fac)
        elif coef == -1:
            parts.append("-" + fac)
        else:
            parts.append(f"{coef}*{fac}")
    return " + ".join(parts).replace("+ -", "- ")


@dataclass(frozen=True)
class Rational:
    """``num / den``, polynomials in indeterminates (symbols, S[t], C[t])."""

    num: Poly
    den: Poly

    @staticmethod
    def const(x: Fraction) -> "Rational":
        return Rational({(): Fraction(x)} if x != 0 else {}, {(): Fraction(1)})

    @staticmethod
    def var(name: str) -> "Rational":
        return Rational({((name, 1),): Fraction(1)}, {(): Fraction(1)})

    def __add__(self, o: "Rational") -> "Rational":
        if self.den == o.den:
            return Rational(_padd(self.num, o.num), self.den)
        return Rational(_padd(_pmul(self.num, o.den), _pmul(o.num, self.den)),
                        _pmul(self.den, o.den))

    def __neg__(self) -> "Rational":
        return Rational({m: -c for m, c in self.num.items()}, self.den)

    def __sub__(self, o: "Rational") -> "Rational":
        return self + (-o)

    def __mul__(self, o: "Rational") -> "Rational":
        return Rational(_pmul(self.num, o.num), _pmul(self.den, o.den))

    def inverse(self) -> "Rational":
        if not self.num:
            raise ZeroDivisionError("division by an expression that is identically 0")
        return Rational(self.den, self.num)

    def __truediv__(self, o: "Rational") -> "Rational":
        return self * o.inverse()

    def is_zero(self) -> bool:
        """True iff the expression is identically 0."""
        return not self.num

    def constant_value(self) -> Fraction | None:
        """The value if the expression is a constant, else None."""
        if not self.num:
            return Fraction(0)
        if set(self.num) == {()} and set(self.den) == {()}:
            return self.num[()] / self.den[()]
        return None

    def indeterminates(self) -> set[str]:
        """Indeterminates occurring in numerator or denominator."""
        return {v for p in (self.num, self.den) for mono in p for v, _ in mono}

    def normalized(self) -> "Rational":
        """Divide out the common monomial factor and make the denominator's leading
        coefficient 1 (a cosmetic normal form for printing)."""
        if not self.num:
            return Rational({}, {(): Fraction(1)})
        monos = list(self.num) + list(self.den)
        common = {v: min(dict(m).get(v, 0) for m in monos)
                  for v in {v for m in monos for v, _ in m}}
        inv = tuple(sorted((v, -e) for v, e in common.items() if e > 0))

        def strip(p: Poly) -> Poly:
            return {_mono_mul(m, inv): c for m, c in p.items()}

        num, den = strip(self.num), strip(self.den)
        lead = den[max(den, key=lambda m: (sum(e for _, e in m), m))]
        return Rational({m: c / lead for m, c in num.items()},
                        {m: c / lead for m, c in den.items()})

    def positive_for_positive_symbols(self) -> bool:
        """Sufficient test that the expression is > 0 whenever all its symbols are > 0:
        no trigonometric indeterminates, and numerator and denominator are nonzero
        with only positive coefficients (a sum of positive terms is positive)."""
        if not self.num or any(v[:2] in ("S[", "C[") for v in self.indeterminates()):
            return False
        return all(c > 0 for c in self.num.values()) and all(c > 0 for c in self.den.values())

    def __str__(self) -> str:
        r = self.normalized()
        num, den = _pstr(r.num), _pstr(r.den)
        if den == "1":
            return num
        if " " in num:
            num = f"({num})"
        if " " in den or "*" in den:
            den = f"({den})"
        return f"{num}/{den}"


def _fraction(x: float) -> Fraction:
    return Fraction(x)


def _integer_combination(arg: Rational) -> dict[str, int] | None:
    """``{symbol: n}`` if ``arg`` is sum n_i x_i with integers n_i and plain symbols
    x_i (no constant term), else None."""
    if arg.den != {(): Fraction(1)}:
        return None
    out: dict[str, int] = {}
    for mono, coef in arg.num.items():
        if len(mono) != 1 or mono[0][1] != 1 or coef.denominator != 1:
            return None
        if mono[0][0][:2] in ("S[", "C["):
            return None
        out[mono[0][0]] = int(coef)
    return out


def _trig(arg: Rational) -> tuple[Rational, Rational]:
    """(cos(arg), sin(arg)).  Integer combinations of symbols are expanded with the
    addition theorems into S[x], C[x] of the single symbols; any other argument
    becomes its own pair of indeterminates keyed by its printed normal form."""
    if arg.constant_value() is not None:
        raise NotRational("sin/cos of a constant (use exact values instead)")
    combo = _integer_combination(arg)
    if combo is None:
        key = str(arg.normalized())
        return Rational.var(f"C[{key}]"), Rational.var(f"S[{key}]")
    one, zero = Rational.const(Fraction(1)), Rational.const(Fraction(0))
    c_tot, s_tot = one, zero
    for sym, n in sorted(combo.items()):
        cx, sx = Rational.var(f"C[{sym}]"), Rational.var(f"S[{sym}]")
        if n < 0:
            sx, n = -sx, -n
        cn, sn = one, zero
        for _ in range(n):
            cn, sn = cn * cx - sn * sx, sn * cx + cn * sx
        c_tot, s_tot = c_tot * cn - s_tot * sn, s_tot * cn + c_tot * sn
    return c_tot, s_tot


def to_rational(expr: ca.SX) -> Rational:
    """Exact normal form of a scalar SX expression (see the module docstring)."""
    expr = ca.SX(expr)
    if expr.numel() != 1:
        raise ValueError("to_rational expects a scalar expression")
    if expr.nnz() == 0:          # structural zero
        return Rational.const(Fraction(0))
    syms = ca.symvar(expr)
    f = ca.Function("f", syms, [expr])
    work: dict[int, Rational] = {}
    result: Rational | None = None
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins = f.instruction_input(k)
        out = f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[out[0]] = Rational.var(syms[ins[0]].name())
        elif op == ca.OP_OUTPUT:
            result = work[ins[0]]
        elif op == ca.OP_CONST:
            work[out[0]] = Rational.const(_fraction(f.instruction_constant(k)))
        elif op == ca.OP_ASSIGN:
            work[out[0]] = work[ins[0]]
        elif op == ca.OP_ADD:
            work[out[0]] = work[ins[0]] + work[ins[1]]
        elif op == ca.OP_SUB:
            work[out[0]] = work[ins[0]] - work[ins[1]]
        elif op == ca.OP_MUL:
            work[out[0]] = work[ins[0]] * work[ins[1]]
        elif op == ca.OP_DIV:
            work[out[0]] = work[ins[0]] / work[ins[1]]
        elif op == ca.OP_NEG:
            work[out[0]] = -work[ins[0]]
        elif op == ca.OP_SQ:
            work[out[0]] = work[ins[0]] * work[ins[0]]
        elif op == ca.OP_TWICE:
            work[out[0]] = Rational.const(Fraction(2)) * work[ins[0]]
        elif op == ca.OP_INV:
            work[out[0]] = work[ins[0]].inverse()
        elif op in (ca.OP_POW, ca.OP_CONSTPOW):
            e = work[ins[1]].constant_value()
            if e is None or e.denominator != 1:
                raise NotRational("power with a non-integer or non-constant exponent")
            base, n = work[ins[0]], int(e)
            acc = Rational.const(Fraction(1))
            for _ in range(abs(n)):
                acc = acc * base
            work[out[0]] = acc if n >= 0 else acc.inverse()
        elif op in (ca.OP_SIN, ca.OP_COS):
            cos_t, sin_t = _trig(work[ins[0]])
            work[out[0]] = sin_t if op == ca.OP_SIN else cos_t
        else:
            raise NotRational(f"unsupported CasADi operation id {op}")
    if result is None:
        raise NotRational("no output instruction")
    return result


def identical(a: ca.SX, b: ca.SX) -> bool:
    """True iff the scalar SX expressions ``a`` and ``b`` are identical functions of
    their symbols (exact decision within the rational/trigonometric class)."""
    ra, rb = to_rational(a), to_rational(b)
    return (Rational(_pmul(ra.num, rb.den), {(): Fraction(1)})
            - Rational(_pmul(rb.num, ra.den), {(): Fraction(1)})).is_zero()


def is_identically_zero(expr: ca.SX) -> bool:
    """True iff the scalar SX expression is identically 0 (exact, see module doc)."""
    expr = ca.SX(expr)
    if expr.is_zero():
        return True
    return to_rational(expr).is_zero()


def pretty(expr: ca.SX) -> str:
    """Readable normal form of a scalar SX expression: the :class:`Rational` form
    with S[t], C[t] printed as sin(t), cos(t); falls back to CasADi's printing for
    expressions outside the rational/trigonometric class."""
    try:
        text = str(to_rational(expr))
    except NotRational:
        return str(expr)
    return re.sub(r"([SC])\[([^\]]*)\]",
                  lambda mt: ("sin(" if mt.group(1) == "S" else "cos(") + mt.group(2) + ")",
                  text)
