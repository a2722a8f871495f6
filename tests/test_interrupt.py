"""Ctrl-C during a simulation: the runs stop after their current step, what they computed
is kept (SimulationInterrupted, a KeyboardInterrupt), and the steps before the stop are
those of the uninterrupted run."""
from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from vibrissa import Scenario, SimulationError, SimulationInterrupted, Trajectory, simulate, simulate_many
from vibrissa.simulation import _need_core, batch_arrays, core_keywords, core_options
from vibrissa.options import SolverOptions

LONG = Scenario.paper("foveal", "dual", t_end=60.0)  # ~1-2 s of work


def _ctrl_c_after(seconds: float) -> threading.Timer:
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def _batch(scenarios, cancel):
    params, codes, x0, t_end = batch_arrays(scenarios)
    opts = SolverOptions()
    return _need_core().simulate_batch(params, codes, x0, t_end, None, *core_options(opts), 2, cancel=cancel,
                                       **core_keywords(opts))


def test_a_set_flag_stops_every_run_at_once_with_its_status():
    recs = _batch([LONG, LONG.replace(adaptor="monotone")], np.ones(1, dtype=np.int32))
    for rec in recs:
        assert rec["status_name"] == "interrupted" and rec["t_stop"] == 0.0
        assert rec["message"] == "interrupted at t = 0"
    with pytest.raises(TypeError, match="cancel must be None or a writable int32 array"):
        _batch([LONG], np.ones(1, dtype=np.float64))
    with pytest.raises(TypeError, match="cancel must be None or a writable int32 array"):
        _batch([LONG], b"\0\0\0\0")  # read-only


def test_ctrl_c_stops_simulate_and_keeps_the_run_so_far():
    t0 = time.perf_counter()
    timer = _ctrl_c_after(0.3)
    with pytest.raises(SimulationInterrupted, match=r"simulation interrupted at t = ") as info:
        simulate(LONG)
    elapsed = time.perf_counter() - t0
    timer.join()
    assert isinstance(info.value, KeyboardInterrupt)
    part = info.value.trajectory
    assert part.status == "interrupted" and 0.0 < part.t[-1] < LONG.t_end
    assert elapsed < 0.3 + 0.5  # stopped within the wait slice and a step
    # the steps before the stop are the uninterrupted run's, bit for bit
    full = simulate(LONG)
    n = part.t.size
    assert np.array_equal(part.t, full.t[:n]) and np.array_equal(part.k, full.k[:n])
    assert np.array_equal(part.entries, full.entries[full.entries <= part.t[-1]])


def test_ctrl_c_stops_simulate_many_and_keeps_every_result():
    scenarios = [LONG.replace(t_end=0.05), LONG, LONG.replace(gamma=80.0)]
    timer = _ctrl_c_after(0.3)
    with pytest.raises(SimulationInterrupted, match=r"1 of 3 runs finished") as info:
        simulate_many(scenarios, workers=2)
    timer.join()
    res = info.value.results
    assert isinstance(res[0], Trajectory) and res[0].ok
    for r in res[1:]:
        assert isinstance(r, SimulationError) and r.reason == "interrupted"
        assert r.trajectory is not None and 0.0 < r.t < LONG.t_end


def test_ctrl_c_during_the_cli_simulate_saves_the_trajectory(tmp_path, capsys):
    import vibrissa
    from vibrissa.cli import main

    path = tmp_path / "long.json"
    path.write_text(LONG.to_json())
    out = tmp_path / "part.npz"
    timer = _ctrl_c_after(0.3)
    assert main(["simulate", "--scenario", str(path), "--out", str(out)]) == 130
    timer.join()
    err = capsys.readouterr().err
    assert "wrote the trajectory up to t = " in err and err.strip().endswith("interrupted")
    back = vibrissa.Trajectory.load(out)
    assert back.status == "interrupted" and 0.0 < back.t[-1] < LONG.t_end


def test_sigterm_during_the_cli_simulate_saves_the_trajectory_like_ctrl_c(tmp_path, capsys):
    import vibrissa
    from vibrissa.cli import main

    path = tmp_path / "long.json"
    path.write_text(LONG.to_json())
    out = tmp_path / "part.npz"
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    assert main(["simulate", "--scenario", str(path), "--out", str(out)]) == 130
    timer.join()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the default is back
    assert "wrote the trajectory up to t = " in capsys.readouterr().err
    back = vibrissa.Trajectory.load(out)
    assert back.status == "interrupted" and 0.0 < back.t[-1] < LONG.t_end


def test_under_an_application_handler_the_handler_decides(monkeypatch):
    """With a SIGINT handler of the application's own, it runs at once (the call waits in
    a runner thread): one that raises KeyboardInterrupt interrupts the run as Ctrl-C
    does, one that only records lets the run finish."""
    seen = []

    def raising(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    def recording(signum, frame):
        seen.append(signum)

    old = signal.signal(signal.SIGINT, raising)
    try:
        timer = _ctrl_c_after(0.3)
        with pytest.raises(SimulationInterrupted) as info:
            simulate(LONG)
        timer.join()
        assert seen == [signal.SIGINT] and info.value.trajectory.status == "interrupted"
        signal.signal(signal.SIGINT, recording)
        timer = _ctrl_c_after(0.3)
        tr = simulate(LONG.replace(t_end=30.0))
        timer.join()
        assert tr.ok and seen == [signal.SIGINT, signal.SIGINT]
    finally:
        signal.signal(signal.SIGINT, old)
