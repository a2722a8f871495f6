"""``vibrissa reproduce --extended``: the elastic vibrissa next to the rigid rod.

Beyond the paper: the paper's three modes (passive, exploratory (5), foveal (6)) with
the monotone adaptor (3) and the two-exponent adaptor, each simulated on the rigid rod
of eq. (1) and on the elastic vibrissa of 2 and 3 segments (``Scenario.paper(mode,
adaptor, plant=...)``, the plant's default bending stiffness and damping), over the same
horizon as the paper's cases (:data:`~vibrissa.reproduce.cases.HORIZON`, 40 s). Into
the output folder go

- ``ext_<mode>_<adaptor>_signals``: per plant, the output (passive) or the error with
  the lambda-strip | gain k | torque M_u, and the plants overlaid around the gust
  (:func:`vibrissa.figures.fig_plants`);
- ``ext_<mode>_<adaptor>_shapes``: snapshots of the whisker's shape around the gust and
  in the steady oscillation, rod next to the chains (:func:`vibrissa.figures.fig_shapes`);
- ``ext_<plant>_<mode>_<adaptor>.json``: each simulated scenario (``vibrissa simulate
  --scenario FILE`` re-runs it);
- ``extended.md`` / ``extended.csv``: the run metrics of every case (``docs/metrics.md``,
  the same columns as the paper's cases), the largest bending angle, the solver
  statistics and wall times.

Every run uses the integrator's defaults, as the paper's cases do. Units SI, angles in
rad.
"""
from __future__ import annotations

import csv
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np

from vibrissa import figures
from vibrissa._files import output_folder
from vibrissa import metrics as M
from vibrissa.reproduce.cases import ADAPTOR_LABEL, HORIZON, sample_times
from vibrissa.reproduce.formatting import fmt
from vibrissa.reproduce.report import _cell as summary_cell
from vibrissa.scenario import Scenario

_log = logging.getLogger("vibrissa.reproduce")

#: The plants compared, in the order of the rows and columns of the figures.
PLANTS = ("rod", "elastic:2", "elastic:3")
#: The paper's modes and the adaptors run on every plant.
MODES = ("passive", "exploratory", "foveal")
ADAPTORS = ("monotone", "dual")

#: The run metrics reported per case (``docs/metrics.md``), and the solver counters.
METRIC_COLUMNS = tuple(m.name for m in M.METRICS if m.kind != "counter")
COUNTER_COLUMNS = tuple(m.name for m in M.METRICS if m.kind == "counter")


def plant_slug(plant: str) -> str:
    """A plant name as part of a file name: ``elastic:2`` -> ``elastic2``."""
    return plant.replace(":", "")


@dataclass(frozen=True)
class ExtendedCase:
    """One simulation of the extended set: ``plant`` in paper ``mode`` with ``adaptor``."""

    plant: str
    mode: str
    adaptor: str
    scenario: Scenario

    @property
    def key(self) -> str:
        """Unique name, also the stem of the scenario JSON (without ``ext_``)."""
        return f"{plant_slug(self.plant)}_{self.mode}_{self.adaptor}"


@dataclass
class ExtendedResult:
    """One simulated :class:`ExtendedCase`: its trajectory (on the mode's output grid),
    run metrics (``Trajectory.metrics``), the largest |theta_i| (rad, over the output
    samples; 0 for the rod) and the wall time of its simulation (s)."""

    case: ExtendedCase
    traj: Any
    metrics: dict
    bend_max: float
    seconds: float


def extended_cases(t_end: float = HORIZON) -> list[ExtendedCase]:
    """Every (plant, mode, adaptor) of :data:`PLANTS` x :data:`MODES` x :data:`ADAPTORS`
    at horizon ``t_end`` (s), ordered by mode, adaptor, plant."""
    return [ExtendedCase(plant, mode, adaptor, Scenario.paper(mode, adaptor, plant=plant, t_end=t_end))
            for mode in MODES for adaptor in ADAPTORS for plant in PLANTS]


def bending_max(traj: Any) -> float:
    """max |theta_i| over the joints between segments and the output samples of [0,
    t_end] (rad), like max|M_u|; 0 for a single segment."""
    q = np.asarray(traj.q, dtype=float)
    if q.shape[1] < 2 or q.shape[0] == 0:
        return 0.0
    return float(np.abs(q[:, 1:]).max())


