"""Plants as data (vibrissa.model.plants) and their class-(2) check, against models
written out by hand: the rod against eq. (1), the two-segment chain against a double
pendulum with springs from Lagrange's equations (both in handwritten.py), N-segment
chains against hand-written kinematics (mass matrix, energy), and the zero dynamics of
the chain against hand derivations."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from handwritten import eq1_acceleration, hand_double_pendulum
from vibrissa.model.mechanics import MultibodySystem
from vibrissa.model.plant import PLANT_PARAMETERS, plant_symbols, rod_equations, vibrissa_io_model
from vibrissa.model.plants import Parameter, Plant, elastic, rod
from vibrissa.model.rational import identical

ELASTIC_PARAMETERS = ("m", "c", "d", "L", "a", "g", "k_bend", "d_bend")


def _random_parameters(rng: np.random.Generator, links: int) -> np.ndarray:
    """Random positive (m, c, d, L, a, g, k_bend, d_bend), a on the first segment."""
    m, c, d, L = rng.uniform(1e-3, 1.0), rng.uniform(0.1, 10), rng.uniform(0.01, 1), rng.uniform(0.01, 1)
    a = L / links * rng.uniform(0.05, 1.0)
    return np.array([m, c, d, L, a, rng.uniform(0, 20), rng.uniform(1e-3, 1), rng.uniform(1e-4, 0.1)])


# -- hand-written models ----------------------------------------------------------------

def hand_chain(q, dq, p, links):
    """Mass matrix, kinetic and potential energy of ``links`` uniform segments in
    series, from the segments' centre-of-mass Jacobians (numpy, relative angles q)."""
    m, c, d, L, a, g, k, db = p
    ms, l = m / links, L / links
    I = ms * l**2 / 12
    S = np.tril(np.ones((links, links)))        # absolute angles th = S q
    th, w = S @ q, S @ dq
    M = np.zeros((links, links))
    T = V = 0.0
    for i in range(links):
        # d(centre of mass i)/d th_j: l e'(th_j) for j < i, l/2 e'(th_i); e' = (cos, -sin)
        J = np.zeros((2, links))
        for j in range(i + 1):
            s = l if j < i else l / 2
            J[:, j] = s * np.array([np.cos(th[j]), -np.sin(th[j])])
        Jq = J @ S
        M += ms * Jq.T @ Jq + I * np.outer(S[i], S[i])
        v = J @ w
        T += 0.5 * ms * v @ v + 0.5 * I * w[i] ** 2
        z = l * np.sum(np.cos(th[:i])) + l / 2 * np.cos(th[i])
        V += ms * g * z
    V += 0.5 * c * (a * np.sin(th[0])) ** 2 + 0.5 * k * np.sum(q[1:] ** 2)
    return M, T, V


def hand_clamped_A2(p, links):
    """Linearized dynamics of the chain with its base segment held upright (phi = 0):
    z = (theta, theta'), M_rr theta'' = -K_rr theta - D_rr theta', with M_rr, K_rr, D_rr
    the joint-coordinate blocks of the mass matrix at rest, of the Hessian of V (bending
    springs minus gravity) and of the joint dampers."""
    m, c, d, L, a, g, k, db = p
    ms, l = m / links, L / links
    M0, _, _ = hand_chain(np.zeros(links), np.zeros(links), p, links)
    S = np.tril(np.ones((links, links)))
    # gravity: V = g sum_j moment_j cos th_j, moment_j = l (ms/2 + ms (segments above j))
    moment = np.array([l * (ms / 2 + ms * (links - 1 - j)) for j in range(links)])
    K = S.T @ np.diag(-g * moment) @ S + np.diag([c * a**2] + [k] * (links - 1))
    D = np.diag([d * a**2] + [db] * (links - 1))
    r = slice(1, links)
    Minv = np.linalg.inv(M0[r, r])
    nz = links - 1
    return np.block([[np.zeros((nz, nz)), np.eye(nz)], [-Minv @ K[r, r], -Minv @ D[r, r]]])


