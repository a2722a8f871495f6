"""Analysis report of the vibrissa model: class-(2) normal form, units, open-loop rest.

:func:`analysis_report` returns a JSON-serializable dict; :func:`format_report` turns
it into text.  Conventions: when the zero dynamics is empty (n - 2m = 0),
``zero_dynamics.minimum_phase`` is ``None`` (the condition spectrum(A2) in C- is
vacuous, so there is nothing to decide) and ``minimum_phase_note`` says so.
"""
from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .normal_form import analyze, expression_string, is_hurwitz
from .plant import PLANT_PARAMETERS, vibrissa_io_model
from .units import torque_balance_units


def analysis_report(scenario: Any) -> dict[str, Any]:
    """Normal-form and units analysis of the vibrissa for one parameter set.

    Parameters
    ----------
    scenario : object
        Any object with float attributes m (kg), c (N/m), d (N s/m), L (m), a (m),
        g (m/s^2).

    Returns
    -------
    dict
        Keys ``parameters``, ``relative_degree`` (int), ``relative_degree_proof``,
        ``G`` (expression, value in 1/(kg m^2), depends_on_state, spectrum_in_C_plus,
        proof), ``A1`` (expression, value in 1/s), ``f1`` (expression, depends_on_ydot,
        ydot_part, note), ``zero_dynamics`` (dimension, A2, A2_value, minimum_phase,
        minimum_phase_note), ``class2`` and ``class2_note``, ``units`` (see
        :func:`vibrissa.model.units.torque_balance_units`) and ``open_loop``
        (eigenvalues of the linearization at the upright rest, upright_unstable).
    """
    values = {k: float(getattr(scenario, k)) for k in PLANT_PARAMETERS}
    model = vibrissa_io_model()
    nf = analyze(model)
    r = nf.relative_degree[0]

    def num(e: ca.SX) -> Any:
        v = nf.evaluate(e, model, values)
        return float(v.item()) if v.size == 1 else v.tolist()

    if nf.G_positive_proven:
        proof = ("symbolic: G is free of the state and a quotient of polynomials with "
                 "positive coefficients in the positive parameters")
    else:
        proof = "numeric only (random states and positive parameters)"
    G_value = nf.evaluate(nf.G, model, values)
    G_in_c_plus_here = bool(np.all(np.linalg.eigvals(np.atleast_2d(G_value)).real > 0))
    G = dict(expression=expression_string(nf.G), value=num(nf.G),
             depends_on_state=nf.G_depends_on_state,
             spectrum_in_C_plus=bool((nf.G_positive_proven or nf.G_positive_numeric)
                                     and G_in_c_plus_here),
             proven_for_all_positive_parameters=bool(nf.G_positive_proven),
             proof=proof, unit="1/(kg*m^2)")

    A1 = dict(expression=expression_string(nf.A1), value=num(nf.A1), unit="1/s") \
        if nf.A1 is not None else None
    f1: dict[str, Any] | None = None
    if nf.f1 is not None:
        f1 = dict(expression=expression_string(nf.f1), depends_on_ydot=nf.f1_depends_on_ydot,
                  ydot_part=expression_string(ca.jacobian(nf.f1, nf.ydot_sym)),
                  coordinates="y = phi, ydot = dphi, F = tip force (disturbance s1)",
                  note=("f1 depends on ydot (bounded linearly): class (2) holds only with "
                        "f1 allowed to depend on ydot" if nf.f1_depends_on_ydot else
                        "f1 does not depend on ydot"))

    if nf.zero_dim == 0:
        zd = dict(dimension=0, A2=None, A2_value=None, minimum_phase=None,
                  minimum_phase_note="empty zero dynamics (n - 2m = 0): the condition is vacuous")
    else:
        A2v = nf.evaluate(nf.A2, model, values)
        zd = dict(dimension=nf.zero_dim, A2=expression_string(nf.A2), A2_value=A2v.tolist(),
                  minimum_phase=is_hurwitz(A2v),
                  minimum_phase_note="spectrum(A2) in C- at these parameters"
                  if is_hurwitz(A2v) else "A2 is not Hurwitz")

    # open-loop linearization at the upright rest (phi = dphi = 0, F = M_u = 0)
    xuw = ca.vertcat(model.x, model.u, model.w)
    A = ca.substitute(ca.jacobian(model.f, model.x), xuw, ca.DM.zeros(xuw.numel()))
    A_value = np.asarray(nf.evaluate(A, model, values), dtype=float)
    if not np.all(np.isfinite(A_value)):
        raise ValueError("the plant's linearization overflows for these parameters: "
                         + ", ".join(f"{k} = {v:g}" for k, v in values.items())
                         + " (a^2 c, a^2 d, m g L and m L^2 must stay below ~1e308)")
    eig = np.linalg.eigvals(A_value)
    open_loop = dict(eigenvalues=[[float(e.real), float(e.imag)] for e in eig],
                     upright_unstable=bool(np.max(eig.real) > 0))

    return dict(
        model=("rigid rod on a viscoelastic support: states (phi, dphi), input M_u, "
               "output y = phi, disturbance F"),
        parameters=values,
        relative_degree=r,
        relative_degree_proof=nf.lower_order_proofs[0],
        G=G, A1=A1, f1=f1, zero_dynamics=zd,
        class2=bool(r == 2 and G["spectrum_in_C_plus"]),
        class2_note=("relative degree 2 and spectrum(G) in C+; f1 depends on ydot, so "
                     "(1) is of class (2) only with f1 allowed to depend on ydot"
                     if nf.f1_depends_on_ydot else "relative degree 2 and spectrum(G) in C+"),
        units=torque_balance_units(),
        open_loop=open_loop,
        sliding=_sliding(scenario),
        notes=list(nf.notes),
    )


