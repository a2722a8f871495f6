"""``vibrissa reproduce``: the paper's results from the model, into one folder.

Every simulation of Sections V and VI runs through the compiled extension
(:func:`vibrissa.simulate`); the folder then holds

- ``analysis.json`` / ``analysis.txt``: the normal-form report of the plant;
- Fig. 10 and Figs. 11-20 in the paper's layout, and one figure per Section-VI noise
  case (PNG at 300 dpi and PDF), each with its scenario as JSON under the same stem
  (``vibrissa simulate --scenario FILE`` re-runs it);
- ``summary.md`` / ``summary.csv``: the modelling decisions, the metrics of every case
  (``docs/metrics.md``), and the paper's qualitative claims, each with the number from
  the simulation that decides whether it reproduces.

With ``extended=True`` (``vibrissa reproduce --extended``) the elastic vibrissa of 2 and
3 segments runs next to the rod in the paper's modes as well
(:mod:`~vibrissa.reproduce.extended`: figures ``ext_*``, ``extended.md`` /
``extended.csv``, and their metrics table appended to ``summary.md``); without it the
reproduction is what it always was.

The steps, one module each:

- :mod:`~vibrissa.reproduce.cases`: the case table, the Section-VI noise, the output grid;
- :mod:`~vibrissa.reproduce.run`: simulating the cases, their metrics
  (:func:`case_metrics`) and derived numbers (:func:`case_extras`);
- :mod:`~vibrissa.reproduce.claims`: the paper's claims, one function each, in a table;
- :mod:`~vibrissa.reproduce.figure_jobs`: rendering the figures on a process pool;
- :mod:`~vibrissa.reproduce.report`: the analysis report, ``summary.csv``, ``summary.md``;
- :mod:`~vibrissa.reproduce.extended`: the elastic plants next to the rod (``--extended``).
"""
from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Callable

from vibrissa import figures
from vibrissa._files import output_folder
from vibrissa.reproduce.cases import (HORIZON, MIN_RATE, QUICK_HORIZON, SAMPLES_PER_PERIOD, Case, cases,
                                      in_bound_noise, over_bound_noise, sample_rate, sample_times)
from vibrissa.reproduce.claims import CLAIMS, NOISE_COST, WORKS_INSIDE, Claim, ClaimCheck, Verdict, paper_claims
from vibrissa.reproduce.figure_jobs import check_not_bootstrapping, draw_all, figure_jobs, write_figureless_scenarios
from vibrissa.reproduce.report import write_analysis, write_csv, write_summary
from vibrissa.reproduce.run import (CaseResult, case_extras, case_metrics, decay_intervals, k_tolerance,
                                    run_cases, simulation_defaults)
from vibrissa.scenario import Scenario

_log = logging.getLogger(__name__)

__all__ = [
    "reproduce", "reproduce_extended",
    "Case", "cases", "HORIZON", "QUICK_HORIZON", "SAMPLES_PER_PERIOD", "MIN_RATE", "sample_rate",
    "sample_times", "in_bound_noise", "over_bound_noise",
    "CaseResult", "run_cases", "case_metrics", "case_extras", "decay_intervals", "k_tolerance",
    "simulation_defaults",
    "CLAIMS", "Claim", "ClaimCheck", "Verdict", "paper_claims", "WORKS_INSIDE", "NOISE_COST",
]


def reproduce(out: Path, *, quick: bool = False, simulator: Callable | None = None,
              progress: Callable[[str], None] | None = None, extended: bool = False) -> list[Path]:
    """Run every case, write the figures, their scenarios and the summary into ``out``.

    The figures are drawn in spawned processes, which import the calling script again:
    in a script, call it under ``if __name__ == "__main__":`` (elsewhere it refuses).

    Parameters
    ----------
    out : Path
        The output folder (created if missing).
    quick : bool
        Shorten the horizon to ``QUICK_HORIZON`` (s) instead of ``HORIZON`` (all cases,
        all figures).
    simulator : callable, optional
        Replaces :func:`vibrissa.simulate` (same signature), called per case; by default
        all cases run in one batch.
    progress : callable, optional
        Receives one line per step (default: INFO messages of the ``vibrissa.reproduce``
        logger).
    extended : bool
        Afterwards, also run :func:`reproduce_extended` (rod, elastic:2, elastic:3 in the
        paper's modes) on the same horizon.

    Returns
    -------
    list of Path
        The written files.
    """
    check_not_bootstrapping("vibrissa.reproduce()")
    progress = progress or _log.info
    t_start = time.perf_counter()
    out = output_folder(out, "reproduce output folder")
    for stale in ("summary.md", "summary.csv"):  # an earlier run's, until this run's is written
        (out / stale).unlink(missing_ok=True)
    selected = cases(quick)
    base = Scenario.paper("passive", t_end=QUICK_HORIZON if quick else HORIZON)
    written = write_analysis(base, out)
    progress(f"analysis report -> {written[1]}")
    written += figures.fig10_excitation(base, out)
    (out / "fig10_excitation.json").write_text(base.to_json(indent=2) + "\n")
    written.append(out / "fig10_excitation.json")

    results = run_cases(selected, simulator=simulator, progress=progress)
    written += write_figureless_scenarios(results, out)
    # the numbers first: an interrupt or a failed figure does not lose them
    claims = paper_claims({r.case.key: r for r in results})
    written.append(write_csv(results, out / "summary.csv"))
    written.append(write_summary(results, claims, out, sim_defaults=simulation_defaults(),
                                 wall=time.perf_counter() - t_start))
    progress(f"summary -> {out / 'summary.md'} ({sum(1 for c in claims if c.reproduced)}/{len(claims)} "
             f"claims reproduce)")
    written += draw_all(figure_jobs(results), out, progress)
    progress(f"figures done; total {time.perf_counter() - t_start:.1f} s")
    if extended:
        written += reproduce_extended(out, t_end=QUICK_HORIZON if quick else HORIZON, progress=progress)
    return written


def reproduce_extended(out: Path, *, t_end: float = HORIZON,
                       progress: Callable[[str], None] | None = None) -> list[Path]:
    """The elastic vibrissa next to the rod (:func:`vibrissa.reproduce.extended.reproduce_extended`:
    figures ``ext_*``, ``extended.md`` / ``extended.csv``) into ``out``, horizon ``t_end`` (s)."""
    from vibrissa.reproduce import extended

    return extended.reproduce_extended(out, t_end=t_end, progress=progress)
