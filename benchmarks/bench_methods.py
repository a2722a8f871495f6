"""Radau IIA with 5 stages (``method="radau9"``) against 3 stages (``"radau5"``, the default).

    python benchmarks/bench_methods.py [--repeat 3] [--rtol 1e-6,1e-8] [--horizon 40]

For every paper mode x adaptor over the horizon, in one run of this script: for each
method and rtol (atol = 1e-3 rtol) the accepted steps, right-hand-side evaluations,
entries, the median wall time of --repeat runs, and the deviation from a tight run
(``"radau5"`` at rtol 1e-11, atol 1e-14) on a 401-point grid: max |phi - phi_ref| (rad)
and max |k - k_ref| / max |k_ref|. The last column is the time of radau5 over that
of radau9 at the same rtol: above 1, the 5-stage method is faster. A run that stops (the
step floor, below rtol 1e-11) is reported as such.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from vibrissa import Scenario, SimulationError, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import timed  # noqa: E402  (benchmarks/_timing.py)

MODES = ("passive", "exploratory", "foveal")
ADAPTORS = ("monotone", "decay", "dual")
METHODS = ("radau5", "radau9")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rtol", default="1e-6,1e-8")
    ap.add_argument("--horizon", type=float, default=40.0)
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--adaptors", default=",".join(ADAPTORS))
    a = ap.parse_args()
    rtols = [float(x) for x in a.rtol.split(",")]
    print(f"{a.horizon:g} s, atol = 1e-3 rtol, medians of {a.repeat}; reference: radau5 at rtol 1e-11, atol 1e-14")
    print("| case | rtol | method | steps | nfev | entries | max phi dev (rad) | max k dev | ms | "
          "radau5 / radau9 time |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for mode in a.modes.split(","):
        for adaptor in a.adaptors.split(","):
            sc = Scenario.paper(mode, adaptor).replace(t_end=a.horizon)
            t = np.linspace(0.0, sc.t_end, 401)
            ref = simulate(sc, t, rtol=1e-11, atol=1e-14, max_steps=10**9)
            for rtol in rtols:
                wall = {}
                for m in METHODS:
                    try:
                        sec, tr = timed(lambda: simulate(sc, t, rtol=rtol, atol=1e-3 * rtol, method=m,
                                                         max_steps=10**9), a.repeat)
                    except SimulationError as exc:  # e.g. the step floor below rtol 1e-11
                        print(f"| {mode} {adaptor} | {rtol:g} | {m} | stopped: {exc} | | | | | | |", flush=True)
                        wall[m] = float("nan")
                        continue
                    wall[m] = sec
                    dphi = np.abs(tr.phi - ref.phi).max()
                    dk = np.abs(tr.k - ref.k).max() / np.abs(ref.k).max()
                    ratio = f"{wall['radau5'] / sec:.2f}" if m == "radau9" else ""
                    print(f"| {mode} {adaptor} | {rtol:g} | {m} | {tr.stats['accepted']} | {tr.stats['nfev']} | "
                          f"{len(tr.entries)} | {dphi:.1e} | {dk:.1e} | {1e3 * sec:.1f} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