def _sliding(scenario: Any) -> dict[str, Any] | None:
    """The equivalent gain rate on the tube boundary (model/sliding.py) for a full
    scenario: its definition and its values at t = 0 with k = k0 on both sides, and the
    fraction of [0, t_end] (k = k0, 2000 samples) where sliding is possible."""
    if not hasattr(scenario, "to_vector"):
        return None
    from .sliding import equivalent_gain_rate

    t = np.linspace(0.0, float(scenario.t_end), 2000)
    k0 = float(scenario.k0)
    at0 = {side: float(equivalent_gain_rate(scenario, 0.0, k0, sg)) for side, sg in (("+lam", 1.0), ("-lam", -1.0))}
    frac = {side: float(np.mean(equivalent_gain_rate(scenario, t, k0, sg) > 0))
            for side, sg in (("+lam", 1.0), ("-lam", -1.0))}
    out = dict(
        definition="kdot_eq = sigma e''|(kdot = 0, e = sigma lam, e' = 0) / (kappa G lam); the motion "
                   "can slide along |e| = lam while kdot_eq > 0",
        unit="N m/(rad s)", k=k0, at_t0=at0, fraction_possible=frac)
    if scenario.layout.n > 1:
        out["eta"] = "0 (the rest of the plant straight and at rest)"
    return out


def format_sliding(sl: dict[str, Any] | None) -> list[str]:
    """Text lines of the ``sliding`` entry of a report (none if it is absent)."""
    if not sl:
        return []
    out = ["", f"Sliding on the tube boundary: {sl['definition']}"]
    if sl.get("eta"):
        out.append(f"    (the other coordinates and rates eta at {sl['eta']})")
    out.append(f"    at t = 0, k = {sl['k']:g}: kdot_eq = " + ", ".join(
        f"{v:.6g} {sl['unit']} on {side}" for side, v in sl["at_t0"].items()))
    out.append("    fraction of [0, t_end] where sliding is possible (k held): " + ", ".join(
        f"{v:.3f} on {side}" for side, v in sl["fraction_possible"].items()))
    return out


