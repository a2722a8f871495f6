"""The closed loop (plant + lambda-tracker + adaptor modes) as CasADi Functions.

Every function takes the time signals ``T`` (or the time ``t``, s), the state ``x`` (in
the coordinates of a chart of :mod:`vibrissa.model.charts`, with its side ``sigma``) and
the flat parameter vector ``p`` of :mod:`vibrissa.model.parameters`; the code generator
turns them into C. Nothing here is numeric: the expressions come from the model.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..model import automaton as A
from ..model import charts, controller, signals
from ..model import parameters as P


#: The time signals every closed-loop function reads, in vector order: tip force F (N),
#: reference and its first two derivatives (rad, rad/s, rad/s^2), output noise and its
#: first two derivatives (rad, rad/s, rad/s^2). They depend on t only, so the
#: integrator computes them once per stage time.
TIME_SIGNALS: tuple[str, ...] = ("F", "y_ref", "dy_ref", "n", "dn", "ddy_ref", "ddn")
NT = len(TIME_SIGNALS)


@dataclass(frozen=True)
class Symbols:
    lay: P.Layout
    t: ca.SX
    x: ca.SX
    p: ca.SX
    T: ca.SX
    clocks: ca.SX
    sigma: ca.SX
    par: dict

    @property
    def sig(self) -> dict:
        return charts.time_signal_map(self.T, TIME_SIGNALS)


def symbols(lay: P.Layout = P.ROD) -> Symbols:
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", lay.nx)
    p = ca.SX.sym("p", lay.np)
    T = ca.SX.sym("T", NT)
    clocks = ca.SX.sym("clk", len(A.CLOCKS))
    sigma = ca.SX.sym("sigma")
    par, _ = lay.unpack(p)
    return Symbols(lay, t, x, p, T, clocks, sigma, par)


def _noise_blocks(sym: Symbols):
    return sym.lay.unpack(sym.p)[1]


def time_signals(sym: Symbols, noisy: bool = True) -> ca.SX:
    """The vector :data:`TIME_SIGNALS` as expressions of t; n = 0 if not ``noisy``."""
    y_ref, dy_ref = signals.reference(sym.t, sym.par)
    n, dn = signals.noise(sym.t, *_noise_blocks(sym)) if noisy else (0, 0)
    ddy_ref = ca.jacobian(dy_ref, sym.t)
    ddn = ca.jacobian(dn, sym.t) if noisy else 0
    return ca.vertcat(signals.excitation(sym.t, sym.par), y_ref, dy_ref, n, dn, ddy_ref, ddn)


def mode_expressions(sym: Symbols, mode: str, chart: charts.Chart, *, jacobian_form: bool = False):
    """(xdot, e, u) of the closed loop in one adaptor mode, with the state x in the
    coordinates of ``chart``, in terms of (T, x, p, sigma)."""
    pt = chart.point(sym.x, sym.sig, sym.sigma, sym.par, sym.lay)
    kdot = controller.gain_rate(mode, pt.s, pt.k, sym.par, jacobian_form=jacobian_form)
    u = controller.control(pt.e, pt.de, pt.k, kdot, sym.par)
    qdd = sym.lay.plant.acceleration(sym.par, pt.q, pt.dq, sym.T[0], u)
    return chart.rates(sym.x, sym.sig, sym.sigma, sym.par, sym.lay, qdd, kdot), pt.e, u


def derived_quantities(sym: Symbols, pt, chart: charts.Chart, checks: bool = False) -> dict:
    """The quantities the switching functions read besides s (see
    :class:`vibrissa.model.automaton.SwitchingFunction`), at the point ``pt`` of
    ``chart``: ``settle``, the slide margin with the square-root law's acceleration of
    s, and ``slide_keep``. The slide mode starts from the tube chart only: elsewhere
    (and for a plant whose output is not a coordinate) they are constants, which costs
    the other adaptors' runs nothing."""
    lay = sym.lay
    out = {"settle": -1 + 0 * pt.s, "slide_keep": 1 + 0 * pt.s}
    if lay.output_coordinate is None:
        return out
    if chart.name == "slide":
        out["slide_keep"] = charts.slide_keep(pt, sym.par, lay)
    if not checks or chart.name != "tube":
        return out
    # s'' under the square-root law: the tube chart's rate of its s' component
    xdot, _, _ = mode_expressions(sym, "grow_sqrt", chart)
    sdd = xdot[lay.n + lay.output_coordinate]
    out["settle"] = charts.settle_margin(pt, sdd, sym.par, lay)
    return out