def _derived(plant, values=None):
    """(q, dq, F, Mu, p) -> (M, rhs) of the plant's equations as derived."""
    par = plant.symbols()
    q = ca.SX.sym("q", plant.n)
    dq = ca.SX.sym("dq", plant.n)
    F, Mu = ca.SX.sym("F"), ca.SX.sym("Mu")
    eom = plant.equations(par, q, dq, F, Mu)
    return ca.Function("eom", [q, dq, F, Mu, ca.vertcat(*par.values())], [eom.M, eom.rhs])


# -- the rod ----------------------------------------------------------------------------

def test_rod_equations_are_todays():
    """rod() derives the same expressions as model/plant.py (same graph, printed), and
    they agree with eq. (1) typed by hand at random points."""
    par = plant_symbols()
    phi, dphi, F, Mu = (ca.SX.sym(n) for n in ("phi", "dphi", "F", "Mu"))
    eom = rod().equations(par, phi, dphi, F, Mu)
    today = rod_equations(phi, dphi, F, Mu, par)
    assert str(eom.M) == str(today.M) and str(eom.rhs) == str(today.rhs)
    assert rod().parameter_names == PLANT_PARAMETERS
    f = ca.Function("f", [phi, dphi, F, Mu, ca.vertcat(*par.values())], [eom.rhs / eom.M])
    rng = np.random.default_rng(7)
    for _ in range(300):
        p = np.array([rng.uniform(1e-4, 1), rng.uniform(0.01, 100), rng.uniform(1e-3, 10),
                      rng.uniform(0.005, 2), 0.0, rng.uniform(0, 20)])
        p[4] = p[3] * rng.uniform(0.01, 1)
        x = (rng.uniform(-np.pi, np.pi), rng.uniform(-50, 50), rng.uniform(-5, 5), rng.uniform(-1, 1))
        got = float(f(*x, p))
        ref = eq1_acceleration(*x, *p)
        J0 = p[0] * p[3] ** 2 / 3
        scale = (p[3] * p[0] * p[5] + p[4] ** 2 * (p[1] + p[2] * abs(x[1])) + p[3] * abs(x[2]) + abs(x[3])) / J0
        assert abs(got - ref) <= 1e-12 * scale
    # the analysis model equals today's vibrissa_io_model at random points
    model, ref_model = rod().symbolic().io_model(), vibrissa_io_model()
    fa = ca.Function("a", [model.x, model.u, model.w, model.p], [model.f, model.h])
    fb = ca.Function("b", [ref_model.x, ref_model.u, ref_model.w, ref_model.p], [ref_model.f, ref_model.h])
    for _ in range(50):
        args = (rng.uniform(-2, 2, 2), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.01, 2, 6))
        for u, v in zip(fa(*args), fb(*args)):
            np.testing.assert_allclose(np.asarray(u), np.asarray(v), rtol=1e-12, atol=1e-12)


def test_rod_defaults_are_the_papers():
    from vibrissa import Scenario
    s = Scenario()
    assert rod().defaults == {k: getattr(s, k) for k in PLANT_PARAMETERS}
    assert rod().units == {"m": "kg", "c": "N/m", "d": "N*s/m", "L": "m", "a": "m", "g": "m/s^2"}


def test_rod_class2():
    rep = rod().check()
    assert rep.failed == () and rep.is_class2
    assert rep.relative_degree == 2 and rep.G_positive_proven and not rep.G_depends_on_state
    m, L = rep.model.p[0], rep.model.p[3]
    assert identical(rep.G[0, 0], 3 / (m * L**2))                       # 1 / J0
    assert rep.G_rest == pytest.approx(3 / (0.003 * 0.04**2), rel=1e-12)
    assert rep.zero_dynamics_dim == 0 and rep.minimum_phase is None and rep.A2 is None


# -- the two-segment chain against the hand-written double pendulum ---------------------

