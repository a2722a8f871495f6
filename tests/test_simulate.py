"""The closed loop through the extension: events, hysteresis, threads, errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vibrissa import _core
from vibrissa.model import automaton as A
from vibrissa.model import parameters as P
from vibrissa.scenario import Scenario
from vibrissa.simulation import simulate, simulate_many
from vibrissa.trajectory import SimulationError, Trajectory


# ----------------------------------------------------------------------------- analytic events
def frozen_plant(adaptor, **changes):
    """No force, no gravity, a negligible adaptation gain: the rod stays at phi = 0
    (to ~1e-290 rad), so e(t) = -y_ref(t) = -A sin(2 pi f t) and every switching time
    is known in closed form."""
    base = dict(F_amp=0.0, gust_amp=0.0, g=0.0, gamma=1e-300, ref_amp=0.3, ref_freq=1.0,
                lam=0.2, t_end=3.0, adaptor=adaptor)
    base.update(changes)
    return Scenario(**base)


def crossings(A, f, level, t_end):
    """Times in (0, t_end] where A |sin(2 pi f t)| = level, split into rising and falling."""
    base = math.asin(level / A) / (2 * math.pi * f)
    half = 1.0 / (2 * f)
    rise, fall = [], []
    n = 0
    while n * half <= t_end:
        r, d = n * half + base, (n + 1) * half - base
        if 0 < r <= t_end:
            rise.append(r)
        if 0 < d <= t_end:
            fall.append(d)
        n += 1
    return np.array(rise), np.array(fall)


@pytest.mark.parametrize("h", [0.0, 1e-10, 1e-3])
def test_entries_and_exits_at_analytic_times(h):
    sc = frozen_plant("monotone")
    tr = simulate(sc, rtol=1e-8, atol=1e-12, hysteresis=h)
    exits, _ = crossings(0.3, 1.0, 0.2 + h, 3.0)
    _, entries = crossings(0.3, 1.0, 0.2, 3.0)
    assert tr.entries[0] == 0.0  # |e(0)| < lam: t = 0 counts as an entry
    np.testing.assert_allclose(tr.entries[1:], entries, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tr.exits, exits, rtol=0, atol=1e-10)
    assert np.all(np.abs(tr.phi) < 1e-200)


@pytest.mark.parametrize("excess", [1e-4, 1e-6, 1e-8, 1e-9, 1e-11])
def test_grazes_inside_one_step_are_found(excess):
    """|e| rises above lam by only `excess` at each peak of the reference: each
    excursion (3 us .. 14 ms long) lies inside one step (steps here are ~0.1 s), some
    right at a step's end, and every one is an exit followed by an entry."""
    A = 0.2 + excess
    sc = frozen_plant("monotone", ref_amp=A)
    tr = simulate(sc, rtol=1e-8, atol=1e-12, hysteresis=0.0)
    exits, entries = crossings(A, 1.0, 0.2, 3.0)
    assert np.diff(tr.t).max() > 5 * (entries[0] - exits[0])
    np.testing.assert_allclose(tr.exits, exits, atol=1e-9)
    np.testing.assert_allclose(tr.entries[1:], entries, atol=1e-9)


@pytest.mark.parametrize("rtol", [1e-4, 1e-6])
@pytest.mark.parametrize("excess", [1e-5, 1e-7])
def test_grazes_are_found_wherever_they_fall_in_the_step(rtol, excess):
    """The same grazes at 31 reference frequencies and loose tolerances, so that the peaks
    fall at every place between a step's samples (a graze search that skipped one of
    its sub-intervals missed every exit of some of these runs)."""
    A = 0.2 + excess
    for f in np.linspace(0.5, 2.0, 31):
        tr = simulate(frozen_plant("monotone", ref_amp=A, ref_freq=float(f)), rtol=rtol, atol=1e-12,
                      hysteresis=0.0)
        exits, _ = crossings(A, float(f), 0.2, 3.0)
        assert len(tr.exits) == len(exits), (f, rtol, excess)
        np.testing.assert_allclose(tr.exits, exits, atol=1e-8)


