"""The exact normal form used for symbolic identity checks."""
from __future__ import annotations

import casadi as ca
import pytest

from vibrissa.model.rational import NotRational, identical, is_identically_zero, to_rational


def test_trigonometric_identities():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    assert identical(ca.sin(x) ** 2 + ca.cos(x) ** 2, 1)
    assert identical(ca.sin(x + y), ca.sin(x) * ca.cos(y) + ca.cos(x) * ca.sin(y))
    assert identical(ca.cos(2 * x - y), ca.cos(2 * x) * ca.cos(y) + ca.sin(2 * x) * ca.sin(y))
    assert identical(ca.cos(x) ** 4 - ca.sin(x) ** 4, ca.cos(2 * x))
    assert not identical(ca.sin(x + y), ca.sin(x) + ca.sin(y))
    assert not identical(ca.cos(x) ** 2, 1 - ca.sin(x))


def test_rational_functions():
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    assert identical(1 / a + 1 / b, (a + b) / (a * b))
    assert identical((a**2 - b**2) / (a - b), a + b)
    assert not identical(a / b, b / a)
    assert is_identically_zero((a + b) ** 2 - a**2 - 2 * a * b - b**2)
    assert not is_identically_zero((a + b) ** 2 - a**2 - b**2)
    assert to_rational(3 / (a * b**2)).positive_for_positive_symbols()
    assert not to_rational(a - b).positive_for_positive_symbols()


def test_outside_the_class_is_refused():
    a = ca.SX.sym("a")
    with pytest.raises(NotRational):
        to_rational(ca.exp(a))
    with pytest.raises(NotRational):
        to_rational(ca.sqrt(a))
