"""The closed loop (plant + lambda-tracker + adaptor modes) as CasADi Functions.

Every function takes the time ``t`` (s), the state ``x = (phi, dphi, k)`` and the flat
parameter vector ``p`` of :mod:`vibrissa.model.parameters`; the code generator turns
them into C. Nothing here is numeric: the expressions come from the model.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..model import automaton as A
from ..model import controller, signals
from ..model import parameters as P
from ..model.plant import rod_acceleration


#: The time signals every closed-loop function reads, in vector order: tip force F (N),
#: reference and its rate (rad, rad/s), output noise and its rate (rad, rad/s). They
#: depend on t only, so the integrator computes them once per stage time.
TIME_SIGNALS: tuple[str, ...] = ("F", "y_ref", "dy_ref", "n", "dn")
NT = len(TIME_SIGNALS)


@dataclass(frozen=True)
class Symbols:
    t: ca.SX
    x: ca.SX
    p: ca.SX
    T: ca.SX
    clocks: ca.SX
    par: dict


def symbols() -> Symbols:
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", P.NX)
    p = ca.SX.sym("p", P.NP)
    T = ca.SX.sym("T", NT)
    clocks = ca.SX.sym("clk", len(A.CLOCKS))
    par, _ = P.unpack(p)
    return Symbols(t, x, p, T, clocks, par)


def _noise_blocks(sym: Symbols):
    return P.unpack(sym.p)[1]


def time_signals(sym: Symbols, noisy: bool = True) -> ca.SX:
    """The vector :data:`TIME_SIGNALS` as expressions of t; n = 0 if not ``noisy``."""
    y_ref, dy_ref = signals.reference(sym.t, sym.par)
    n, dn = signals.noise(sym.t, *_noise_blocks(sym)) if noisy else (0, 0)
    return ca.vertcat(signals.excitation(sym.t, sym.par), y_ref, dy_ref, n, dn)


def error_signals(sym: Symbols):
    """(e, e') of (7) from the time signals: e = phi - y_ref + n (rad), e' (rad/s)."""
    phi, dphi = sym.x[0], sym.x[1]
    T = sym.T
    return phi - T[1] + T[3], dphi - T[2] + T[4]


def mode_expressions(sym: Symbols, mode: str, *, jacobian_form: bool = False):
    """(xdot, e, u) of the closed loop in one adaptor mode, in terms of (T, x, p)."""
    phi, dphi, k = sym.x[0], sym.x[1], sym.x[2]
    e, de = error_signals(sym)
    kdot = controller.gain_rate(mode, e, k, sym.par, jacobian_form=jacobian_form)
    u = controller.control(e, de, k, kdot, sym.par)
    phidd = rod_acceleration(phi, dphi, sym.T[0], u, sym.par)
    return ca.vertcat(dphi, phidd, kdot), e, u


def functions() -> list[ca.Function]:
    """All Functions the C integrator needs, in a fixed order.

    ``time`` (t, p) -> T, the time signals, and its ``_clean`` variant without output
    noise (the noise sum costs two transcendental calls per slot, so noise-free
    scenarios skip it). Per mode: ``rhs_<mode>`` (T, x, p) -> xdot, ``jac_<mode>``
    (T, x, p) -> dense d xdot/dx (column-major), ``out_<mode>`` (T, x, p) -> (e, u).
    ``switch`` (t, T, x, p, clk) -> switching functions (clk: the automaton's clocks);
    ``time_scale`` (t, p) -> (tau, t_next, t_valid): the shortest time scale of the time
    signals that act at t, where a shorter one may start, and until when both hold (s;
    :func:`signals.time_scale`).
    Expressions go through common-subexpression elimination.
    """
    sym = symbols()
    out: list[ca.Function] = []
    for noisy, suffix in ((True, ""), (False, "_clean")):
        out.append(ca.Function(f"vib_casadi_time{suffix}", [sym.t, sym.p],
                               [ca.cse(time_signals(sym, noisy))], ["t", "p"], ["T"]))
    args, names = [sym.T, sym.x, sym.p], ["T", "x", "p"]
    for mode in P.MODES:
        xdot, e, u = mode_expressions(sym, mode)
        xdot_j, _, _ = mode_expressions(sym, mode, jacobian_form=True)
        jac = ca.densify(ca.jacobian(xdot_j, sym.x))
        for kind, expr, res in (("rhs", xdot, "xdot"), ("jac", jac, "J"),
                                ("out", ca.vertcat(e, u), "y")):
            out.append(ca.Function(f"vib_casadi_{kind}_{mode}", args, [ca.cse(expr)], names, [res]))
    e, _ = error_signals(sym)
    clk = {name: sym.clocks[i] for i, name in enumerate(A.CLOCKS)}
    sw = controller.switching_functions(sym.t, e, clk, sym.par)
    out.append(ca.Function("vib_casadi_switch", [sym.t, sym.T, sym.x, sym.p, sym.clocks], [sw],
                           ["t", "T", "x", "p", "clk"], ["g"]))
    amp, omega, _ = _noise_blocks(sym)
    tau, t_next, t_valid = signals.time_scale(sym.t, sym.par, amp, omega)
    out.append(ca.Function("vib_casadi_time_scale", [sym.t, sym.p], [ca.vertcat(tau, t_next, t_valid)],
                           ["t", "p"], ["scale"]))
    return out
