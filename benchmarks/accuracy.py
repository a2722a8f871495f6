"""Accuracy at equal rtol: the extension and scipy Radau against a tight reference.

    python benchmarks/accuracy.py [MODE ADAPTOR T_END]     (default: exploratory monotone 10)

Both are compared on a 401-point grid with the independent scipy reference of
tests/reference.py at rtol 1e-10 (hysteresis 1e-10 rad on all sides); printed are the
max relative deviations of phi, k and M_u and the wall times, for rtol 1e-5, 1e-6, 1e-7
(atol = 1e-3 rtol).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import reference as R  # noqa: E402

from vibrissa import simulate  # noqa: E402
from vibrissa.scenario import Scenario  # noqa: E402


def main(argv: list[str]) -> None:
    mode, adaptor, t_end = (argv + ["exploratory", "monotone", "10"][len(argv):])[:3]
    sc = Scenario.paper(mode, adaptor).replace(t_end=float(t_end))
    t = np.linspace(0.0, sc.t_end, 401)
    ref = R.simulate_reference(sc, t, rtol=1e-10, atol=1e-13, hysteresis=1e-10, max_events=100000)

    def dev(a):
        return {n: float(np.abs(np.asarray(getattr(a, n)) - getattr(ref, n)).max()
                         / np.abs(getattr(ref, n)).max()) for n in ("phi", "k", "u")}

    print(f"{mode} / {adaptor}, {sc.t_end:g} s; deviations from scipy Radau at rtol 1e-10")
    print("| rtol | ext (ms) | ext phi | ext k | ext M_u | scipy (s) | scipy phi | scipy k | scipy M_u |")
    print("|---|---|---|---|---|---|---|---|---|")
    for rtol in (1e-5, 1e-6, 1e-7):
        t0 = time.perf_counter()
        sp = R.simulate_reference(sc, t, rtol=rtol, atol=rtol * 1e-3, hysteresis=1e-10,
                                  max_events=100000, exact_eval=False)
        ts = time.perf_counter() - t0
        t0 = time.perf_counter()
        ex = simulate(sc, t_eval=t, rtol=rtol, atol=rtol * 1e-3)
        te = time.perf_counter() - t0
        de, ds = dev(ex), dev(sp)
        print(f"| {rtol:g} | {te * 1e3:.1f} | {de['phi']:.1e} | {de['k']:.1e} | {de['u']:.1e} | "
              f"{ts:.2f} | {ds['phi']:.1e} | {ds['k']:.1e} | {ds['u']:.1e} |")


if __name__ == "__main__":
    main(sys.argv[1:])
