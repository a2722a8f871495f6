"""Checks of the scipy reference (tests/reference.py) on its own, without the extension.

The reference is what the extension is judged against, so it is checked here
against things that do not depend on it: closed-form solutions of linearised and
decaying cases, finite differences of its own Jacobian and signals, the definition
(7) of the control torque, the structure the automaton of docs/hybrid.md imposes on
event sequences, and self-convergence as the tolerance shrinks.
"""
from __future__ import annotations

import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as R  # noqa: E402


def scenario(**changes):
    """A stand-in namespace with the Scenario's field names (the reference uses getattr)."""
    fields = dict(R.DEFAULTS)
    fields.update(changes)
    return types.SimpleNamespace(**fields)


EXPLORATORY = dict(ref_amp=0.8, ref_freq=5.0)
FOVEAL = dict(ref_amp=0.2, ref_freq=25.0)


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def explor_decay():
    """Exploratory reference, decay adaptor, short dwell: entries, exits and a decay phase in 1.5 s."""
    p = scenario(adaptor="decay", t_d=0.2, **EXPLORATORY)
    t = np.linspace(0.0, 1.5, 151)
    return p, {rt: R.simulate_reference(p, t, rtol=rt, t_end=1.5) for rt in (1e-8, 1e-10, 1e-12)}


@pytest.fixture(scope="module")
def passive_decay():
    p = scenario(adaptor="decay", t_d=0.2)
    return p, R.simulate_reference(p, np.linspace(0.0, 3.0, 301), t_end=3.0)


@pytest.fixture(scope="module")
def passive_monotone():
    p = scenario(adaptor="monotone")
    return p, R.simulate_reference(p, np.linspace(0.0, 3.0, 301), t_end=3.0)


# ----------------------------------------------------------------------------- pieces
@pytest.mark.parametrize("mode", [R.GROW_SQ, R.GROW_SQRT, R.HOLD, R.DECAY])
def test_jacobian_matches_central_differences(mode):
    p = scenario(adaptor="dual", noise=((0.03, 7.0, 0.4), (0.02, 31.0, 1.1)), **EXPLORATORY)
    P = R.Params(p)
    f, jac = R.rhs(P, mode), R.jacobian(P, mode)
    rng = np.random.default_rng(11)
    for _ in range(20):
        t = rng.uniform(0.0, 40.0)
        yr, _ = R.reference_signal(P, t)
        n, _ = R.noise_signal(P, t)
        # e well outside the tube (s ~ 0.05..0.5) so that grow_sqrt is differentiable
        e = rng.choice([-1.0, 1.0]) * (P.lam + rng.uniform(0.05, 0.5))
        y = np.array([e + yr - n, rng.uniform(-20, 20), rng.uniform(0.0, 0.5)])
        J = jac(t, y)
        scale = np.array([1e-6, 1e-5, 1e-7])
        Jfd = np.empty((3, 3))
        for j in range(3):
            dy = np.zeros(3)
            dy[j] = scale[j]
            Jfd[:, j] = (f(t, y + dy) - f(t, y - dy)) / (2 * scale[j])
        np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-6 * np.abs(Jfd).max())


def test_noise_derivative_and_bound():
    comps = ((0.05, 3.0, 0.2), (0.04, 40.0, -1.0), (0.01, 300.0, 2.5))
    P = R.Params(scenario(noise=comps))
    for t in np.linspace(0.0, 5.0, 17):
        n, dn = R.noise_signal(P, t)
        d = 1e-6
        fd = (R.noise_signal(P, t + d)[0] - R.noise_signal(P, t - d)[0]) / (2 * d)
        assert dn == pytest.approx(fd, rel=1e-6, abs=1e-9)
        assert abs(n) <= sum(abs(a) for a, _, _ in comps)


