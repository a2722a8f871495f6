"""The closed loop (plant + lambda-tracker + adaptor modes) as CasADi Functions.

Every function takes the time ``t`` (s), the state ``x = (phi, dphi, k)`` and the flat
parameter vector ``p`` of :mod:`vibrissa.model.parameters`; the code generator turns
them into C. Nothing here is numeric: the expressions come from the model.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..model import controller, signals
from ..model import parameters as P
from ..model.plant import rod_acceleration


@dataclass(frozen=True)
class Symbols:
    t: ca.SX
    x: ca.SX
    p: ca.SX
    t_entry: ca.SX
    par: dict


def symbols() -> Symbols:
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", P.NX)
    p = ca.SX.sym("p", P.NP)
    t_entry = ca.SX.sym("tE")
    par = {name: p[i] for i, name in enumerate(P.SCALAR_NAMES)}
    return Symbols(t, x, p, t_entry, par)


def _noise_blocks(sym: Symbols):
    p = sym.p
    return (p[P.NOISE_AMP:P.NOISE_AMP + P.NOISE_MAX],
            p[P.NOISE_OMEGA:P.NOISE_OMEGA + P.NOISE_MAX],
            p[P.NOISE_PHASE:P.NOISE_PHASE + P.NOISE_MAX])


def error_signals(sym: Symbols, noisy: bool = True):
    """(e, e') of (7): e = phi - y_ref + n (rad), e' (rad/s); n = 0 if not ``noisy``."""
    phi, dphi = sym.x[0], sym.x[1]
    y_ref, dy_ref = signals.reference(sym.t, sym.par)
    n, dn = signals.noise(sym.t, *_noise_blocks(sym)) if noisy else (0, 0)
    return phi - y_ref + n, dphi - dy_ref + dn


def mode_expressions(sym: Symbols, mode: str, *, noisy: bool = True, jacobian_form: bool = False):
    """(xdot, e, u) of the closed loop in one adaptor mode."""
    phi, dphi, k = sym.x[0], sym.x[1], sym.x[2]
    e, de = error_signals(sym, noisy)
    kdot = controller.gain_rate(mode, e, k, sym.par, jacobian_form=jacobian_form)
    u = controller.control(e, de, k, kdot, sym.par)
    F = signals.excitation(sym.t, sym.par)
    phidd = rod_acceleration(phi, dphi, F, u, sym.par)
    return ca.vertcat(dphi, phidd, kdot), e, u


def functions() -> list[ca.Function]:
    """All Functions the C integrator needs, in a fixed order.

    Per mode: ``rhs_<mode>`` (t, x, p) -> xdot, ``jac_<mode>`` (t, x, p) -> dense
    d xdot/dx (column-major), ``out_<mode>`` (t, x, p) -> (e, u); each also as a
    ``_clean`` variant without output noise (the noise sum costs two transcendental
    calls per slot, so noise-free scenarios skip it). Shared: ``switch`` (t, x, p, tE)
    -> switching functions, ``signals`` (t, p) -> (F, y_ref, n). Expressions go
    through common-subexpression elimination.
    """
    sym = symbols()
    args, names = [sym.t, sym.x, sym.p], ["t", "x", "p"]
    out: list[ca.Function] = []
    for noisy, suffix in ((True, ""), (False, "_clean")):
        for mode in P.MODES:
            xdot, e, u = mode_expressions(sym, mode, noisy=noisy)
            xdot_j, _, _ = mode_expressions(sym, mode, noisy=noisy, jacobian_form=True)
            jac = ca.densify(ca.jacobian(xdot_j, sym.x))
            for kind, expr, res in (("rhs", xdot, "xdot"), ("jac", jac, "J"),
                                    ("out", ca.vertcat(e, u), "y")):
                out.append(ca.Function(f"vib_casadi_{kind}_{mode}{suffix}", args, [ca.cse(expr)],
                                       names, [res]))
    e, _ = error_signals(sym)
    sw = controller.switching_functions(sym.t, e, sym.t_entry, sym.par)
    out.append(ca.Function("vib_casadi_switch", args + [sym.t_entry], [sw], names + ["tE"], ["g"]))
    y_ref, _ = signals.reference(sym.t, sym.par)
    n, _ = signals.noise(sym.t, *_noise_blocks(sym))
    sig = ca.vertcat(signals.excitation(sym.t, sym.par), y_ref, n)
    out.append(ca.Function("vib_casadi_signals", [sym.t, sym.p], [sig], ["t", "p"], ["s"]))
    return out