def test_decay_starts_after_dwell_and_exponent_switches():
    # dwell 0.1 s is shorter than the stay inside (0.232 s per half period): decay
    # starts exactly t_d after every entry; the dual law switches exponent at lam + 0.05
    sc = frozen_plant("dual", t_d=0.1, dual_switch=0.05)
    tr = simulate(sc, rtol=1e-8, atol=1e-12, hysteresis=0.0)
    _, entries = crossings(0.3, 1.0, 0.2, 3.0)
    entries = np.concatenate([[0.0], entries])
    np.testing.assert_allclose(tr.entries, entries, atol=1e-10)
    np.testing.assert_allclose(tr.decay_starts, entries + 0.1, atol=1e-12)
    up, down = crossings(0.3, 1.0, 0.25, 3.0)
    np.testing.assert_allclose(tr.exponent_switches, np.sort(np.concatenate([up, down])),
                               atol=1e-10)
    # the dwell expiry is hit by clipping the step: it is a step point exactly
    steps = simulate(sc, hysteresis=0.0)
    assert np.all(np.isin(steps.decay_starts, steps.t))


def test_exit_during_dwell_restarts_the_clock():
    # t_d = 0.3 s is longer than the stay inside: no decay ever starts
    tr = simulate(frozen_plant("decay", t_d=0.3), rtol=1e-8, atol=1e-12, hysteresis=0.0)
    assert tr.decay_starts.size == 0 and tr.exits.size == 6


# ----------------------------------------------------------------------------- paper cases
@pytest.mark.parametrize("mode", ["passive", "exploratory"])
@pytest.mark.parametrize("adaptor", ["monotone", "decay", "dual"])
def test_paper_cases_run_and_events_are_consistent(mode, adaptor):
    sc = Scenario.paper(mode, adaptor=adaptor, t_end=10.0)
    tr = simulate(sc)
    assert tr.status == "ok" and tr.t[0] == 0.0 and tr.t[-1] == 10.0
    assert np.all(np.diff(tr.t) > 0)
    assert np.all(np.isfinite(tr.state)) and np.all(np.isfinite(tr.u))
    # step points include every event point
    for times in (tr.entries, tr.exits, tr.decay_starts, tr.exponent_switches):
        assert np.all(np.isin(times, tr.t))
    # entries and exits alternate (an exit may share its time with the entry before it:
    # a zero-length substep when the recomputed state lies past the threshold)
    assert tr.entries[0] == 0.0  # these cases start at rest, inside the tube
    n_ex = tr.exits.size
    assert tr.entries.size in (n_ex, n_ex + 1)
    assert np.all(tr.entries[:n_ex] <= tr.exits)
    assert np.all(tr.exits[: tr.entries.size - 1] <= tr.entries[1:])
    # the gain never decreases under the monotone adaptor, and only decays otherwise
    if adaptor == "monotone":
        assert np.all(np.diff(tr.k) >= 0)
    st = tr.stats
    assert st["events"] == sum(getattr(tr, ev.record).size for ev in A.EVENTS)
    for key in ("accepted", "rejected", "nfev", "njev", "nlu"):
        assert st[key] >= 0
    assert st["accepted"] == len(tr.t) - 1 - st["immediate_events"] or st["accepted"] <= len(tr.t)


def test_located_events_lie_on_the_tube_boundary():
    """At each located entry the recomputed state has |e| = lam to far below the
    tolerance; at each exit |e| = lam + h; the outputs just before and after an entry lie
    on either side."""
    sc = Scenario.paper("exploratory", t_end=10.0)
    h = 1e-6
    tr = simulate(sc, rtol=1e-8, atol=1e-12, hysteresis=h)
    assert tr.entries.size > 3 and tr.exits.size > 3
    at_entries = simulate(sc, t_eval=tr.entries[1:], rtol=1e-8, atol=1e-12, hysteresis=h)
    at_exits = simulate(sc, t_eval=tr.exits, rtol=1e-8, atol=1e-12, hysteresis=h)
    # the located time is a root of the dense output; the recomputed state there differs
    # from it by the dense output's error, ~ the estimate's tolerance rtol
    assert np.abs(np.abs(at_entries.e) - sc.lam).max() < 1e-7
    assert np.abs(np.abs(at_exits.e) - sc.lam - h).max() < 1e-7
    # the stepping does not depend on t_eval: same events, bitwise
    for at in (at_entries, at_exits):
        np.testing.assert_array_equal(at.entries, tr.entries)
        np.testing.assert_array_equal(at.exits, tr.exits)