def test_two_link_equals_hand_written_double_pendulum_numerically():
    plant = elastic(links=2)
    f = _derived(plant)
    sym = plant.symbolic()
    f_red = ca.Function("red", [sym.q, sym.dq, sym.F, sym.Mu, sym.p], [sym.M, sym.rhs])
    rng = np.random.default_rng(11)
    for _ in range(500):
        p = _random_parameters(rng, 2)
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-20, 20, 2)
        F, Mu = rng.uniform(-2, 2), rng.uniform(-0.5, 0.5)
        M_hand, rhs_hand = (np.array(v, dtype=float) for v in hand_double_pendulum(q, dq, F, Mu, p))
        m, c, d, L, a, g, k, db = p
        scale = (m * L * (g + L * np.abs(dq).max() ** 2) + a**2 * (c + d * abs(dq[0]))
                 + k * np.abs(q).max() + db * np.abs(dq).max() + L * abs(F) + abs(Mu))
        for fn in (f, f_red):     # as derived, and the reduced form the analysis uses
            M, rhs = (np.asarray(v, dtype=float) for v in fn(q, dq, F, Mu, p))
            np.testing.assert_allclose(M, M_hand, rtol=0, atol=1e-13 * m * L**2)
            np.testing.assert_allclose(rhs.ravel(), rhs_hand, rtol=0, atol=1e-12 * scale)


def test_two_link_equals_hand_written_double_pendulum_symbolically():
    """Exact identity (rational/trigonometric normal form) of M and rhs."""
    plant = elastic(links=2)
    par = plant.symbols()
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    F, Mu = ca.SX.sym("F"), ca.SX.sym("Mu")
    eom = plant.equations(par, q, dq, F, Mu)
    p = [par[k] for k in ELASTIC_PARAMETERS]
    M_hand, rhs_hand = hand_double_pendulum(q, dq, F, Mu, p, sin=ca.sin, cos=ca.cos)
    for i in range(2):
        assert identical(eom.rhs[i], rhs_hand[i])
        for j in range(2):
            assert identical(eom.M[i, j], M_hand[i][j])
    # not vacuous: a wrong gravity sign or a missing damper is detected
    assert not identical(eom.rhs[1], rhs_hand[1] - 2 * par["g"] * par["m"] / 2 * par["L"] / 4 * ca.sin(q[0] + q[1]))
    assert not identical(eom.rhs[1], rhs_hand[1] + par["d_bend"] * dq[1])


# -- N segments: mass matrix and energy -------------------------------------------------

@pytest.mark.parametrize("links", [2, 3, 5])
def test_mass_matrix_symmetric_positive_definite(links):
    plant = elastic(links=links)
    f = _derived(plant)
    rng = np.random.default_rng(links)
    for _ in range(200):
        p = _random_parameters(rng, links)
        q = rng.uniform(-np.pi, np.pi, links)
        M = np.asarray(f(q, np.zeros(links), 0, 0, p)[0], dtype=float)
        M_hand, _, _ = hand_chain(q, np.zeros(links), p, links)
        np.testing.assert_allclose(M, M_hand, rtol=0, atol=1e-13 * np.abs(M_hand).max())
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


def _energy_drift(links: int, rtol: float) -> float:
    """max |E(t) - E(0)| / max T over 0.3 s of the undamped, unforced chain (derived
    equations, integrated by DOP853), E = T + V from the hand-written kinematics."""
    plant = elastic(links=links)
    vals = plant.resolve(dict(d=0.0, d_bend=0.0))
    p = np.array([vals[k] for k in ELASTIC_PARAMETERS])
    q, dq = ca.SX.sym("q", links), ca.SX.sym("dq", links)
    eom = plant.equations(vals, q, dq, 0.0, 0.0)
    f = ca.Function("f", [ca.vertcat(q, dq)], [ca.vertcat(dq, eom.acceleration())])
    x0 = np.concatenate([np.linspace(0.2, -0.1, links), np.linspace(1.0, -3.0, links)])
    sol = solve_ivp(lambda t, x: np.asarray(f(x)).ravel(), (0, 0.3), x0, method="DOP853",
                    rtol=rtol, atol=rtol * 1e-3, dense_output=False, t_eval=np.linspace(0, 0.3, 301))
    assert sol.success
    E, T = [], []
    for x in sol.y.T:
        _, Ti, Vi = hand_chain(x[:links], x[links:], p, links)
        E.append(Ti + Vi)
        T.append(Ti)
    return float(np.max(np.abs(np.array(E) - E[0])) / np.max(T))


