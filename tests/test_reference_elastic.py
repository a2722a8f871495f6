"""The scipy reference (tests/reference.py) with the elastic two-segment plant ("elastic:2").

The reference integrates the closed loop of the hand-written double pendulum
(handwritten.double_pendulum_acceleration) with its own automaton and Jacobian, without
the extension or vibrissa.model.  Checked here, independently of the generated code:

* the interface: the fields ``plant`` and ``plant_params``, the result's ``q``, ``dq``;
* the hand-written acceleration solves M q'' = rhs, and its complex-step partial
  derivatives match high-order finite differences;
* the Jacobians (rod: analytic; elastic:2: complex step plus the analytic controller
  part) against central differences of the vector field, every mode, both charts;
* the stiff-joint limit: as k_bend grows, phi, k and u of the elastic:2 closed loop
  tend to those of the rod, at first order in 1 / k_bend;
* the dual adaptor's tube chart against the physical chart (same events and states);
* self-convergence (rtol 1e-8 against 1e-10) for each adaptor, with output noise.
"""
from __future__ import annotations

import ast
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import reference as R  # noqa: E402
from handwritten import double_pendulum_acceleration, hand_double_pendulum  # noqa: E402

#: The project's defaults for two links (N m/rad, N m s/rad).
K_BEND, D_BEND = 1.32e-2, 1.44e-5
ELASTIC = dict(plant="elastic:2", plant_params=dict(k_bend=K_BEND, d_bend=D_BEND))
EXPLORATORY = dict(ref_amp=0.8, ref_freq=5.0)
NOISE = ((1e-3, 300.0, 0.1),)
#: m, c, d, L, a, g as the tests use them (the reference's DEFAULTS hold the same).
PLANT = dict(m=0.003, c=5.7, d=0.2, L=0.04, a=0.004, g=9.81)


def scenario(**changes):
    """A plain namespace with the Scenario's field names (the reference uses getattr)."""
    fields = dict(R.DEFAULTS)
    fields.update(PLANT)
    fields.update(changes)
    return types.SimpleNamespace(**fields)


def rel_dev(a, b):
    """max |a - b| / max |b| (columnwise for 2-d arrays)."""
    a, b = np.asarray(a), np.asarray(b)
    return np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)


def torque_scale(p, r):
    """Scale of u = -(k e + kappa (kdot e + k de)) before the cancellations in e and de
    (as in test_agreement): max over t of |k| (|phi| + |y_ref| + |n|)
    + kappa (|kdot e| + |k| (|dphi| + |dy_ref| + |dn|))."""
    P = R.Params(p)
    out = 0.0
    for t, phi, dphi, k, mode in zip(r.t, r.phi, r.dphi, r.k, r.mode):
        e, _ = R.error_signal(P, t, phi, dphi)
        yr, dyr = R.reference_signal(P, t)
        n, dn = R.noise_signal(P, t)
        kd, _, _ = R.kdot_law(P, mode, abs(e) - P.lam, k)
        out = max(out, abs(k) * (abs(phi) + abs(yr) + abs(n))
                  + P.kappa * (abs(kd * e) + abs(k) * (abs(dphi) + abs(dyr) + abs(dn))))
    return out


# ----------------------------------------------------------------------------- interface
def test_reference_stays_independent():
    """reference.py and handwritten.py import neither vibrissa nor casadi."""
    for name in ("reference.py", "handwritten.py"):
        tree = ast.parse((HERE / name).read_text())
        mods = [a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names]
        mods += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
        assert not [m for m in mods if m.split(".")[0] in ("vibrissa", "casadi")], (name, mods)


