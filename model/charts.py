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
#: controlled near s = 0. Measured: the foveal dual case at rtol 1e-11 stops with its step
#: below the floor right after an entry at t = 3.0019 s with atol 1e-14 (s to 1e-23 rad),
#: and runs with atol 1e-13, 1e-12, 1e-11 (427 entries each, k(3.1 s) equal to 1.4e-12).
#: Runs with atol >= 1e-13 (the default is 1e-9) are unaffected.
TUBE_ATOL_MIN = 1e-13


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
    the coordinates (:attr:`Layout.output_coordinate`)."""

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

    def applies(self, lay) -> bool:
        """Whether the chart can describe the states of the layout's plant."""
        return not self.needs_output_coordinate or lay.output_coordinate is not None

    def scales(self, lay) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(atol scale, hysteresis scale) per state component of ``lay``."""
        j = lay.output_coordinate if self.needs_output_coordinate else None

        def expand(v):
            return tuple(v[0] if i == j else v[1] if j is not None and i == lay.n + j else v[2]
                         for i in range(lay.nx))
        return expand(self.atol_scale), expand(self.hysteresis_scale)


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


def _tube_rates(x, sig, sigma, par, lay, qdd, kdot):
    n, j = lay.n, lay.output_coordinate
    dq = _replace(x[n:2 * n], j, x[n + j])
    return ca.vertcat(dq, _replace(qdd, j, sigma * (qdd[j] - sig["ddy_ref"] + sig["ddn"])), kdot)


def _tube_from_physical(xp, sig, sigma, par, lay):
    n, j = lay.n, lay.output_coordinate
    e = xp[j] - sig["y_ref"] + sig["n"]
    de = xp[n + j] - sig["dy_ref"] + sig["dn"]
    return _replace(_replace(xp, j, sigma * e - par["lam"]), n + j, sigma * de)


CHARTS: tuple[Chart, ...] = (
    Chart("physical", False, "(q, q', k)", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), False, 0.0,
          _phys_point, _phys_rates,
          lambda xp, sig, sigma, par, lay: ca.vertcat(*[xp[i] for i in range(lay.nx)]),
          lambda x, sig, sigma, par, lay: 1 + 0 * x[0]),
    Chart("tube", True, "(q, q', k) with y, y' replaced by s, s'; s = sigma e - lam",
          (TUBE_ATOL_SCALE[0], TUBE_ATOL_SCALE[1], TUBE_ATOL_SCALE[2]),
          (TUBE_HYSTERESIS_SCALE[0], TUBE_HYSTERESIS_SCALE[1], TUBE_HYSTERESIS_SCALE[2]), True, TUBE_ATOL_MIN,
          _tube_point, _tube_rates, _tube_from_physical,
          lambda x, sig, sigma, par, lay: x[lay.output_coordinate] + (1 + SIDE_FLIP) * par["lam"]),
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
