"""Where the two-exponent adaptor's steps go: a budget by regime, against the decay adaptor.

    python benchmarks/dual_step_budget.py [--modes exploratory foveal passive] [--t-end 40] [--rtol 1e-6]
                                          [--method radau9]

For each paper mode, the accepted steps of the 40-s dual run are classified twice.

By the interval of the hybrid solution that holds the step's end (first table):

* inside the tube;
* a bounce: an excursion outside shorter than BOUNCE_MAX (the outward half-oscillations
  about the sliding offset of a bounce sequence, each one exit and one entry);
* a sliding excursion: longer (one exit, the oscillation about the offset decaying, the
  quasi-steady sliding, one entry).

Printed per class: intervals, steps, steps per interval, and the ramp steps: steps
shorter than RAMP times the longest step of their interval (between two consecutive
entries or exits). In a bounce they are the geometric growth of the step after the exit
and its shrinking before the entry, where the square-root law is not smooth (an error ~
h^(3/2) at s = 0); inside, the growth from the short step the entry was approached with.
The inside and bounce steps are what an integration that resolves the law's events needs
even if the sliding excursions cost nothing: the last row is that floor as a ratio to the
decay adaptor's steps.

By the state at the step's end (second table):

* inside the tube (|e| < lam);
* excursion: outside with s = |e| - lam >= 1e-5 rad;
* quasi-steady sliding: 0 < s < 1e-5 rad and the law's rate gamma sqrt(s) within 1e-3
  of the equivalent gain rate kdot_eq (vibrissa.model.sliding): the solution sits at its
  offset s* = (kdot_eq / gamma)^2;
* transient: 0 < s < 1e-5 rad, farther from kdot_eq (the bounce sequences at the onset
  of sliding and the decay of the oscillation about s*).

Printed per class: steps, time covered, median step. The quasi-steady share bounds what
a reduced sliding model entered at the quasi-steady state could save; the last column is
the dual/decay step ratio if those steps cost nothing.

By the automaton's mode the step lies in (third table): steps and time in grow_sq,
grow_sqrt, hold, decay and slide, each with its share of the run's.
"""
from __future__ import annotations

import argparse

import numpy as np

from vibrissa import Scenario, simulate
from vibrissa.model.sliding import equivalent_gain_rate

S_SMALL = 1e-5      # rad: below this an outside state is near the boundary
QUASI_STEADY = 1e-3  # relative mismatch of gamma sqrt(s) and kdot_eq
BOUNCE_MAX = 1e-3    # s: excursions shorter than this are bounces
RAMP = 0.2           # a step shorter than this times its interval's longest is a ramp step


def by_interval(tr, t_end: float) -> dict:
    """Steps per inside interval, bounce and sliding excursion of one dual run (the
    excursions are the trajectory's outside intervals, Trajectory.intervals)."""
    out = np.array(tr.intervals(inside=False, t_end=t_end)).reshape(-1, 2)
    length = out[:, 1] - out[:, 0]
    t1 = tr.t[1:]
    j = np.searchsorted(out[:, 0], t1, side="left") - 1   # the last excursion starting before the step's end
    jj = np.maximum(j, 0)
    outside = (j >= 0) & (t1 <= out[jj, 1])
    bounce = outside & (length[jj] < BOUNCE_MAX)
    # ramp steps: against the longest step between the same two entries/exits
    h = np.diff(tr.t)
    events = np.sort(np.concatenate([np.asarray(tr.entries), np.asarray(tr.exits)]))
    iid = np.searchsorted(events, t1, side="left")
    hmax = np.zeros(len(events) + 1)
    np.maximum.at(hmax, iid, h)
    ramp = h < RAMP * hmax[iid]
    sliding = outside & ~bounce
    return {
        "inside": (len(tr.intervals(inside=True, t_end=t_end)), int((~outside).sum()), int((ramp & ~outside).sum())),
        "bounce": (int((length < BOUNCE_MAX).sum()), int(bounce.sum()), int((ramp & bounce).sum())),
        "sliding excursion": (int((length >= BOUNCE_MAX).sum()), int(sliding.sum()), int((ramp & sliding).sum())),
    }


