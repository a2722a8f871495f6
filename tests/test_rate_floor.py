"""The rate floors (docs/hybrid.md, "Coordinates"): in the modes whose law oscillates
about a sliding offset, the tube chart's error norm weighs s' against
rtol max(|s'|, OSCILLATION_RATE_SCALE omega s) instead of rtol |s'|, so that the
decaying oscillation about the offset is resolved as finely as the offset, not to rtol
of its own, ever smaller, amplitude; the slide chart weighs no component finer than
SLIDE_TIME_NOISE times the error the rounding of the stage times puts into a step at the
time floor. ``sliding="off"`` switches them off with the slide.
"""
from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pytest

from vibrissa import Scenario, simulate
from vibrissa.codegen import closed_loop as CL
from vibrissa.codegen import emit
from vibrissa.model import automaton as A
from vibrissa.model import charts
from vibrissa.model import parameters as P
from vibrissa.options import SolverOptions
from vibrissa.simulation import _need_core, batch_arrays, core_keywords, core_options

SC = Scenario.paper("exploratory", adaptor="dual", t_end=0.6)


RUN = (1e-6, 0.3, 16 * np.finfo(float).eps * 0.3)      # (rtol, t, h_min), the floor functions' run
NO_DT = np.zeros(7)                                     # dT/dt: the tube chart's floor does not take it


@functools.lru_cache(maxsize=None)
def _function(name):
    (f,) = [f for f in CL.functions() if f.name() == name]
    return f


def _omega(sc, s):
    """omega^2 = kappa G lam gamma / (2 sqrt(s)) with G = 1 / J0 = 3 / (m L^2) for the rod
    (J0 phi'' = ... + M_u, eq. (1)), written out here, not taken from the model."""
    return np.sqrt(sc.kappa * 3.0 / (sc.m * sc.L**2) * sc.lam * sc.gamma / (2 * np.sqrt(s)))


def _signals(sc, t):
    sym = CL.symbols()
    return np.array(ca.Function("T", [sym.t, sym.p], [CL.time_signals(sym)])(t, sc.to_vector())).ravel()


def test_the_floor_is_omega_s_in_the_rate_slot_by_hand():
    sc = Scenario.paper("passive", adaptor="dual")
    p, T, f = sc.to_vector(), _signals(sc, 0.3), _function("vib_casadi_floor_tube")
    for s in (1e-16, 1e-10, 1e-7, 1e-3):
        for sigma in (1.0, -1.0):
            got = np.array(f(T, [s, -2e-5, 0.07], p, sigma, RUN, NO_DT)).ravel()
            assert got[0] == 0 and got[2] == 0
            assert got[1] == pytest.approx(charts.OSCILLATION_RATE_SCALE * _omega(sc, s) * s, rel=1e-12)
    for s in (0.0, -1e-9, -0.1):                    # on the boundary and inside: no floor
        assert np.all(np.array(f(T, [s, 3e-3, 0.07], p, 1.0, RUN, NO_DT)).ravel() == 0)


@pytest.mark.parametrize("t", [1.7, 37.98])
def test_the_slide_floor_is_the_stage_time_rounding_of_a_floor_step(t):
    """In the slide chart x = (ln s, w, k): rtol floor_i = SLIDE_TIME_NOISE h_min (eps |t|
    / 2) |d x_i'/dt| at fixed x, the derivative here a central difference of the slide's
    rates over the time signals (and dT/dt one of the signals), not taken from the
    floor's expression."""
    sc = Scenario.paper("foveal", adaptor="dual")
    p, f = sc.to_vector(), _function("vib_casadi_floor_slide_slide")
    rates = _function("vib_casadi_rhs_slide_slide")
    eps, rtol = np.finfo(float).eps, 1e-11
    h_min = 16 * eps * t
    for s in (1.8e-20, 1e-14, 1e-7):
        x = [np.log(s), -1.4, 0.0125]
        dt = 1e-6 * t
        d = (np.array(rates(_signals(sc, t + dt), x, p, 1.0)).ravel()
             - np.array(rates(_signals(sc, t - dt), x, p, 1.0)).ravel()) / (2 * dt)
        dT = (_signals(sc, t + dt) - _signals(sc, t - dt)) / (2 * dt)
        got = np.array(f(_signals(sc, t), x, p, 1.0, (rtol, t, h_min), dT)).ravel()
        want = charts.SLIDE_TIME_NOISE * h_min * (eps / 2 * t) * np.abs(d) / rtol
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-12 * want.max())
        if t == 37.98 and s == 1.8e-20:
            # docs/hybrid.md: one unit in the last place of t moves w' by ~1.6e3 1/s there
            assert 1e2 < abs(d[1]) * np.spacing(t) < 1e4
    assert got[1] > 0


def test_the_slide_floor_is_far_below_rtol_at_the_default_tolerance():
    """At rtol 1e-6 the slide chart's floor stays below 1e-2 of rtol on the three paper
    dual cases over 40 s, at s = 1e-20 rad (the slide's lowest, where it is largest; the
    maxima: 4e-5 passive, 5e-4 exploratory, 3e-3 foveal), so it does not change the
    default runs (docs/hybrid.md, "Coordinates")."""
    f, eps = _function("vib_casadi_floor_slide_slide"), np.finfo(float).eps
    for mode in ("passive", "exploratory", "foveal"):
        sc = Scenario.paper(mode, adaptor="dual")
        p, time, rate = sc.to_vector(), _function("vib_casadi_time"), _function("vib_casadi_time_rate")
        worst = max(np.array(f(np.array(time(t, p)).ravel(), [np.log(1e-20), w, 0.0125], p, 1.0,
                               (1e-6, t, 16 * eps * t), np.array(rate(t, p)).ravel())).max()
                    for t in np.linspace(0.1, 40.0, 400) for w in (-5.0, 0.0, 5.0))
        assert 0 < worst < 1e-2, mode


