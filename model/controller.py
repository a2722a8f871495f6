"""The lambda-tracker (7) and the adaptors' gain laws, as CasADi expressions.

Error and control (7): e = y - y_ref + n, u = -(k e + kappa (kdot e + k e')).
The adaptors (3), (9) and the two-exponent law are hybrid automata whose modes each
have one smooth law for kdot; modes, laws and switching functions are declared in
:mod:`vibrissa.model.automaton` (and tabulated in docs/hybrid.md).
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca

from . import automaton as A
from .automaton import SQRT_JACOBIAN_OFFSET
from .charts import tube_distance

__all__ = ["SQRT_JACOBIAN_OFFSET", "tube_distance", "gain_rate", "control", "switching_functions"]


def gain_rate(mode: str, s, k, par: Mapping, *, jacobian_form: bool = False):
    """kdot of one adaptor mode (N m/(rad s)) at the tube distance s = |e| - lam (rad).

    Parameters
    ----------
    mode
        The name of one of :data:`vibrissa.model.automaton.MODES`.
    s
        The tube distance, as exactly as the state's chart knows it
        (:attr:`vibrissa.model.charts.Point.s`).
    jacobian_form
        Ask for the expression whose derivative the Newton Jacobian uses (for
        ``grow_sqrt``: gamma sqrt(s + SQRT_JACOBIAN_OFFSET), finite at s = 0).
    """
    return A.mode(mode).law(s, k, par, jacobian_form)


def control(e, de, k, kdot, par: Mapping):
    """Control torque of (7), u = -(k e + kappa (kdot e + k e')) in N m."""
    return -(k * e + par["kappa"] * (kdot * e + k * de))


def switching_functions(t, s, clocks: Mapping, par: Mapping, derived: Mapping):
    """The vector of :data:`vibrissa.model.automaton.SWITCHING` at time t and tube
    distance s = |e| - lam with the automaton's clocks (a mapping name -> value) and the
    quantities ``derived`` at the state (see :class:`~vibrissa.model.automaton.SwitchingFunction`):
    its zero crossings are the events."""
    return ca.vertcat(*[g.expr(t, s, clocks, par, derived) for g in A.SWITCHING])
