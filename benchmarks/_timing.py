"""Shared helpers of the benchmark scripts: median timing, instruction counts and relative
deviations."""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def timed(fn, repeat):
    """Median wall time (s) of ``repeat`` calls of ``fn`` and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def deviation(a, b, signals=("phi", "k", "u")):
    """max over ``signals`` of |a - b| / max|b| (relative to b's largest magnitude)."""
    return max(float(np.abs(np.asarray(getattr(a, n)) - getattr(b, n)).max()
                     / max(np.abs(getattr(b, n)).max(), 1e-300)) for n in signals)


def instructions(code: str, args: list[str], tag: str, env: dict | None = None) -> int:
    """Machine instructions executed inside the extension's ``simulate_batch`` while
    ``python -c code *args`` runs (valgrind's callgrind, collection toggled on that
    function only): a count that does not depend on the machine's load. ``tag`` names the
    callgrind output file (in the temporary folder, removed afterwards)."""
    out = Path(tempfile.gettempdir()) / f"cg.{os.getpid()}.{tag}"
    try:
        subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=simulate_batch",
                        f"--callgrind-out-file={out}", sys.executable, "-c", code, *args],
                       env=env, check=True, capture_output=True, cwd=tempfile.gettempdir())
        for line in out.read_text().splitlines():
            if line.startswith("summary:") or line.startswith("totals:"):
                return int(line.split()[1])
        raise RuntimeError(f"no instruction count in {out}")
    finally:
        out.unlink(missing_ok=True)
