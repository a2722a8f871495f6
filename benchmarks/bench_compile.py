"""Run-time build of plants that are not shipped: generate + compile + load, then cached.

    python benchmarks/bench_compile.py

Into a fresh temporary cache ($VIBRISSA_CACHE): the one-link user plant of the example in
vibrissa.plants (a rod on a base spring) and elastic:4 (not shipped; 9 states): the time of
the first vibrissa.compile (generation + C compiler + import), of a second one in a fresh
process state (cache hit: import only), and of a 2-s dual run, against the rod's 2-s run.
"""
from __future__ import annotations

import os
import tempfile
import time

os.environ["VIBRISSA_CACHE"] = tempfile.mkdtemp(prefix="vibrissa-bench-")

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from vibrissa import Scenario, plants, runtime_build, simulate  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from user_plants import spring_rod  # noqa: E402  (tests/user_plants.py: the example's plant)


def sprung_rod() -> plants.Plant:
    return spring_rod("sprung_rod_bench").with_defaults(k_base=2e-3)


def main() -> None:
    t0 = time.perf_counter()
    simulate(Scenario.paper("exploratory", "dual", t_end=2.0))
    t_rod = time.perf_counter() - t0
    print(f"cache {os.environ['VIBRISSA_CACHE']}; rod 2-s dual run {t_rod:.2f} s")
    print("| plant | states | first compile (s) | cached load (s) | 2-s dual run (s) | run / rod |")
    print("|---|---:|---:|---:|---:|---:|")
    for p in (sprung_rod(), plants.elastic(4)):
        t0 = time.perf_counter()
        mod = plants.compile(p)
        first = time.perf_counter() - t0
        runtime_build._LOADED.clear()
        t0 = time.perf_counter()
        plants.compile(p)
        again = time.perf_counter() - t0
        t0 = time.perf_counter()
        simulate(Scenario.paper("exploratory", "dual", plant=p.name, t_end=2.0))
        run = time.perf_counter() - t0
        print(f"| {p.name} | {mod.NX} | {first:.1f} | {again:.2f} | {run:.2f} | {run / t_rod:.2f} |", flush=True)


if __name__ == "__main__":
    main()
