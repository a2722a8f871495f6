"""The two-exponent law near the tube boundary: the bounce sequence at the onset of
sliding, and (optionally) the agreement with the scipy reference in tube coordinates.

    python benchmarks/dual_dynamics.py [--horizon 0.1] [--reference]

Prints the exploratory dual case's alternation of inside/outside intervals (ms) from
t = 0 (rtol 1e-8), the event counts at rtol 1e-6, 1e-8, 1e-10, and with --reference the
reference's counts and max |k - k_ref| / max k_ref at each rtol (reference at rtol 1e-8;
~30 s per 0.1 s of horizon).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import vibrissa


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=0.1)
    ap.add_argument("--reference", action="store_true")
    a = ap.parse_args()
    sc = vibrissa.Scenario.paper("exploratory", "dual", t_end=a.horizon)
    tr = vibrissa.simulate(sc, rtol=1e-8)
    ev = sorted([(t, "in ") for t in tr.entries] + [(t, "out") for t in tr.exits]) + [(a.horizon, "end")]
    print("interval  starts at (s)  lasts (ms)")
    for (t0, kind), (t1, _) in list(zip(ev, ev[1:]))[:24]:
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
