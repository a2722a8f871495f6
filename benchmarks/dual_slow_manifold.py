"""The two-exponent adaptor's sliding phases against their first-order slow manifold.

    python benchmarks/dual_slow_manifold.py [--modes passive exploratory foveal] [--t-end 10]
                                            [--eps 1e-2 1e-3 1e-4] [--min-phase 0.002]

Measures what a reduced sliding mode would give, before the runtime has one.

The unreduced law is the extension's run at rtol 1e-10 (tube chart; its k and event
times are converged to ~1e-9 there, docs/hybrid.md). Its sliding phases are the
excursions outside the tube longer than ``--min-phase``. On a phase, the reduced
description replaces the state (s, s') by the slow manifold, written from the
hand-written model of tests/reference.py (eq. (1) typed by hand, independent of the
generated code):

* with s'' = F(t, s, s', k, v), v = kdot (F is affine in v, F_v = -kappa G (lam + s)),
  the zeroth-order rate v0(t, k) solves F(t, (v0/gamma)^2, 0, k, v0) = 0 (the
  equivalent gain rate with the offset s* = (v/gamma)^2 kept);
* the first-order rate v1 solves F(t, (v1/gamma)^2, 2 v1 v0'/gamma^2, k, v1) = 0, with
  v0' the derivative of v0 along kdot = v0 (central difference): the offset's rate
  s*' is kept, its second derivative (order (T_slow)^-2 s*) neglected.

The reduced motion is kdot = v_i(t, k) from a slide start to the first zero of v_i (the
entry into the tube; v0 and v1 vanish together, where F(t, 0, 0, k, 0) does). The
first-order motion hands back to the full law where the slope of its equation in v
falls below MARGIN x the gain term (there the offset's rate is no longer a correction).
The slide starts at the first step point of the unreduced run after the phase's exit
where the oscillation about the manifold is below ``eps`` relative,
sqrt((s - s*)^2 + ((s' - s*')/omega)^2) <= eps s*, with
omega^2 = kappa G lam gamma / (2 sqrt(s*)) the linearised frequency there.

A second candidate keeps the unreduced law and only stops resolving the oscillation
("relaxed"): from the same slide start, scipy Radau at rtol 1e-6 integrates the tube
chart in (ln s, s', k) with absolute tolerances (eps, eps omega s*, the chart's for k),
so that s is resolved to eps relative and the oscillation below that is left to the
method's damping; below s = HAND_BACK it hands back to the tube chart at full
resolution for the crossing of s = 0.

Printed per phase and eps: the reduced k against the unreduced one (largest relative
deviation over the phase), the entry-time difference, and the accepted steps of the
rtol-1e-6 extension run between slide start and entry (what a slide mode would not
take), the relaxed integration's steps, entry time and k at the entry; then a
summary per mode and eps. The last table counts, at rtol 1e-6, 1e-8 and
1e-10, the excursions that start within 20 ms after each phase's end: the bounces that
end a short phase are the same at the three tolerances, the clusters that only the
loose tolerance shows are the integration's.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from vibrissa import Scenario, simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import reference as R  # noqa: E402  (the independent hand-written model)

AFTER = 0.02        # s: window after a phase's end in which bounces are counted
DIFF = 1e-6         # s: step of the central difference for v0'


class ExpansionFails(ArithmeticError):
    """The first-order equation has no root near the zeroth-order rate (at time args[0]):
    the offset's rate term outweighs the gain term, the expansion does not hold there."""


