"""Run metrics and gust detectability (docs/metrics.md).

The reference implementation (tests/metrics_reference.py) is checked on synthetic
signals with known answers; the package's metrics (computed in C during the integration)
are checked against it on simulated runs, and shown to be the same numbers from
simulate, simulate_many and sweep."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import metrics_reference as M
from vibrissa.scenario import Scenario

T = np.linspace(0.0, 40.0, 80001)   # 2 kHz grid: contains every integer and half-integer time


def compact_bump(t, centre, half_width):
    """(1 - x^2)^2 for |x| < 1, x = (t - centre)/half_width; 0 elsewhere; peak 1 at centre."""
    x = (t - centre) / half_width
    return np.where(np.abs(x) < 1, (1 - x * x) ** 2, 0.0)


def test_windows_with_the_papers_numbers():
    assert M.gust_window(20.0, 1.0) == (17.0, 23.0)
    assert M.comparison_windows(20.0, 1.0, 5.0, 40.0) == [(5.0, 11.0), (11.0, 17.0), (23.0, 29.0), (29.0, 35.0)]
    # the quick 25-s horizon keeps only the windows before the gust
    assert M.comparison_windows(20.0, 1.0, 5.0, 25.0) == [(5.0, 11.0), (11.0, 17.0)]
    assert M.comparison_windows(20.0, 0.5, 5.0, 40.0)[0] == (6.5, 9.5)   # G = [18.5, 21.5], W = 3
    assert M.comparison_windows(20.0, 1.0, 12.0, 24.0) == []


def test_compact_bump_on_a_cosine_gives_one_plus_half_the_height():
    # cos(2 pi t) swings over [-1, 1] in every window (range 2); the bump of height A,
    # supported on (19, 21), sits on the cosine's maximum at t = 20 and vanishes at the
    # cosine's minima 17.5, 18.5, ...: ptp on G = 2 + A, so D = 1 + A/2 exactly.
    for A in (0.5, 3.0):
        q = np.cos(2 * np.pi * T) + A * compact_bump(T, 20.0, 1.0)
        D = M.gust_detectability(T, q, gust_time=20.0, gust_width=1.0)
        assert D == pytest.approx(1 + A / 2, rel=1e-12)


def test_gaussian_bump_on_a_cosine_matches_the_hand_computation():
    # Max in G: 1 + 3 at t = 20. Min in G: at the cosine minimum nearest to G's ends,
    # t = 17.5 or 22.5: -1 + 3 exp(-2.5^2) to first order (moving the minimum changes
    # the value only at second order in the small bump slope). The largest comparison
    # range is in [23, 29]: from 1 + 3 exp(-9) at t = 23 to -1 + 3 exp(-12.25) at 23.5.
    q = np.cos(2 * np.pi * T) + 3 * np.exp(-(T - 20.0) ** 2)
    hand = (4.0 - (-1.0 + 3 * math.exp(-6.25))) / (2.0 + 3 * math.exp(-9.0) - 3 * math.exp(-12.25))
    D = M.gust_detectability(T, q, gust_time=20.0, gust_width=1.0)
    assert D == pytest.approx(hand, abs=1e-4)


def test_special_values():
    flat = np.full_like(T, 0.3)
    bump = flat + compact_bump(T, 20.0, 1.0)
    assert M.gust_detectability(T, bump, gust_time=20.0, gust_width=1.0) == math.inf
    assert M.gust_detectability(T, flat, gust_time=20.0, gust_width=1.0) == 0.0
    # round-off on a constant is not a response
    noisy_flat = flat + 1e-15 * np.sin(T)
    assert M.gust_detectability(T, noisy_flat, gust_time=20.0, gust_width=1.0) == 0.0
    # no comparison window inside [t_transient, t_end]
    assert math.isnan(M.gust_detectability(T, bump, gust_time=20.0, gust_width=1.0, t_transient=12.0,
                                           t_end=24.0))
    assert M.describe(math.nan) == "n/a" and M.describe(2.0) == "visible" and M.describe(1.99) == "hidden"


def test_gust_outside_the_horizon_and_coarse_grids_are_refused():
    with pytest.raises(ValueError, match="does not fit"):
        M.gust_detectability(T[T <= 22], np.zeros(np.count_nonzero(T <= 22)), gust_time=20.0,
                             gust_width=1.0, t_transient=2.0)
    coarse = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    with pytest.raises(ValueError, match="fewer than two samples"):
        M.gust_detectability(coarse, coarse, gust_time=20.0, gust_width=1.0)


def test_outside_intervals_and_fraction():
    # starts outside, enters at 1, leaves at 7, back at 9, leaves at 30 for good
    entries, exits = [1.0, 9.0], [7.0, 30.0]
    assert M.outside_intervals(entries, exits, 40.0) == [(0.0, 1.0), (7.0, 9.0), (30.0, 40.0)]
    assert M.fraction_outside(entries, exits, 40.0, 5.0) == pytest.approx((2.0 + 10.0) / 35.0)
    # t = 0 listed as an entry: inside from the start
    assert M.outside_intervals([0.0], [], 40.0) == []
    assert M.fraction_outside([0.0], [], 40.0) == 0.0
    # never entered: outside throughout
    assert M.fraction_outside([], [], 40.0) == 1.0
    np.testing.assert_allclose(M.excursions(entries, exits, 40.0), [2.0])
    with pytest.raises(ValueError, match="two entries"):
        M.outside_intervals([1.0, 2.0], [], 40.0)
    with pytest.raises(ValueError, match="two exits"):
        M.outside_intervals([0.0], [1.0, 2.0], 40.0)


def test_run_metrics_on_a_synthetic_trajectory():
    sc = Scenario.paper("exploratory")
    t = np.linspace(0.0, sc.t_end, 400001)
    amp = 0.15
    e = amp * np.sin(2 * np.pi * 5 * t)
    u = 0.02 * np.cos(2 * np.pi * 5 * t) + 0.1 * compact_bump(t, 20.0, 1.0)
    k = np.minimum(t, 2.0) * 0.01               # ramps to 0.02, then constant
    traj = SimpleNamespace(t=t, phi=e + 0.8 * np.sin(2 * np.pi * 5 * t), dphi=np.zeros_like(t), k=k,
                           e=e, u=u, entries=np.array([2.0, 12.0]), exits=np.array([10.0]),
                           decay_starts=np.array([]))
    m = M.run_metrics(traj, sc)
    assert m["k_final"] == pytest.approx(0.02) and m["k_max"] == pytest.approx(0.02)
    assert m["fraction_outside"] == pytest.approx(2.0 / 35.0)
    assert m["e_max"] == pytest.approx(amp, rel=1e-6)
    assert m["e_rms"] == pytest.approx(amp / math.sqrt(2), rel=1e-6)
    # effort: int u^2 = 0.02^2 * 40/2 + 2 * 0.02 * 0.1 * int cos * bump + 0.1^2 * int bump^2
    # int over (19, 21) of (1 - x^2)^4 dx = 256/315; the cross term is computed numerically
    cross = np.trapezoid(np.cos(2 * np.pi * 5 * t) * compact_bump(t, 20.0, 1.0), t)
    expect = 0.02 ** 2 * 20.0 + 2 * 0.02 * 0.1 * cross + 0.01 * 256 / 315
    assert m["effort"] == pytest.approx(expect, rel=1e-6)
    assert m["u_max"] == pytest.approx(0.12, rel=1e-9)
    assert m["exits"] == 1
    assert m["gust_u"] == pytest.approx((0.02 + 0.1 + 0.02) / 0.04, rel=1e-6)
    assert m["gust_k"] == 0.0 and m["gust_e"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="sampled on"):
        M.run_metrics(SimpleNamespace(**{**traj.__dict__, "t": t * 0.5}), sc)


def test_value_at_interpolates_and_refuses_extrapolation():
    assert M.value_at(T, 2 * T, 19.0) == pytest.approx(38.0)
    with pytest.raises(ValueError):
        M.value_at(T, T, 41.0)


def test_simultaneous_entry_and_exit_are_taken_in_the_automatons_order():
    # an entry and an exit located at the same instant (exit recognised at once)
    entries, exits = [0.0, 1.5, 1.6], [1.0, 1.5]
    assert M.outside_intervals(entries, exits, 2.0) == [(1.0, 1.5), (1.5, 1.6)]
    assert M.fraction_outside(entries, exits, 2.0, 0.0) == pytest.approx(0.3)


# ----------------------------------------------------------------------------- the package's metrics
from vibrissa.model import metrics as MET  # noqa: E402


def _paper(mode, adaptor, t_end=30.0):
    return Scenario.paper(mode, adaptor, t_end=t_end)


@pytest.mark.parametrize("mode, adaptor, method", [("passive", "monotone", "radau5"),
                                                   ("exploratory", "decay", "radau5"),
                                                   ("foveal", "dual", "radau5"),
                                                   ("exploratory", "decay", "radau9"),
                                                   ("foveal", "dual", "radau9")])
def test_c_metrics_agree_with_the_sampled_reference(mode, adaptor, method):
    """The observer's metrics (Radau quadrature of the run's method, node samples) equal
    the reference's (trapezoid on a dense grid, event times) to the grid's resolution."""
    from vibrissa import simulate

    sc = _paper(mode, adaptor)
    got = simulate(sc, metrics=True, method=method).metrics
    # the reference samples the accepted step points (dense where the solution moves
    # fast; radau5's too: radau9's steps alone miss u's peak at t = 0.016 s of the foveal
    # dual case by 0.9 %) and a 4 kHz grid
    steps = np.union1d(simulate(sc, method=method).t, simulate(sc, method="radau5").t)
    tr = simulate(sc, t_eval=np.unique(np.concatenate([steps, np.linspace(0.0, sc.t_end, 120001)])),
                  metrics=True, method=method)
    assert tr.metrics == got  # sampling the output does not change the run
    ref = M.run_metrics(tr, sc)
    assert set(got) == set(MET.NAMES)
    assert got["k_final"] == tr.k[-1]
    assert got["exits"] == ref["exits"] == len(tr.exits)
    assert got["fraction_outside"] == pytest.approx(ref["fraction_outside"], abs=1e-12)
    for name in ("k_max", "e_max", "u_max"):
        assert got[name] == pytest.approx(ref[name], rel=2e-3), name
    for name in ("e_rms", "effort"):
        assert got[name] == pytest.approx(ref[name], rel=1e-4), name
    for q in ("phi", "u", "k", "e"):
        assert got[f"gust_{q}"] == pytest.approx(ref[f"gust_{q}"], rel=1e-2), q
    before = M.gust_detectability(tr.t, tr.k, gust_time=sc.gust_time, gust_width=sc.gust_width,
                                  t_end=min(M.gust_window(sc.gust_time, sc.gust_width)[1], sc.t_end))
    assert got["gust_k_before"] == pytest.approx(before, rel=2e-2, abs=1e-9)
    from vibrissa.model.metrics import METRICS
    counters = [m for m in METRICS if m.kind == "counter"]
    assert {m.counter for m in counters} >= {"accepted", "events", "floor_steps"}
    for m in counters:
        assert got[m.name] == tr.stats[m.counter], m.name


def test_metrics_are_the_same_numbers_from_simulate_simulate_many_and_sweep():
    """One implementation: the same scenario gives bitwise the same metrics wherever it
    is computed (simulate, simulate_many as the reproduction calls it, sweep)."""
    from vibrissa import simulate, simulate_many, sweep
    from vibrissa.reproduce import case_metrics

    base = _paper("exploratory", "decay")
    gammas = [20.0, 50.0]
    ds = sweep(base, gamma=gammas, workers=2)
    many = simulate_many([base.replace(gamma=g) for g in gammas], t_eval=np.linspace(0, base.t_end, 301),
                         metrics=True, workers=2)
    for g, tr_many in zip(gammas, many):
        one = simulate(base.replace(gamma=g), metrics=True).metrics
        assert case_metrics(tr_many, base) == one
        for name in MET.NAMES:
            stored = ds[name].sel(gamma=g).item()
            assert (stored == one[name]) or (math.isnan(stored) and math.isnan(one[name])), name


def test_failed_run_has_nan_physical_metrics_and_its_counters():
    from vibrissa import SimulationError, simulate_many

    res = simulate_many([_paper("passive", "monotone", t_end=10.0)], max_steps=50, metrics=True)[0]
    assert isinstance(res, SimulationError)
    m = res.trajectory.metrics
    assert all(math.isnan(m[x.name]) for x in MET.METRICS if x.physical)
    assert m["accepted"] == res.trajectory.stats["accepted"] > 0


def test_metric_table_is_consistent():
    assert len(set(MET.NAMES)) == len(MET.NAMES)
    with pytest.raises(ValueError, match="signal must be one of"):
        MET.check(MET.Metric("bad", "max", "1", "x", "x", signal="nonexistent"))
    with pytest.raises(ValueError, match="kind must be one of"):
        MET.check(MET.Metric("bad", "median", "1", "x", "x", signal="e"))


@pytest.mark.parametrize("t_end, transient", [(2.5, 0.2), (2.0, 0.1)])
def test_windows_ending_at_t_end_or_starting_at_the_transient_count(t_end, transient):
    """Gust window [0.7, 1.3], W = 0.6: the window [1.9, 2.5] ends at t_end = 2.5 and
    [0.1, 0.7] starts at the transient 0.1, where (t - g0) / W rounds below a whole number;
    the C metrics dropped them (gust_k 5e5 instead of 22, the ratio to a window where k is
    held), the sampled reference counts them."""
    from vibrissa import simulate

    sc = Scenario.paper("foveal", "decay", t_end=t_end, gust_time=1.0, gust_width=0.1)
    got = simulate(sc, metrics=True, transient=transient, rtol=1e-8, atol=1e-11).metrics
    steps = simulate(sc, rtol=1e-8, atol=1e-11).t
    tr = simulate(sc, t_eval=np.unique(np.concatenate([steps, np.linspace(0.0, t_end, 100001)])),
                  rtol=1e-8, atol=1e-11)
    for q in ("phi", "u", "k"):
        ref = M.gust_detectability(tr.t, getattr(tr, q), gust_time=1.0, gust_width=0.1,
                                   t_transient=transient)
        assert got[f"gust_{q}"] == pytest.approx(ref, rel=1e-2), q
    before = M.gust_detectability(tr.t, tr.k, gust_time=1.0, gust_width=0.1, t_transient=transient, t_end=1.3)
    assert got["gust_k_before"] == pytest.approx(before, rel=2e-2, nan_ok=True)


@pytest.mark.parametrize("method, rtol, tol", [("radau5", 1e-8, 1e-8), ("radau9", 1e-8, 1e-9),
                                               ("radau9", 1e-10, 1e-10)])
def test_extrema_converge_with_the_tolerance(method, rtol, tol):
    """Maxima between the samples are refined on the dense output: u_max was 1.8e-5
    relative off with radau9 at rtol 1e-8 (and 2.6e-5 at 1e-10: its samples are far apart),
    against a tight radau5 run."""
    from vibrissa import simulate

    sc = Scenario.paper("foveal", "decay", t_d=0.3, t_end=2.6, gust_time=1.0, gust_width=0.1)
    ref = simulate(sc, metrics=True, transient=1.0, rtol=1e-11, atol=1e-14).metrics
    got = simulate(sc, metrics=True, transient=1.0, rtol=rtol, atol=1e-3 * rtol, method=method).metrics
    for name in ("u_max", "e_max", "k_max"):
        assert got[name] == pytest.approx(ref[name], rel=tol), name


@pytest.mark.parametrize("mode, adaptor", [("exploratory", "decay"), ("foveal", "monotone"), ("passive", "dual")])
def test_gust_detectabilities_converge_with_the_tolerance(mode, adaptor):
    """The windows' ranges are refined between the samples and at the windows' ends: taken
    over the samples only, the worst D of each case was 2e-4 ... 9e-3 relative off at every
    rtol, the error of sampling a window's end or a peak."""
    from vibrissa import simulate

    sc = Scenario.paper(mode, adaptor)
    ref = simulate(sc, metrics=True, rtol=1e-11, atol=1e-14).metrics
    for method in ("radau5", "radau9"):
        got = simulate(sc, metrics=True, rtol=1e-8, atol=1e-11, method=method).metrics
        for name in (m for m in ref if m.startswith("gust_")):
            assert got[name] == pytest.approx(ref[name], rel=1e-6), (method, name)