def test_force_and_reference_signals():
    P = R.Params(scenario(**EXPLORATORY))
    assert R.force(P, 0.0) == pytest.approx(0.1 + 2.0 * math.exp(-400.0))
    assert R.force(P, 20.0) == pytest.approx(0.1 * math.cos(20.0) + 2.0)
    yr, dyr = R.reference_signal(P, 0.05)  # quarter period of 5 Hz
    assert yr == pytest.approx(0.8) and abs(dyr) < 1e-12


# ----------------------------------------------------------------------------- closed forms
def _linear_solution(a1, a0, x0, v0, t):
    """x'' + a1 x' + a0 x = 0 with real distinct roots."""
    disc = math.sqrt(a1 * a1 / 4.0 - a0)
    r1, r2 = -a1 / 2.0 + disc, -a1 / 2.0 - disc
    c2 = (v0 - r1 * x0) / (r2 - r1)
    c1 = x0 - c2
    return c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)


def test_open_loop_small_angle_matches_linearisation():
    """No force, no control, tiny angle: J0 phi'' = (m g L/2 - a^2 c) phi - a^2 d phi'.
    The inverted pendulum grows like exp(16.7 t); the nonlinearity is O(phi^2) ~ 1e-10."""
    p = scenario(F_amp=0.0, gust_amp=0.0, gamma=0.0, lam=10.0, phi0=1e-6)
    t = np.linspace(0.0, 0.4, 41)
    r = R.simulate_reference(p, t, t_end=0.4)
    J0 = p.m * p.L ** 2 / 3
    a0 = -(p.m * p.g * p.L / 2 - p.a ** 2 * p.c) / J0
    a1 = p.a ** 2 * p.d / J0
    exact = _linear_solution(a1, a0, 1e-6, 0.0, t)
    assert r.n_events == 0 and list(r.entries) == [0.0]
    np.testing.assert_allclose(r.phi, exact, rtol=1e-8)


def test_constant_gain_closed_loop_matches_linearisation():
    """k held constant (hold mode throughout), small angle: the PD law adds k and kappa k;
    the fast pole is near -kappa k / J0 = -6250 1/s, so this exercises the stiff part."""
    k = 0.01
    p = scenario(F_amp=0.0, gust_amp=0.0, lam=10.0, k0=k, phi0=1e-6, dphi0=-3e-4)
    t = np.linspace(0.0, 1.0, 51)
    r = R.simulate_reference(p, t, t_end=1.0)
    J0 = p.m * p.L ** 2 / 3
    a0 = -(p.m * p.g * p.L / 2 - p.a ** 2 * p.c - k) / J0
    a1 = (p.a ** 2 * p.d + p.kappa * k) / J0
    exact = _linear_solution(a1, a0, 1e-6, -3e-4, t)
    np.testing.assert_allclose(r.k, k, rtol=0, atol=0)
    np.testing.assert_allclose(r.phi, exact, rtol=1e-7, atol=1e-16)
    # u = -(k e + kappa k de) with kdot = 0
    np.testing.assert_allclose(r.u, -(k * r.phi + p.kappa * k * r.dphi), rtol=1e-12, atol=1e-22)


def test_control_torque_is_the_definition_along_the_solution(passive_monotone):
    """u = -(k e + kappa d/dt(k e)) with d/dt taken by central differences of the
    reference's own output, inside an outside (grow) phase and a hold phase."""
    p, r0 = passive_monotone
    assert len(r0.exits) >= 1
    d = 1e-6
    for ta, tb in ((r0.exits[0], r0.entries[1]), (r0.entries[1], r0.exits[1])):
        tc = np.linspace(ta, tb, 7)[1:-1]
        tt = np.sort(np.concatenate([tc - d, tc, tc + d]))
        r = R.simulate_reference(p, tt, t_end=float(tt[-1]) + 1e-3)
        ke = r.k * r.e
        ddt = (ke[2::3] - ke[0::3]) / (2 * d)
        u_def = -(ke[1::3] + p.kappa * ddt)
        np.testing.assert_allclose(r.u[1::3], u_def, rtol=1e-6, atol=1e-9 * np.abs(r.u).max())


