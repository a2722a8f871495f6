"""Cost of the elastic plants against the rigid rod, and against scipy Radau on the same loop.

    python benchmarks/bench_plants.py [--repeat 3] [--scipy-repeat 1] [--scipy-horizon 40]
                                      [--plants rod,elastic:2,elastic:3] [--quick] [--json out.json]

For every plant x paper mode x adaptor (monotone, decay, dual; 40 s):

* extension: ``vibrissa.simulate`` (compiled Radau IIA + event location, the plant's
  generated closed loop), median of ``--repeat`` runs after one warm-up (which also
  loads the plant's extension and does its class-(2) check), the plants' runs of one
  mode and adaptor interleaved (rod, elastic:2, elastic:3, rod, ...) so that a drift of
  the machine's speed affects them alike; accepted steps, nfev,
  njev, nlu from its stats; cost per step = wall time / accepted steps, and its ratio to
  the rod's in the same mode and adaptor;
* scipy: ``solve_ivp(method='Radau')`` on the same closed loop, for the monotone
  adaptor only: its law gamma max(0, s)^2 (grow outside, hold inside) is one smooth
  field, the extension's grow_sq/hold pair with exit hysteresis 0, so it needs no events
  (the adaptors with decay phases, a dwell clock or two exponents cannot be written
  without them).  The field is built in CasADi from the plant's derived acceleration
  (``plant(name).symbolic().evaluator(values)``: q'' = M(q)^-1 rhs(q, q', F, M_u) at the
  scenario's parameter values) composed with the excitation F(t), the reference and the
  controller (7), u = -(k e + kappa (k' e + k e')); its Jacobian is CasADi's exact one,
  passed as ``jac``.  Same rtol/atol; the extension runs with its default hysteresis
  (the events then only cut steps).  Horizon ``--scipy-horizon`` (default 40 s); when
  shorter, the extension is timed on that horizon too and the ratio is taken there.
  Median of ``--scipy-repeat`` runs (default 1).

Deviation: max over phi, k, M_u of |ext - scipy| / max|scipy| on a 401-point grid.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import vibrissa
from vibrissa.model.plants import plant as plant_model
from _timing import deviation, timed  # noqa: E402  (benchmarks/_timing.py)

MODES = ("passive", "exploratory", "foveal")
ADAPTORS = ("monotone", "decay", "dual")
PLANTS = ("rod", "elastic:2", "elastic:3")
SIGNALS = ("phi", "k", "u")






def monotone_closed_loop(sc):
    """The closed loop of ``sc`` (plant, monotone adaptor, no events) as CasADi Functions
    of (t, x), x = (q, q', k): the field, its Jacobian and the outputs (phi, k, M_u)."""
    import casadi as ca

    if sc.adaptor != "monotone":
        raise ValueError("only the monotone adaptor is one smooth field")
    sym = plant_model(sc.plant).symbolic()
    accel = sym.evaluator(sc.plant_values)          # (q, dq, F, Mu) -> qdd, ... at the values
    n = sym.q.numel()
    x = ca.SX.sym("x", 2 * n + 1)
    t = ca.SX.sym("t")
    q, dq, k = x[:n], x[n:2 * n], x[2 * n]
    F = sc.F_amp * ca.cos(sc.F_omega * t) + sc.gust_amp * ca.exp(-((t - sc.gust_time) / sc.gust_width) ** 2)
    w = 2 * np.pi * sc.ref_freq
    yr, dyr = sc.ref_amp * ca.sin(w * t), sc.ref_amp * w * ca.cos(w * t)
    nz = dnz = 0
    for a, om, ps in sc.noise:
        nz += a * ca.sin(om * t + ps)
        dnz += a * om * ca.cos(om * t + ps)
    e, de = q[0] - yr + nz, dq[0] - dyr + dnz        # y = phi, the base angle
    s = ca.fabs(e) - sc.lam
    kd = sc.gamma * ca.fmax(0, s) ** 2
    u = -(k * e + sc.kappa * (kd * e + k * de))
    qdd = accel(q, dq, F, u)[0]
    xdot = ca.vertcat(dq, qdd, kd)
    f = ca.Function("f", [t, x], [xdot])
    jac = ca.Function("field_jacobian", [t, x], [ca.jacobian(xdot, x)])
    out = ca.Function("out", [t, x], [q[0], k, u])
    return f, jac, out


def scipy_monotone(sc, grid, rtol, atol):
    """A function running solve_ivp(Radau) on the monotone closed loop of ``sc`` over
    [0, sc.t_end]; it returns (signals on ``grid``, stats)."""
    from scipy.integrate import solve_ivp

    f, jac, out = monotone_closed_loop(sc)
    x0 = np.asarray(sc.x0, dtype=float)

    def fun(t, x):
        return np.asarray(f(t, x)).ravel()

    def J(t, x):
        return np.asarray(jac(t, x))

    def run():
        sol = solve_ivp(fun, (0.0, sc.t_end), x0, method="Radau", rtol=rtol, atol=atol, jac=J,
                        dense_output=True)
        if not sol.success:
            raise RuntimeError(f"scipy: {sol.message}")
        X = sol.sol(grid)
        phi, k, u = (np.asarray(v).ravel() for v in out(grid[None, :], X))
        sig = type("Scipy", (), dict(phi=phi, k=k, u=u))
        return sig, dict(steps=len(sol.t) - 1, nfev=sol.nfev, njev=sol.njev, nlu=sol.nlu)
    return run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="extension runs per case (median)")
    ap.add_argument("--scipy-repeat", type=int, default=1, help="scipy runs per case (median)")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--atol", type=float, default=None, help="default rtol * 1e-3")
    ap.add_argument("--horizon", type=float, default=40.0, help="t_end of the extension runs (s)")
    ap.add_argument("--scipy-horizon", type=float, default=None, help="t_end of the scipy runs (s; default --horizon)")
    ap.add_argument("--plants", default=",".join(PLANTS), help="comma-separated plant names (the rod first)")
    ap.add_argument("--adaptors", default=",".join(ADAPTORS), help="comma-separated adaptors")
    ap.add_argument("--no-scipy", action="store_true", help="the extension only")
    ap.add_argument("--quick", action="store_true", help="5-s horizons (extension and scipy)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    T = 5.0 if args.quick else args.horizon
    Ts = min(T if args.scipy_horizon is None else args.scipy_horizon, T)
    atol = args.rtol * 1e-3 if args.atol is None else args.atol
    plants = tuple(p for p in args.plants.split(",") if p)
    adaptors = tuple(a for a in args.adaptors.split(",") if a)
    opts = dict(rtol=args.rtol, atol=atol)
    h = vibrissa.SolverOptions().hysteresis

    rows = []
    for mode in MODES:
        for adaptor in adaptors:
            scs = {pl: vibrissa.Scenario.paper(mode, adaptor, plant=pl, t_end=T) for pl in plants}
            grid = np.linspace(0.0, T, 401)
            for sc in scs.values():
                vibrissa.simulate(sc, grid, **opts)  # warm-up: extension loaded, class-(2) check cached
            # the plants' runs interleaved, so that a drift of the machine hits them alike
            times = {pl: [] for pl in plants}
            trs = {}
            for _ in range(args.repeat):
                for pl, sc in scs.items():
                    t0 = time.perf_counter()
                    trs[pl] = vibrissa.simulate(sc, grid, **opts)
                    times[pl].append(time.perf_counter() - t0)
            for pl, sc in scs.items():
                t_ext, tr = statistics.median(times[pl]), trs[pl]
                st = tr.stats
                row = dict(plant=pl, mode=mode, adaptor=adaptor, horizon=T, rtol=args.rtol, atol=atol,
                           hysteresis=h, ext_s=t_ext, steps=st["accepted"], rejected=st["rejected"],
                           nfev=st["nfev"], njev=st["njev"], nlu=st["nlu"], events=st["events"],
                           us_per_step=1e6 * t_ext / st["accepted"])
                if adaptor == "monotone" and not args.no_scipy:
                    sc_s, gs = sc.replace(t_end=Ts), np.linspace(0.0, Ts, 401)
                    if Ts != T:
                        vibrissa.simulate(sc_s, gs, **opts)
                        t_ext_s, tr_s = timed(lambda: vibrissa.simulate(sc_s, gs, **opts), args.repeat)
                    else:
                        t_ext_s, tr_s = t_ext, tr
                    run_sp = scipy_monotone(sc_s, gs, args.rtol, atol)
                    t_sp, (sig, sst) = timed(run_sp, args.scipy_repeat)
                    row.update(scipy_horizon=Ts, scipy_s=t_sp, ext_same_horizon_s=t_ext_s,
                               scipy_over_ext=t_sp / t_ext_s, scipy_steps=sst["steps"], scipy_nfev=sst["nfev"],
                               scipy_njev=sst["njev"], scipy_nlu=sst["nlu"],
                               scipy_us_per_step=1e6 * t_sp / sst["steps"], dev_ext_scipy=deviation(tr_s, sig))
                    print(f"# {pl}/{mode}/{adaptor}: ext {t_ext * 1e3:.2f} ms, scipy {t_sp:.2f} s on {Ts:g} s",
                          file=sys.stderr, flush=True)
                else:
                    print(f"# {pl}/{mode}/{adaptor}: ext {t_ext * 1e3:.2f} ms", file=sys.stderr, flush=True)
                rows.append(row)
    # cost per step against the rod's (same mode and adaptor)
    rod = {(r["mode"], r["adaptor"]): r for r in rows if r["plant"] == "rod"}
    for r in rows:
        base = rod.get((r["mode"], r["adaptor"]))
        r["step_cost_vs_rod"] = r["us_per_step"] / base["us_per_step"] if base else None
        r["time_vs_rod"] = r["ext_s"] / base["ext_s"] if base else None

    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)
    print(f"\nrtol {args.rtol:g}, atol {atol:g}, extension hysteresis {h:g} rad (scipy: smooth monotone field, "
          f"h = 0), horizon {T:g} s (scipy {Ts:g} s); medians of {args.repeat} (extension) and "
          f"{args.scipy_repeat} (scipy) runs. Cost per step = wall time / accepted steps.\n")
    head = ("| plant | mode | adaptor | ext (ms) | steps | nfev | njev | nlu | us/step | step cost / rod "
            "| time / rod | scipy (s) | scipy T (s) | scipy steps | scipy us/step | scipy/ext | dev ext-scipy |")
    print(head)
    print("|" + "|".join(["---"] * (head.count("|") - 1)) + "|")
    for r in rows:
        print(f"| {r['plant']} | {r['mode']} | {r['adaptor']} | {r['ext_s'] * 1e3:.2f} | {r['steps']} "
              f"| {r['nfev']} | {r['njev']} | {r['nlu']} | {r['us_per_step']:.2f} "
              f"| {f(r['step_cost_vs_rod'], '.2f')} | {f(r['time_vs_rod'], '.2f')} "
              f"| {f(r.get('scipy_s'), '.2f')} | {f(r.get('scipy_horizon'), 'g')} | {f(r.get('scipy_steps'), 'd')} "
              f"| {f(r.get('scipy_us_per_step'), '.0f')} | {f(r.get('scipy_over_ext'), '.0f')} "
              f"| {f(r.get('dev_ext_scipy'), '.1e')} |")
    sp = [r for r in rows if r.get("scipy_over_ext")]
    if sp:
        print(f"\nscipy/ext (monotone): {min(r['scipy_over_ext'] for r in sp):.0f} to "
              f"{max(r['scipy_over_ext'] for r in sp):.0f}x")
    el = [r for r in rows if r["plant"] != "rod" and r["step_cost_vs_rod"] is not None]
    for pl in dict.fromkeys(r["plant"] for r in el):
        c = [r["step_cost_vs_rod"] for r in el if r["plant"] == pl]
        print(f"{pl}: cost per step {min(c):.2f} to {max(c):.2f}x the rod's (median {statistics.median(c):.2f})")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