@pytest.mark.parametrize("links", [2, 3])
def test_energy_conserved_without_dampers_and_inputs(links):
    drifts = [_energy_drift(links, rtol) for rtol in (1e-6, 1e-8, 1e-10)]
    assert drifts[0] > drifts[1] > drifts[2]
    assert drifts[2] < 1e-8
    # with the dampers on, the same hand-written energy decreases
    plant = elastic(links=links)
    q, dq = ca.SX.sym("q", links), ca.SX.sym("dq", links)
    vals = plant.defaults
    eom = plant.equations(vals, q, dq, 0.0, 0.0)
    f = ca.Function("f", [ca.vertcat(q, dq)], [ca.vertcat(dq, eom.acceleration())])
    x0 = np.concatenate([np.full(links, 0.05), np.zeros(links)])
    x0[links + 1] = 5.0
    sol = solve_ivp(lambda t, x: np.asarray(f(x)).ravel(), (0, 0.02), x0, method="DOP853", rtol=1e-10)
    p = np.array([vals[k] for k in ELASTIC_PARAMETERS])
    _, T0, V0 = hand_chain(x0[:links], x0[links:], p, links)
    _, T1, V1 = hand_chain(sol.y[:links, -1], sol.y[links:, -1], p, links)
    assert T1 + V1 < T0 + V0


# -- zero dynamics ----------------------------------------------------------------------

def test_two_link_zero_dynamics_base_output_by_hand():
    """With y = phi held at 0 (phi' = phi'' = 0), the second segment swings on its joint:
    J2 theta'' = -(k_bend - m2 g l2/2) theta - d_bend theta' (linearized),
    J2 = m2 l2^2 / 3, m2 = m/2, l2 = L/2: Hurwitz iff k_bend > m2 g l2 / 2."""
    plant = elastic(links=2)
    rep = plant.check()
    assert rep.relative_degree == 2 and rep.zero_dynamics_dim == 2
    assert rep.z_states == ("theta1", "dtheta1")
    P = {rep.model.p[i].name(): rep.model.p[i] for i in range(rep.model.p.numel())}
    m2, l2 = P["m"] / 2, P["L"] / 2
    J2 = m2 * l2**2 / 3
    A2_hand = [[0, 1], [(m2 * P["g"] * l2 / 2 - P["k_bend"]) / J2, -P["d_bend"] / J2]]
    for i in range(2):
        for j in range(2):
            assert identical(rep.normal_form.A2[i, j], A2_hand[i][j])
    v = plant.defaults
    J2v = v["m"] / 2 * (v["L"] / 2) ** 2 / 3
    np.testing.assert_allclose(rep.A2, [[0, 1], [(v["m"] / 2 * v["g"] * v["L"] / 4 - v["k_bend"]) / J2v,
                                                 -v["d_bend"] / J2v]], rtol=1e-12)
    # G > 0 for all states, proven (collocated input and output), though state-dependent
    assert rep.G_depends_on_state and rep.G_positive_proven and "collocated" in rep.G_proof
    assert rep.minimum_phase is True and rep.failed == ()
    # below the hand-derived threshold k_bend = m2 g l2 / 2 it is not minimum phase
    threshold = v["m"] / 2 * v["g"] * v["L"] / 4
    weak = plant.check(dict(k_bend=0.9 * threshold))
    assert weak.minimum_phase is False
    assert len(weak.failed) == 1 and weak.failed[0].startswith("zero dynamics not Hurwitz")
    assert plant.check(dict(k_bend=1.1 * threshold)).minimum_phase is True
    # without bending damping the zero dynamics is only marginally stable: not Hurwitz
    assert plant.check(dict(d_bend=0.0)).minimum_phase is False


