"""Steps per period of a resolved harmonic oscillation, against rtol.

    python benchmarks/oscillation_steps.py [--periods 20] [--rtol 1e-4,1e-6,1e-8,1e-10]

The extension's Radau IIA integrator on its built-in test problem 'vdp' with mu = 0,
y1' = y2, y2' = -y1 (period 2 pi, amplitude 2, atol = 1e-3 rtol), over --periods
periods: accepted steps per period and the error at the end relative to the amplitude.
This is what any oscillation the integrator resolves costs, in particular the
two-exponent adaptor's bounces (half an oscillation about the sliding offset each,
docs/hybrid.md). The steps grow as rtol^(-1/4) (the embedded error estimate is
~ h^4), and the error with them.

Beside it, the fewest constant steps per period with which Radau IIA reaches the same
error at the end, from its stability function (the (s-1, s) Pade approximant of exp,
exact for this linear problem): s = 3 stages (order 5, this integrator's method) and
s = 5 (order 9). The steps are nearly constant on this problem, so the first column
checks the model against the runtime (the same where the runtime's error is the
method's); the second is what a higher-order method would need for the same error, each
of its steps solving a system 5/3 the size. The last two columns are the runtime's
5-stage method (``method="radau9"``) on the same problem: its steps per period and error.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from vibrissa import _core


def run(rtol: float, periods: int, stages: int = 3) -> tuple[int, float]:
    """(accepted steps, |y(T) - y(0)| / amplitude) over `periods` periods, Radau IIA with
    `stages` stages."""
    y0 = np.array([2.0, 0.0])
    t_end = periods * 2.0 * np.pi
    r = _core.test_problem("vdp", y0, t_end, np.array([t_end]), rtol, 1e-3 * rtol, 0.0, 10**8, stages=stages)
    if r["status"] != 0:
        raise RuntimeError(f"rtol {rtol:g}: status {r['status']}")
    y = np.frombuffer(r["y"], dtype=float)[-2:]
    return r["stats"]["accepted"], float(np.abs(y - y0).max() / 2.0)


def constant_steps(stages: int, err: float, periods: int) -> float:
    """Fewest steps per period (in halves) with which Radau IIA with `stages` stages
    reaches `err` (relative to the amplitude) after `periods` periods of y'' = -y."""
    k, j = stages - 1, stages
    f = math.factorial

    def coeffs(m: int) -> list[float]:   # of the Pade numerator (m = k) and denominator (m = j)
        return [f(k + j - i) * f(m) / (f(k + j) * f(i) * f(m - i)) for i in range(m + 1)]
    p, q = coeffs(k), coeffs(j)
    for n in np.arange(2.0, 100000.0, 0.5):
        z = 2j * np.pi / n
        r = sum(c * z**i for i, c in enumerate(p)) / sum(c * (-z)**i for i, c in enumerate(q))
        if abs(r ** (periods * n) - np.exp(z * periods * n)) <= err:
            return float(n)
    return math.inf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--periods", type=int, default=20)
    ap.add_argument("--rtol", default="1e-4,1e-6,1e-8,1e-10")
    a = ap.parse_args()
    print("| rtol | steps per period | error at the end | constant steps, 3 stages | "
          "constant steps, 5 stages | steps / 5-stage steps | radau9 steps per period | radau9 error |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rtol in (float(x) for x in a.rtol.split(",")):
        steps, err = run(rtol, a.periods)
        n3, n5 = constant_steps(3, err, a.periods), constant_steps(5, err, a.periods)
        per = steps / a.periods
        steps9, err9 = run(rtol, a.periods, stages=5)
        print(f"| {rtol:g} | {per:.1f} | {err:.2g} | {n3:g} | {n5:g} | {per / n5:.1f} | "
              f"{steps9 / a.periods:.2f} | {err9:.2g} |")


if __name__ == "__main__":
    main()
