"""Throughput of the parameter sweeps against per-point Python integrators.

A gamma x sigma x t_d grid (10 x 10 x 10 = 1000 points by default) of the paper's 40-s
foveal case with the dual adaptor is evaluated by ``vibrissa.sweep`` with 1 and 2
workers. A sampled subset of the same points is integrated

- by the independent scipy reference of the closed loop (``tests/reference.py``:
  ``solve_ivp(method='Radau')`` per smooth mode, the automaton in Python, same
  adaptor, same tolerances; both it and the sweep backend use the exit hysteresis
  ``--ref-hysteresis`` there, because at the default hysteresis the dual law's bounce
  sequences and sliding oscillation take the Python automaton minutes per point), and
- by CasADi's CVODES called once per point from Python. CVODES has no switching
  logic here, so it integrates the model's *monotone* law kdot = gamma max(0, |e| - lam)^2,
  which is smooth (C^1) and needs no events; for a like-for-like number the sweep backend is
  timed on the same monotone points too.

``--earlier`` also times the earlier method (physical coordinates, hysteresis 1e-10 rad),
``--sliding-off`` the default with the two-exponent adaptor's slide mode off and
``--radau9`` the default with ``method="radau9"`` (Radau IIA with 5 stages), each on the
same grid in the same run, with the ratios of points/s.

With ``--distributed`` it measures the dask path instead (vibrissa[distributed]), in one
run on one grid (default 6 x 6 x 6 = 216 points of the 10-s foveal dual case), the three
paths taking turns ``--repeat`` times:

- points/s of the local threaded path (1 and 2 C threads) and of ``sweep(client=...)`` on a
  LocalCluster of 2 worker processes with one thread each (the same bits are checked);
- the distributed path's overhead per chunk: ``--probe`` chunks of one trivial point
  (t_end = 1 ms) run through ``sweep_points(client=..., chunk=1)``; the overhead is the
  worker-slot time not spent in the task, (slots x wall - sum of task times) / chunks,
  i.e. scheduling, transfer, result handling and the client's write of the part; also the
  round-trip latency of one task at a time, the bytes sent per point and the time to
  write a part;
- scaling efficiency: the cluster's points/s over 2 x those of 1 local thread.

Medians of ``--repeat`` runs (the machine is shared).

Run:  python benchmarks/bench_sweep.py [--n 10] [--sample 5] [--earlier] [--sliding-off] [--radau9]
                                      [--json FILE]
      python benchmarks/bench_sweep.py --distributed [--dist-n 6] [--dist-t-end 10] [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the independent reference lives with the tests
sys.path.insert(0, str(ROOT / "benchmarks"))
from _methods import EARLIER  # noqa: E402  (benchmarks/_methods.py)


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


# ----------------------------------------------------------------------------- distributed
def _task_seconds(stream) -> list[float]:
    """Time each vibrissa chunk task spent computing in its worker (dask task stream)."""
    out = []
    for task in stream.data:
        if str(task["key"]).startswith("vibrissa-chunk-"):
            out += [s["stop"] - s["start"] for s in task["startstops"] if s["action"] == "compute"]
    return out


def bench_distributed(args) -> int:
    import pickle

    import distributed

    from vibrissa.scenario import Scenario
    from vibrissa.sweeps import backend, cluster, store, sweep, sweep_points
    from vibrissa.sweeps.backend import METRICS

    options = dict(rtol=1e-6, atol=1e-9)
    base = Scenario.paper("foveal", adaptor="dual", t_end=args.dist_t_end)
    axes = grid_axes(args.dist_n)
    n = args.dist_n ** 3
    res = {"machine": platform.platform(), "cores": os.cpu_count(), "points": n,
           "t_end": args.dist_t_end, "repeat": args.repeat, "load_average_at_start": os.getloadavg()}

    def same(a, b):
        return all(np.array_equal(a[v].values, b[v].values, equal_nan=True) for v in list(METRICS) + ["status"])

    def new_cluster():
        lc = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None)
        client = distributed.Client(lc, set_as_default=False)
        client.wait_for_workers(2)
        # warm the workers (imports, the extension loaded) outside the timings
        sweep_points([base.replace(t_end=1e-3)] * 2, client=client, chunk=1)
        return lc, client

    def timed(fn):
        t0 = time.perf_counter()
        out = fn()
        return time.perf_counter() - t0, out

    print(f"{n}-point grid, foveal dual, t_end = {args.dist_t_end:g} s; medians of {args.repeat} "
          "interleaved runs", file=sys.stderr)
    sweep(base.replace(t_end=0.1), workers=1, gamma=[10.0, 20.0])  # imports, extension loaded
    # The three paths take turns, so that the machine's varying load (it is shared) falls on
    # all of them alike; the cluster is started before and stopped after its own run only,
    # so that its idle processes do not slow the local runs.
    w1_all, w2_all, wc_all, comp_all, tasks_all, idle_all, start_all = [], [], [], [], [], [], []
    equal = True
    for r in range(args.repeat):
        w1, ref = timed(lambda: sweep(base, workers=1, **options, **axes))
        w2, ds2 = timed(lambda: sweep(base, workers=2, **options, **axes))
        t0 = time.perf_counter()
        lc, client = new_cluster()
        start_all.append(time.perf_counter() - t0)
        slots = sum(client.nthreads().values())
        with distributed.get_task_stream(client) as ts:
            wc, dsc = timed(lambda: sweep(base, client=client, **options, **axes))
        client.close()
        lc.close()
        busy = _task_seconds(ts)
        equal = equal and same(ref, ds2) and same(ref, dsc)
        w1_all.append(w1), w2_all.append(w2), wc_all.append(wc)
        comp_all.append(sum(busy))
        tasks_all.append(len(busy))
        idle_all.append((slots * wc - sum(busy)) / max(1, len(busy)))
        print(f"  run {r + 1}: local 1 thread {w1:.2f} s, 2 threads {w2:.2f} s, LocalCluster "
              f"{wc:.2f} s ({len(busy)} tasks, {sum(busy):.2f} s computing)", file=sys.stderr)
    w1, w2, wc = (statistics.median(x) for x in (w1_all, w2_all, wc_all))
    res["bitwise_equal"] = bool(equal)
    res["cluster_start_s"] = statistics.median(start_all)
    # the real sweep's overhead: worker-slot time not spent computing, per task (includes
    # the tail where one slot waits for the other's last chunk)
    res["grid_tasks"] = statistics.median(tasks_all)
    res["grid_idle_slot_s_per_task"] = statistics.median(idle_all)
    res["grid_task_compute_per_point_s"] = statistics.median(comp_all) / n

    lc, client = new_cluster()
    slots = sum(client.nthreads().values())
    with lc, client:
        # per-chunk overhead: K chunks of one trivial point against one chunk of all K, both
        # with the store (as a real sweep); the difference over K - 1 is what a chunk costs
        # beyond its computation, in wall time of the whole pipeline on this machine
        trivial = [Scenario.paper("passive", adaptor="monotone", t_end=1e-3, gamma=1.0 + i)
                   for i in range(args.probe)]

        def probe(chunk, where):
            t0 = time.perf_counter()
            with tempfile.TemporaryDirectory() as tmp:
                sweep_points(trivial, chunk=chunk, out=Path(tmp) / "p.zarr", **where)
            return time.perf_counter() - t0

        over_c, over_l, busy_c = [], [], []
        for _ in range(args.repeat):
            with distributed.get_task_stream(client) as ts:
                t_many = probe(1, dict(client=client))
            busy_c.append(statistics.median(_task_seconds(ts)))
            over_c.append((t_many - probe(args.probe, dict(client=client))) / (args.probe - 1))
            over_l.append((probe(1, dict(workers=1)) - probe(args.probe, dict(workers=1))) / (args.probe - 1))
        # one task at a time: the round trip of a single chunk
        params, codes, x0, t_end = backend.point_arrays(trivial[:1])
        args_task = (0, 1, params, codes, x0, t_end, {**options}, 0.5, 1, tuple(METRICS))
        lat = []
        for i in range(max(10, args.probe // 10)):
            t0 = time.perf_counter()
            client.submit(cluster.evaluate_chunk, *args_task, pure=False).result()
            lat.append(time.perf_counter() - t0)
        big = backend.point_arrays(trivial[:100])
        res["bytes_in_per_point"] = len(pickle.dumps(big)) / 100
        out_one = cluster.evaluate_chunk(0, 100, *big, {**options}, 0.5, 1, tuple(METRICS))
        res["bytes_out_per_point"] = len(pickle.dumps(out_one)) / 100
    # the store's work per chunk in the client: writing the part (atomic, fsynced) as the
    # chunk completes, and checking + reading it when the sweep is assembled
    with tempfile.TemporaryDirectory() as tmp:
        ps = store.PartsStore(Path(tmp) / "w.zarr")
        ps.dir.mkdir()
        m = np.zeros((64, len(METRICS)))
        wt, rt = [], []
        for i in range(50):
            t0 = time.perf_counter()
            ps.write_part(64 * i, 64 * (i + 1), m, np.zeros(64, dtype=np.int64), [""] * 64, "x")
            wt.append(time.perf_counter() - t0)
        for i in range(50):
            t0 = time.perf_counter()
            ps.read_part(64 * i, 64 * (i + 1), len(METRICS))
            rt.append(time.perf_counter() - t0)

    rate1, rate2, ratec = n / w1, n / w2, n / wc
    res.update({
        "local_1_thread": {"wall_s": w1, "walls": w1_all, "points_per_s": rate1},
        "local_2_threads": {"wall_s": w2, "walls": w2_all, "points_per_s": rate2},
        "cluster_2x1": {"wall_s": wc, "walls": wc_all, "points_per_s": ratec},
        "point_cost_s": w1 / n,
        "grid_task_compute_runs_s": comp_all,
        "efficiency_vs_2x_local_1_thread": ratec / (2 * rate1),
        "cluster_over_local_2_threads": ratec / rate2,
        "local_2_threads_over_1": rate2 / rate1,
        "chunk_overhead_s": statistics.median(over_c),
        "chunk_overhead_runs_s": over_c,
        "local_chunk_overhead_s": statistics.median(over_l),
        "local_chunk_overhead_runs_s": over_l,
        "probe_chunks": args.probe,
        "probe_task_compute_s": statistics.median(busy_c),
        "task_round_trip_s": statistics.median(lat),
        "part_write_s": statistics.median(wt),
        "part_read_s": statistics.median(rt),
    })
    print()
    print(f"{n}-point gamma x sigma x t_d sweep (foveal, dual, t_end = {args.dist_t_end:g} s, rtol 1e-6), "
          f"{res['cores']} cores, medians of {args.repeat} runs\n")
    print("| path | wall (s) | points/s | runs (s) |")
    print("|---|---:|---:|---|")
    for name, key in [("local threaded, 1 thread", "local_1_thread"),
                      ("local threaded, 2 threads", "local_2_threads"),
                      ("dask LocalCluster, 2 workers x 1 thread", "cluster_2x1")]:
        r = res[key]
        print(f"| {name} | {r['wall_s']:.2f} | {r['points_per_s']:.2f} | "
              f"{', '.join(f'{w:.2f}' for w in r['walls'])} |")
    print(f"\nbitwise equal (local 1 thread, 2 threads, cluster): {res['bitwise_equal']}")
    print(f"per-point cost (1 thread): {1e3 * res['point_cost_s']:.1f} ms")
    print(f"scaling efficiency, cluster / (2 x local 1 thread): {res['efficiency_vs_2x_local_1_thread']:.2f}; "
          f"cluster / local 2 threads: {res['cluster_over_local_2_threads']:.2f}; "
          f"local 2 threads / 1 thread: {res['local_2_threads_over_1']:.2f}")
    print(f"grid sweep on the cluster: {res['grid_tasks']:g} tasks, computing "
          f"{1e3 * res['grid_task_compute_per_point_s']:.1f} ms per point in the workers; idle "
          f"worker-slot time {1e3 * res['grid_idle_slot_s_per_task']:.1f} ms per task (overhead + tail)")
    print(f"per-chunk overhead ({args.probe} one-point chunks vs one chunk of {args.probe}, with the store): "
          f"cluster {1e3 * res['chunk_overhead_s']:.2f} ms (runs: "
          f"{', '.join(f'{1e3 * o:.2f}' for o in over_c)}), local {1e3 * res['local_chunk_overhead_s']:.2f} ms "
          f"(runs: {', '.join(f'{1e3 * o:.2f}' for o in over_l)}); a one-point task computes for "
          f"{1e3 * res['probe_task_compute_s']:.2f} ms")
    print(f"one task at a time: round trip {1e3 * res['task_round_trip_s']:.2f} ms; "
          f"sent {res['bytes_in_per_point']:.0f} B/point, returned {res['bytes_out_per_point']:.0f} B/point; "
          f"the store per chunk: writing a part {1e3 * res['part_write_s']:.2f} ms, reading it back "
          f"{1e3 * res['part_read_s']:.2f} ms")
    print(f"LocalCluster start: {res['cluster_start_s']:.2f} s; load average at start: "
          f"{', '.join(f'{v:.2f}' for v in res['load_average_at_start'])}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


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
    ap.add_argument("--earlier", action="store_true",
                    help="also time the earlier method (coordinates=physical, hysteresis 1e-10) on the grid")
    ap.add_argument("--sliding-off", action="store_true",
                    help="also time the default with the dual adaptor's slide mode off (sliding='off')")
    ap.add_argument("--radau9", action="store_true",
                    help="also time the default with method='radau9' on the same grid")
    ap.add_argument("--no-casadi", action="store_true", help="skip CasADi CVODES")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--distributed", action="store_true",
                    help="measure the dask path instead (local vs a 2-worker LocalCluster, overheads)")
    ap.add_argument("--dist-n", type=int, default=6, help="--distributed: values per axis (default 6)")
    ap.add_argument("--dist-t-end", type=float, default=10.0, help="--distributed: horizon (s, default 10)")
    ap.add_argument("--probe", type=int, default=200,
                    help="--distributed: one-point chunks for the overhead (default 200)")
    args = ap.parse_args(argv)
    if args.distributed:
        args.repeat = max(args.repeat, 1) if "--repeat" in (argv or sys.argv) else 3
        return bench_distributed(args)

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
    if args.sliding_off:
        # the same law with its oscillation about the sliding offset resolved throughout
        unslid = dict(sweep_options, sliding="off")
        for w in [int(x) for x in args.workers.split(",")]:
            seconds, cpu, ds = time_sweep(base, axes, w, args.repeat, unslid)
            failed = int((ds.status.values != 0).sum())
            r = add(f"vibrissa.sweep, sliding off, {w} worker{'s' if w > 1 else ''}", "dual", n_points,
                    seconds, cpu, failed, f"the slide mode off; hysteresis {hyst_text}")
            if w in rates:
                results.setdefault("sliding_on_over_off", {})[w] = rates[w] / r
                print(f"  sliding on / off points/s, {w} worker(s): {rates[w] / r:.2f}", file=sys.stderr)
    rates9 = {}
    if args.radau9:
        # the same runs with the 5-stage method
        for w in [int(x) for x in args.workers.split(",")]:
            seconds, cpu, ds = time_sweep(base, axes, w, args.repeat, dict(sweep_options, method="radau9"))
            failed = int((ds.status.values != 0).sum())
            rates9[w] = add(f"vibrissa.sweep, radau9, {w} worker{'s' if w > 1 else ''}", "dual", n_points,
                            seconds, cpu, failed, f"method radau9; hysteresis {hyst_text}")
            if w in rates:
                results.setdefault("radau9_over_default", {})[w] = rates9[w] / rates[w]
                print(f"  radau9 / default points/s, {w} worker(s): {rates9[w] / rates[w]:.2f}", file=sys.stderr)
    if args.earlier:
        # the earlier method for the same grid, in the same run: the two-exponent law in
        # physical coordinates with the hysteresis that kept it cheap (docs/hybrid.md)
        earlier = dict(options, **EARLIER)
        for w in [int(x) for x in args.workers.split(",")]:
            seconds, cpu, ds = time_sweep(base, axes, w, args.repeat, earlier)
            failed = int((ds.status.values != 0).sum())
            r = add(f"vibrissa.sweep, earlier method, {w} worker{'s' if w > 1 else ''}", "dual", n_points,
                    seconds, cpu, failed, "physical coordinates, hysteresis 1e-10 rad")
            if w in rates:
                results.setdefault("tube_over_earlier", {})[w] = rates[w] / r
                print(f"  tube / earlier points/s, {w} worker(s): {rates[w] / r:.2f}", file=sys.stderr)
            if w in rates9:
                results.setdefault("radau9_over_earlier", {})[w] = rates9[w] / r
                print(f"  radau9 / earlier points/s, {w} worker(s): {rates9[w] / r:.2f}", file=sys.stderr)

    rng = np.random.default_rng(0)
    flat = grid_scenarios(base, **axes)
    pick = sorted(rng.choice(len(flat), size=min(args.sample, len(flat)), replace=False).tolist())
    sample = [flat[i] for i in pick]

    if not args.no_reference:
        # At the default hysteresis the dual law's bounce sequences and its oscillation
        # about the sliding offset take the Python automaton minutes per point; both
        # sides of this comparison therefore use --ref-hysteresis.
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
