"""Dimensions of the derived torque balance, and of the paper's printed support factor."""
from __future__ import annotations

from fractions import Fraction

import casadi as ca
import pytest

from vibrissa.model.parameters import UNITS
from vibrissa.model.plant import plant_symbols, rod_equations
from vibrissa.model.units import (
    DIMENSIONLESS, NEWTON, PLANT_DIMS, TYPICAL, Dim, DimensionError, dimension_of,
    parse_unit, printed_support_terms, scaling_dimension, torque_balance_units,
)

NM = Dim(kg=Fraction(1), m=Fraction(2), s=Fraction(-2))


def test_parse_units_of_all_parameters():
    expected = {
        "m": (1, 0, 0), "c": (1, 0, -2), "d": (1, 0, -1), "L": (0, 1, 0), "a": (0, 1, 0),
        "g": (0, 1, -2), "F_amp": (1, 1, -2), "F_omega": (0, 0, -1), "ref_amp": (0, 0, 0),
        "ref_freq": (0, 0, -1), "lam": (0, 0, 0), "gamma": (1, 2, -3), "sigma": (0, 0, -1),
        "kappa": (0, 0, 1),
    }
    for name, exps in expected.items():
        assert parse_unit(UNITS[name]).exponents() == tuple(Fraction(e) for e in exps), name
    # every declared unit parses
    for unit in UNITS.values():
        parse_unit(unit)
    assert parse_unit("N*m") == NM
    with pytest.raises(ValueError):
        parse_unit("furlong")


def test_dimension_algebra():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    dims = {"x": parse_unit("m"), "y": parse_unit("s")}
    assert dimension_of(x**2 / y, dims) == parse_unit("m^2/s")
    assert dimension_of(ca.sin(x / x) * 3 * x, dims) == parse_unit("m")
    with pytest.raises(DimensionError):
        dimension_of(x + y, dims)
    with pytest.raises(DimensionError):
        dimension_of(ca.cos(x), dims)
    assert scaling_dimension(x**2 / y, dims, {"x": 1.3, "y": 0.7}) == parse_unit("m^2/s")
    assert scaling_dimension(x + y, dims, {"x": 1.3, "y": 0.7}) is None


def test_each_derived_term_is_a_torque():
    """Each element's generalized force, checked separately by graph propagation and
    by rescaling the base units."""
    par = plant_symbols()
    phi, dphi, F, Mu = (ca.SX.sym(n) for n in ("phi", "dphi", "F", "Mu"))
    eom = rod_equations(phi, dphi, F, Mu, par)
    names = {"gravity", "support_spring", "support_damper", "tip_force", "control_torque"}
    assert names <= set(eom.terms)
    for name in names:
        term = eom.terms[name]
        assert dimension_of(term, PLANT_DIMS) == NM, name
        assert scaling_dimension(term, PLANT_DIMS, TYPICAL) == NM, name
    ddphi = ca.SX.sym("ddphi")
    assert dimension_of(eom.M * ddphi, PLANT_DIMS) == NM
    assert dimension_of(eom.rhs, PLANT_DIMS) == NM


def test_printed_factor_is_not_homogeneous():
    par = plant_symbols()
    phi, dphi = ca.SX.sym("phi"), ca.SX.sym("dphi")
    printed = printed_support_terms(par, phi, dphi)
    assert dimension_of(printed["factor"], PLANT_DIMS) == DIMENSIONLESS
    n_per_m = NEWTON / parse_unit("m")
    assert dimension_of(printed["spring"], PLANT_DIMS) == n_per_m
    assert dimension_of(printed["damper"], PLANT_DIMS) == n_per_m
    assert scaling_dimension(printed["spring"], PLANT_DIMS, TYPICAL) == n_per_m
    # the reading (L/a_bar)^2 with the ratio a_bar = L/a is a^2, a squared length
    a_bar = par["L"] / par["a"]
    assert dimension_of((par["L"] / a_bar) ** 2, PLANT_DIMS) == parse_unit("m^2")


def test_torque_balance_report():
    r = torque_balance_units()
    assert r["passed"] is True
    assert r["rhs_unit"] == "N*m"
    names = {row["name"] for row in r["terms"]}
    assert {"gravity", "support_spring", "support_damper", "tip_force",
            "control_torque"} <= names
    assert all(row["unit"] == "N*m" and row["scaling_unit"] == "N*m" for row in r["terms"])
    p = r["printed_factor"]
    assert p["factor_unit"] == "1"
    assert p["spring_unit"] == "N/m" and p["damper_unit"] == "N/m"
    assert p["balance_homogeneous"] is False
