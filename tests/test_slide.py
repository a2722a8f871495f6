"""The two-exponent adaptor's slide mode (docs/hybrid.md, "The slide mode").

Once a sliding phase has settled, the runtime integrates the same law in the slide chart
with the decayed oscillation about the offset unresolved. These tests compare it with
the integration that resolves the oscillation throughout (``sliding="off"``), the
unreduced law, on the exploratory case's first long sliding phase (t = 0.070 ... 0.543 s).
"""
from __future__ import annotations

import numpy as np
import pytest

from vibrissa import Scenario, SolverOptions, simulate
from vibrissa.model import automaton as A
from vibrissa.model import charts

SC = Scenario.paper("exploratory", adaptor="dual", t_end=0.6)


@pytest.fixture(scope="module")
def unreduced():
    return simulate(SC, rtol=1e-10, sliding="off")


def test_the_slide_starts_once_settled_and_ends_before_the_entry():
    tr = simulate(SC, rtol=1e-8)
    # the first long phase settles ~20 ms after its exit and slides up to its entry; the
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
    """Same events, and k(t_end) within rtol of the unreduced law (2.2e-9, 6e-11, 1.3e-13
    measured): the error shrinks with rtol."""
    tr = simulate(SC, rtol=rtol)
    for name in ("entries", "exits"):
        np.testing.assert_allclose(getattr(tr, name), getattr(unreduced, name), rtol=0, atol=1e-6)
    assert abs(tr.k[-1] - unreduced.k[-1]) < rtol * unreduced.k[-1]
    assert abs(tr.phi[-1] - unreduced.phi[-1]) < rtol


def test_the_slide_takes_fewer_steps():
    on, off = simulate(SC, rtol=1e-6, t_eval=[]), simulate(SC, rtol=1e-6, t_eval=[], sliding="off")
    assert on.stats["accepted"] < 0.9 * off.stats["accepted"]   # 35 667 against 43 419


def test_the_slide_chart_holds_outside_the_tube_only():
    c = charts.chart("slide")
    assert c.sided and not c.selectable
    assert "slide" not in SolverOptions.__dataclass_fields__["coordinates"].metadata["choices"]
    with pytest.raises(ValueError, match="coordinates"):
        SolverOptions(coordinates="slide")