# ----------------------------------------------------------------------------- convergence
def test_self_convergence_as_rtol_shrinks(explor_decay):
    p, runs = explor_decay
    best = runs[1e-12]
    assert best.n_events >= 6 and len(best.decay_starts) >= 1
    d8, d10 = {}, {}
    for name in ("phi", "dphi", "k", "u"):
        scale = np.abs(getattr(best, name)).max()
        d8[name] = np.abs(getattr(runs[1e-8], name) - getattr(best, name)).max() / scale
        d10[name] = np.abs(getattr(runs[1e-10], name) - getattr(best, name)).max() / scale
        assert d10[name] < d8[name] / 10, (name, d8[name], d10[name])
        assert d10[name] < 1e-8, (name, d10[name])
    for ev in ("entries", "exits", "decay_starts"):
        a8, a10, ab = (getattr(runs[rt], ev) for rt in (1e-8, 1e-10, 1e-12))
        assert len(a8) == len(a10) == len(ab)
        e8, e10 = np.abs(a8 - ab).max(), np.abs(a10 - ab).max()
        assert e10 <= 1e-10 and e10 <= e8, (ev, e8, e10)


# ----------------------------------------------------------------------------- adaptor laws
def test_monotone_gain_never_decreases(passive_monotone):
    p, r = passive_monotone
    assert r.k[-1] > 0
    for sg in r.segments:
        assert np.all(np.diff(sg.ys[2]) >= 0.0), sg.mode
    assert np.all(np.diff(r.k) >= 0.0)
    assert set(r.mode) <= {R.GROW_SQ, R.HOLD}


def test_gain_constant_in_hold(passive_decay, passive_monotone):
    for _, r in (passive_decay, passive_monotone):
        holds = [sg for sg in r.segments if sg.mode == R.HOLD]
        assert holds
        for sg in holds:
            np.testing.assert_allclose(sg.ys[2], sg.ys[2][0], rtol=1e-14, atol=0)


def test_decay_phase_is_exponential(passive_decay):
    p, r = passive_decay
    decays = [sg for sg in r.segments if sg.mode == R.DECAY]
    assert decays and decays[0].t1 - decays[0].t0 > 1.0
    for sg in decays:
        expect = sg.ys[2][0] * np.exp(-p.sigma * (sg.ts - sg.t0))
        np.testing.assert_allclose(sg.ys[2], expect, rtol=1e-9)
    # and at the requested output times
    sel = np.array([m == R.DECAY for m in r.mode])
    sg = decays[0]
    inside = sel & (r.t >= sg.t0) & (r.t < sg.t1)
    np.testing.assert_allclose(r.k[inside], sg.ys[2][0] * np.exp(-p.sigma * (r.t[inside] - sg.t0)), rtol=1e-9)


# ----------------------------------------------------------------------------- event structure
def _check_event_structure(p, r, h=0.0):
    P = R.Params(p)
    kinds = [kind for _, kind, _ in r.event_log if kind in ("entry", "exit")]
    inside = len(r.entries) and r.entries[0] == 0.0
    expected = "exit" if inside else "entry"
    for kind in kinds:  # entries and exits alternate
        assert kind == expected
        expected = "entry" if kind == "exit" else "exit"
    times = [t for t, _, _ in r.event_log]
    assert np.all(np.diff(times) > 0.0), "events strictly ordered in time, no zero-length segment"
    for sg in r.segments:
        assert sg.t1 > sg.t0
    last_entry = 0.0 if inside else -math.inf
    for t, kind, y in r.event_log:
        s = R.s_of(P, t, y)
        if kind == "entry":
            assert abs(s) < 1e-12, (t, s)
            last_entry = t
        elif kind == "exit":
            assert abs(s - h) < 1e-12, (t, s)
        elif kind == "dwell":
            assert t - last_entry == pytest.approx(p.t_d, abs=1e-12)
        elif kind == "exponent":
            assert abs(s - p.dual_switch) < 1e-12