def functions(lay: P.Layout = P.ROD) -> list[ca.Function]:
    """All Functions the C integrator needs for the closed loop of the layout's plant, in
    a fixed order.

    ``time`` (t, p) -> T, the time signals, and its ``_clean`` variant without output
    noise (the noise sum costs two transcendental calls per slot, so noise-free
    scenarios skip it). Per chart c and mode m: ``rhs_<c>_<m>`` (T, x, p, sigma) ->
    xdot, ``jac_<c>_<m>`` (T, x, p, sigma) -> dense d xdot/dx (column-major), with x in
    the chart's coordinates and sigma its side (:mod:`vibrissa.model.charts`). Per
    mode: ``out_<m>`` (T, x, p) -> (e, u) at a physical state x. Per chart:
    ``switch_<c>`` (t, T, x, p, clk, sigma) -> switching functions (clk: the automaton's
    clocks), ``phys_<c>`` (T, x, p, sigma) -> the physical state, ``chart_<c>`` (T, xp,
    p, sigma) -> the chart's coordinates of a physical state xp, ``side_<c>`` (T, x, p,
    sigma) -> the side function; for a chart with tube maps, ``totube_<c>`` and
    ``fromtube_<c>`` (T, x, p, sigma) -> x in the tube chart's coordinates and back; for
    a chart with a rate floor, ``floor_<c>`` (T, x, p, sigma, run, dT) -> the floors of the
    error norm's weights, run = (rtol, t, h_min), dT = dT/dt from ``time_rate`` (t, p)
    (and its ``_clean`` variant)
    (:attr:`vibrissa.model.charts.Chart.rate_floor`), or where the floor takes the mode's
    rates, ``floor_<c>_<m>`` per mode m whose law oscillates and that the chart can
    integrate (:func:`vibrissa.model.automaton.modes_in_chart`).
    ``time_scale`` (t, p) -> (tau, t_next, t_valid): the shortest time scale of the time
    signals that act at t, where a shorter one may start, and until when both hold (s;
    :func:`signals.time_scale`).
    Expressions go through common-subexpression elimination.
    """
    sym = symbols(lay)
    out: list[ca.Function] = []
    for noisy, suffix in ((True, ""), (False, "_clean")):
        T = time_signals(sym, noisy)
        out.append(ca.Function(f"vib_casadi_time{suffix}", [sym.t, sym.p], [ca.cse(T)], ["t", "p"], ["T"]))
        out.append(ca.Function(f"vib_casadi_time_rate{suffix}", [sym.t, sym.p],
                               [ca.cse(ca.densify(ca.jacobian(T, sym.t)))], ["t", "p"], ["dT"]))
    args, names = [sym.T, sym.x, sym.p, sym.sigma], ["T", "x", "p", "sigma"]
    physical = charts.chart("physical")
    rates = {}     # (chart, mode) -> xdot, also taken by the floors below
    for c in charts.charts_of(lay):
        for mode in P.MODES:
            xdot, _, _ = mode_expressions(sym, mode, c)
            rates[c.name, mode] = xdot
            xdot_j, _, _ = mode_expressions(sym, mode, c, jacobian_form=True)
            jac = ca.densify(ca.jacobian(xdot_j, sym.x))
            for kind, expr, res in (("rhs", xdot, "xdot"), ("jac", jac, "J")):
                out.append(ca.Function(f"vib_casadi_{kind}_{c.name}_{mode}", args, [ca.cse(expr)], names, [res]))
    for mode in P.MODES:
        _, e, u = mode_expressions(sym, mode, physical)
        out.append(ca.Function(f"vib_casadi_out_{mode}", args[:3], [ca.cse(ca.vertcat(e, u))], names[:3], ["y"]))
    clk = {name: sym.clocks[i] for i, name in enumerate(A.CLOCKS)}
    for c in charts.charts_of(lay):
        pt = c.point(sym.x, sym.sig, sym.sigma, sym.par, lay)
        for kind, checks in (("switch", False), ("check", True)):
            sw = controller.switching_functions(sym.t, pt.s, clk, sym.par, derived_quantities(sym, pt, c, checks))
            out.append(ca.Function(f"vib_casadi_{kind}_{c.name}", [sym.t, sym.T, sym.x, sym.p, sym.clocks, sym.sigma],
                                   [sw], ["t", "T", "x", "p", "clk", "sigma"], ["g"]))
        maps = (("phys", ca.vertcat(pt.q, pt.dq, pt.k), "x", "xp"),
                ("chart", c.from_physical(sym.x, sym.sig, sym.sigma, sym.par, lay), "xp", "x_chart"),
                ("side", c.side(sym.x, sym.sig, sym.sigma, sym.par, lay), "x", "side"))
        if c.to_tube is not None:
            maps += (("totube", c.to_tube(sym.x, sym.sig, sym.sigma, sym.par, lay), "x", "x_tube"),
                     ("fromtube", c.from_tube(sym.x, sym.sig, sym.sigma, sym.par, lay), "x_tube", "x"))
        for kind, expr, xin, res in maps:
            out.append(ca.Function(f"vib_casadi_{kind}_{c.name}", args, [ca.cse(expr)],
                                   ["T", xin, "p", "sigma"], [res]))
    run, rates_t, dT = ca.SX.sym("run", 3), ca.SX.sym("rates_t", lay.nx), ca.SX.sym("dT", NT)
    fargs, fnames = args + [run, dT], names + ["run", "dT"]
    for c in charts.charts_of(lay):
        if c.rate_floor is None:
            continue
        info = {"rtol": run[0], "t": run[1], "h_min": run[2], "rates_t": rates_t}
        floor = c.rate_floor(sym.x, sym.sig, sym.sigma, sym.par, lay, info)
        if not ca.depends_on(floor, rates_t):        # one function for all its modes
            out.append(ca.Function(f"vib_casadi_floor_{c.name}", fargs, [ca.cse(floor)], fnames, ["floor"]))
            continue
        for mode in A.modes_in_chart(c.name):
            if A.mode(mode).oscillates:
                # the rates' derivative in t at fixed x goes through T: d xdot/dT dT/dt
                xdot = rates[c.name, mode]
                floor_m = ca.substitute(floor, rates_t, ca.densify(ca.mtimes(ca.jacobian(xdot, sym.T), dT)))
                out.append(ca.Function(f"vib_casadi_floor_{c.name}_{mode}", fargs, [ca.cse(floor_m)], fnames,
                                       ["floor"]))
    amp, omega, _ = _noise_blocks(sym)
    tau, t_next, t_valid = signals.time_scale(sym.t, sym.par, amp, omega)
    out.append(ca.Function("vib_casadi_time_scale", [sym.t, sym.p], [ca.vertcat(tau, t_next, t_valid)],
                           ["t", "p"], ["scale"]))
    return out
