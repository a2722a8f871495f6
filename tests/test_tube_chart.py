"""The two-exponent adaptor in the tube chart (model/charts.py): its events converge.

In physical coordinates the tube distance s = |e| - lam was resolved to ~rtol |phi| +
atol (2e-7 rad), while the square-root law slides at offsets 1e-16 ... 1e-6 rad, so
entries and exits near the boundary were decided by the integration error (issue 9:
507 / 621 / 1 771 entries over 5 s at rtol 1e-6 / 1e-8 / 1e-10 in the exploratory
case). In the tube chart s is a state component with its own tolerance; these tests
check that the event counts are then the same at every tolerance and that k and phi
converge as rtol shrinks.
"""
from __future__ import annotations

import numpy as np
import pytest

from vibrissa import Scenario, simulate
from vibrissa.model import automaton as A
from vibrissa.model import charts

CASES = [(mode, ad) for mode in ("passive", "exploratory", "foveal") for ad in ("monotone", "decay", "dual")]
# (The passive dual case differed between tolerances by clusters of short exit/entry
# pairs at the ends of its long sliding phases, 353 / 458 / 225 entries at rtol 1e-6 /
# 1e-8 / 1e-10 over 40 s, until the slide mode stopped resolving the decayed
# oscillation there: 223 at each.)
NOT_YET: set = set()


def _counts(tr):
    return len(tr.entries), len(tr.exits), len(tr.decay_starts)


def _param(cases):
    return [pytest.param(*c, marks=pytest.mark.xfail(strict=True, reason="end-of-sliding clusters"))
            if c in NOT_YET else c for c in cases]


def test_only_the_dual_adaptor_uses_the_tube_chart():
    assert {a.name: a.chart for a in A.AUTOMATA} == {"monotone": "physical", "decay": "physical", "dual": "tube"}
    assert charts.chart("tube").sided and not charts.chart("physical").sided


@pytest.mark.parametrize("mode,adaptor", _param(CASES))
def test_event_counts_are_the_same_at_rtol_1e6_and_1e8_over_40_s(mode, adaptor):
    sc = Scenario.paper(mode, adaptor, t_end=40.0)
    a, b = simulate(sc, rtol=1e-6), simulate(sc, rtol=1e-8)
    assert _counts(a) == _counts(b)
    # and the events are the same events: times agree to far below their spacing
    for name in ("entries", "exits", "decay_starts"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("mode,adaptor", _param(CASES))
def test_event_counts_are_the_same_at_rtol_1e6_1e8_1e10_over_40_s(mode, adaptor):
    sc = Scenario.paper(mode, adaptor, t_end=40.0)
    counts = {_counts(simulate(sc, rtol=r, max_steps=10**9)) for r in (1e-6, 1e-8, 1e-10)}
    assert len(counts) == 1, counts


@pytest.mark.parametrize("mode", ["exploratory", "foveal"])
def test_dual_gain_and_angle_converge_with_rtol(mode):
    """k(t_end) and phi(t_end) at rtol 1e-6 and 1e-8 against rtol 1e-10: the error
    shrinks with rtol (no plateau) and is below 1e-6 relative / 1e-6 rad already at
    the default rtol."""
    sc = Scenario.paper(mode, "dual", t_end=10.0)
    runs = {r: simulate(sc, rtol=r, max_steps=10**9) for r in (1e-6, 1e-8, 1e-10)}
    ref = runs[1e-10]
    err_k = {r: abs(runs[r].k[-1] - ref.k[-1]) / ref.k[-1] for r in (1e-6, 1e-8)}
    err_phi = {r: abs(runs[r].phi[-1] - ref.phi[-1]) for r in (1e-6, 1e-8)}
    assert err_k[1e-6] < 1e-6 and err_phi[1e-6] < 1e-6
    assert err_k[1e-8] < err_k[1e-6] or err_k[1e-8] < 1e-11
    assert err_phi[1e-8] < err_phi[1e-6] or err_phi[1e-8] < 1e-11


def test_sliding_offsets_below_the_old_resolution_are_resolved():
    """Where the square-root law slides, |e| - lam ~ (kdot/gamma)^2 down to ~1e-16 rad:
    far below the 2e-7 rad a physical-coordinate run resolves. The recorded step points
    carry such offsets: many just outside the tube, some below 1e-10 rad."""
    sc = Scenario.paper("exploratory", "dual", t_end=2.0)
    tr = simulate(sc, rtol=1e-8)
    s = np.abs(tr.e) - sc.lam
    out = (s > 0) & (s < 1e-6)
    assert out.sum() > 1000
    assert np.median(s[out]) < 1e-6 and s[out].min() < 1e-10


def test_side_flips_keep_the_state_continuous():
    """Inside the tube the chart changes side when e moves past -SIDE_FLIP lam; the
    recorded physical state is continuous across it (step points on both sides agree
    with a run at a tighter tolerance)."""
    sc = Scenario.paper("passive", "dual", t_end=3.0)
    a = simulate(sc, np.linspace(0, 3, 301))
    b = simulate(sc, np.linspace(0, 3, 301), rtol=1e-10)
    assert a.stats["side_flips"] > 0
    np.testing.assert_allclose(a.phi, b.phi, rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.k, b.k, rtol=1e-5)


@pytest.mark.parametrize("gamma", [200.0, 1000.0])
def test_a_large_hysteresis_floors_the_tolerance_on_s(gamma):
    """With h = 1e-3 rad the tube chart's 1e-18 rad tolerance on s made the steps that
    cross the boundary at speed collapse below the step floor (foveal, gamma 200:
    step_too_small at t = 15.8 s). Its tolerance on s is floored at 1e-3 h: the run
    completes, with the same events as the physical chart and k(40 s) within 2e-6."""
    sc = Scenario.paper("foveal", "dual").replace(gamma=gamma)
    a = simulate(sc, hysteresis=1e-3, rtol=1e-8)
    b = simulate(sc, hysteresis=1e-3, rtol=1e-8, coordinates="physical")
    assert _counts(a) == _counts(b)
    assert abs(a.k[-1] - b.k[-1]) <= 2e-6 * b.k[-1]