@pytest.mark.parametrize("links", [2, 3, 4])
def test_chain_zero_dynamics_is_the_clamped_whisker(links):
    """Base-angle output: the zero dynamics has 2 (N - 1) states and its A2 is the
    linearized chain with the base segment held (hand_clamped_A2), at the defaults and
    at random parameters."""
    plant = elastic(links=links)
    rep = plant.check()
    assert rep.zero_dynamics_dim == 2 * (links - 1)
    assert rep.z_states == tuple(f"theta{i}" for i in range(1, links)) + tuple(
        f"dtheta{i}" for i in range(1, links))
    v = rep.values
    p = np.array([v[k] for k in ELASTIC_PARAMETERS])
    np.testing.assert_allclose(rep.A2, hand_clamped_A2(p, links), rtol=1e-9,
                               atol=1e-9 * np.abs(rep.A2).max())
    assert rep.minimum_phase is True and rep.failed == ()
    rng = np.random.default_rng(100 + links)
    for _ in range(5):
        p = _random_parameters(rng, links)
        A2 = rep.normal_form.evaluate(rep.normal_form.A2, rep.model, dict(zip(ELASTIC_PARAMETERS, p)))
        np.testing.assert_allclose(A2, hand_clamped_A2(p, links), rtol=1e-9, atol=1e-9 * np.abs(A2).max())


def test_tip_output_counter_example():
    """y = phi + theta1, the tip segment's absolute angle.  By hand (absolute angles,
    hand_double_pendulum): y'' = [M_abs^-1]_(2,1) Mu + ..., so
    G = -B cos(theta1) / det(M_abs) with B = m2 l1 l2 / 2 > 0: negative at rest.
    Holding th2 = 0, the second equation leaves B th1'' = k_bend th1 + d_bend th1'
    (linearized): z = (phi, phi'), A2 = [[0, 1], [k_bend/B, d_bend/B]], which has a
    positive eigenvalue for every k_bend > 0: not minimum phase."""
    plant = elastic(links=2, output="tip")
    rep = plant.check()
    assert rep.relative_degree == 2 and rep.zero_dynamics_dim == 2
    assert not rep.G_positive_proven and rep.G_rest < 0
    assert rep.z_states == ("phi", "dphi")
    P = {rep.model.p[i].name(): rep.model.p[i] for i in range(rep.model.p.numel())}
    B = (P["m"] / 2) * (P["L"] / 2) ** 2 / 2
    for (i, j), e in {(0, 0): 0, (0, 1): 1, (1, 0): P["k_bend"] / B, (1, 1): P["d_bend"] / B}.items():
        assert identical(rep.normal_form.A2[i, j], e)
    # G by hand at random states and parameters
    fG = ca.Function("G", [rep.model.x, rep.model.p, rep.model.w], [rep.G])
    rng = np.random.default_rng(5)
    for _ in range(100):
        p = _random_parameters(rng, 2)
        x = rng.uniform(-np.pi, np.pi, 4)
        m, L = p[0], p[3]
        A, Bv, C = (m / 2) * (L / 2) ** 2 / 3 + (m / 2) * (L / 2) ** 2, (m / 2) * (L / 2) ** 2 / 2, (m / 2) * (L / 2) ** 2 / 3
        G_hand = -Bv * np.cos(x[1]) / (A * C - (Bv * np.cos(x[1])) ** 2)
        assert float(fG(x, p, 0)) == pytest.approx(G_hand, rel=1e-10)
    v = rep.values
    Bv = v["m"] / 2 * (v["L"] / 2) ** 2 / 2
    eig_hand = np.roots([1, -v["d_bend"] / Bv, -v["k_bend"] / Bv])
    np.testing.assert_allclose(np.sort(rep.A2_eigenvalues.real), np.sort(eig_hand.real), rtol=1e-10)
    assert rep.minimum_phase is False
    assert [f.split(":")[0] for f in rep.failed] == [
        "high-frequency gain G is not provably positive", "zero dynamics not Hurwitz (not minimum phase)"]
    assert "(negative) at the rest point" in rep.failed[0]


