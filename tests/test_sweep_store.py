"""Sweep persistence: zarr/netCDF output, refusal to overwrite, manifest check, resume after
an exception, Ctrl-C, a kill between the final write and the cleanup, and SIGKILL."""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from vibrissa.scenario import Scenario
from vibrissa.sweeps import SweepExistsError, sweep
from vibrissa.sweeps import backend as sweeps_backend
from vibrissa.sweeps import store
from vibrissa.sweeps.backend import METRICS

M = len(METRICS)
BASE = Scenario.paper("foveal", adaptor="dual", t_end=3.0)
AXES = dict(gamma=[10.0, 20.0, 30.0, 40.0], sigma=[0.1, 0.5, 0.9])


def fake_row(s: Scenario) -> np.ndarray:
    h = int(hashlib.sha256(s.to_json(sort_keys=True).encode()).hexdigest()[:12], 16)
    return s.gamma + 1e3 * s.sigma + np.arange(M) + (h % 9973) / 9973


class Backend:
    """Deterministic stand-in for vibrissa.sweeps.backend.evaluate; ``on_call(i)`` runs at call i."""

    def __init__(self, on_call=None, fail_point=None):
        self.calls = 0
        self.points = 0
        self.on_call = on_call
        self.fail_point = fail_point

    def __call__(self, scenarios, **options):
        self.calls += 1
        if self.on_call:
            self.on_call(self.calls)
        self.points += len(scenarios)
        metrics = np.array([fake_row(s) for s in scenarios]).reshape(len(scenarios), M)
        status = np.zeros(len(scenarios), dtype=np.int64)
        messages = [""] * len(scenarios)
        for i, s in enumerate(scenarios):
            if self.fail_point and self.fail_point(s):
                status[i], messages[i], metrics[i] = 3, f"failed at gamma={s.gamma}", np.nan
        return sweeps_backend.BatchResult(metrics, status, messages)


@pytest.fixture
def backend(monkeypatch):
    b = Backend()
    monkeypatch.setattr(sweeps_backend, "evaluate", b)
    return b


def same(a: xr.Dataset, b: xr.Dataset) -> None:
    assert a.status.dims == b.status.dims
    for d in a.status.dims:
        assert a[d].values.tolist() == b[d].values.tolist()
    for v in list(METRICS) + ["status"]:
        assert np.array_equal(a[v].values, b[v].values, equal_nan=True), v
    assert [str(m) for m in a.message.values.ravel()] == [str(m) for m in b.message.values.ravel()]


def parts(out: Path) -> list[str]:
    d = store.parts_dir(out)
    return sorted(p.name for p in d.glob("part-*.npz")) if d.exists() else []


# ----------------------------------------------------------------------------- output files
@pytest.mark.parametrize("suffix", [".zarr", ".nc"])
def test_output_is_readable_by_xarray_with_the_grid_dimensions(backend, tmp_path, suffix):
    out = tmp_path / f"s{suffix}"
    ds = sweep(BASE, out=out, chunk=5, **AXES)
    assert out.exists() and not store.parts_dir(out).exists()
    opened = xr.open_zarr(out) if suffix == ".zarr" else xr.open_dataset(out, engine="h5netcdf")
    with opened:
        assert opened.e_rms.dims == ("gamma", "sigma")
        assert opened.gamma.values.tolist() == AXES["gamma"]
        same(opened.load(), ds)
        assert Scenario.from_json(opened.attrs["base"]) == BASE
        assert json.loads(opened.attrs["axes"]) == ["gamma", "sigma"]
    same(store.open_dataset(out), sweep(BASE, **AXES))


def test_existing_output_is_refused_unless_resume_or_overwrite(backend, tmp_path):
    out = tmp_path / "s.zarr"
    first = sweep(BASE, out=out, **AXES)
    calls = backend.calls
    with pytest.raises(SweepExistsError, match=r"s.zarr' exists; pass resume=True .* overwrite=True"):
        sweep(BASE, out=out, **AXES)
    again = sweep(BASE, out=out, resume=True, **AXES)  # complete already: no work
    assert backend.calls == calls
    same(again, first)
    with pytest.raises(ValueError, match=r"refusing to resume .*axes"):
        sweep(BASE, out=out, resume=True, gamma=[10.0], sigma=[0.1])
    replaced = sweep(BASE, out=out, overwrite=True, gamma=[10.0], sigma=[0.1])
    assert store.open_dataset(out).sizes == replaced.sizes == {"gamma": 1, "sigma": 1}


