"""Wall time and accuracy of vibrissa.simulate against scipy Radau and CasADi cvodes.

    python benchmarks/bench_simulate.py [--repeat 5] [--quick] [--rtol 1e-6] [--json out.json]

For every paper mode x adaptor (40 s):

* extension: ``vibrissa.simulate`` (compiled Radau IIA + event location), median of
  ``--repeat`` runs after one warm-up;
* scipy: ``solve_ivp(method='Radau')`` on the hand-written eq. (1) with the Python
  automaton of tests/reference.py (output by dense output, ``exact_eval=False``), at
  the same rtol/atol and hysteresis, median of ``--scipy-repeat`` runs (default 1:
  it is slow).  For the dual adaptor the scipy run uses a shortened horizon
  (``--dual-horizon``, default 1 s): its sliding phase needs ~2e4 steps per second in
  scipy.  The time ratio is then taken against the extension on the same horizon;
* cvodes: ``casadi.integrator('F', 'cvodes', ...)`` on the same hand-written eq. (1).
  cvodes has no event handling, so only the monotone adaptor, whose law
  gamma max(0, s)^2 is one smooth field (exactly the grow_sq/hold pair with h = 0),
  is run; the adaptors with hold/decay phases or a dwell clock cannot be written
  without events and are reported as n/a.

Deviations: max over phi, k, M_u of |a - b| / max|b| on a 401-point grid, between the
extension and scipy, and (``--tight``) of each against scipy at rtol 1e-9.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import reference as R  # noqa: E402
from handwritten import eq1_acceleration  # noqa: E402

import vibrissa  # noqa: E402
from _timing import deviation, timed  # noqa: E402  (benchmarks/_timing.py)

MODES = ("passive", "exploratory", "foveal")
ADAPTORS = ("monotone", "decay", "dual")
SIGNALS = ("phi", "k", "u")






def cvodes_monotone(sc, t_grid, rtol, atol):
    """Smooth monotone law, no switching: returns a function running cvodes on t_grid."""
    import casadi as ca
    x = ca.SX.sym("x", 3)
    t = ca.SX.sym("t")
    phi, dphi, k = x[0], x[1], x[2]
    F = sc.F_amp * ca.cos(sc.F_omega * t) + sc.gust_amp * ca.exp(-((t - sc.gust_time) / sc.gust_width) ** 2)
    w = 2 * np.pi * sc.ref_freq
    yr, dyr = sc.ref_amp * ca.sin(w * t), sc.ref_amp * w * ca.cos(w * t)
    n = dn = 0
    for a, om, ps in sc.noise:
        n += a * ca.sin(om * t + ps)
        dn += a * om * ca.cos(om * t + ps)
    e, de = phi - yr + n, dphi - dyr + dn
    s = ca.fabs(e) - sc.lam
    kd = sc.gamma * ca.fmax(0, s) ** 2
    u = -(k * e + sc.kappa * (kd * e + k * de))
    dd = eq1_acceleration(phi, dphi, F, u, sc.m, sc.c, sc.d, sc.L, sc.a, sc.g)
    dae = {"x": x, "t": t, "ode": ca.vertcat(dphi, dd, kd)}
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 10_000_000}
    integ = ca.integrator("F", "cvodes", dae, 0.0, list(t_grid[1:]), opts)
    x0 = np.array([sc.phi0, sc.dphi0, sc.k0])

    def run():
        X = np.array(integ(x0=x0)["xf"])
        X = np.hstack([x0[:, None], X])
        tt = np.asarray(t_grid)
        P = R.Params(sc)
        ee = np.array([R.error_signal(P, ti, X[0, i], X[1, i]) for i, ti in enumerate(tt)])
        kd = sc.gamma * np.maximum(0.0, np.abs(ee[:, 0]) - sc.lam) ** 2
        uu = -(X[2] * ee[:, 0] + sc.kappa * (kd * ee[:, 0] + X[2] * ee[:, 1]))
        return type("CV", (), dict(phi=X[0], dphi=X[1], k=X[2], e=ee[:, 0], u=uu))
    return run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="extension and cvodes runs per case (median)")
    ap.add_argument("--scipy-repeat", type=int, default=1, help="scipy runs per case (median)")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--atol", type=float, default=None, help="default rtol * 1e-3")
    ap.add_argument("--hysteresis", type=float, default=vibrissa.SolverOptions().hysteresis,
                    help="exit hysteresis on all sides (rad; default: SolverOptions)")
    ap.add_argument("--dual-horizon", type=float, default=1.0, help="scipy horizon for the dual adaptor (s)")
    ap.add_argument("--quick", action="store_true", help="5-s horizons, 3 repeats, dual scipy 0.2 s")
    ap.add_argument("--tight", action="store_true", help="also compare against scipy at rtol 1e-9 (slow)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    T = 5.0 if args.quick else 40.0
    repeat = 3 if args.quick else args.repeat
    dual_T = min(0.2 if args.quick else args.dual_horizon, T)
    atol = args.rtol * 1e-3 if args.atol is None else args.atol
    h = args.hysteresis

    rows = []
    for mode in MODES:
        for adaptor in ADAPTORS:
            sc = vibrissa.Scenario.paper(mode, adaptor=adaptor).replace(t_end=T)
            grid = np.linspace(0.0, T, 401)

            def run_ext(s=sc, g=grid):
                return vibrissa.simulate(s, g, rtol=args.rtol, atol=atol, hysteresis=h)
            run_ext()  # warm-up
            t_ext, tr = timed(run_ext, repeat)
            row = dict(mode=mode, adaptor=adaptor, horizon=T, rtol=args.rtol, atol=atol, hysteresis=h,
                       ext_s=t_ext, ext_steps=tr.stats["accepted"], ext_events=tr.stats["events"])

            Ts = dual_T if adaptor == "dual" else T
            scs, gs = sc.replace(t_end=Ts), np.linspace(0.0, Ts, 401)
            if Ts != T:
                t_ext_s, tr_s = timed(lambda: vibrissa.simulate(scs, gs, rtol=args.rtol, atol=atol,
                                                                hysteresis=h), repeat)
            else:
                t_ext_s, tr_s = t_ext, tr
            t_sp, ref = timed(lambda: R.simulate_reference(scs, gs, rtol=args.rtol, atol=atol, hysteresis=h,
                                                           max_events=1_000_000, exact_eval=False),
                              args.scipy_repeat)
            row.update(scipy_horizon=Ts, scipy_s=t_sp, ext_same_horizon_s=t_ext_s,
                       ratio=t_sp / t_ext_s, scipy_steps=ref.stats["steps"], scipy_events=ref.n_events,
                       dev_ext_scipy=deviation(tr_s, ref))
            if args.tight:
                tight = R.simulate_reference(scs, gs, rtol=1e-9, atol=1e-12, hysteresis=h,
                                             max_events=1_000_000, exact_eval=True)
                row.update(err_ext=deviation(tr_s, tight), err_scipy=deviation(ref, tight))

            if adaptor == "monotone":
                run_cv = cvodes_monotone(sc, grid, args.rtol, atol)
                run_cv()
                t_cv, cv = timed(run_cv, repeat)
                row.update(cvodes_s=t_cv, cvodes_ratio=t_cv / t_ext, dev_ext_cvodes=deviation(tr, cv))
            else:
                row.update(cvodes_s=None, cvodes_ratio=None, dev_ext_cvodes=None)
            rows.append(row)
            print(f"# {mode}/{adaptor}: ext {t_ext * 1e3:.2f} ms, scipy {t_sp:.2f} s on {Ts} s", file=sys.stderr,
                  flush=True)

    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)
    print(f"\nrtol {args.rtol:g}, atol {atol:g}, hysteresis {h:g} rad, horizon {T:g} s; "
          f"medians of {repeat} (extension, cvodes) and {args.scipy_repeat} (scipy) runs; "
          f"scipy dual on {dual_T:g} s, ratio against the extension on the same horizon.\n")
    head = ("| mode | adaptor | ext (ms) | steps | events | scipy (s) | scipy T (s) | ratio | dev ext-scipy "
            + ("| err ext | err scipy " if args.tight else "") + "| cvodes (ms) | cvodes/ext | dev ext-cvodes |")
    print(head)
    print("|" + "|".join(["---"] * (head.count("|") - 1)) + "|")
    for r in rows:
        line = (f"| {r['mode']} | {r['adaptor']} | {r['ext_s'] * 1e3:.2f} | {r['ext_steps']} | {r['ext_events']} "
                f"| {r['scipy_s']:.2f} | {r['scipy_horizon']:g} | {r['ratio']:.0f} | {r['dev_ext_scipy']:.1e} ")
        if args.tight:
            line += f"| {r['err_ext']:.1e} | {r['err_scipy']:.1e} "
        line += (f"| {f(r['cvodes_s'] and r['cvodes_s'] * 1e3, '.2f')} | {f(r['cvodes_ratio'], '.1f')} "
                 f"| {f(r['dev_ext_cvodes'], '.1e')} |")
        print(line)
    fm = [r for r in rows if r["mode"] == "foveal" and r["adaptor"] == "monotone"][0]
    print(f"\nTarget 40-s foveal monotone <= 20 ms: {fm['ext_s'] * 1e3:.2f} ms "
          f"({'met' if fm['ext_s'] <= 0.02 and T == 40 else 'not met' if T == 40 else 'n/a in --quick'}).")
    worst = min(r["ratio"] for r in rows)
    print(f"Target >= 500x faster than scipy Radau on every case: smallest ratio {worst:.0f} "
          f"({'met' if worst >= 500 else 'not met'}).")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