def test_the_floors_are_generated_for_the_oscillating_modes_only():
    assert [m.name for m in A.MODES if m.oscillates] == ["grow_sqrt", "slide"]
    assert [c.name for c in charts.CHARTS if c.rate_floor] == ["tube", "slide"]
    source = emit._model_source(P.ROD, CL.functions())
    # the tube chart's floor does not take the mode's rates: one function for its modes;
    # the slide chart's does, and it integrates the slide mode only
    assert A.modes_in_chart("slide") == ("slide",)
    assert A.modes_in_chart("tube") == tuple(m.name for m in A.MODES)
    rows = {"tube": lambda m: "vib_casadi_floor_tube" if m.oscillates else "0",
            "slide": lambda m: "vib_casadi_floor_slide_slide" if m.name == "slide" else "0"}
    for name, entry in rows.items():
        assert "{" + ", ".join(entry(m) for m in A.MODES) + "}" in source


def _run(floors: int, rtol: float = 1e-6) -> dict:
    opts = SolverOptions(rtol=rtol)
    params, codes, x0, t_end = batch_arrays([SC])
    kw = dict(core_keywords(opts), floors=floors)
    (rec,) = _need_core().simulate_batch(params, codes, x0, t_end, np.empty(0), *core_options(opts), 1, **kw)
    assert rec["status_name"] == "ok"
    return rec


def _times(rec, name):
    return np.frombuffer(rec[name], dtype=np.float64)


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_the_floor_keeps_the_events_and_the_gain_in_fewer_steps(rtol):
    """The same law with and without the floor (the slide mode on in both): the same
    entries and exits (159 over 0.6 s), k(0.6 s) within rtol of each other, and fewer
    steps (26 531 against 34 769 at rtol 1e-6, 80 577 against 108 235 at 1e-8)."""
    on, off = _run(1, rtol), _run(0, rtol)
    for name in ("entries", "exits"):   # the slide's own start and end are not the law's events
        np.testing.assert_allclose(_times(on, name), _times(off, name), rtol=0, atol=1e-6)
    k_on, k_off = np.frombuffer(on["x_stop"])[-1], np.frombuffer(off["x_stop"])[-1]
    assert abs(k_on - k_off) < rtol * k_off
    assert on["stats"]["accepted"] < 0.85 * off["stats"]["accepted"]


def test_sliding_off_is_the_run_without_the_floor():
    """sliding="off" switches the floor off with the slide: its runs are those of the
    integration that resolves s' to rtol of its own size (bit for bit the core run with
    floors=0 and the slide's start switched off)."""
    assert core_keywords(SolverOptions(sliding="off"))["floors"] == 0
    assert core_keywords(SolverOptions())["floors"] == 1
    sc = SC.replace(t_end=0.2)
    off = simulate(sc, sliding="off")
    opts = SolverOptions(sliding="off")
    params, codes, x0, t_end = batch_arrays([sc])
    kw = dict(core_keywords(opts), floors=0)
    (rec,) = _need_core().simulate_batch(params, codes, x0, t_end, None, *core_options(opts), 1, **kw)
    assert rec["stats"]["accepted"] == off.stats["accepted"]
    np.testing.assert_array_equal(np.frombuffer(rec["x_stop"]), off.state[-1])


@pytest.mark.slow
def test_a_dip_of_the_offset_near_the_slide_floor_takes_no_run_of_floor_steps():
    """Foveal dual over 40 s at rtol 1e-11, atol 1e-14: at t = 37.98 s the slide's s dips
    to 1.8e-20 rad and back; with w weighed to rtol there, the rounding of s'' in w's rate
    took 1302 steps at the time floor; with the slide's floor 6, with the entries of the
    default tolerances (~11 s)."""
    tr = simulate(Scenario.paper("foveal", adaptor="dual", t_end=40.0), rtol=1e-11, atol=1e-14,
                  max_steps=10**9)
    assert tr.stats["floor_steps"] <= 10
    assert len(tr.entries) == 1292


@pytest.mark.parametrize("noisy", [True, False])
def test_the_time_rate_is_the_derivative_of_the_time_signals(noisy):
    """time_rate (t, p) -> dT/dt, which the slide chart's floor takes, against a central
    difference of the time signals, with and without output noise (its _clean variant:
    the noise terms 0)."""
    from vibrissa.noise import Noise
    suffix = "" if noisy else "_clean"
    time, rate = _function("vib_casadi_time" + suffix), _function("vib_casadi_time_rate" + suffix)
    rng = np.random.default_rng(5)
    for trial in range(20):
        sc = Scenario.paper(["passive", "exploratory", "foveal"][trial % 3],
                            noise=Noise.smooth(0.05, (5.0, 50.0), 3, trial) if noisy else (),
                            gust_amp=0.01, gust_time=1.0, gust_width=0.05)
        p, t, dt = sc.to_vector(), rng.uniform(0.8, 1.2), 1e-6
        want = (np.array(time(t + dt, p)).ravel() - np.array(time(t - dt, p)).ravel()) / (2 * dt)
        got = np.array(rate(t, p)).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6 * np.abs(want).max())