class Manifold:
    """The slow manifold of one scenario's sliding on the side ``sg`` of the tube."""

    def __init__(self, sc: Scenario):
        self.P = R.Params(sc)
        if self.P.n != 1:
            raise ValueError("the manifold is written for the rod (one coordinate)")
        # high-frequency gain dphi''/du: the rod's acceleration is affine in u, its
        # coefficient a constant
        acc = lambda u: float(np.ravel(self.P.dynamics.acceleration(
            self.P, np.array([0.0]), np.array([0.0]), 0.0, u))[0])
        self.G = acc(1.0) - acc(0.0)

    def F(self, t, s, ds, k, v, sg):
        """s'' of the tube chart with kdot = v (rad/s^2)."""
        P = self.P
        e, de = sg * (P.lam + s), sg * ds
        yr, dyr = R.reference_signal(P, t)
        nz, dnz = R.noise_signal(P, t)
        u = -(k * e + P.kappa * (v * e + k * de))
        acc = P.dynamics.acceleration(P, np.array([yr - nz + e]), np.array([dyr - dnz + de]),
                                      R.force(P, t), u)
        return sg * (float(np.ravel(acc)[0]) - R.reference_accel(P, t) + R.noise_accel(P, t))

    def _root(self, g, guess, t):
        """The rate v >= 0 with g(v) = 0; where g(0) <= 0 (inside: no sliding) the root of
        g's linearisation at 0, <= 0, so that v is continuous through the entry.
        ExpansionFails where g has no sign change up to 1e3 x the guess."""
        g0 = g(0.0)
        if g0 <= 0.0:
            d = 1e-3
            return -g0 * d / (g(d) - g0)
        hi = max(2.0 * guess, 1e-12)
        while g(hi) > 0.0:
            hi *= 2.0
            if hi > 1e3 * max(guess, 1e-12):
                raise ExpansionFails(t)
        return brentq(g, 0.0, hi, xtol=1e-300, rtol=1e-15)

    def v0(self, t, k, sg):
        gam = self.P.gamma
        return self._root(lambda v: self.F(t, (v / gam) ** 2, 0.0, k, v, sg), 1e-3, t)

    def dv0(self, t, k, sg):
        a = self.v0(t, k, sg)
        return a, (self.v0(t + DIFF, k + a * DIFF, sg) - self.v0(t - DIFF, k - a * DIFF, sg)) / (2 * DIFF)

    def v(self, t, k, sg, order=1):
        """The rate of the given order (<= 0 off the sliding: v0 continued through the entry)."""
        m = self.offset(t, k, sg) if order else None
        return self.v0(t, k, sg) if m is None else m[0]

    def margin(self, t, k, sg):
        """Slope of the first-order equation in v at the zeroth-order rate, relative to
        the gain term kappa G lam: 1 where the offset's rate is negligible, 0 where the
        equation loses its root (the expansion no longer holds)."""
        P = self.P
        a, da = self.dv0(t, k, sg)
        if a <= 0.0:
            return 1.0
        g = lambda v: self.F(t, (v / P.gamma) ** 2, 2 * v * da / P.gamma ** 2, k, v, sg)
        d = 1e-3 * a
        return -(g(a + d) - g(a - d)) / (2 * d) / (P.kappa * self.G * P.lam)

    def omega(self, s_star):
        """The linearised frequency of the oscillation about the offset s* (rad/s)."""
        P = self.P
        return np.sqrt(P.kappa * self.G * P.lam * P.gamma / (2.0 * np.sqrt(s_star)))

    def offset(self, t, k, sg):
        """(v1, s*, s*') on the first-order manifold, or None off the sliding (v0 <= 0)."""
        a, da = self.dv0(t, k, sg)
        if a <= 0.0:
            return None
        gam = self.P.gamma
        v = self._root(lambda v: self.F(t, (v / gam) ** 2, 2 * v * da / gam ** 2, k, v, sg), a, t)
        return v, (v / gam) ** 2, 2 * v * da / gam ** 2

    def amplitude(self, t, s, ds, k, sg):
        """Oscillation about the manifold relative to the offset s* (inf off the sliding)."""
        m = self.offset(t, k, sg)
        if m is None:
            return np.inf
        _, s_star, ds_star = m
        return np.hypot(s - s_star, (ds - ds_star) / self.omega(s_star)) / s_star


def phases(tr, t_end: float, min_len: float) -> np.ndarray:
    out = np.array(tr.intervals(inside=False, t_end=t_end)).reshape(-1, 2)
    return out[out[:, 1] - out[:, 0] >= min_len]


