"""The exit hysteresis h of the dual adaptor: event counts at two tolerances, cost, k.

    python benchmarks/hysteresis.py [MODE] [--horizon 40]      (default: exploratory)

Per h: entries/exits at rtol 1e-6 and 1e-8 (the same numbers at both mean the events
are resolved, not decided by the integration error), accepted steps and wall time at
rtol 1e-6, and k(t_end) at both. The default h (vibrissa.SolverOptions().hysteresis)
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
    print("| h (rad) | entries/exits rtol 1e-6 | entries/exits rtol 1e-8 | steps (1e-6) | wall 1e-6 (s) "
          "| k(t_end) 1e-6 | k(t_end) 1e-8 |")
    print("|---|---|---|---:|---:|---|---|")
    for h in (1e-8, 1e-12, 1e-14, 1e-15, 1e-16, 0.0):
        t0 = time.perf_counter()
        a6 = simulate(sc, hysteresis=h, rtol=1e-6, max_steps=10**9)
        wall = time.perf_counter() - t0
        a8 = simulate(sc, hysteresis=h, rtol=1e-8, max_steps=10**9)
        print(f"| {h:g} | {len(a6.entries)}/{len(a6.exits)} | {len(a8.entries)}/{len(a8.exits)} | "
              f"{a6.stats['accepted']} | {wall:.2f} | {a6.k[-1]:.10g} | {a8.k[-1]:.10g} |", flush=True)


if __name__ == "__main__":
    main()
