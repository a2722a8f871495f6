"""Figures in the paper's layout, PNG (print resolution) + PDF.

The figures are made with :mod:`matplotlib.pyplot` in whatever backend is active:
importing this module does not change it (in a notebook they show inline). The command
line and the process pool of ``vibrissa reproduce`` select the non-interactive Agg
backend themselves.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from vibrissa.scenario import Scenario

DPI = 300


def save(fig, out_dir: Path, name: str) -> list[Path]:
    """Write ``name``.png and ``name``.pdf into ``out_dir``; close the figure. Each file
    is written under a temporary name and renamed when complete (an interrupted run
    leaves no truncated figure); the PDF carries no creation date, so the same figure
    gives the same bytes."""
    from vibrissa._files import replacing

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    try:
        with replacing(paths[0]) as tmp:
            fig.savefig(tmp, dpi=DPI, format="png")
        with replacing(paths[1]) as tmp:
            fig.savefig(tmp, format="pdf", metadata={"CreationDate": None})
    finally:
        plt.close(fig)
    return paths


def excitation(t, scenario: Scenario) -> np.ndarray:
    """F(t) in N, evaluated numerically (the same law as model/signals.py)."""
    t = np.asarray(t, dtype=float)
    gust = scenario.gust_amp * np.exp(-(((t - scenario.gust_time) / scenario.gust_width) ** 2))
    return scenario.F_amp * np.cos(scenario.F_omega * t) + gust


def fig10_excitation(scenario: Scenario, out_dir: Path) -> list[Path]:
    """Fig. 10: the excitation F vs t."""
    t = np.linspace(0.0, scenario.t_end, 4001)
    fig, ax = plt.subplots(figsize=(5.0, 3.0), constrained_layout=True)
    ax.plot(t, excitation(t, scenario), lw=1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F [N]")
    ax.set_title("Fig. 10: excitation F(t)")
    ax.grid(alpha=0.3)
    return save(fig, out_dir, "fig10_excitation")


# ----------------------------------------------------------------------------- helpers
#: Horizontal resolution of the drawn curves: a signal with more samples than twice this
#: is drawn as its per-column min/max envelope (every extremum stays visible).
COLUMNS = 2500

GUST_COLOR = "#f4a261"
STRIP_COLOR = "#2a9d8f"


def reference(t, scenario: Scenario) -> np.ndarray:
    """y_ref(t) = ref_amp sin(2 pi ref_freq t) in rad (the law of model/signals.py)."""
    t = np.asarray(t, dtype=float)
    return scenario.ref_amp * np.sin(2.0 * np.pi * scenario.ref_freq * t)


def envelope(t, q, columns: int = COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """A polyline that draws like (t, q) at ``columns`` horizontal pixels.

    Samples are grouped into ``columns`` bins of equal count; each bin contributes its
    minimum and its maximum, in their time order. Short signals are returned as they are.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.size <= 2 * columns:
        return t, q
    edges = np.linspace(0, t.size, columns + 1).astype(int)
    tt = np.empty(2 * columns)
    qq = np.empty(2 * columns)
    for j in range(columns):
        a, b = edges[j], edges[j + 1]
        seg = q[a:b]
        i_lo, i_hi = int(np.argmin(seg)), int(np.argmax(seg))
        first, second = sorted((i_lo, i_hi))
        tt[2 * j], qq[2 * j] = t[a + first], seg[first]
        tt[2 * j + 1], qq[2 * j + 1] = t[a + second], seg[second]
    return tt, qq


def _d_text(name: str, D: float) -> str:
    from vibrissa.metrics import describe, format_D

    return f"gust: $D_{{{name}}}$ = {format_D(D)} ({describe(D)})"


def gust_marks(ax, scenario: Scenario, D: float | None = None, name: str = "") -> None:
    """Shade the gust window G and, with ``D``, write the observable's detectability."""
    from vibrissa.metrics import gust_window

    lo, hi = gust_window(scenario.gust_time, scenario.gust_width)
    if lo < scenario.t_end:
        ax.axvspan(lo, min(hi, scenario.t_end), color=GUST_COLOR, alpha=0.18, lw=0,
                   label="gust window G")
    if D is not None:
        ax.set_title(_d_text(name, D), loc="right", fontsize=8)


