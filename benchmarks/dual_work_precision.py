"""Work against precision of the two-exponent adaptor: the default method and the earlier one.

    python benchmarks/dual_work_precision.py [--mode foveal] [--horizon 40] [--repeat 3]

The paper's dual case of the mode over the horizon, against the unreduced law integrated
tightly (hysteresis 0, ``sliding="off"``, rtol 1e-11, atol 1e-14), on a grid of 4001
times: max |k - k_ref| / max |k_ref|, |k(t_end) - k_ref(t_end)| / |k_ref(t_end)|,
max |phi - phi_ref| (rad), entries, accepted steps and the wall time (median of
--repeat runs, all in one run of this script), for

- the default method (tube and slide charts, default hysteresis) at rtol 1e-3 ... 1e-7,
- the earlier method (``coordinates="physical"``, hysteresis 1e-10 rad) at rtol 1e-5 ...
  1e-8,

each with atol = 1e-3 rtol. The last column gives, for each earlier row, its time over
that of the cheapest default row at least as accurate in max k: above 1, the default
method reaches that accuracy faster.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from vibrissa import Scenario, SimulationError, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _methods import EARLIER  # noqa: E402  (benchmarks/_methods.py)

DEFAULT_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
EARLIER_RTOLS = (1e-5, 1e-6, 1e-7, 1e-8)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="foveal")
    ap.add_argument("--horizon", type=float, default=40.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    sc = Scenario.paper(a.mode, "dual").replace(t_end=a.horizon)
    t = np.linspace(0.0, sc.t_end, 4001)
    ref = simulate(sc, t, rtol=1e-11, atol=1e-14, hysteresis=0.0, sliding="off", max_steps=10**9)
    print(f"{a.mode} dual, {a.horizon:g} s; reference: the unreduced law, h = 0, rtol 1e-11 "
          f"({len(ref.entries)} entries; {ref.message}); medians of {a.repeat}")
    print("| method | rtol | max k dev | k(t_end) dev | max phi dev (rad) | entries | steps | ms | "
          "earlier / default time at this max k dev |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    rows = []
    for method, rtols, extra in (("default", DEFAULT_RTOLS, {}), ("earlier", EARLIER_RTOLS, EARLIER)):
        for r in rtols:
            times, tr = [], None
            try:
                for _ in range(a.repeat):
                    t0 = time.perf_counter()
                    tr = simulate(sc, t, rtol=r, atol=1e-3 * r, max_steps=10**9, **extra)
                    times.append(time.perf_counter() - t0)
            except SimulationError as exc:
                print(f"| {method} | {r:g} | stopped: {exc.reason} at t = {exc.t:.6g} s | | | | | | |")
                continue
            ek = float(np.max(np.abs(tr.k - ref.k)) / np.max(np.abs(ref.k)))
            ekT = float(abs(tr.k[-1] - ref.k[-1]) / abs(ref.k[-1]))
            ep = float(np.max(np.abs(tr.phi - ref.phi)))
            rows.append((method, r, ek, ekT, ep, len(tr.entries), tr.stats["accepted"],
                         statistics.median(times)))
    for method, r, ek, ekT, ep, ent, steps, wall in rows:
        ratio = ""
        if method == "earlier":
            better = [w for m, _, e, _, _, _, _, w in rows if m == "default" and e <= ek]
            ratio = f"{wall / min(better):.2f}" if better else "none as accurate"
        print(f"| {method} | {r:g} | {ek:.1e} | {ekT:.1e} | {ep:.1e} | {ent} | {steps} | "
              f"{wall * 1e3:.1f} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
