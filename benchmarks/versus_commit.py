"""This checkout against an earlier commit, side by side in one run.

    python benchmarks/versus_commit.py [REV] [--repeat 5] [--horizon 40]

Builds REV (default ``60b43f5``, the last commit before the automaton became data) into
a temporary folder (git worktree + ``pip install --target``), then alternates the same
workloads in fresh processes of this checkout's installed package and of REV's:

* ``simulate``: the nine paper cases (mode x adaptor) over ``--horizon`` s, one after
  the other, per case the median of ``--inner`` calls;
* ``sweep``: 24 foveal dual points (gamma x sigma) over 25 s on 2 threads.

Prints per workload the median over ``--repeat`` alternations of both, the ratio
(this / REV) and the spread (min..max ratio over the alternations).

``--instructions``: instead of timing, count the machine instructions executed inside
the extension's ``simulate_batch`` (valgrind's callgrind, ``--toggle-collect``) for each
paper case over ``--horizon`` s: a count does not depend on the load of the machine, so
it compares the two builds on a shared machine without noise. ``--metrics``: the runs
compute the run metrics too (the observer every sweep point runs).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import instructions as count_instructions  # noqa: E402  (benchmarks/_timing.py)

ROOT = Path(__file__).resolve().parents[1]

WORKLOAD = r'''
import json, statistics, sys, time
import vibrissa
horizon, inner = float(sys.argv[1]), int(sys.argv[2])
out = {}
for mode in ("passive", "exploratory", "foveal"):
    for adaptor in ("monotone", "decay", "dual"):
        sc = vibrissa.Scenario.paper(mode, adaptor, t_end=horizon)
        vibrissa.simulate(sc)
        ts = []
        for _ in range(inner):
            t0 = time.perf_counter(); tr = vibrissa.simulate(sc); ts.append(time.perf_counter() - t0)
        out[f"{mode}/{adaptor}"] = statistics.median(ts)
base = vibrissa.Scenario.paper("foveal", "dual", t_end=25.0)
t0 = time.perf_counter()
vibrissa.sweep(base, gamma=[10.0, 20.0, 50.0, 100.0, 150.0, 200.0], sigma=[0.05, 0.1, 0.2, 0.5], workers=2)
out["sweep 24 foveal dual"] = time.perf_counter() - t0
print(json.dumps(out))
'''


INSTRUCTIONS = r'''
import sys
import vibrissa
horizon = float(sys.argv[1])
case = sys.argv[2].split("/")
extra = {"metrics": True} if sys.argv[3] == "1" else {}  # (REVs of any age take the plain call)
vibrissa.simulate(vibrissa.Scenario.paper(case[0], case[1], t_end=horizon), **extra)
'''

CASES = [f"{m}/{a}" for m in ("passive", "exploratory", "foveal") for a in ("monotone", "decay", "dual")]


def instructions(site: Path | None, horizon: float, case: str, metrics: bool = False) -> int:
    """Instructions executed in simulate_batch for one case (callgrind), with the run
    metrics observer if ``metrics``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if site is not None:
        env["PYTHONPATH"] = str(site)
    tag = f"{case.replace('/', '_')}.{'rev' if site else 'this'}"
    return count_instructions(INSTRUCTIONS, [str(horizon), case, "1" if metrics else "0"], tag, env)


def build(rev: str, tmp: Path) -> Path:
    tree, site = tmp / "tree", tmp / "site"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True,
                   capture_output=True)
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(tree)], check=True)
    return site


def run(site: Path | None, horizon: float, inner: int) -> dict[str, float]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if site is not None:  # REV's package first on the path, ahead of the installed one
        env["PYTHONPATH"] = str(site)
    res = subprocess.run([sys.executable, "-c", WORKLOAD, str(horizon), str(inner)], env=env, check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    return json.loads(res.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", nargs="?", default="60b43f5")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--inner", type=int, default=3)
    ap.add_argument("--horizon", type=float, default=40.0)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--instructions", action="store_true", help="count instructions (callgrind) instead")
    ap.add_argument("--metrics", action="store_true",
                    help="with --instructions: the runs compute the run metrics (simulate(..., metrics=True))")
    args = ap.parse_args()
    if args.instructions:
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d)
            try:
                site = build(args.rev, tmp)
                print(f"{'case':24s} {'this (Ir)':>14s} {args.rev + ' (Ir)':>14s} {'ratio':>7s}")
                tot = [0, 0]
                for case in CASES:
                    a = instructions(None, args.horizon, case, args.metrics)
                    b = instructions(site, args.horizon, case, args.metrics)
                    tot[0] += a
                    tot[1] += b
                    print(f"{case:24s} {a:14d} {b:14d} {a / b:7.4f}", flush=True)
                print(f"{'all nine':24s} {tot[0]:14d} {tot[1]:14d} {tot[0] / tot[1]:7.4f}")
            finally:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "tree")],
                               capture_output=True)
        return
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        try:
            site = build(args.rev, tmp)
            rows: dict[str, list[tuple[float, float]]] = {}
            for i in range(args.repeat):
                old = run(site, args.horizon, args.inner)
                new = run(None, args.horizon, args.inner)
                for key in new:
                    rows.setdefault(key, []).append((new[key], old[key]))
                print(f"alternation {i + 1}/{args.repeat} done", file=sys.stderr)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "tree")],
                           capture_output=True)
    print(f"{'workload':28s} {'this (ms)':>10s} {args.rev + ' (ms)':>14s} {'ratio':>7s} {'ratio range':>14s}")
    table = {}
    for key, pairs in rows.items():
        new_m = statistics.median(p[0] for p in pairs)
        old_m = statistics.median(p[1] for p in pairs)
        ratios = [a / b for a, b in pairs]
        table[key] = {"this_s": new_m, "rev_s": old_m, "ratio": new_m / old_m,
                      "ratio_min": min(ratios), "ratio_max": max(ratios)}
        print(f"{key:28s} {1e3 * new_m:10.2f} {1e3 * old_m:14.2f} {new_m / old_m:7.3f} "
              f"{min(ratios):6.3f}..{max(ratios):.3f}")
    total_new = sum(v["this_s"] for k, v in table.items() if "/" in k)
    total_old = sum(v["rev_s"] for k, v in table.items() if "/" in k)
    print(f"{'nine cases, sum of medians':28s} {1e3 * total_new:10.2f} {1e3 * total_old:14.2f} "
          f"{total_new / total_old:7.3f}")
    print(f"load average: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    if args.json:
        Path(args.json).write_text(json.dumps({"rev": args.rev, "rows": table}, indent=2))


if __name__ == "__main__":
    main()
