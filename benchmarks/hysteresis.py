"""The exit hysteresis h of the dual adaptor: event counts at two tolerances, cost, k.

    python benchmarks/hysteresis.py [MODE] [--horizon 40]      (default: exploratory)

Per h: entries/exits at rtol 1e-6, 1e-8 and 1e-10 (the same numbers at all mean the
events are resolved, not decided by the integration error), accepted steps and wall
time at rtol 1e-6, and k(t_end) at each. The default h (vibrissa.SolverOptions().hysteresis)
is the smallest h with equal counts in the paper's cases (docs/hybrid.md).
"""
from __future__ import annotations

import argparse
import time

from vibrissa import SolverOptions, simulate
from vibrissa.scenario import Scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", nargs="?", default="exploratory")
    ap.add_argument("--horizon", type=float, default=40.0)
    a = ap.parse_args()
    sc = Scenario.paper(a.mode, "dual", t_end=a.horizon)
    print(f"{a.mode} / dual, {sc.t_end:g} s; default h = {SolverOptions().hysteresis:g} rad")
    rtols = (1e-6, 1e-8, 1e-10)
    print("| h (rad) | entries/exits at rtol " + " / ".join(f"{r:g}" for r in rtols)
          + " | steps (1e-6) | wall 1e-6 (s) | k(t_end) at " + " / ".join(f"{r:g}" for r in rtols) + " |")
    print("|---|---|---:|---:|---|")
    for h in (1e-12, 1e-13, 1e-14, 1e-15, 1e-16, 0.0):
        runs, wall = [], 0.0
        for rtol in rtols:
            t0 = time.perf_counter()
            runs.append(simulate(sc, hysteresis=h, rtol=rtol, max_steps=10**9))
            wall = wall or time.perf_counter() - t0
        print(f"| {h:g} | " + " / ".join(f"{len(r.entries)}/{len(r.exits)}" for r in runs)
              + f" | {runs[0].stats['accepted']} | {wall:.2f} | "
              + " / ".join(f"{r.k[-1]:.10g}" for r in runs) + " |", flush=True)


if __name__ == "__main__":
    main()
