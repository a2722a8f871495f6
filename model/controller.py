"""The lambda-tracker (7) and the adaptors' mode laws, as CasADi expressions.

Error and control (7): e = y - y_ref + n, u = -(k e + kappa (kdot e + k e')).
The adaptors (3), (9) and the two-exponent law are one hybrid automaton whose modes
each have one smooth law for kdot (docs/hybrid.md):

=========== ===================== ===========================================
mode        kdot                  used while
=========== ===================== ===========================================
grow_sq     gamma s^2             outside the tube (s = |e| - lam >= 0)
grow_sqrt   gamma sqrt(s)         dual adaptor, 0 <= s < dual_switch
hold        0                     inside, for t - t_E < t_d (monotone: always)
decay       -sigma k              inside, for t - t_E >= t_d
=========== ===================== ===========================================
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca

from .parameters import MODES

#: Offset added under the square root of the grow_sqrt law in the Jacobian used by
#: Newton iterations only (keeps it finite on the tube boundary s = 0); rad.
SQRT_JACOBIAN_OFFSET = 1e-20


def tube_distance(e, par: Mapping):
    """s = |e| - lam (rad): negative inside the tube."""
    return ca.fabs(e) - par["lam"]


def gain_rate(mode: str, e, k, par: Mapping, *, jacobian_form: bool = False):
    """kdot of one adaptor mode.

    Parameters
    ----------
    mode
        One of :data:`vibrissa.model.parameters.MODES`.
    jacobian_form
        For ``grow_sqrt``: the expression whose derivative the Newton Jacobian uses,
        gamma sqrt(s + SQRT_JACOBIAN_OFFSET), finite at s = 0.
    """
    s = tube_distance(e, par)
    if mode == "grow_sq":
        return par["gamma"] * s**2
    if mode == "grow_sqrt":
        shift = SQRT_JACOBIAN_OFFSET if jacobian_form else 0.0
        return par["gamma"] * ca.sqrt(ca.fmax(s, 0.0) + shift)
    if mode == "hold":
        return 0 * k
    if mode == "decay":
        return -par["sigma"] * k
    raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")


def control(e, de, k, kdot, par: Mapping):
    """Control torque of (7), u = -(k e + kappa (kdot e + k e')) in N m."""
    return -(k * e + par["kappa"] * (kdot * e + k * de))


def switching_functions(t, e, t_entry, par: Mapping):
    """(|e| - lam, |e| - lam - dual_switch, t - t_E - t_d): the zero crossings of these
    are the automaton's events (tube entry/exit, exponent change, dwell expiry)."""
    s = tube_distance(e, par)
    return ca.vertcat(s, s - par["dual_switch"], t - t_entry - par["t_d"])
