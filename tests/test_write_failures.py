"""A write that fails part-way (a full disk, here a file size limit) is an ordinary error.

Each case runs in a child process whose files may not grow beyond a few kB
(RLIMIT_FSIZE, SIGXFSZ ignored, so a write past it fails with EFBIG as on a full disk):
netCDF files written by HDF5 straight to such a file used to crash the interpreter
(SIGSEGV) after the OSError had been raised and caught.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

resource = pytest.importorskip("resource")

LIMIT = """
import resource, signal
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, resource.RLIM_INFINITY))
"""


def _child(code: str, cwd, limit: int = 4096) -> subprocess.CompletedProcess:
    script = LIMIT.format(limit=limit) + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-c", script], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_trajectory_save_netcdf_fails_cleanly(tmp_path):
    r = _child("""
        import vibrissa
        tr = vibrissa.simulate(vibrissa.Scenario.paper("foveal", "dual").replace(t_end=0.2))
        try:
            tr.save("x.nc")
        except OSError as exc:
            print("OSError", exc.errno)
        print("after")
    """, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["OSError", "27", "after"]
    assert not list(tmp_path.iterdir())  # no partial file under any name


def test_sweep_netcdf_final_write_fails_cleanly_and_keeps_the_points(tmp_path):
    code = """
        import vibrissa
        from vibrissa.sweeps import SweepAborted
        base = vibrissa.Scenario.paper("foveal").replace(t_end=0.05)
        try:
            vibrissa.sweep(base, gamma=list(range(1, 41)), out="s.nc", chunk=4, workers=1, transient=0.0)
        except SweepAborted as exc:
            print("SweepAborted", "resume=True" in str(exc))
        print("after")
    """
    r = _child(code, tmp_path, limit=8192)  # the parts fit, the final file does not
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["SweepAborted", "True", "after"]
    assert not (tmp_path / "s.nc").exists()
    # the points survive: without the limit, resume only assembles the file
    done = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import vibrissa
        base = vibrissa.Scenario.paper("foveal").replace(t_end=0.05)
        ds = vibrissa.sweep(base, gamma=list(range(1, 41)), out="s.nc", chunk=4, workers=1, transient=0.0,
                            resume=True)
        print(ds.sizes["gamma"])
    """)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["40"]


def test_cli_simulate_netcdf_out_fails_with_exit_status(tmp_path):
    from vibrissa import Scenario

    (tmp_path / "s.json").write_text(Scenario.paper("foveal", "dual").replace(t_end=0.2).to_json())
    r = _child("""
        from vibrissa.cli import main
        print("exit", main(["simulate", "--scenario", "s.json", "--out", "x.nc"]))
    """, tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split()[-2:] in (["exit", "1"], ["exit", "2"]), r.stdout
    assert "too large" in r.stderr.lower(), r.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


@pytest.mark.skipif(os.name != "posix", reason="RLIMIT_FSIZE")
def test_limit_is_effective(tmp_path):
    """The harness itself: a plain write past the limit fails in the child."""
    r = _child("""
        try:
            open("big", "wb").write(b"0" * 10000)
        except OSError as exc:
            print("OSError", exc.errno)
    """, tmp_path)
    assert r.stdout.split() == ["OSError", "27"], (r.stdout, r.stderr)
