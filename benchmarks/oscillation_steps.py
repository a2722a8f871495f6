"""Steps per period of a resolved harmonic oscillation, against rtol.

    python benchmarks/oscillation_steps.py [--periods 20] [--rtol 1e-4,1e-6,1e-8,1e-10]

The extension's Radau IIA integrator on its built-in test problem 'vdp' with mu = 0,
y1' = y2, y2' = -y1 (period 2 pi, amplitude 2, atol = 1e-3 rtol), over --periods
periods: accepted steps per period and the error at the end relative to the amplitude.
This is what any oscillation the integrator resolves costs, in particular the
two-exponent adaptor's bounces (half an oscillation about the sliding offset each,
docs/hybrid.md). The steps grow as rtol^(-1/4), the order of the embedded error
estimate (local error ~ h^4), not of the fifth-order solution.
"""
from __future__ import annotations

import argparse

import numpy as np

from vibrissa import _core


def run(rtol: float, periods: int) -> tuple[int, float]:
    """(accepted steps, |y(T) - y(0)| / amplitude) over `periods` periods."""
    y0 = np.array([2.0, 0.0])
    t_end = periods * 2.0 * np.pi
    r = _core.test_problem("vdp", y0, t_end, np.array([t_end]), rtol, 1e-3 * rtol, 0.0, 10**8)
    if r["status"] != 0:
        raise RuntimeError(f"rtol {rtol:g}: status {r['status']}")
    y = np.frombuffer(r["y"], dtype=float)[-2:]
    return r["stats"]["accepted"], float(np.abs(y - y0).max() / 2.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--periods", type=int, default=20)
    ap.add_argument("--rtol", default="1e-4,1e-6,1e-8,1e-10")
    a = ap.parse_args()
    print("| rtol | steps per period | error at the end / rtol |")
    print("|---:|---:|---:|")
    for rtol in (float(x) for x in a.rtol.split(",")):
        steps, err = run(rtol, a.periods)
        print(f"| {rtol:g} | {steps / a.periods:.1f} | {err / rtol:.2g} |")


if __name__ == "__main__":
    main()
