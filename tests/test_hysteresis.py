"""The exit hysteresis h of the event logic is a numerical parameter: with the dual
adaptor (sliding along |e| = lam) the solution converges as h -> 0 and as rtol -> 0."""
from __future__ import annotations

import numpy as np
import pytest

from vibrissa import simulate
from vibrissa.scenario import Scenario

T = 3.0  # covers the switch-on chattering and sliding phases of the dual adaptor


def _k_phi_error(tr, ref) -> float:
    return max(float(np.abs(tr.k - ref.k).max() / np.abs(ref.k).max()),
               float(np.abs(tr.phi - ref.phi).max() / np.abs(ref.phi).max()))


@pytest.mark.parametrize("mode", [pytest.param("passive", marks=pytest.mark.slow), "foveal", "exploratory"])
def test_dual_adaptor_converges_as_hysteresis_shrinks(mode):
    sc = Scenario.paper(mode, adaptor="dual", t_end=T)
    t = np.linspace(0.0, T, 3001)
    ref = simulate(sc, t_eval=t, rtol=1e-10, atol=1e-13, hysteresis=1e-12)
    errs = [_k_phi_error(simulate(sc, t_eval=t, rtol=1e-10, atol=1e-13, hysteresis=h), ref)
            for h in (1e-4, 1e-6, 1e-8, 1e-10)]
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / 1000, errs


@pytest.mark.parametrize("mode", ["passive", "exploratory"])
def test_dual_adaptor_converges_as_rtol_shrinks(mode):
    """At a fixed h above the sliding offset (1e-6 rad) the automaton is well posed and
    the solution converges cleanly in rtol. (At the default h the dual adaptor's
    convergence in rtol is tests/test_tube_chart.py's.)"""
    h = 1e-6
    sc = Scenario.paper(mode, adaptor="dual", t_end=T)
    t = np.linspace(0.0, T, 3001)
    ref = simulate(sc, t_eval=t, rtol=1e-10, atol=1e-13, hysteresis=h)
    errs = [_k_phi_error(simulate(sc, t_eval=t, rtol=r, atol=r * 1e-3, hysteresis=h), ref)
            for r in (1e-5, 1e-7, 1e-9)]
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / 100, errs
