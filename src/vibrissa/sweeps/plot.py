"""Figures of a stored sweep: metric heatmaps over two axes and the trade-off plot.

The trade-off plot shows every finished point by its gain ``k_max`` (x), its tracking
error (``e_rms`` or ``fraction_outside``, y) and its gust detectability ``gust_k``
(colour), and marks the Pareto-optimal settings: those that no other point beats in all
three at once (smaller error, smaller k_max, larger gust_k). They are also listed in
``pareto.csv``.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

#: Metrics that are better when larger (the others are better when smaller).
MAXIMIZE = ("gust_phi", "gust_u", "gust_k")


def load(path: str | Path) -> Any:
    """A finished sweep file (.zarr or .nc) as an in-memory Dataset."""
    from vibrissa.sweeps.store import open_dataset

    return open_dataset(Path(path))


def _dims(ds: Any) -> list[str]:
    return list(ds["status"].dims)


def pareto_mask(objectives: np.ndarray) -> np.ndarray:
    """Non-dominated rows of ``objectives`` (N, k), all objectives minimised.

    Row i is dominated when some row j is <= in every column and < in at least one.
    Rows with a NaN are never optimal. Equal rows do not dominate each other.

    >>> pareto_mask(np.array([[1., 2.], [2., 1.], [2., 2.], [np.nan, 0.]])).tolist()
    [True, True, False, False]
    """
    obj = np.asarray(objectives, dtype=float)
    valid = ~np.isnan(obj).any(axis=1)
    mask = valid.copy()
    v = obj[valid]
    idx = np.flatnonzero(valid)
    for row, i in zip(v, idx):
        le = (v <= row).all(axis=1)
        lt = (v < row).any(axis=1)
        if (le & lt).any():
            mask[i] = False
    return mask


def select_plane(ds: Any, x: str, y: str | None, fix: Mapping[str, tuple[str, Any]] | None = None,
                 reduce: str = "mean") -> tuple[Any, list[str]]:
    """Reduce ``ds`` to the dimensions ``x`` (and ``y``).

    The other dimensions are held where ``fix`` says (``('index', i)`` or ``('value', v)``,
    the nearest coordinate for numbers) or reduced by ``reduce`` (``mean``, ``min``,
    ``max`` over the finished points, or ``first``). Failed points (status != 0) count
    as missing. Returns the reduced Dataset and a description of each held/reduced dim.
    """
    fix = dict(fix or {})
    dims = _dims(ds)
    keep = [d for d in (x, y) if d is not None]
    for d in keep + list(fix):
        if d not in dims:
            raise ValueError(f"{d!r} is not a dimension of the sweep (dimensions: {', '.join(dims)})")
    if y is not None and x == y:
        raise ValueError("--x and --y must be different dimensions")
    for d in keep:
        if d in fix:
            how, v = fix[d]
            shown = f"#{v}" if how == "index" else _fmt(v)
            axis = "--x" if d == x else "--y"
            raise ValueError(f"--fix {d}={shown}: {d} is plotted ({axis} {d}); a plotted "
                             "dimension cannot be held at a value: fix another dimension or "
                             f"plot another one on {axis}")
    ok = ds["status"] == 0
    numeric = [v for v in ds.data_vars if v != "status" and np.issubdtype(ds[v].dtype, np.number)]
    data = ds[numeric].where(ok)
    notes = []
    for d in dims:
        if d in keep:
            continue
        if d in fix:
            how, v = fix[d]
            if how == "index":
                if not -ds.sizes[d] <= v < ds.sizes[d]:
                    raise ValueError(f"--fix {d}=#{v}: index out of range 0..{ds.sizes[d] - 1}")
                data = data.isel({d: v})
            else:
                coord = ds[d].values
                if np.issubdtype(coord.dtype, np.number) and isinstance(v, (int, float)):
                    data = data.sel({d: v}, method="nearest")
                else:
                    if v not in coord.tolist():
                        raise ValueError(f"--fix {d}={v!r}: not a value of {d} ({', '.join(map(str, coord))})")
                    data = data.sel({d: v})
            notes.append(f"{d}={_fmt(data[d].item())}")
            data = data.drop_vars(d, errors="ignore")
        elif reduce == "first":
            data = data.isel({d: 0})
            notes.append(f"{d}={_fmt(data[d].item())}")
            data = data.drop_vars(d, errors="ignore")
        elif reduce in ("mean", "min", "max"):
            data = getattr(data, reduce)(dim=d, skipna=True, keep_attrs=True)
            notes.append(f"{reduce} over {d}")
        else:
            raise ValueError(f"reduce must be mean, min, max or first, got {reduce!r}")
    return data, notes


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{v:.4g}"
    return str(v)


def _save(fig: Any, out_dir: Path, stem: str) -> list[Path]:
    files = []
    for ext in ("png", "pdf"):
        path = out_dir / f"{stem}.{ext}"
        fig.savefig(path, dpi=150 if ext == "png" else None, bbox_inches="tight")
        files.append(path)
    return files


def heatmap(ds: Any, metric: str, x: str, y: str, out_dir: Path, *,
            fix: Mapping[str, tuple[str, Any]] | None = None, reduce: str = "mean") -> list[Path]:
    """Heatmap of ``metric`` over ``x`` (columns) and ``y`` (rows); PNG and PDF."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if metric not in ds.data_vars:
        raise ValueError(f"{metric!r} is not a metric of the sweep")
    plane, notes = select_plane(ds, x, y, fix, reduce)
    z = plane[metric].transpose(y, x).values.astype(float)
    shown = np.ma.masked_invalid(z)
    xs, ys = ds[x].values, ds[y].values
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.8")
    fig, ax = plt.subplots(figsize=(1.2 + 0.55 * max(len(xs), 6), 1.0 + 0.45 * max(len(ys), 5)))
    mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, shown,
                         cmap=cmap, shading="flat")
    units = ds[metric].attrs.get("units", "")
    fig.colorbar(mesh, ax=ax, label=f"{metric} [{units}]" if units and units != "1" else metric)
    step_x = max(1, len(xs) // 12)
    step_y = max(1, len(ys) // 12)
    ax.set_xticks(range(0, len(xs), step_x), [_fmt(v) for v in xs[::step_x]], rotation=45)
    ax.set_yticks(range(0, len(ys), step_y), [_fmt(v) for v in ys[::step_y]])
    ax.set_xlabel(f"{x} [{ds[x].attrs['units']}]" if ds[x].attrs.get("units") else x)
    ax.set_ylabel(f"{y} [{ds[y].attrs['units']}]" if ds[y].attrs.get("units") else y)
    if len(xs) * len(ys) <= 120:
        finite = z[np.isfinite(z)]
        mid = 0.5 * (finite.min() + finite.max()) if finite.size else 0.0
        for j in range(len(ys)):
            for i in range(len(xs)):
                if np.isfinite(z[j, i]):
                    ax.text(i, j, f"{z[j, i]:.3g}", ha="center", va="center", fontsize=6,
                            color="k" if z[j, i] > mid else "w")
    title = metric + (f" ({', '.join(notes)})" if notes else "")
    if np.ma.count_masked(shown):
        title += "\ngrey: failed or non-finite"
    ax.set_title(title, fontsize=9)
    try:
        return _save(fig, out_dir, f"heatmap_{metric}_{x}_{y}")
    finally:
        plt.close(fig)


def line_plot(ds: Any, metric: str, x: str, out_dir: Path, *,
              fix: Mapping[str, tuple[str, Any]] | None = None, reduce: str = "mean") -> list[Path]:
    """``metric`` against the single dimension ``x`` (sweeps with one dimension)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plane, notes = select_plane(ds, x, None, fix, reduce)
    xs = ds[x].values
    fig, ax = plt.subplots(figsize=(5, 3.5))
    pos = xs if np.issubdtype(xs.dtype, np.number) else np.arange(len(xs))
    ax.plot(pos, plane[metric].values, "o-")
    if pos is not xs:
        ax.set_xticks(pos, [str(v) for v in xs])
    ax.set_xlabel(x)
    ax.set_ylabel(metric)
    ax.set_title(metric + (f" ({', '.join(notes)})" if notes else ""), fontsize=9)
    try:
        return _save(fig, out_dir, f"line_{metric}_{x}")
    finally:
        plt.close(fig)


def tradeoff(ds: Any, out_dir: Path, *, error: str = "e_rms", gain: str = "k_max",
             detect: str = "gust_k") -> list[Path]:
    """Error vs gain with detectability as colour, Pareto-optimal points marked.

    Writes ``tradeoff.png``, ``tradeoff.pdf`` and ``pareto.csv`` (the optimal settings,
    by increasing gain).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize

    for name in (error, gain, detect):
        if name not in ds.data_vars:
            raise ValueError(f"{name!r} is not a metric of the sweep")
    dims = _dims(ds)
    shape = tuple(ds.sizes[d] for d in dims)
    err = ds[error].transpose(*dims).values.astype(float).ravel()
    k = ds[gain].transpose(*dims).values.astype(float).ravel()
    det = ds[detect].transpose(*dims).values.astype(float).ravel()
    finished = (ds["status"].transpose(*dims).values.ravel() == 0) & np.isfinite(err) & np.isfinite(k)
    # D is NaN when no comparison window fits the horizon; if that holds for every point the
    # detectability cannot rank anything and the optimum is over error and gain alone.
    use_det = bool((finished & ~np.isnan(det)).any())
    ok = finished & ~np.isnan(det) if use_det else finished
    objectives = [np.where(ok, err, np.nan), k] + ([-det] if use_det else [])
    best = pareto_mask(np.column_stack(objectives))

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    finite_det = det[ok & np.isfinite(det)]
    if finite_det.size and finite_det.min() > 0 and finite_det.max() / finite_det.min() > 100:
        norm = LogNorm(finite_det.min(), finite_det.max())
    elif finite_det.size:
        norm = Normalize(finite_det.min(), max(finite_det.max(), finite_det.min() + 1e-12))
    else:
        norm = Normalize(0, 1)
    if use_det:
        colour = np.clip(det, norm.vmin, norm.vmax)
        sc = ax.scatter(k[ok], err[ok], c=colour[ok], norm=norm, cmap="viridis", s=18, lw=0)
    else:
        sc = ax.scatter(k[ok], err[ok], color="0.4", s=18, lw=0)
    ax.scatter(k[best], err[best], facecolors="none", edgecolors="red", s=70, lw=1.2,
               label=f"Pareto-optimal ({int(best.sum())})")
    if use_det:
        fig.colorbar(sc, ax=ax, label=f"{detect} (gust detectability; larger is better)")
    ax.set_xlabel(f"{gain} [{ds[gain].attrs.get('units', '')}]")
    ax.set_ylabel(f"{error} [{ds[error].attrs.get('units', '')}]")
    if (k[ok] > 0).all() and ok.any() and k[ok].max() / k[ok].min() > 100:
        ax.set_xscale("log")
    n_bad = int((~ok).sum())
    goal = (f"minimise {error} and {gain}, maximise {detect}" if use_det else
            f"minimise {error} and {gain} ({detect} undefined: no comparison window fits)")
    ax.set_title(f"trade-off: {goal}"
                 + (f"\n{n_bad} failed/non-finite points not shown" if n_bad else ""), fontsize=9)
    ax.legend(fontsize=8, loc="best")
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        files = _save(fig, out_dir, "tradeoff")
    finally:
        plt.close(fig)

    if dims == ["point"]:
        coord_names = ["point"] + [c for c in ds.coords if c != "point" and ds[c].dims == ("point",)]
    else:
        coord_names = dims
    rows = []
    for i in np.flatnonzero(best):
        if dims == ["point"]:
            where = [_csv(ds[c].values[i]) for c in coord_names]
        else:
            index = np.unravel_index(i, shape)
            where = [_csv(ds[d].values[j]) for d, j in zip(dims, index)]
        rows.append(where + [err[i], k[i], det[i]])
    rows.sort(key=lambda r: r[-2])
    path = out_dir / "pareto.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(coord_names + [error, gain, detect])
        w.writerows(rows)
    return files + [path]


def _csv(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def plot_sweep(source: Any, out_dir: str | Path, *, x: str | None = None, y: str | None = None,
               metrics: Sequence[str] = ("e_rms", "fraction_outside", "k_max", "gust_k"),
               fix: Mapping[str, tuple[str, Any]] | None = None, reduce: str = "mean",
               error: str = "e_rms") -> list[Path]:
    """All figures of a sweep (a path or a Dataset) into ``out_dir``; returns the files.

    Heatmaps of ``metrics`` over ``x`` and ``y`` (default: the first two dimensions that
    are not fixed; line plots when only one is left, as in a one-dimensional sweep; none
    for a point list), and the trade-off plot. A plotted dimension that is also fixed is
    refused (ValueError).
    """
    ds = load(source) if isinstance(source, (str, Path)) else source
    dims = _dims(ds)
    for m in metrics:
        if m not in ds.data_vars or m in ("status", "message"):
            raise ValueError(f"{m!r} is not a metric of the sweep")
    grid_dims = [d for d in dims if d != "point"]
    # Default axes: the first dimensions neither fixed (--fix) nor already plotted; with a
    # single such dimension, line plots over it.
    candidates = [d for d in grid_dims if d not in (fix or {}) and d not in (x, y)]
    if grid_dims:
        if x is None:
            x = candidates.pop(0) if candidates else grid_dims[0]
        if y is None and candidates:
            y = candidates.pop(0)
        select_plane(ds, x, y, fix, reduce)  # refuses bad --x/--y/--fix before any file
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    if grid_dims:
        for m in metrics:
            if y is not None:
                files += heatmap(ds, m, x, y, out_dir, fix=fix, reduce=reduce)
            else:
                files += line_plot(ds, m, x, out_dir, fix=fix, reduce=reduce)
    files += tradeoff(ds, out_dir, error=error)
    return files
