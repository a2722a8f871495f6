"""The paper's qualitative claims (Sections V-VI) that hold for this model, asserted from
simulations of the paper's cases through the compiled extension (40-s horizon).

Claims that do not reproduce (the torque's "very weak" response in the exploratory
mode, k not reacting to the gust with adaptor (3), the early overshoot of k with the
two-exponent law, k as a better gust indicator than M_u under the shared definition of
D) are reported by ``vibrissa reproduce`` in summary.md and are not asserted here.
"""
from __future__ import annotations

import numpy as np
import pytest

from vibrissa import metrics as M
from vibrissa import reproduce as R
from vibrissa.figures import reference
from vibrissa.noise import Noise


@pytest.fixture(scope="module")
def runs():
    """Every case of the reproduction (no figures), full horizon, shared output grid."""
    return {r.case.key: r for r in R.run_cases(R.cases(quick=False), progress=lambda s: None)}


@pytest.fixture(scope="module")
def steps(runs):
    """The paper cases again, output at the accepted step and event points only (no
    interpolation between steps)."""
    from vibrissa import simulation as sim

    keys = ("passive_monotone", "exploratory_monotone", "foveal_monotone", "exploratory_decay",
            "exploratory_dual")
    return {key: sim.simulate(runs[key].case.scenario) for key in keys}


def test_monotone_gain_never_decreases(steps):
    # (3): kdot = gamma max(0, |e| - lam)^2 >= 0; Figs. 11, 13, 15 right
    for key in ("passive_monotone", "exploratory_monotone", "foveal_monotone"):
        k = steps[key].k
        assert np.all(np.diff(k) >= 0.0), key
        assert k[-1] == k.max() and len(steps[key].decay_starts) == 0


def test_passive_output_captured_and_gain_constant_after_the_last_entry(runs, steps):
    # Fig. 11: after the gust's exit the error re-enters and stays inside; k is constant from then on
    tr, sc = steps["passive_monotone"], runs["passive_monotone"].case.scenario
    assert len(tr.exits) >= 1 and tr.entries[-1] > tr.exits[-1]
    t_in = tr.entries[-1]
    after = tr.t >= t_in
    assert np.all(np.abs(tr.e[after]) < sc.lam + 1e-9)
    assert np.all(tr.k[after] == tr.k[after][0])
    assert sc.t_end - t_in >= M.T_TRANSIENT
    # outside the gust window the error is inside the tube at least 95 % of the time after T_tr
    assert runs["passive_monotone"].extra["inside_excl_gust"] >= R.WORKS_INSIDE


def test_torque_reflects_the_gust_and_phi_hides_it_in_the_foveal_mode(runs):
    # Fig. 12 (passive) and Sec. V-C (foveal): M_u shows the gust, phi and e do not (foveal)
    assert runs["passive_monotone"].metrics["gust_u"] >= M.VISIBLE
    fov = runs["foveal_monotone"].metrics
    assert fov["gust_u"] >= M.VISIBLE
    assert fov["gust_phi"] < M.VISIBLE and fov["gust_e"] < M.VISIBLE


@pytest.mark.parametrize("key", ["exploratory_decay", "exploratory_dual"])
def test_gain_decreases_only_after_a_dwell_of_t_d_inside(key, runs, steps):
    # (9) and the two-exponent law: k constant for t_d after an entry, then kdot = -sigma k
    tr, sc = steps[key], runs[key].case.scenario
    entries = np.asarray(tr.entries)
    assert len(tr.decay_starts) >= 1
    for ds in tr.decay_starts:
        assert ds - entries[entries <= ds][-1] == pytest.approx(sc.t_d, abs=1e-9)
    phases = R.decay_intervals(tr, sc.t_end)
    t, k = tr.t, tr.k
    # (the square-root law is not Lipschitz at the tube: at step points k may dip by
    # far less than the integration accuracy there, which is not a decrease of the law)
    for j in np.nonzero(np.diff(k) < -R.k_tolerance(tr))[0]:
        assert any(a <= t[j] and t[j + 1] <= b for a, b in phases), t[j]
    # in a decay phase k follows k(ds) exp(-sigma (t - ds)) to the integration tolerance
    a, b = max(phases, key=lambda p: p[1] - p[0])
    sel = (t >= a) & (t <= b)
    k_a = k[np.searchsorted(t, a)]
    np.testing.assert_allclose(k[sel], k_a * np.exp(-sc.sigma * (t[sel] - a)), rtol=1e-5)


def test_decay_lets_e_leave_again_and_the_square_root_law_brings_it_back_faster(runs, steps):
    # Fig. 17: the decrease is too fast, e leaves the tube during decay; (9) takes longer
    # than the two-exponent law to force it back (Figs. 17/19)
    tr = steps["exploratory_decay"]
    phases = R.decay_intervals(tr, runs["exploratory_decay"].case.scenario.t_end)
    assert any(a < x <= b for x in tr.exits for a, b in phases)
    slow = runs["exploratory_decay"].extra["excursions_after_decay"]
    fast = runs["exploratory_dual"].extra["excursions_after_decay"]
    assert len(slow) and len(fast) and slow.mean() > fast.mean()
    # every excursion of (9) after the transient ends: e is inside at t_end
    assert runs["exploratory_decay"].extra["inside_at_end"]


def test_noise_inside_the_bound_changes_little(runs):
    # Sec. VI: with ||n|| < lambda the strategies still work as without noise
    noisy = [r for r in runs.values() if r.case.group == "noise"]
    assert len(noisy) == 9
    for r in noisy:
        assert r.case.scenario.noise_bound < r.case.scenario.lam
        base = runs[r.case.key.removeprefix("noise_")]
        assert base.extra["inside_excl_gust"] - r.extra["inside_excl_gust"] < R.NOISE_COST, r.case.key
        assert np.isfinite(r.metrics["k_max"])


def test_noise_over_the_bound_tracks_the_wrong_signal(runs):
    # (8) violated: the loop lambda-tracks y_ref - n; the true error leaves the tube
    r = runs["noise_over_bound"]
    tr, sc = r.traj, r.case.scenario
    n, _, _ = Noise.evaluate(sc.noise, tr.t)
    assert np.abs(n).max() >= sc.lam
    true_e = tr.phi - reference(tr.t, sc)
    np.testing.assert_allclose(true_e + n, tr.e, atol=1e-12)          # e = phi - (y_ref - n)
    lo, hi = M.gust_window(sc.gust_time, sc.gust_width)
    rest = (tr.t >= M.T_TRANSIENT) & ((tr.t < lo) | (tr.t > hi))
    assert np.abs(true_e[rest]).max() > sc.lam                        # the true error leaves the tube
    assert r.extra["inside_excl_gust"] >= R.WORKS_INSIDE               # while e stays inside
    assert r.extra["inside_at_end"]


def test_summary_verdicts_agree_with_the_asserted_claims(runs):
    # the claims table of summary.md says "reproduced" for every claim asserted above
    verdict = {c.claim: c.reproduced for c in R.paper_claims(runs)}
    holds = ["output is captured", "gain converges to a constant", "torque reflects the local disturbance",
             "quite hard to detect", "control torque reflects the peak", "increases monotonically",
             "forced into the tube", "k decreases after a t_d-stay", "e leaves the tube again",
             "increases too slowly", "still work", "wrong signal"]
    for needle in holds:
        matching = [v for text, v in verdict.items() if needle in text]
        assert matching and all(v is True for v in matching), needle
