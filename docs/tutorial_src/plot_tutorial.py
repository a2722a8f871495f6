"""
Tutorial: a paper case, its figure, a sweep, and xarray
=======================================================

This page is a script that ran when the site was built: every output below is what it
printed or drew. It simulates one of the paper's cases, plots it in the paper's layout,
runs a small parameter sweep and opens the stored sweep with plain xarray. The horizons
are short (4 s instead of the paper's 40 s, with the gust moved to t = 2 s and a
transient T_tr of 1 s for the metrics) so that the whole page builds in seconds.
"""

# %%
# A paper case
# ------------
# :meth:`vibrissa.Scenario.paper` gives the paper's numbers for a mode of operation
# (``passive``, ``exploratory``, ``foveal``) and an adaptor (``monotone`` (3), ``decay``
# (9), ``dual``). Every quantity is SI, angles in rad. Here: the foveal mode with the
# two-exponent adaptor, on a 4-s horizon with the gust at t = 2 s.
import vibrissa

scenario = vibrissa.Scenario.paper("foveal", adaptor="dual", t_end=4.0, gust_time=2.0, gust_width=0.1)
print(vibrissa.__version__)
print(scenario.lam, "rad tube radius,", scenario.ref_freq, "Hz reference")

# %%
# :func:`vibrissa.simulate` integrates the hybrid closed loop in compiled C and locates
# every switch of the adaptor. With ``metrics=True`` the run metrics of the
# :doc:`metrics page <../metrics>` are computed during the integration.
traj = vibrissa.simulate(scenario, metrics=True, transient=1.0)
print(f"{traj.stats['accepted']} steps, {len(traj.entries)} tube entries, {len(traj.exits)} exits")
print(f"k(t_end) = {traj.k[-1]:.4g} N m/rad, e_rms after the transient = {traj.metrics['e_rms']:.3g} rad")
print(traj.stats)

# %%
# Its figure, in the paper's layout
# ---------------------------------
# :mod:`vibrissa.figures` draws the paper's panels: the error with the lambda-strip, the
# gain k and the torque M_u, with the gust window shaded and its detectability D.
from vibrissa import figures

m = traj.metrics
D = {"phi": m["gust_phi"], "e": m["gust_e"], "k": m["gust_k"], "u": m["gust_u"]}
fig = figures.fig_case(traj, scenario, "e", D, "foveal mode, two-exponent adaptor (4 s)")

# %%
# The same run as an xarray Dataset
# ---------------------------------
# :meth:`vibrissa.Trajectory.to_xarray` gives the solution with ``units`` and
# ``long_name`` on every variable, so xarray's own plotting labels the axes;
# ``traj.save("run.nc")`` writes it as netCDF.
import matplotlib.pyplot as plt

run = traj.to_xarray()
print(run.k.attrs)
print(run.attrs["Conventions"], "|", run.attrs["source"])
fig, ax = plt.subplots(figsize=(6, 2.6), layout="constrained")
_ = run.k.plot(ax=ax)

# %%
# A small sweep
# -------------
# :func:`vibrissa.sweep` runs a full grid over any Scenario fields; each chunk of points
# is one call into the extension, on C threads, and the metrics are accumulated during
# the integration. With ``out=`` the finished chunks are stored as they come, and the
# assembled Dataset is written as ``.zarr`` or ``.nc``.
import tempfile
from pathlib import Path

folder = Path(tempfile.mkdtemp())
ds = vibrissa.sweep(scenario, gamma=[10.0, 50.0, 200.0], sigma=[0.1, 0.2, 0.5],
                    transient=1.0, out=folder / "sweep.zarr")
print(ds.e_rms.values)

# %%
# Opening it with plain xarray
# ----------------------------
# The stored file needs nothing from vibrissa to be read: every variable carries its
# ``long_name`` and UDUNITS ``units``, the solver counters are integers, ``status`` is a
# CF flag variable, and the global attributes record how it was made.
import xarray as xr

stored = xr.open_zarr(folder / "sweep.zarr")
print(stored)
print(stored.attrs["history"])
print(stored.gamma.attrs, stored.e_rms.attrs, stored.status.attrs["flag_meanings"])

# %%
# xarray's plotting reads those attributes for the labels:
fig, ax = plt.subplots(figsize=(6.4, 3.4), layout="constrained")
_ = stored.e_rms.plot(ax=ax, x="gamma", y="sigma", xscale="log")

# %%
# ``vibrissa plot-sweep sweep.zarr --out plots/`` (or
# :func:`vibrissa.sweeps.plot.plot_sweep`) draws the heatmaps with the metric table's
# symbols, a colour map suited to each metric and the paper's setting marked, and the
# error / gain / gust-detectability trade-off with its Pareto-optimal points:
from vibrissa.sweeps.plot import plot_sweep

files = plot_sweep(stored.load(), folder / "plots", metrics=["gust_k"])
print([f.name for f in files])

fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
ax.imshow(plt.imread(folder / "plots" / "tradeoff.png"))
_ = ax.set_axis_off()