def run_extended(selected: Sequence[ExtendedCase], *,
                 progress: Callable[[str], None] | None = None) -> list[ExtendedResult]:
    """Simulate each case with the integrator's defaults and ``metrics=True``, one at a
    time (so that each has its own wall time), on the output grid of its mode
    (:func:`~vibrissa.reproduce.cases.sample_times`; the stepping does not depend on it).

    Before the timed runs, each plant runs once for 1 ms: that loads its extension and
    does (and caches) its class-(2) check, one-time costs that would otherwise land in
    the first case of the plant."""
    from vibrissa import simulation

    progress = progress or _log.info
    selected = list(selected)
    warm = {}
    for case in selected:
        warm.setdefault(case.plant, case.scenario.replace(t_end=1e-3))
    t0 = time.perf_counter()
    for sc in warm.values():
        simulation.simulate(sc, t_eval=[], metrics=True)
    progress(f"extended: plants {', '.join(warm)} loaded and checked in {time.perf_counter() - t0:.2f} s")
    results = []
    for i, case in enumerate(selected, 1):
        t_eval = sample_times(case.scenario)
        t0 = time.perf_counter()
        traj = simulation.simulate(case.scenario, t_eval=t_eval, metrics=True)
        sec = time.perf_counter() - t0
        results.append(ExtendedResult(case, traj, dict(traj.metrics), bending_max(traj), sec))
        st = traj.stats
        progress(f"[{i}/{len(selected)}] extended case {case.key} done in {sec:.2f} s: "
                 f"{st.get('accepted', '?')} steps, {len(traj.exits)} exits")
    return results


# ----------------------------------------------------------------------------- figures
class ExtendedFigure(NamedTuple):
    """One figure of the extended set: ``kind`` 'signals' or 'shapes' of one (mode,
    adaptor), from the results of every plant (in the order of :data:`PLANTS`)."""

    stem: str
    kind: str
    mode: str
    adaptor: str
    results: tuple


def _caption(mode: str, adaptor: str, plants: Sequence[str], t_end: float, what: str) -> str:
    return (f"{what}: {mode} mode, {ADAPTOR_LABEL[adaptor]}; {' vs '.join(plants)} "
            f"(t_end = {t_end:g} s)")


def figure_jobs(results: Sequence[ExtendedResult]) -> list[ExtendedFigure]:
    """Two figures per (mode, adaptor): the signals and the shapes of its plants."""
    groups: dict[tuple[str, str], list[ExtendedResult]] = {}
    for r in results:
        groups.setdefault((r.case.mode, r.case.adaptor), []).append(r)
    jobs = []
    for (mode, adaptor), rs in groups.items():
        for kind in ("signals", "shapes"):
            jobs.append(ExtendedFigure(f"ext_{mode}_{adaptor}_{kind}", kind, mode, adaptor, tuple(rs)))
    return jobs


def draw(job: ExtendedFigure, out: Path) -> list[Path]:
    """Render one extended figure (PNG + PDF)."""
    trajs = {r.case.plant: r.traj for r in job.results}
    scs = {r.case.plant: r.case.scenario for r in job.results}
    t_end = next(iter(scs.values())).t_end
    if job.kind == "signals":
        D = {r.case.plant: {"phi": r.metrics["gust_phi"], "e": r.metrics["gust_e"],
                            "k": r.metrics["gust_k"], "u": r.metrics["gust_u"]} for r in job.results}
        left = "phi" if job.mode == "passive" else "e"
        what = ("output and lambda-strip" if left == "phi" else "error and lambda-strip") + ", gain, torque"
        fig = figures.fig_plants(trajs, scs, left, D, _caption(job.mode, job.adaptor, list(trajs), t_end, what))
    elif job.kind == "shapes":
        fig = figures.fig_shapes(trajs, scs, _caption(job.mode, job.adaptor, list(trajs), t_end,
                                                      "whisker shapes (joint points from q)"))
    else:
        raise ValueError(f"unknown extended figure kind {job.kind!r}")
    return figures.save(fig, out, job.stem)


def _timed_draw(job: ExtendedFigure, out: Path) -> tuple[str, list[Path], float]:
    t0 = time.perf_counter()
    return job.stem, draw(job, out), time.perf_counter() - t0


def draw_all(jobs: Sequence[ExtendedFigure], out: Path, progress: Callable[[str], None]) -> list[Path]:
    """Render the figures on a process pool of the machine's cores, as the paper's
    figures are (:func:`vibrissa.reproduce.figure_jobs.draw_all`); ``progress``
    receives one line per figure."""
    from vibrissa.reproduce.figure_jobs import draw_all as draw_jobs

    return draw_jobs(jobs, out, progress, timed=_timed_draw, label="extended figure")


