"""The plants of the paper typed by hand, independent of the symbolic derivation.

* :func:`eq1_acceleration`: eq. (1), the rigid rod.  The support factor is written as
  in the paper, (L/a_bar)^2, with the ratio a_bar = L/a (dimensionless); see the
  project's notes on the a^2 reading.
* :func:`hand_double_pendulum` and :func:`double_pendulum_acceleration`: the elastic
  two-segment vibrissa ("elastic:2"), written out from Lagrange's equations.

Plain numpy, so that the tests and the scipy reference never touch generated code.
The two-segment functions take complex arguments as well (complex-step derivatives).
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


def hand_double_pendulum(q, dq, F, Mu, p, sin=np.sin, cos=np.cos):
    """M and rhs of M q'' = rhs for two uniform rods (mass m/2, length L/2 each), written
    out from Lagrange's equations in the absolute angles th1 = q1, th2 = q1 + q2:

        T = A th1'^2 / 2 + C th2'^2 / 2 + B cos(th1 - th2) th1' th2',
        A = m1 l1^2/3 + m2 l1^2,  B = m2 l1 l2 / 2,  C = m2 l2^2 / 3,
        V = g (m1 l1/2 cos th1 + m2 (l1 cos th1 + l2/2 cos th2)) + k (th2 - th1)^2 / 2
            + c (a sin th1)^2 / 2,
        R = db (th2' - th1')^2 / 2 + d (a cos th1 th1')^2 / 2,
        tip force F (horizontal) at l1 sin th1 + l2 sin th2, torque Mu on link 1.

    Then transformed to the relative angles q (th = S q): M = S' M_abs S and
    rhs = S' (Q_abs - gyroscopic terms).  ``p`` = (m, c, d, L, a, g, k_bend, d_bend);
    ``sin``/``cos`` may be casadi's."""
    m, c, d, L, a, g, k, db = p
    m1 = m2 = m / 2
    l1 = l2 = L / 2
    th1, th2 = q[0], q[0] + q[1]
    w1, w2 = dq[0], dq[0] + dq[1]
    A, B, C = m1 * l1**2 / 3 + m2 * l1**2, m2 * l1 * l2 / 2, m2 * l2**2 / 3
    cD, sD = cos(th1 - th2), sin(th1 - th2)
    Mabs = [[A, B * cD], [B * cD, C]]
    gyro = [B * sD * w2**2, -B * sD * w1**2]
    Q1 = (g * (m1 * l1 / 2 + m2 * l1) * sin(th1) - c * a**2 * sin(th1) * cos(th1)
          - d * a**2 * cos(th1) ** 2 * w1 + k * q[1] + db * dq[1] + F * l1 * cos(th1) + Mu)
    Q2 = g * m2 * l2 / 2 * sin(th2) - k * q[1] - db * dq[1] + F * l2 * cos(th2)
    M = [[Mabs[0][0] + 2 * Mabs[0][1] + Mabs[1][1], Mabs[0][1] + Mabs[1][1]],
         [Mabs[0][1] + Mabs[1][1], Mabs[1][1]]]
    rhs = [(Q1 - gyro[0]) + (Q2 - gyro[1]), Q2 - gyro[1]]
    return M, rhs


def double_pendulum_acceleration(q, dq, F, Mu, m, c, d, L, a, g, k_bend, d_bend):
    """q'' = (phi'', theta1'') (rad/s^2) of the elastic two-segment vibrissa: the 2x2
    system M(q) q'' = rhs of :func:`hand_double_pendulum` solved by Cramer's rule
    (det M = A C - B^2 cos^2(theta1) > 0).  q = (phi, theta1): base angle from the
    upright and the upper segment's angle relative to the base (rad); F the horizontal
    tip force (N), Mu the torque at the base joint (N m), k_bend (N m/rad) and d_bend
    (N m s/rad) the joint's spring and damper.  Arguments may be complex."""
    M, rhs = hand_double_pendulum(q, dq, F, Mu, (m, c, d, L, a, g, k_bend, d_bend))
    det = M[0][0] * M[1][1] - M[0][1] * M[1][0]
    return np.array([(rhs[0] * M[1][1] - M[0][1] * rhs[1]) / det,
                     (M[0][0] * rhs[1] - M[1][0] * rhs[0]) / det])
