"""Parameter sweeps of the closed loop: many runs reduced to the metrics of docs/metrics.md.

Modules, in the direction of their dependencies::

    grid      axes over Scenario fields (plus mode, noise_seed) -> the grid's scenarios
    backend   one call into the extension per chunk of points -> METRICS (METRIC_INFO)
    store     crash-safe parts folder while a sweep runs, the finished .zarr/.nc
    conventions  CF names, units and attributes of the Dataset; figure labels
    api       sweep, sweep_points: the run loop over chunks (uses grid, backend, store)
    cluster   the chunks as dask.distributed tasks (``client=``; imported only then)
    cli       ``vibrissa sweep`` / ``vibrissa plot-sweep`` (argparse, tqdm progress bar)
    plot      heatmaps and the error/gain/detectability trade-off of a stored sweep

The package is named ``sweeps`` (not ``sweep``) so that it does not shadow the function
:func:`vibrissa.sweep`.
"""
from __future__ import annotations

from vibrissa.sweeps.api import (SweepAborted, SweepExistsError, SweepInterrupted, SweepStoreError,
                                 sweep, sweep_points)
from vibrissa.sweeps.backend import METRIC_INFO, METRICS
from vibrissa.sweeps.grid import grid_scenarios

__all__ = ["sweep", "sweep_points", "grid_scenarios", "SweepExistsError", "SweepStoreError",
           "SweepInterrupted", "SweepAborted", "METRIC_INFO", "METRICS"]
