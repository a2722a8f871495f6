"""The extension (vibrissa.simulate) against the independent scipy reference.

The reference (tests/reference.py) integrates the hand-written eq. (1) with scipy's
Radau at rtol 1e-11 and its own implementation of docs/hybrid.md; it is taken as
exact.  Compared: the state, e and M_u at common output times (errors relative to
the largest magnitude of each signal over the run) and the event times (same number
of entries, exits, decay starts and exponent switches; times close).  Both sides
use the same exit hysteresis h.

Horizons in the default run are short (the reference is slow, and the dual adaptor
chatters along |e| = lam for its first ~0.06 s in the passive case, each bounce a
separate integration); the full 40 s runs are marked slow.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("vibrissa._core", reason="compiled extension not built")
import vibrissa  # noqa: E402
from vibrissa import Scenario, simulate  # noqa: E402  (fails loudly if the API is missing)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as R  # noqa: E402

REF_RTOL = 1e-11
SIGNALS = ("phi", "dphi", "k", "e", "u")
EVENTS = ("entries", "exits", "decay_starts", "exponent_switches")

# Short horizons (s) of the default run, per paper mode and adaptor. Decay cases are
# long enough for one decay phase to start (entry + t_d) where the dynamics allow.
SHORT = {
    ("passive", "monotone"): 3.0, ("passive", "decay"): 3.0, ("passive", "dual"): 0.04,
    ("exploratory", "monotone"): 2.0, ("exploratory", "decay"): 2.5, ("exploratory", "dual"): 0.04,
    ("foveal", "monotone"): 0.5, ("foveal", "decay"): 0.5, ("foveal", "dual"): 0.04,
}
# Exit hysteresis used on both sides. h = 0 is the paper's law; for the dual adaptor
# the extension's default (1e-15 rad, the resolution floor of the tube chart: see
# docs/hybrid.md) is used, so the automaton is the same one on both sides. Both sides
# integrate the dual adaptor in tube coordinates, each with its own implementation.
HYST = {"monotone": 0.0, "decay": 0.0, "dual": vibrissa.SolverOptions().hysteresis}

_REF_CACHE: dict = {}


def reference(sc, t_eval, h, rtol=REF_RTOL):
    key = (sc, tuple(t_eval), h, rtol)
    if key not in _REF_CACHE:
        _REF_CACHE[key] = R.simulate_reference(sc, t_eval, rtol=rtol, atol=rtol * 1e-3, hysteresis=h,
                                               max_events=20000)
    return _REF_CACHE[key]


def torque_scale(sc, ref):
    """Scale of M_u = -(k e + kappa (kdot e + k de)) before cancellation.

    e = phi - y_ref + n and de = dphi - dy_ref + dn are differences of signals that
    nearly cancel while tracking (exploratory case: dphi ~ dy_ref ~ 25 rad/s, de ~ 0),
    so max |M_u| (~4e-3 N m there) understates how a relative state error eps shows
    up in M_u: as eps k kappa |dphi|.  The scale is therefore the max over t of
    |k| (|phi| + |y_ref| + |n|) + kappa (|kdot| |e| + |k| (|dphi| + |dy_ref| + |dn|)),
    the magnitudes of the products before the differences are taken."""
    P = R.Params(sc)
    terms = []
    for t, phi, dphi, k, mode in zip(ref.t, ref.phi, ref.dphi, ref.k, ref.mode):
        e, de = R.error_signal(P, t, phi, dphi)
        yr, dyr = R.reference_signal(P, t)
        n, dn = R.noise_signal(P, t)
        kd, _, _ = R.kdot_law(P, mode, abs(e) - P.lam, k)
        terms.append(abs(k) * (abs(phi) + abs(yr) + abs(n))
                     + P.kappa * (abs(kd * e) + abs(k) * (abs(dphi) + abs(dyr) + abs(dn))))
    return max(terms)


def deviations(traj, ref, sc=None):
    """Max deviation of each signal relative to its scale, and of event times (s).
    The scale is the max magnitude of the signal; for M_u see :func:`torque_scale`."""
    out = {}
    sc = traj.scenario if sc is None else sc
    for name in SIGNALS:
        a, b = np.asarray(getattr(traj, name)), getattr(ref, name)
        scale = torque_scale(sc, ref) if name == "u" else np.abs(b).max()
        out[name] = float(np.abs(a - b).max() / max(scale, 1e-300))
    for name in EVENTS:
        a, b = np.asarray(getattr(traj, name)), getattr(ref, name)
        out["n_" + name] = (len(a), len(b))
        out["dt_" + name] = float(np.abs(a - b).max()) if len(a) == len(b) and len(a) else 0.0
    return out


def assert_agrees(dev, state_tol, time_tol, context, signals=SIGNALS):
    for name in EVENTS:
        na, nb = dev["n_" + name]
        assert na == nb, f"{context}: {name}: extension {na}, reference {nb}"
        assert dev["dt_" + name] <= time_tol, f"{context}: {name} times differ by {dev['dt_' + name]:.3g} s"
    for name in signals:
        assert dev[name] <= state_tol, f"{context}: {name} deviates by {dev[name]:.3g} (relative)"


def ext(sc, t_eval, rtol, h):
    return simulate(sc, t_eval, rtol=rtol, atol=rtol * 1e-3, hysteresis=h)


# Tolerances for the extension at rtol 1e-9 against the reference at 1e-11: the
# extension documents a global error near rtol; allowed: 1e3 rtol relative for the
# signals, 1e-6 s for event times (a state error eps moves a crossing by eps/|ds/dt|).
STATE_TOL_1E9 = 1e-6
TIME_TOL_1E9 = 1e-6


@pytest.mark.parametrize("adaptor", ["monotone", "decay", "dual"])
@pytest.mark.parametrize("mode", ["passive", "exploratory", "foveal"])
def test_paper_modes_short(mode, adaptor):
    T = SHORT[mode, adaptor]
    h = HYST[adaptor]
    sc = Scenario.paper(mode, adaptor=adaptor).replace(t_end=T)
    t = np.linspace(0.0, T, 201)
    ref = reference(sc, t, h)
    assert ref.n_events >= 2, "a comparison without events would not test the automaton"
    dev = deviations(ext(sc, t, 1e-9, h), ref)
    assert_agrees(dev, STATE_TOL_1E9, TIME_TOL_1E9, f"{mode}/{adaptor} T={T}")


def test_passive_dual_events_and_angle():
    """What does agree tightly in the chattering start of passive dual: every event
    (7 entries, 6 exits in 0.04 s) and the angle."""
    T, h = SHORT["passive", "dual"], HYST["dual"]
    sc = Scenario.paper("passive", adaptor="dual").replace(t_end=T)
    t = np.linspace(0.0, T, 201)
    ref = reference(sc, t, h)
    dev = deviations(ext(sc, t, 1e-9, h), ref)
    assert len(ref.entries) >= 5
    for name in EVENTS:
        assert dev["n_" + name][0] == dev["n_" + name][1], (name, dev)
        assert dev["dt_" + name] <= TIME_TOL_1E9, (name, dev)
    assert dev["phi"] <= STATE_TOL_1E9 and dev["e"] <= STATE_TOL_1E9, dev


@pytest.mark.parametrize("mode, adaptor", [("passive", "decay"), ("exploratory", "monotone"),
                                           ("passive", "dual")])
def test_error_shrinks_with_tolerance(mode, adaptor):
    T = SHORT[mode, adaptor]
    h = HYST[adaptor]
    sc = Scenario.paper(mode, adaptor=adaptor).replace(t_end=T)
    t = np.linspace(0.0, T, 201)
    ref = reference(sc, t, h)
    devs = {rt: deviations(ext(sc, t, rt, h), ref) for rt in (1e-5, 1e-7, 1e-9)}
    worst = {rt: max(d[n] for n in ("phi", "dphi", "k")) for rt, d in devs.items()}
    assert worst[1e-7] < worst[1e-5] / 5 and worst[1e-9] < worst[1e-7] / 5, worst
    for rt in (1e-7, 1e-9):  # the event sets coincide from 1e-7 on
        for name in EVENTS:
            assert devs[rt]["n_" + name][0] == devs[rt]["n_" + name][1], (rt, name, devs[rt])
    tw = {rt: max(devs[rt]["dt_" + n] for n in EVENTS) for rt in (1e-7, 1e-9)}
    assert tw[1e-9] < tw[1e-7] or tw[1e-9] < 1e-12, tw


def _random_scenario(rng, mode):
    base = Scenario.paper(mode, adaptor=str(rng.choice(["monotone", "decay"])))
    lam = float(rng.uniform(0.1, 0.3))
    # noise inside the bound (8): sum |a_i| < lam, smooth, bands up to 60 rad/s
    ncomp = int(rng.integers(1, 4))
    amps = rng.dirichlet(np.ones(ncomp)) * rng.uniform(0.1, 0.6) * lam
    noise = tuple((float(a), float(rng.uniform(1.0, 60.0)), float(rng.uniform(0, 2 * np.pi)))
                  for a in amps)
    return base.replace(
        m=float(base.m * rng.uniform(0.7, 1.4)), c=float(base.c * rng.uniform(0.5, 2.0)),
        d=float(base.d * rng.uniform(0.5, 2.0)), L=float(base.L * rng.uniform(0.8, 1.25)),
        lam=lam, gamma=float(rng.uniform(20.0, 100.0)), t_d=float(rng.uniform(0.1, 0.5)),
        sigma=float(rng.uniform(0.1, 1.0)), k0=float(rng.uniform(0.0, 0.01)),
        phi0=float(rng.uniform(-0.1, 0.1)), noise=noise, t_end=1.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_randomised_parameters_with_noise(seed):
    rng = np.random.default_rng(seed)
    mode = ["passive", "exploratory", "passive"][seed - 1]
    sc = _random_scenario(rng, mode)
    assert sc.noise_bound < sc.lam
    t = np.linspace(0.0, sc.t_end, 201)
    ref = reference(sc, t, 0.0)
    dev = deviations(ext(sc, t, 1e-9, 0.0), ref)
    assert_agrees(dev, STATE_TOL_1E9, TIME_TOL_1E9, f"seed {seed}: {sc}")


@pytest.mark.slow
@pytest.mark.parametrize("adaptor", ["monotone", "decay"])
@pytest.mark.parametrize("mode", ["passive", "exploratory", "foveal"])
def test_paper_modes_full_horizon(mode, adaptor):
    sc = Scenario.paper(mode, adaptor=adaptor)
    t = np.linspace(0.0, sc.t_end, 801)
    ref = R.simulate_reference(sc, t, rtol=1e-10, atol=1e-13, hysteresis=0.0, max_events=20000)
    dev = deviations(ext(sc, t, 1e-8, 0.0), ref)
    # rtol 1e-8 against 1e-10 over 40 s: the same allowance of 1e3 rtol on the signals
    assert_agrees(dev, 1e-5, 1e-5, f"{mode}/{adaptor} 40 s")


# Dual horizons of the slow run: the passive case through its chattering start
# (117 entries by 0.06 s) into the sliding phase, where scipy's Radau at rtol 1e-10
# needs steps of ~1.5e-7 s (the sliding oscillation of s near 1e-7 rad at ~8e4 rad/s).
DUAL_LONG = {"passive": 0.07, "exploratory": 0.3, "foveal": 0.3}


def outside_torque_check(sc, ref, fine, coarse, scale):
    """M_u at the samples where the reference is in grow_sqrt, by what decides it there.

    M_u = -(k e + kappa (kdot e + k de)) with kdot = gamma sqrt(s), s = |e| - lam, so
    dM_u/ds = -kappa e gamma / (2 sqrt(s)) grows without bound as s -> 0: near the
    boundary a state error far inside the 1e3-rtol allowance moves M_u by more than 1e3
    rtol of its scale (passive, t = 0.0581 s: s = 1.2e-9 rad, a difference of 3.3e-12
    rad in s at rtol 1e-9 is 4.8e-7 N m in M_u). There M_u must (a) differ from the
    reference by what the difference of s implies through the law, within a factor 2
    (plus 1e3 rtol of the scale), and (b) converge: 5x closer at 10x smaller rtol.
    Returns the largest relative deviation at those samples for each of the two runs."""
    P = R.Params(sc)
    outside = np.array([m == R.GROW_SQRT for m in ref.mode])
    assert outside.any()
    dev = {}
    for name, (tr, rtol) in {"fine": fine, "coarse": coarse}.items():
        du = np.abs(np.asarray(tr.u) - ref.u)
        implied = np.array([P.kappa * abs(e) * abs(R.kdot_law(P, R.GROW_SQRT, abs(e) - P.lam, k)[0]
                                                    - R.kdot_law(P, R.GROW_SQRT, abs(er) - P.lam, k)[0])
                            for e, er, k in zip(tr.e, ref.e, ref.k)])
        allowed = 2.0 * implied + 1e3 * rtol * scale
        bad = outside & (du > allowed)
        assert not bad.any(), (f"{name} rtol {rtol:g}: M_u off by more than the difference of s "
                               f"implies at t = {ref.t[bad][:5]}: {du[bad][:5]} > {allowed[bad][:5]}")
        dev[name] = float(du[outside].max() / scale)
    assert dev["fine"] < dev["coarse"] / 5, dev
    return dev


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["passive", "exploratory", "foveal"])
def test_paper_modes_dual_longer(mode):
    """Dual adaptor on longer horizons than the default run: both sides integrate it in
    tube coordinates (docs/hybrid.md, "Coordinates"). The extension at rtol 1e-9 has
    the reference's events (at rtol 1e-10) within 1e-6 s and its state within 1e3 rtol
    (in physical coordinates M_u deviated by 1.1e-5 and grazing entry times by 5.2e-6 s
    in the exploratory and foveal cases); M_u too off grow_sqrt (inside the tube), and
    in grow_sqrt by :func:`outside_torque_check`. Measured (relative to the scales of deviations()):
    phi 7.6e-11 / 3.2e-11 / 8.6e-11, k 3.5e-9 / 6.8e-10 / 8.0e-10 (passive /
    exploratory / foveal); M_u inside the tube 9.0e-9 / 1.3e-9 / 1.0e-9, outside 8.0e-6
    / 2.0e-7 / 1.1e-7, 8.4e-5 / 2.1e-6 / 1.2e-6 at rtol 1e-8."""
    T = DUAL_LONG[mode]
    sc = Scenario.paper(mode, adaptor="dual").replace(t_end=T)
    t = np.linspace(0.0, T, 201)
    ref = R.simulate_reference(sc, t, rtol=1e-10, atol=1e-13, hysteresis=HYST["dual"], max_events=20000)
    tr = ext(sc, t, 1e-9, HYST["dual"])
    dev = deviations(tr, ref)
    context = f"{mode}/dual {T} s"
    assert_agrees(dev, STATE_TOL_1E9, TIME_TOL_1E9, context, signals=[n for n in SIGNALS if n != "u"])
    scale = torque_scale(sc, ref)
    smooth = np.array([m != R.GROW_SQRT for m in ref.mode])   # M_u smooth in the state there
    assert smooth.any()
    du_in = float(np.abs(np.asarray(tr.u) - ref.u)[smooth].max() / scale)
    assert du_in <= STATE_TOL_1E9, f"{context}: M_u off grow_sqrt deviates by {du_in:.3g}"
    outside_torque_check(sc, ref, (tr, 1e-9), (ext(sc, t, 1e-8, HYST["dual"]), 1e-8), scale)


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_randomised_dual_scenarios_with_noise_converge_to_the_reference(seed):
    """Seeded random dual scenarios with output noise, from k0 = 0 (so the first 0.06 s
    hold 9-26 entries: the onset of sliding): the same events as the reference at every
    rtol from 1e-6 to 1e-10, k and phi errors shrinking with rtol (no plateau), k within
    1e-6 relative and phi within 1e-6 rad from rtol 1e-8 on. Measured: k 4e-6 / 1e-7 /
    4e-10, phi 5e-8 / 2e-9 / 5e-12 (seed 13)."""
    rng = np.random.default_rng(seed)
    sc = _random_scenario(rng, ["passive", "exploratory", "foveal"][seed % 3]).replace(
        adaptor="dual", t_end=0.06, k0=0.0)
    assert sc.noise
    t = np.linspace(0.0, sc.t_end, 101)
    ref = R.simulate_reference(sc, t, rtol=1e-10, atol=1e-13, hysteresis=HYST["dual"], max_events=100000)
    assert len(ref.entries) >= 5
    err_k, err_phi = {}, {}
    for rtol in (1e-6, 1e-8, 1e-10):
        tr = simulate(sc, t, rtol=rtol, atol=rtol * 1e-3)
        for name in EVENTS:
            assert len(getattr(tr, name)) == len(getattr(ref, name)), (rtol, name)
        err_k[rtol] = np.abs(tr.k - ref.k).max() / np.abs(ref.k).max()
        err_phi[rtol] = np.abs(tr.phi - ref.phi).max()
    assert err_k[1e-6] > err_k[1e-8] > err_k[1e-10], err_k
    assert err_phi[1e-6] > err_phi[1e-8] > err_phi[1e-10], err_phi
    assert err_k[1e-8] < 1e-6 and err_phi[1e-8] < 1e-6, (err_k, err_phi)
