"""Class-(2) normal form: the vibrissa, and linear two-mass chains whose zero dynamics
are derived by hand below; plus the analysis report."""
from __future__ import annotations

import json
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from vibrissa.model.normal_form import IOModel, analyze, is_hurwitz
from vibrissa.model.plant import vibrissa_io_model
from vibrissa.model.rational import identical
from vibrissa.model.report import analysis_report, format_report

PAPER = SimpleNamespace(m=0.003, c=5.7, d=0.2, L=0.04, a=0.004, g=9.81)


# -- the vibrissa -----------------------------------------------------------------------

def test_vibrissa_class2():
    model = vibrissa_io_model()
    nf = analyze(model)
    assert nf.relative_degree == [2]
    assert all("= 0 (structural)" in s or "exact" in s for s in nf.lower_order_proofs[0])
    m, c, d, L, a, g = (model.p[i] for i in range(6))
    J0 = m * L**2 / 3
    assert identical(nf.G[0, 0], 3 / (m * L**2))
    assert nf.G_depends_on_state is False
    assert nf.G_positive_proven is True and nf.G_positive_numeric is True
    assert identical(nf.A1[0, 0], -a**2 * d / J0)
    # hand split of eq. (1): f1 = y'' - A1 y' - G u
    y, yd, F = nf.y_sym, nf.ydot_sym, model.w
    f1_hand = ((L / 2) * m * g * ca.sin(y) - a**2 * c * ca.sin(y) * ca.cos(y)
               - a**2 * d * ca.cos(y) ** 2 * yd + L * ca.cos(y) * F) / J0 + a**2 * d / J0 * yd
    assert identical(nf.f1[0], f1_hand)
    # the y'-dependent remainder is (a^2 d / J0) sin^2(y) y'
    assert identical(ca.jacobian(nf.f1, yd)[0], a**2 * d / J0 * ca.sin(y) ** 2)
    assert nf.f1_depends_on_ydot is True
    assert nf.zero_dim == 0 and nf.A2 is None
    assert nf.coordinates_exact


# -- linear two-mass chain: x = (x1, v1, x2, v2), force u on mass 1 ----------------------

def _chain(output: str, destabilized: bool = False):
    names = ("m1", "m2", "k", "k1", "k2", "d1", "d2", "d12")
    P = {n: ca.SX.sym(n) for n in names}
    x1, v1, x2, v2, u = (ca.SX.sym(n) for n in ("x1", "v1", "x2", "v2", "u"))
    k2 = -P["k2"] if destabilized else P["k2"]   # negative stiffness on mass 2
    a1 = (-P["k"] * (x1 - x2) - P["k1"] * x1 - P["d1"] * v1 - P["d12"] * (v1 - v2) + u) / P["m1"]
    a2 = (-P["k"] * (x2 - x1) - k2 * x2 - P["d2"] * v2 - P["d12"] * (v2 - v1)) / P["m2"]
    h = x1 if output == "x1" else x2
    model = IOModel(x=ca.vertcat(x1, v1, x2, v2), u=u, f=ca.vertcat(v1, a1, v2, a2), h=h,
                    p=ca.vertcat(*P.values()), name=f"chain-{output}")
    return model, P


VALUES = dict(m1=1.0, m2=0.5, k=2.0, k1=1.0, k2=0.7, d1=0.3, d2=0.2, d12=0.1)


def test_chain_collocated_minimum_phase():
    model, P = _chain("x1")
    nf = analyze(model)
    assert nf.relative_degree == [2]
    assert identical(nf.G[0, 0], 1 / P["m1"])
    assert nf.G_positive_proven is True
    assert identical(nf.A1[0, 0], -(P["d1"] + P["d12"]) / P["m1"])
    assert nf.f1_depends_on_ydot is False
    assert nf.zero_dim == 2
    # by hand: y = x1 = 0 for all t leaves m2 x2'' = -(k + k2) x2 - (d2 + d12) x2'
    assert [model.x[j].name() for j in nf.z_states] == ["x2", "v2"]
    A2_hand = [[0, 1], [-(P["k"] + P["k2"]) / P["m2"], -(P["d2"] + P["d12"]) / P["m2"]]]
    for i in range(2):
        for j in range(2):
            assert identical(nf.A2[i, j], A2_hand[i][j])
    assert is_hurwitz(nf.evaluate(nf.A2, model, VALUES))


