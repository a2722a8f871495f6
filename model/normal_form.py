"""Relative degree, high-frequency gain and zero dynamics of a symbolic input-output
model: the ingredients of the paper's system class (2),

    y''  = A1 y' + f1(s1, y, z) + G u,
    z'   = A2 z + A3 y' + f2(s2, y).

The model is ``x' = f(x, u, w)``, ``y = h(x)`` with states x (n), inputs u (m), outputs
y (m), disturbances w (frozen, i.e. treated as constants, in the Lie derivatives) and
parameters p (assumed positive) as CasADi SX symbols.  The rest point is x = 0, u = 0,
w = 0 and must be an equilibrium with h(0) = 0.

Steps (:func:`analyze`):

1. Output derivatives y^(k+1) = (d y^(k)/dx) f.  The relative degree r_i of output i is
   the first k with d y_i^(k)/du not identically zero.  "Identically zero" at lower
   orders is decided symbolically for all states and parameters: structurally (the
   expression does not contain u) or by the exact rational/trigonometric normal form
   of :mod:`vibrissa.model.rational`.  Non-vanishing at order r is shown by a nonzero
   value at a random point (which proves the function is not identically zero).
2. G = d y^(r)/du, the high-frequency gain.  spectrum(G) in C+ for all positive
   parameters is proven when G does not depend on x and (m = 1) its normal form is a
   quotient of polynomials with positive coefficients, or (m > 1) G is symmetric with
   leading principal minors of that kind; it is also evaluated at random positive
   parameters.
3. Coordinates xi = (y, y', ..., y^(r-1)) and z = N x, N made of unit rows (preferring
   states the input does not act on) so that x -> (xi, z) is invertible.  If xi is
   linear in x the change of coordinates is exact: for r = 2, A1 = d y''/d y' at the
   rest point and f1 = y'' - A1 y' - G u as a function of (y, y', z, w); otherwise
   A1 is taken from the linearization and f1 is not formed.
4. Zero dynamics: with xi = 0 and u = u*(z) keeping y^(r) = 0,
   z' = N f(x(0, z), u*(z), 0).  A2 is its Jacobian at z = 0 (for a nonlinear output
   map: of the linearized model, which has the same linearized zero dynamics); the
   system is minimum phase (locally) iff A2 is Hurwitz.  The zero dynamics has
   dimension n - sum(r_i) (n - 2m in class (2)).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import casadi as ca
import numpy as np

from .rational import NotRational, Rational, is_identically_zero, pretty, to_rational


@dataclass
class IOModel:
    """Symbolic input-output model ``x' = f(x, u, w)``, ``y = h(x)``.

    Attributes
    ----------
    x, u, f, h : SX column vectors (n, m, n, m)
    p : SX column vector of parameters, assumed positive (may be empty)
    w : SX column vector of disturbances s(t) (may be empty); frozen in derivatives
    name : str
    """

    x: ca.SX
    u: ca.SX
    f: ca.SX
    h: ca.SX
    p: ca.SX = field(default_factory=lambda: ca.SX(0, 1))
    w: ca.SX = field(default_factory=lambda: ca.SX(0, 1))
    name: str = "model"


@dataclass
class NormalForm:
    """Result of :func:`analyze`; SX fields are functions of the model's p (and,
    for f1, of the normal-form coordinates ``y``, ``ydot``, ``z`` and of w)."""

    relative_degree: list[int | None]
    lower_order_proofs: list[list[str]]
    G: ca.SX | None
    G_depends_on_state: bool | None
    G_positive_proven: bool | None
    G_positive_numeric: bool | None
    A1: ca.SX | None
    f1: ca.SX | None
    f1_depends_on_ydot: bool | None
    y_sym: ca.SX | None
    ydot_sym: ca.SX | None
    z_sym: ca.SX | None
    zero_dim: int | None
    A2: ca.SX | None
    coordinates_exact: bool
    z_states: list[int] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def evaluate(self, expr: ca.SX, model: IOModel, values: Mapping[str, float]) -> np.ndarray:
        """Evaluate a parameter-only SX matrix at ``values`` (parameter name -> float)."""
        names = [model.p[i].name() for i in range(model.p.numel())]
        fn = ca.Function("e", [model.p], [expr])
        return np.asarray(fn([values[n] for n in names]), dtype=float)


def _is_zero_expr(e: ca.SX) -> tuple[bool, str]:
    """Whether a scalar SX is identically zero, with the method that decided it."""
    e = ca.SX(e)
    if e.is_zero():
        return True, "structural"
    try:
        return is_identically_zero(e), "exact normal form"
    except NotRational:
        return False, "undecided (outside rational/trigonometric class)"


def _random_positive(rng: np.random.Generator, k: int) -> np.ndarray:
    return np.exp(rng.uniform(np.log(0.05), np.log(20.0), k))


def _matrix_zero(M: ca.SX) -> tuple[bool, str]:
    methods = set()
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            zero, how = _is_zero_expr(M[i, j])
            if not zero:
                return False, how
            methods.add(how)
    return True, " + ".join(sorted(methods)) or "structural"


def _positive_proof(G: ca.SX) -> bool | None:
    """True if spectrum(G) in C+ is proven for all positive parameters, None if the
    sufficient tests do not apply."""
    try:
        if G.shape == (1, 1):
            return True if to_rational(G[0, 0]).positive_for_positive_symbols() else None
        sym = all(is_identically_zero(G[i, j] - G[j, i])
                  for i in range(G.shape[0]) for j in range(i))
        if not sym:
            return None
        for k in range(1, G.shape[0] + 1):
            if not to_rational(ca.det(G[:k, :k])).positive_for_positive_symbols():
                return None
        return True
    except NotRational:
        return None


def analyze(model: IOModel, seed: int = 0, n_samples: int = 64) -> NormalForm:
    """Relative degree, G, A1, f1, zero dynamics and A2 of ``model`` (module docstring).

    Parameters
    ----------
    model : IOModel
    seed : int
        Seed of the random points used for numeric evidence.
    n_samples : int
        Number of random (state, positive parameter) points.
    """
    x, u, f, h, p, w = model.x, model.u, model.f, model.h, model.p, model.w
    n, m = x.numel(), u.numel()
    rng = np.random.default_rng(seed)
    notes: list[str] = []
    zero_x, zero_u, zero_w = ca.DM.zeros(n), ca.DM.zeros(m), ca.DM.zeros(w.numel())
    rest = ca.Function("rest", [p], [ca.substitute(ca.vertcat(f, h), ca.vertcat(x, u, w),
                                                    ca.vertcat(zero_x, zero_u, zero_w))])
    for _ in range(4):
        if np.max(np.abs(np.asarray(rest(_random_positive(rng, p.numel()))))) > 1e-12:
            raise ValueError("x = 0, u = 0, w = 0 is not an equilibrium with h = 0")

    # 1. relative degree per output
    rel: list[int | None] = []
    proofs: list[list[str]] = []
    derivs: list[list[ca.SX]] = []
    for i in range(m):
        yk = h[i]
        chain = [yk]
        pr: list[str] = []
        r_i = None
        for k in range(n + 1):
            dyu = ca.jacobian(yk, u)
            zero, how = _matrix_zero(dyu)
            if not zero:
                # prove non-vanishing by a nonzero value at a random point
                fn = ca.Function("dyu", [x, p, w, u], [dyu])
                vals = [np.asarray(fn(rng.uniform(-1, 1, n), _random_positive(rng, p.numel()),
                                      rng.uniform(-1, 1, w.numel()), rng.uniform(-1, 1, m)))
                        for _ in range(n_samples)]
                if max(np.max(np.abs(v)) for v in vals) > 1e-12:
                    r_i = k
                    break
                notes.append(f"output {i}: d y^({k})/du numerically zero but not proven zero")
                how = "numerically zero at random points (not proven)"
            pr.append(f"d y^({k})/du = 0 ({how})")
            yk = ca.jacobian(yk, x) @ f
            chain.append(yk)
        rel.append(r_i)
        proofs.append(pr)
        derivs.append(chain)
    if any(r is None for r in rel):
        return NormalForm(rel, proofs, None, None, None, None, None, None, None, None, None,
                          None, None, None, False, notes=notes + ["relative degree undefined"])

    yr = ca.vertcat(*[derivs[i][rel[i]] for i in range(m)])
    G = ca.jacobian(yr, u)
    if ca.depends_on(G, u):
        notes.append("y^(r) is not affine in u")
    G_dep_x = bool(ca.depends_on(G, x)) and not _matrix_zero(ca.jacobian(ca.vec(G), x))[0]
    if not G_dep_x:   # exactly state-free: drop structural (cancelling) state terms
        G = ca.substitute(G, x, zero_x)
    G_pos_proven = None if G_dep_x else _positive_proof(G)
    fG = ca.Function("G", [x, p, w], [G])
    G_pos_num = True
    for _ in range(n_samples):
        Gv = np.asarray(fG(rng.uniform(-1, 1, n), _random_positive(rng, p.numel()),
                           rng.uniform(-1, 1, w.numel())))
        if not np.all(np.linalg.eigvals(Gv).real > 0):
            G_pos_num = False
            break

    # 3. coordinates xi = (y, y', ..., y^(r-1)), z = N x
    xi = ca.vertcat(*[derivs[i][k] for i in range(m) for k in range(rel[i])])
    Jxi = ca.jacobian(xi, x)
    linear = not ca.depends_on(Jxi, ca.vertcat(x, u, w))
    A_lin = ca.substitute(ca.jacobian(f, x), ca.vertcat(x, u, w), ca.vertcat(zero_x, zero_u, zero_w))
    B_lin = ca.substitute(ca.jacobian(f, u), ca.vertcat(x, u, w), ca.vertcat(zero_x, zero_u, zero_w))
    if linear:
        f_work = f
        h_work = h
        xi_w, yr_w = xi, yr
    else:
        notes.append("output derivatives are nonlinear in x: A1 and A2 from the linearization")
        f_work = A_lin @ x + B_lin @ u
        h_work = ca.substitute(ca.jacobian(h, x), x, zero_x) @ x
        xi_w = ca.vertcat(*[_lie_chain(h_work[i], x, f_work, rel[i]) for i in range(m)])
        yr_w = ca.vertcat(*[_lie_chain(h_work[i], x, f_work, rel[i] + 1)[-1] for i in range(m)])
        Jxi = ca.jacobian(xi_w, x)
    nxi = xi_w.numel()
    zero_dim = n - nxi
    pvals = _random_positive(rng, p.numel())
    fJ = ca.Function("J", [p], [ca.substitute(Jxi, x, zero_x)])
    Jnum = np.asarray(fJ(pvals)).reshape(nxi, n)
    Bstruct = [not ca.depends_on(ca.jacobian(f[j], u), ca.vertcat(x, u, w, p))
               and ca.jacobian(f[j], u).is_zero() for j in range(n)]
    order = [j for j in range(n) if Bstruct[j]] + [j for j in range(n) if not Bstruct[j]]
    rows = []
    cur = Jnum
    for j in order:
        if len(rows) == zero_dim:
            break
        cand = np.vstack([cur, np.eye(n)[j]])
        if np.linalg.matrix_rank(cand, tol=1e-9) == cand.shape[0]:
            rows.append(j)
            cur = cand
    if len(rows) != zero_dim:
        raise ValueError("could not complete (y, y', ...) to coordinates")
    N = ca.DM.zeros(zero_dim, n)
    for k, j in enumerate(rows):
        N[k, j] = 1.0
    T = ca.vertcat(ca.substitute(Jxi, x, zero_x), N)
    xi_s = ca.vertcat(*[ca.SX.sym(_coord_name(i, k, m)) for i in range(m) for k in range(rel[i])])
    z_s = ca.vertcat(*[ca.SX.sym(f"z{k}") for k in range(zero_dim)]) if zero_dim else ca.SX(0, 1)
    x_of = ca.solve(T, ca.vertcat(xi_s, z_s))

    # A1 and f1 (class (2): r = 2 for every output)
    A1 = f1 = y_s = yd_s = None
    f1_dep = None
    if all(r == 2 for r in rel):
        idx_y = [2 * i for i in range(m)]
        idx_yd = [2 * i + 1 for i in range(m)]
        y_s = ca.vertcat(*[xi_s[k] for k in idx_y]) if m else ca.SX(0, 1)
        yd_s = ca.vertcat(*[xi_s[k] for k in idx_yd])
        ydd = ca.substitute(yr_w, x, x_of)
        at0 = ca.vertcat(xi_s, z_s, u, w)
        zero0 = ca.DM.zeros(at0.numel())
        A1 = ca.substitute(ca.jacobian(ydd, yd_s), at0, zero0)
        if linear:
            Gx = ca.substitute(G, x, x_of)
            f1 = ydd - A1 @ yd_s - Gx @ u
            f1 = ca.substitute(f1, u, zero_u)  # affine in u: the u-part is G u
            dep = ca.jacobian(f1, yd_s)
            zero, _ = _matrix_zero(dep)
            if zero:
                f1_dep = False
            else:
                fd = ca.Function("fd", [xi_s, z_s, p, w], [dep])
                f1_dep = any(np.max(np.abs(np.asarray(fd(rng.uniform(-1, 1, nxi),
                                                          rng.uniform(-1, 1, zero_dim),
                                                          _random_positive(rng, p.numel()),
                                                          rng.uniform(-1, 1, w.numel())))))
                             > 1e-12 for _ in range(n_samples))
                if not f1_dep:
                    notes.append("df1/dy' is numerically zero but not proven zero")

    # 4. zero dynamics
    A2 = None
    if zero_dim > 0:
        x_z = ca.substitute(x_of, xi_s, ca.DM.zeros(nxi))
        yr_z = ca.substitute(yr_w, ca.vertcat(x, w), ca.vertcat(x_z, zero_w))
        Gz = ca.jacobian(yr_z, u)
        b_z = ca.substitute(yr_z, u, zero_u)
        u_star = -ca.solve(Gz, b_z) if m > 1 else -b_z / Gz
        zdot = N @ ca.substitute(f_work, ca.vertcat(x, u, w), ca.vertcat(x_z, u_star, zero_w))
        A2 = ca.substitute(ca.jacobian(zdot, z_s), z_s, ca.DM.zeros(zero_dim))

    return NormalForm(
        relative_degree=rel, lower_order_proofs=proofs, G=G, G_depends_on_state=G_dep_x,
        G_positive_proven=G_pos_proven, G_positive_numeric=G_pos_num,
        A1=A1, f1=f1, f1_depends_on_ydot=f1_dep, y_sym=y_s, ydot_sym=yd_s, z_sym=z_s,
        zero_dim=zero_dim, A2=A2, coordinates_exact=linear, z_states=rows, notes=notes,
    )


def _coord_name(i: int, k: int, m: int) -> str:
    base = {0: "y", 1: "ydot", 2: "yddot"}.get(k, f"y_d{k}")
    return base if m == 1 else f"{base}{i}"


def _lie_chain(h: ca.SX, x: ca.SX, f: ca.SX, r: int) -> ca.SX:
    """(h, L_f h, ..., L_f^(r-1) h) as a column."""
    out = [h]
    for _ in range(r - 1):
        out.append(ca.jacobian(out[-1], x) @ f)
    return ca.vertcat(*out)


def is_hurwitz(A: np.ndarray) -> bool:
    """True iff every eigenvalue of the square matrix A has negative real part."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    return bool(A.size == 0 or np.all(np.linalg.eigvals(A).real < 0))


def expression_string(e: ca.SX) -> str:
    """Readable form of a scalar or matrix SX (entries via the exact normal form)."""
    e = ca.SX(e)
    if e.numel() == 1:
        return pretty(e)
    rows = ["[" + ", ".join(pretty(e[i, j]) for j in range(e.shape[1])) + "]"
            for i in range(e.shape[0])]
    return "[" + ", ".join(rows) + "]"


__all__ = ["IOModel", "NormalForm", "analyze", "is_hurwitz", "expression_string", "Rational"]
