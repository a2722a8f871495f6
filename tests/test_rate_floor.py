"""The tube chart's rate floor (docs/hybrid.md, "Coordinates"): in the modes whose law
oscillates about a sliding offset, the error norm weighs s' against
rtol max(|s'|, OSCILLATION_RATE_SCALE omega s) instead of rtol |s'|, so that the
decaying oscillation about the offset is resolved as finely as the offset, not to rtol
of its own, ever smaller, amplitude. ``sliding="off"`` switches it off with the slide.
"""
from __future__ import annotations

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


def _floor_function():
    (f,) = [f for f in CL.functions() if f.name() == "vib_casadi_floor_tube"]
    return f


def test_the_floor_is_omega_s_in_the_rate_slot_by_hand():
    """omega^2 = kappa G lam gamma / (2 sqrt(s)) with G = 1 / J0 = 3 / (m L^2) for the rod
    (J0 phi'' = ... + M_u, eq. (1)), written out here, not taken from the model."""
    sc = Scenario.paper("passive", adaptor="dual")
    p = sc.to_vector()
    sym = CL.symbols()
    T = np.array(ca.Function("T", [sym.t, sym.p], [CL.time_signals(sym)])(0.3, p)).ravel()
    f = _floor_function()
    G = 3.0 / (sc.m * sc.L**2)
    for s in (1e-16, 1e-10, 1e-7, 1e-3):
        for sigma in (1.0, -1.0):
            got = np.array(f(T, [s, -2e-5, 0.07], p, sigma)).ravel()
            omega = np.sqrt(sc.kappa * G * sc.lam * sc.gamma / (2 * np.sqrt(s)))
            assert got[0] == 0 and got[2] == 0
            assert got[1] == pytest.approx(charts.OSCILLATION_RATE_SCALE * omega * s, rel=1e-12)
    for s in (0.0, -1e-9, -0.1):                    # on the boundary and inside: no floor
        assert np.all(np.array(f(T, [s, 3e-3, 0.07], p, 1.0)).ravel() == 0)


def test_the_floor_is_generated_for_the_oscillating_modes_of_the_tube_chart_only():
    assert [m.name for m in A.MODES if m.oscillates] == ["grow_sqrt", "slide"]
    assert [c.name for c in charts.CHARTS if c.rate_floor] == ["tube"]
    source = emit._model_source(P.ROD, CL.functions())
    row = "{" + ", ".join("vib_casadi_floor_tube" if m.oscillates else "0" for m in A.MODES) + "}"
    assert row in source and source.count("vib_casadi_floor_tube") == 2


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
