"""A plant of one's own for the tests: a rod on a rotational spring k_base at its base
(instead of the support spring), built with vibrissa.model.mechanics."""
from __future__ import annotations

from vibrissa import plants
from vibrissa.model.mechanics import MultibodySystem

#: m (kg), L (m), k_base (N m/rad), g (m/s^2)
SPRING_ROD_PARAMETERS = (plants.Parameter("m", "kg", 0.003), plants.Parameter("L", "m", 0.04),
                         plants.Parameter("k_base", "N*m/rad", 1e-3), plants.Parameter("g", "m/s^2", 9.81))


def spring_rod_build(par, F, M_u):
    """build(par, F, M_u) of the rod on a base spring, tip force F, base torque M_u."""
    s = MultibodySystem(gravity=par["g"])
    s.add_link("rod", par["m"], par["L"])
    s.add_joint_spring("base_spring", "rod", par["k_base"])
    s.add_point_force("tip_force", "rod", par["L"], F)
    s.add_joint_torque("control_torque", "rod", M_u)
    return s


def spring_rod(name: str, **kw) -> plants.Plant:
    """The plant under ``name`` (further Plant fields as keywords, e.g. output=)."""
    return plants.Plant(name, SPRING_ROD_PARAMETERS, spring_rod_build, ("phi",), **kw)