# -- the API ----------------------------------------------------------------------------

def _coupled_pair(par, F, Mu):
    """Two rods pivoted at the ground origin, coupled only by a rotational spring k
    between their angles; the torque acts on the first, the force on the second."""
    s = MultibodySystem(gravity=0.0)
    s.add_link("driven", par["m"], par["L"])
    s.add_link("follower", par["m"], par["L"])
    s.add_potential("coupling", lambda k: 0.5 * par["k"] * (k.q[0] - k.q[1]) ** 2)
    s.add_joint_damper("damper", "follower", par["d"])
    s.add_point_force("tip_force", "follower", par["L"], F)
    s.add_joint_torque("control_torque", "driven", Mu)
    return s


def test_user_plant_relative_degree_four_is_reported():
    """Output on the follower: M is diagonal, so the torque reaches y only through the
    spring: y'' = k (q0 - y) / J - ..., y'''' contains k Mu / J^2: relative degree 4."""
    params = (Parameter("m", "kg", 0.01), Parameter("L", "m", 0.05),
              Parameter("k", "N*m/rad", 1e-3), Parameter("d", "N*m*s/rad", 1e-5))
    pair = Plant("pair", params, _coupled_pair, ("q_driven", "q_follower"),
                 output=lambda q, par: q[1])
    rep = pair.check()
    assert rep.relative_degree == 4
    assert rep.failed[0] == "relative degree is 4, not 2"
    J = 0.01 * 0.05**2 / 3
    assert rep.normal_form.evaluate(rep.G, rep.model, rep.values).item() == pytest.approx(1e-3 / J**2, rel=1e-12)
    # the same plant with the collocated output is of class (2); the follower is its
    # zero dynamics: J q1'' = -k q1 - d q1', Hurwitz
    colloc = pair.with_output(lambda q, par: q[0], "pair-collocated").check()
    assert colloc.failed == () and colloc.zero_dynamics_dim == 2
    np.testing.assert_allclose(colloc.A2, [[0, 1], [-1e-3 / J, -1e-5 / J]], rtol=1e-12)


def test_plant_api_checks():
    p2 = elastic(links=2)
    assert p2 == elastic(links=2) and p2 != elastic(links=3)
    assert p2.name == "elastic:2" and p2.coordinates == ("phi", "theta1")
    assert p2.parameter_names == ELASTIC_PARAMETERS
    assert p2.units["k_bend"] == "N*m/rad" and p2.units["d_bend"] == "N*m*s/rad"
    with pytest.raises(ValueError, match="no parameter"):
        p2.resolve(dict(k=1.0))
    with pytest.raises(ValueError, match="first segment"):
        elastic(links=20).resolve()      # a = 4 mm > L/20 = 2 mm
    with pytest.raises(ValueError, match="links"):
        elastic(links=0)
    stiff = p2.with_defaults(k_bend=1.0)
    assert stiff.defaults["k_bend"] == 1.0 and p2.defaults["k_bend"] != 1.0
    with pytest.raises(ValueError, match="coordinates are declared"):
        Plant("bad", rod().parameters, rod().build, ("phi", "extra")).system()
    with pytest.raises(ValueError, match="duplicate"):
        Plant("bad", rod().parameters * 2, rod().build, ("phi",))
    # mistakes in a user's plant: clear errors naming the field, not CasADi's or numpy's
    for coords, match in (("phi", "coordinates must be a list of names"),
                          ((1,), "coordinate names must be non-empty strings")):
        with pytest.raises(ValueError, match=match):
            Plant("bad", rod().parameters, rod().build, coords)
    for names in (5, (("a",),), ("ab",), (("a", 2),), (("a", "b"), ("c", "d"))):
        with pytest.raises(ValueError, match=r"coordinate_names needs one \(name, rate name\) pair"):
            Plant("bad", rod().parameters, rod().build, ("phi",), coordinate_names=names)
    with pytest.raises(ValueError, match="default must be a finite real number, got 1000"):
        Parameter("k", "1", 10 ** 400)  # beyond double range: not an OverflowError
    gen = Plant("gen", (p for p in rod().parameters), rod().build, ("phi",))  # read once, kept
    assert gen.parameter_names == rod().parameter_names
    for values, match in (({"m": "x"}, r"parameter m must be a real number \(SI\), got 'x'"),
                          ({"m": None}, r"parameter m must be a real number"),
                          ({"m": True}, r"parameter m must be a real number"),
                          ([("m", 1.0)], r"parameter values must be a mapping")):
        with pytest.raises(ValueError, match=match):
            p2.resolve(values)
    assert p2.resolve({"m": np.float32(0.5), "L": np.array(0.1)})["m"] == 0.5
    assert elastic(np.int64(2)) == p2
    # the segments split m and L equally
    sys = elastic(links=3).system()
    assert [lk.mass for lk in sys.links] == [0.001] * 3
    assert [lk.length for lk in sys.links] == pytest.approx([0.04 / 3] * 3)


