"""Throughput of the parameter sweeps against per-point Python integrators.

A gamma x sigma x t_d grid (10 x 10 x 10 = 1000 points by default) of the paper's 40-s
foveal case with the dual adaptor is evaluated by ``vibrissa.sweep`` with 1 and 2
workers. A sampled subset of the same points is integrated

- by the independent scipy reference of the closed loop (``tests/reference.py``:
  ``solve_ivp(method='Radau')`` per smooth mode, the automaton in Python, same
  adaptor, same tolerances; both it and the sweep backend use the exit hysteresis
  ``--ref-hysteresis`` there, because with the backend's default of 1e-10 rad the dual law
  chatters along |e| = lam far faster than a Python automaton can follow), and
- by CasADi's CVODES called once per point from Python. CVODES has no switching
  logic here, so it integrates the model's *monotone* law kdot = gamma max(0, |e| - lam)^2,
  which is smooth (C^1) and needs no events; for a like-for-like number the sweep backend is
  timed on the same monotone points too.

Run:  python benchmarks/bench_sweep.py [--n 10] [--sample 5] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the independent reference lives with the tests


def grid_axes(n: int) -> dict[str, list[float]]:
    return {"gamma": np.linspace(10.0, 200.0, n).tolist(),
            "sigma": np.linspace(0.05, 0.5, n).tolist(),
            "t_d": np.linspace(0.25, 2.0, n).tolist()}


def _cpu() -> float:
    t = os.times()
    return t.user + t.system  # all threads of this process


def time_sweep(base, axes, workers: int, repeat: int, options: dict) -> tuple[float, float, object]:
    from vibrissa.sweeps import sweep

    best, cpu, ds = math.inf, math.nan, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), _cpu()
        ds = sweep(base, workers=workers, **options, **axes)
        wall = time.perf_counter() - t0
        if wall < best:
            best, cpu = wall, _cpu() - c0
    return best, cpu, ds


def time_reference(points, options: dict, hysteresis: float) -> tuple[float, int, list[str]]:
    from reference import simulate_reference

    failures = []
    t0 = time.perf_counter()
    for s in points:
        try:
            simulate_reference(s, t_eval=[s.t_end], rtol=options["rtol"], atol=options["atol"],
                               hysteresis=hysteresis, keep_segments=False, max_events=10**6)
        except Exception as exc:  # noqa: BLE001 - a failed point is reported, not fatal
            failures.append(f"gamma={s.gamma:.4g} sigma={s.sigma:.4g} t_d={s.t_d:.4g}: {exc}"[:200])
    return time.perf_counter() - t0, len(points), failures


def cvodes_monotone(options: dict, t_end: float):
    """A CVODES integrator of the closed loop with the smooth monotone law, built from the
    model's expressions; inputs x0 (phi, dphi, k) and the parameter vector p."""
    import casadi as ca

    from vibrissa.model import controller, signals
    from vibrissa.model import parameters as P
    from vibrissa.model.plant import rod_acceleration

    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", P.NX), ca.SX.sym("p", P.NP)
    par = {name: p[i] for i, name in enumerate(P.SCALAR_NAMES)}
    phi, dphi, k = x[0], x[1], x[2]
    y_ref, dy_ref = signals.reference(t, par)
    n, dn = signals.noise(t, p[P.NOISE_AMP:P.NOISE_AMP + P.NOISE_MAX],
                          p[P.NOISE_OMEGA:P.NOISE_OMEGA + P.NOISE_MAX],
                          p[P.NOISE_PHASE:P.NOISE_PHASE + P.NOISE_MAX])
    e, de = phi - y_ref + n, dphi - dy_ref + dn
    s = controller.tube_distance(e, par)
    kdot = par["gamma"] * ca.fmax(s, 0.0) ** 2
    u = controller.control(e, de, k, kdot, par)
    xdot = ca.vertcat(dphi, rod_acceleration(phi, dphi, signals.excitation(t, par), u, par), kdot)
    dae = {"t": t, "x": x, "p": p, "ode": xdot}
    opts = {"reltol": options["rtol"], "abstol": options["atol"], "max_num_steps": 10**7}
    return ca.integrator("monotone", "cvodes", dae, 0.0, [t_end], opts)


def time_cvodes(points, options: dict) -> tuple[float, int, list[str], np.ndarray]:
    F = cvodes_monotone(options, points[0].t_end)
    k_end = np.empty(len(points))
    failures = []
    t0 = time.perf_counter()
    for i, s in enumerate(points):
        try:
            res = F(x0=s.x0, p=s.to_vector())
            k_end[i] = float(res["xf"][2])
        except RuntimeError as exc:
            failures.append(str(exc)[:200])
            k_end[i] = np.nan
    return time.perf_counter() - t0, len(points), failures, k_end


