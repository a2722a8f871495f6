"""The written results: the analysis report, ``summary.csv`` and ``summary.md`` (the
modelling decisions, the per-case tables and the claims table).
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from vibrissa import metrics as M
from vibrissa.reproduce.cases import (HORIZON, MIN_RATE, NOISE_BAND, NOISE_BOUND_FRACTION, NOISE_COUNT,
                                      NOISE_SEED, OVER_BOUND_BAND, OVER_BOUND_COUNT, OVER_BOUND_FRACTION,
                                      QUICK_HORIZON, SAMPLES_PER_PERIOD, in_bound_noise)
from vibrissa.reproduce.claims import WORKS_INSIDE, Claim
from vibrissa.reproduce.formatting import fmt
from vibrissa.reproduce.run import CaseResult
from vibrissa.scenario import Scenario

#: Solver statistics of a run that the summary lists.
STAT_KEYS = ("accepted", "rejected", "nfev", "njev", "nlu")

#: Every column of the summary: (key in ``summary.csv``, heading in ``summary.md``).
COLUMNS = (
    ("case", "case"), ("group", "group"), ("mode", "mode"), ("adaptor", "adaptor"),
    ("noise_bound", "noise sum|a_i| [rad]"), ("t_end", "t_end [s]"),
    ("k_19", "k(19 s)"), ("k_final", "k(t_end)"), ("k_max", "max k"),
    ("fraction_outside", "outside after T_tr"), ("e_max", "max|e| after T_tr [rad]"),
    ("e_rms", "rms e after T_tr [rad]"), ("u_max", "max|M_u| [N m]"), ("effort", "int M_u^2 [N^2 m^2 s]"),
    ("exits", "exits"), ("n_entries", "entries"), ("n_decay_starts", "decay starts"),
    ("gust_phi", "D_phi"), ("gust_u", "D_Mu"), ("gust_k", "D_k"), ("gust_e", "D_e"),
    ("accepted", "accepted steps"), ("rejected", "rejected steps"), ("nfev", "nfev"), ("njev", "njev"),
    ("nlu", "nlu"), ("seconds", "wall [s]"),
)

#: The columns of the "Cases" table of ``summary.md``.
CASE_TABLE_COLUMNS = ("case", "noise_bound", "k_19", "k_final", "k_max", "fraction_outside", "e_max", "u_max",
                      "exits", "gust_phi", "gust_u", "gust_k", "gust_e")
#: The columns of the "Events and solver statistics" table of ``summary.md``.
EVENT_TABLE_COLUMNS = ("case", "n_entries", "exits", "n_decay_starts", "accepted", "rejected", "nfev", "njev",
                       "nlu", "seconds")


# ----------------------------------------------------------------------------- analysis report
def write_analysis(base: Scenario, out: Path) -> list[Path]:
    """``analysis.json`` / ``analysis.txt``: the normal-form report of the plant of ``base``."""
    from vibrissa.model.report import analysis_report, format_report

    report = analysis_report(base)
    written = [out / "analysis.json", out / "analysis.txt"]
    written[0].write_text(json.dumps(report, indent=2) + "\n")
    written[1].write_text(format_report(report) + "\n")
    return written


# ----------------------------------------------------------------------------- summary rows
def summary_row(r: CaseResult) -> dict[str, Any]:
    """The values of every column of :data:`COLUMNS` for one case (units in the headings)."""
    sc, m, x = r.case.scenario, r.metrics, r.extra
    stats = dict(getattr(r.traj, "stats", {}) or {})
    row = {"case": r.case.key, "group": r.case.group, "mode": sc.mode or "", "adaptor": sc.adaptor,
           "noise_bound": sc.noise_bound, "t_end": sc.t_end, "k_19": x["k_19"], "n_entries": x["n_entries"],
           "n_decay_starts": x["n_decay_starts"], "seconds": r.seconds}
    row.update({k: m[k] for k in ("k_final", "k_max", "fraction_outside", "e_max", "e_rms", "u_max", "effort",
                                  "exits", "gust_phi", "gust_u", "gust_k", "gust_e")})
    for key in STAT_KEYS:
        row[key] = stats.get(key, "")
    return row


def _cell(key: str, v: Any) -> str:
    """The value ``v`` of column ``key`` as written in ``summary.md``."""
    if isinstance(v, str):
        return v
    if key.startswith("gust_"):
        return M.format_D(v)
    if key == "fraction_outside":
        return f"{100 * v:.2f} %"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return fmt(float(v), 4)


def write_csv(results: Sequence[CaseResult], path: Path) -> Path:
    """One row per case, every column of the summary table, numbers at full precision."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([k for k, _ in COLUMNS])
        for r in results:
            row = summary_row(r)
            w.writerow([row[k] if isinstance(row[k], str) else repr(float(row[k])) if isinstance(
                row[k], float) else row[k] for k, _ in COLUMNS])
    return path


