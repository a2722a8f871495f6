"""The derived equations of motion against eq. (1) typed by hand, and the general
multi-body mechanics against energy conservation and the power balance."""
from __future__ import annotations

import warnings
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from handwritten import eq1_acceleration
from vibrissa.model import acceleration, rod_acceleration
from vibrissa.model.mechanics import MultibodySystem, link_chain
from vibrissa.model.plant import PLANT_PARAMETERS, plant_symbols, rod_equations
from vibrissa.model.rational import identical, to_rational

PAPER = dict(m=0.003, c=5.7, d=0.2, L=0.04, a=0.004, g=9.81)


def _symbols():
    par = plant_symbols()
    phi, dphi, F, Mu = (ca.SX.sym(n) for n in ("phi", "dphi", "F", "Mu"))
    return par, phi, dphi, F, Mu


def _handwritten_sx(par, phi, dphi, F, Mu):
    # eq1_acceleration is plain numpy; numpy dispatches sin/cos to casadi's methods.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        return eq1_acceleration(phi, dphi, F, Mu, *(par[k] for k in PLANT_PARAMETERS))


def test_symbolic_identity_with_handwritten_eq1():
    """Exact: both expressions have the same normal form as rational functions in
    (sin phi, cos phi, dphi, F, Mu, m, c, d, L, a, g) modulo sin^2 + cos^2 = 1
    (vibrissa.model.rational).  ca.simplify alone leaves the difference unreduced."""
    par, phi, dphi, F, Mu = _symbols()
    derived = rod_acceleration(phi, dphi, F, Mu, par)
    hand = _handwritten_sx(par, phi, dphi, F, Mu)
    assert identical(derived, hand)
    assert to_rational(derived - hand).is_zero()
    # the decision is not vacuous: a changed support factor or gravity sign is detected
    assert not identical(derived, hand + par["c"] * ca.sin(phi) * 1e-6)
    assert not identical(rod_acceleration(phi, dphi, F, Mu, {**par, "g": -par["g"]}), hand)


def test_derived_inertia_and_rhs_against_handwritten():
    """Exact: the derived mass matrix is J0 = m L^2/3 (needs sin^2 + cos^2 = 1, which
    CasADi's simplify does not apply inside the expression) and the derived
    right-hand side is J0 times the hand-written phi''."""
    par, phi, dphi, F, Mu = _symbols()
    eom = rod_equations(phi, dphi, F, Mu, par)
    hand = _handwritten_sx(par, phi, dphi, F, Mu)
    J0 = par["m"] * par["L"] ** 2 / 3
    assert identical(eom.M, J0)
    assert to_rational(eom.rhs - J0 * hand).is_zero()
    assert not to_rational(eom.rhs - 1.01 * J0 * hand).is_zero()