def test_plant_fields_are_checked():
    with pytest.raises(ValueError, match="'plant'"):
        R.simulate_reference(scenario(plant="elastic:3"), t_end=0.01)
    with pytest.raises(ValueError, match="k_bend"):
        R.simulate_reference(scenario(plant="elastic:2", plant_params=dict(d_bend=D_BEND)), t_end=0.01)
    with pytest.raises(ValueError, match="d_bend"):
        R.simulate_reference(scenario(plant="elastic:2", plant_params=dict(k_bend=K_BEND)), t_end=0.01)
    with pytest.raises(ValueError, match="k_bend.*'plant_params'"):
        R.simulate_reference(scenario(plant="elastic:2"), t_end=0.01)
    with pytest.raises(ValueError, match="no parameter 'k_bend'"):
        R.simulate_reference(scenario(plant_params=dict(k_bend=1.0)), t_end=0.01)   # the rod has none
    with pytest.raises(ValueError, match="a <= L/2"):
        R.simulate_reference(scenario(a=0.03, **ELASTIC), t_end=0.01)
    with pytest.raises(ValueError, match="coordinates"):
        R.simulate_reference(scenario(), t_end=0.01, coordinates="polar")


def test_result_fields_and_initial_state():
    t = np.linspace(0.0, 0.005, 6)
    r = R.simulate_reference(scenario(phi0=0.05, dphi0=-1.0, k0=0.002, **ELASTIC), t, t_end=0.005)
    assert r.plant == "elastic:2" and r.coordinates == ("phi", "theta1")
    assert r.q.shape == r.dq.shape == (6, 2)
    np.testing.assert_array_equal(r.q[0], [0.05, 0.0])
    np.testing.assert_array_equal(r.dq[0], [-1.0, 0.0])
    assert r.k[0] == 0.002
    np.testing.assert_array_equal(r.q[:, 0], r.phi)
    np.testing.assert_array_equal(r.dq[:, 0], r.dphi)
    assert np.abs(r.q[1:, 1]).min() > 0.0       # the upper segment moves
    assert r.segments[0].ys.shape[0] == 5
    rod = R.simulate_reference(scenario(phi0=0.05), t, t_end=0.005)
    assert rod.plant == "rod" and rod.q.shape == (6, 1)
    np.testing.assert_array_equal(rod.q[:, 0], rod.phi)
    np.testing.assert_array_equal(rod.dq[:, 0], rod.dphi)


# ----------------------------------------------------------------------------- the plant
def _random_state(rng):
    return rng.uniform(-math.pi, math.pi, 2), rng.uniform(-30, 30, 2), rng.uniform(-2, 2), rng.uniform(-0.5, 0.5)


def test_acceleration_solves_the_mass_matrix_system():
    rng = np.random.default_rng(1)
    p = (PLANT["m"], PLANT["c"], PLANT["d"], PLANT["L"], PLANT["a"], PLANT["g"], K_BEND, D_BEND)
    for _ in range(200):
        q, dq, F, Mu = _random_state(rng)
        ddq = double_pendulum_acceleration(q, dq, F, Mu, *p)
        M, rhs = (np.array(v, dtype=float) for v in hand_double_pendulum(q, dq, F, Mu, p))
        np.testing.assert_allclose(M @ ddq, rhs, rtol=0, atol=1e-13 * np.abs(rhs).max() + 1e-13 * np.abs(M @ ddq).max())


def test_complex_step_partials_match_high_order_differences():
    """R.plant_partials against 4th-order central differences (error ~h^4 + eps/h)."""
    P = R.Params(scenario(**ELASTIC))
    rng = np.random.default_rng(2)

    def acc(q, dq, u):
        return P.dynamics.acceleration(P, q, dq, F, u)

    for _ in range(50):
        q, dq, F, u = _random_state(rng)
        A_q, A_dq, A_u = R.plant_partials(P, q, dq, F, u)
        for A, which in ((A_q, 0), (A_dq, 1)):
            for j in range(2):
                h = 1e-3 * (1.0 if which == 0 else max(1.0, abs(dq[j])))
                def g(z):
                    x = [q.copy(), dq.copy()]
                    x[which][j] += z
                    return acc(x[0], x[1], u)
                fd = (8 * (g(h) - g(-h)) - (g(2 * h) - g(-2 * h))) / (12 * h)
                np.testing.assert_allclose(A[:, j], fd, rtol=1e-7, atol=1e-9 * np.abs(fd).max())
        np.testing.assert_allclose(A_u, (acc(q, dq, u + 1e-3) - acc(q, dq, u - 1e-3)) / 2e-3, rtol=1e-9)