def test_e_max_starts_at_the_transient_wherever_it_falls_in_a_step():
    """e_max is the maximum on [T_tr, t_end] also where T_tr splits a step: the peak
    refinement of that step must not reach before T_tr (it picked up ~8e-4 relative)."""
    from vibrissa.simulation import simulate

    sc = Scenario.paper("exploratory", "decay", t_end=3.0)
    steps = simulate(sc).t
    for T in np.linspace(0.05, 1.0, 40):
        m = simulate(sc, metrics=True, transient=float(T)).metrics
        tt = np.unique(np.concatenate([steps, np.linspace(T, sc.t_end, 200_001)]))
        dense = np.max(np.abs(simulate(sc, t_eval=tt[tt >= T]).e))
        assert m["e_max"] == pytest.approx(dense, rel=1e-6), T


def test_fraction_outside_counts_from_the_transient_inside_an_excursion():
    """A transient that falls inside an excursion counts only the part after it."""
    from vibrissa.simulation import simulate

    sc = Scenario.paper("passive", t_end=3.0)
    outside = simulate(sc).intervals(inside=False)
    a, b = outside[0]
    T = a + 0.5 * (b - a)
    m = simulate(sc, metrics=True, transient=T).metrics
    expected = sum(max(0.0, min(y, sc.t_end) - max(x, T)) for x, y in outside) / (sc.t_end - T)
    assert m["fraction_outside"] == pytest.approx(expected, abs=1e-12)


