"""The two-exponent law near the tube boundary: the bounce sequence at the onset of
sliding, and (optionally) the agreement with the scipy reference in tube coordinates.

    python benchmarks/dual_dynamics.py [--mode exploratory] [--horizon 0.1] [--start 0]
                                       [--rows 24] [--reference]

Prints a dual case's alternation of inside/outside intervals (ms) from the first event
at or after --start (rtol 1e-8), the event counts on [0, horizon] at rtol 1e-6, 1e-8,
1e-10, and with --reference the reference's counts and max |k - k_ref| / max k_ref at
each rtol (reference at rtol 1e-8; ~30 s per 0.1 s of horizon).

The onset of sliding in the exploratory case (the defaults) is a bounce sequence; so is
the end of a short sliding excursion, e.g. ``--mode foveal --start 0.0976 --horizon
0.104``: the oscillation about the sliding offset, not yet decayed, meets the falling
offset.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import vibrissa


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="exploratory")
    ap.add_argument("--horizon", type=float, default=0.1)
    ap.add_argument("--start", type=float, default=0.0)
    ap.add_argument("--rows", type=int, default=24)
    ap.add_argument("--reference", action="store_true")
    a = ap.parse_args()
    sc = vibrissa.Scenario.paper(a.mode, "dual", t_end=a.horizon)
    tr = vibrissa.simulate(sc, rtol=1e-8)
    ev = sorted([(t, "in ") for t in tr.entries] + [(t, "out") for t in tr.exits]) + [(a.horizon, "end")]
    ev = [e for e in ev if e[0] >= a.start]
    print("interval  starts at (s)  lasts (ms)")
    for (t0, kind), (t1, _) in list(zip(ev, ev[1:]))[:a.rows]:
        print(f"{kind}       {t0:.7f}      {1e3 * (t1 - t0):.4f}")
    t = np.linspace(0.0, a.horizon, 201)
    ref = None
    if a.reference:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        import reference as R
        ref = R.simulate_reference(sc, t, rtol=1e-8, atol=1e-11, max_events=100000,
                                   hysteresis=vibrissa.SolverOptions().hysteresis)
    for rtol in (1e-6, 1e-8, 1e-10):
        r = vibrissa.simulate(sc, t, rtol=rtol, atol=rtol * 1e-3)
        line = f"rtol {rtol:g}: entries/exits {len(r.entries)}/{len(r.exits)}"
        if ref is not None:
            line += (f"; reference {len(ref.entries)}/{len(ref.exits)}, "
                     f"max|k - k_ref|/max k_ref {np.abs(r.k - ref.k).max() / np.abs(ref.k).max():.1e}")
        print(line)


if __name__ == "__main__":
    main()