def lambda_strip(ax, lam: float, centre_t=None, centre=None) -> None:
    """The lambda-strip: shaded band of half-width ``lam`` around zero, or around the
    curve ``centre`` sampled at ``centre_t`` (the reference, for an output plot)."""
    if centre is None:
        ax.axhspan(-lam, lam, color=STRIP_COLOR, alpha=0.15, lw=0, label=r"$\lambda$-strip")
        for s in (-lam, lam):
            ax.axhline(s, color=STRIP_COLOR, lw=0.8, ls="--")
    else:
        ax.fill_between(centre_t, centre - lam, centre + lam, color=STRIP_COLOR, alpha=0.15, lw=0,
                        label=r"$\lambda$-strip")


def _limits_with_strip(ax, q, lam: float) -> None:
    """y-limits covering the data and at least twice the strip, with room for the
    legend below the data."""
    lo = min(float(np.min(q)), -2 * lam)
    hi = max(float(np.max(q)), 2 * lam)
    ax.set_ylim(lo - 0.45 * (hi - lo), hi + 0.1 * (hi - lo))


def _style(ax, ylabel: str, t_end: float) -> None:
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_xlim(0.0, t_end)
    ax.grid(alpha=0.3)


LABELS = {
    "phi": r"output $y = \varphi$ [rad]",
    "e": r"error $e$ [rad]",
    "k": r"gain $k$ [N m/rad]",
    "u": r"control torque $M_u$ [N m]",
    "true_e": r"true error $\varphi - y_{ref}$ [rad]",
}


SYMBOLS = {"phi": r"$\varphi$", "e": r"$e$", "k": r"$k$", "u": r"$M_u$"}


def _plot_signal(ax, t, q, **kw):
    tt, qq = envelope(t, q)
    ax.plot(tt, qq, lw=0.7, **kw)


#: The torque peak of switching the controller on (t < SWITCH_ON s) is clipped from the
#: y-range when it exceeds the rest of the run's range CLIP_FACTOR times (and labelled).
SWITCH_ON = 1.0
CLIP_FACTOR = 3.0


def _clip_switch_on_peak(ax, t, q) -> None:
    """Scale the y-axis to the run after the switch-on transient when that transient's
    peak would flatten everything else; write the clipped peak into the panel."""
    late = t >= SWITCH_ON
    if not np.any(late) or np.all(late):
        return
    lo, hi = float(q[late].min()), float(q[late].max())
    span = max(hi - lo, 1e-300)
    early = q[~late]
    if max(hi - float(early.min()), float(early.max()) - lo) <= CLIP_FACTOR * span:
        return
    ax.set_ylim(lo - 0.15 * span, hi + 0.15 * span)
    j = int(np.argmax(np.abs(early)))
    ax.text(0.01, 0.03, f"switch-on peak {early[j]:.3g} N m at t = {t[~late][j]:.2g} s (clipped)",
            transform=ax.transAxes, fontsize=7, ha="left", va="bottom", color="0.3")


def panel_signal(ax, traj, scenario: Scenario, name: str, D: float | None = None,
                 strip: bool = False, color: str = "C0") -> None:
    """One panel: observable ``name`` ('phi', 'e', 'k', 'u') vs t, with the gust window
    (and its D) and, for outputs and errors, the lambda-strip; the curve in ``color``."""
    q = np.asarray(getattr(traj, name), dtype=float)
    if not np.isfinite(q).any():
        raise ValueError(f"nothing to plot: the trajectory has no computed samples of {name} "
                         f"({len(q)} samples, status {getattr(traj, 'status', '?')!r})")
    if strip:
        lambda_strip(ax, scenario.lam)
    _plot_signal(ax, traj.t, q, color=color, label=SYMBOLS[name])
    gust_marks(ax, scenario, D, {"u": "M_u", "phi": r"\varphi"}.get(name, name))
    if strip:
        _limits_with_strip(ax, q, scenario.lam)
    if name == "u":
        _clip_switch_on_peak(ax, np.asarray(traj.t, dtype=float), q)
    _style(ax, LABELS[name], scenario.t_end)


def fig_pair(traj, scenario: Scenario, left: str, D: dict, title: str) -> "plt.Figure":
    """The paper's two-panel layout: ``left`` ('phi' or 'e') with the lambda-strip | gain k."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 3.4), constrained_layout=True)
    panel_signal(a1, traj, scenario, left, D.get(left), strip=True)
    a1.legend(loc="lower right", fontsize=7.5)
    panel_signal(a2, traj, scenario, "k", D.get("k"))
    fig.suptitle(title, fontsize=10)
    return fig


def fig_torque(traj, scenario: Scenario, D: dict, title: str) -> "plt.Figure":
    """The paper's torque figure: M_u vs t."""
    fig, ax = plt.subplots(figsize=(5.6, 3.4), constrained_layout=True)
    panel_signal(ax, traj, scenario, "u", D.get("u"))
    ax.legend(loc="lower right", fontsize=7.5)
    fig.suptitle(title, fontsize=10)
    return fig


