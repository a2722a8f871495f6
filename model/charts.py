"""Coordinate charts of the closed-loop state: what the integrator integrates.

The closed loop's physical state is x = (q, q', k): the plant's coordinates (for the
rod q = phi), their rates and the gain; the output is y = q[j] (the rod: phi). Near the tube boundary the
quantity every event and the square-root law depend on is the distance
s = |e| - lam, which in physical coordinates is the difference of two numbers of
size ~lam: the integrator resolves phi to about rtol |phi| + atol (2e-7 rad at the
defaults), while the two-exponent law slides at offsets s ~ 1e-16 ... 1e-6 rad outside
the tube. A chart that carries s itself as a state component, with its own absolute
tolerance, resolves it to its own relative accuracy.

``physical``  x = (q, q', k).
``tube``      x = (q, q', k) with q[j], q[j]' replaced by s, s' (for the rod (s, s', k)),
              where s = sigma e - lam and sigma = +1 or -1 the side of
              the tube the chart refers to (a discrete part of the state). The tube
              distance |e| - lam is s exactly on that side. Inside the tube, when the
              error has moved more than SIDE_FLIP lam across e = 0, the runtime flips
              sigma (a change of coordinates at a step end, not an event).

``slide``     the tube chart with s, s' replaced by ln s and w = s' / (omega s), omega
              the frequency of the square-root law's oscillation about the sliding
              offset; defined outside the tube only (s > 0), the chart of the
              two-exponent adaptor's ``slide`` mode. Both are held to the absolute
              tolerance SLIDE_RESOLUTION rtol: s to that relative accuracy, and an
              oscillation about the offset below it is not resolved (the method damps
              it), while k keeps the run's tolerances.

Each chart gives: the physical state and the error signals from x, the chart's rates
from the physical ones, the inverse map, the side function (sigma flips where it is
< 0) and per component the scale of the run's atol. Everything is a CasADi expression;
:mod:`vibrissa.codegen.closed_loop` turns them into C.

``sig`` below maps the time-signal names y_ref, dy_ref, ddy_ref, n, dn, ddn (rad,
rad/s, rad/s^2) to expressions; ``sigma`` is a symbol (+1 or -1; ignored by an unsided
chart).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import sys

import casadi as ca

from ._names import lookup

#: Inside the tube, the tube chart changes side when sigma e < -SIDE_FLIP lam (the error
#: is then nearer the other boundary); the change back needs the same distance the other
#: way, so flips cannot alternate at one point.
SIDE_FLIP = 0.5

#: Absolute tolerances of the tube chart, as multiples of the run's atol, for s, s' and
#: every other component: s is integrated to 1e-9 atol (1e-18 rad at the default atol = 1e-9), so that sliding
#: offsets down to ~1e-16 rad keep their relative accuracy; s' to 1e-6 atol. Measured
#: (docs/hybrid.md, "Coordinates"): with these and the default exit hysteresis the
#: exploratory two-exponent case has the same 184 entries at rtol 1e-6, 1e-7 and 1e-8
#: over its first second; with s to 1e-7 atol it has 193 / 190 / 184.
TUBE_ATOL_SCALE = (1e-9, 1e-6, 1.0)

#: Floors of the absolute tolerances, as multiples of the run's exit hysteresis h: with
#: h > 0 the automaton does not distinguish offsets below h, so s need not be resolved
#: below 1e-3 h (at the default h = 1e-15 rad the floor is 1e-18 rad, the atol above).
#: Without it a large h (1e-3 rad) and gamma >= 200 made steps that cross the boundary
#: at speed collapse below the step floor.
TUBE_HYSTERESIS_SCALE = (1e-3, 0.0, 0.0)

#: The tube chart takes the run's atol as at least this (in the units of each component
#: before its scale): s is not resolved below 1e-22 rad, nor s' below 1e-19 rad/s. s''
#: is the difference of the plant's and the reference's accelerations (up to ~5e3 rad/s^2
#: in the foveal case), so its rounding (~1e-12 rad/s^2) sets how finely s' and s can be
#: controlled near s = 0, and where the square-root law crosses s = 0 at speed a tighter
#: hold on s' asks for steps below the step floor (csrc/radau5.h, R5_FLOOR_ERR). Measured
#: over 40 s at rtol 1e-11 with atol 1e-14: the foveal dual case takes 2 steps at the floor
#: above the tolerance, 40 without this minimum (1292 entries either way); before such
#: steps were taken, it stopped right after an entry at t = 3.0019 s without it. Runs
#: with atol >= 1e-13 (the default is 1e-9) are unaffected.
TUBE_ATOL_MIN = 1e-13


#: The slide chart resolves ln s and the oscillation coordinate w = s' / (omega s) to the
#: absolute tolerance SLIDE_RESOLUTION x rtol: the tube distance to that relative
#: accuracy, an oscillation about the sliding offset below it not at all (the method
#: damps it), while k and the other components keep the run's tolerances. Measured
#: (docs/hybrid.md, "The slide mode"): a fixed 1e-3 left a deviation that seeded a
#: bounce at the hand back to the tube chart (exploratory: 709 / 709 / 708 entries over
#: 40 s at rtol 1e-6 / 1e-8 / 1e-10); a fixed 1e-5 made k plateau at ~2e-7 against the
#: unreduced law; 10 rtol ended a phase early enough at rtol 1e-6 for its tangential
#: entry to re-exit (710 / 708 / 708); 1 rtol has the unreduced law's counts at the three
#: and k converging with rtol, at 0.5 % more steps than 10 rtol.
SLIDE_RESOLUTION = 1.0

#: The slide chart's rate floor: no component is weighed finer than SLIDE_TIME_NOISE
#: times the error that the rounding of the stage times (eps |t| / 2) puts into a step at
#: the time floor h_min = 16 eps |t|, h_min eps |t| / 2 |d x_i' / dt| (the rate's
#: derivative in t at fixed x: the chart is relative to the moving reference, so at
#: s ~ 1e-20 rad, where omega s is ~1e-12 rad/s, a change of t by its rounding moves
#: w' by ~1e3 1/s). Without it the foveal dual case over 40 s at rtol 1e-11, atol 1e-14
#: took 1302 steps at the time floor above the tolerance in one dip of s to 1.8e-20 rad
#: at t = 37.98 s (docs/hybrid.md, "Step control"); at rtol 1e-6 it is at most 3e-3 of
#: rtol where the slide runs (foveal, at s = 1e-20 rad), beside the absolute tolerance
#: rtol on w.
SLIDE_TIME_NOISE = 10.0
EPS = sys.float_info.epsilon

#: In a mode whose law oscillates about a sliding offset (:attr:`Mode.oscillates
#: <vibrissa.model.automaton.Mode>`: the square-root law), the tube chart weighs the error
#: of s' against rtol max(|s'|, OSCILLATION_RATE_SCALE omega s) (plus its atol) instead of
#: rtol |s'|, omega the oscillation's frequency (:func:`oscillation_omega`): omega s is
#: the speed of an oscillation of amplitude s about the offset, so s' is resolved as
#: finely as s is (to rtol of it) rather than to rtol of its own size, which the decaying
#: oscillation makes ever smaller. The error norm takes the floor at each step's start.
#: Measured over 40 s (docs/hybrid.md, "Coordinates"): at 0.1 the three two-exponent
#: paper cases have the same entries, exits and decay starts at every rtol from 3e-6 to
#: 1e-10 as without it, in 20-28 % fewer steps at rtol 1e-6; at 0.3 the foveal case loses
#: a touch at rtol 3e-6 (1291 entries against 1292), at 1 one at 1e-6.
OSCILLATION_RATE_SCALE = 0.1

#: The run option (:class:`vibrissa.options.SolverOptions`) whose value "off" switches the
#: rate floors off with the slide mode: ``sliding="off"`` resolves the oscillation about
#: the sliding offset throughout, s' to rtol of its own size (the unreduced integration,
#: for comparisons).
RATE_FLOOR_OPTION = "sliding"

#: Floor of s under the square root of omega (rad): keeps the slide chart's maps finite
#: where the runtime evaluates them outside their domain (s <= 0, never integrated).
SLIDE_S_MIN = 1e-300


def tube_distance(e, par: Mapping):
    """s = |e| - lam (rad) from the error e: negative inside the tube."""
    return ca.fabs(e) - par["lam"]


@dataclass(frozen=True)
class Point:
    """A state in physical terms: coordinates q (rad), rates dq (rad/s), the gain, the
    error, its rate, and the tube distance s = |e| - lam as exactly as the chart knows it."""

    q: object
    dq: object
    k: object
    e: object
    de: object
    s: object


@dataclass(frozen=True)
class Chart:
    """One coordinate chart of the closed-loop state x = (q, q', k) of a plant (a
    :class:`vibrissa.model.parameters.Layout` ``lay``).

    Component i is integrated with the absolute tolerance
    max(max(atol, atol_min) * atol_scale_i, h * hysteresis_scale_i) (h the run's exit
    hysteresis), where
    the scales are given for (the output coordinate's slot, its rate's slot, every other
    component) and expanded by :meth:`scales`.
    ``point(x, sig, sigma, par, lay)`` -> :class:`Point`;
    ``rates(x, sig, sigma, par, lay, qdd, kdot)`` -> x' in chart coordinates;
    ``from_physical(xp, sig, sigma, par, lay)`` -> x; ``side(x, sig, sigma, par, lay)`` ->
    a value whose sign change (to < 0) makes the runtime flip sigma (sided charts only).
    ``needs_output_coordinate``: the chart applies only to plants whose output is one of
    the coordinates (:attr:`Layout.output_coordinate`). ``atol_rtol`` (for the same
    three kinds of slots; None: the scaled tolerance) makes a slot's absolute tolerance
    that multiple of the run's rtol, whatever its atol. ``selectable``: the run option ``coordinates`` may
    name the chart (a chart that holds only outside the tube is a mode's, not a run's).
    ``to_tube(x, sig, sigma, par, lay)`` and ``from_tube(xt, sig, sigma, par, lay)`` (sided
    charts): x in the tube chart's coordinates on the same side and back, without the
    physical state in between. The runtime changes between two such charts through them:
    e = sigma (lam + s) keeps s only to the rounding of lam (2.8e-17 rad at lam = 0.2
    rad), while the sliding offset goes down to 1e-20 rad before the slide hands back.
    ``rate_floor(x, sig, sigma, par, lay, run)``: per component a floor of the size the
    error norm weighs it by, rtol max(|x_i|, floor_i), in the modes whose law oscillates
    (``run``: the run's ``rtol``, the time ``t``, the step floor ``h_min`` there (s) and
    the mode's ``rates_t`` = d x'/dt at fixed x; the tube chart's
    :data:`OSCILLATION_RATE_SCALE`, the slide chart's :data:`SLIDE_TIME_NOISE`; None: no
    floor)."""

    name: str
    sided: bool
    coordinates: str
    atol_scale: tuple[float, float, float]
    hysteresis_scale: tuple[float, float, float]
    needs_output_coordinate: bool
    atol_min: float
    point: Callable
    rates: Callable
    from_physical: Callable
    side: Callable
    atol_rtol: tuple = (None, None, None)
    selectable: bool = True
    to_tube: Callable | None = None
    from_tube: Callable | None = None
    rate_floor: Callable | None = None

    def applies(self, lay) -> bool:
        """Whether the chart can describe the states of the layout's plant."""
        return not self.needs_output_coordinate or lay.output_coordinate is not None

    def scales(self, lay) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(atol scale, hysteresis scale) per state component of ``lay``."""
        return self.expand(self.atol_scale, lay), self.expand(self.hysteresis_scale, lay)

    def expand(self, v, lay) -> tuple:
        """A value per (output slot, rate slot, other) as one per state component."""
        j = lay.output_coordinate if self.needs_output_coordinate else None
        return tuple(v[0] if i == j else v[1] if j is not None and i == lay.n + j else v[2]
                     for i in range(lay.nx))


def _split(x, lay):
    n = lay.n
    return x[0:n], x[n:2 * n], x[2 * n]


def _phys_point(x, sig, sigma, par, lay):
    q, dq, k = _split(x, lay)
    j = lay.output_coordinate
    if j is not None:
        y, dy = q[j], dq[j]
    else:
        y = lay.plant.output_expr(q, par)
        dy = ca.mtimes(ca.jacobian(y, q), dq)
    e = y - sig["y_ref"] + sig["n"]
    return Point(q, dq, k, e, dy - sig["dy_ref"] + sig["dn"], tube_distance(e, par))


def _phys_rates(x, sig, sigma, par, lay, qdd, kdot):
    return ca.vertcat(x[lay.n:2 * lay.n], qdd, kdot)


def _replace(v, i, value):
    return ca.vertcat(*[value if r == i else v[r] for r in range(v.numel())])


def _tube_point(x, sig, sigma, par, lay):
    n, j, lam = lay.n, lay.output_coordinate, par["lam"]
    s, ds = x[j], x[n + j]
    e, de = sigma * (lam + s), sigma * ds
    # |e| - lam is s on the chart's side; on the far side -(lam + s) - lam
    dist = ca.if_else(lam + s >= 0, s, -2 * lam - s)
    q = _replace(x[0:n], j, sig["y_ref"] - sig["n"] + e)
    dq = _replace(x[n:2 * n], j, sig["dy_ref"] - sig["dn"] + de)
    return Point(q, dq, x[2 * n], e, de, dist)


def _tube_rate_floor(x, sig, sigma, par, lay, run):
    # OSCILLATION_RATE_SCALE omega s in the s' slot, 0 in the others (0 for s <= 0)
    pt = _tube_point(x, sig, sigma, par, lay)
    s = ca.fmax(pt.s, 0)
    scale = OSCILLATION_RATE_SCALE * oscillation_omega(s, pt.q, par, lay) * s
    return _replace(0 * x, lay.n + lay.output_coordinate, scale)


def _tube_rates(x, sig, sigma, par, lay, qdd, kdot):
    n, j = lay.n, lay.output_coordinate
    dq = _replace(x[n:2 * n], j, x[n + j])
    return ca.vertcat(dq, _replace(qdd, j, sigma * (qdd[j] - sig["ddy_ref"] + sig["ddn"])), kdot)


def _tube_from_physical(xp, sig, sigma, par, lay):
    n, j = lay.n, lay.output_coordinate
    e = xp[j] - sig["y_ref"] + sig["n"]
    de = xp[n + j] - sig["dy_ref"] + sig["dn"]
    return _replace(_replace(xp, j, sigma * e - par["lam"]), n + j, sigma * de)


def oscillation_omega(s, q, par, lay):
    """omega = sqrt(kappa G lam gamma / (2 sqrt(s))) (rad/s), the frequency of the
    square-root law's oscillation about the sliding offset s, with G = d y''/d u the
    high-frequency gain at the coordinates q (the slide chart's scale of s', and the
    tube chart's error weight of s' in the modes whose law oscillates)."""
    u = ca.SX.sym("u_G")
    acc = lay.plant.acceleration(par, q, ca.SX.zeros(lay.n), 0, u)[lay.output_coordinate]
    G = ca.substitute(ca.jacobian(acc, u), u, 0)
    return ca.sqrt(par["kappa"] * G * par["lam"] * par["gamma"] / (2 * ca.sqrt(ca.fmax(s, SLIDE_S_MIN))))


#: The slide mode starts at s >= SLIDE_SETTLE_MIN only, and ends where s falls below
#: SLIDE_FLOOR (rad) or the offset moves faster than SLIDE_W_BACK times the oscillation
#: (|s'| > SLIDE_W_BACK omega s): there the tube chart resolves the rest, the crossing
#: of s = 0 (which ln s cannot reach; near it ln s' = s'/s grows without bound) and a
#: fast end of the sliding. The gaps to the start condition keep the slide from
#: restarting at its own end.
SLIDE_FLOOR = 1e-20
SLIDE_SETTLE_MIN = 1e-17
SLIDE_W_BACK = 10.0

#: The slide mode starts where the oscillation about the offset has decayed below this
#: fraction of it. Measured over 40 s (docs/hybrid.md, "The slide mode"): at 1e-4 every
#: case has the unreduced law's entries at rtol 1e-6, 1e-8 and 1e-10, in 8 / 10 / 3 %
#: fewer steps (passive / exploratory / foveal) than at 1e-5; at 1e-3 the foveal case
#: gains a bounce pair at rtol 1e-6 (1294 entries against 1292) and stops with its step
#: below the floor at 1e-10 (t = 38.26 s). (Before the change of chart through the tube
#: coordinates, 1e-4 too changed the foveal entries: 592 over 5 s against 590.)
SLIDE_SETTLE = 1e-4


def settle_margin(pt: Point, sdd, par, lay):
    """>= 0 where the oscillation about the sliding offset has decayed below SLIDE_SETTLE
    of it: A <= SLIDE_SETTLE s with A = sqrt((s''/omega^2)^2 + (s'/omega)^2) the
    amplitude the state shows (s'' the square-root law's acceleration of s there), as
    a relative difference in [-1, 1]; -1 for s < SLIDE_SETTLE_MIN or omega = 0."""
    s = pt.s
    ds = ca.sign(pt.e) * pt.de
    om = oscillation_omega(s, pt.q, par, lay)
    # A <= SLIDE_SETTLE s, multiplied by omega^2 (no division: finite for every omega)
    lhs, rhs = SLIDE_SETTLE * s * om**2, ca.sqrt(sdd**2 + (om * ds) ** 2)
    margin = (lhs - rhs) / ca.fmax(ca.fmax(lhs, rhs), SLIDE_S_MIN)
    return ca.if_else(ca.logic_and(s >= SLIDE_SETTLE_MIN, om > 0), margin, -1)


def slide_keep(pt: Point, par, lay):
    """> 0 while the slide mode's conditions hold, s > SLIDE_FLOOR and |s'| <
    SLIDE_W_BACK omega s (the smaller of the two margins, dimensionless)."""
    s = ca.fmax(pt.s, SLIDE_S_MIN)
    slow, fast = ca.fabs(pt.de), SLIDE_W_BACK * oscillation_omega(s, pt.q, par, lay) * s
    return ca.fmin(pt.s / SLIDE_FLOOR - 1, (fast - slow) / ca.fmax(ca.fmax(fast, slow), SLIDE_S_MIN))


def _slide_point(x, sig, sigma, par, lay):
    n, j, lam = lay.n, lay.output_coordinate, par["lam"]
    s = ca.exp(x[j])
    e = sigma * (lam + s)
    q = _replace(x[0:n], j, sig["y_ref"] - sig["n"] + e)
    ds = x[n + j] * oscillation_omega(s, q, par, lay) * s
    de = sigma * ds
    dq = _replace(x[n:2 * n], j, sig["dy_ref"] - sig["dn"] + de)
    return Point(q, dq, x[2 * n], e, de, s)


def _slide_rates(x, sig, sigma, par, lay, qdd, kdot):
    n, j = lay.n, lay.output_coordinate
    pt = _slide_point(x, sig, sigma, par, lay)
    s, ds, w = pt.s, sigma * pt.de, x[n + j]
    # omega's rate along the motion, from its partial derivatives in s and q
    s_sym, q_sym = ca.SX.sym("s_w"), ca.SX.sym("q_w", n)
    om_sym = oscillation_omega(s_sym, q_sym, par, lay)
    dom_sym = ca.jacobian(om_sym, s_sym) * ds + ca.mtimes(ca.jacobian(om_sym, q_sym), pt.dq)
    om, dom = (ca.substitute(v, ca.vertcat(s_sym, q_sym), ca.vertcat(s, pt.q)) for v in (om_sym, dom_sym))
    sdd = sigma * (qdd[j] - sig["ddy_ref"] + sig["ddn"])
    rates_q = _replace(pt.dq, j, ds / s)
    rates_dq = _replace(qdd, j, sdd / (om * s) - w * (dom / om + ds / s))
    return ca.vertcat(rates_q, rates_dq, kdot)


def _slide_rate_floor(x, sig, sigma, par, lay, run):
    # SLIDE_TIME_NOISE h_min (eps |t| / 2) |d x'/dt| per component, in units of rtol
    noise = SLIDE_TIME_NOISE * run["h_min"] * (EPS / 2 * ca.fabs(run["t"])) * ca.fabs(run["rates_t"])
    return noise / run["rtol"]


def _slide_from_tube(xt, sig, sigma, par, lay):
    n, j = lay.n, lay.output_coordinate
    pt = _tube_point(xt, sig, sigma, par, lay)
    s = ca.fmax(xt[j], SLIDE_S_MIN)
    w = xt[n + j] / (oscillation_omega(s, pt.q, par, lay) * s)
    return _replace(_replace(xt, j, ca.log(s)), n + j, w)


def _slide_to_tube(x, sig, sigma, par, lay):
    n, j = lay.n, lay.output_coordinate
    pt = _slide_point(x, sig, sigma, par, lay)
    return _replace(_replace(x, j, pt.s), n + j, sigma * pt.de)


def _slide_from_physical(xp, sig, sigma, par, lay):
    return _slide_from_tube(_tube_from_physical(xp, sig, sigma, par, lay), sig, sigma, par, lay)


def _same(x, sig, sigma, par, lay):
    return x


CHARTS: tuple[Chart, ...] = (
    Chart("physical", False, "(q, q', k)", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), False, 0.0,
          _phys_point, _phys_rates,
          lambda xp, sig, sigma, par, lay: ca.vertcat(*[xp[i] for i in range(lay.nx)]),
          lambda x, sig, sigma, par, lay: 1 + 0 * x[0]),
    Chart("tube", True, "(q, q', k) with y, y' replaced by s, s'; s = sigma e - lam",
          (TUBE_ATOL_SCALE[0], TUBE_ATOL_SCALE[1], TUBE_ATOL_SCALE[2]),
          (TUBE_HYSTERESIS_SCALE[0], TUBE_HYSTERESIS_SCALE[1], TUBE_HYSTERESIS_SCALE[2]), True, TUBE_ATOL_MIN,
          _tube_point, _tube_rates, _tube_from_physical,
          lambda x, sig, sigma, par, lay: x[lay.output_coordinate] + (1 + SIDE_FLIP) * par["lam"],
          to_tube=_same, from_tube=_same, rate_floor=_tube_rate_floor),
    Chart("slide", True, "(q, q', k) with y, y' replaced by ln s, w = s' / (omega s); s = sigma e - lam > 0",
          (1.0, 1.0, TUBE_ATOL_SCALE[2]), (0.0, 0.0, 0.0), True, TUBE_ATOL_MIN,
          _slide_point, _slide_rates, _slide_from_physical,
          lambda x, sig, sigma, par, lay: 1 + 0 * x[0],
          atol_rtol=(SLIDE_RESOLUTION, SLIDE_RESOLUTION, None), selectable=False,
          to_tube=_slide_to_tube, from_tube=_slide_from_tube, rate_floor=_slide_rate_floor),
)
CHART_INDEX: dict[str, int] = {c.name: i for i, c in enumerate(CHARTS)}


def chart(name: str) -> Chart:
    """The :class:`Chart` called ``name`` (ValueError naming the choices otherwise)."""
    return lookup("chart", CHARTS, CHART_INDEX, name)


def charts_of(lay) -> tuple[Chart, ...]:
    """The charts that apply to a layout's plant, in :data:`CHARTS` order (the C code of
    a plant has these, indexed in this order)."""
    return tuple(c for c in CHARTS if c.applies(lay))


def time_signal_map(T, names) -> Mapping:
    """The time-signal vector T as a mapping name -> entry."""
    return {name: T[i] for i, name in enumerate(names)}