def test_event_structure_decay(explor_decay, passive_decay):
    p, runs = explor_decay
    _check_event_structure(p, runs[1e-10])
    p, r = passive_decay
    _check_event_structure(p, r)
    assert len(r.decay_starts) >= 1
    # decay phases end by an exit, never by a new entry (inside already)
    for sg, nxt in zip(r.segments, r.segments[1:]):
        if sg.mode == R.DECAY:
            assert nxt.mode in R.OUTSIDE


def test_event_structure_dual_with_chattering():
    """Passive dual with k0 = 0: the square-root law bounces e off the tube many times."""
    p = scenario(adaptor="dual")
    r = R.simulate_reference(p, np.linspace(0.0, 0.04, 41), t_end=0.04)
    assert len(r.entries) >= 5
    _check_event_structure(p, r)
    assert set(r.mode) <= {R.GROW_SQRT, R.HOLD}


def test_hysteresis_moves_exits_to_h_and_converges():
    p = scenario(adaptor="monotone")
    t = np.linspace(0.0, 2.0, 101)
    base = R.simulate_reference(p, t, t_end=2.0)
    diffs = []
    for h in (1e-3, 1e-5):
        r = R.simulate_reference(p, t, t_end=2.0, hysteresis=h)
        _check_event_structure(p, r, h)
        assert len(r.exits) == len(base.exits)
        assert np.all(r.exits > base.exits)  # recognised later
        diffs.append(np.abs(r.k - base.k).max())
    assert diffs[1] < diffs[0] / 10


def test_event_count_matches_sign_changes_on_a_dense_grid():
    """Foveal monotone: |y_ref| peaks at lam, so s grazes 0 at every half period.
    Every sign change of s on a dense grid of the reference's own output must be an
    event in that grid interval."""
    p = scenario(adaptor="monotone", **FOVEAL)
    T = 0.2
    t = np.linspace(0.0, T, 8001)
    r = R.simulate_reference(p, t, t_end=T, exact_eval=False)
    s = np.abs(r.e) - p.lam
    idx = np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0]
    ev = np.sort(np.concatenate([r.entries[r.entries > 0], r.exits]))
    assert len(idx) >= 4
    for i in idx:
        assert np.any((ev >= t[i]) & (ev <= t[i + 1])), (t[i], t[i + 1])
    assert len(ev) >= len(idx)


# ----------------------------------------------------------------------------- guards
def test_start_on_the_surface_moving_out_is_not_an_entry():
    p = scenario(phi0=0.2, dphi0=1.0)  # s(0) = 0 exactly, rising: outside from t = 0
    r = R.simulate_reference(p, [0.0, 0.01], t_end=0.01)
    assert r.mode[0] == R.GROW_SQ
    assert len(r.entries) == 0 or r.entries[0] > 1e-6


def test_start_on_the_surface_moving_in_enters_at_once():
    p = scenario(phi0=0.2, dphi0=-1.0)  # s(0) = 0 exactly, falling
    r = R.simulate_reference(p, [0.0, 0.005], t_end=0.005)
    assert r.mode[0] == R.GROW_SQ
    assert 0.0 < r.entries[0] < 1e-9
    # gravity and F push it back out about a millisecond later: one genuine exit
    assert r.event_log[0][1] == "entry"
    assert len(r.exits) >= 1 and r.exits[0] > 1e-4


def test_event_cap_raises_clear_error():
    p = scenario(adaptor="dual")
    with pytest.raises(R.TooManyEvents, match="more than 3 events"):
        R.simulate_reference(p, t_end=1.0, max_events=3)


def test_accepts_any_object_with_the_field_names():
    class Minimal:  # only a few fields: the rest take the Scenario defaults
        adaptor = "monotone"
        t_end = 0.05
    r = R.simulate_reference(Minimal(), [0.0, 0.05])
    r2 = R.simulate_reference(scenario(t_end=0.05), [0.0, 0.05])
    np.testing.assert_array_equal(r.phi, r2.phi)


def test_rejects_unknown_adaptor():
    with pytest.raises(ValueError, match="adaptor"):
        R.simulate_reference(scenario(adaptor="nope"), t_end=0.1)
