"""Coordinate charts of the closed-loop state: what the integrator integrates.

The closed loop's physical state is x = (phi, dphi, k). Near the tube boundary the
quantity every event and the square-root law depend on is the distance
s = |e| - lam, which in physical coordinates is the difference of two numbers of
size ~lam: the integrator resolves phi to about rtol |phi| + atol (2e-7 rad at the
defaults), while the two-exponent law slides at offsets s ~ 1e-16 ... 1e-6 rad outside
the tube. A chart that carries s itself as a state component, with its own absolute
tolerance, resolves it to its own relative accuracy.

``physical``  x = (phi, dphi, k).
``tube``      x = (s, s', k) with s = sigma e - lam and sigma = +1 or -1 the side of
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

#: Absolute tolerances of the tube chart per component, as multiples of the run's atol:
#: s is integrated to 1e-9 atol (1e-18 rad at the default atol = 1e-9), so that sliding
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


def tube_distance(e, par: Mapping):
    """s = |e| - lam (rad) from the error e: negative inside the tube."""
    return ca.fabs(e) - par["lam"]


@dataclass(frozen=True)
class Point:
    """A state in physical terms: angle, rate, gain, error, its rate, and the tube
    distance s = |e| - lam as exactly as the chart knows it."""

    phi: object
    dphi: object
    k: object
    e: object
    de: object
    s: object


@dataclass(frozen=True)
class Chart:
    """One coordinate chart: component i is integrated with the absolute tolerance
    max(atol * atol_scale[i], h * hysteresis_scale[i]) (h the run's exit hysteresis).
    ``point(x, sig, sigma, par)`` -> :class:`Point`;
    ``rates(x, sig, sigma, par, phidd, kdot)`` -> x' in chart coordinates;
    ``from_physical(xp, sig, sigma, par)`` -> x; ``side(x, sig, sigma, par)`` -> a value
    whose sign change (to < 0) makes the runtime flip sigma (sided charts only)."""

    name: str
    sided: bool
    coordinates: str
    atol_scale: tuple[float, ...]
    hysteresis_scale: tuple[float, ...]
    point: Callable
    rates: Callable
    from_physical: Callable
    side: Callable


def _phys_point(x, sig, sigma, par):
    e = x[0] - sig["y_ref"] + sig["n"]
    return Point(x[0], x[1], x[2], e, x[1] - sig["dy_ref"] + sig["dn"], tube_distance(e, par))


def _phys_rates(x, sig, sigma, par, phidd, kdot):
    return ca.vertcat(x[1], phidd, kdot)


def _tube_point(x, sig, sigma, par):
    s, ds, lam = x[0], x[1], par["lam"]
    e, de = sigma * (lam + s), sigma * ds
    # |e| - lam is s on the chart's side; on the far side -(lam + s) - lam
    dist = ca.if_else(lam + s >= 0, s, -2 * lam - s)
    return Point(sig["y_ref"] - sig["n"] + e, sig["dy_ref"] - sig["dn"] + de, x[2], e, de, dist)


def _tube_rates(x, sig, sigma, par, phidd, kdot):
    return ca.vertcat(x[1], sigma * (phidd - sig["ddy_ref"] + sig["ddn"]), kdot)


def _tube_from_physical(xp, sig, sigma, par):
    e = xp[0] - sig["y_ref"] + sig["n"]
    de = xp[1] - sig["dy_ref"] + sig["dn"]
    return ca.vertcat(sigma * e - par["lam"], sigma * de, xp[2])


CHARTS: tuple[Chart, ...] = (
    Chart("physical", False, "(phi, dphi, k)", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), _phys_point, _phys_rates,
          lambda xp, sig, sigma, par: ca.vertcat(xp[0], xp[1], xp[2]),
          lambda x, sig, sigma, par: 1 + 0 * x[0]),
    Chart("tube", True, "(s, s', k), s = sigma e - lam", TUBE_ATOL_SCALE, TUBE_HYSTERESIS_SCALE,
          _tube_point, _tube_rates,
          _tube_from_physical,
          lambda x, sig, sigma, par: x[0] + (1 + SIDE_FLIP) * par["lam"]),
)
CHART_INDEX: dict[str, int] = {c.name: i for i, c in enumerate(CHARTS)}


def chart(name: str) -> Chart:
    """The :class:`Chart` called ``name`` (ValueError naming the choices otherwise)."""
    return lookup("chart", CHARTS, CHART_INDEX, name)


def time_signal_map(T, names) -> Mapping:
    """The time-signal vector T as a mapping name -> entry."""
    return {name: T[i] for i, name in enumerate(names)}