def _crash_on(n):
    def on_call(i):
        if i == n:
            raise RuntimeError("machine on fire")
    return on_call


def test_resume_after_a_crash_computes_only_the_missing_points(backend, tmp_path):
    out = tmp_path / "s.nc"
    backend.on_call = _crash_on(3)
    with pytest.raises(RuntimeError, match="machine on fire"):
        sweep(BASE, out=out, chunk=4, **AXES)
    assert not out.exists()
    assert parts(out) == ["part-0000000000-0000000004.npz", "part-0000000004-0000000008.npz"]
    with pytest.raises(SweepExistsError, match="interrupted sweep is stored"):
        sweep(BASE, out=out, chunk=4, **AXES)
    backend.on_call, backend.points = None, 0
    seen = []
    resumed = sweep(BASE, out=out, chunk=3, resume=True, progress=lambda d, t: seen.append(d), **AXES)
    assert backend.points == 4 and seen == [8, 11, 12]  # chunk size may change on resume
    same(resumed, sweep(BASE, **AXES))
    same(store.open_dataset(out), resumed)
    assert not store.parts_dir(out).exists()


@pytest.mark.parametrize("change,what", [
    (dict(rtol=1e-8), r"options.rtol \(stored 1e-06, requested 1e-08\)"),
    (dict(transient=1.0), r"transient \(stored 5.0, requested 1.0\)"),
    (dict(max_steps=1000), r"options.max_steps \(stored 10000000, requested 1000\)"),
    (dict(base=BASE.replace(kappa=2.0)), r"base.kappa \(stored 1.0, requested 2.0\)"),
    (dict(axes=dict(gamma=[10.0, 20.0, 30.0, 41.0], sigma=AXES["sigma"])), r"axes"),
])
def test_resume_of_a_different_sweep_is_refused_naming_the_difference(backend, tmp_path, change, what):
    out = tmp_path / "s.zarr"
    backend.on_call = _crash_on(2)
    with pytest.raises(RuntimeError):
        sweep(BASE, out=out, chunk=4, **AXES)
    backend.on_call, before = None, backend.calls
    kwargs = dict(rtol=1e-6, transient=5.0)
    kwargs.update({k: v for k, v in change.items() if k not in ("base", "axes")})
    with pytest.raises(ValueError, match=r"refusing to resume .*" + what):
        sweep(change.get("base", BASE), out=out, resume=True, **kwargs, **change.get("axes", AXES))
    assert backend.calls == before
    sweep(BASE, out=out, resume=True, **AXES)  # the right sweep still resumes


def test_ctrl_c_saves_the_current_chunk_then_stops(backend, tmp_path):
    out = tmp_path / "s.zarr"
    backend.on_call = lambda i: os.kill(os.getpid(), signal.SIGINT) if i == 2 else None
    with pytest.raises(KeyboardInterrupt, match=r"8 of 12 points are saved .*resume=True"):
        sweep(BASE, out=out, chunk=4, **AXES)
    assert len(parts(out)) == 2 and not out.exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    backend.on_call, backend.points = None, 0
    same(sweep(BASE, out=out, chunk=4, resume=True, **AXES), sweep(BASE, **AXES))
    assert backend.points == 4 + 12


def test_second_ctrl_c_stops_at_once_losing_only_the_current_chunk(backend, tmp_path):
    out = tmp_path / "s.zarr"

    def twice(i):  # two presses during the chunk (signals sent together may merge into one)
        if i == 2:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
    backend.on_call = twice
    with pytest.raises(KeyboardInterrupt):
        sweep(BASE, out=out, chunk=4, **AXES)
    assert parts(out) == ["part-0000000000-0000000004.npz"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_kill_between_final_write_and_cleanup_is_completed_by_resume(backend, tmp_path, monkeypatch):
    out = tmp_path / "s.zarr"

    def killed(self):
        raise SystemExit("killed")
    monkeypatch.setattr(store.PartsStore, "remove", killed)
    with pytest.raises(SystemExit):
        sweep(BASE, out=out, chunk=5, **AXES)
    assert out.exists() and len(parts(out)) == 3
    monkeypatch.undo()
    monkeypatch.setattr(sweeps_backend, "evaluate", backend)
    backend.points = 0
    with pytest.raises(SweepExistsError):
        sweep(BASE, out=out, **AXES)
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))
    assert backend.points == 12  # only the in-memory comparison sweep computed anything
    assert not store.parts_dir(out).exists()


