"""Plants as data: the public names of :mod:`vibrissa.model.plants`, the class-(2)
check of :mod:`vibrissa.model.class2` and :func:`compile` for plants of your own.

>>> from vibrissa import plants
>>> plants.elastic(links=2).check().zero_dynamics_dim
2
>>> plants.rod().check().failed
()

The shipped plants (``"rod"``, ``"elastic:2"``, ``"elastic:3"``) run from the installed
extension; any other plant, e.g. ``"elastic:4"`` or one you describe with
:class:`Plant`, is generated and compiled on first use (a C compiler is needed; the
result is cached, see :mod:`vibrissa.runtime_build`). A plant of your own, in a few
lines (a rod on a rotational spring at its base instead of the support spring):

>>> from vibrissa import Scenario, simulate
>>> from vibrissa.model.mechanics import MultibodySystem
>>> def build(par, F, M_u):
...     s = MultibodySystem(gravity=par["g"])
...     s.add_link("rod", par["m"], par["L"])
...     s.add_joint_spring("base_spring", "rod", par["k_base"])
...     s.add_point_force("tip_force", "rod", par["L"], F)
...     s.add_joint_torque("control_torque", "rod", M_u)
...     return s
>>> sprung = plants.Plant("sprung_rod", (plants.Parameter("m", "kg", 0.003, "mass"),
...                                      plants.Parameter("L", "m", 0.04, "length"),
...                                      plants.Parameter("k_base", "N*m/rad", 1e-3, "base spring"),
...                                      plants.Parameter("g", "m/s^2", 9.81, "gravity")),
...                       build, coordinates=("phi",))
>>> sprung.check().failed                        # class (2): relative degree 2, G > 0
()
>>> _ = plants.compile(sprung)                  # generate, compile, load; cached
>>> tr = simulate(Scenario.paper("exploratory", plant="sprung_rod", k_base=2e-3, t_end=0.5))
>>> tr.status, tr.scenario.k_base
('ok', 0.002)
"""
from __future__ import annotations

from types import ModuleType

from .model.class2 import Class2Report, check_class2
from .model.plants import (Parameter, Plant, SymbolicPlant, UnknownPlantError, bending_defaults, elastic,
                           plant, register, registered_names, rod, unregister)


def compile(plant: Plant) -> ModuleType:  # noqa: A001 - the name users look for
    """Generate the closed loop of ``plant`` as C, compile it into an extension module
    (cached by the hash of its C: compiled once per machine), load it and register the
    plant by its name, so that ``Scenario(plant=plant.name)`` simulates and sweeps it.
    Raises :class:`vibrissa.runtime_build.CompilerError` without a C compiler."""
    from .runtime_build import compile_plant

    return compile_plant(plant)


__all__ = ["Parameter", "Plant", "SymbolicPlant", "rod", "elastic", "bending_defaults", "plant", "register",
           "unregister", "registered_names", "compile", "UnknownPlantError",
           "check_class2", "Class2Report"]