def format_report(report: dict[str, Any]) -> str:
    """Human-readable text of an :func:`analysis_report` dict."""
    out: list[str] = []
    p = report["parameters"]
    out.append("Vibrissa model analysis")
    out.append("  " + report["model"])
    out.append("  parameters: " + ", ".join(f"{k} = {v:g}" for k, v in p.items()))
    out.append("")
    out.append(f"Relative degree: {report['relative_degree']}")
    for line in report["relative_degree_proof"]:
        out.append(f"    {line}")
    G = report["G"]
    out.append(f"High-frequency gain G = {G['expression']} = {G['value']:.6g} {G['unit']}")
    out.append(f"    spectrum(G) in C+: {G['spectrum_in_C_plus']} ({G['proof']})")
    if report["A1"] is not None:
        A1 = report["A1"]
        out.append(f"A1 = d(y'')/d(y') at rest = {A1['expression']} = {A1['value']:.6g} {A1['unit']}")
    if report["f1"] is not None:
        f1 = report["f1"]
        out.append(f"f1 = {f1['expression']}")
        out.append(f"    ({f1['coordinates']})")
        out.append(f"    depends on y': {f1['depends_on_ydot']}; df1/dy' = {f1['ydot_part']}")
        out.append(f"    {f1['note']}")
    zd = report["zero_dynamics"]
    out.append(f"Dimension of the zero dynamics (n - 2m): {zd['dimension']}")
    if zd["dimension"]:
        out.append(f"    A2 = {zd['A2']} = {zd['A2_value']}")
    mp = zd["minimum_phase"]
    out.append(f"    minimum phase: {'n/a' if mp is None else mp} ({zd['minimum_phase_note']})")
    out.append(f"Class (2): {report['class2']} ({report['class2_note']})")
    out.append("")
    u = report["units"]
    out.append(f"Units of the torque balance (expected {u['expected']}): "
               f"{'pass' if u['passed'] else 'FAIL'}")
    for row in u["terms"]:
        out.append(f"    {row['name']:<20} {row['unit']:<8} (scaling test: "
                   f"{row['scaling_unit']})  {row['expression']}")
    if u["vanishing"]:
        out.append("    identically zero: " + ", ".join(u["vanishing"]))
    pf = u["printed_factor"]
    out.append(f"    printed factor {pf['factor']} (a = height, a length) has unit "
                   f"{pf['factor_unit']}: spring term "
               f"in {pf['spring_unit']}, damper term in {pf['damper_unit']}; printed balance "
               f"homogeneous: {pf['balance_homogeneous']}")
    out.append("")
    ol = report["open_loop"]
    eig = ", ".join(f"{re:.6g}{im:+.6g}j" for re, im in ol["eigenvalues"])
    out.append(f"Open loop at the upright rest: eigenvalues {eig}; "
               f"{'unstable' if ol['upright_unstable'] else 'stable'}")
    out += format_sliding(report.get("sliding"))
    for note in report.get("notes", []):
        out.append(f"Note: {note}")
    return "\n".join(out)


def plant_report(check: Any, scenario: Any = None) -> dict[str, Any]:
    """A :class:`vibrissa.model.class2.Class2Report` as a JSON-serializable dict: plant,
    parameter values, state count, relative degree, G (expression, value at rest, proof),
    the zero dynamics (dimension, coordinates, A2 at rest, its eigenvalues, minimum phase),
    the verdict and the failed conditions by name; with ``scenario``, the equivalent gain
    rate on the tube boundary (``sliding``, as in :func:`analysis_report`)."""
    eig = None if check.A2_eigenvalues is None else [[float(np.real(e)), float(np.imag(e))]
                                                     for e in check.A2_eigenvalues]
    return dict(
        plant=check.plant, parameters=dict(check.values), n_states=check.n_states,
        relative_degree=check.relative_degree,
        G=dict(expression=check.G_text(), value_at_rest=check.G_rest,
               depends_on_state=check.G_depends_on_state, positive_proven=check.G_positive_proven,
               proof=check.G_proof),
        zero_dynamics=dict(dimension=check.zero_dynamics_dim, coordinates=list(check.z_states),
                           A2=None if check.A2 is None else np.asarray(check.A2, float).tolist(),
                           eigenvalues=eig, minimum_phase=check.minimum_phase),
        class2=check.is_class2, failed=list(check.failed), notes=list(check.notes),
        sliding=_sliding(scenario) if scenario is not None and check.relative_degree == 2
        and scenario.layout.output_coordinate is not None else None)