def by_mode(tr, t_end: float) -> dict:
    """Accepted steps and time per mode of the automaton (Trajectory.modes): steps are
    cut at every mode change, so each lies in the mode in force at its start."""
    starts = np.asarray(tr.mode_times, dtype=float)
    names = np.asarray(tr.modes)
    ends = np.append(starts[1:], t_end)
    of_step = names[np.searchsorted(starts, tr.t[:-1], side="right") - 1]
    return {m: (int((of_step == m).sum()), float((ends - starts)[names == m].sum()))
            for m in dict.fromkeys(names)}


def budget(mode: str, t_end: float, rtol: float, method: str | None = None) -> dict:
    sc = Scenario.paper(mode, "dual", t_end=t_end)
    opt = {"rtol": rtol} if method is None else {"rtol": rtol, "method": method}
    tr = simulate(sc, **opt)
    decay_steps = simulate(Scenario.paper(mode, "decay", t_end=t_end), **opt).stats["accepted"]
    t, s = tr.t, np.abs(tr.e) - sc.lam
    h, s1 = np.diff(t), s[1:]
    keq = equivalent_gain_rate(sc, t[1:], tr.k[1:], np.sign(tr.e[1:]))
    with np.errstate(divide="ignore", invalid="ignore"):
        mismatch = np.abs(sc.gamma * np.sqrt(np.maximum(s1, 0.0)) - keq) / np.abs(keq)
    near = (s1 > 0) & (s1 < S_SMALL)
    classes = {
        "inside": s1 <= 0,
        "excursion": s1 >= S_SMALL,
        "quasi-steady": near & (mismatch < QUASI_STEADY),
        "transient": near & ~(mismatch < QUASI_STEADY),
    }
    out = {"mode": mode, "steps": len(h), "decay_steps": decay_steps, "classes": {},
           "intervals": by_interval(tr, t_end), "modes": by_mode(tr, t_end)}
    for name, m in classes.items():
        out["classes"][name] = (int(m.sum()), float(h[m].sum()), float(np.median(h[m])) if m.any() else 0.0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", nargs="+", default=["passive", "exploratory", "foveal"])
    ap.add_argument("--t-end", type=float, default=40.0)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--method", default=None, help="integration method of both runs (default: the solver's)")
    args = ap.parse_args()
    runs = [budget(mode, args.t_end, args.rtol, args.method) for mode in args.modes]
    print(f"rtol {args.rtol:g}, {args.t_end:g} s" + (f", method {args.method}" if args.method else ""))
    print(f"| mode | interval | intervals | steps | steps per interval | ramp steps (h < {RAMP:g} h_max) |")
    print("|---|---|---:|---:|---:|---:|")
    for b in runs:
        for name, (n, k, r) in b["intervals"].items():
            # in a sliding excursion the slide's long steps make nearly every resolved step a "ramp"
            ramp = "-" if name == "sliding excursion" else f"{r} ({r / max(k, 1):.0%})"
            print(f"| {b['mode']} | {name} | {n} | {k} | {k / max(n, 1):.0f} | {ramp} |")
        floor = b["intervals"]["inside"][1] + b["intervals"]["bounce"][1]
        print(f"| {b['mode']} | inside + bounces / decay adaptor | | {floor} / {b['decay_steps']} | "
              f"{floor / b['decay_steps']:.1f} | |")
    print()
    print("| mode | class | steps | time (s) | median h (s) |")
    print("|---|---|---:|---:|---:|")
    for b in runs:
        mode = b["mode"]
        for name, (n, T, hm) in b["classes"].items():
            print(f"| {mode} | {name} | {n} | {T:.3f} | {hm:.2e} |")
        qs = b["classes"]["quasi-steady"][0]
        print(f"| {mode} | all dual / decay | {b['steps']} / {b['decay_steps']} = "
              f"{b['steps'] / b['decay_steps']:.1f} | | without quasi-steady: "
              f"{(b['steps'] - qs) / b['decay_steps']:.1f} |")
    print()
    print("| mode | automaton mode | steps | share of the steps | time (s) | share of the time |")
    print("|---|---|---:|---:|---:|---:|")
    for b in runs:
        for name, (n, T) in b["modes"].items():
            print(f"| {b['mode']} | {name} | {n} | {n / b['steps']:.1%} | {T:.4g} | {T / args.t_end:.2%} |")


if __name__ == "__main__":
    main()
