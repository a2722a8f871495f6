"""Radau IIA with 5 stages (order 9) beside the 3-stage method: the tableau the
integrator computes at its start against independent derivations, the order seen on a
smooth problem, the same contract on stiff problems, and the closed loop."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import legendre

from vibrissa import Scenario, SolverOptions, _core, simulate
from vibrissa.options import METHODS


def tableau(stages):
    t = _core.radau_tableau(stages)
    s = t["stages"]
    mat = {k: np.array(t[k]).reshape(s, s) for k in ("A", "T", "Ti", "vinv")}
    return s, np.array(t["c"]), mat, t


@pytest.mark.parametrize("stages", [3, 5])
def test_nodes_are_the_radau_points(stages):
    """c: the zeros of P_s(2x-1) - P_{s-1}(2x-1), from numpy's Legendre series."""
    s, c, _, _ = tableau(stages)
    coef = np.zeros(s + 1)
    coef[s], coef[s - 1] = 1.0, -1.0
    ref = np.sort((legendre.legroots(coef) + 1.0) / 2.0)
    assert c[-1] == 1.0
    np.testing.assert_allclose(c, ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("stages", [3, 5])
def test_butcher_matrix_meets_the_order_conditions(stages):
    """C(s): sum_j a_ij c_j^(q-1) = c_i^q / q for q <= s; B(2s-1) for the weights b (the
    last row of A, the method is stiffly accurate): sum_i b_i c_i^(q-1) = 1/q."""
    s, c, m, _ = tableau(stages)
    A = m["A"]
    for q in range(1, s + 1):
        np.testing.assert_allclose(A @ c ** (q - 1), c ** q / q, rtol=0, atol=1e-14)
    b = A[-1]
    for q in range(1, 2 * s):
        assert abs(b @ c ** (q - 1) - 1.0 / q) < 2e-15, q
    # and not B(2s): the order is exactly 2s - 1
    assert abs(b @ c ** (2 * s - 1) - 1.0 / (2 * s)) > 1e-6


@pytest.mark.parametrize("stages", [3, 5])
def test_eigenbasis_diagonalizes_the_inverse(stages):
    """T Lambda T^{-1} = A^{-1}, Lambda's eigenvalues are the roots of the stability
    function's denominator (the (s-1, s) Pade approximant of exp), and Ti = T^{-1}."""
    s, _, m, t = tableau(stages)
    lam = np.zeros((s, s))
    lam[0, 0] = t["gam"]
    for p, (a, b) in enumerate(zip(t["alp"], t["bet"])):
        i = 1 + 2 * p
        lam[i:i + 2, i:i + 2] = [[a, b], [-b, a]]
    ai = np.linalg.inv(m["A"])
    np.testing.assert_allclose(m["T"] @ lam @ m["Ti"], ai, rtol=0, atol=1e-13 * np.abs(ai).max())
    np.testing.assert_allclose(m["T"] @ m["Ti"], np.eye(s), rtol=0, atol=1e-14)
    q = [(-1) ** j * math.factorial(2 * s - 1 - j) * math.factorial(s)
         / (math.factorial(2 * s - 1) * math.factorial(j) * math.factorial(s - j)) for j in range(s + 1)]
    roots = np.roots(q[::-1])
    ours = [t["gam"]] + [a + 1j * b for a, b in zip(t["alp"], t["bet"])]
    for mu in ours:
        assert np.abs(roots - mu).min() < 1e-11 * abs(mu), mu
    assert t["g0"] == pytest.approx(1.0 / t["gam"], rel=1e-15)


def test_three_stage_constants_match_the_closed_forms():
    """Hairer & Wanner's closed forms for RADAU5: c = (4 -+ sqrt 6)/10, the real
    eigenvalue 30 / (6 + 81^(1/3) - 9^(1/3)), e = g0 (-(13 + 7 sqrt6)/3, (-13 + 7 sqrt6)/3, -1/3)."""
    _, c, _, t = tableau(3)
    r6 = math.sqrt(6.0)
    np.testing.assert_allclose(c, [(4 - r6) / 10, (4 + r6) / 10, 1.0], rtol=2e-15)
    assert t["gam"] == pytest.approx(30.0 / (6.0 + 81 ** (1 / 3) - 9 ** (1 / 3)), rel=1e-14)
    d = np.array([-(13 + 7 * r6) / 3, (-13 + 7 * r6) / 3, -1.0 / 3.0])
    np.testing.assert_allclose(t["e"], t["g0"] * d, rtol=1e-13)


@pytest.mark.parametrize("stages", [3, 5])
def test_error_weights_are_an_embedded_formula_of_order_s(stages):
    """bh = b + e A (the weights whose difference to b the estimate measures, with g0 at
    the extra node 0) integrate polynomials of degree < s exactly, and not degree s; the
    dense-output matrix inverts V_kj = c_k^(j+1)."""
    s, c, m, t = tableau(stages)
    bh = m["A"][-1] + np.asarray(t["e"]) @ m["A"]
    for q in range(1, s + 1):
        assert abs(t["g0"] * (q == 1) + bh @ c ** (q - 1) - 1.0 / q) < 1e-13, q
    assert abs(bh @ c ** s - 1.0 / (s + 1)) > 1e-4
    v = np.array([[ck ** (j + 1) for j in range(s)] for ck in c])
    np.testing.assert_allclose(m["vinv"] @ v, np.eye(s), rtol=0, atol=1e-12)


def harmonic(rtol, stages, periods=20):
    """Accepted steps per period and the error at the end (relative to the amplitude) of
    y'' = -y (the test problem 'vdp' with mu = 0)."""
    y0 = np.array([2.0, 0.0])
    t_end = periods * 2.0 * np.pi
    r = _core.test_problem("vdp", y0, t_end, np.array([t_end]), rtol, 1e-3 * rtol, 0.0, 10**8,
                           stages=stages)
    assert r["status"] == 0
    y = np.frombuffer(r["y"])[-2:]
    return r["stats"]["accepted"] / periods, float(np.abs(y - y0).max() / 2.0)


@pytest.mark.parametrize("stages, order", [(3, 5), (5, 9)])
def test_global_error_falls_with_the_method_order(stages, order):
    """Error against steps on a smooth oscillation: slope -(2s - 1), the method's order,
    from rtol 1e-4 to 1e-8 (before rounding limits the 5-stage method)."""
    rows = [harmonic(r, stages) for r in (1e-4, 1e-6, 1e-8)]
    n, err = np.array(rows).T
    slope = -np.polyfit(np.log(n), np.log(err), 1)[0]
    assert order - 0.7 < slope < order + 0.7, (slope, rows)


def test_five_stages_take_fewer_steps_for_a_smaller_error():
    for rtol in (1e-6, 1e-8):
        n3, e3 = harmonic(rtol, 3)
        n5, e5 = harmonic(rtol, 5)
        assert n5 < n3 / 4 and e5 < e3, (rtol, n3, e3, n5, e5)


@pytest.mark.parametrize("mu", [-1.0, -1e6])
def test_prothero_robinson_with_five_stages(mu):
    """y' = mu (y - sin t) + cos t: the 5-stage method meets rtol at the step points,
    non-stiff and very stiff (L-stability: the stiff case takes a few steps)."""
    for rtol in (1e-6, 1e-9):
        r = _core.test_problem("prothero", np.array([0.0]), 10.0, None, rtol, rtol, mu, 10**6, stages=5)
        assert r["status"] == 0
        t, y = np.frombuffer(r["t"]), np.frombuffer(r["y"])
        assert np.abs(y - np.sin(t)).max() < 10 * rtol
        if mu == -1e6:
            assert r["stats"]["accepted"] < 100


def test_stages_argument_is_checked():
    with pytest.raises(ValueError, match="stages must be 3 or 5, got 4"):
        _core.test_problem("vdp", np.array([2.0, 0.0]), 1.0, None, 1e-6, 1e-9, 0.0, 100, stages=4)
    with pytest.raises(ValueError, match="stages must be 3 or 5, got 7"):
        _core.radau_tableau(7)


def test_method_option():
    assert SolverOptions().method == "radau5"
    assert METHODS == {"radau5": 3, "radau9": 5}
    with pytest.raises(ValueError, match="method must be one of radau5, radau9"):
        SolverOptions(method="radau7")


@pytest.mark.parametrize("adaptor", ["monotone", "decay", "dual"])
def test_closed_loop_methods_agree(adaptor):
    """The paper's exploratory case over 2 s: both methods at rtol 1e-10 give the same
    events, and k and phi agree to the tolerance's order."""
    sc = Scenario.paper("exploratory", adaptor).replace(t_end=2.0)
    t = np.linspace(0.0, 2.0, 401)
    a = simulate(sc, t, rtol=1e-10, atol=1e-13, method="radau5")
    b = simulate(sc, t, rtol=1e-10, atol=1e-13, method="radau9")
    assert a.ok and b.ok
    assert len(a.entries) == len(b.entries) and len(a.exits) == len(b.exits)
    np.testing.assert_allclose(b.entries, a.entries, rtol=0, atol=1e-8)
    assert np.abs(b.k - a.k).max() < 1e-7 * np.abs(a.k).max()
    assert np.abs(b.phi - a.phi).max() < 1e-8
    assert b.stats["accepted"] < a.stats["accepted"]


def test_closed_loop_five_stages_converge():
    """The monotone adaptor (smooth between its few events) with 5 stages: the deviation
    from a tight run falls with rtol, at least 5x per 100x (measured 8x and 120x)."""
    sc = Scenario.paper("foveal", "monotone").replace(t_end=5.0)
    t = np.linspace(0.0, 5.0, 501)
    ref = simulate(sc, t, rtol=1e-12, atol=1e-15, method="radau9")
    devs = [np.abs(simulate(sc, t, rtol=r, atol=1e-3 * r, method="radau9").phi - ref.phi).max()
            for r in (1e-5, 1e-7, 1e-9)]
    assert devs[0] > 5 * devs[1] and devs[1] > 5 * devs[2], devs


# y1' = -1, y2' = sqrt(max(y1, 0)) from y1 = TAU: y1 reaches 0 at speed, where the field is
# not smooth (the square-root law where s reaches 0); y2(2 TAU) = (2/3) TAU^1.5.
TAU = 1e-6


@pytest.mark.parametrize("rtol", [1e-5, 1e-6, 1e-7, 1e-9, 1e-11])
def test_five_stages_meet_rtol_across_a_square_root_crossing(rtol):
    """The 5-stage method's embedded estimate alone let 1.3e-6 through at rtol 1e-7 here
    (13x); with the defect estimate the error stays below 2 rtol (measured <= 0.4 rtol)."""
    r = _core.test_problem("sqrt", np.array([TAU, 0.0]), 2 * TAU, None, rtol, 1e-30, 1.0, 10**6, stages=5)
    assert r["status"] == 0
    y = np.frombuffer(r["y"]).reshape(-1, 2)
    exact = (2.0 / 3.0) * TAU**1.5
    assert abs(y[-1, 1] - exact) / exact < 2 * rtol


@pytest.mark.parametrize("mode, entries", [("passive", 223), ("exploratory", 708), ("foveal", 1292)])
def test_dual_event_counts_with_five_stages(mode, entries):
    """The two-exponent adaptor over 40 s with 5 stages: the entries of the 3-stage method
    at rtol 1e-6 and 1e-8 (the embedded estimate alone gave 710 in the exploratory case at
    rtol 1e-6 and 1547 in the foveal case at 3e-6: misplaced ends of sliding phases)."""
    sc = Scenario.paper(mode, "dual").replace(t_end=40.0)
    for rtol in (1e-6, 1e-8):
        tr = simulate(sc, rtol=rtol, atol=1e-3 * rtol, method="radau9")
        assert tr.ok and len(tr.entries) == entries, (rtol, len(tr.entries))


def test_five_stages_same_bits_on_any_thread_count():
    from vibrissa import simulate_many

    scs = [Scenario.paper("exploratory", a).replace(t_end=1.0) for a in ("monotone", "decay", "dual")]
    t = np.linspace(0.0, 1.0, 101)
    one = simulate_many(scs, t_eval=t, method="radau9", workers=1, metrics=True)
    two = simulate_many(scs, t_eval=t, method="radau9", workers=2, metrics=True)
    for a, b in zip(one, two):
        assert np.array_equal(a.state, b.state) and np.array_equal(a.entries, b.entries)
        assert a.metrics.keys() == b.metrics.keys()
        for name, v in a.metrics.items():  # NaN where a window does not fit into 1 s
            assert (v == b.metrics[name]) or (math.isnan(v) and math.isnan(b.metrics[name])), name