def test_t_eval_output_matches_step_points():
    sc = Scenario.paper("passive", adaptor="decay", t_end=5.0)
    steps = simulate(sc)
    sampled = simulate(sc, t_eval=steps.t)
    np.testing.assert_array_equal(sampled.phi, steps.phi)
    np.testing.assert_array_equal(sampled.k, steps.k)
    assert sampled.stats == steps.stats


@pytest.mark.slow
def test_foveal_closed_loop_converges_with_rtol():
    sc = Scenario.paper("foveal")
    t = np.linspace(0.0, 40.0, 4001)
    ref = simulate(sc, t_eval=t, rtol=1e-11, atol=1e-14)
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        tr = simulate(sc, t_eval=t, rtol=rtol, atol=rtol * 1e-3)
        errs.append(np.abs(tr.phi - ref.phi).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] < 1e-5 and errs[2] < 1e-7


# ----------------------------------------------------------------------------- threads
def test_results_are_bitwise_identical_for_any_thread_count():
    scs = [Scenario.paper(m, adaptor=a, t_end=4.0, k0=k0)
           for m in ("passive", "exploratory", "foveal")
           for a in ("monotone", "decay", "dual") for k0 in (0.0, 0.05)]
    t = np.linspace(0.0, 4.0, 201)
    runs = [simulate_many(scs, t_eval=t, workers=w) for w in (1, 2, 5)]
    steps = [simulate_many(scs, workers=w) for w in (1, 3)]
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            for name in ("phi", "dphi", "k", "e", "u", "entries", "exits", "decay_starts"):
                assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
            assert a.stats == b.stats
    for a, b in zip(*steps):
        assert a.t.tobytes() == b.t.tobytes() and a.u.tobytes() == b.u.tobytes()
    # one batch equals single runs
    single = simulate(scs[4], t_eval=t)
    assert single.k.tobytes() == runs[0][4].k.tobytes()


def test_simulate_many_returns_failures_in_place():
    scs = [Scenario.paper("passive", t_end=2.0), Scenario.paper("passive", t_end=2.0, k0=0.3)]
    out = simulate_many(scs, t_eval=[], k_max=0.2, workers=2)
    assert isinstance(out[0], Trajectory)
    assert isinstance(out[1], SimulationError) and out[1].reason == "k_max"


# ----------------------------------------------------------------------------- errors
def test_simulation_error_on_k_max():
    with pytest.raises(SimulationError) as info:
        simulate(Scenario.paper("passive"), k_max=0.005)
    err = info.value
    assert err.reason == "k_max" and 0 < err.t < 40
    assert err.state.shape == (3,) and abs(err.state[2]) > 0.005
    assert "k_max" in str(err)
    assert err.trajectory.t[-1] == err.t


def test_failed_run_saves_and_loads_its_status_and_message(tmp_path):
    """The partial trajectory of a failed run keeps its status and message in both file
    formats (a reloaded failure does not say 'ok')."""
    with pytest.raises(SimulationError) as info:
        simulate(Scenario.paper("foveal"), max_steps=100)
    tr = info.value.trajectory
    assert tr.status == "max_steps" and "max_steps" in tr.message
    for name in ("f.npz", "f.nc"):
        back = Trajectory.load(tr.save(tmp_path / name))
        assert (back.status, back.message) == (tr.status, tr.message)


def test_simulation_error_on_max_steps_and_events():
    with pytest.raises(SimulationError) as info:
        simulate(Scenario.paper("foveal"), max_steps=100)
    assert info.value.reason == "max_steps"
    with pytest.raises(SimulationError) as info:
        simulate(Scenario.paper("passive", adaptor="dual"), max_events=10)
    assert info.value.reason == "max_events"


def test_blow_up_is_reported_not_hung():
    # an unstable open loop (no adaptation worth the name) with a large push: phi runs
    # away and the integration ends with a status, never a NaN trajectory
    sc = Scenario.paper("passive", gamma=1e-12, phi0=1.0, dphi0=1e4, c=0.0, d=0.0, t_end=40.0)
    try:
        tr = simulate(sc, t_eval=np.linspace(0, 40, 11))
    except SimulationError as err:
        assert err.reason in ("step_too_small", "nonfinite", "max_steps")
        assert np.all(np.isfinite(err.state))
    else:
        assert np.all(np.isfinite(tr.phi))


