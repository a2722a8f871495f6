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
