"""Event counts, steps and time of the two-exponent adaptor against rtol, beside decay.

    python benchmarks/dual_convergence.py [--horizon 40] [--repeat 3] [--rtol 1e-6,1e-8,1e-10] [--atol A]
        [--sliding on|off|both] [--instructions] [--gamma G] [--plant P] [--modes M,...]

For each paper mode, the decay adaptor (9) and the two-exponent adaptor ('dual', tube
chart) over the horizon at each rtol (defaults for everything else): entries / exits /
decay starts, accepted steps, wall time (median of --repeat runs), k(t_end) relative to
the tightest rtol, and the ratio of dual to decay steps and time at the same rtol,
measured in the same run; with ``--sliding both`` also the dual adaptor with the slide
mode off, and the on/off ratios of its steps and time. ``--instructions`` replaces the wall
times by the machine instructions executed in the extension (valgrind's callgrind: exact,
independent of the load on a shared machine; ~50x slower to run), ``--gamma`` sets every
scenario's gamma, ``--plant`` its plant (e.g. ``elastic:2``), ``--modes`` the modes,
``--atol`` the absolute tolerance of every run (default: the solver's). The last column
counts the steps taken at the step floor above the tolerance (``stats['floor_steps']``,
docs/hybrid.md "Step control"); a run that stops is reported by its status.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import vibrissa

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import instructions  # noqa: E402  (benchmarks/_timing.py)

#: One run under callgrind (``--instructions``): mode, adaptor, horizon, rtol, sliding, gamma, plant.
INSTRUCTIONS = r'''
import sys, vibrissa
mode, adaptor, horizon, rtol, sliding, gamma, plant, atol = sys.argv[1:9]
sc = vibrissa.Scenario.paper(mode, adaptor, t_end=float(horizon), plant=plant)
if gamma != "paper":
    sc = sc.replace(gamma=float(gamma))
vibrissa.simulate(sc, rtol=float(rtol), atol=float(atol), max_steps=10**9, sliding=sliding)
'''


def run(sc, rtol, atol, repeat, sliding="on", count=False, gamma="paper", mode="", plant="rod"):
    """The run's trajectory and its median wall time (s), or with ``count`` its
    instructions in simulate_batch (callgrind; the trajectory from one plain run); a run
    that stops gives its SimulationError instead of the trajectory."""
    kw = dict(rtol=rtol, atol=atol, max_steps=10**9, sliding=sliding)
    try:
        if count:
            n = instructions(INSTRUCTIONS, [mode, sc.adaptor, repr(sc.t_end), repr(rtol), sliding, gamma, plant,
                                            repr(atol)],
                             f"{plant.replace(':', '')}.{mode}.{sc.adaptor}.{rtol:g}.{sliding}")
            return vibrissa.simulate(sc, **kw), float(n)
        times, tr = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            tr = vibrissa.simulate(sc, **kw)
            times.append(time.perf_counter() - t0)
        return tr, statistics.median(times)
    except vibrissa.SimulationError as exc:
        return exc, float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=40.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rtol", default="1e-6,1e-8,1e-10")
    ap.add_argument("--sliding", default="on", choices=("on", "off", "both"),
                    help="the dual adaptor's solver option sliding (off: the oscillation resolved "
                         "throughout; both: each, and the on/off ratios of steps and time)")
    ap.add_argument("--instructions", action="store_true",
                    help="count machine instructions in simulate_batch (callgrind, independent of the "
                         "machine's load) instead of timing")
    ap.add_argument("--gamma", default="paper", help="gamma of every scenario (default: the paper's)")
    ap.add_argument("--plant", default="rod", help="the plant of every scenario (rod, elastic:N, ...)")
    ap.add_argument("--modes", default="passive,exploratory,foveal")
    ap.add_argument("--atol", type=float, default=vibrissa.SolverOptions().atol,
                    help="absolute tolerance of every run (default: the solver's)")
    a = ap.parse_args()
    rtols = [float(r) for r in a.rtol.split(",")]
    slidings = ("on", "off") if a.sliding == "both" else (a.sliding,)
    rows = [("decay", "on")] + [("dual", sl) for sl in slidings]
    cost = "M instructions" if a.instructions else "ms"
    print(f"horizon {a.horizon:g} s, " + ("instructions in simulate_batch (callgrind)" if a.instructions
                                          else f"medians of {a.repeat}")
          + f"; hysteresis {vibrissa.SolverOptions().hysteresis:g} rad; gamma {a.gamma}; plant {a.plant}"
          + f"; atol {a.atol:g}")
    print(f"| mode | adaptor | sliding | rtol | entries/exits/decays | steps | {cost} | k rel. to tightest "
          "| dual/decay steps | dual/decay time | on/off steps | on/off time | floor steps |")
    print("|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mode in a.modes.split(","):
        res = {}
        for ad, sl in rows:
            sc = vibrissa.Scenario.paper(mode, ad, t_end=a.horizon, plant=a.plant)
            if a.gamma != "paper":
                sc = sc.replace(gamma=float(a.gamma))
            for r in rtols:
                res[ad, sl, r] = run(sc, r, a.atol, a.repeat, sl, a.instructions, a.gamma, mode, a.plant)
        ok = {key: tr for key, (tr, _) in res.items() if not isinstance(tr, vibrissa.SimulationError)}
        for ad, sl in rows:
            tight = ok.get((ad, sl, rtols[-1]))
            k_ref = tight.k[-1] if tight is not None else float("nan")
            for r in rtols:
                tr, wall = res[ad, sl, r]
                head = f"| {mode} | {ad} | {sl if ad == 'dual' else ''} | {r:g} | "
                if (ad, sl, r) not in ok:
                    print(head + f"stopped: {tr.reason} at t = {tr.t:.6g} s |" + " |" * 8, flush=True)
                    continue
                ratios = [" ", " ", " ", " "]
                if ad == "dual" and ("decay", "on", r) in ok:
                    d, w = res["decay", "on", r]
                    ratios[:2] = f"{tr.stats['accepted'] / d.stats['accepted']:.1f}", f"{wall / w:.1f}"
                    if sl == "on" and ("dual", "off", r) in ok:
                        o, wo = res["dual", "off", r]
                        ratios[2:] = f"{tr.stats['accepted'] / o.stats['accepted']:.2f}", f"{wall / wo:.2f}"
                print(head + f"{len(tr.entries)}/{len(tr.exits)}/{len(tr.decay_starts)} | {tr.stats['accepted']} | "
                      f"{(1e-6 if a.instructions else 1e3) * wall:.1f} | {abs(tr.k[-1] - k_ref) / k_ref:.1e} | "
                      f"{' | '.join(ratios)} | {tr.stats.get('floor_steps', 0)} |", flush=True)


if __name__ == "__main__":
    main()