@pytest.mark.parametrize("links", [2, 3, 5])
def test_bending_defaults(links):
    """k_bend = N EI / L with EI = (m/L) E r^2 / (4 rho) (E = 3.5 GPa, r = 75 um,
    rho = 1400 kg/m^3); d_bend gives the lowest mode of the chain clamped at its base
    the damping ratio 0.14 without gravity (hand-written clamped linearization)."""
    v = elastic(links=links).defaults
    EI = (0.003 / 0.04) * 3.5e9 * (75e-6) ** 2 / (4 * 1.4e3)
    assert v["k_bend"] == pytest.approx(links * EI / 0.04, rel=1e-12)
    p = np.array([v[k] for k in ELASTIC_PARAMETERS])

    def lowest_mode_damping_ratio(p):
        eig = np.linalg.eigvals(hand_clamped_A2(p, links))
        lo = eig[np.argmin(np.where(eig.imag != 0, np.abs(eig), np.inf))]
        return -lo.real / abs(lo), abs(lo) / (2 * np.pi)

    zeta0, _ = lowest_mode_damping_ratio(np.where(np.array(ELASTIC_PARAMETERS) == "g", 0.0, p))
    assert zeta0 == pytest.approx(0.14, rel=1e-9)
    zeta, f = lowest_mode_damping_ratio(p)
    assert 0.14 < zeta < 0.142
    assert 20 < f < 45          # Hz; the continuous cantilever: 21 Hz


def test_gain_proof_needs_positive_inertias():
    """The collocation argument needs every link's inertia about its centre positive for
    positive parameters; with I2 = m L^2/12 - e on the second link it is refused."""
    def build(par, F, Mu):
        s = MultibodySystem(gravity=0.0)
        s.add_link("base", par["m"], par["L"])
        s.add_link("top", par["m"], par["L"], parent="base",
                   inertia=par["m"] * par["L"] ** 2 / 12 - par["e"])
        s.add_joint_spring("bend", "top", par["k"])
        s.add_joint_damper("bend_damper", "top", par["k"])
        s.add_point_force("tip_force", "top", par["L"], F)
        s.add_joint_torque("control_torque", "base", Mu)
        return s
    params = (Parameter("m", "kg", 0.01), Parameter("L", "m", 0.05),
              Parameter("k", "N*m/rad", 1e-3), Parameter("e", "kg*m^2", 1e-7))
    rep = Plant("odd", params, build, ("phi", "theta")).check()
    assert rep.relative_degree == 2 and not rep.G_positive_proven
    assert rep.failed[0].startswith("high-frequency gain G is not provably positive")
    # with e as a fixed zero the same chain is proven
    ok = Plant("ok", params[:3], lambda par, F, Mu: build({**par, "e": 0.0}, F, Mu),
               ("phi", "theta")).check()
    assert ok.G_positive_proven and ok.failed == ()


