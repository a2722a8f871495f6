"""Plants as data: the public names of :mod:`vibrissa.model.plants` and the class-(2)
check of :mod:`vibrissa.model.class2`.

>>> from vibrissa import plants
>>> plants.elastic(links=2).check().zero_dynamics_dim
2
>>> plants.rod().check().failed
()

Simulation still runs the rigid rod only; these describe and analyse other plants.
"""
from __future__ import annotations

from .model.class2 import Class2Report, check_class2
from .model.plants import Parameter, Plant, SymbolicPlant, elastic, rod

__all__ = ["Parameter", "Plant", "SymbolicPlant", "rod", "elastic", "check_class2", "Class2Report"]
