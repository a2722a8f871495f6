"""Accuracy of every paper case against a tight integration of the unreduced law.

    python benchmarks/dual_accuracy.py [--horizon 5] [--points 2001] [--unreduced] [--hysteresis H]
                                       [--method radau9]

For the nine paper cases (mode x adaptor) over the horizon: the extension at rtol 1e-6,
1e-8, 1e-10 (atol 1e-3 rtol, default hysteresis and sliding) against the extension at
rtol 1e-11 with hysteresis 0 and sliding off (the paper's law exactly, its oscillation
about the sliding offset resolved throughout), on a grid of --points times: max |k - k_ref| /
max |k_ref| and max |phi - phi_ref| (rad), and the entry counts of each run. (At rtol
1e-12 the foveal dual case used to stop with the step below its floor, at t = 0.38 s;
since a proposal below the floor is tried at the floor it finishes, with 609 entries
over 5 s against the reference's 610.) A run
that stops early is reported by its status; where the reference stops, the case is
compared on the horizon it reaches and the row says so.

--hysteresis H runs the compared integrations at the exit hysteresis H (rad) instead of
the default, --method M with the integration method M (the reference keeps the default). --unreduced adds the unreduced law's own spread at the default hysteresis: the largest k
deviation from the reference of `sliding="off"` runs at (rtol, atol) in UNREDUCED. It
bounds what any run at the default hysteresis can be expected to reach: touches at the
ends of sliding phases (s rising by less than the hysteresis between two zeros) are
exits and entries of the reference (h = 0) but not of these runs, and where they fall
decides the dwell clock's start.
"""
from __future__ import annotations

import argparse

import numpy as np

from vibrissa import Scenario, SimulationError, simulate

RTOLS = (1e-6, 1e-8, 1e-10)
UNREDUCED = ((1e-10, 1e-12), (1e-10, 1e-13), (1e-11, 1e-14))


def errors(tr, ref) -> tuple[float, float]:
    return (float(np.max(np.abs(tr.k - ref.k)) / max(np.max(np.abs(ref.k)), 1e-300)),
            float(np.max(np.abs(tr.phi - ref.phi))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=5.0)
    ap.add_argument("--points", type=int, default=2001)
    ap.add_argument("--modes", nargs="+", default=["passive", "exploratory", "foveal"])
    ap.add_argument("--adaptors", nargs="+", default=["monotone", "decay", "dual"])
    ap.add_argument("--hysteresis", type=float, default=None,
                    help="exit hysteresis of the compared runs, rad (default: the solver's)")
    ap.add_argument("--method", default=None, help="method of the compared runs (default: the solver's)")
    ap.add_argument("--unreduced", action="store_true",
                    help="add the spread of sliding-off runs at the default hysteresis (UNREDUCED)")
    a = ap.parse_args()
    t = np.linspace(0.0, a.horizon, a.points)
    hyst = {} if a.hysteresis is None else {"hysteresis": a.hysteresis}
    if a.method is not None:
        hyst["method"] = a.method
    cols = " | ".join(f"rtol {r:g}: k rel / phi (rad) / entries" for r in RTOLS)
    extra = " | unreduced at the default hysteresis: k rel" if a.unreduced else ""
    print(f"| mode | adaptor | {cols} | ref entries{extra} |")
    print("|---|---|" + "---|" * (len(RTOLS) + 1 + a.unreduced))
    for mode in a.modes:
        for adaptor in a.adaptors:
            sc = Scenario.paper(mode, adaptor, t_end=a.horizon)
            note, tt = "", t
            try:
                ref = simulate(sc, tt, rtol=1e-11, atol=1e-14, hysteresis=0.0, max_steps=10**9, sliding="off")
            except SimulationError as exc:
                # compared on the horizon the tight reference reaches
                T = np.floor(exc.t * 10) / 10
                note = f" (reference stopped: {exc.reason} at t = {exc.t:.4g} s; compared on [0, {T:g}] s)"
                sc = sc.replace(t_end=T)
                tt = t[t <= T]
                ref = simulate(sc, tt, rtol=1e-11, atol=1e-14, hysteresis=0.0, max_steps=10**9, sliding="off")
            cells = []
            for r in RTOLS:
                try:
                    tr = simulate(sc, tt, rtol=r, atol=r * 1e-3, max_steps=10**9, **hyst)
                except SimulationError as exc:
                    cells.append(f"stopped: {exc.reason}")
                    continue
                ek, ep = errors(tr, ref)
                cells.append(f"{ek:.1e} / {ep:.1e} / {len(tr.entries)}")
            cells.append(f"{len(ref.entries)}{note}")
            if a.unreduced:
                spread, stopped = [], ""
                for r, at in UNREDUCED:
                    try:
                        spread.append(errors(simulate(sc, tt, rtol=r, atol=at, max_steps=10**9, sliding="off"), ref)[0])
                    except SimulationError as exc:
                        stopped += f" (rtol {r:g}, atol {at:g} stopped: {exc.reason})"
                cells.append((f"{max(spread):.1e}" if spread else "n/a") + stopped)
            print(f"| {mode} | {adaptor} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