@pytest.mark.parametrize("kwargs, match", [
    (dict(rtol=0.0), "rtol"), (dict(rtol=2.0), "rtol"), (dict(rtol="1e-6"), "rtol"),
    (dict(atol=-1.0), "atol"), (dict(atol=float("nan")), "atol"),
    (dict(hysteresis=-1e-9), "hysteresis"), (dict(hysteresis=float("inf")), "hysteresis"),
    (dict(max_steps=0), "max_steps"), (dict(max_steps=1.5), "max_steps"),
    (dict(max_events=0), "max_events"), (dict(k_max=0.0), "k_max"),
    (dict(t_eval=[0.5, 0.1]), "sorted"), (dict(t_eval=[0.0, 41.0]), "t_eval must lie"),
    (dict(t_eval=[[0.0]]), "1-D"), (dict(t_eval=[np.nan]), "finite"),
])
def test_invalid_options_name_the_option(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(Scenario.paper("passive"), **kwargs)


def test_invalid_workers_and_scenarios():
    with pytest.raises(ValueError, match="workers"):
        simulate_many([Scenario.paper("passive")], workers=0)
    with pytest.raises(ValueError, match="scenario"):
        simulate(object())


def core_args(n=1, **changes):
    p = np.tile(Scenario.paper("passive", t_end=1.0).to_vector(), (n, 1))
    args = dict(params=p, adaptors=np.zeros(n, dtype=np.int32), x0=np.zeros((n, 3)),
                t_end=np.ones(n), t_eval=None, rtol=1e-6, atol=1e-9, hysteresis=1e-10,
                max_steps=10000, k_max=1e12, max_events=1000, nthreads=1, stages=3)
    args.update(changes)
    return args


@pytest.mark.parametrize("changes, exc, match", [
    (dict(params=np.zeros((1, P.NP), dtype=np.float32)), TypeError, "params must have dtype float64"),
    (dict(params=np.zeros((1, P.NP + 1))), ValueError, "params must have shape"),
    (dict(params=np.zeros(P.NP)), ValueError, "params must have shape"),
    (dict(params=np.asfortranarray(np.zeros((2, P.NP)))), TypeError, "C-contiguous"),
    (dict(x0=np.zeros((1, 2))), ValueError, "x0 must have shape"),
    (dict(x0=np.array([[np.nan, 0.0, 0.0]])), ValueError, "x0 must be finite"),
    (dict(adaptors=np.zeros(1, dtype=np.float64)), TypeError, "adaptors must have dtype"),
    (dict(adaptors=np.array([7], dtype=np.int32)), ValueError, r"adaptors\[0\]"),
    (dict(adaptors=np.zeros(2, dtype=np.int32)), ValueError, "adaptors must have shape"),
    (dict(t_end=np.array([0.0])), ValueError, "t_end must be > 0"),
    (dict(t_end=np.array([np.inf])), ValueError, "t_end must be finite"),
    (dict(t_eval=np.array([0.0, 2.0])), ValueError, "t_eval must lie in"),
    (dict(t_eval=np.array([0.5, 0.2])), ValueError, "t_eval must be sorted"),
    (dict(t_eval=[0.1]), TypeError, "t_eval must be a C-contiguous float64"),
    (dict(rtol=0.0), ValueError, "rtol"),
    (dict(atol=np.nan), ValueError, "atol"),
    (dict(hysteresis=-1.0), ValueError, "hysteresis"),
    (dict(max_steps=0), ValueError, "max_steps"),
    (dict(nthreads=0), ValueError, "nthreads"),
    (dict(stages=4), ValueError, "stages must be 3 or 5, got 4"),
    (dict(stages=0), TypeError, r"needs stages=3 or stages=5"),
])
def test_core_argument_validation(changes, exc, match):
    with pytest.raises(exc, match=match):
        _core.simulate_batch(**core_args(**changes))


def test_core_accepts_int64_adaptors_and_empty_batches():
    out = _core.simulate_batch(**core_args(adaptors=np.zeros(1, dtype=np.int64)))
    assert out[0]["status"] == 0
    empty = core_args(0)
    assert _core.simulate_batch(**empty) == []


def test_malformed_trajectory_files_are_value_errors(tmp_path):
    """Trajectory.load refuses what Trajectory.save did not write, naming the problem."""
    tr = simulate(Scenario.paper("passive", adaptor="dual", t_end=0.05))
    for name in ("good.npz", "good.nc"):
        back = Trajectory.load(tr.save(tmp_path / name))
        assert back.modes == tr.modes and np.array_equal(back.mode_times, tr.mode_times)
    good = dict(np.load(tmp_path / "good.npz"))

    def variant(name, **change):
        data = {k: v for k, v in {**good, **change}.items() if v is not None}
        np.savez(tmp_path / name, **data)
        return tmp_path / name

    cases = {
        variant("no_scenario.npz", scenario=None): r"not a trajectory written by Trajectory.save \(KeyError",
        variant("no_t.npz", t=None): r"not a trajectory written by Trajectory.save \(TypeError",
        variant("short_t.npz", t=good["t"][:3]): r"not a consistent trajectory: phi has shape",
        variant("modes.npz", modes=np.array("5")): r"not a trajectory written by Trajectory.save",
        variant("metrics.npz", metrics=np.array("[1]")): r"metrics must be a JSON object",
        variant("options.npz", options=np.array("null")): r"stats and options must be JSON objects",
    }
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "cut.npz").write_bytes((tmp_path / "good.npz").read_bytes()[:200])
    np.save(tmp_path / "array.npy", np.zeros(3))
    (tmp_path / "array.npy").rename(tmp_path / "array.npz")
    for name in ("empty.npz", "cut.npz", "array.npz"):
        cases[tmp_path / name] = r"not a trajectory written by Trajectory.save"
    for path, match in cases.items():
        with pytest.raises(ValueError, match=match):
            Trajectory.load(path)
    with pytest.raises(OSError):
        Trajectory.load(tmp_path / "missing.npz")


