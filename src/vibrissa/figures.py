"""Figures in the paper's layout; non-interactive backend, PNG (print resolution) + PDF."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vibrissa.scenario import Scenario  # noqa: E402

DPI = 300


def save(fig, out_dir: Path, name: str) -> list[Path]:
    """Write ``name``.png and ``name``.pdf into ``out_dir``; close the figure."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=DPI, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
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
    fig, ax = plt.subplots(figsize=(5.0, 3.0))
    ax.plot(t, excitation(t, scenario), lw=1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F [N]")
    ax.set_title("Fig. 10: excitation F(t)")
    ax.grid(alpha=0.3)
    return save(fig, out_dir, "fig10_excitation")