# ----------------------------------------------------------------------------- summary.md
def decisions(results: Sequence[CaseResult], sim_defaults: dict[str, Any]) -> list[str]:
    """The modelling decisions, with the reasons, as Markdown bullets."""
    by_key = {r.case.key: r for r in results}
    base = by_key["passive_monotone"].case.scenario
    printed = by_key.get("printed_factor_passive")
    lam = base.lam
    lines = [
        f"- **lambda = {fmt(lam)} rad.** The paper prints \"lambda = 0.2 deg ~ 0.064 pi\"; "
        f"0.064 pi = {0.064 * math.pi:.4f}, which matches 0.2 only in rad (0.2 deg = "
        f"{math.radians(0.2):.5f} rad).",
        f"- **Support factor a^2 = {base.a ** 2:.3g} m^2 in eq. (1), not the printed L^2/a^2 = "
        f"{(base.L / base.a) ** 2:.3g}.** With c in N/m and d in N s/m, the printed (dimensionless) factor gives "
        "the spring and damper terms the unit N/m instead of N m; the mechanics of a spring/damper at height a "
        "give a^2 (the printed number is (L/a_bar)^2 with a_bar = L/a = 10, i.e. the same a^2)."
    ]
    if printed is not None:
        pm = printed.metrics
        lines.append(
            f"  Under the literal factor (a = {fmt(printed.case.scenario.a)} m makes a^2 = 100) the passive case "
            f"never needs the controller: {pm['exits']} exits, {printed.extra['n_entries']} entries, max k = "
            f"{fmt(pm['k_max'])}, max|M_u| = {fmt(pm['u_max'])} N m, max|phi| after T_tr = "
            f"{fmt(pm['e_max'])} rad, against the paper's Figs. 11-12 (case `printed_factor_passive`).")
    n_in = in_bound_noise(lam)
    lines += [
        f"- **Output noise** (Sec. VI fixes no signal): a sum of sinusoids n(t) = sum a_i sin(omega_i t + "
        f"psi_i), smooth and in the class R, with ||n||_inf <= sum |a_i|, the bound checked against (8). Inside "
        f"the bound: `Noise.smooth({fmt(NOISE_BOUND_FRACTION * lam)}, {NOISE_BAND}, {NOISE_COUNT}, "
        f"seed={NOISE_SEED})`, sum |a_i| = {fmt(sum(abs(a) for a, _, _ in n_in))} rad = "
        f"{fmt(NOISE_BOUND_FRACTION)} lambda, omega_i = "
        f"{', '.join(fmt(w, 4) for _, w, _ in n_in)} rad/s (the same n(t) for every adaptor and mode; "
        f"n' enters M_u through d/dt(k e)). Over the bound: `Noise.smooth({fmt(OVER_BOUND_FRACTION * lam)}, "
        f"{OVER_BOUND_BAND}, {OVER_BOUND_COUNT}, seed={NOISE_SEED})` with `allow_noise_over_bound=True`, slow "
        "enough for the loop to follow.",
        f"- **Horizon {fmt(HORIZON)} s** (quick runs: {fmt(QUICK_HORIZON)} s): the paper gives none; its gust "
        f"is centred at t = {fmt(base.gust_time)} s. This run: t_end = {fmt(base.t_end)} s.",
        "- **Event logic:** integrator defaults " + ", ".join(f"{k} = {v!r}" for k, v in sim_defaults.items())
        + ". A hysteresis h > 0 recognises an exit only once |e| - lambda reaches h (docs/hybrid.md); the "
        "default is a resolution floor, far below the square-root law's sliding offsets. The two-exponent "
        "adaptor is integrated with |e| - lambda itself as a state (tube coordinates), so its entries and "
        "exits are the law's own and do not depend on the tolerance (docs/hybrid.md, Coordinates); once a "
        "sliding phase has settled, the same law is integrated in ln(|e| - lambda) with the decayed "
        "oscillation about its offset left unresolved (docs/hybrid.md, The slide mode).",
        f"- **Metrics** (docs/metrics.md): transient T_tr = {fmt(M.T_TRANSIENT)} s; gust window G = "
        f"[{fmt(M.gust_window(base.gust_time, base.gust_width)[0])}, "
        f"{fmt(M.gust_window(base.gust_time, base.gust_width)[1])}] s; D_q = ptp(q on G) / max ptp(q) on the "
        f"translates of G inside [T_tr, t_end]; *visible* when D >= {fmt(M.VISIBLE)}. The metrics are "
        "computed during the integration (the C observer the sweeps use): extrema over the step points, "
        "event points and collocation nodes, refined between them where they bracket a peak; integrals by "
        "each step's quadrature; the time outside the tube from the located events. The figures draw the "
        f"output grid ({SAMPLES_PER_PERIOD} samples per period of the fastest reference/noise component, at "
        f"least {fmt(MIN_RATE)} Hz).",
        f"- **Reading of \"captured\" / \"works\":** e inside the tube at t_end and inside at least "
        f"{100 * WORKS_INSIDE:.0f} % of the time after T_tr outside the gust window G. The gust is the solitary "
        "excitation the loop is meant to reveal, so the time it pushes e out of the tube is reported next to "
        "the verdict (and the overall fraction in the table) rather than counted against the capture.",
    ]
    return lines