# ----------------------------------------------------------------------------- report
#: Headings of the columns of ``extended.md`` (units as in docs/metrics.md).
HEADINGS = {
    "plant": "plant", "mode": "mode", "adaptor": "adaptor",
    "k_final": "k(t_end) [N m/rad]", "k_max": "max k [N m/rad]", "fraction_outside": "outside after T_tr",
    "e_max": "max\\|e\\| after T_tr [rad]", "e_rms": "rms e after T_tr [rad]",
    "effort": "int M_u^2 [N^2 m^2 s]", "u_max": "max\\|M_u\\| [N m]", "exits": "exits",
    "gust_phi": "D_phi", "gust_u": "D_Mu", "gust_k": "D_k", "gust_e": "D_e",
    "gust_u_before": "D_Mu before", "gust_k_before": "D_k before",
    "bend_max": "max\\|theta_i\\| [rad]",
    "accepted": "accepted steps", "rejected": "rejected steps", "nfev": "nfev", "njev": "njev", "nlu": "nlu",
    "events": "events", "floor_steps": "floor steps", "seconds": "wall [s]", "us_per_step": "wall/step [us]",
}
#: The two tables of ``extended.md``: the run metrics, then solver statistics and times.
METRICS_TABLE = ("plant", "mode", "adaptor") + METRIC_COLUMNS + ("bend_max",)
SOLVER_TABLE = ("plant", "mode", "adaptor") + COUNTER_COLUMNS + ("seconds", "us_per_step")
#: Every column of ``extended.csv``.
CSV_COLUMNS = ("plant", "mode", "adaptor", "t_end") + METRIC_COLUMNS + ("bend_max",) + COUNTER_COLUMNS + (
    "seconds", "us_per_step")


def row(r: ExtendedResult) -> dict[str, Any]:
    """The values of :data:`CSV_COLUMNS` for one case (SI units)."""
    out: dict[str, Any] = {"plant": r.case.plant, "mode": r.case.mode, "adaptor": r.case.adaptor,
                           "t_end": r.case.scenario.t_end, "bend_max": r.bend_max, "seconds": r.seconds}
    out.update({k: r.metrics[k] for k in METRIC_COLUMNS + COUNTER_COLUMNS})
    steps = r.metrics["accepted"]
    out["us_per_step"] = 1e6 * r.seconds / steps if steps else math.nan
    return out


def _cell(key: str, v: Any) -> str:
    """A cell of the extended tables: the summary's format (:mod:`.report`), counts as
    integers, times with fixed decimals."""
    if key in ("exits",) + COUNTER_COLUMNS and not isinstance(v, str):
        return str(int(v))
    if key == "seconds":
        return f"{v:.3f}"
    if key == "us_per_step":
        return f"{v:.2f}"
    return summary_cell(key, v)


def markdown_table(results: Sequence[ExtendedResult], columns: Sequence[str]) -> list[str]:
    """A Markdown table of ``columns`` (keys of :data:`HEADINGS`), one row per case."""
    lines = ["| " + " | ".join(HEADINGS[c] for c in columns) + " |", "|" + "---|" * len(columns)]
    for r in results:
        vals = row(r)
        lines.append("| " + " | ".join(_cell(c, vals[c]) for c in columns) + " |")
    return lines


