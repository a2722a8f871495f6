"""vibrissa: an animal whisker as a mechanical system under adaptive lambda-tracking.

The symbolic model (:mod:`vibrissa.model`) is turned into C by :mod:`vibrissa.codegen`;
the compiled extension integrates the hybrid closed loop. The public API:

- :class:`Scenario`, :class:`Noise`: describe a case (SI units, angles in rad);
- :func:`simulate` -> :class:`Trajectory` (raises :class:`SimulationError`);
- :class:`SolverOptions`: the integrator's tolerances and limits (or their names as keywords);
- :func:`sweep`, :func:`sweep_points`: parameter sweeps;
- :mod:`vibrissa.plants` and :func:`compile`: plants as data (the rod, elastic chains,
  plants of your own compiled at run time).

Attributes are imported on first use, so ``import vibrissa`` stays cheap.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what type checkers see; at run time the names are imported on first use
    from vibrissa.noise import Noise
    from vibrissa.options import SolverOptions
    from vibrissa.scenario import Scenario
    from vibrissa.simulation import simulate, simulate_many
    from vibrissa.sweeps import sweep, sweep_points
    from vibrissa.trajectory import SimulationError, SimulationInterrupted, Trajectory


def _installed_version() -> str:
    """The version from the package metadata (``pyproject.toml`` holds the one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vibrissa")
    except PackageNotFoundError:  # pragma: no cover - an uninstalled source tree
        return "0+unknown"


__version__: str = _installed_version()

_LAZY = {
    "Scenario": "vibrissa.scenario",
    "Noise": "vibrissa.noise",
    "simulate": "vibrissa.simulation",
    "simulate_many": "vibrissa.simulation",
    "Trajectory": "vibrissa.trajectory",
    "SimulationError": "vibrissa.trajectory",
    "SimulationInterrupted": "vibrissa.trajectory",
    "sweep": "vibrissa.sweeps",
    "sweep_points": "vibrissa.sweeps",
    "SolverOptions": "vibrissa.options",
    "compile": "vibrissa.plants",
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'vibrissa' has no attribute {name!r}")