def test_intervals_check_their_arguments():
    tr = simulate(Scenario.paper("passive", adaptor="dual", t_end=0.05))
    assert tr.intervals(inside=np.bool_(False)) == tr.intervals(inside=False)
    for bad, match in ((dict(inside="yes"), r"inside must be True or False"),
                       (dict(inside=False, t_end=float("nan")), r"t_end must be finite and >= 0"),
                       (dict(inside=False, t_end=-1.0), r"t_end must be finite and >= 0")):
        with pytest.raises(ValueError, match=match):
            tr.intervals(**bad)


def test_save_refuses_a_folder_or_an_empty_name(tmp_path):
    tr = simulate(Scenario.paper("passive", t_end=0.05))
    for bad in (tmp_path, str(tmp_path) + "/", "", tmp_path / ".nc"):
        with pytest.raises(ValueError, match=r"a trajectory is saved to a file FILE.npz or FILE.nc"):
            tr.save(bad)
    assert list(tmp_path.iterdir()) == []


def test_simulation_errors_survive_pickling():
    """They cross process boundaries (multiprocessing, concurrent.futures, dask): with
    keyword-only fields the default unpickling failed, and a Pool hung on it."""
    import pickle

    from vibrissa.trajectory import SimulationInterrupted

    with pytest.raises(SimulationError) as info:
        simulate(Scenario.paper("foveal", "dual", t_end=0.3), max_steps=10)
    err = info.value
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is SimulationError and str(back) == str(err)
    assert (back.t, back.reason, back.message) == (err.t, err.reason, err.message)
    np.testing.assert_array_equal(back.state, err.state)
    np.testing.assert_array_equal(back.trajectory.k, err.trajectory.k)
    intr = pickle.loads(pickle.dumps(SimulationInterrupted("stop", results=[err])))
    assert str(intr) == "stop" and intr.results[0].reason == err.reason


def test_a_failed_run_in_a_process_pool_reaches_the_caller():
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as pool:
        fut = pool.submit(simulate, Scenario.paper("foveal", "dual", t_end=0.3), max_steps=10)
        with pytest.raises(SimulationError, match="max_steps|step attempts") as info:
            fut.result(timeout=120)
    assert info.value.reason == "max_steps"


def test_intervals_stay_within_t_end_and_the_run():
    tr = simulate(Scenario.paper("passive", t_end=2.0))
    full = tr.intervals(inside=False)
    assert len(full) >= 2
    total = sum(b - a for a, b in tr.intervals(inside=True, t_end=5.0) + tr.intervals(inside=False, t_end=5.0))
    assert total == pytest.approx(2.0, rel=1e-12)  # the run's [0, 2 s], not [0, 5 s]
    cut = full[0][0] + 0.5 * (full[0][1] - full[0][0])   # inside the first excursion
    assert tr.intervals(inside=False, t_end=cut) == [(full[0][0], cut)]
    assert tr.intervals(inside=False, t_end=0.0) == []
    assert tr.intervals(inside=False, t_end=5.0) == full  # not past the run's end
    both = tr.intervals(inside=True, t_end=cut) + tr.intervals(inside=False, t_end=cut)
    assert sum(b - a for a, b in both) == pytest.approx(cut, rel=1e-12)
    with pytest.raises(TypeError, match="modes must be a mode name or a list"):
        tr.intervals(modes=3)


