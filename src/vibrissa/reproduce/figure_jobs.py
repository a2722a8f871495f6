"""Rendering the figures of the cases, and the scenario JSON next to each.

Every figure of a :class:`~vibrissa.reproduce.cases.Case` is one :class:`FigureJob`;
:func:`draw_all` renders the jobs on a process pool (matplotlib is single-threaded).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, NamedTuple, Sequence

from vibrissa import figures
from vibrissa.reproduce.run import CaseResult


class FigureJob(NamedTuple):
    """One figure to draw from a simulated case (see :class:`Case` for the layouts)."""

    result: CaseResult
    stem: str        # file name without extension, in the output folder
    layout: str
    caption: str


def figure_jobs(results: Sequence[CaseResult]) -> list[FigureJob]:
    """The figures of every case, in the order of the cases."""
    return [FigureJob(r, stem, layout, caption) for r in results for stem, layout, caption in r.case.figures]


def write_figureless_scenarios(results: Sequence[CaseResult], out: Path) -> list[Path]:
    """``case_<key>.json``: the scenario of each case that has no figure (a figure's
    scenario is saved under the figure's stem)."""
    written = []
    for r in results:
        if not r.case.figures:
            js = out / f"case_{r.case.key}.json"
            js.write_text(r.case.scenario.to_json(indent=2) + "\n")
            written.append(js)
    return written


def draw(job: FigureJob, out: Path) -> list[Path]:
    """Render one figure (PNG + PDF) and save its scenario as ``<stem>.json``."""
    res, stem, layout, caption = job
    traj, sc, m = res.traj, res.case.scenario, res.metrics
    D = {"phi": m["gust_phi"], "e": m["gust_e"], "k": m["gust_k"], "u": m["gust_u"]}
    if layout in ("pair_phi", "pair_e"):
        fig = figures.fig_pair(traj, sc, layout.split("_")[1], D, caption)
    elif layout == "torque":
        fig = figures.fig_torque(traj, sc, D, caption)
    elif layout in ("case_phi", "case_e"):
        fig = figures.fig_case(traj, sc, layout.split("_")[1], D, caption)
    elif layout == "over_bound":
        fig = figures.fig_over_bound(traj, sc, D, caption)
    else:
        raise ValueError(f"unknown figure layout {layout!r}")
    paths = figures.save(fig, out, stem)
    js = out / f"{stem}.json"
    js.write_text(sc.to_json(indent=2) + "\n")
    return paths + [js]


def _timed_draw(job: FigureJob, out: Path) -> tuple[str, list[Path], float]:
    """:func:`draw` in a worker: the stem, the written paths and the wall time (s)."""
    t0 = time.perf_counter()
    return job.stem, draw(job, out), time.perf_counter() - t0


def _worker_init() -> None:
    """A pool worker draws off-screen: the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")


def check_not_bootstrapping(caller: str) -> None:
    """Refuse to run in a process that multiprocessing is still starting: the figure
    pool's spawned workers import the calling script again, and a script that calls
    ``caller`` at its top level (no ``if __name__ == "__main__":``) would re-run every
    case in each worker before failing."""
    import multiprocessing

    # the flag multiprocessing's own spawn check reads while a child imports the main module
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise RuntimeError(f"{caller} was called while a worker process was starting: its figures are drawn in "
                           "spawned processes, which import the calling script again; call it under "
                           "'if __name__ == \"__main__\":'")


def draw_all(jobs: Sequence[Any], out: Path, progress: Callable[[str], None], *,
             timed: Callable[[Any, Path], tuple[str, list[Path], float]] | None = None,
             label: str = "figure") -> list[Path]:
    """Render the figures, on a process pool of the machine's cores (matplotlib is
    single-threaded); the figure files do not depend on the order. ``timed(job, out)``
    (a module-level function: it is sent to the workers) draws one and returns (stem,
    paths, seconds); by default :func:`draw` of a :class:`FigureJob`. ``progress``
    receives one line per figure, naming it a ``label``. An interrupt or a failed
    figure cancels the queued ones."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    from vibrissa.options import default_workers

    timed = timed or _timed_draw
    jobs = list(jobs)
    written: list[Path] = []
    workers = min(default_workers(), len(jobs))
    if workers <= 1:
        for k, job in enumerate(jobs, 1):
            stem, paths, dt = timed(job, out)
            written += paths
            progress(f"[{k}/{len(jobs)}] {label} {stem} done in {dt:.2f} s")
        return written
    pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_worker_init)
    try:
        futures = [pool.submit(timed, job, out) for job in jobs]
        for k, fut in enumerate(as_completed(futures), 1):
            stem, paths, dt = fut.result()
            written += paths
            progress(f"[{k}/{len(jobs)}] {label} {stem} done in {dt:.2f} s")
    except BaseException:
        # the ones being drawn finish; every file is renamed into place only when complete
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return written
