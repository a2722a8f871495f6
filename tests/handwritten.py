"""Eq. (1) of the paper, typed by hand, independent of the symbolic derivation.

The support factor is written as in the paper, (L/a_bar)^2, with the ratio
a_bar = L/a (dimensionless); see the project's notes on the a^2 reading.
Plain numpy, so that the tests and the scipy reference never touch generated code.
"""
from __future__ import annotations

import numpy as np


def eq1_acceleration(phi, dphi, F, Mu, m, c, d, L, a, g):
    """phi'' (rad/s^2) of eq. (1): J0 phi'' = (L/2) m g sin(phi)
    - (L/a_bar)^2 c sin(phi) cos(phi) - (L/a_bar)^2 d cos(phi)^2 phi'
    + L cos(phi) F + M_u, with J0 = m L^2 / 3 and a_bar = L / a."""
    J0 = m * L**2 / 3.0
    a_bar = L / a
    support = (L / a_bar) ** 2
    rhs = (
        (L / 2.0) * m * g * np.sin(phi)
        - support * c * np.sin(phi) * np.cos(phi)
        - support * d * np.cos(phi) ** 2 * dphi
        + L * np.cos(phi) * F
        + Mu
    )
    return rhs / J0
