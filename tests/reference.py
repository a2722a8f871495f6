"""Independent reference of the closed loop: hand-written plants, scipy Radau, Python automaton.

Nothing here touches generated code, ``vibrissa.model``, ``vibrissa.codegen`` or the
extension.  The plant is named by the field ``plant`` of the scenario (default "rod"),
its extra parameters by the mapping ``plant_params``:

* ``"rod"``: :func:`handwritten.eq1_acceleration` (eq. (1) typed by hand), one
  coordinate phi; no extra parameters.
* ``"elastic:2"``: :func:`handwritten.double_pendulum_acceleration`, the elastic
  two-segment vibrissa (two uniform segments of mass m/2 and length L/2, a rotational
  spring k_bend and damper d_bend between them, the support c, d at height a <= L/2 on
  the base segment, F at the tip, M_u at the base joint), coordinates
  q = (phi, theta1); ``plant_params`` must hold k_bend (N m/rad) and d_bend (N m s/rad).

The output is the base angle y = phi for both.  The closed-loop state is
x = (q, q', k): (phi, dphi, k) for the rod, (phi, theta1, dphi, dtheta1, k) for
elastic:2.  The signals, the lambda-tracker (7), the four adaptor modes, the switching
logic of ``docs/hybrid.md`` and the Jacobians are written out below from the paper and
that contract.  The rod's Jacobian is analytic; for elastic:2 the plant's part (the
partial derivatives of q'' with respect to q, q' and M_u) is taken by complex-step
differentiation of the hand-written acceleration (exact to rounding, no difference
quotient), the controller's part analytically as for the rod.

Coordinates: the two-exponent adaptor is integrated in tube coordinates, phi and dphi
replaced by s and s' with s = sg e - lam (:class:`TubeChart`): (s, s', k) for the rod,
(s, theta1, s', dtheta1, k) for elastic:2; the other adaptors in physical coordinates.
The square-root law slides at offsets |e| - lam of 1e-16 ... 1e-6 rad, which (phi, dphi)
resolve only to ~rtol |phi|.  ``simulate_reference(..., coordinates="physical" or
"tube")`` forces one chart for every adaptor (for comparisons).

Integration is piecewise: inside one mode the vector field is smooth, so
``scipy.integrate.solve_ivp(method='Radau')`` runs with the switching functions of
that mode as terminal, directed events; at the first event the mode changes and a
new integration starts from the event point.

Accuracy details
----------------
* Radau's dense output is the collocation polynomial, whose error is larger than
  the error at step points.  The state at an event is therefore not taken from the
  dense output: once scipy has located the event time, the last step is integrated
  again from its (accurate) start point to exactly that time.  With
  ``exact_eval=True`` (default) the same is done for every requested output time,
  so the outputs carry the step-point accuracy of the solver, not that of the
  interpolant.
* Restart guard: a new integration starts on the switching surface that has just
  been crossed (root found to ~1e-16 in time).  Each event function only fires in
  its own direction, so the surface just crossed cannot re-trigger as long as the
  solution leaves it transversally.  In addition, during the first ``guard`` seconds
  after a restart every event function is clamped to its pre-crossing side, so a
  roundoff-sized value of the wrong sign at the restart point cannot produce a
  zero-length segment; a genuine crossing within that interval is reported at the
  end of the interval instead (an error of at most ``guard`` in its time).
* Event detection looks at sign changes between consecutive steps: two crossings
  inside one step are not seen.  At rtol <= 1e-10 the steps are short compared to
  the excursions of the examples used, but a cap ``max_events`` stops the dense
  chattering of the dual adaptor along |e| = lam with a clear error instead of an
  endless run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

try:  # imported as part of the tests directory package
    from .handwritten import double_pendulum_acceleration, eq1_acceleration
except ImportError:  # imported with tests/ itself on sys.path (pytest rootdir insertion)
    from handwritten import double_pendulum_acceleration, eq1_acceleration

#: Field names (with the Scenario's defaults) the reference reads with getattr.
DEFAULTS = dict(
    m=0.003, c=5.7, d=0.2, L=0.04, a=0.004, g=9.81,
    F_amp=0.1, F_omega=1.0, gust_amp=2.0, gust_time=20.0, gust_width=1.0,
    ref_amp=0.0, ref_freq=0.0, adaptor="monotone", lam=0.2, gamma=50.0, sigma=0.2,
    t_d=1.0, dual_switch=1.0, kappa=1.0, k0=0.0, phi0=0.0, dphi0=0.0, t_end=40.0,
    noise=(),
)

GROW_SQ, GROW_SQRT, HOLD, DECAY = "grow_sq", "grow_sqrt", "hold", "decay"
OUTSIDE = (GROW_SQ, GROW_SQRT)
INSIDE = (HOLD, DECAY)
ADAPTORS = ("monotone", "decay", "dual")
#: Plants (field ``plant``) and the extra parameters each needs in ``plant_params``.
PLANT_PARAMS = {"rod": (), "elastic:2": ("k_bend", "d_bend")}
PLANTS = tuple(PLANT_PARAMS)
#: Charts ``simulate_reference(coordinates=...)`` accepts (None: per adaptor).
COORDINATES = ("physical", "tube")


class TooManyEvents(RuntimeError):
    """The automaton produced more events than the cap allows."""


def _param(p, name):
    return getattr(p, name, DEFAULTS[name])


class Params:
    """Plain snapshot of the fields the reference uses (read once, with defaults).

    ``plant`` ("rod" default, or "elastic:2") selects the plant (:attr:`dynamics`, with
    ``n`` coordinates); the extra parameters it needs are read from the mapping
    ``plant_params`` and stored as attributes (k_bend, d_bend for elastic:2)."""

    def __init__(self, p):
        for name in DEFAULTS:
            setattr(self, name, _param(p, name))
        self.adaptor = str(self.adaptor)
        if self.adaptor not in ADAPTORS:
            raise ValueError(f"unknown adaptor {self.adaptor!r}")
        plant = getattr(p, "plant", "rod")
        if not isinstance(plant, str) or plant not in PLANTS:
            raise ValueError(f"unknown plant {plant!r} in the field 'plant' (expected one of {PLANTS})")
        self.plant = plant
        extra = getattr(p, "plant_params", None)
        extra = dict(extra) if extra else {}
        for name in PLANT_PARAMS[plant]:
            if name not in extra:
                raise ValueError(f"plant {plant!r} needs {name!r} in the field 'plant_params'")
            setattr(self, name, float(extra[name]))
        unknown = sorted(set(extra) - set(PLANT_PARAMS[plant]))
        if unknown:
            raise ValueError(f"plant {plant!r} has no parameter {', '.join(map(repr, unknown))} "
                             f"(field 'plant_params'; it takes {PLANT_PARAMS[plant] or 'none'})")
        self.dynamics = DYNAMICS[plant]
        self.n = self.dynamics.n
        if plant == "elastic:2" and not self.a <= self.L / 2:
            raise ValueError(f"elastic:2: the support height a = {self.a} m must lie on the base "
                             f"segment, a <= L/2 = {self.L / 2} m")
        noise = np.asarray(self.noise, dtype=float).reshape(-1, 3) if len(self.noise) else np.zeros((0, 3))
        self.noise_amp = noise[:, 0].copy()
        self.noise_omega = noise[:, 1].copy()
        self.noise_phase = noise[:, 2].copy()
        self.J0 = self.m * self.L ** 2 / 3.0
        self.S = self.a * self.a  # support factor a^2 (see the project's notes)
        self.w_ref = 2.0 * math.pi * self.ref_freq


# ----------------------------------------------------------------------------- signals
def force(P, t):
    """F(t) = F_amp cos(F_omega t) + gust_amp exp(-((t - gust_time)/gust_width)^2)."""
    z = (t - P.gust_time) / P.gust_width
    return P.F_amp * math.cos(P.F_omega * t) + P.gust_amp * math.exp(-z * z)


def reference_signal(P, t):
    """(y_ref, dy_ref) with y_ref = ref_amp sin(2 pi ref_freq t)."""
    w = P.w_ref
    return P.ref_amp * math.sin(w * t), P.ref_amp * w * math.cos(w * t)


def noise_signal(P, t):
    """(n, dn) with n = sum a_i sin(omega_i t + psi_i), dn its exact derivative."""
    if P.noise_amp.size == 0:
        return 0.0, 0.0
    arg = P.noise_omega * t + P.noise_phase
    return float(np.dot(P.noise_amp, np.sin(arg))), float(np.dot(P.noise_amp * P.noise_omega, np.cos(arg)))


def reference_accel(P, t):
    """y_ref''(t) = -ref_amp w^2 sin(w t)."""
    w = P.w_ref
    return -P.ref_amp * w * w * math.sin(w * t)


def noise_accel(P, t):
    """n''(t) = -sum a_i omega_i^2 sin(omega_i t + psi_i)."""
    if P.noise_amp.size == 0:
        return 0.0
    arg = P.noise_omega * t + P.noise_phase
    return float(-np.dot(P.noise_amp * P.noise_omega ** 2, np.sin(arg)))


def error_signal(P, t, phi, dphi):
    """(e, de) of (7): e = phi - y_ref + n."""
    yr, dyr = reference_signal(P, t)
    n, dn = noise_signal(P, t)
    return phi - yr + n, dphi - dyr + dn


# ----------------------------------------------------------------------------- modes
#: Floor of s in the Jacobian of the square-root law.  The quasi-steady sliding state
#: of the dual adaptor sits at s ~ 1e-8 and its oscillations come within ~1e-14 of 0;
#: a floor above that makes Newton's matrix wrong there and the steps collapse.
JAC_SQRT_FLOOR = 1e-24


def kdot_law(P, mode, s, k):
    """kdot of one mode, and its partial derivatives d/ds and d/dk.

    grow_sq uses gamma s^2 also for s < 0 (its smooth continuation), so that a step
    which overshoots the entry surface before the event is located integrates a
    smooth field; grow_sqrt uses gamma sqrt(max(s, 0)), which has no smooth
    continuation.  Its derivative is unbounded at s = 0; the Jacobian uses it with s
    floored at JAC_SQRT_FLOOR (only Newton's iteration matrix sees this)."""
    if mode == GROW_SQ:
        return P.gamma * s * s, 2.0 * P.gamma * s, 0.0
    if mode == GROW_SQRT:
        sp = s if s > 0.0 else 0.0
        r = math.sqrt(max(s, JAC_SQRT_FLOOR))
        return P.gamma * math.sqrt(sp), (0.5 * P.gamma / r if s > 0.0 else 0.0), 0.0
    if mode == HOLD:
        return 0.0, 0.0, 0.0
    if mode == DECAY:
        return -P.sigma * k, 0.0, -P.sigma
    raise ValueError(mode)


def control(P, mode, t, phi, dphi, k):
    """(M_u, kdot, e, de) of (7): u = -(k e + kappa (kdot e + k de))."""
    e, de = error_signal(P, t, phi, dphi)
    kd, _, _ = kdot_law(P, mode, abs(e) - P.lam, k)
    return -(k * e + P.kappa * (kd * e + k * de)), kd, e, de


def rhs(P, mode):
    """x' = (q', q'', k') of the closed loop in physical coordinates x = (q, q', k)."""
    n, acc = P.n, P.dynamics.acceleration

    def f(t, y):
        q, dq, k = y[:n], y[n:2 * n], y[2 * n]
        u, kd, _, _ = control(P, mode, t, q[0], dq[0], k)
        r = np.empty(2 * n + 1)
        r[:n] = dq
        r[n:2 * n] = acc(P, q, dq, force(P, t), u)
        r[2 * n] = kd
        return r
    return f


def jacobian(P, mode):
    """Jacobian of x' with respect to x = (q, q', k) (exact; :meth:`Rod.jacobian`,
    :meth:`Elastic2.jacobian`)."""
    dyn = P.dynamics

    def jac(t, y):
        return dyn.jacobian(P, mode, t, y, None)
    return jac


def _control_partials(P, mode, t, phi, dphi, k, s):
    """The controller (7) and its derivatives at (t, phi, dphi, k): (e, de, f, f_phi, f_k,
    u_phi, u_dphi, u_k) with f = kdot, u = -(k e + kappa (f e + k de)), de/dphi = 0; the law's
    derivative at the tube distance ``s`` if given (the tube chart knows it exactly),
    else at |e| - lam."""
    e, de = error_signal(P, t, phi, dphi)
    sgn = 1.0 if e >= 0.0 else -1.0
    f, f_s, f_k = kdot_law(P, mode, abs(e) - P.lam if s is None else s, k)
    f_phi = f_s * sgn
    u_phi = -(k + P.kappa * (f_phi * e + f))
    u_dphi = -P.kappa * k
    u_k = -(e + P.kappa * (f_k * e + de))
    return e, de, f, f_phi, f_k, u_phi, u_dphi, u_k


def _jac_at(P, mode, t, phi, dphi, k, s):
    """The rod's physical Jacobian at (t, phi, dphi, k), analytic:

    phi'' = A(t, phi, dphi) + u / J0 with
    A = [(L/2) m g sin phi - a^2 c sin phi cos phi - a^2 d cos^2 phi dphi + L cos phi F] / J0;
    the law's derivative at ``s`` (see :func:`_control_partials`)."""
    e, de, f, f_phi, f_k, u_phi, u_dphi, u_k = _control_partials(P, mode, t, phi, dphi, k, s)
    sp, cp = math.sin(phi), math.cos(phi)
    F = force(P, t)
    A_phi = (0.5 * P.L * P.m * P.g * cp - P.S * P.c * (cp * cp - sp * sp)
             + 2.0 * P.S * P.d * sp * cp * dphi - P.L * sp * F) / P.J0
    A_dphi = -P.S * P.d * cp * cp / P.J0
    return np.array([
        [0.0, 1.0, 0.0],
        [A_phi + u_phi / P.J0, A_dphi + u_dphi / P.J0, u_k / P.J0],
        [f_phi, 0.0, f_k],
    ])


#: Step of the complex-step derivatives (an imaginary increment: no cancellation, so
#: it can be far below rounding; the error is O(h^2) relative).
COMPLEX_STEP = 1e-30


def plant_partials(P, q, dq, F, u):
    """(A_q, A_dq, A_u): the partial derivatives of the plant's q'' = acc(q, q', F, M_u)
    with respect to q (n x n), q' (n x n) and M_u (n), at F and M_u = u as given, by
    complex-step differentiation of the hand-written acceleration:
    d acc / dz = Im acc(z + i h) / h, exact to rounding for an analytic acc."""
    n, acc, h = P.n, P.dynamics.acceleration, COMPLEX_STEP
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    A_q, A_dq = np.empty((n, n)), np.empty((n, n))
    for j in range(n):
        z = q.astype(complex)
        z[j] += 1j * h
        A_q[:, j] = acc(P, z, dq, F, u).imag / h
        z = dq.astype(complex)
        z[j] += 1j * h
        A_dq[:, j] = acc(P, q, z, F, u).imag / h
    A_u = acc(P, q, dq, F, u + 1j * h).imag / h
    return A_q, A_dq, A_u


def _jac_chain(P, mode, t, x, s):
    """Physical Jacobian of a plant with n coordinates at (t, x), x = (q, q', k):
    the controller's part analytically (:func:`_control_partials`; u depends on phi =
    q[0], dphi = q'[0] and k), the plant's by :func:`plant_partials` at that u."""
    n = P.n
    N = 2 * n + 1
    q, dq, k = x[:n], x[n:2 * n], x[2 * n]
    e, de, f, f_phi, f_k, u_phi, u_dphi, u_k = _control_partials(P, mode, t, q[0], dq[0], k, s)
    u = -(k * e + P.kappa * (f * e + k * de))
    A_q, A_dq, A_u = plant_partials(P, q, dq, force(P, t), u)
    J = np.zeros((N, N))
    J[:n, n:2 * n] = np.eye(n)
    J[n:2 * n, :n] = A_q
    J[n:2 * n, n:2 * n] = A_dq
    J[n:2 * n, 0] += A_u * u_phi
    J[n:2 * n, n] += A_u * u_dphi
    J[n:2 * n, 2 * n] = A_u * u_k
    J[2 * n, 0] = f_phi
    J[2 * n, 2 * n] = f_k
    return J


class Rod:
    """Eq. (1): one coordinate phi, :func:`handwritten.eq1_acceleration`, analytic
    Jacobian :func:`_jac_at`."""

    name = "rod"
    n = 1
    coordinates = ("phi",)

    @staticmethod
    def acceleration(P, q, dq, F, u):
        """phi'' (a scalar: it broadcasts to the one coordinate)."""
        return eq1_acceleration(q[0], dq[0], F, u, P.m, P.c, P.d, P.L, P.a, P.g)

    @staticmethod
    def jacobian(P, mode, t, x, s):
        return _jac_at(P, mode, t, x[0], x[1], x[2], s)


class Elastic2:
    """The two-segment vibrissa: q = (phi, theta1),
    :func:`handwritten.double_pendulum_acceleration`, Jacobian :func:`_jac_chain`."""

    name = "elastic:2"
    n = 2
    coordinates = ("phi", "theta1")

    @staticmethod
    def acceleration(P, q, dq, F, u):
        return double_pendulum_acceleration(q, dq, F, u, P.m, P.c, P.d, P.L, P.a, P.g,
                                            P.k_bend, P.d_bend)

    @staticmethod
    def jacobian(P, mode, t, x, s):
        return _jac_chain(P, mode, t, x, s)


DYNAMICS = {"rod": Rod, "elastic:2": Elastic2}


def s_of(P, t, y):
    """s = |e| - lam at the physical state y."""
    e, _ = error_signal(P, t, y[0], y[P.n])
    return abs(e) - P.lam


# ----------------------------------------------------------------------------- charts
class PhysicalChart:
    """The state as y = x = (q, q', k): (phi, dphi, k) for the rod."""

    sided = False

    def __init__(self, P):
        self.P = P

    def to_phys(self, t, y):
        return np.asarray(y, dtype=float)

    def from_phys(self, t, y):
        return np.asarray(y, dtype=float)

    def s(self, t, y):
        return s_of(self.P, t, y)

    def ds(self, t, y):
        return _ds_dt(self.P, t, y)

    def rhs(self, mode):
        return rhs(self.P, mode)

    def jac(self, mode):
        return jacobian(self.P, mode)

    def atol(self, atol):
        return atol


class TubeChart:
    """The state x = (q, q', k) with phi and phi' replaced by s and s', s = sg e - lam
    (sg = +1 or -1 the side): y = (s, s', k) for the rod, (s, theta1, s', dtheta1, k)
    for elastic:2. The tube distance is a state component, so it keeps its relative
    accuracy down to offsets far below |phi| rtol. Written from the definition:
    phi = y_ref - n + sg (lam + s), phi' = y_ref' - n' + sg s', and
    s'' = sg (phi'' - y_ref'' + n''); the other components are the physical ones. The
    Jacobian is A J_phys A with A = diag(sg at s and s', 1 elsewhere), the law's
    derivative taken at the chart's s. Inside the tube the side changes (a restart, not
    an event) once sg e < -lam / 2."""

    sided = True
    #: absolute tolerance of s, s' and k relative to the run's atol (other components: 1)
    ATOL = (1e-9, 1e-6, 1.0)

    def __init__(self, P, sg):
        self.P, self.sg = P, float(sg)

    def to_phys(self, t, y):
        P, sg, n = self.P, self.sg, self.P.n
        yr, dyr = reference_signal(P, t)
        nz, dnz = noise_signal(P, t)
        x = np.array(y, dtype=float)
        x[0] = yr - nz + sg * (P.lam + y[0])
        x[n] = dyr - dnz + sg * y[n]
        return x

    def from_phys(self, t, y):
        n = self.P.n
        e, de = error_signal(self.P, t, y[0], y[n])
        c = np.array(y, dtype=float)
        c[0] = self.sg * e - self.P.lam
        c[n] = self.sg * de
        return c

    def s(self, t, y):
        lam = self.P.lam
        return y[0] if lam + y[0] >= 0.0 else -2.0 * lam - y[0]

    def ds(self, t, y):
        n = self.P.n
        return y[n] if self.P.lam + y[0] >= 0.0 else -y[n]

    def rhs(self, mode):
        P, sg, n, acc = self.P, self.sg, self.P.n, self.P.dynamics.acceleration

        def f(t, y):
            s, ds, k = y[0], y[n], y[2 * n]
            x = self.to_phys(t, y)
            q, dq = x[:n], x[n:2 * n]
            e, de = sg * (P.lam + s), sg * ds
            kd, _, _ = kdot_law(P, mode, self.s(t, y), k)
            u = -(k * e + P.kappa * (kd * e + k * de))
            r = np.empty(2 * n + 1)
            r[:n] = dq
            r[0] = ds
            r[n:2 * n] = acc(P, q, dq, force(P, t), u)
            r[n] = sg * (r[n] - reference_accel(P, t) + noise_accel(P, t))
            r[2 * n] = kd
            return r
        return f

    def jac(self, mode):
        n = self.P.n
        a = np.ones(2 * n + 1)
        a[0] = a[n] = self.sg
        A = np.diag(a)
        dyn = self.P.dynamics

        def j(t, y):
            return A @ dyn.jacobian(self.P, mode, t, self.to_phys(t, y), self.s(t, y)) @ A
        return j

    def atol(self, atol):
        n = self.P.n
        scale = np.ones(2 * n + 1)
        scale[0], scale[n], scale[2 * n] = self.ATOL
        return scale * atol

    def flip_due(self, t, y):
        return y[0] + 1.5 * self.P.lam   # < 0: nearer the other side

    def flipped(self, t, y):
        other = TubeChart(self.P, -self.sg)
        return other, other.from_phys(t, self.to_phys(t, y))


def start_chart(P, t, y, coordinates=None):
    """The chart the reference integrates in, and the state in it: the tube chart on
    the side of e for the two-exponent adaptor, physical coordinates otherwise; or the
    chart named by ``coordinates`` ("physical", "tube") for every adaptor."""
    if coordinates is None:
        coordinates = "tube" if P.adaptor == "dual" else "physical"
    if coordinates not in COORDINATES:
        raise ValueError(f"unknown coordinates {coordinates!r} (expected None or one of {COORDINATES})")
    if coordinates == "physical":
        return PhysicalChart(P), np.asarray(y, dtype=float)
    e, _ = error_signal(P, t, y[0], y[P.n])
    c = TubeChart(P, 1.0 if e >= 0.0 else -1.0)
    return c, c.from_phys(t, y)


# ----------------------------------------------------------------------------- automaton
def outside_mode(P, s):
    if P.adaptor == "dual" and s < P.dual_switch:
        return GROW_SQRT
    return GROW_SQ


def _ds_dt(P, t, y):
    """Time derivative of s = |e| - lam along the solution: sign(e) de."""
    e, de = error_signal(P, t, y[0], y[P.n])
    return de if e >= 0.0 else -de


def _events(P, C, mode, t0, t_entry, h, guard):
    """Switching functions of ``mode`` in the chart ``C``: (kinds, functions).

    The switching functions are terminal and directed.  One more, non-terminal
    function watches the extrema of s that could hide a crossing inside a single
    step (a graze): minima of s while outside, maxima while inside.  A sided chart
    inside the tube also stops where it should change side ("flip", not an event)."""
    specs = []
    if mode in OUTSIDE:
        specs.append(("entry", lambda t, y: C.s(t, y), -1.0, True))
        if P.adaptor == "dual":
            d = +1.0 if mode == GROW_SQRT else -1.0
            specs.append(("exponent", lambda t, y: C.s(t, y) - P.dual_switch, d, True))
        specs.append(("s_min", lambda t, y: C.ds(t, y), +1.0, False))
    else:
        specs.append(("exit", lambda t, y: C.s(t, y) - h, +1.0, True))
        if mode == HOLD and P.adaptor in ("decay", "dual"):
            specs.append(("dwell", lambda t, y: t - t_entry - P.t_d, +1.0, True))
        if C.sided:
            specs.append(("flip", C.flip_due, -1.0, True))
        specs.append(("s_max", lambda t, y: C.ds(t, y), -1.0, False))
    kinds, funs = [], []
    for kind, g, direction, terminal in specs:
        def ev(t, y, g=g, direction=direction, terminal=terminal):
            v = g(t, y)
            if terminal and t - t0 <= guard:
                # Right after a restart: strictly on the pre-crossing side, so that a
                # zero or roundoff-signed value cannot fire at the restart point.
                return -direction * (abs(v) + 1e-300)
            return v
        ev.terminal = terminal
        ev.direction = direction
        kinds.append(kind)
        funs.append(ev)
    return kinds, funs


@dataclass
class Segment:
    t0: float
    t1: float
    mode: str
    ts: np.ndarray      # accepted step points, last one the (exact) segment end
    ys: np.ndarray      # states at ts in the chart's coordinates, shape (2 n + 1, len(ts))
    chart: object = None


@dataclass
class ReferenceResult:
    """Outputs at the times ``t``: phi, dphi the base coordinate (the output y = phi)
    and its rate, ``q``, ``dq`` all coordinates and rates (len(t) x n; for the rod
    q[:, 0] = phi), the gain k, e and u = M_u; event times and statistics."""

    t: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    k: np.ndarray
    e: np.ndarray
    u: np.ndarray
    mode: list
    entries: np.ndarray
    exits: np.ndarray
    decay_starts: np.ndarray
    exponent_switches: np.ndarray
    n_events: int                       # switching events after t = 0 (all kinds)
    event_log: list = field(default_factory=list)   # (t, kind, state after) in order
    segments: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    plant: str = "rod"
    coordinates: tuple = ("phi",)       # names of the columns of q


def simulate_reference(p, t_eval=None, *, rtol=1e-10, atol=None, hysteresis=0.0, t_end=None,
                       max_events=5000, exact_eval=True, guard=1e-13, keep_segments=True,
                       coordinates=None):
    """Integrate the closed loop of ``p`` (anything with the Scenario's field names;
    ``plant`` and ``plant_params`` select the plant, see :class:`Params`).

    Returns a :class:`ReferenceResult` with the state, error e and torque u = M_u at
    ``t_eval`` (default: 401 points on [0, t_end]), and the event times.  ``u`` at a
    time where the mode switches uses the mode after the switch.  ``atol`` defaults
    to ``rtol * 1e-3`` on every component.  The initial state is phi = phi0,
    dphi = dphi0, k = k0 and every other coordinate and rate 0.  ``coordinates``
    (None, "physical" or "tube") forces the chart that is integrated (None: tube for
    the dual adaptor, physical otherwise).  Raises :class:`TooManyEvents` when more
    than ``max_events`` events occur.
    """
    P = Params(p)
    if coordinates is not None and coordinates not in COORDINATES:
        raise ValueError(f"unknown coordinates {coordinates!r} (expected None or one of {COORDINATES})")
    t_end = float(P.t_end if t_end is None else t_end)
    if atol is None:
        atol = rtol * 1e-3
    h = float(hysteresis)
    if h < 0:
        raise ValueError("hysteresis must be >= 0")
    t = 0.0
    nq = P.n
    x0 = np.zeros(2 * nq + 1)
    x0[0], x0[nq], x0[2 * nq] = P.phi0, P.dphi0, P.k0
    C, y = start_chart(P, t, x0, coordinates)
    s0 = C.s(t, y)
    entries, exits, decay_starts, expo = [], [], [], []
    log = []
    t_entry = -math.inf
    if s0 < 0.0:
        mode = HOLD
        t_entry = 0.0
        entries.append(0.0)
    else:
        mode = outside_mode(P, s0)
    segments = []
    stats = dict(nfev=0, njev=0, nlu=0, steps=0, solves=0)
    n_events = 0

    def account(res):
        stats["nfev"] += res.nfev
        stats["njev"] += res.njev
        stats["nlu"] += res.nlu
        stats["solves"] += 1

    n_flips = 0
    while t < t_end:
        opts = dict(method="Radau", rtol=rtol, atol=C.atol(atol))
        kinds, funs = _events(P, C, mode, t, t_entry, h, guard)
        f, jac = C.rhs(mode), C.jac(mode)
        res = solve_ivp(f, (t, t_end), y, jac=jac, events=funs, **opts)
        account(res)
        if res.status < 0:
            raise RuntimeError(f"reference: Radau failed at t = {res.t[-1]:.17g} in mode {mode}: {res.message}")
        ts, ys = res.t.copy(), res.y.copy()
        stats["steps"] += len(ts) - 1
        fired = [i for i, (kd, te) in enumerate(zip(kinds, res.t_events))
                 if len(te) and funs[i].terminal]
        kind = t_ev = None
        if res.status == 1 and fired:
            i = min(fired, key=lambda j: res.t_events[j][0])
            kind, t_ev = kinds[i], float(res.t_events[i][0])
        # A graze inside one step: an extremum of s beyond the surface before the
        # terminal event (or the end) means a crossing pair the step endpoints missed.
        ix = [i for i, kd in enumerate(kinds) if kd in ("s_min", "s_max")][0]
        graze = _first_graze(C, mode, h, f, jac, ts, ys, res.t_events[ix], t_ev, opts, account)
        if graze is not None:
            kind, t_ev, y_ev, jstep = graze
            ts, ys = np.append(ts[:jstep + 1], t_ev), np.hstack([ys[:, :jstep + 1], y_ev[:, None]])
            stats["grazes"] = stats.get("grazes", 0) + 1
        elif kind is not None:
            # State at the event from the accurate start of the last step, not the interpolant.
            if len(ts) >= 2 and t_ev > ts[-2]:
                t_ev, y_ev = _refine_event(C, kind, h, f, jac, ts[-2], ys[:, -2], t_ev, opts, account)
            else:
                y_ev = ys[:, -1].copy()
            ts[-1], ys[:, -1] = t_ev, y_ev
        if kind is None:
            segments.append(Segment(t, float(ts[-1]), mode, ts, ys, C))
            t, y = float(ts[-1]), ys[:, -1].copy()
            break
        segments.append(Segment(t, t_ev, mode, ts, ys, C))
        if kind == "flip":
            C, y = C.flipped(t_ev, y_ev)
            t = t_ev
            n_flips += 1
            continue
        n_events += 1
        if n_events > max_events:
            raise TooManyEvents(
                f"reference: more than {max_events} events by t = {t_ev:.6g} s "
                f"(adaptor {P.adaptor!r}, last event {kind!r}); the solution chatters along "
                f"|e| = lam. Shorten t_end, raise max_events or use hysteresis > 0.")
        s_ev = C.s(t_ev, y_ev)
        if kind == "entry":
            mode, t_entry = HOLD, t_ev
            entries.append(t_ev)
        elif kind == "exit":
            mode = outside_mode(P, s_ev)
            exits.append(t_ev)
        elif kind == "dwell":
            mode = DECAY
            decay_starts.append(t_ev)
        elif kind == "exponent":
            mode = GROW_SQ if mode == GROW_SQRT else GROW_SQRT
            expo.append(t_ev)
        log.append((t_ev, kind, C.to_phys(t_ev, y_ev)))
        t, y = t_ev, y_ev

    stats["side_flips"] = n_flips
    if t_eval is None:
        t_eval = np.linspace(0.0, t_end, 401)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.size and (t_eval.min() < 0.0 or t_eval.max() > t_end * (1 + 1e-14)):
        raise ValueError("t_eval outside [0, t_end]")
    Y = np.empty((2 * nq + 1, t_eval.size))
    modes = [None] * t_eval.size
    starts = np.array([sg.t0 for sg in segments])
    for j, tq in enumerate(t_eval):
        # Segments are [t0, t1): a time on a switching instant gets the mode after it.
        si = int(np.searchsorted(starts, tq, side="right") - 1)
        si = max(si, 0)
        sg = segments[si]
        modes[j] = sg.mode
        Y[:, j] = sg.chart.to_phys(tq, _value_in_segment(P, sg, tq, rtol, atol, exact_eval, stats))

    e = np.empty(t_eval.size)
    u = np.empty(t_eval.size)
    for j, tq in enumerate(t_eval):
        u[j], _, e[j], _ = control(P, modes[j], tq, Y[0, j], Y[nq, j], Y[2 * nq, j])

    return ReferenceResult(
        t=t_eval, phi=Y[0], dphi=Y[nq], q=Y[:nq].T.copy(), dq=Y[nq:2 * nq].T.copy(), k=Y[2 * nq],
        e=e, u=u, mode=modes, plant=P.plant, coordinates=P.dynamics.coordinates,
        entries=np.array(entries), exits=np.array(exits), decay_starts=np.array(decay_starts),
        exponent_switches=np.array(expo), n_events=n_events, event_log=log,
        segments=segments if keep_segments else [], stats=stats)


def _first_graze(C, mode, h, f, jac, ts, ys, t_extrema, t_stop, opts, account):
    """First crossing hidden between two step points, or None.

    ``t_extrema`` are the times scipy found for the extrema of s (minima while
    outside, maxima while inside).  If s at one of them, before ``t_stop``, lies
    beyond the tube surface, the surface was crossed between the step point before
    it and the extremum: that root is found with brentq on the integrated solution
    (each evaluation integrates from the step point) and returned as
    (kind, t, state, index of the step point)."""
    if mode in OUTSIDE:
        kind, offset, beyond = "entry", 0.0, (lambda g: g < 0.0)
    else:
        kind, offset, beyond = "exit", h, (lambda g: g > 0.0)
    for tx in t_extrema:
        tx = float(tx)
        if t_stop is not None and tx >= t_stop:
            break
        j = int(np.searchsorted(ts, tx, side="right") - 1)
        j = min(max(j, 0), len(ts) - 2)
        ta, ya = float(ts[j]), ys[:, j]
        if tx <= ta:
            continue

        def state_at(t):
            if t <= ta:
                return np.array(ya, dtype=float)
            r = solve_ivp(f, (ta, t), ya, jac=jac, first_step=t - ta, **opts)
            account(r)
            return r.y[:, -1].copy()

        def g_at(t):
            return C.s(t, state_at(t)) - offset

        gx = g_at(tx)
        if not beyond(gx):
            continue
        ga = C.s(ta, ya) - offset
        if beyond(ga) or ga == 0.0:
            continue  # crossing at a step point: scipy's own detection handles it
        tr = brentq(g_at, ta, tx, xtol=1e-16, rtol=4 * np.finfo(float).eps, maxiter=200)
        return kind, tr, state_at(tr), j
    return None


def _refine_event(C, kind, h, f, jac, ta, ya, t_ev, opts, account):
    """Event time and state with step-point accuracy.

    scipy locates the root on the dense output; the state there, integrated from the
    start ``ta`` of the last step, differs from the interpolant by the interpolation
    error, so the switching function is not exactly zero at it.  For the tube events
    (g = |e| - lam - offset) a few Newton iterations on t -> g(t, Phi(ta -> t)) with the
    exact time derivative dg/dt = sign(e) de move the time to the root of the
    integrated solution.  The dwell event depends on t alone and needs no refinement."""
    def state_at(t):
        if t <= ta:
            return np.array(ya, dtype=float)
        r = solve_ivp(f, (ta, t), ya, jac=jac, first_step=t - ta, **opts)
        account(r)
        return r.y[:, -1].copy()

    y = state_at(t_ev)
    if kind == "dwell":
        return t_ev, y
    if kind == "flip":   # a change of coordinates: its time need not be exact
        return t_ev, y
    offset = {"entry": 0.0, "exit": h, "exponent": C.P.dual_switch}[kind]
    for _ in range(6):
        g = C.s(t_ev, y) - offset
        dg = C.ds(t_ev, y)
        if dg == 0.0:
            break
        dt = -g / dg
        if abs(dt) > 0.1 * (t_ev - ta):
            break  # not a small correction: keep scipy's root (near-tangential crossing)
        t_new = t_ev + dt
        if not (ta < t_new):
            break
        if t_new == t_ev:
            break
        t_ev, y = t_new, state_at(t_new)
        if abs(dt) <= 4e-16 * max(1.0, abs(t_ev)):
            break
    return t_ev, y


def _value_in_segment(P, sg, tq, rtol, atol, exact, stats):
    opts = dict(method="Radau", rtol=rtol, atol=sg.chart.atol(atol))
    ts, ys = sg.ts, sg.ys
    j = int(np.searchsorted(ts, tq, side="right") - 1)
    j = min(max(j, 0), len(ts) - 1)
    if ts[j] == tq:
        return ys[:, j]
    if j == len(ts) - 1:  # at most roundoff beyond the end
        return ys[:, j]
    f, jac = sg.chart.rhs(sg.mode), sg.chart.jac(sg.mode)
    if exact:
        r = solve_ivp(f, (ts[j], tq), ys[:, j], jac=jac, first_step=tq - ts[j], **opts)
        stats["nfev"] += r.nfev
        return r.y[:, -1]
    # Cheaper: dense output of the single step [ts[j], ts[j+1]].
    r = solve_ivp(f, (ts[j], ts[j + 1]), ys[:, j], jac=jac, first_step=ts[j + 1] - ts[j],
                  dense_output=True, **opts)
    return r.sol(tq)