@pytest.mark.parametrize("values", [dict(m=1e-300), dict(m=1e308), dict(L=1e200)])
def test_class2_check_beyond_double_range_fails_a_condition(values):
    """The zero dynamics' A2 overflows: a failed condition, not numpy's LinAlgError."""
    report = elastic(links=2).check(values)
    assert any("not finite" in f for f in report.failed), report.failed
    assert not report.is_class2


def _scaled_torque_rod(par, F, Mu):
    """A rod on a base spring whose control torque is b M_u (b a parameter of the plant)."""
    s = MultibodySystem(gravity=par["g"])
    s.add_link("rod", par["m"], par["L"])
    s.add_joint_spring("base_spring", "rod", par["k"])
    s.add_point_force("tip_force", "rod", par["L"], F)
    s.add_joint_torque("control_torque", "rod", par["b"] * Mu)
    return s


def test_gain_sign_is_judged_at_nonpositive_parameter_values():
    """The proofs of G > 0 hold for positive parameters; a user plant's parameter may take
    any value, and at b <= 0 the gain b / J0 is not positive: the check fails, naming b."""
    params = (Parameter("m", "kg", 0.003), Parameter("L", "m", 0.04), Parameter("k", "N*m/rad", 1e-3),
              Parameter("g", "m/s^2", 9.81), Parameter("b", "1", 1.0))
    plant = Plant("scaled_torque", params, _scaled_torque_rod, ("phi",))
    J0 = 0.003 * 0.04 ** 2 / 3
    for b in (-1.0, 0.0):
        rep = plant.check({"b": b})
        assert rep.G_rest == pytest.approx(b / J0, rel=1e-12, abs=1e-9)
        assert not rep.is_class2 and not rep.G_positive_proven
        assert rep.failed == (f"high-frequency gain G is not provably positive: G = {b / J0:.6g} "
                              f"({'negative' if b < 0 else 'zero'}) at the rest point; the proofs "
                              f"hold for positive parameters, and b is not positive",)
    assert plant.check({"b": 2.0}).failed == ()
    # a non-positive parameter that G does not depend on: G = 1 / J0 exactly at these values
    rep = plant.check({"g": -9.81})
    assert rep.failed == () and rep.G_proof.startswith("exact: G is free of the state, and G = ")


def test_collocated_gain_proof_at_nonpositive_parameter_values():
    """A chain (G depends on the state): with a non-positive parameter the collocation
    argument is taken at the values, where every mass and inertia must be positive."""
    def build(par, F, Mu):
        s = MultibodySystem(gravity=par["g"])
        s.add_link("base", par["m"], par["L"])
        s.add_link("top", par["m"], par["L"], parent="base")
        s.add_joint_spring("bend", "top", par["k"])
        s.add_joint_damper("bend_damper", "top", par["k"])
        s.add_point_force("tip_force", "top", par["L"], F)
        s.add_joint_torque("control_torque", "base", Mu)
        return s
    params = (Parameter("m", "kg", 0.01), Parameter("L", "m", 0.05), Parameter("k", "N*m/rad", 1e-3),
              Parameter("g", "m/s^2", 9.81))
    chain = Plant("chain_g", params, build, ("phi", "theta"))
    assert chain.check().G_proof.endswith("are positive for positive parameters and the links' "
                                          "angular velocities w_i' dq are independent")
    rep = chain.check({"g": -9.81})
    assert rep.G_positive_proven and rep.failed == ()
    assert "positive at these parameter values" in rep.G_proof
    rep = chain.check({"m": -0.01})
    assert not rep.G_positive_proven
    assert rep.failed[0].endswith("the proofs hold for positive parameters, and m is not positive")
