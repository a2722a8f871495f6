"""The vibrissa of eq. (1): a rigid rod on a viscoelastic support, derived by Lagrange.

The rod (mass m, length L, pivot at its base, angle phi from the upright) carries a
horizontal spring c and damper d at height a (their other ends fixed to the ground),
a horizontal force F at its tip and the control torque M_u at the pivot; gravity g.
:func:`vibrissa_system` describes it with :mod:`vibrissa.model.mechanics`; the
equation of motion J0 phi'' = ... is not typed in anywhere here but derived.
"""
from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .mechanics import EquationsOfMotion, MultibodySystem, Scalar

if TYPE_CHECKING:
    from .normal_form import IOModel

#: Names of the plant parameters, in the order used by :func:`plant_symbols`.
PLANT_PARAMETERS: tuple[str, ...] = ("m", "c", "d", "L", "a", "g")

#: Element names of the derived torque balance, by category.
ELEMENTS: dict[str, str] = {
    "gravity": "gravity",
    "support_spring": "spring",
    "support_damper": "damper",
    "tip_force": "force",
    "control_torque": "torque",
}


def vibrissa_system(par: Mapping[str, Scalar], F: Scalar, Mu: Scalar) -> MultibodySystem:
    """The vibrissa as a one-link multi-body system.

    Parameters
    ----------
    par : mapping
        m (kg), c (N/m), d (N s/m), L (m), a (m), g (m/s^2); SX or float.
    F : SX or float
        Horizontal tip force (N).
    Mu : SX or float
        Pivot torque (N m).
    """
    sys = MultibodySystem(gravity=par["g"])
    sys.add_link("rod", par["m"], par["L"])          # uniform rod: J0 = m L^2 / 3
    sys.add_ground_spring("support_spring", "rod", par["a"], par["c"])
    sys.add_ground_damper("support_damper", "rod", par["a"], par["d"])
    sys.add_point_force("tip_force", "rod", par["L"], F, 0.0)
    sys.add_joint_torque("control_torque", "rod", Mu)
    return sys


def rod_equations(phi: Scalar, dphi: Scalar, F: Scalar, Mu: Scalar,
                  par: Mapping[str, Scalar]) -> EquationsOfMotion:
    """Derived equations of motion of the vibrissa, J0 phi'' = rhs, in terms of the
    given phi (rad) and dphi (rad/s) (SX expressions or floats).

    The derivation runs on fresh symbols, which are then replaced by ``phi``/``dphi``.
    """
    q = ca.SX.sym("phi")
    dq = ca.SX.sym("dphi")
    eom = vibrissa_system(par, F, Mu).derive(q, dq)
    old = ca.vertcat(q, dq)
    new = ca.vertcat(ca.SX(phi), ca.SX(dphi))

    def sub(e: ca.SX) -> ca.SX:
        return ca.substitute(e, old, new)

    return EquationsOfMotion(
        q=ca.SX(phi), dq=ca.SX(dphi), M=sub(eom.M), rhs=sub(eom.rhs),
        terms={k: sub(v) for k, v in eom.terms.items()}, categories=dict(eom.categories),
        T=sub(eom.T), V=sub(eom.V), R=sub(eom.R), input_power=sub(eom.input_power),
    )


def rod_acceleration(phi: Scalar, dphi: Scalar, F: Scalar, Mu: Scalar,
                     par: Mapping[str, Scalar]) -> ca.SX:
    """phi'' (rad/s^2) of the vibrissa as a CasADi SX expression.

    Parameters
    ----------
    phi, dphi : SX or float
        Angle from the upright (rad) and its rate (rad/s).
    F : SX or float
        Horizontal tip force (N).
    Mu : SX or float
        Control torque at the pivot (N m).
    par : mapping
        Keys m (kg), c (N/m), d (N s/m), L (m), a (m), g (m/s^2); SX or float.
    """
    eom = rod_equations(phi, dphi, F, Mu, par)
    return eom.rhs / eom.M


def plant_symbols() -> dict[str, ca.SX]:
    """Fresh SX symbols for the plant parameters :data:`PLANT_PARAMETERS`."""
    return {name: ca.SX.sym(name) for name in PLANT_PARAMETERS}


def vibrissa_io_model() -> "IOModel":
    """The vibrissa as an input-output model for :mod:`vibrissa.model.normal_form`:
    states (phi, dphi) (rad, rad/s), input M_u (N m), output y = phi, disturbance F
    (N), positive parameters (m, c, d, L, a, g)."""
    from .normal_form import IOModel

    par = plant_symbols()
    phi, dphi, F, Mu = (ca.SX.sym(n) for n in ("phi", "dphi", "F", "Mu"))
    acc = rod_acceleration(phi, dphi, F, Mu, par)
    return IOModel(x=ca.vertcat(phi, dphi), u=Mu, f=ca.vertcat(dphi, acc), h=phi,
                   p=ca.vertcat(*(par[k] for k in PLANT_PARAMETERS)), w=F, name="vibrissa")


@lru_cache(maxsize=64)
def _acceleration_function(values: tuple[float, ...]) -> ca.Function:
    par = dict(zip(PLANT_PARAMETERS, values))
    phi, dphi, F, Mu = (ca.SX.sym(n) for n in ("phi", "dphi", "F", "Mu"))
    return ca.Function("phidd", [phi, dphi, F, Mu],
                       [rod_acceleration(phi, dphi, F, Mu, par)])


def acceleration(scenario: Any, phi: Any, dphi: Any, F: Any, Mu: Any) -> np.ndarray:
    """phi'' (rad/s^2) of the derived model, evaluated numerically with broadcasting.

    Parameters
    ----------
    scenario : object
        Any object with float attributes m (kg), c (N/m), d (N s/m), L (m), a (m),
        g (m/s^2).
    phi, dphi, F, Mu : array_like
        Angle (rad), rate (rad/s), tip force (N), pivot torque (N m); broadcast
        against each other.

    Returns
    -------
    numpy.ndarray
        phi'' with the broadcast shape of the inputs (a 0-d array for scalars).
    """
    values = tuple(float(getattr(scenario, n)) for n in PLANT_PARAMETERS)
    f = _acceleration_function(values)
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (phi, dphi, F, Mu)))
    shape = arrays[0].shape
    size = int(np.prod(shape, dtype=int))
    if size == 0:
        return np.zeros(shape)
    rows = [ca.DM(a.reshape(1, size)) for a in arrays]
    out = np.asarray(f(*rows)).reshape(shape)
    return out