def fig_case(traj, scenario: Scenario, left: str, D: dict, title: str) -> "plt.Figure":
    """Three panels in one figure: ``left`` with the strip | k (top), M_u (bottom)."""
    fig = plt.figure(figsize=(10.0, 6.4), constrained_layout=True)
    gs = fig.add_gridspec(2, 2)
    a1, a2, a3 = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, :])
    panel_signal(a1, traj, scenario, left, D.get(left), strip=True)
    a1.legend(loc="lower right", fontsize=7.5)
    panel_signal(a2, traj, scenario, "k", D.get("k"))
    panel_signal(a3, traj, scenario, "u", D.get("u"))
    fig.suptitle(title, fontsize=10)
    return fig


def fig_over_bound(traj, scenario: Scenario, D: dict, title: str) -> "plt.Figure":
    """Noise over the bound (8): the measured error e stays near the strip while the
    true error phi - y_ref follows -n out of it (the loop lambda-tracks y_ref - n)."""
    from vibrissa.noise import Noise

    t = np.asarray(traj.t, dtype=float)
    n, _, _ = Noise.evaluate(scenario.noise, t)
    true_e = np.asarray(traj.phi, dtype=float) - reference(t, scenario)
    fig = plt.figure(figsize=(10.0, 6.4), constrained_layout=True)
    gs = fig.add_gridspec(2, 2)
    a1, a2 = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    a3, a4 = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    panel_signal(a1, traj, scenario, "e", D.get("e"), strip=True)
    a1.set_title(r"measured error $e = \varphi - y_{ref} + n$", loc="left", fontsize=8)
    a1.legend(loc="lower right", fontsize=7.5)
    lambda_strip(a2, scenario.lam)
    _plot_signal(a2, t, true_e, color="C3", label=r"$\varphi - y_{ref}$")
    _plot_signal(a2, t, -n, color="0.3", ls=":", label=r"$-n$")
    gust_marks(a2, scenario)
    _limits_with_strip(a2, np.concatenate([true_e, -n]), scenario.lam)
    _style(a2, LABELS["true_e"], scenario.t_end)
    a2.set_title(rf"true error; noise bound $\sum|a_i|$ = {scenario.noise_bound:.3g} rad $\geq \lambda$ = "
                 rf"{scenario.lam:.3g} rad", loc="left", fontsize=8)
    a2.legend(loc="lower right", fontsize=7.5, ncol=3)
    panel_signal(a3, traj, scenario, "k", D.get("k"))
    panel_signal(a4, traj, scenario, "u", D.get("u"))
    fig.suptitle(title, fontsize=10)
    return fig


# ----------------------------------------------------------------------------- plants side by side
#: Colour of each plant in the figures that compare plants (``vibrissa reproduce --extended``).
PLANT_COLORS = {"rod": "C0", "elastic:2": "C1", "elastic:3": "C2"}


def plant_color(plant: str, index: int = 0) -> str:
    """The colour of ``plant`` in a comparison (:data:`PLANT_COLORS`, else the
    ``index``-th colour after them)."""
    return PLANT_COLORS.get(plant, f"C{len(PLANT_COLORS) + index}")


def chain_points(q, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m) of the joint points of a serial chain of equal segments.

    The base is at the origin; segment i (of N, each of length L/N) stands at the
    absolute angle q[0] + ... + q[i] from the upright (the joint angles relative to the
    segment below, rad; q[0] = phi, the base angle), positive towards +x, so
    x_j = sum_{i<j} (L/N) sin(abs_i) and z_j = sum_{i<j} (L/N) cos(abs_i).

    Parameters
    ----------
    q : array_like, shape (..., N)
        Joint coordinates (rad), e.g. one row of ``Trajectory.q`` or all of it.
    L : float
        Total length (m).

    Returns
    -------
    x, z : ndarray, shape (..., N + 1)
        The base (0, 0), the joints between segments, and the tip last.

    >>> x, z = chain_points([0.0], 0.04)
    >>> x.tolist(), z.tolist()
    ([0.0, 0.0], [0.0, 0.04])
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] < 1:
        raise ValueError(f"q must have at least one coordinate in its last axis, got shape {q.shape}")
    seg = L / q.shape[-1]
    absolute = np.cumsum(q, axis=-1)
    base = np.zeros(q.shape[:-1] + (1,))
    x = np.concatenate([base, np.cumsum(seg * np.sin(absolute), axis=-1)], axis=-1)
    z = np.concatenate([base, np.cumsum(seg * np.cos(absolute), axis=-1)], axis=-1)
    return x, z