def test_many_short_windows_spanned_by_long_steps_match_the_sampled_reference():
    """Gust windows much shorter than the steps (passive mode, W = 0.6 ms, steps of
    ~10 ms over ~3300 windows): each step closes many windows at once, which the C
    observer takes in time order with constant memory; D matches the reference on a
    dense grid."""
    from vibrissa import simulate

    sc = Scenario.paper("passive", "decay", t_end=2.0, gust_time=1.0, gust_width=1e-4)
    got = simulate(sc, metrics=True, transient=0.1, rtol=1e-8, atol=1e-11)
    steps = simulate(sc, rtol=1e-8, atol=1e-11).t
    assert np.diff(steps).max() > 10 * 6e-4  # steps that span many windows
    ends = np.ravel(M.comparison_windows(1.0, 1e-4, 0.1, 2.0) + [M.gust_window(1.0, 1e-4)])
    grid = np.unique(np.concatenate([steps, np.linspace(0.0, 2.0, 200001), ends]))
    tr = simulate(sc, t_eval=grid, rtol=1e-8, atol=1e-11)
    for q in ("phi", "u", "k"):
        ref = M.gust_detectability(tr.t, getattr(tr, q), gust_time=1.0, gust_width=1e-4, t_transient=0.1)
        assert got.metrics[f"gust_{q}"] == pytest.approx(ref, rel=1e-2), q


def test_more_than_a_million_windows_give_a_value():
    """D is NaN only where no comparison window fits: 1.1e6 windows of 0.9 us (a gust of
    width 1.5e-7 s in 1 s) give a value, continuing the one with 0.83e6 windows."""
    from vibrissa import simulate

    D = [simulate(Scenario.paper("foveal", t_end=1.0, gust_time=0.5, gust_width=w), metrics=True,
                  transient=0.0).metrics for w in (2e-7, 1.5e-7)]
    for name in ("gust_phi", "gust_u", "gust_k", "gust_e", "gust_u_before", "gust_k_before"):
        assert math.isfinite(D[1][name]), name
    for name in ("gust_phi", "gust_u", "gust_u_before"):
        assert D[1][name] == pytest.approx(D[0][name], rel=2e-3), name


@pytest.mark.parametrize("transient", [0.5, 3.0, 5.0])
def test_a_gust_window_that_starts_before_the_transient_still_counts(transient):
    """G = [2.25, 3.75] s; the comparison windows are its translates inside [T_tr, 10 s]:
    with T_tr = 3 or 5 s G begins before the transient (the C metrics were NaN there),
    and the windows between G and the first comparison window after T_tr do not count."""
    from vibrissa import simulate

    sc = Scenario.paper("exploratory", "monotone", t_end=10.0, gust_time=3.0, gust_width=0.25)
    got = simulate(sc, metrics=True, transient=transient, rtol=1e-8, atol=1e-11).metrics
    steps = simulate(sc, rtol=1e-8, atol=1e-11).t
    ends = np.ravel(M.comparison_windows(3.0, 0.25, transient, 10.0) + [M.gust_window(3.0, 0.25)])
    tr = simulate(sc, t_eval=np.unique(np.concatenate([steps, np.linspace(0.0, 10.0, 100001), ends])),
                  rtol=1e-8, atol=1e-11)
    for q in ("phi", "u", "e"):
        ref = M.gust_detectability(tr.t, getattr(tr, q), gust_time=3.0, gust_width=0.25, t_transient=transient)
        assert math.isfinite(ref)
        assert got[f"gust_{q}"] == pytest.approx(ref, rel=1e-3), q
    # before the gust only [0.75, 2.25] fits, after T_tr = 0.5 s
    assert math.isnan(got["gust_u_before"]) == (transient > 0.75)
