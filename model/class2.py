"""Whether a plant is of the paper's class (2) and minimum phase: a short report.

:func:`check_class2` applies :func:`vibrissa.model.normal_form.analyze` to a
:class:`vibrissa.model.plants.Plant` (states x = (q, dq), input M_u, output y,
disturbance F frozen, parameters symbolic and positive) and checks the conditions the
lambda-tracker relies on:

1. relative degree 2 of y with respect to M_u;
2. high-frequency gain G = d y''/d M_u positive, proven for all positive parameters
   (and, when G depends on the state, for all states; see below);
3. zero dynamics (dimension n - 2m = 2 n_q - 2 for one input) Hurwitz at the rest
   point: spectrum(A2) in C-, A2 evaluated at the given parameter values.

A failed condition is listed by name with the numbers that decide it.

For a chain, G depends on the state (through the mass matrix).  The normal form's
exact test only covers state-free G, so a second sufficient test is applied: if the
output is y = c' q with constant c and M_u enters Lagrange's equations as the
generalized force c M_u (input and output collocated), then G = c' M(q)^-1 c, which is
positive for every q because M(q) >= sum_i I_i w_i w_i' > 0 (every link has a positive
moment of inertia I_i about its centre of mass for positive parameters, and the links'
angular velocities w_i' dq are independent: each is the link's joint rate plus its
ancestors').  M depends on q through sines and cosines only, so G is also bounded away
from 0 and infinity.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .mechanics import Kinematics, Scalar
from .normal_form import IOModel, NormalForm, analyze, expression_string, is_hurwitz
from .rational import NotRational, is_identically_zero, to_rational

if TYPE_CHECKING:
    from .plants import Plant, SymbolicPlant


@dataclass(frozen=True)
class Class2Report:
    """Result of :func:`check_class2`.

    Attributes
    ----------
    plant : str
        The plant's name.
    values : dict
        Parameter values (SI) at which the numbers below are evaluated.
    n_states : int
        n = 2 x (number of coordinates).
    relative_degree : int or None
        None if the input never reaches the output.
    G : SX or None
        High-frequency gain d y^(r)/d M_u as a function of the states and parameters
        (for an angle output: 1/(kg m^2)).
    G_depends_on_state : bool or None
    G_positive_proven : bool
        G > 0 proven for all positive parameters (and all states).
    G_proof : str
        How it was proven, or why not.
    G_rest : float or None
        G at the rest point and ``values``.
    zero_dynamics_dim : int or None
        n - r (n - 2m in class (2)).
    z_states : tuple of str
        The states used as zero-dynamics coordinates z.
    A2 : numpy.ndarray or None
        Linearization of the zero dynamics at the rest point (1/s and 1/s^2 entries),
        at ``values``; None when the zero dynamics is empty.
    A2_eigenvalues : numpy.ndarray or None
    minimum_phase : bool or None
        A2 Hurwitz; None when the zero dynamics is empty (nothing to decide).
    failed : tuple of str
        The failed conditions, each named; empty iff the plant is of class (2) and
        minimum phase at ``values``.
    notes : tuple of str
    normal_form, model
        The full :class:`~vibrissa.model.normal_form.NormalForm` (A1, f1, symbolic A2,
        ...) and the :class:`~vibrissa.model.normal_form.IOModel` it was computed from.
    """

    plant: str
    values: dict[str, float]
    n_states: int
    relative_degree: int | None
    G: ca.SX | None = field(repr=False, compare=False)
    G_depends_on_state: bool | None
    G_positive_proven: bool
    G_proof: str
    G_rest: float | None
    zero_dynamics_dim: int | None
    z_states: tuple[str, ...]
    A2: np.ndarray | None = field(repr=False, compare=False)
    A2_eigenvalues: np.ndarray | None = field(compare=False)
    minimum_phase: bool | None
    failed: tuple[str, ...]
    notes: tuple[str, ...] = ()
    normal_form: NormalForm | None = field(default=None, repr=False, compare=False)
    model: IOModel | None = field(default=None, repr=False, compare=False)

    @property
    def is_class2(self) -> bool:
        """True iff no condition failed."""
        return not self.failed

    def G_text(self) -> str:
        """G as readable text (exact normal form; may be long for chains)."""
        return "undefined" if self.G is None else expression_string(self.G)

    def summary(self) -> str:
        """A few lines of text."""
        lines = [f"plant {self.plant}: {self.n_states} states",
                 f"  relative degree: {self.relative_degree}"]
        if self.G_rest is not None:
            lines.append(f"  G at rest: {self.G_rest:.6g} "
                         f"({'state-dependent' if self.G_depends_on_state else 'constant'}; "
                         f"{'positive, proven' if self.G_positive_proven else 'not proven positive'})")
        lines.append(f"  zero dynamics: dimension {self.zero_dynamics_dim}")
        if self.A2_eigenvalues is not None:
            eig = ", ".join(f"{complex(e):.6g}" for e in self.A2_eigenvalues)
            lines.append(f"  eigenvalues of A2: {eig}")
            lines.append(f"  minimum phase: {self.minimum_phase}")
        lines.append("  class (2), minimum phase: "
                     + ("yes" if self.is_class2 else "no"))
        lines += [f"  failed: {f}" for f in self.failed]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _positive(x: Scalar) -> bool:
    """x > 0 for all positive values of its symbols (exact), or x a positive float."""
    if isinstance(x, (int, float)):
        return x > 0
    x = ca.SX(x)
    if x.is_constant():
        return float(ca.evalf(x)) > 0
    try:
        return to_rational(x).positive_for_positive_symbols()
    except NotRational:
        return False


def collocated_gain_proof(sym: "SymbolicPlant", values: Sequence[float] | None = None) -> str | None:
    """Proof that G = c' M(q)^-1 c > 0 for all states, for a constant linear output
    y = c' q whose c is also the generalized-force direction of M_u (module docstring):
    for all positive parameters, or with ``values`` (the parameter vector ``sym.p``) at
    those values; None if these conditions do not hold."""
    q, dq = sym.q, sym.dq
    n = q.numel()
    c = ca.jacobian(sym.y, q)
    if ca.depends_on(sym.y, dq) or ca.depends_on(c, ca.vertcat(q, dq, sym.p)):
        return None
    b = ca.jacobian(sym.rhs, sym.Mu)
    if ca.depends_on(b, ca.vertcat(q, dq, sym.F, sym.Mu)):
        return None
    try:
        if not all(is_identically_zero(c[0, i] - b[i]) for i in range(n)):
            return None
    except NotRational:
        return None
    c_num = np.asarray(ca.evalf(c), dtype=float).ravel()
    if not np.any(c_num != 0):
        return None
    system = sym.plant.system(sym.par, sym.F, sym.Mu)
    for lk in system.links:
        if values is None:
            if not (_positive(lk.mass) and _positive(lk.inertia_com())):
                return None
        else:
            at = ca.Function("mass_inertia", [sym.p], [ca.vertcat(lk.mass, lk.inertia_com())])
            if not np.all(np.asarray(at(values), dtype=float) > 0):
                return None
    kin = Kinematics(system, q, dq)
    W = ca.jacobian(ca.vertcat(*(kin.angle(lk.name) for lk in system.links)), q)
    if ca.depends_on(W, ca.vertcat(q, sym.p)):
        return None
    if abs(np.linalg.det(np.asarray(ca.evalf(W), dtype=float))) < 0.5:
        return None
    return ("exact: y = c'q with constant c = " + np.array2string(c_num, separator=", ")
            + ", and M_u acts as the generalized force c M_u (collocated), so "
            "G = c' M(q)^-1 c; M(q) >= sum_i I_i w_i w_i' > 0 for all q, since every "
            "link's mass and moment of inertia I_i are positive "
            + ("for positive parameters" if values is None else "at these parameter values")
            + " and the links' angular velocities w_i' dq are independent")


def check_class2(plant: "Plant", values: Mapping[str, float] | None = None,
                 seed: int = 0) -> Class2Report:
    """Relative degree, high-frequency gain, zero dynamics and minimum phase of a plant.

    Parameters
    ----------
    plant : Plant
    values : mapping, optional
        Parameter values (SI) overriding the plant's defaults, for the numeric parts
        (G at rest, A2 and its eigenvalues).  The relative degree and the sign of G are
        decided for all positive parameters.
    seed : int
        Seed of the random points used for numeric evidence.

    Returns
    -------
    Class2Report
        ``failed`` names each failed condition, e.g. ``"relative degree is 3, not 2"``,
        ``"high-frequency gain G is not provably positive: ..."``, ``"zero dynamics not
        Hurwitz (not minimum phase): ..."``.
    """
    vals = plant.resolve(values)
    sym = plant.symbolic(seed)
    model = sym.io_model()
    n = model.x.numel()
    if ca.depends_on(ca.jacobian(model.f, model.u), model.u):
        why = "the input M_u does not enter affinely (class (2) needs x' = f(x) + g(x) M_u)"
        return Class2Report(plant.name, vals, n, None, None, None, False, why, None,
                            None, (), None, None, None, (why,), model=model)
    rest = sym.evaluator(vals)(np.zeros(sym.q.numel()), np.zeros(sym.q.numel()), 0.0, 0.0)
    if not all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in rest):
        why = ("the plant's equations are not finite at the rest point at these parameter values "
               "(NaN or inf: check the builder and the values)")
        return Class2Report(plant.name, vals, n, None, None, None, False, why, None,
                            None, (), None, None, None, (why,), model=model)
    try:
        nf = analyze(model, seed=seed)
    except ValueError as exc:
        return Class2Report(plant.name, vals, n, None, None, None, False, str(exc), None,
                            None, (), None, None, None,
                            (f"normal form not available: {exc}",), model=model)
    failed: list[str] = []
    notes = list(nf.notes)
    r = nf.relative_degree[0]
    if r is None:
        failed.append("relative degree is undefined: the input M_u does not reach the output")
        return Class2Report(plant.name, vals, n, None, None, None, False,
                            "no relative degree", None, None, (), None, None, None,
                            tuple(failed), tuple(notes), nf, model)
    if r != 2:
        failed.append(f"relative degree is {r}, not 2")

    # high-frequency gain
    pv = [vals[k] for k in plant.parameter_names]
    G_fn = ca.Function("G", [model.x, model.p, model.w], [nf.G])
    G_rest = float(G_fn(np.zeros(n), pv, np.zeros(model.w.numel())))
    # the proofs hold for positive parameters; a user plant's own parameters may take
    # any value, so at a non-positive one G is judged at the values themselves
    nonpositive = [k for k in plant.parameter_names if not vals[k] > 0]
    if nf.G_positive_proven and not nonpositive:
        proven, proof = True, ("exact: G is free of the state and positive for all "
                               "positive parameters")
    elif nf.G_positive_proven and G_rest > 0 and not ca.depends_on(nf.G, model.w):
        proven, proof = True, (f"exact: G is free of the state, and G = {G_rest:.6g} > 0 at "
                               "these parameter values")
    else:
        colloc = collocated_gain_proof(sym, pv if nonpositive else None) if r == 2 else None
        proven = colloc is not None
        proof = colloc if proven else "no sufficient test applies"
    if not proven:
        if nonpositive:
            evidence = (f"the proofs hold for positive parameters, and {', '.join(nonpositive)} "
                        f"{'is' if len(nonpositive) == 1 else 'are'} not positive")
        elif not nf.G_positive_numeric:
            evidence = "negative at random states and parameters"
        else:
            evidence = "positive at random states and parameters, but not proven"
        sign = "negative" if G_rest < 0 else ("zero" if G_rest == 0 else "positive")
        failed.append(f"high-frequency gain G is not provably positive: G = {G_rest:.6g} "
                      f"({sign}) at the rest point; {evidence}")
    if nf.G_depends_on_state:
        notes.append("G depends on the state")

    # zero dynamics
    dim = nf.zero_dim
    z_names = tuple(model.x[j].name() for j in nf.z_states)
    A2 = eig = None
    minimum_phase = None
    if dim:
        A2 = nf.evaluate(nf.A2, model, vals).reshape(dim, dim)
        if not np.all(np.isfinite(A2)):
            # parameters whose products leave double range (m = 1e-300, L = 1e200, ...)
            failed.append("zero dynamics: A2 is not finite at these parameter values "
                          "(they are beyond double range for this plant)")
            minimum_phase = False
        else:
            eig = np.linalg.eigvals(A2)
            minimum_phase = is_hurwitz(A2)
        if eig is not None and not minimum_phase:
            bad = ", ".join(f"{complex(e):.6g}" for e in eig if e.real >= 0)
            failed.append("zero dynamics not Hurwitz (not minimum phase): eigenvalues of "
                          f"A2 with non-negative real part: {bad}")
    return Class2Report(plant.name, vals, n, r, nf.G, nf.G_depends_on_state, proven, proof,
                        G_rest, dim, z_names, A2, eig, minimum_phase, tuple(failed),
                        tuple(notes), nf, model)


__all__ = ["Class2Report", "check_class2", "collocated_gain_proof"]