def slide_start(M: Manifold, tr, a: float, b: float, eps: float):
    """Index of the first step point in (a, b) where the oscillation is below eps (a
    coarse scan, then the points since the previous coarse one), or None."""
    idx = np.nonzero((tr.t > a) & (tr.t < b))[0]
    stride = max(1, len(idx) // 400)
    coarse = list(idx[::stride]) + [idx[-1]]
    for lo, hi in zip([idx[0]] + coarse, coarse):
        if amp_at(M, tr, hi) <= eps:
            return next(j for j in range(lo, hi + 1) if amp_at(M, tr, j) <= eps)
    return None


def tube_state(M: Manifold, tr, i):
    """(sigma, (s, s', k)) of step point i, through the reference's tube chart."""
    sg = 1.0 if tr.e[i] >= 0.0 else -1.0
    return sg, R.TubeChart(M.P, sg).from_phys(tr.t[i], np.array([tr.phi[i], tr.dphi[i], tr.k[i]]))


def amp_at(M, tr, i):
    sg, (s, ds, k) = tube_state(M, tr, i)
    try:
        return M.amplitude(tr.t[i], s, ds, k, sg)
    except ExpansionFails:
        return np.inf


MARGIN = 0.5   # the reduced motion hands back to the full law below this margin


def reduced(M: Manifold, t0: float, k0: float, sg: float, t_stop: float, order: int):
    """kdot = v_order(t, k) from (t0, k0) to the entry (event 0, v = 0) or, first order
    only, to the point where the margin falls below MARGIN (event 1)."""
    ev = lambda t, y: M.v(t, y[0], sg, order)
    ev.terminal, ev.direction = True, -1
    hold = lambda t, y: M.margin(t, y[0], sg) - MARGIN
    hold.terminal, hold.direction = True, -1
    return solve_ivp(lambda t, y: [max(M.v(t, y[0], sg, order), 0.0)], (t0, t_stop), [k0],
                     method="DOP853", rtol=1e-13, atol=1e-16, events=[ev, hold] if order else [ev],
                     dense_output=True)


def relaxed(M: Manifold, t0: float, y0, sg: float, t_stop: float, eps: float, rtol: float = 1e-6):
    """The unreduced law from the slide start with the oscillation left unresolved:
    scipy Radau on the reference's tube chart in z = (ln s, s', k), with absolute
    tolerances (eps, eps omega s*, the chart's for k) at relative tolerance ``rtol``, so
    that s is resolved to eps relative only, until s falls below HAND_BACK (or the
    steps reach the spacing of t, where ln s falls too fast); from there the tube chart
    at full resolution to the entry (s = 0). Returns (accepted steps, entry time or
    None, k there or at the end)."""
    P = M.P
    C = R.TubeChart(P, sg)
    f, jac = C.rhs(R.GROW_SQRT), C.jac(R.GROW_SQRT)
    s_star = (M.v(t0, y0[2], sg) / P.gamma) ** 2
    omega = M.omega(s_star)

    def g(t, z):
        y = np.array([np.exp(z[0]), z[1], z[2]])
        fy = f(t, y)
        return np.array([fy[0] / y[0], fy[1], fy[2]])

    def gj(t, z):
        y = np.array([np.exp(z[0]), z[1], z[2]])
        Jz = np.diag([1 / y[0], 1.0, 1.0]) @ jac(t, y) @ np.diag([y[0], 1.0, 1.0])
        Jz[0, 0] -= f(t, y)[0] / y[0]
        return Jz
    hand = lambda t, z: z[0] - np.log(HAND_BACK)
    hand.terminal, hand.direction = True, -1
    atol = np.array([eps, eps * omega * s_star, C.atol(1e-9)[2]])
    r = solve_ivp(g, (t0, t_stop), np.array([np.log(y0[0]), y0[1], y0[2]]), method="Radau", rtol=rtol,
                  atol=atol, jac=gj, events=hand)
    steps = len(r.t) - 1
    if len(r.t_events[0]):
        t1, z1 = r.t_events[0][0], r.y_events[0][0]
    elif r.status == -1:
        t1, z1 = r.t[-1], r.y[:, -1]
    else:
        return steps, None, r.y[2][-1]
    entry = lambda t, y: y[0]
    entry.terminal, entry.direction = True, -1
    r2 = solve_ivp(f, (t1, t_stop), np.array([np.exp(z1[0]), z1[1], z1[2]]), method="Radau", rtol=rtol,
                   atol=C.atol(1e-9), jac=jac, events=entry)
    if not len(r2.t_events[0]):
        return steps + len(r2.t) - 1, None, r2.y[2][-1]
    return steps + len(r2.t) - 1, r2.t_events[0][0], r2.y_events[0][0][2]


HAND_BACK = 1e-20   # rad: the relaxed integration hands back to full resolution below this s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", nargs="+", default=["passive", "exploratory", "foveal"])
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--eps", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4])
    ap.add_argument("--min-phase", type=float, default=0.002)
    args = ap.parse_args()
    rows, ends = [], []
    for mode in args.modes:
        sc = Scenario.paper(mode, adaptor="dual", t_end=args.t_end)
        runs = {r: simulate(sc, rtol=r) for r in (1e-6, 1e-8, 1e-10)}
        tr, loose = runs[1e-10], runs[1e-6]
        M = Manifold(sc)
        ph = phases(tr, args.t_end, args.min_phase)
        for r, run in runs.items():
            out = np.array(run.intervals(inside=False, t_end=args.t_end)).reshape(-1, 2)
            after = [int(np.sum((out[:, 0] > b) & (out[:, 0] < b + AFTER))) for b in phases(run, args.t_end, args.min_phase)[:, 1]
                     if b < args.t_end]
            ends.append((mode, r, len(run.entries), run.stats["accepted"], after))
        for a, b in ph:
            open_end = b >= args.t_end
            for eps in args.eps:
                i = slide_start(M, tr, a, b, eps)
                if i is None:
                    rows.append((mode, a, b, eps, None))
                    continue
                sg, y0 = tube_state(M, tr, i)
                res = {}
                for order in (0, 1):
                    try:
                        r = reduced(M, tr.t[i], tr.k[i], sg, min(b + 0.05, args.t_end), order)
                    except ExpansionFails as exc:
                        res[order] = (f"fails at t = {exc.args[0]:.6f}", None)
                        continue
                    te = r.t_events[0][0] if len(r.t_events[0]) else np.inf
                    handed = order and len(r.t_events[1]) > 0
                    t_last = r.t_events[1][0] if handed else te
                    m = (tr.t > tr.t[i]) & (tr.t < min(b, t_last))
                    dk = float(np.max(np.abs(r.sol(tr.t[m])[0] - tr.k[m]) / np.abs(tr.k[m]))) if m.any() else 0.0
                    res[order] = (dk, None if open_end else
                                  (f"hands back {b - t_last:.1e} s before the entry" if handed else te - b))
                n_rx, t_rx, k_rx = relaxed(M, tr.t[i], y0, sg, min(b + 0.05, args.t_end), eps)
                k_end = tr.k[np.searchsorted(tr.t, b)]
                if open_end:
                    res["relaxed"] = (n_rx, None, abs(k_rx - tr.k[-1]) / tr.k[-1])
                elif t_rx is None:
                    res["relaxed"] = (n_rx, "no entry", np.nan)
                else:
                    res["relaxed"] = (n_rx, t_rx - b, abs(k_rx - k_end) / k_end)
                saved = int(np.sum((loose.t > tr.t[i]) & (loose.t <= b)))
                in_phase = int(np.sum((loose.t > a) & (loose.t <= b)))
                rows.append((mode, a, b, eps, (tr.t[i] - a, res, saved, in_phase)))
    print("| mode | phase (s) | eps | slide start after exit (s) | k dev, zeroth order | k dev, first order | entry time dev, first order (s) | rtol-1e-6 steps after slide start / in phase | relaxed: steps, entry time dev (s), k dev at the entry |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for mode, a, b, eps, r in rows:
        if r is None:
            print(f"| {mode} | [{a:.6f}, {b:.6f}] | {eps:.0e} | not reached | | | | | |")
            continue
        d, res, saved, in_phase = r
        dt = "open end" if res[1][1] is None else (res[1][1] if isinstance(res[1][1], str) else f"{res[1][1]:.1e}")
        dk = [x if isinstance(x, str) else f"{x:.1e}" for x, _ in (res[0], res[1])]
        if isinstance(res[1][0], str):
            dt = ""
        n_rx, dt_rx, dk_rx = res["relaxed"]
        rx = f"{n_rx}, {'open end' if dt_rx is None else dt_rx if isinstance(dt_rx, str) else f'{dt_rx:.1e}'}, {dk_rx:.1e}"
        print(f"| {mode} | [{a:.6f}, {b:.6f}] | {eps:.0e} | {d:.4f} | {dk[0]} | {dk[1]} | {dt} | {saved} / {in_phase} | {rx} |")
    print()
    print("| mode | eps | phases with a slide start | largest k dev, zeroth / first order | largest entry time dev, first order (s) | rtol-1e-6 steps after slide starts / whole run | relaxed: steps, largest entry time dev (s), largest k dev at the entry |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    total = {(m, r): st for m, r, _, st, _ in ends}
    for mode in args.modes:
        for eps in args.eps:
            sel = [r for m, _, _, e, r in rows if m == mode and e == eps]
            got = [r for r in sel if r is not None]
            num = lambda x: x if isinstance(x, float) else np.nan
            k0 = max((num(r[1][0][0]) for r in got), default=np.nan)
            k1 = max((num(r[1][1][0]) for r in got), default=np.nan)
            dts = [abs(r[1][1][1]) for r in got if isinstance(r[1][1][1], float)]
            saved = sum(r[2] for r in got)
            rxs = [r[1]["relaxed"] for r in got]
            rx_dt = max((abs(x[1]) for x in rxs if isinstance(x[1], float)), default=np.nan)
            rx_dk = max((x[2] for x in rxs if np.isfinite(x[2])), default=np.nan)
            rx_lost = sum(isinstance(x[1], str) for x in rxs)
            print(f"| {mode} | {eps:.0e} | {len(got)} / {len(sel)} | {k0:.1e} / {k1:.1e} | "
                  f"{max(dts, default=np.nan):.1e} | {saved} / {total[(mode, 1e-6)]} | "
                  f"{sum(x[0] for x in rxs)}, {rx_dt:.1e}, {rx_dk:.1e}"
                  + (f" ({rx_lost} without an entry)" if rx_lost else "") + " |")
    print()
    print("| mode | rtol | entries | accepted steps | excursions within 20 ms after each phase's end |")
    print("|---|---:|---:|---:|---|")
    for mode, r, n, steps, after in ends:
        print(f"| {mode} | {r:.0e} | {n} | {steps} | {' '.join(map(str, after))} |")


if __name__ == "__main__":
    main()