@pytest.mark.parametrize("change", [dict(phi0=1e300), dict(dphi0=1e300)])
def test_a_start_beyond_double_range_names_the_start(change):
    with pytest.raises(SimulationError, match="not finite") as info:
        simulate(Scenario.paper("foveal", "dual", t_end=0.5, **change))
    assert info.value.reason == "bad_input" and "tolerances" not in str(info.value)


def test_loading_a_file_that_is_not_netcdf_is_a_value_error(tmp_path):
    (tmp_path / "junk.nc").write_bytes(b"not a netCDF file at all")
    with pytest.raises(ValueError, match="not a trajectory written by Trajectory.save"):
        Trajectory.load(tmp_path / "junk.nc")


def test_simulate_many_checks_every_plant_before_any_run(monkeypatch):
    """A plant refused after another group had been integrated threw that work away."""
    calls = []
    monkeypatch.setattr(_core, "simulate_batch", lambda *a, **k: calls.append(1) or [])
    rod = Scenario.paper("foveal", "dual", t_end=0.3)
    tip = Scenario.paper("exploratory", plant="elastic:2:tip", t_end=0.3)   # not of class (2)
    for order in ([rod, tip], [tip, rod]):
        with pytest.raises(ValueError, match="is not of class"):
            simulate_many(order, workers=1)
    assert calls == []


def test_t_eval_at_an_event_time_holds_the_new_modes_outputs():
    """docs/hybrid.md, "Outputs at events": at an event the outputs are the right limit,
    also where a t_eval time is the event time (u jumps where decay starts)."""
    sc = Scenario.paper("exploratory", "decay", t_end=10.0)
    tr = simulate(sc)
    te = tr.decay_starts[0]
    at = np.flatnonzero(tr.t == te)
    ev = simulate(sc, t_eval=np.array([0.0, te, sc.t_end]))
    assert ev.u[1] == pytest.approx(tr.u[at[-1]], rel=1e-12)
    # the jump is real: just before the event the old mode's u is measurably different
    before = simulate(sc, t_eval=np.array([0.0, np.nextafter(te, 0.0), sc.t_end]))
    assert abs(before.u[1] - ev.u[1]) > 1e-3 * abs(ev.u[1])


def test_a_failed_runs_intervals_end_where_it_stopped():
    sc = Scenario.paper("foveal", "dual", t_end=1.0)
    with pytest.raises(SimulationError) as info:
        simulate(sc, t_eval=np.linspace(0.0, 1.0, 101), max_steps=300)
    part = info.value.trajectory
    assert 0.0 < info.value.t < 1.0 and part.t_stop == info.value.t
    ends = [b for _, b in part.intervals(inside=True) + part.intervals(inside=False)]
    assert max(ends) == info.value.t  # where it stopped: not t_end, nor the last sample before
    assert part.t[np.isfinite(part.phi)][-1] < info.value.t


@pytest.mark.parametrize("t_eval", [[], [0.0, 0.5], [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]])
def test_a_failed_runs_intervals_end_where_it_stopped_whatever_the_samples(t_eval, tmp_path):
    """The mode sequence is known up to the stop (t = 0.41 s here), with no samples, one at
    0 only, or the last one before the stop; and so it is after a save and a load."""
    from vibrissa import Trajectory, simulate_many

    sc = Scenario.paper("foveal", "monotone", t_end=0.5)
    r = simulate_many([sc], t_eval=t_eval, k_max=0.006)[0]
    assert isinstance(r, SimulationError) and 0.4 < r.trajectory.t_stop < 0.5
    intervals = r.trajectory.intervals(inside=False)
    assert len(intervals) == len(simulate(sc.replace(t_end=r.trajectory.t_stop)).intervals(inside=False))
    assert intervals[-1][1] == r.trajectory.t_stop
    for name in ("t.npz", "t.nc"):
        back = Trajectory.load(r.trajectory.save(tmp_path / name))
        assert back.t_stop == r.trajectory.t_stop and back.intervals(inside=False) == intervals
