"""generated/ is what model/ + codegen/ produce, deterministically, and it encodes the
closed loop of the hand-written eq. (1) with the lambda-tracker (7)."""
from __future__ import annotations

import filecmp
from pathlib import Path

import numpy as np
import pytest

from handwritten import eq1_acceleration
from vibrissa.codegen import closed_loop, emit
from vibrissa.model import parameters as P
from vibrissa.noise import Noise
from vibrissa.scenario import Scenario

REPO = Path(__file__).resolve().parents[1]


def test_generated_matches_model(tmp_path):
    """`make check-generated` as a test: model/ and generated/ never drift."""
    assert emit.differences(REPO / "generated") == []


def test_generation_is_byte_identical_on_rerun(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    emit.generate(a)
    emit.generate(b)
    for plant in emit.SHIPPED_PLANTS:
        folder = emit.plant_folder(plant)
        match, mismatch, errors = filecmp.cmpfiles(a / folder, b / folder, emit.FILES, shallow=False)
        assert sorted(match) == sorted(emit.FILES) and not mismatch and not errors, plant


def test_headers_name_generator_and_input_hash():
    digest = emit.input_hash()
    for plant in emit.SHIPPED_PLANTS:
        for name in emit.FILES:
            head = (REPO / "generated" / emit.plant_folder(plant) / name).read_text().splitlines()[:3]
            assert "vibrissa.codegen" in head[0]
            assert digest in head[1]


def _closed_loop_by_hand(mode, t, x, s: Scenario):
    """The closed loop from the hand-written eq. (1) and (7), in numpy."""
    phi, dphi, k = x
    F = s.F_amp * np.cos(s.F_omega * t) + s.gust_amp * np.exp(-((t - s.gust_time) / s.gust_width) ** 2)
    w = 2 * np.pi * s.ref_freq
    n, dn, _ = Noise.evaluate(s.noise, t)
    e = phi - s.ref_amp * np.sin(w * t) + n
    de = dphi - s.ref_amp * w * np.cos(w * t) + dn
    dist = abs(e) - s.lam
    kdot = {"grow_sq": s.gamma * dist**2, "grow_sqrt": s.gamma * np.sqrt(max(dist, 0.0)),
            "hold": 0.0, "decay": -s.sigma * k, "slide": s.gamma * np.sqrt(max(dist, 0.0))}[mode]
    u = -(k * e + s.kappa * (kdot * e + k * de))
    phidd = eq1_acceleration(phi, dphi, F, u, s.m, s.c, s.d, s.L, s.a, s.g)
    return np.array([dphi, phidd, kdot]), e, u


@pytest.mark.parametrize("noisy", [False, True])
def test_generated_functions_equal_hand_written_closed_loop(noisy):
    funcs = {f.name(): f for f in closed_loop.functions()}
    rng = np.random.default_rng(7)
    time_fn = funcs["vib_casadi_time" + ("" if noisy else "_clean")]
    for trial in range(200):
        s = Scenario.paper(["passive", "exploratory", "foveal"][trial % 3],
                           m=rng.uniform(1e-3, 1e-2), c=rng.uniform(0, 10), d=rng.uniform(0, 1),
                           L=rng.uniform(0.01, 0.1), a=rng.uniform(1e-3, 1e-2), gamma=rng.uniform(1, 100),
                           sigma=rng.uniform(0.05, 1), kappa=rng.uniform(0.5, 2),
                           noise=Noise.smooth(0.05, (5.0, 50.0), 3, trial) if noisy else ())
        p = s.to_vector()
        t = rng.uniform(0, 40)
        x = np.array([rng.uniform(-1, 1), rng.uniform(-10, 10), rng.uniform(0, 500)])
        T = time_fn(t, p)
        for mode in P.MODES:
            xdot_ref, e_ref, u_ref = _closed_loop_by_hand(mode, t, x, s)
            xdot = np.array(funcs[f"vib_casadi_rhs_physical_{mode}"](T, x, p, 1.0)).ravel()
            y = np.array(funcs[f"vib_casadi_out_{mode}"](T, x, p)).ravel()
            np.testing.assert_allclose(xdot, xdot_ref, rtol=1e-11, atol=1e-9)
            np.testing.assert_allclose(y, [e_ref, u_ref], rtol=1e-11, atol=1e-12)


def _tube_state_by_hand(t, x, s: Scenario, sigma):
    """(s, s', k) of a physical state, s = sigma e - lam, and the second derivatives of
    the reference and the noise (by hand)."""
    w = 2 * np.pi * s.ref_freq
    n, dn, ddn = Noise.evaluate(s.noise, t)
    e = x[0] - s.ref_amp * np.sin(w * t) + n
    de = x[1] - s.ref_amp * w * np.cos(w * t) + dn
    ddy_ref = -s.ref_amp * w * w * np.sin(w * t)
    return np.array([sigma * e - s.lam, sigma * de, x[2]]), ddy_ref, ddn


@pytest.mark.parametrize("noisy", [False, True])
def test_tube_chart_equals_the_hand_written_closed_loop_in_tube_coordinates(noisy):
    """In the tube chart x = (s, s', k): the maps to and from the physical state invert
    each other, the switching function g_tube is s itself on the chart's side, and the
    rates are (s', sigma (phi'' - y_ref'' + n''), k') of the hand-written closed loop."""
    funcs = {f.name(): f for f in closed_loop.functions()}
    rng = np.random.default_rng(11)
    time_fn = funcs["vib_casadi_time" + ("" if noisy else "_clean")]
    for trial in range(100):
        s = Scenario.paper(["passive", "exploratory", "foveal"][trial % 3], gamma=rng.uniform(1, 100),
                           noise=Noise.smooth(0.05, (5.0, 50.0), 3, trial) if noisy else ())
        p = s.to_vector()
        t = rng.uniform(0, 40)
        xp = np.array([rng.uniform(-1, 1), rng.uniform(-10, 10), rng.uniform(0, 500)])
        T = time_fn(t, p)
        for sigma in (1.0, -1.0):
            xt_ref, ddy_ref, ddn = _tube_state_by_hand(t, xp, s, sigma)
            xt = np.array(funcs["vib_casadi_chart_tube"](T, xp, p, sigma)).ravel()
            np.testing.assert_allclose(xt, xt_ref, rtol=1e-12, atol=1e-12)
            back = np.array(funcs["vib_casadi_phys_tube"](T, xt, p, sigma)).ravel()
            np.testing.assert_allclose(back, xp, rtol=1e-12, atol=1e-12)
            g = np.array(funcs["vib_casadi_switch_tube"](t, T, xt, p, [0.0], sigma)).ravel()
            if s.lam + xt[0] >= 0:
                assert g[0] == xt[0]
            for mode in P.MODES:
                # the hand-written loop at the physical point, with the law at the chart's s
                xdot_ref, _, _ = _closed_loop_by_hand(mode, t, xp, s)
                want = [xt[1], sigma * (xdot_ref[1] - ddy_ref + ddn), xdot_ref[2]]
                got = np.array(funcs[f"vib_casadi_rhs_tube_{mode}"](T, xt, p, sigma)).ravel()
                np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9 * max(1.0, abs(want[1])))


def test_jacobian_matches_finite_differences():
    funcs = {f.name(): f for f in closed_loop.functions()}
    s = Scenario.paper("exploratory", noise=Noise.smooth(0.05, (5.0, 50.0), 2, 1))
    p = s.to_vector()
    x = np.array([0.7, 3.0, 120.0])  # outside the tube: |e| - lam > 0 for grow_sqrt
    T = funcs["vib_casadi_time"](0.3, p)
    charts = {"physical": (x, 1.0), "tube": (np.array(funcs["vib_casadi_chart_tube"](T, x, p, -1.0)).ravel(), -1.0)}
    for chart, (xc, sigma) in charts.items():
        for mode in P.MODES:
            J = np.array(funcs[f"vib_casadi_jac_{chart}_{mode}"](T, xc, p, sigma))
            f = funcs[f"vib_casadi_rhs_{chart}_{mode}"]
            fd = np.empty((3, 3))
            for j in range(3):
                dx = np.zeros(3)
                dx[j] = 1e-6 * max(1.0, abs(xc[j]))
                fd[:, j] = (np.array(f(T, xc + dx, p, sigma)).ravel()
                            - np.array(f(T, xc - dx, p, sigma)).ravel()) / (2 * dx[j])
            np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
