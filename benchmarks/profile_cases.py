"""Timing and step counts of the nine paper cases (modes x adaptors), best of N runs.

    python benchmarks/profile_cases.py [N] [--json out.json]

Prints, per case, the best wall time of simulate(), the integrator statistics and a few
results (k at the end, max |u|, entry count) so that changes to the integrator can be
checked for both speed and agreement.
"""
import json
import sys
import time

import numpy as np

from vibrissa import simulate
from vibrissa.scenario import Scenario

MODES = ("passive", "exploratory", "foveal")
ADAPTORS = ("monotone", "decay", "dual")


def main():
    args = sys.argv[1:]
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i:i + 2]
    reps = int(args[0]) if args else 5
    only = args[1:] if len(args) > 1 else None
    rows = {}
    for mode in MODES:
        for ad in ADAPTORS:
            if only and f"{mode}/{ad}" not in only:
                continue
            s = Scenario.paper(mode, ad)
            best = np.inf
            for _ in range(reps):
                t0 = time.perf_counter()
                r = simulate(s)
                best = min(best, time.perf_counter() - t0)
            st = r.stats
            row = dict(ms=best * 1e3, acc=st["accepted"], rej=st["rejected"],
                       nfail=st["newton_failures"], nfev=st["nfev"], njev=st["njev"],
                       nlu=st["nlu"], entries=st["entries"], exits=st["exits"],
                       k_end=float(r.k[-1]), umax=float(np.max(np.abs(r.u))))
            rows[f"{mode}/{ad}"] = row
            print(f"{mode:12s} {ad:9s} {row['ms']:8.1f} ms  acc {row['acc']:7d} rej {row['rej']:7d} "
                  f"nfail {row['nfail']:7d} nfev {row['nfev']:8d} njev {row['njev']:6d} "
                  f"nlu {row['nlu']:7d} ent {row['entries']:5d} k_end {row['k_end']:.10g} "
                  f"umax {row['umax']:.8g}", flush=True)
    if out:
        with open(out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
