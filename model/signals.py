"""Symbolic signals of the closed loop as CasADi expressions of time t (s).

``par`` is a mapping from parameter names (see :mod:`vibrissa.model.parameters`) to
CasADi symbols or numbers; ``noise`` holds three equally long column vectors
(amplitude rad, angular frequency rad/s, phase rad). Unused noise slots have zero
amplitude and contribute nothing.
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca


def excitation(t, par: Mapping):
    """Tip force F(t) = F_amp cos(F_omega t) + gust_amp exp(-((t - gust_time)/gust_width)^2), N."""
    gust = par["gust_amp"] * ca.exp(-((t - par["gust_time"]) / par["gust_width"]) ** 2)
    return par["F_amp"] * ca.cos(par["F_omega"] * t) + gust


def reference(t, par: Mapping):
    """(y_ref, y_ref') of y_ref(t) = ref_amp sin(2 pi ref_freq t): rad, rad/s."""
    w = 2 * ca.pi * par["ref_freq"]
    return par["ref_amp"] * ca.sin(w * t), par["ref_amp"] * w * ca.cos(w * t)


def noise(t, amp, omega, phase):
    """(n, n') of n(t) = sum_i amp_i sin(omega_i t + phase_i): rad, rad/s."""
    arg = omega * t + phase
    return ca.sum1(amp * ca.sin(arg)), ca.sum1(amp * omega * ca.cos(arg))


#: Half-width of the interval around gust_time where the gust acts, in gust widths:
#: outside it exp(-((t - gust_time)/gust_width)^2) < exp(-36) = 2.3e-16, below one
#: rounding unit of gust_amp.
GUST_REACH = 6.0


def time_scale(t, par: Mapping, amp, omega):
    """(tau, t_next, t_valid) at time t (s): the shortest time scale among the signals
    that act at t, the time after t from which a shorter one may act, and a time such
    that both stay what they are at t for every t' in [t, t_valid) (a caller may keep
    them there).

    The periodic signals act everywhere they are switched on: the reference period
    1/ref_freq, the excitation period 2 pi/F_omega and the noise periods 2 pi/|omega_i|.
    The gust acts only on [gust_time - R w, gust_time + R w] (w = gust_width, R =
    :data:`GUST_REACH`), with the scale w. tau is inf when no signal acts; t_next is the
    start of the gust's interval while t lies before it, inf otherwise. The integrator
    bounds its steps by a fraction of tau (the switching functions depend on t through
    these signals) and ends a step at t_next rather than cross it, so that a short gust
    limits the steps only where it acts, and a gust outside the horizon not at all."""
    def on(cond, scale):
        return ca.if_else(cond, scale, ca.inf)

    gust_on = ca.logic_and(par["gust_amp"] != 0, par["gust_width"] > 0)
    gust_lo = par["gust_time"] - GUST_REACH * par["gust_width"]
    gust_hi = par["gust_time"] + GUST_REACH * par["gust_width"]
    scales = [
        on(ca.logic_and(par["ref_amp"] != 0, par["ref_freq"] > 0), 1 / par["ref_freq"]),
        on(ca.logic_and(par["F_amp"] != 0, par["F_omega"] > 0), 2 * ca.pi / par["F_omega"]),
        on(ca.logic_and(gust_on, ca.logic_and(t >= gust_lo, t <= gust_hi)), par["gust_width"]),
    ]
    for i in range(amp.shape[0]):
        w = ca.fabs(omega[i])
        scales.append(on(ca.logic_and(amp[i] != 0, w > 0), 2 * ca.pi / w))
    tau = scales[0]
    for s in scales[1:]:
        tau = ca.fmin(tau, s)
    t_next = on(ca.logic_and(gust_on, t < gust_lo), gust_lo)
    # piecewise constant in t: before the gust's interval, inside it (closed), after it
    t_valid = ca.if_else(ca.logic_not(gust_on), ca.inf,
                         ca.if_else(t < gust_lo, gust_lo, ca.if_else(t <= gust_hi, gust_hi, ca.inf)))
    return tau, t_next, t_valid