def main(argv=None) -> int:
    from vibrissa.options import SolverOptions, default_workers

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10, help="values per axis (default 10: 1000 points)")
    ap.add_argument("--t-end", type=float, default=40.0)
    ap.add_argument("--sample", type=int, default=5, help="points for the Python integrators (default 5)")
    ap.add_argument("--repeat", type=int, default=1, help="sweep timings: best of REPEAT (default 1)")
    ap.add_argument("--hysteresis", type=float, default=SolverOptions().hysteresis,
                    help=f"exit hysteresis (rad) of the timed sweeps (default {SolverOptions().hysteresis:g})")
    ap.add_argument("--ref-hysteresis", type=float, default=1e-3,
                    help="exit hysteresis (rad) of the Radau-reference comparison (default 1e-3)")
    ap.add_argument("--workers", default="1,2", help="worker counts to time (default 1,2)")
    ap.add_argument("--no-reference", action="store_true", help="skip the scipy Radau reference")
    ap.add_argument("--no-casadi", action="store_true", help="skip CasADi CVODES")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args(argv)

    from vibrissa.scenario import Scenario
    from vibrissa.sweeps import grid_scenarios, sweep_points

    options = dict(rtol=1e-6, atol=1e-9)
    base = Scenario.paper("foveal", adaptor="dual", t_end=args.t_end)
    axes = grid_axes(args.n)
    n_points = args.n ** 3
    rows, results = [], {"machine": platform.platform(), "cores": default_workers(),
                         "points": n_points, "t_end": args.t_end, "options": options, "runs": []}

    def add(name, adaptor, n, seconds, cpu, failed=0, note=""):
        rate = n / seconds if seconds > 0 else math.inf
        rows.append((name, adaptor, n, seconds, cpu, rate, failed, note))
        results["runs"].append(dict(name=name, adaptor=adaptor, points=n, seconds=seconds,
                                    cpu_seconds=cpu, points_per_s=rate, failed=failed, note=note))
        print(f"  {name}: {n} points in {seconds:.3f} s (CPU {cpu:.3f} s) = {rate:.2f} points/s",
              file=sys.stderr)
        return rate

    results["load_average_at_start"] = os.getloadavg()

    sweep_options = dict(options, hysteresis=args.hysteresis)
    hyst_text = f"{args.hysteresis:g} rad"
    rates = {}
    for w in [int(x) for x in args.workers.split(",")]:
        seconds, cpu, ds = time_sweep(base, axes, w, args.repeat, sweep_options)
        failed = int((ds.status.values != 0).sum())
        rates[w] = add(f"vibrissa.sweep, {w} worker{'s' if w > 1 else ''}", "dual", n_points, seconds,
                       cpu, failed, f"best of {args.repeat}; hysteresis {hyst_text}")
        results.setdefault("sweep_summary", {"events_mean": float(np.nanmean(ds.events.values)),
                                             "accepted_mean": float(np.nanmean(ds.accepted.values)),
                                             "exits_mean": float(np.nanmean(ds.exits.values))})
    if 1 in rates and 2 in rates:
        results["scaling_2_over_1"] = rates[2] / rates[1]

    rng = np.random.default_rng(0)
    flat = grid_scenarios(base, **axes)
    pick = sorted(rng.choice(len(flat), size=min(args.sample, len(flat)), replace=False).tolist())
    sample = [flat[i] for i in pick]

    if not args.no_reference:
        # With the backend's default hysteresis (1e-10 rad) the dual law chatters along
        # |e| = lam with thousands of events per second, which the Python automaton cannot
        # afford; both sides of this comparison therefore use --ref-hysteresis.
        h = args.ref_hysteresis
        c0 = _cpu()
        seconds, n, failures = time_reference(sample, options, h)
        add("scipy solve_ivp Radau (tests/reference.py), per point", "dual", n, seconds, _cpu() - c0,
            len(failures), f"{n} sampled points, hysteresis {h:g} rad")
        results["reference_failures"] = failures
        t0, c0 = time.perf_counter(), _cpu()
        ds = sweep_points(sample, workers=1, hysteresis=h, **options)
        add("vibrissa.sweep_points, 1 worker, same points", "dual", n, time.perf_counter() - t0,
            _cpu() - c0, int((ds.status.values != 0).sum()),
            f"like-for-like with Radau (hysteresis {h:g} rad)")

    if not args.no_casadi:
        mono = [s.replace(adaptor="monotone") for s in sample]
        c0 = _cpu()
        seconds, n, failures, k_end = time_cvodes(mono, options)
        add("CasADi cvodes from Python, per point", "monotone", n, seconds, _cpu() - c0, len(failures),
            f"{n} sampled points; smooth monotone law (no events); integrator built once")
        t0, c0 = time.perf_counter(), _cpu()
        ds = sweep_points(mono, workers=1, **options)
        add("vibrissa.sweep_points, 1 worker, same points", "monotone", n, time.perf_counter() - t0,
            _cpu() - c0, int((ds.status.values != 0).sum()), "like-for-like with cvodes")
        ok = np.isfinite(k_end) & (ds.status.values == 0)
        if ok.any():
            rel = np.abs(ds.k_final.values[ok] - k_end[ok]) / np.maximum(np.abs(k_end[ok]), 1e-300)
            results["cvodes_vs_sweep_k_final_max_rel_diff"] = float(rel.max())

    print(f"\n{n_points}-point gamma x sigma x t_d sweep, foveal, t_end = {args.t_end:g} s, "
          f"rtol {options['rtol']:g}, atol {options['atol']:g}, {results['cores']} cores\n")
    print("| method | adaptor | points | wall (s) | CPU (s) | points/s | failed | note |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    for name, adaptor, n, seconds, cpu, rate, failed, note in rows:
        print(f"| {name} | {adaptor} | {n} | {seconds:.3f} | {cpu:.3f} | {rate:.2f} | {failed} | {note} |")
    print(f"\nload average at start: {', '.join(f'{v:.2f}' for v in results['load_average_at_start'])} "
          "(other processes on the machine slow the wall-clock rates and the scaling)")
    if "scaling_2_over_1" in results:
        print(f"\nscaling 2 workers / 1 worker: {results['scaling_2_over_1']:.2f}x")
    if "cvodes_vs_sweep_k_final_max_rel_diff" in results:
        print(f"k_final, cvodes vs sweep (monotone): max relative difference "
              f"{results['cvodes_vs_sweep_k_final_max_rel_diff']:.2e}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
