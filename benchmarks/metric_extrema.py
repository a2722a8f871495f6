"""The max metrics (k_max, e_max, u_max) against the tolerance, and what the run metrics cost.

    python benchmarks/metric_extrema.py [--repeat 3]

1. Convergence: the foveal decay case (t_d = 0.3 s, gust at 1 s, width 0.1 s, 2.6 s,
   transient 1 s) at rtol 1e-6 ... 1e-10 with both methods (atol = 1e-3 rtol), each max
   metric's deviation relative to a tight run (radau5, rtol 1e-11, atol 1e-14). The
   metrics refine a maximum between the samples on the dense output (csrc/metrics.c,
   MET_PEAK_ITERS), so the deviation falls with rtol rather than with the step size.
2. Detectability: the paper's cases over 40 s (gust at 20 s), the largest deviation over
   the gust_* metrics relative to a tight run, with both methods at rtol 1e-6 and 1e-8.
   The windows' ranges are refined the same way and their ends sampled.
3. Cost: for the nine paper cases over 40 s, the median wall time of ``simulate(...,
   metrics=True)`` over that of ``simulate(...)`` (the same integration, no metrics
   observer), both in this run.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vibrissa import Scenario, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import timed  # noqa: E402  (benchmarks/_timing.py)

EXTREMA = ("k_max", "e_max", "u_max")


def convergence() -> None:
    sc = Scenario.paper("foveal", "decay", t_d=0.3, t_end=2.6, gust_time=1.0, gust_width=0.1)
    ref = simulate(sc, metrics=True, transient=1.0, rtol=1e-11, atol=1e-14).metrics
    print("deviation from radau5 at rtol 1e-11, relative")
    print("| method | rtol | " + " | ".join(EXTREMA) + " |")
    print("|---|---:|" + "---:|" * len(EXTREMA))
    for method in ("radau5", "radau9"):
        for rtol in (1e-6, 1e-8, 1e-10):
            got = simulate(sc, metrics=True, transient=1.0, rtol=rtol, atol=1e-3 * rtol, method=method).metrics
            cells = " | ".join(f"{abs(got[m] - ref[m]) / abs(ref[m]):.1e}" for m in EXTREMA)
            print(f"| {method} | {rtol:g} | {cells} |", flush=True)


def detectability() -> None:
    print("\nlargest deviation of the gust detectabilities (gust_*) from radau5 at rtol 1e-11, relative")
    print("| case | radau5 1e-6 | radau5 1e-8 | radau9 1e-6 | radau9 1e-8 |")
    print("|---|---:|---:|---:|---:|")
    for mode, adaptor in (("exploratory", "decay"), ("foveal", "monotone"), ("passive", "dual"), ("foveal", "dual")):
        sc = Scenario.paper(mode, adaptor)
        ref = simulate(sc, metrics=True, rtol=1e-11, atol=1e-14).metrics
        names = [m for m in ref if m.startswith("gust_")]
        cells = []
        for method in ("radau5", "radau9"):
            for rtol in (1e-6, 1e-8):
                got = simulate(sc, metrics=True, rtol=rtol, atol=1e-3 * rtol, method=method).metrics
                cells.append(max(abs(got[m] - ref[m]) / abs(ref[m]) for m in names))
        print(f"| {mode} {adaptor} | " + " | ".join(f"{c:.1e}" for c in cells) + " |", flush=True)


def cost(repeat: int) -> None:
    print(f"\n40 s, medians of {repeat}: time with the metrics observer / without")
    print("| case | without (ms) | with (ms) | ratio |")
    print("|---|---:|---:|---:|")
    for mode in ("passive", "exploratory", "foveal"):
        for adaptor in ("monotone", "decay", "dual"):
            sc = Scenario.paper(mode, adaptor)
            plain, _ = timed(lambda: simulate(sc), repeat)
            with_metrics, _ = timed(lambda: simulate(sc, metrics=True), repeat)
            print(f"| {mode} {adaptor} | {1e3 * plain:.1f} | {1e3 * with_metrics:.1f} | "
                  f"{with_metrics / plain:.3f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    convergence()
    detectability()
    cost(a.repeat)


if __name__ == "__main__":
    main()
