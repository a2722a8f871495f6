"""Steps below rtol 1e-10: the rounding of the stage times against the tolerance.

    python benchmarks/time_resolution.py

Two measurements, both methods in one run (step counts: exact, machine-independent):

1. Prothero-Robinson, y' = mu (y - sin t) + cos t, mu = -1e3, 10 s from t0 = 0, 1000 and
   1e5, rtol = atol in 1e-10 ... 1e-13: accepted steps. The problem does not change with
   t0; only the rounding of the stage times t0 + c_i h (eps |t| / 2) does.
2. The paper's exploratory monotone case over 40 s at rtol 1e-12 (atol 1e-15): accepted
   steps in the first and the last 2 s; the solution is periodic-like, so a step density
   growing with t is the time's rounding, eps |t| / 2 x |phi''| in phi'.
"""
from __future__ import annotations

import numpy as np

from vibrissa import Scenario, _core, simulate

METHODS = (("radau5", 3), ("radau9", 5))


def main() -> None:
    rtols = (1e-10, 1e-11, 1e-12, 1e-13)
    print("Prothero-Robinson, mu = -1e3, 10 s: accepted steps")
    print("| method | t0 | " + " | ".join(f"rtol {r:g}" for r in rtols) + " |")
    print("|---|---:|" + "---:|" * len(rtols))
    for name, stages in METHODS:
        for t0 in (0.0, 1000.0, 1e5):
            cells = []
            for r in rtols:
                rec = _core.test_problem("prothero", np.array([np.sin(t0)]), t0 + 10.0, None, r, r, -1e3,
                                         10**8, t0=t0, stages=stages)
                cells.append(str(rec["stats"]["accepted"]) if rec["status"] == 0 else f"status {rec['status']}")
            print(f"| {name} | {t0:g} | " + " | ".join(cells) + " |")
    sc = Scenario.paper("exploratory", "monotone").replace(t_end=40.0)
    print("\nexploratory monotone, 40 s, rtol 1e-12, atol 1e-15: accepted steps")
    print("| method | all | t < 2 s | t > 38 s |")
    print("|---|---:|---:|---:|")
    for name, _ in METHODS:
        t = np.asarray(simulate(sc, rtol=1e-12, atol=1e-15, method=name, max_steps=10**9).t)
        print(f"| {name} | {len(t) - 1} | {int((t[1:] < 2.0).sum())} | {int((t[1:] > 38.0).sum())} |")


if __name__ == "__main__":
    main()