def _md(text: Any) -> str:
    """A table cell: pipes escaped so |e| and ||n|| do not split the row."""
    return str(text).replace("|", "\\|")


def _case_table(results: Sequence[CaseResult], columns: Sequence[str]) -> list[str]:
    """A Markdown table of the given :data:`COLUMNS` keys, one row per case."""
    head = dict(COLUMNS)
    lines = ["| " + " | ".join(_md(head[c]) for c in columns) + " |", "|" + "---|" * len(columns)]
    for r in results:
        row = summary_row(r)
        lines.append("| " + " | ".join(_md(_cell(c, row[c])) for c in columns) + " |")
    return lines


def _claims_table(claims: Sequence[Claim]) -> list[str]:
    """The Markdown table of the claims with their verdicts and evidence."""
    lines = ["| # | where | claim | reading | reproduced | evidence |", "|---|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        rep = "n/a" if c.reproduced is None else ("**yes**" if c.reproduced else "**no**")
        lines.append(f"| {i} | {_md(c.where)} | {_md(c.claim)} | {_md(c.reading)} | {rep} | {_md(c.evidence)} |")
    return lines


def write_summary(results: Sequence[CaseResult], claims: Sequence[Claim], out: Path, *,
                  sim_defaults: dict[str, Any], wall: float) -> Path:
    """``summary.md``: decisions, per-case table, events/solver table, claims
    (``wall``: the wall time of the reproduction up to the summary, s; the figures are
    drawn after it)."""
    lines = ["# Reproduction of Behn, Scharff, Merker: Sections V-VI", "",
             "Generated by `vibrissa reproduce`; every number below comes from the simulations of this run.", "",
             "## Modelling decisions", ""]
    lines += decisions(results, sim_defaults)
    lines += ["", "## Cases", ""]
    lines += _case_table(results, CASE_TABLE_COLUMNS)
    lines += ["", "## Events and solver statistics", ""]
    lines += _case_table(results, EVENT_TABLE_COLUMNS)
    lines += ["", "## The paper's claims", ""]
    lines += _claims_table(claims)
    n_yes = sum(1 for c in claims if c.reproduced)
    lines += ["", f"{n_yes} of {len(claims)} claims reproduce under these readings. Claims that do not are "
              "reported as they come out of the model; nothing was tuned towards the paper's figures.", "",
              f"Wall time of the reproduction up to this summary (the figures are drawn after it): "
              f"{wall:.1f} s.", ""]
    path = out / "summary.md"
    path.write_text("\n".join(lines))
    return path