# ----------------------------------------------------------------------------- Jacobians
@pytest.mark.parametrize("plant", ["rod", "elastic:2"])
@pytest.mark.parametrize("mode", [R.GROW_SQ, R.GROW_SQRT, R.HOLD, R.DECAY])
def test_jacobian_matches_central_differences(plant, mode):
    """Both charts, at random states with e well outside the tube (s in 0.05 ... 0.5, so
    that grow_sqrt is differentiable), noise on: |J - J_fd| <= 1e-6 |J_fd| + 1e-9 of the
    row's largest entry (the differences' roundoff, eps |f| / h, is ~1e-10 of it)."""
    extra = ELASTIC if plant == "elastic:2" else {}
    p = scenario(adaptor="dual", noise=NOISE + ((0.02, 31.0, 1.1),), **EXPLORATORY, **extra)
    P = R.Params(p)
    N = 2 * P.n + 1
    rng = np.random.default_rng(17)
    for chart in ("physical", "tube"):
        for _ in range(15):
            t = rng.uniform(0.0, 2.0)
            yr, _ = R.reference_signal(P, t)
            n, _ = R.noise_signal(P, t)
            e = rng.choice([-1.0, 1.0]) * (P.lam + rng.uniform(0.05, 0.5))
            x = np.concatenate([[e + yr - n], rng.uniform(-1, 1, P.n - 1), [rng.uniform(-20, 20)],
                                rng.uniform(-50, 50, P.n - 1), [rng.uniform(0.0, 0.5)]])
            C = R.PhysicalChart(P) if chart == "physical" else R.TubeChart(P, 1.0 if e > 0 else -1.0)
            y = C.from_phys(t, x)
            f = C.rhs(mode)
            J = C.jac(mode)(t, y)
            Jfd = np.empty((N, N))
            for j in range(N):
                h = 1e-5 * max(1.0, abs(y[j]))
                dy = np.zeros(N)
                dy[j] = h
                Jfd[:, j] = (f(t, y + dy) - f(t, y - dy)) / (2 * h)
            tol = 1e-6 * np.abs(Jfd) + 1e-9 * np.abs(Jfd).max(axis=1, keepdims=True)
            assert np.all(np.abs(J - Jfd) <= tol), (chart, np.abs(J - Jfd) / (np.abs(Jfd) + 1e-300))


# ----------------------------------------------------------------------------- the stiff-joint limit
STIFF = (13.2, 132.0, 1320.0)       # k_bend, N m/rad: 1e3 ... 1e5 x the default


@pytest.fixture(scope="module")
def stiff_runs():
    """Monotone adaptor, exploratory case, 0.5 s: the rod and elastic:2 with a stiff
    joint.  d_bend = 2 sqrt(k_bend J2) (J2 = (m/2) (L/2)^2 / 3, the upper segment about
    the joint): critical damping of the joint mode with the base held."""
    T = 0.5
    t = np.linspace(0.0, T, 101)
    base = dict(adaptor="monotone", **EXPLORATORY)
    rod = R.simulate_reference(scenario(**base), t, t_end=T, rtol=1e-9)
    J2 = (PLANT["m"] / 2) * (PLANT["L"] / 2) ** 2 / 3
    runs = {}
    for kb in STIFF:
        pp = dict(k_bend=kb, d_bend=2.0 * math.sqrt(kb * J2))
        runs[kb] = R.simulate_reference(scenario(plant="elastic:2", plant_params=pp, **base), t, t_end=T,
                                        rtol=1e-9)
    return rod, runs