def test_leftover_temporaries_are_ignored_and_unreadable_parts_named(backend, tmp_path):
    out = tmp_path / "s.zarr"
    backend.on_call = _crash_on(2)
    with pytest.raises(RuntimeError):
        sweep(BASE, out=out, chunk=6, **AXES)
    pdir = store.parts_dir(out)
    (pdir / "part-0000000006-0000000012.npz.tmpab12").write_bytes(b"half a file")
    backend.on_call = None
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))

    backend.on_call = _crash_on(backend.calls + 2)
    with pytest.raises(RuntimeError):
        sweep(BASE, out=out, chunk=6, overwrite=True, **AXES)
    (pdir / "part-0000000000-0000000006.npz").write_bytes(b"garbage")
    backend.on_call = None
    with pytest.raises(ValueError, match=r"part-0000000000-0000000006.npz' is unreadable"):
        sweep(BASE, out=out, resume=True, **AXES)


def test_a_second_process_on_the_same_sweep_is_refused(backend, tmp_path):
    out = tmp_path / "s.zarr"
    backend.on_call = _crash_on(2)
    with pytest.raises(RuntimeError):
        sweep(BASE, out=out, chunk=6, **AXES)
    holder = store.PartsStore(out)
    holder.acquire()  # a separate open file description conflicts like another process
    try:
        backend.on_call = None
        with pytest.raises(ValueError, match="another process is running the sweep"):
            sweep(BASE, out=out, resume=True, **AXES)
    finally:
        holder.release()
    sweep(BASE, out=out, resume=True, **AXES)


def test_failed_points_survive_storage(tmp_path, monkeypatch):
    b = Backend(fail_point=lambda s: s.gamma == 20.0)
    monkeypatch.setattr(sweeps_backend, "evaluate", b)
    ds = store.open_dataset(sweep(BASE, out=tmp_path / "s.nc", **AXES) and tmp_path / "s.nc")
    assert (ds.status.sel(gamma=20.0).values == 3).all()
    assert ds.message.sel(gamma=20.0, sigma=0.5).item() == "failed at gamma=20.0"
    assert (ds.status.sel(gamma=30.0).values == 0).all()


# ----------------------------------------------------------------------------- SIGKILL, real backend
KILL_BASE = Scenario.paper("foveal", adaptor="dual", t_end=2.0, gust_time=1.0, gust_width=0.15)
KILL_AXES = dict(gamma=[10.0, 50.0, 120.0], sigma=[0.05, 0.2, 0.8], t_d=[0.25, 1.0])

CHILD = r"""
import json, sys, time
from vibrissa.scenario import Scenario
from vibrissa.sweeps import sweep
base = Scenario.from_json(sys.argv[1])
axes = json.loads(sys.argv[2])
# pause after each saved chunk, so that the parent's SIGKILL lands mid-sweep
sweep(base, out=sys.argv[3], chunk=2, workers=2, transient=0.5,
      progress=lambda done, total: time.sleep(0.25) if done else None, **axes)
"""


def test_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_result(tmp_path):
    out = tmp_path / "killed.zarr"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, KILL_BASE.to_json(), json.dumps(KILL_AXES),
                             str(out)], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not parts(out):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no chunk was saved within 120 s"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    done = parts(out)
    assert 1 <= len(done) < 9 and not out.exists()
    resumed = sweep(KILL_BASE, out=out, resume=True, chunk=2, workers=2, transient=0.5, **KILL_AXES)
    fresh = sweep(KILL_BASE, workers=1, chunk=18, transient=0.5, **KILL_AXES)
    assert (fresh.status.values == 0).all(), fresh.message.values
    same(resumed, fresh)
    same(store.open_dataset(out), fresh)