def test_chain_negative_stiffness_not_minimum_phase():
    model, P = _chain("x1", destabilized=True)
    nf = analyze(model)
    assert nf.relative_degree == [2] and nf.zero_dim == 2
    A2_hand = [[0, 1], [-(P["k"] - P["k2"]) / P["m2"], -(P["d2"] + P["d12"]) / P["m2"]]]
    for i in range(2):
        for j in range(2):
            assert identical(nf.A2[i, j], A2_hand[i][j])
    vals = dict(VALUES, k2=3.0)  # k2 > k: the zero dynamics has a positive eigenvalue
    A2 = nf.evaluate(nf.A2, model, vals)
    assert not is_hurwitz(A2)
    assert max(np.linalg.eigvals(A2).real) == pytest.approx(
        max(np.roots([1.0, (0.2 + 0.1) / 0.5, (2.0 - 3.0) / 0.5]).real), rel=1e-12)
    # with a weak negative stiffness (k2 < k) it is still minimum phase
    assert is_hurwitz(nf.evaluate(nf.A2, model, dict(VALUES, k2=1.0)))


def test_chain_noncollocated_relative_degree_three():
    model, P = _chain("x2")
    nf = analyze(model)
    # y' = v2, y'' = a2 (no u), y''' has d12 v1' / m2 = d12 u / (m1 m2) + ...
    assert nf.relative_degree == [3]
    assert identical(nf.G[0, 0], P["d12"] / (P["m1"] * P["m2"]))
    assert nf.A1 is None and nf.f1 is None      # not of class (2)
    assert nf.zero_dim == 1
    # by hand: x2 = v2 = a2 = 0 forces k x1 + d12 v1 = 0, i.e. x1' = -(k/d12) x1
    assert identical(nf.A2[0, 0], -P["k"] / P["d12"])


def test_chain_nonlinear_output_map_uses_linearization():
    model, P = _chain("x1")
    model.h = model.x[0] + model.x[0] ** 3
    nf = analyze(model)
    assert nf.relative_degree == [2] and not nf.coordinates_exact
    assert nf.zero_dim == 2
    A2_hand = np.array([[0, 1], [-(2.0 + 0.7) / 0.5, -(0.2 + 0.1) / 0.5]])
    np.testing.assert_allclose(nf.evaluate(nf.A2, model, VALUES), A2_hand, rtol=1e-12, atol=1e-14)


def test_non_equilibrium_is_rejected():
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u")
    with pytest.raises(ValueError):
        analyze(IOModel(x=x, u=u, f=ca.vertcat(x[1], 1 + u), h=x[0]))


# -- report -----------------------------------------------------------------------------

def test_analysis_report_paper_parameters():
    rep = analysis_report(PAPER)
    json.dumps(rep)  # serializable
    assert rep["relative_degree"] == 2
    J0 = PAPER.m * PAPER.L**2 / 3
    assert rep["G"]["value"] == pytest.approx(1 / J0, rel=1e-12)
    assert rep["G"]["spectrum_in_C_plus"] is True
    assert rep["A1"]["value"] == pytest.approx(-PAPER.a**2 * PAPER.d / J0, rel=1e-12)
    assert rep["f1"]["depends_on_ydot"] is True
    assert "sin(y)^2" in rep["f1"]["expression"]
    assert rep["zero_dynamics"]["dimension"] == 0
    assert rep["zero_dynamics"]["minimum_phase"] is None
    assert rep["units"]["passed"] is True
    assert rep["units"]["printed_factor"]["spring_unit"] == "N/m"
    assert rep["open_loop"]["upright_unstable"] is True


def test_analysis_report_follows_parameters():
    other = SimpleNamespace(m=0.01, c=5.7, d=0.5, L=0.1, a=0.05, g=9.81)
    rep = analysis_report(other)
    J0 = other.m * other.L**2 / 3
    assert rep["G"]["value"] == pytest.approx(1 / J0, rel=1e-12)
    assert rep["A1"]["value"] == pytest.approx(-other.a**2 * other.d / J0, rel=1e-12)
    # c a^2 = 0.01425 > m g L / 2 = 0.0049: the upright rest is open-loop stable
    assert rep["open_loop"]["upright_unstable"] is False


def test_format_report_is_readable():
    text = format_report(analysis_report(PAPER))
    for needle in ("Relative degree: 2", "3/(L^2*m)", "N/m", "zero dynamics", "N*m"):
        assert needle in text
    assert len(text.splitlines()) > 10