def coordinates_at(traj, when: float) -> np.ndarray:
    """Every coordinate of ``traj`` (a row of ``traj.q``, rad) at time ``when`` (s),
    linearly interpolated between the output samples."""
    t = np.asarray(traj.t, dtype=float)
    q = np.asarray(traj.q, dtype=float)
    done = np.isfinite(q).all(axis=1)  # a failed run's samples after its stop are NaN
    stopped = getattr(traj, "status", "ok") != "ok"
    if not done.any() or (stopped and when > t[done][-1]):
        span = f"[{t[done][0]:g}, {t[done][-1]:g}] s" if done.any() else "no time"
        raise ValueError(f"no computed state at t = {when:g} s: the trajectory (status "
                         f"{getattr(traj, 'status', '?')!r}) covers {span}")
    t, q = t[done], q[done]
    return np.array([np.interp(when, t, q[:, j]) for j in range(q.shape[1])])


def _unify_ylim(axes) -> None:
    """One y-range for ``axes``: the union of their ranges."""
    lims = [ax.get_ylim() for ax in axes]
    lo, hi = min(a for a, _ in lims), max(b for _, b in lims)
    for ax in axes:
        ax.set_ylim(lo, hi)


def zoom_window(scenario: Scenario) -> tuple[float, float]:
    """The time span (s) of the overlaid row of :func:`fig_plants`: the gust window G
    widened by one gust width on each side, inside [0, t_end] (all of it if G is not)."""
    from vibrissa.metrics import gust_window

    lo, hi = gust_window(scenario.gust_time, scenario.gust_width)
    lo, hi = max(0.0, lo - scenario.gust_width), min(scenario.t_end, hi + scenario.gust_width)
    return (lo, hi) if hi > lo else (0.0, scenario.t_end)


def fig_plants(trajs, scenarios, left: str, D, title: str) -> "plt.Figure":
    """Plants side by side: one row per plant with ``left`` ('phi' or 'e') and the
    lambda-strip | gain k | torque M_u (one y-range per column), and a last row with the
    plants overlaid on the gust window (:func:`zoom_window`).

    Parameters
    ----------
    trajs, scenarios : mapping plant name -> Trajectory / Scenario
        In the order of the rows.
    left : {'phi', 'e'}
    D : mapping plant name -> mapping observable -> detectability
        (``{'phi': .., 'e': .., 'k': .., 'u': ..}``, from the run metrics).
    title : str
    """
    plants = list(trajs)
    if not plants:
        raise ValueError("fig_plants needs the trajectory of at least one plant")
    names = (left, "k", "u")
    fig, axes = plt.subplots(len(plants) + 1, 3, figsize=(13.0, 2.6 * (len(plants) + 1)),
                             constrained_layout=True, squeeze=False)
    for i, plant in enumerate(plants):
        traj, sc, Dp = trajs[plant], scenarios[plant], D[plant]
        for j, name in enumerate(names):
            ax = axes[i, j]
            panel_signal(ax, traj, sc, name, Dp.get(name), strip=(j == 0), color=plant_color(plant, i))
            ax.set_title(plant, loc="left", fontsize=9, fontweight="bold")
            if i < len(plants) - 1:
                ax.set_xlabel("")
    for j in range(3):
        _unify_ylim(axes[:len(plants), j])
    axes[0, 0].legend(loc="lower right", fontsize=7)
    # the plants overlaid around the gust
    sc0 = scenarios[plants[0]]
    lo, hi = zoom_window(sc0)
    for j, name in enumerate(names):
        ax = axes[-1, j]
        if j == 0:
            lambda_strip(ax, sc0.lam)
        everything = []
        for i, plant in enumerate(plants):
            traj = trajs[plant]
            t = np.asarray(traj.t, dtype=float)
            q = np.asarray(getattr(traj, name), dtype=float)
            sel = (t >= lo) & (t <= hi)
            # the first plant on top: the chains' wider bands of fast oscillation stay visible under it
            _plot_signal(ax, t[sel], q[sel], color=plant_color(plant, i), label=plant,
                         zorder=3 + len(plants) - i)
            everything.append(q[sel])
        gust_marks(ax, sc0)
        if j == 0:
            _limits_with_strip(ax, np.concatenate(everything), sc0.lam)
        _style(ax, LABELS[name], sc0.t_end)
        ax.set_xlim(lo, hi)
        ax.set_title(f"overlaid, t in [{lo:.3g}, {hi:.3g}] s", loc="left", fontsize=9)
    axes[-1, 0].legend(loc="lower right", fontsize=7, ncol=2)
    fig.suptitle(title, fontsize=10)
    return fig


