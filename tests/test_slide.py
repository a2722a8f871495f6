"""The two-exponent adaptor's slide mode (docs/hybrid.md, "The slide mode").

Once a sliding phase has settled, the runtime integrates the same law in the slide chart
with the decayed oscillation about the offset unresolved. These tests compare it with
the integration that resolves the oscillation throughout (``sliding="off"``), the
unreduced law, on the exploratory case's first long sliding phase (t = 0.070 ... 0.543 s).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vibrissa import Scenario, SolverOptions, simulate
from vibrissa.model import automaton as A
from vibrissa.codegen import closed_loop as CL
from vibrissa.model import charts

SC = Scenario.paper("exploratory", adaptor="dual", t_end=0.6)


@pytest.fixture(scope="module")
def unreduced():
    return simulate(SC, rtol=1e-10, sliding="off")


def test_the_slide_starts_once_settled_and_ends_before_the_entry():
    tr = simulate(SC, rtol=1e-8)
    # the first long phase settles ~20 ms after its exit (at 0.0904 s) and slides up to its entry; the
    # next one is still sliding at t_end
    assert len(tr.slide_starts) == 2 and len(tr.slide_ends) == 1
    assert 0.09 < tr.slide_starts[0] < 0.1
    end = tr.slide_ends[0]
    next_entry = tr.entries[tr.entries > tr.slide_starts[0]][0]
    assert 0 <= next_entry - end < 1e-6
    assert "slide" in tr.modes and tr.stats["events"] == sum(getattr(tr, ev.record).size for ev in A.EVENTS)


def test_sliding_off_never_slides():
    tr = simulate(SC.replace(t_end=0.2), sliding="off")
    assert tr.slide_starts.size == 0 and "slide" not in tr.modes
    assert SolverOptions().sliding == "on"


@pytest.mark.parametrize("rtol", [1e-6, 1e-8, 1e-10])
def test_the_slide_follows_the_unreduced_law_with_its_events(unreduced, rtol):
    """Same events, and k(t_end) within rtol of the unreduced law (1.2e-9, 6.4e-11, 1.2e-13
    measured with the rate floor): the error shrinks with rtol."""
    tr = simulate(SC, rtol=rtol)
    for name in ("entries", "exits"):
        np.testing.assert_allclose(getattr(tr, name), getattr(unreduced, name), rtol=0, atol=1e-6)
    assert abs(tr.k[-1] - unreduced.k[-1]) < rtol * unreduced.k[-1]
    assert abs(tr.phi[-1] - unreduced.phi[-1]) < rtol


def test_the_slide_takes_fewer_steps():
    on, off = simulate(SC, rtol=1e-6, t_eval=[]), simulate(SC, rtol=1e-6, t_eval=[], sliding="off")
    assert on.stats["accepted"] < 0.9 * off.stats["accepted"]   # 26 531 against 43 481


def test_the_slide_chart_holds_outside_the_tube_only():
    c = charts.chart("slide")
    assert c.sided and not c.selectable
    assert "slide" not in SolverOptions.__dataclass_fields__["coordinates"].metadata["choices"]
    with pytest.raises(ValueError, match="coordinates"):
        SolverOptions(coordinates="slide")


def test_the_change_of_chart_keeps_s_below_the_rounding_of_lam():
    """slide -> tube -> slide through the tube coordinates keeps s = 1e-20 rad and s' to
    rounding; through the physical state (e = sigma (lam + s)) s is lost."""
    sym = CL.symbols()
    slide, tube = charts.chart("slide"), charts.chart("tube")
    args = (sym.sig, sym.sigma, sym.par, sym.lay)
    pt = slide.point(sym.x, *args)
    via_physical = tube.from_physical(ca.vertcat(pt.q, pt.dq, pt.k), *args)
    f = ca.Function("f", [sym.T, sym.x, sym.p, sym.sigma], [via_physical, slide.to_tube(sym.x, *args)])
    back = ca.Function("b", [sym.T, sym.x, sym.p, sym.sigma], [slide.from_tube(sym.x, *args)])
    p = Scenario.paper("passive", adaptor="dual").to_vector()
    T = np.array(ca.Function("T", [sym.t, sym.p], [CL.time_signals(sym)])(1.0, p)).ravel()
    for sigma in (1.0, -1.0):
        xt = np.array([1e-20, -3e-13, 0.01])
        x = np.array(back(T, xt, p, sigma)).ravel()
        via_phys, via_tube = (np.array(v).ravel() for v in f(T, x, p, sigma))
        np.testing.assert_allclose(via_tube, xt, rtol=1e-14, atol=0)
        assert abs(via_phys[0] / 1e-20 - 1) > 0.5     # the physical route rounds s to lam's ulp


def test_a_tangential_entry_after_a_slide_comes_when_the_unreduced_law_enters():
    """The passive case's first sliding phase ends tangentially at t = 1.0487 s (s ~ a (t -
    t_end)^2, a ~ 1e-7 rad/s^2); the slide hands back at s = 1e-20 rad, ~3e-7 s before the
    entry. Through the physical state the tube chart entered at once (3.0e-7 s early)."""
    sc = Scenario.paper("passive", adaptor="dual", t_end=1.1)
    on, off = simulate(sc, rtol=1e-8, t_eval=[1.1]), simulate(sc, rtol=1e-8, t_eval=[1.1], sliding="off")
    assert on.slide_ends.size == 1 and 1.0487 < on.slide_ends[0] < 1.0488
    entry_on, entry_off = on.entries[on.entries > 1.0][0], off.entries[off.entries > 1.0][0]
    assert entry_on - on.slide_ends[0] > 1e-7
    assert abs(entry_on - entry_off) < 1e-9