def test_elastic_tends_to_the_rod_as_the_joint_stiffens(stiff_runs):
    """The deviations of phi, k and u from the rod's fall by ~10x per decade of k_bend,
    at first order in 1 / k_bend (measured, relative to the rod's maxima, k_bend = 13.2,
    132, 1320 N m/rad: phi 5.0e-4, 4.3e-5, 4.0e-6; k 1.0e-4, 1.7e-5, 1.9e-6; u 8.3e-3,
    1.3e-3, 1.4e-4; event times 3.4e-5, 5.6e-6, 6.3e-7 s: orders log10 of successive
    ratios 0.77 ... 1.07, the last ones >= 0.95); the joint angle is ~3.3e-3 / k_bend."""
    rod, runs = stiff_runs
    assert len(rod.entries) == 2 and len(rod.exits) == 2
    dev = {name: [float(rel_dev(getattr(runs[kb], name), getattr(rod, name))) for kb in STIFF]
           for name in ("phi", "k", "u")}
    ev = []
    for kb in STIFF:
        r = runs[kb]
        assert len(r.entries) == len(rod.entries) and len(r.exits) == len(rod.exits)
        ev.append(max(np.abs(r.entries - rod.entries).max(), np.abs(r.exits - rod.exits).max()))
        assert np.abs(r.q[:, 1]).max() < 0.01 / kb     # the joint bends ~1/k_bend
    dev["events"] = ev
    for name, d in dev.items():
        orders = [math.log10(d[i] / d[i + 1]) for i in range(len(d) - 1)]
        assert min(orders) > 0.7 and orders[-1] > 0.9, (name, d, orders)
    assert dev["phi"][-1] < 1e-5 and dev["k"][-1] < 5e-6 and dev["u"][-1] < 5e-4, dev


# ----------------------------------------------------------------------------- charts
def test_dual_tube_chart_equals_physical_chart():
    """Dual adaptor, exploratory, 33 ms: the first exit at 25 ms and the bounces that
    follow (18 events, 2 side flips), in the tube chart (s, theta1, s', dtheta1, k) and
    in physical coordinates.  Measured: event times within 8.5e-14 s; relative to their
    maxima phi, theta1 3e-12, the rates 3.6e-10, k 7.9e-11, u 5.6e-10 of its scale."""
    T = 0.033
    t = np.linspace(0.0, T, 34)
    p = scenario(adaptor="dual", **EXPLORATORY, **ELASTIC)
    tube = R.simulate_reference(p, t, t_end=T, coordinates="tube", max_events=1000)
    phys = R.simulate_reference(p, t, t_end=T, coordinates="physical", max_events=1000)
    assert tube.n_events >= 15 and tube.stats["side_flips"] >= 1
    assert isinstance(tube.segments[0].chart, R.TubeChart) and isinstance(phys.segments[0].chart, R.PhysicalChart)
    assert [k for _, k, _ in tube.event_log] == [k for _, k, _ in phys.event_log]
    dt = max(abs(a[0] - b[0]) for a, b in zip(tube.event_log, phys.event_log))
    assert dt < 1e-11, dt
    for a, b in zip(tube.event_log, phys.event_log):
        np.testing.assert_allclose(a[2], b[2], rtol=1e-8, atol=1e-10)
    assert np.all(rel_dev(tube.q, phys.q) < 1e-9)
    assert np.all(rel_dev(tube.dq, phys.dq) < 1e-8)
    assert rel_dev(tube.k, phys.k) < 1e-9
    assert np.abs(tube.u - phys.u).max() < 1e-8 * torque_scale(p, phys)
    assert list(tube.mode) == list(phys.mode)


