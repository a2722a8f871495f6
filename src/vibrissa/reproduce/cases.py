"""The case table of the reproduction: every simulation of Sections V and VI, the
noise of Section VI and the output grid the cases share.

Units are SI, angles in rad, frequencies in Hz unless they are angular (rad/s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vibrissa.noise import Noise
from vibrissa.scenario import Scenario

#: Horizon (s): the paper states none; its gust is centred at 20 s, so twice that.
HORIZON = 40.0
#: Horizon of ``quick=True`` (s): short, but the gust window [17, 23] s still fits.
QUICK_HORIZON = 25.0
#: Output samples per period of the fastest signal in a case (reference or noise), and
#: the lowest sampling rate (Hz) when nothing oscillates fast. Enough to draw the
#: curves and to take window extrema to about 0.3 % of a sinusoid's range.
SAMPLES_PER_PERIOD = 40
MIN_RATE = 200.0

#: Section VI noise inside the bound (8): sum of sinusoids, sum |a_i| = lam / 4, four
#: components with angular frequencies in 20-200 rad/s (3-32 Hz: faster than F, in the
#: range of the references), one seed for every case so all cases see the same n(t).
NOISE_BOUND_FRACTION = 0.25
NOISE_BAND = (20.0, 200.0)
NOISE_COUNT = 4
NOISE_SEED = 8
#: The demonstration over the bound: one slow sinusoid (1-4 rad/s) of amplitude 1.5 lam,
#: so ||n||_inf really reaches the bound and the loop can follow y_ref - n.
OVER_BOUND_FRACTION = 1.5
OVER_BOUND_BAND = (1.0, 4.0)
OVER_BOUND_COUNT = 1

#: How the summary names each adaptor law.
ADAPTOR_LABEL = {"monotone": "adaptor (3)", "decay": "adaptor (9)", "dual": "two-exponent adaptor"}

#: The groups a case belongs to, in the order of the table.
GROUPS = ("paper", "noise-free", "noise", "over-bound", "printed")


@dataclass(frozen=True)
class Case:
    """One simulation and the figures drawn from it.

    Attributes
    ----------
    key : str
        Unique name of the case (the row of ``summary.csv``).
    title : str
        What the case is, in words.
    scenario : Scenario
        The simulated scenario (its JSON is saved next to each figure).
    group : str
        One of :data:`GROUPS`: ``paper`` (Figs. 11-20), ``noise-free`` (the baselines
        of the noise cases), ``noise`` (noise inside (8)), ``over-bound`` (noise over
        (8)), ``printed`` (the printed support factor of eq. (1)).
    figures : tuple of (stem, layout, caption)
        The figures drawn from the case. Layouts: ``pair_phi`` / ``pair_e`` (the output
        or error with the lambda-strip | gain k), ``torque`` (M_u), ``case_phi`` /
        ``case_e`` (those three panels in one figure), ``over_bound`` (measured vs true
        error under noise over the bound (8)).
    """

    key: str
    title: str
    scenario: Scenario
    group: str
    figures: tuple[tuple[str, str, str], ...] = ()


# ----------------------------------------------------------------------------- noise
def in_bound_noise(lam: float) -> tuple:
    """The Section-VI noise components inside the bound (8) (see ``NOISE_*``).

    Parameters
    ----------
    lam : float
        Tube radius lambda (rad); the components' amplitudes sum to
        ``NOISE_BOUND_FRACTION * lam``.

    Returns
    -------
    tuple of (amplitude rad, angular frequency rad/s, phase rad)
    """
    return Noise.smooth(NOISE_BOUND_FRACTION * lam, NOISE_BAND, NOISE_COUNT, NOISE_SEED)


def over_bound_noise(lam: float) -> tuple:
    """The noise of the demonstration over the bound: ||n||_inf = 1.5 lam (rad).

    Returns the components like :func:`in_bound_noise` (see ``OVER_BOUND_*``).
    """
    return Noise.smooth(OVER_BOUND_FRACTION * lam, OVER_BOUND_BAND, OVER_BOUND_COUNT, NOISE_SEED)


# ----------------------------------------------------------------------------- the table
def cases(quick: bool = False) -> list[Case]:
    """Every case of Sections V and VI, in the order of the paper.

    Parameters
    ----------
    quick : bool
        Horizon ``QUICK_HORIZON`` instead of ``HORIZON`` (s) for every case.
    """
    t_end = QUICK_HORIZON if quick else HORIZON
    P = lambda mode, adaptor, **kw: Scenario.paper(mode, adaptor, t_end=t_end, **kw)  # noqa: E731
    out = [
        Case("passive_monotone", "passive mode, adaptor (3)", P("passive", "monotone"), "paper", (
            ("fig11_passive_monotone", "pair_phi",
             r"Fig. 11: output $\varphi$ and $\lambda$-strip (left), gain $k$ (right); passive, (3)"),
            ("fig12_passive_monotone", "torque", r"Fig. 12: control torque $M_u$; passive, (3)"))),
        Case("exploratory_monotone", "exploratory mode (5), adaptor (3)", P("exploratory", "monotone"),
             "paper", (
                 ("fig13_exploratory_monotone", "pair_e",
                  r"Fig. 13: error $e$ with $\lambda$-strip (left), gain $k$ (right); exploratory, (3)"),
                 ("fig14_exploratory_monotone", "torque", r"Fig. 14: control torque $M_u$; exploratory, (3)"))),
        Case("foveal_monotone", "foveal mode (6), adaptor (3)", P("foveal", "monotone"), "paper", (
            ("fig15_foveal_monotone", "pair_e",
             r"Fig. 15: error $e$ with $\lambda$-strip (left), gain $k$ (right); foveal, (3)"),
            ("fig16_foveal_monotone", "torque", r"Fig. 16: control torque $M_u$; foveal, (3)"))),
        Case("exploratory_decay", "exploratory mode (5), adaptor (9)", P("exploratory", "decay"), "paper", (
            ("fig17_exploratory_decay", "pair_e",
             r"Fig. 17: error $e$ and $\lambda$-strip (left), gain $k$ (right); exploratory, (9)"),
            ("fig18_exploratory_decay", "torque", r"Fig. 18: control torque $M_u$; exploratory, (9)"))),
        Case("exploratory_dual", "exploratory mode (5), two-exponent adaptor", P("exploratory", "dual"),
             "paper", (
                 ("fig19_exploratory_dual", "pair_e",
                  r"Fig. 19: error $e$ and $\lambda$-strip (left), gain $k$ (right); exploratory, two exponents"),
                 ("fig20_exploratory_dual", "torque",
                  r"Fig. 20: control torque $M_u$; exploratory, two exponents"))),
    ]
    # The remaining adaptor/mode pairs without noise: the baselines of the noise cases.
    for mode in ("passive", "foveal"):
        for adaptor in ("decay", "dual"):
            key = f"{mode}_{adaptor}"
            left = "case_phi" if mode == "passive" else "case_e"
            out.append(Case(key, f"{mode} mode, {ADAPTOR_LABEL[adaptor]}", P(mode, adaptor), "noise-free", (
                (f"extra_{key}", left, f"{mode}, {ADAPTOR_LABEL[adaptor]}, no noise (not in the paper)"),)))
    for mode in ("passive", "exploratory", "foveal"):
        for adaptor in ("monotone", "decay", "dual"):
            sc = P(mode, adaptor)
            sc = sc.replace(noise=in_bound_noise(sc.lam))
            key = f"noise_{mode}_{adaptor}"
            out.append(Case(key, f"{mode} mode, {ADAPTOR_LABEL[adaptor]}, output noise inside (8)", sc, "noise", (
                (key, "case_e",
                 rf"Sec. VI: {mode}, {ADAPTOR_LABEL[adaptor]}, noise $\sum|a_i|$ = {sc.noise_bound:.3g} rad"
                 rf" < $\lambda$"),)))
    sc = P("exploratory", "monotone")
    sc = sc.replace(noise=over_bound_noise(sc.lam), allow_noise_over_bound=True)
    out.append(Case("noise_over_bound", "exploratory mode, adaptor (3), noise over the bound (8)", sc,
                    "over-bound", (
                        ("noise_over_bound_exploratory_monotone", "over_bound",
                         r"Sec. VI: noise over the bound (8), $\|n\|_\infty \geq \lambda$: the loop "
                         r"$\lambda$-tracks $y_{ref} - n$; exploratory, (3)"),)))
    # The printed support factor L^2/a^2 = 100 of eq. (1), reached with a = 10 m (the
    # factor a^2 = 100 m^2): the passive case of Fig. 11 under the literal reading.
    out.append(Case("printed_factor_passive", "passive mode, adaptor (3), printed factor L^2/a^2 = 100",
                    P("passive", "monotone", a=10.0), "printed"))
    return out


# ----------------------------------------------------------------------------- output grid
def sample_rate(scenario: Scenario) -> float:
    """Output rate (Hz) for a case: ``SAMPLES_PER_PERIOD`` per period of its fastest
    oscillation (reference frequency, noise components), at least ``MIN_RATE``."""
    rates = [MIN_RATE]
    if scenario.ref_amp != 0.0:
        rates.append(SAMPLES_PER_PERIOD * scenario.ref_freq)
    rates += [SAMPLES_PER_PERIOD * w / (2 * math.pi) for a, w, _ in scenario.noise if a != 0.0]
    return max(rates)


def sample_times(scenarios: Scenario | Sequence[Scenario]) -> np.ndarray:
    """One output grid (s) on [0, t_end] fine enough for every given scenario (see
    :func:`sample_rate`); the scenarios must share t_end."""
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    ends = {sc.t_end for sc in scenarios}
    if len(ends) != 1:
        raise ValueError(f"the scenarios must share t_end to share a grid, got {sorted(ends)}")
    t_end = ends.pop()
    n = int(math.ceil(t_end * max(sample_rate(sc) for sc in scenarios))) + 1
    return np.linspace(0.0, t_end, n)
