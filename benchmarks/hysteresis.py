"""Cost and result of the exit hysteresis h on the dual adaptor (40 s, rtol 1e-6).

    python benchmarks/hysteresis.py [MODE]      (default: passive)

Prints, per h, the number of tube entries, the wall time, k(t_end) and max k.
"""
from __future__ import annotations

import sys
import time

from vibrissa import simulate
from vibrissa.scenario import Scenario


def main(mode: str = "passive") -> None:
    sc = Scenario.paper(mode, "dual")
    print(f"{mode} / dual, {sc.t_end:g} s, rtol 1e-6")
    print("| h (rad) | entries | wall (s) | k(t_end) | max k |")
    print("|---|---|---|---|---|")
    for h in (1e-6, 1e-7, 1e-8, 1e-10, 0.0):
        t0 = time.perf_counter()
        tr = simulate(sc, hysteresis=h)
        print(f"| {h:g} | {len(tr.entries)} | {time.perf_counter() - t0:.2f} | {tr.k[-1]:.7g} | {tr.k.max():.7g} |")


if __name__ == "__main__":
    main(*sys.argv[1:2])