def write_csv(results: Sequence[ExtendedResult], path: Path) -> Path:
    """``extended.csv``: every column of :data:`CSV_COLUMNS`, numbers at full precision."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in results:
            vals = row(r)
            w.writerow([repr(float(vals[k])) if isinstance(vals[k], float) else vals[k] for k in CSV_COLUMNS])
    return path


def _plant_lines(results: Sequence[ExtendedResult]) -> list[str]:
    """One bullet per plant: what it is and its bending parameters."""
    seen, lines = set(), []
    for r in results:
        sc = r.case.scenario
        if sc.plant in seen:
            continue
        seen.add(sc.plant)
        pm = sc.plant_model
        if sc.plant == "rod":
            lines.append(f"- **rod**: {pm.description}; m = {fmt(sc.m)} kg, L = {fmt(sc.L)} m.")
        else:
            n = pm.n
            lines.append(f"- **{sc.plant}**: {pm.description}, each of length L/{n} = {fmt(sc.L / n)} m and "
                         f"mass m/{n}; k_bend = {fmt(sc.k_bend, 4)} N m/rad, d_bend = {fmt(sc.d_bend, 4)} "
                         "N m s/rad (the plant's defaults, model/plants.py); output y = phi, the base angle.")
    return lines


def write_report(results: Sequence[ExtendedResult], out: Path, *, wall: float,
                 figure_stems: Sequence[str]) -> Path:
    """``extended.md``: the plants, the horizon, the metrics and solver tables, the
    figures and the wall time (``wall``, s, of the whole extended part)."""
    t_ends = sorted({r.case.scenario.t_end for r in results})
    horizon = ", ".join(f"{t:g}" for t in t_ends)
    shortened = any(t < HORIZON for t in t_ends)
    sim_total = sum(r.seconds for r in results)
    by_adaptor = {a: sum(r.seconds for r in results if r.case.adaptor == a) for a in ADAPTORS}
    lines = ["# Extended reproduction: the elastic vibrissa next to the rigid rod", "",
             "Generated by `vibrissa reproduce --extended`; not in the paper. Every number below comes from the "
             "simulations of this run (the integrator's defaults, as for the paper's cases).", "",
             "## Plants", ""]
    lines += _plant_lines(results)
    lines += ["", f"Each plant runs the paper's modes ({', '.join(MODES)}) with the adaptors "
              f"{', '.join(ADAPTOR_LABEL[a] for a in ADAPTORS)} (`Scenario.paper(mode, adaptor, plant=...)`), "
              f"horizon t_end = {horizon} s"
              + (f" (shortened from the paper's {HORIZON:g} s)" if shortened else " (the paper's horizon)") + ".",
              "", "## Run metrics", "",
              "The columns of docs/metrics.md (T_tr = "
              f"{fmt(M.T_TRANSIENT)} s; D_q: gust detectability, visible when D >= {fmt(M.VISIBLE)}), and the "
              "largest bending angle max|theta_i| (the joints between segments, over the output samples of "
              "[0, t_end]).",
              ""]
    lines += markdown_table(results, METRICS_TABLE)
    lines += ["", "## Solver statistics and wall time", "",
              "Each case simulated on its own (one thread), after a 1-ms warm-up run per plant (loading its extension, "
              "its class-(2) check); wall/step is the wall time per accepted step.", ""]
    lines += markdown_table(results, SOLVER_TABLE)
    lines += ["", "## Figures", ""]
    lines += [f"- `{stem}.png` / `.pdf`" for stem in figure_stems]
    lines += ["", f"Simulations: {sim_total:.2f} s in all ("
              + ", ".join(f"{ADAPTOR_LABEL[a]} {by_adaptor[a]:.2f} s" for a in ADAPTORS)
              + f"); total wall time of the extended part (simulations, figures, report): {wall:.1f} s.", ""]
    path = out / "extended.md"
    path.write_text("\n".join(lines))
    return path


def append_to_summary(summary: Path, results: Sequence[ExtendedResult]) -> Path:
    """Add a section with the metrics table of the extended cases to ``summary.md``
    (only a run with ``--extended`` does this)."""
    lines = ["", "## Extended: the elastic vibrissa (`--extended`, not in the paper)", "",
             "The plants rod, elastic:2 and elastic:3 in the paper's modes; figures `ext_*`, details and solver "
             "statistics in extended.md.", ""]
    lines += markdown_table(results, METRICS_TABLE)
    with open(summary, "a") as fh:
        fh.write("\n".join(lines) + "\n")
    return summary


# ----------------------------------------------------------------------------- entry point
def reproduce_extended(out: Path, *, t_end: float = HORIZON,
                       progress: Callable[[str], None] | None = None) -> list[Path]:
    """Simulate the extended cases, write their figures, scenarios and ``extended.md`` /
    ``extended.csv`` into ``out``; if ``out/summary.md`` exists (the paper's part ran
    first), append the metrics table to it.

    Parameters
    ----------
    out : Path
        Output folder (created if missing).
    t_end : float
        Horizon of every case (s); default the paper's :data:`HORIZON`. A shorter one
        is written into every figure title and the report.
    progress : callable, optional
        One line per step (default: INFO messages of the ``vibrissa.reproduce`` logger).

    Returns
    -------
    list of Path
        The written files (``summary.md`` included when it was appended to).
    """
    from vibrissa.reproduce.figure_jobs import check_not_bootstrapping

    check_not_bootstrapping("vibrissa.reproduce_extended()")
    progress = progress or _log.info
    t_start = time.perf_counter()
    out = output_folder(out, "reproduce_extended output folder")
    selected = extended_cases(t_end)
    progress(f"extended: {len(selected)} cases ({', '.join(PLANTS)} x {', '.join(MODES)} x "
             f"{', '.join(ADAPTORS)}), t_end = {t_end:g} s")
    results = run_extended(selected, progress=progress)
    written = []
    for r in results:
        js = out / f"ext_{r.case.key}.json"
        js.write_text(r.case.scenario.to_json(indent=2) + "\n")
        written.append(js)
    jobs = figure_jobs(results)
    written += draw_all(jobs, out, progress)
    written.append(write_csv(results, out / "extended.csv"))
    written.append(write_report(results, out, wall=time.perf_counter() - t_start,
                                figure_stems=[j.stem for j in jobs]))
    summary = out / "summary.md"
    if summary.is_file():
        written.append(append_to_summary(summary, results))
    progress(f"extended -> {out / 'extended.md'}; total {time.perf_counter() - t_start:.1f} s "
             f"(simulations {sum(r.seconds for r in results):.2f} s)")
    return written
