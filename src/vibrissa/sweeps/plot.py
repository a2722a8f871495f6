"""Figures of a stored sweep: metric heatmaps over two axes and the trade-off plot.

The trade-off plot shows every finished point by its gain ``k_max`` (x), its tracking
error (``e_rms`` or ``fraction_outside``, y) and its gust detectability ``gust_k``
(colour), and marks the Pareto-optimal settings: those that no other point beats in all
three at once (smaller error, smaller k_max, larger gust_k). They are also listed in
``pareto.csv``.

The figures follow the paper figures of ``vibrissa reproduce``: symbols and units from
the metric table (:mod:`vibrissa.model.metrics`) and the Scenario fields, PNG at 300 dpi
and PDF, a colour map suited to the data (:func:`colour_scale`), and the paper's setting
(the Scenario defaults) marked. They are drawn on :class:`matplotlib.figure.Figure`
objects outside pyplot, so no backend is selected or changed.
"""
from __future__ import annotations

import csv
import logging
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

#: Metrics that are better when larger (the others are better when smaller).
MAXIMIZE = ("gust_phi", "gust_u", "gust_k")


def load(path: str | Path) -> Any:
    """A finished sweep file (.zarr or .nc) as an in-memory Dataset; a warning (logger
    ``vibrissa.sweeps``) if its values no longer match the digest written with them."""
    from vibrissa.sweeps.store import DIGEST_ATTR, data_digest, open_dataset, output_format

    path = Path(path)
    try:
        output_format(path)
    except ValueError:
        raise ValueError(f"{str(path)!r} is not a sweep file: plot-sweep reads the .zarr / .nc "
                         "written by vibrissa sweep") from None
    if not path.exists():
        raise FileNotFoundError(f"{str(path)!r} does not exist")
    try:
        ds = open_dataset(path)
    except (OSError, ValueError, KeyError) as exc:  # not a store, or not one xarray reads
        raise ValueError(f"{str(path)!r} cannot be read as a sweep file "
                         f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    _check_sweep(ds, f"{str(path)!r}")
    stored = ds.attrs.get(DIGEST_ATTR)
    if stored is not None and data_digest(ds) != stored:
        logging.getLogger("vibrissa.sweeps").warning(
            "%r is damaged: its values do not match the digest written with them (a chunk file "
            "lost or changed); the plots show what it holds now", str(path))
    return ds


def _check_sweep(ds: Any, what: str = "the dataset") -> None:
    """ValueError unless ``ds`` has the variables every sweep has (status, message)."""
    missing = [v for v in ("status", "message") if v not in ds.variables]
    if missing:
        raise ValueError(f"{what} is not a vibrissa sweep (no {' or '.join(missing)} variable); "
                         "plot-sweep reads the .zarr / .nc written by vibrissa sweep")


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


#: Print resolution of the PNG files (as the paper figures of ``vibrissa reproduce``).
DPI = 300


def _figure(figsize: tuple[float, float]) -> tuple[Any, Any]:
    """A Figure outside pyplot (no backend is selected or changed) and its axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _save(fig: Any, out_dir: Path, stem: str) -> list[Path]:
    """``stem``.png (300 dpi) and ``stem``.pdf in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for ext in ("png", "pdf"):
        path = out_dir / f"{stem}.{ext}"
        fig.savefig(path, dpi=DPI if ext == "png" else None, bbox_inches="tight")
        files.append(path)
    return files


def paper_setting(name: str) -> Any:
    """The paper's value of a swept Scenario field (the Scenario defaults), else None."""
    import dataclasses

    from vibrissa.scenario import Scenario

    for f in dataclasses.fields(Scenario):
        if f.name == name and f.default is not dataclasses.MISSING:
            return f.default
    return None


def _paper_position(ds: Any, name: str) -> float | None:
    """Where the paper's value of dimension ``name`` falls on its index axis (linear
    interpolation between grid values), or None when it is outside the grid or not a number."""
    value = paper_setting(name)
    coord = np.asarray(ds[name].values)
    if value is None or isinstance(value, (str, bool)) or coord.dtype.kind not in "iuf" or coord.size == 0:
        return None
    order = np.argsort(coord)
    xs = coord[order].astype(float)
    if not xs[0] <= float(value) <= xs[-1]:
        return None
    if xs.size == 1:
        return float(order[0])
    return float(np.interp(float(value), xs, order.astype(float)))


def colour_scale(metric: str, values: np.ndarray) -> tuple[Any, Any, str]:
    """Colour map, norm and a note for ``metric``'s values.

    Gust detectabilities D (``gust_*``) get a diverging map centred on the visibility
    threshold D = :data:`vibrissa.metrics.VISIBLE` (blue: hidden, red: visible), on a
    logarithmic scale when they span more than two decades; data of both signs a diverging
    map centred on 0; everything else (errors, gains, fractions, counts) the sequential
    viridis, logarithmic when positive and spanning more than three decades.
    """
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize, TwoSlopeNorm

    from vibrissa.metrics import VISIBLE

    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if metric.startswith("gust_"):
        # symmetric about the threshold on a log scale, so that white is D = VISIBLE and
        # equal colour distances mean equal factors above or below it
        cmap = matplotlib.colormaps["RdBu_r"].with_extremes(bad="0.8")
        pos = finite[finite > 0]
        r = 2.0
        if pos.size:
            r = max(r, float(pos.max()) / VISIBLE, VISIBLE / float(pos.min()))
        r = min(r, 1e6)
        return cmap, LogNorm(VISIBLE / r, VISIBLE * r), f"white: D = {VISIBLE:g}, the visibility threshold"
    if lo < 0 < hi:
        cmap = matplotlib.colormaps["RdBu_r"].with_extremes(bad="0.8")
        return cmap, TwoSlopeNorm(0.0, vmin=lo, vmax=hi), "white: 0"
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.8")
    if lo > 0 and hi / lo > 1e3:
        return cmap, LogNorm(lo, hi), ""
    return cmap, Normalize(lo, hi if hi > lo else lo + 1e-12), ""


def _ticks(ax: Any, axis: str, coord: np.ndarray) -> None:
    step = max(1, len(coord) // 12)
    pos = list(range(0, len(coord), step))
    labels = [_fmt(v) for v in coord[::step]]
    if axis == "x":
        ax.set_xticks(pos, labels, rotation=45 if len(coord) > 6 else 0)
    else:
        ax.set_yticks(pos, labels)


def heatmap(ds: Any, metric: str, x: str, y: str, out_dir: Path, *,
            fix: Mapping[str, tuple[str, Any]] | None = None, reduce: str = "mean") -> list[Path]:
    """Heatmap of ``metric`` over ``x`` (columns) and ``y`` (rows); PNG (300 dpi) and PDF.

    Axes and colour bar are labelled with the symbols and units of the metric table and
    the Scenario fields; the colour map suits the metric (:func:`colour_scale`); the
    paper's setting (the Scenario defaults) is marked with a star when it lies in the grid.
    """
    from vibrissa.sweeps.conventions import axis_label, metric_label

    if metric not in ds.data_vars:
        raise ValueError(f"{metric!r} is not a metric of the sweep")
    plane, notes = select_plane(ds, x, y, fix, reduce)
    z = plane[metric].transpose(y, x).values.astype(float)
    shown = np.ma.masked_invalid(z)
    xs, ys = ds[x].values, ds[y].values
    cmap, norm, note = colour_scale(metric, z)
    fig, ax = _figure((1.6 + 0.5 * max(len(xs), 6), 1.2 + 0.42 * max(len(ys), 5)))
    mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, shown,
                         cmap=cmap, norm=norm, shading="flat")
    bar = fig.colorbar(mesh, ax=ax)
    bar.set_label(metric_label(ds, metric) + (f"\n({note})" if note else ""), fontsize=9)
    _no_offset(bar.ax.yaxis)
    _ticks(ax, "x", xs)
    _ticks(ax, "y", ys)
    ax.set_xlabel(axis_label(ds, x))
    ax.set_ylabel(axis_label(ds, y))
    if len(xs) * len(ys) <= 120:
        digits = _digits(z)
        for j in range(len(ys)):
            for i in range(len(xs)):
                if np.isfinite(z[j, i]):
                    r, g, b, _ = cmap(norm(z[j, i]))
                    dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
                    ax.text(i, j, f"{z[j, i]:.{digits}g}", ha="center", va="center", fontsize=6,
                            color="w" if dark else "k")
    px, py = _paper_position(ds, x), _paper_position(ds, y)
    if px is not None and py is not None:
        ax.plot([px], [py], marker="*", ms=13, mfc="none", mec="k", mew=1.3, ls="none",
                label="paper's setting (Scenario defaults)")
        fig.legend(loc="outside lower left", fontsize=7, frameon=False)
    from vibrissa.model.metrics import BY_NAME

    long_name = BY_NAME[metric].long_name if metric in BY_NAME else metric
    title = long_name + (f" ({', '.join(notes)})" if notes else "")
    if np.ma.count_masked(shown):
        title += "\ngrey: failed or non-finite"
    ax.set_title(title, fontsize=9)
    return _save(fig, out_dir, f"heatmap_{metric}_{x}_{y}")


def line_plot(ds: Any, metric: str, x: str, out_dir: Path, *,
              fix: Mapping[str, tuple[str, Any]] | None = None, reduce: str = "mean") -> list[Path]:
    """``metric`` against the single dimension ``x`` (sweeps with one dimension); the
    paper's setting is marked with a vertical line."""
    from vibrissa.model.metrics import BY_NAME
    from vibrissa.sweeps.conventions import axis_label, metric_label

    plane, notes = select_plane(ds, x, None, fix, reduce)
    xs = ds[x].values
    fig, ax = _figure((5.0, 3.5))
    numeric = np.issubdtype(xs.dtype, np.number)
    pos = xs if numeric else np.arange(len(xs))
    ax.plot(pos, plane[metric].values, "o-", lw=1.0, ms=4)
    if not numeric:
        ax.set_xticks(pos, [str(v) for v in xs])
    paper = paper_setting(x)
    if numeric and paper is not None and not isinstance(paper, bool) and xs.min() <= paper <= xs.max():
        ax.axvline(paper, color="0.3", ls="--", lw=0.8, label="paper's setting")
        ax.legend(fontsize=7)
    if metric.startswith("gust_"):
        from vibrissa.metrics import VISIBLE

        ax.axhline(VISIBLE, color="C3", ls=":", lw=0.8)
    ax.set_xlabel(axis_label(ds, x))
    ax.set_ylabel(metric_label(ds, metric))
    ax.grid(alpha=0.3)
    long_name = BY_NAME[metric].long_name if metric in BY_NAME else metric
    ax.set_title(long_name + (f" ({', '.join(notes)})" if notes else ""), fontsize=9)
    return _save(fig, out_dir, f"line_{metric}_{x}")


def tradeoff(ds: Any, out_dir: Path, *, error: str = "e_rms", gain: str = "k_max",
             detect: str = "gust_k") -> list[Path]:
    """Error vs gain with detectability as colour, Pareto-optimal points marked.

    Writes ``tradeoff.png`` (300 dpi), ``tradeoff.pdf`` and ``pareto.csv`` (the optimal
    settings, by increasing gain). The point of the paper's setting (every swept field at
    its Scenario default) is marked when the grid contains it.
    """
    from vibrissa.sweeps.conventions import metric_label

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

    fig, ax = _figure((6.4, 4.6))
    if use_det:
        cmap, norm, note = colour_scale(detect, det[ok])
        colour = np.clip(det, norm.vmin, norm.vmax)
        sc = ax.scatter(k[ok], err[ok], c=colour[ok], norm=norm, cmap=cmap, s=18, lw=0.3,
                        edgecolors="0.5")
    else:
        sc = ax.scatter(k[ok], err[ok], color="0.4", s=18, lw=0)
    ax.scatter(k[best], err[best], facecolors="none", edgecolors="k", s=70, lw=1.2,
               label=f"Pareto-optimal ({int(best.sum())})")
    if dims != ["point"]:
        at_paper = np.ones(shape, dtype=bool)
        for axis, d in enumerate(dims):
            value = paper_setting(d)
            hit = np.array([value is not None and not isinstance(value, bool) and _same(v, value)
                            for v in ds[d].values])
            at_paper &= hit.reshape([-1 if i == axis else 1 for i in range(len(dims))])
        mark = at_paper.ravel() & ok
        if mark.any():
            ax.plot(k[mark], err[mark], marker="*", ms=14, mfc="none", mec="C1", mew=1.5, ls="none",
                    label="paper's setting")
    if use_det:
        bar = fig.colorbar(sc, ax=ax)
        bar.set_label(metric_label(ds, detect) + f" (gust detectability)\n{note}", fontsize=9)
    ax.set_xlabel(metric_label(ds, gain))
    ax.set_ylabel(metric_label(ds, error))
    if (k[ok] > 0).all() and ok.any() and k[ok].max() / k[ok].min() > 100:
        ax.set_xscale("log")
    else:
        _no_offset(ax.xaxis)
    _no_offset(ax.yaxis)
    n_bad = int((~ok).sum())
    goal = (f"minimise {error} and {gain}, maximise {detect}" if use_det else
            f"minimise {error} and {gain} ({detect} undefined: no comparison window fits)")
    ax.set_title(f"trade-off: {goal}"
                 + (f"\n{n_bad} failed/non-finite points not shown" if n_bad else ""), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    out_dir.mkdir(parents=True, exist_ok=True)
    files = _save(fig, out_dir, "tradeoff")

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


def _no_offset(axis: Any) -> None:
    """Plain tick labels (no '1e-6+6.595e-2' offset text) on a linear axis."""
    from matplotlib.ticker import ScalarFormatter

    fmt = axis.get_major_formatter()
    if isinstance(fmt, ScalarFormatter):
        fmt.set_useOffset(False)


def _digits(z: np.ndarray) -> int:
    """Significant digits (3 to 6) that tell the cells of ``z`` apart."""
    finite = z[np.isfinite(z)]
    if finite.size < 2:
        return 3
    span, top = float(finite.max() - finite.min()), float(np.abs(finite).max())
    if span <= 0 or top == 0:
        return 3
    return int(min(6, max(3, 2 + math.ceil(math.log10(top / span)))))


def _same(value: Any, paper: Any) -> bool:
    try:
        return bool(np.isclose(float(value), float(paper), rtol=1e-12, atol=0.0))
    except (TypeError, ValueError):
        return value == paper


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
    if isinstance(source, (str, Path)):
        ds = load(source)  # checked there, naming the file
    else:
        ds = source
        _check_sweep(ds)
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
