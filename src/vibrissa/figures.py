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
    """Write ``name``.png and ``name``.pdf into ``out_dir``; close the figure."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=DPI)
    fig.savefig(paths[1])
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
                 strip: bool = False) -> None:
    """One panel: observable ``name`` ('phi', 'e', 'k', 'u') vs t, with the gust window
    (and its D) and, for outputs and errors, the lambda-strip."""
    q = np.asarray(getattr(traj, name), dtype=float)
    if strip:
        lambda_strip(ax, scenario.lam)
    _plot_signal(ax, traj.t, q, color="C0", label=SYMBOLS[name])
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
