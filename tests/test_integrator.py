"""The Radau IIA core of the extension on built-in stiff problems, against scipy and
exact solutions."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vibrissa import _core


def tol_int(rtol):
    """The tolerance the order-3 error estimate is held to (csrc/radau5.c takes rtol
    literally, as scipy's Radau does): the dense output (order 3) and stiff components
    subject to order reduction carry errors of the size of this tolerance."""
    return rtol


def run(name, y0, t_end, t_eval=None, rtol=1e-6, atol=1e-9, mu=0.0, max_steps=1_000_000):
    r = _core.test_problem(name, np.asarray(y0, dtype=float), float(t_end),
                           None if t_eval is None else np.asarray(t_eval, dtype=float),
                           rtol, atol, mu, max_steps)
    n = len(y0)
    y = np.frombuffer(r["y"]).reshape(-1, n)
    t = np.frombuffer(r["t"]) if r["t"] is not None else np.asarray(t_eval, dtype=float)
    return r, t, y


# ----------------------------------------------------------------------------- Van der Pol
MU = 1e3
VDP_T = np.linspace(0.0, 2000.0, 41)  # one relaxation jump near t ~ 800, slow arcs elsewhere


@pytest.fixture(scope="module")
def vdp_reference():
    def f(t, y):
        return [y[1], MU * (1 - y[0] ** 2) * y[1] - y[0]]

    def jac(t, y):
        return [[0.0, 1.0], [-2 * MU * y[0] * y[1] - 1.0, MU * (1 - y[0] ** 2)]]

    ref = solve_ivp(f, (0.0, VDP_T[-1]), [2.0, 0.0], method="Radau", rtol=1e-12, atol=1e-12,
                    t_eval=VDP_T, jac=jac)
    assert ref.success
    return ref.y.T


@pytest.mark.parametrize("rtol", [1e-5, 1e-7, 1e-9])
def test_vdp_matches_scipy_radau(vdp_reference, rtol):
    r, _, y = run("vdp", [2.0, 0.0], VDP_T[-1], VDP_T, rtol=rtol, atol=rtol, mu=MU)
    assert r["status"] == 0
    err = np.abs(y[:, 0] - vdp_reference[:, 0]).max()
    # values between step points come from the dense output, whose error is of the size
    # of the estimate's tolerance; the relaxation jump amplifies it a little
    assert err < 20 * tol_int(rtol), err


def test_vdp_error_shrinks_with_rtol(vdp_reference):
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        _, _, y = run("vdp", [2.0, 0.0], VDP_T[-1], VDP_T, rtol=rtol, atol=rtol, mu=MU)
        errs.append(np.abs(y[:, 0] - vdp_reference[:, 0]).max())
    # four decades of rtol: the dense-output error falls at least two decades
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < errs[0] * 10 ** -2


def test_vdp_is_cheap_for_a_stiff_problem():
    r, t, _ = run("vdp", [2.0, 0.0], 3000.0, None, rtol=1e-6, atol=1e-6, mu=MU)
    st = r["stats"]
    assert r["status"] == 0 and t[-1] == 3000.0
    # an explicit method would need ~ mu * t_end steps; an L-stable one a few thousand
    assert st["accepted"] < 5000
    assert st["nfev"] > st["accepted"] and st["njev"] >= 1 and st["nlu"] >= 1


# ----------------------------------------------------------------------------- Robertson
def test_robertson_matches_scipy():
    t_eval = np.array([0.0, 1e-4, 1e-2, 1.0, 10.0, 1e2, 1e3, 1e4, 1e5, 4e5])

    def f(t, y):
        return [-0.04 * y[0] + 1e4 * y[1] * y[2],
                0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2,
                3e7 * y[1] ** 2]

    ref = solve_ivp(f, (0.0, 4e5), [1.0, 0.0, 0.0], method="Radau", rtol=1e-12, atol=1e-20,
                    t_eval=t_eval)
    assert ref.success
    for rtol in (1e-6, 1e-8):
        r, _, y = run("robertson", [1.0, 0.0, 0.0], 4e5, t_eval, rtol=rtol, atol=1e-14)
        assert r["status"] == 0
        rel = np.abs(y - ref.y.T) / (np.abs(ref.y.T) + 1e-14 / rtol)
        assert rel.max() < 20 * rtol, rel.max()
        # mass conservation, exact for any Runge-Kutta method up to round-off
        assert np.abs(y.sum(axis=1) - 1.0).max() < 1e-12


# ----------------------------------------------------------------------------- Prothero-Robinson
@pytest.mark.parametrize("lam", [-1.0, -1e6])
def test_prothero_robinson_global_error_tracks_rtol(lam):
    """y' = lam (y - sin t) + cos t, y = sin t exactly: step-point errors fall with rtol at
    a sensible rate (close to proportional), non-stiff and very stiff."""
    # for the stiff case, loose tolerances all give the same few steps (the error of
    # the stiff solution does not limit them), so its sequence starts at 1e-8
    rtols = np.array([1e-4, 1e-6, 1e-8, 1e-10]) if lam == -1.0 else 10.0 ** -np.arange(8.0, 13.0)
    errs = []
    for rtol in rtols:
        r, t, y = run("prothero", [0.0], 10.0, None, rtol=rtol, atol=rtol, mu=lam)
        assert r["status"] == 0 and t[-1] == 10.0
        errs.append(np.abs(y[:, 0] - np.sin(t)).max())
    errs = np.array(errs)
    slope = np.polyfit(np.log10(rtols), np.log10(np.maximum(errs, 1e-16)), 1)[0]
    if lam == -1.0:
        # non-stiff: tolerance proportionality at step points
        assert np.all(errs < 10 * rtols), errs
        assert 0.7 < slope < 1.3, slope
    else:
        # very stiff: order reduction (stage order 3) makes the error as large as the
        # estimate's tolerance
        assert np.all(errs < 10 * tol_int(rtols)), errs
        assert np.all(np.diff(errs) <= 0.0), errs
        assert 0.3 < slope < 1.0, slope


def test_prothero_dense_output_is_the_collocation_polynomial():
    """Dense values between step points have the collocation polynomial's order: they
    converge, at a lower rate than the step points, to sin t."""
    t_eval = np.linspace(0.0, 10.0, 1001)
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        _, _, y = run("prothero", [0.0], 10.0, t_eval, rtol=rtol, atol=rtol, mu=-1.0)
        errs.append(np.abs(y[:, 0] - np.sin(t_eval)).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6


# ----------------------------------------------------------------------------- event redo
def test_redo_fallback_interpolates_the_accepted_step():
    """r5_redo recomputes the accepted step to an event time; when a later redo of the
    same step fails (here f fails inside the window that the second redo's middle stage,
    at 0.645 * 0.95 = 0.613 of the step, meets), the state comes from the accepted
    step's own dense output, not from the first redo's shorter polynomial extrapolated."""
    mu, h = -10.0, 0.05
    r = _core.test_redo(mu, h, [0.9, 0.95], 0.60, 0.63, 1)
    assert r["status"] == 0
    assert r["recomputed"] == [True, False]
    assert r["y"][1] == r["dense"][1]
    t = r["t_step"] * np.array([0.9, 0.95])
    # the recomputed state is the method's (order 5), closer to sin t than the dense output
    assert abs(r["y"][0] - np.sin(t[0])) < abs(r["dense"][0] - np.sin(t[0]))


# ----------------------------------------------------------------------------- limits, errors
def test_max_steps_stops_with_status():
    r, t, _ = run("vdp", [2.0, 0.0], 3000.0, None, rtol=1e-6, atol=1e-6, mu=MU, max_steps=50)
    assert r["status"] == 2  # R5_MAX_STEPS
    assert r["t_stop"] < 3000.0 and r["t_stop"] == t[-1]


@pytest.mark.parametrize("kwargs, match", [
    (dict(rtol=0.0), "rtol"),
    (dict(rtol=-1e-6), "rtol"),
    (dict(atol=float("nan")), "atol"),
    (dict(atol=0.0), "atol"),
    (dict(t_end=-1.0), "t_end"),
    (dict(max_steps=0), "max_steps"),
    (dict(t0=1.0), "t0 must be finite and below t_end"),
])
def test_test_problem_argument_errors(kwargs, match):
    args = dict(name="vdp", y0=np.array([2.0, 0.0]), t_end=1.0, t_eval=None, rtol=1e-6,
                atol=1e-6, mu=10.0, max_steps=1000)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        _core.test_problem(**args)


def test_test_problem_buffer_errors():
    base = dict(name="vdp", t_end=1.0, t_eval=None, rtol=1e-6, atol=1e-6, mu=10.0, max_steps=100)
    with pytest.raises(ValueError, match=r"y0 must have shape \(2,\)"):
        _core.test_problem(y0=np.zeros(3), **base)
    with pytest.raises(TypeError, match="y0 must have dtype float64"):
        _core.test_problem(y0=np.zeros(2, dtype=np.float32), **base)
    with pytest.raises(ValueError, match="y0 must be finite"):
        _core.test_problem(y0=np.array([np.nan, 0.0]), **base)
    with pytest.raises(ValueError, match="name must be"):
        _core.test_problem(y0=np.zeros(2), **{**base, "name": "lorenz"})
    with pytest.raises(ValueError, match="t_eval must be sorted"):
        _core.test_problem(y0=np.zeros(2), **{**base, "t_eval": np.array([0.5, 0.1])})
    with pytest.raises(ValueError, match="t_eval must lie in"):
        _core.test_problem(y0=np.zeros(2), **{**base, "t_eval": np.array([0.5, 2.0])})


# ----------------------------------------------------------------------------- the step floor
# y1' = -1, y2' = mu sqrt(max(y1, 0)) from y1 = TAU: y1 reaches 0 at speed after TAU s, and
# y2 = (2/3) mu (TAU^1.5 - max(TAU - (t - t0), 0)^1.5) has an error ~ mu h^1.5 in a step
# of length h across that point, the square-root law's behaviour where s reaches 0.
TAU = 1e-6


def sqrt_crossing(t0, rtol):
    r = _core.test_problem("sqrt", np.array([TAU, 0.0]), t0 + 2 * TAU, None, rtol, 1e-30, 1.0,
                           10**6, t0=t0)
    y = np.frombuffer(r["y"]).reshape(-1, 2)
    exact = (2.0 / 3.0) * TAU**1.5
    return r, (y[-1, 1] - exact) / exact


@pytest.mark.parametrize("t0", [0.0, 1.0])
@pytest.mark.parametrize("rtol", [1e-9, 1e-11, 1e-13])
def test_square_root_crossing_meets_rtol_where_time_resolves_it(t0, rtol):
    r, rel = sqrt_crossing(t0, rtol)
    assert r["status"] == 0 and r["stats"]["floor_steps"] == 0
    assert abs(rel) < 10 * rtol


def test_square_root_crossing_at_the_time_resolution_floor():
    # at t ~ 1000 s the floor 16 eps t = 3.6e-12 s is too long to follow y1 to 0 at rtol
    # 1e-11: the crossing is taken in steps at the floor above the tolerance (counted),
    # where the runtime without them stopped; their error stays within R5_FLOOR_ERR
    r, rel = sqrt_crossing(1000.0, 1e-11)
    assert r["status"] == 0 and r["stats"]["floor_steps"] >= 1
    assert 1e-11 < abs(rel) < 100 * 1e-11   # 2.4e-10
    # at rtol 1e-13 a floor step would exceed the tolerance more than R5_FLOOR_ERR times:
    # the run stops at the crossing instead of returning an answer that far off
    r, _ = sqrt_crossing(1000.0, 1e-13)
    assert r["status"] == 1  # R5_STEP_TOO_SMALL
    assert abs(r["t_stop"] - (1000.0 + TAU)) < 1e-10


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8])
@pytest.mark.parametrize("mu, t_end", [(0.0, 20 * np.pi), (1.0, 20 * np.pi), (1e3, 2000.0)])
def test_steps_are_those_of_scipys_radau_on_the_same_problem(mu, t_end, rtol):
    """The step control costs what another implementation of the same method needs:
    accepted steps within 0.8-1.25 of scipy's Radau (order 5, the same error norm and a
    predictive controller) at equal tolerances, from the harmonic oscillator (mu = 0) to
    the stiff relaxation oscillator (measured: 0.89-1.04). A controller that stays
    accurate but takes many more (or fewer, less accurate) steps fails here."""
    r, _, _ = run("vdp", [2.0, 0.0], t_end, rtol=rtol, atol=rtol, mu=mu)
    assert r["status"] == 0

    def f(t, y):
        return [y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]]

    def jac(t, y):
        return [[0.0, 1.0], [-2 * mu * y[0] * y[1] - 1.0, mu * (1 - y[0] ** 2)]]

    ref = solve_ivp(f, (0.0, t_end), [2.0, 0.0], method="Radau", rtol=rtol, atol=rtol, jac=jac)
    assert ref.success
    ratio = r["stats"]["accepted"] / (len(ref.t) - 1)
    assert 0.8 <= ratio <= 1.25, ratio