def test_forced_tube_chart_for_monotone_rod():
    """coordinates='tube' works for the other adaptors too (here: the rod, monotone,
    exploratory, 0.1 s) and agrees with their default physical chart."""
    T = 0.1
    t = np.linspace(0.0, T, 21)
    p = scenario(adaptor="monotone", **EXPLORATORY)
    a = R.simulate_reference(p, t, t_end=T, coordinates="tube")
    b = R.simulate_reference(p, t, t_end=T)
    assert isinstance(a.segments[0].chart, R.TubeChart) and isinstance(b.segments[0].chart, R.PhysicalChart)
    assert len(a.entries) == len(b.entries) >= 2
    assert np.abs(a.entries - b.entries).max() < 1e-12 and np.abs(a.exits - b.exits).max() < 1e-12
    assert rel_dev(a.phi, b.phi) < 1e-10 and rel_dev(a.k, b.k) < 1e-10


# ----------------------------------------------------------------------------- convergence
CONVERGENCE = {
    # case: (adaptor, horizon s, extra fields, hysteresis rad, tolerances of the event
    # times (s) and of u)
    "monotone": ("monotone", 0.3, {}, 0.0, 1e-9, 1e-6),
    "decay": ("decay", 0.3, dict(t_d=0.01), 0.0, 1e-9, 1e-6),
    "dual": ("dual", 0.033, {}, 1e-15, 1e-9, 1e-6),
    # the whole bounce sequence up to the onset of sliding (213 events): ~90 s
    "dual-80ms": ("dual", 0.08, {}, 1e-15, 1e-8, 1e-5),
}


#: In the default run: the dual case (the hardest: bounces and sliding); the others
#: (~9 s each) and the whole onset (~90 s) in the slow run.
DEFAULT_CONVERGENCE = ("dual",)


@pytest.mark.parametrize("case", [c if c in DEFAULT_CONVERGENCE else pytest.param(c, marks=pytest.mark.slow)
                                  for c in CONVERGENCE])
def test_self_convergence_with_noise(case):
    """rtol 1e-8 against 1e-10, noise (1e-3 rad, 300 rad/s, 0.1 rad): the same event
    sequence, event times within 1e-9 s, the angles and k within 1e-7 of their maxima,
    the rates within 1e-6, u within 1e-6 of its scale before cancellation
    (torque_scale); 1e-8 s and 1e-5 for the slow 80-ms dual case.  Measured, monotone / decay: event times 1e-14 s, angles and k
    <= 8e-12, rates <= 5e-11, u 1e-11; dual (18 events, the bounces after the first
    exit): event times 2.4e-11 s, angles 5.6e-10, k 1.4e-8, rates 6.3e-8, u 1.7e-7
    (the square-root law amplifies the error of s in kdot); dual over 80 ms (slow; 213
    events): event times 9.7e-10 s, angles 8.4e-10, k 4.5e-9, rates 5.7e-8, u 8.6e-7
    of its maximum."""
    adaptor, T, extra, h, dt_tol, u_tol = CONVERGENCE[case]
    t = np.linspace(0.0, T, 61)
    p = scenario(adaptor=adaptor, noise=NOISE, **EXPLORATORY, **ELASTIC, **extra)
    coarse, fine = (R.simulate_reference(p, t, t_end=T, rtol=rt, hysteresis=h, max_events=1000)
                    for rt in (1e-8, 1e-10))
    kinds = [k for _, k, _ in fine.event_log]
    assert kinds == [k for _, k, _ in coarse.event_log]
    if adaptor == "decay":
        assert "dwell" in kinds
    if adaptor == "dual":
        assert len(kinds) >= 15 and isinstance(fine.segments[0].chart, R.TubeChart)
    else:
        assert len(kinds) >= 3
    dt = max(abs(a[0] - b[0]) for a, b in zip(coarse.event_log, fine.event_log))
    assert dt < dt_tol, dt
    assert np.all(rel_dev(coarse.q, fine.q) < 1e-7), rel_dev(coarse.q, fine.q)
    assert np.all(rel_dev(coarse.dq, fine.dq) < 1e-6), rel_dev(coarse.dq, fine.dq)
    assert rel_dev(coarse.k, fine.k) < 1e-7
    assert np.abs(coarse.u - fine.u).max() < u_tol * torque_scale(p, fine)