def snapshot_times(scenario: Scenario) -> list[tuple[str, np.ndarray]]:
    """The instants (s) of :func:`fig_shapes`, in groups (label, times):

    - ``around the gust``: gust_time + gust_width * (-2, -1, 0, 1, 2);
    - ``steady oscillation``: four instants a quarter period apart over one period of
      the fastest drive (the reference if it moves, else the excitation F), centred in
      the tail after the gust window and T_tr.

    Instants past t_end are dropped; a group left empty (a short horizon) is replaced by
    t_end * (1/4, 1/2, 3/4, 1), labelled as such.
    """
    from vibrissa.metrics import T_TRANSIENT, gust_window

    t_end = float(scenario.t_end)
    gust = scenario.gust_time + scenario.gust_width * np.arange(-2.0, 3.0)
    if scenario.ref_amp != 0.0 and scenario.ref_freq > 0:
        period = 1.0 / scenario.ref_freq
    else:
        period = 2.0 * np.pi / scenario.F_omega
    tail = max(gust_window(scenario.gust_time, scenario.gust_width)[1], T_TRANSIENT)
    start = tail + 0.5 * (t_end - tail - period)
    steady = start + period * np.arange(4) / 4.0 if start >= tail else np.array([])
    groups = []
    for label, times in (("around the gust", gust), ("steady oscillation", steady)):
        times = times[(times >= 0.0) & (times <= t_end)]
        if times.size == 0:
            times = t_end * np.arange(1, 5) / 4.0
            label = f"{label}: beyond t_end = {t_end:g} s, instants in [0, t_end] instead"
        groups.append((label, times))
    return groups


def fig_shapes(trajs, scenarios, title: str) -> "plt.Figure":
    """Snapshots of the whisker's shape (x-z positions of the joint points,
    :func:`chain_points`, in mm): one column per plant, one row per group of
    :func:`snapshot_times` (of the first plant's scenario), all panels at one scale
    with equal axes. The upright rest position is drawn dashed, the joint points as dots,
    the base as a square."""
    import matplotlib as mpl

    plants = list(trajs)
    if not plants:
        raise ValueError("fig_shapes needs the trajectory of at least one plant")
    groups = snapshot_times(scenarios[plants[0]])
    shapes = {(r, plant): [(when, *(1e3 * v for v in chain_points(coordinates_at(trajs[plant], when),
                                                                   scenarios[plant].L)))
                           for when in times]
              for r, (_, times) in enumerate(groups) for plant in plants}
    xs = np.concatenate([x for sh in shapes.values() for _, x, _ in sh] + [np.zeros(1)])
    zs = np.concatenate([z for sh in shapes.values() for _, _, z in sh] + [np.zeros(1)])
    pad = 0.06 * max(np.ptp(xs), np.ptp(zs))
    xlim, zlim = (xs.min() - pad, xs.max() + pad), (zs.min() - pad, zs.max() + pad)
    panel_w = 3.3
    panel_h = min(max(panel_w * (zlim[1] - zlim[0]) / (xlim[1] - xlim[0]), 2.0), 6.0)
    fig, axes = plt.subplots(len(groups), len(plants), figsize=(panel_w * len(plants) + 2.0,
                                                                (panel_h + 0.9) * len(groups) + 0.4),
                             constrained_layout=True, squeeze=False)
    cmap = mpl.colormaps["viridis"]
    for r, (label, times) in enumerate(groups):
        colors = [cmap(v) for v in np.linspace(0.0, 0.85, len(times))]
        for c, plant in enumerate(plants):
            ax = axes[r, c]
            ax.plot([0.0, 0.0], [0.0, 1e3 * scenarios[plant].L], color="0.6", lw=0.8, ls="--", label="upright")
            for (when, x, z), col in zip(shapes[r, plant], colors):
                ax.plot(x, z, "-o", color=col, lw=1.4, ms=3.0, label=f"t = {when:.4g} s")
            ax.plot([0.0], [0.0], "ks", ms=4)
            ax.set_title(f"{plant}: {label}", loc="left", fontsize=8)
            ax.set_xlabel("x [mm]")
            ax.set_ylabel("z [mm]")
            ax.grid(alpha=0.3)
            ax.set_xlim(*xlim)
            ax.set_ylim(*zlim)
            ax.set_aspect("equal", adjustable="box")
        axes[r, -1].legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig
