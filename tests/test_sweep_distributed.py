"""Sweeps on dask.distributed (issue 11): ``sweep(..., client=...)`` and the CLI's
``--scheduler`` / ``--cluster``, on a LocalCluster of 2 worker processes (one thread each).

- the dataset equals the local threaded sweep bitwise (grid and point list, any chunk,
  a Client or an address);
- a worker killed mid-sweep (its process, by PID) is replaced by its nanny, and the sweep
  completes with the same bits;
- the client killed mid-sweep (a subprocess, SIGKILL): ``resume=True`` afterwards runs
  exactly the missing chunks on the cluster (the task stream shows which) and gives the
  same bits; the chunks saved before are not rewritten;
- the scheduler killed mid-sweep: the sweep stops in one line with the saved points, and
  resuming on another cluster gives the same bits.

Tiny grid, 2-s horizons: the whole file takes some 20-40 s on a shared 2-core machine.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import dask
import distributed  # vibrissa[distributed], in requirements.lock: installed by `make test`

from vibrissa.cli import main
from vibrissa.scenario import Scenario
from vibrissa.sweeps import SweepAborted, grid_scenarios, store, sweep, sweep_points
from vibrissa.sweeps.backend import METRICS

BASE = Scenario.paper("foveal", adaptor="dual", t_end=2.0, gust_time=1.0, gust_width=0.15)
AXES = dict(gamma=[10.0, 50.0, 120.0], sigma=[0.05, 0.2, 0.8], t_d=[0.25, 1.0])
N = 18
KW = dict(transient=0.5)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster, set_as_default=False) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


@pytest.fixture(scope="module")
def reference():
    """The local threaded sweep (C threads in this process, no dask)."""
    ds = sweep(BASE, workers=2, **KW, **AXES)
    assert (ds.status.values == 0).all(), ds.message.values
    return ds


def same(a, b) -> None:
    assert a.status.dims == b.status.dims
    for d in a.status.dims:
        assert a[d].values.tolist() == b[d].values.tolist()
    for v in list(METRICS) + ["status"]:
        assert np.array_equal(a[v].values, b[v].values, equal_nan=True), v
    assert a.message.values.tolist() == b.message.values.tolist()
    # everything but the provenance of the run itself (when and by which call it was made)
    when = {"date_created", "history"}
    assert {k: v for k, v in a.attrs.items() if k not in when} == {k: v for k, v in b.attrs.items() if k not in when}


def part_ranges(out: Path) -> dict[tuple[int, int], tuple[int, int]]:
    """(start, stop) -> (inode, mtime_ns) of every part on disk."""
    found = {}
    for p in store.parts_dir(out).glob("part-*.npz"):
        a, b = (int(x) for x in re.findall(r"\d{10}", p.name))
        st = p.stat()
        found[(a, b)] = (st.st_ino, st.st_mtime_ns)
    return found


def computed_ranges(stream) -> list[tuple[int, int]]:
    """The point ranges of the vibrissa chunk tasks in a dask task stream."""
    out = []
    for task in stream.data:
        m = re.fullmatch(r"vibrissa-chunk-[0-9a-f]{12}-[0-9a-f]{8}-(\d+)-(\d+)", str(task["key"]))
        if m:
            out.append((int(m.group(1)), int(m.group(2))))
    return out


def covers(ranges, n: int) -> np.ndarray:
    hit = np.zeros(n, dtype=int)
    for a, b in ranges:
        hit[a:b] += 1
    return hit


# ----------------------------------------------------------------------------- same bits
def test_cluster_sweep_equals_the_local_threaded_sweep_bitwise(client, reference, tmp_path):
    seen = []
    out = tmp_path / "d.zarr"
    with distributed.get_task_stream(client) as ts:
        ds = sweep(BASE, client=client, out=out, progress=lambda d, t: seen.append(d), **KW, **AXES)
    same(ds, reference)
    same(store.open_dataset(out), reference)
    assert not store.parts_dir(out).exists()
    ran = computed_ranges(ts)
    assert len(ran) > 1 and (covers(ran, N) == 1).all()  # chunks were tasks, each point once
    assert seen[0] == 0 and seen[-1] == N and len(seen) == len(ran) + 1  # one report per task

    # any chunk size, C threads per task, in memory, a scheduler address instead of a Client
    same(sweep(BASE, client=client, chunk=5, workers=2, **KW, **AXES), reference)
    same(sweep(BASE, client=client.scheduler.address, chunk=7, **KW, **AXES), reference)
    flat = grid_scenarios(BASE, **AXES)
    pts = sweep_points(flat, client=client, chunk=4, **KW)
    for m in METRICS:
        assert np.array_equal(pts[m].values, reference[m].values.ravel(), equal_nan=True), m


def test_cluster_sweep_of_an_elastic_plant_equals_the_local_sweep(client):
    """A shipped plant's sweep (its own extension module) on the workers: same bits."""
    base = BASE.replace(plant="elastic:2", t_end=3.0)
    axes = dict(k_bend=[0.005, 0.0132, 0.05], gamma=[20.0, 80.0])
    local = sweep(base, workers=2, **KW, **axes)
    assert (local.status.values == 0).all(), local.message.values
    same(sweep(base, client=client, chunk=2, **KW, **axes), local)


def test_cluster_sweep_over_plants_equals_the_local_sweep(client):
    """A plant axis: every chunk size, also those that would straddle two plants, gives
    the local sweep's bits (a task holds points of one plant)."""
    base = BASE.replace(t_end=0.5)
    axes = dict(gamma=[20.0, 80.0, 150.0], plant=["rod", "elastic:2"])
    local = sweep(base, workers=2, **KW, **axes)
    assert (local.status.values == 0).all(), local.message.values
    for chunk in (2, 4, None):
        same(sweep(base, client=client, chunk=chunk, **KW, **axes), local)
    pts = [base.replace(plant=p, gamma=g) for g in (20.0, 80.0) for p in ("rod", "elastic:2", "rod")]
    same(sweep_points(pts, client=client, chunk=5, **KW), sweep_points(pts, workers=2, **KW))


def test_cluster_arguments_are_checked_before_any_file(tmp_path, client):
    out = tmp_path / "s.zarr"
    with pytest.raises(TypeError, match="client must be a dask.distributed.Client or a scheduler address"):
        sweep(BASE, client=5, out=out, **AXES)
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        sweep(BASE, client=client, workers=0, out=out, **AXES)
    with pytest.raises(ConnectionError, match=r"cannot connect to the dask scheduler at 'tcp://127.0.0.1:1'"), \
            dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        sweep(BASE, client="tcp://127.0.0.1:1", out=out, **AXES)
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- a worker dies
def test_a_worker_killed_mid_sweep_is_replaced_and_the_sweep_completes(client, reference, tmp_path):
    before = client.run(os.getpid)
    victim = sorted(before.values())[0]
    killed = []

    def progress(done, total):
        if done >= 2 and not killed:  # mid-sweep: every worker has chunks in flight
            os.kill(victim, signal.SIGKILL)
            killed.append(done)

    out = tmp_path / "w.zarr"
    ds = sweep(BASE, client=client, out=out, chunk=1, progress=progress, **KW, **AXES)
    assert killed and killed[0] < N
    same(ds, reference)
    same(store.open_dataset(out), reference)
    client.wait_for_workers(2, timeout=60)
    after = client.run(os.getpid)
    assert victim not in after.values() and len(after) == 2  # the nanny started a new one
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)


def test_ctrl_c_saves_the_finished_tasks_cancels_the_rest_and_resumes(client, reference, tmp_path):
    out = tmp_path / "i.zarr"

    sent = []

    def progress(done, total):
        if done >= 2 and not sent:  # one Ctrl-C
            sent.append(done)
            os.kill(os.getpid(), signal.SIGINT)
    with pytest.raises(KeyboardInterrupt, match=r"(\d+) of 18 points are saved in .*resume=True") as exc:
        sweep(BASE, client=client, out=out, chunk=1, progress=progress, **KW, **AXES)
    saved = sum(b - a for a, b in part_ranges(out))
    assert f"{saved} of 18 points" in str(exc.value) and 2 <= saved < N
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    same(sweep(BASE, client=client, out=out, resume=True, **KW, **AXES), reference)


def test_a_worker_with_another_vibrissa_refuses_the_chunk(client):
    from vibrissa.sweeps import cluster

    fut = client.submit(cluster.evaluate_chunk, 0, 0, np.zeros((0, 67)), np.zeros(0), np.zeros((0, 3)),
                        np.zeros(0), {}, 0.5, 1, ("other", "metrics"), pure=False)
    with pytest.raises(RuntimeError, match=r"the client expects \['other', 'metrics'\]: install the same "
                                           "vibrissa wheel on the workers"):
        fut.result()


def test_results_of_a_worker_with_another_vibrissa_version_are_refused(client, monkeypatch):
    from vibrissa import provenance

    monkeypatch.setattr(provenance, "version", lambda: "0.0.0+other")  # the client's side only
    with pytest.raises(RuntimeError, match=r"has vibrissa .*, the client 0.0.0\+other: install the same"):
        sweep(BASE.replace(t_end=0.2), client=client, gamma=[10.0, 20.0], **KW)


# ----------------------------------------------------------------------------- the client dies
CHILD = textwrap.dedent(r"""
    import json, sys, time
    from vibrissa.scenario import Scenario
    from vibrissa.sweeps import sweep
    # pause after each saved chunk, so that the parent's SIGKILL lands mid-sweep
    sweep(Scenario.from_json(sys.argv[1]), client=sys.argv[2], out=sys.argv[3], chunk=1,
          transient=0.5, progress=lambda done, total: time.sleep(0.3) if done else None,
          **json.loads(sys.argv[4]))
""")


def test_the_client_killed_mid_sweep_resumes_computing_only_the_missing_chunks(client, reference, tmp_path):
    out = tmp_path / "c.zarr"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, BASE.to_json(), client.scheduler.address,
                             str(out), json.dumps(AXES)], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while len(part_ranges(out)) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no chunk was saved within 120 s"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    saved = part_ranges(out)
    assert 2 <= len(saved) < N and not out.exists()
    missing = store.PartsStore(out).missing(N)

    seen = []
    with distributed.get_task_stream(client) as ts:
        ds = sweep(BASE, client=client, out=out, resume=True, chunk=1,
                   progress=lambda d, t: seen.append(d), **KW, **AXES)
    ran = computed_ranges(ts)
    assert seen[0] == N - sum(b - a for a, b in missing)  # what was saved is not computed
    hit = covers(ran, N)
    assert (hit[covers(missing, N) > 0] >= 1).all()  # every missing point was computed ...
    assert (hit[covers(saved, N) > 0] == 0).all()     # ... and no saved one
    same(ds, reference)
    same(store.open_dataset(out), reference)


# ----------------------------------------------------------------------------- the scheduler dies
def test_the_scheduler_killed_mid_sweep_stops_in_one_line_and_resumes_elsewhere(client, reference, tmp_path):
    bindir = Path(sys.executable).parent
    info = tmp_path / "scheduler.json"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sched = subprocess.Popen([str(bindir / "dask"), "scheduler", "--port", "0", "--no-dashboard",
                              "--scheduler-file", str(info)], **quiet)
    work = None
    try:
        deadline = time.monotonic() + 60
        while not info.exists():
            assert sched.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        address = json.loads(info.read_text())["address"]
        work = subprocess.Popen([str(bindir / "dask"), "worker", address, "--nthreads", "1",
                                 "--no-dashboard"], **quiet)
        killed = []

        def progress(done, total):
            if done >= 2 and not killed:
                os.kill(sched.pid, signal.SIGKILL)
                killed.append(time.monotonic())

        out = tmp_path / "s.zarr"
        with pytest.raises(SweepAborted) as exc:
            sweep(BASE, client=address, out=out, chunk=1, progress=progress, **KW, **AXES)
        assert time.monotonic() - killed[0] < 30
        msg = str(exc.value)
        assert "\n" not in msg and address in msg
        saved = sum(b - a for a, b in part_ranges(out))
        assert f"the sweep stopped: the connection to the dask scheduler {address} was lost; " \
               f"{saved} of {N} points are saved in" in msg
        assert msg.endswith("run again with resume=True to complete it")
        assert "--resume" in exc.value.cli
    finally:
        for p in (work, sched):
            if p is not None:
                p.kill()
                p.wait()
    same(sweep(BASE, client=client, out=out, resume=True, **KW, **AXES), reference)


# ----------------------------------------------------------------------------- CLI
CLI = ["sweep", "--mode", "foveal", "--adaptor", "dual", "--t-end", "2", "--gust-time", "1",
       "--gust-width", "0.15", "--transient", "0.5", "--gamma", "10,50,120", "--sigma", "0.05,0.2,0.8",
       "--t-d", "0.25,1"]


def test_cli_scheduler_and_local_cluster(client, reference, tmp_path, capsys):
    out = tmp_path / "a.zarr"
    assert main(CLI + ["--scheduler", client.scheduler.address, "--chunk", "3", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert f"dask: the scheduler {client.scheduler.address}, 2 workers with 2 threads now; dashboard http" in cap.err
    assert "sweep: 18/18 points (100.0%)" in cap.err and "= 18 points, 0 failed" in cap.out
    same(store.open_dataset(out), reference)

    out = tmp_path / "b.nc"
    assert main(CLI + ["--cluster", "local:1", "--quiet", "--out", str(out)]) == 0
    assert "dask: a LocalCluster of 1 worker processes, 1 workers with 1 threads now" in capsys.readouterr().err
    same(store.open_dataset(out), reference)

    assert main(CLI + ["--cluster", "slurm", "--out", str(tmp_path / "c.zarr")]) == 2
    assert "only local[:N]" in capsys.readouterr().err
    assert main(CLI + ["--cluster", "local:0", "--out", str(tmp_path / "c.zarr")]) == 2
    assert "N must be an integer from 1 to 4096" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(CLI + ["--cluster", "local", "--scheduler", "tcp://x:1", "--out", str(tmp_path / "c.zarr")])
    assert not (tmp_path / "c.zarr").exists() and not (tmp_path / "c.zarr.parts").exists()


def test_ctrl_c_at_the_terminal_with_a_local_cluster_is_one_message(tmp_path):
    """A terminal's Ctrl-C goes to the whole process group, the LocalCluster's worker
    processes included: they ignore it (each printed a KeyboardInterrupt traceback), the
    sweep saves what is finished and exits 130 with its one message."""
    cmd = [sys.executable, "-m", "vibrissa", "sweep", "--cluster", "local:1", "--chunk", "1",
           "--gamma", "10:200:40", "--mode", "foveal", "--adaptor", "dual", "--t-end", "2",
           "--transient", "0.5", "--out", str(tmp_path / "s.zarr")]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                         start_new_session=True,  # its own process group, as a terminal's job
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    err = []
    for line in p.stderr:  # wait until a chunk is saved
        err.append(line)
        if re.search(r"sweep: [1-9]\d*/40 points", line):
            break
    os.killpg(p.pid, signal.SIGINT)
    text = "".join(err) + p.stderr.read()  # to the end: the process has exited
    p.wait(timeout=120)
    p.stdout.close()
    assert p.returncode == 130, text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text and "CancelledError" not in text, text
    m = re.search(r"sweep interrupted; (\d+) of 40 points are saved in", text)
    assert m and 1 <= int(m.group(1)) < 40, text


def test_a_plant_registered_on_the_client_only_is_refused_for_worker_processes(client):
    """The workers (other processes) never saw the registration: they refused every task
    with 'unknown plant', after the sweep had started."""
    from user_plants import spring_rod
    from vibrissa import plants

    mine = plants.register(spring_rod("client_only_rod"))
    try:
        base = Scenario.paper("exploratory", plant=mine.name, t_end=0.2)
        with pytest.raises(ValueError, match="registered in this process only.*LocalCluster\\(processes=False\\)"):
            sweep(base, k_base=[1e-3, 2e-3], client=client)
    finally:
        plants.unregister(mine)