def test_numeric_agreement_random_states_and_parameters():
    rng = np.random.default_rng(12345)
    n = 2000
    m = rng.uniform(1e-4, 1.0, n)
    c = rng.uniform(0.01, 100.0, n)
    d = rng.uniform(0.001, 10.0, n)
    L = rng.uniform(0.005, 2.0, n)
    a = L * rng.uniform(0.01, 1.0, n)
    g = rng.uniform(0.0, 20.0, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    dphi = rng.uniform(-50.0, 50.0, n)
    F = rng.uniform(-5.0, 5.0, n)
    Mu = rng.uniform(-1.0, 1.0, n)
    par, sphi, sdphi, sF, sMu = _symbols()
    f = ca.Function("acc", [sphi, sdphi, sF, sMu, *(par[k] for k in PLANT_PARAMETERS)],
                    [rod_acceleration(sphi, sdphi, sF, sMu, par)])
    derived = np.asarray(f(*(ca.DM(v.reshape(1, -1)) for v in
                             (phi, dphi, F, Mu, m, c, d, L, a, g)))).ravel()
    hand = eq1_acceleration(phi, dphi, F, Mu, m, c, d, L, a, g)
    # scale of the individual terms, to measure the error relative to cancellation
    J0 = m * L**2 / 3
    scale = (np.abs(L / 2 * m * g) + a**2 * (c + d * np.abs(dphi)) + L * np.abs(F)
             + np.abs(Mu)) / J0
    assert np.max(np.abs(derived - hand) / scale) <= 1e-12


def test_vectorized_acceleration_broadcasts():
    sc = SimpleNamespace(**PAPER)
    phi = np.linspace(-1.0, 1.0, 7)[:, None]
    dphi = np.array([-3.0, 0.0, 2.0])
    out = acceleration(sc, phi, dphi, 0.1, -0.002)
    assert out.shape == (7, 3)
    hand = eq1_acceleration(phi, dphi, 0.1, -0.002, *(PAPER[k] for k in PLANT_PARAMETERS))
    np.testing.assert_allclose(out, hand, rtol=1e-12, atol=0)
    assert np.ndim(acceleration(sc, 0.1, 0.0, 0.0, 0.0)) == 0
    # a different parameter set gives a different function (cache keyed by values)
    sc2 = SimpleNamespace(**{**PAPER, "a": 0.01})
    assert not np.allclose(acceleration(sc2, phi, dphi, 0.1, 0.0),
                           acceleration(sc, phi, dphi, 0.1, 0.0))


def test_rod_acceleration_with_numeric_parameters():
    par = dict(PAPER)
    val = float(ca.evalf(rod_acceleration(0.3, -1.2, 0.05, 1e-3, par)))
    ref = eq1_acceleration(0.3, -1.2, 0.05, 1e-3, *(PAPER[k] for k in PLANT_PARAMETERS))
    assert val == pytest.approx(ref, rel=1e-13)


# -- general mechanics ----------------------------------------------------------------

def _two_link(damped: bool):
    m1, m2, l1, l2, g, k, dmp, f, tau = (ca.SX.sym(n) for n in
                                           ("m1", "m2", "l1", "l2", "g", "k", "dmp", "f", "tau"))
    sys = MultibodySystem(gravity=g)
    sys.add_link("upper", m1, l1)
    sys.add_link("lower", m2, l2, parent="upper")
    sys.add_joint_spring("elastic", "lower", k)
    sys.add_ground_spring("support", "upper", l1 / 3, 2 * k)
    if damped:
        sys.add_joint_damper("joint_damper", "lower", dmp)
        sys.add_ground_damper("support_damper", "upper", l1 / 3, dmp)
    sys.add_point_force("tip", "lower", l2, f, 0.5 * f)
    sys.add_joint_torque("motor", "upper", tau)
    params = ca.vertcat(m1, m2, l1, l2, g, k, dmp, f, tau)
    return sys.derive(), params


def test_two_link_mass_matrix_symmetric_positive_definite():
    eom, params = _two_link(damped=True)
    assert eom.M.shape == (2, 2)
    assert identical(eom.M[0, 1], eom.M[1, 0])
    fM = ca.Function("M", [eom.q, params], [eom.M])
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        p = np.concatenate([rng.uniform(0.01, 2.0, 7), rng.uniform(-1, 1, 2)])
        M = np.asarray(fM(q, p))
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
        assert np.all(np.linalg.eigvalsh(M) > 0)
    # independent check of one entry: M11 of a double pendulum of uniform rods
    m1, m2, l1, l2 = (ca.SX.sym(n) for n in ("m1", "m2", "l1", "l2"))
    sys = MultibodySystem()
    sys.add_link("upper", m1, l1)
    sys.add_link("lower", m2, l2, parent="upper")
    e2 = sys.derive()
    q2 = e2.q[1]
    hand_M00 = m1 * l1**2 / 3 + m2 * (l1**2 + l2**2 / 3 + l1 * l2 * ca.cos(q2))
    hand_M01 = m2 * (l2**2 / 3 + l1 * l2 * ca.cos(q2) / 2)
    assert identical(e2.M[0, 0], hand_M00)
    assert identical(e2.M[0, 1], hand_M01)
    assert identical(e2.M[1, 1], m2 * l2**2 / 3)


def test_power_balance_symbolic():
    """d/dt (T + V) = -dq . dR/d dq + input power, exactly, along the derived motion."""
    eom, params = _two_link(damped=True)
    qdd = eom.acceleration()
    E = eom.T + eom.V
    dE = ca.dot(ca.gradient(E, eom.q), eom.dq) + ca.dot(ca.gradient(E, eom.dq), qdd)
    balance = dE + eom.dissipated_power() - eom.input_power
    fb = ca.Function("b", [eom.q, eom.dq, params], [balance, dE])
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        dq = rng.uniform(-5, 5, 2)
        p = np.concatenate([rng.uniform(0.01, 2.0, 7), rng.uniform(-1, 1, 2)])
        b, de = (float(v) for v in fb(q, dq, p))
        assert abs(b) <= 1e-10 * (1 + abs(de))


def test_energy_conserved_without_damping_and_inputs():
    """RK4 integration of an undamped, unforced 3-link elastic chain under gravity."""
    sys = link_chain(3, mass=0.003, length=0.04, gravity=9.81, joint_stiffness=2e-3)
    eom = sys.derive()
    x = ca.vertcat(eom.q, eom.dq)
    f = ca.Function("f", [x], [ca.vertcat(eom.dq, eom.acceleration())])
    fE = ca.Function("E", [x], [eom.T + eom.V])
    state = np.array([0.2, -0.3, 0.1, 0.0, 1.0, -2.0])
    E0 = float(fE(state))
    h = 2e-5
    for _ in range(1000):
        k1 = np.asarray(f(state)).ravel()
        k2 = np.asarray(f(state + h / 2 * k1)).ravel()
        k3 = np.asarray(f(state + h / 2 * k2)).ravel()
        k4 = np.asarray(f(state + h * k3)).ravel()
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(float(fE(state)) - E0) <= 1e-9 * abs(E0)
    # the motion is not trivial
    assert np.max(np.abs(state[:3] - np.array([0.2, -0.3, 0.1]))) > 1e-3


def test_chain_from_parts_matches_rod():
    """A one-link 'chain' described by parts reproduces the rod's mass matrix J0."""
    m, L = ca.SX.sym("m"), ca.SX.sym("L")
    eom = link_chain(1, m, L).derive()
    assert identical(eom.M, m * L**2 / 3)


def test_two_link_generalized_forces_by_hand():
    """Tip force (f, f/2) and support spring on the upper link, against J^T F and
    -dV/dq written out by hand."""
    eom, params = _two_link(damped=False)
    m1, m2, l1, l2, g, k, dmp, f, tau = (params[i] for i in range(9))
    q0, q1 = eom.q[0], eom.q[1]
    th = q0 + q1
    tip_hand = [f * (l1 * ca.cos(q0) + l2 * ca.cos(th)) - f / 2 * (l1 * ca.sin(q0) + l2 * ca.sin(th)),
                f * l2 * ca.cos(th) - f / 2 * l2 * ca.sin(th)]
    spring_hand = [-2 * k * (l1 / 3) ** 2 * ca.sin(q0) * ca.cos(q0), 0]
    gravity_hand = [g * (m1 * l1 / 2 * ca.sin(q0) + m2 * (l1 * ca.sin(q0) + l2 / 2 * ca.sin(th))),
                    g * m2 * l2 / 2 * ca.sin(th)]
    for i in range(2):
        assert identical(eom.terms["tip"][i], tip_hand[i])
        assert identical(eom.terms["support"][i], spring_hand[i])
        assert identical(eom.terms["gravity"][i], gravity_hand[i])
        assert identical(eom.terms["elastic"][i], [0, -k * q1][i])
        assert identical(eom.terms["motor"][i], [tau, 0][i])
