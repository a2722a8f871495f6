"""The equivalent gain rate on the tube boundary (model/sliding.py) against a hand
derivation on the hand-written eq. (1)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from handwritten import eq1_acceleration
from vibrissa.model.sliding import equivalent_gain_rate
from vibrissa.noise import Noise
from vibrissa.scenario import Scenario


def hand_kdot_eq(sc: Scenario, t: float, k: float, sigma: float) -> float:
    """sigma (e''|kdot=0) / (kappa G lam), typed from e = phi - y_ref + n, (7) and (1):
    on the boundary e = sigma lam, e' = 0; G = 1/J0 = 3/(m L^2)."""
    w = 2 * math.pi * sc.ref_freq
    y, dy, ddy = (sc.ref_amp * math.sin(w * t), sc.ref_amp * w * math.cos(w * t),
                  -sc.ref_amp * w * w * math.sin(w * t))
    n = sum(a * math.sin(om * t + ps) for a, om, ps in sc.noise)
    dn = sum(a * om * math.cos(om * t + ps) for a, om, ps in sc.noise)
    ddn = sum(-a * om * om * math.sin(om * t + ps) for a, om, ps in sc.noise)
    e, de = sigma * sc.lam, 0.0
    phi, dphi = y - n + e, dy - dn + de
    F = sc.F_amp * math.cos(sc.F_omega * t) + sc.gust_amp * math.exp(-((t - sc.gust_time) / sc.gust_width) ** 2)
    u0 = -(k * e + sc.kappa * k * de)
    acc = eq1_acceleration(phi, dphi, F, u0, sc.m, sc.c, sc.d, sc.L, sc.a, sc.g)
    J0 = sc.m * sc.L ** 2 / 3
    return sigma * (acc - ddy + ddn) / (sc.kappa * sc.lam / J0)


@pytest.mark.parametrize("mode", ["passive", "exploratory", "foveal"])
def test_equivalent_gain_rate_matches_the_hand_derivation(mode):
    rng = np.random.default_rng(3)
    sc = Scenario.paper(mode, "dual").replace(noise=Noise.smooth(0.05, (20.0, 200.0), 3, 5))
    t = rng.uniform(0, 40, 50)
    k = rng.uniform(0, 0.5, 50)
    sg = rng.choice([-1.0, 1.0], 50)
    got = equivalent_gain_rate(sc, t, k, sg)
    want = np.array([hand_kdot_eq(sc, *a) for a in zip(t, k, sg)])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_the_square_root_law_slides_at_the_equivalent_gain_rate():
    """Where the two-exponent adaptor holds e just outside the tube, its gain rate
    gamma sqrt(|e| - lam) equals kdot_eq (exploratory case: ~a quarter of the time)."""
    from vibrissa import simulate

    sc = Scenario.paper("exploratory", "dual", t_end=3.0)
    tr = simulate(sc, t_eval=np.linspace(0.0, 3.0, 30001), rtol=1e-8, hysteresis=0.0)
    s = np.abs(tr.e) - sc.lam
    sliding = (s > 0) & (s < 1e-6)
    assert 0.15 < sliding.mean() < 0.4
    keq = equivalent_gain_rate(sc, tr.t[sliding], tr.k[sliding], np.sign(tr.e[sliding]))
    assert np.all(keq > 0)                      # the sliding condition holds there
    rel = np.abs(sc.gamma * np.sqrt(s[sliding]) - keq) / keq
    assert np.median(rel) < 1e-4                # measured 1.1e-5 at rtol 1e-8, 2.1e-6 at 1e-10


def test_analyze_reports_the_equivalent_gain_rate():
    from vibrissa.model.report import analysis_report, format_report

    sc = Scenario.paper("passive", "dual")
    rep = analysis_report(sc)["sliding"]
    assert rep["at_t0"]["+lam"] == pytest.approx(hand_kdot_eq(sc, 0.0, sc.k0, 1.0), rel=1e-10)
    assert 0.0 <= rep["fraction_possible"]["-lam"] <= 1.0
    assert "Sliding on the tube boundary" in format_report(analysis_report(sc))
