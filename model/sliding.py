"""Sliding on the tube boundary: the equivalent gain rate of the lambda-tracker.

For a plant of class (2) with one output (m = 1) under the tracker (7),
u = -(k e + kappa (kdot e + k e')), the control is affine in kdot with coefficient
-kappa e, and the output's second derivative is affine in u with the high-frequency
gain G, so

    e'' = e''|_{kdot = 0} - kappa G e kdot.

A motion that stays on the tube boundary |e| = lam (e = sigma lam, sigma = sign e,
e' = 0) therefore needs the gain rate

    kdot_eq = sigma e''|_{kdot = 0, e = sigma lam, e' = 0} / (kappa G lam),

and exists while kdot_eq > 0: the plant, with k held, pushes e outwards. The
two-exponent law kdot = gamma sqrt(|e| - lam) then holds the error at the offset
s* ~ (kdot_eq / gamma)^2 just outside the tube.

For a plant with zero dynamics (an elastic chain with base-angle output) kdot_eq also
depends on the other coordinates and their rates, eta (the output coordinate and its
rate are fixed by e = sigma lam, e' = 0); they are an argument then.

Everything here is derived with CasADi from the closed loop's own expressions (the
plant's acceleration of :mod:`vibrissa.model.plants`, the controller of
:mod:`vibrissa.model.controller`, the signals of :mod:`vibrissa.model.signals`, whose
second derivatives y_ref'' and n'' enter e''); nothing is typed in.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from . import controller, signals
from . import parameters as P


@dataclass(frozen=True)
class SlidingAnalysis:
    """The equivalent gain rate on the tube boundary as CasADi Functions.

    ``kdot_eq(t, k, p, sigma)`` -> kdot_eq (N m/(rad s)); ``e_dd0(t, k, p, sigma)`` -> the
    output's acceleration with kdot = 0 on the boundary (rad/s^2); ``G(t, k, p, sigma)``
    -> the high-frequency gain there (1/(kg m^2)). ``p`` is the parameter vector of the
    plant's :class:`~vibrissa.model.parameters.Layout`, ``sigma`` = +1 or -1 the side of
    the tube. For a plant with more than one coordinate every function takes ``eta``
    last: the other coordinates (rad), then their rates (rad/s).
    """

    kdot_eq: ca.Function
    e_dd0: ca.Function
    G: ca.Function


@lru_cache(maxsize=8)
def analysis(lay: P.Layout = P.ROD) -> SlidingAnalysis:
    """Derive k̇_eq for the closed loop of the layout's plant (cached)."""
    j = lay.output_coordinate
    if j is None:
        raise ValueError(f"plant {lay.plant.name!r}: the sliding analysis needs the output to be a coordinate")
    t, k, sigma, u = ca.SX.sym("t"), ca.SX.sym("k"), ca.SX.sym("sigma"), ca.SX.sym("u")
    n = lay.n
    eta = ca.SX.sym("eta", 2 * (n - 1))
    p = ca.SX.sym("p", lay.np)
    par, (amp, omega, phase) = lay.unpack(p)
    y_ref, dy_ref = signals.reference(t, par)
    n_sig, dn = signals.noise(t, amp, omega, phase)
    ddy_ref, ddn = ca.jacobian(dy_ref, t), ca.jacobian(dn, t)
    # on the boundary: e = sigma lam, e' = 0
    e, de = sigma * par["lam"], 0
    others = [i for i in range(n) if i != j]
    qs, dqs = [], []
    for i in range(n):
        if i == j:
            qs.append(y_ref - n_sig + e)
            dqs.append(dy_ref - dn + de)
        else:
            qs.append(eta[others.index(i)])
            dqs.append(eta[n - 1 + others.index(i)])
    acc = lay.plant.acceleration(par, ca.vertcat(*qs), ca.vertcat(*dqs), signals.excitation(t, par), u)[j]
    G = ca.jacobian(acc, u)
    u0 = controller.control(e, de, k, 0, par)          # the control with kdot = 0
    e_dd0 = ca.substitute(acc, u, u0) - ddy_ref + ddn
    kdot_eq = sigma * e_dd0 / (par["kappa"] * G * par["lam"])
    args, names = [t, k, p, sigma], ["t", "k", "p", "sigma"]
    if n > 1:
        args, names = args + [eta], names + ["eta"]
    return SlidingAnalysis(
        kdot_eq=ca.Function("kdot_eq", args, [ca.substitute(kdot_eq, u, 0)], names, ["kdot_eq"]),
        e_dd0=ca.Function("e_dd0", args, [ca.substitute(e_dd0, u, 0)], names, ["e_dd0"]),
        G=ca.Function("G", args, [ca.substitute(G, u, 0)], names, ["G"]),
    )


def equivalent_gain_rate(scenario, t, k, sigma, eta=None) -> np.ndarray:
    """k̇_eq (N m/(rad s)) of ``scenario`` at times ``t`` (s) with gains ``k`` (N m/rad) on
    the side ``sigma`` (+1/-1) of the tube; arrays broadcast. For a plant with more than
    one coordinate, ``eta`` (shape (..., 2 (n - 1)): the other coordinates in rad, then
    their rates in rad/s; default 0, the rest of the chain straight and at rest) is
    broadcast along. Sliding is possible where it is > 0."""
    lay = scenario.layout
    an = analysis(lay)
    t, k, sigma = np.broadcast_arrays(np.asarray(t, float), np.asarray(k, float), np.asarray(sigma, float))
    p = np.asarray(scenario.to_vector(), float)
    size = t.size
    args = [t.ravel()[None, :], k.ravel()[None, :], np.tile(p[:, None], (1, size)), sigma.ravel()[None, :]]
    if lay.n > 1:
        m = 2 * (lay.n - 1)
        e = np.zeros(m) if eta is None else np.asarray(eta, float)
        e = np.broadcast_to(e, t.shape + (m,)).reshape(size, m).T
        args.append(np.ascontiguousarray(e))
    elif eta is not None:
        raise ValueError("eta is for plants with more than one coordinate")
    out = an.kdot_eq.map(size)(*args)
    return np.asarray(out, float).reshape(t.shape)
