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
    match, mismatch, errors = filecmp.cmpfiles(a, b, emit.FILES, shallow=False)
    assert sorted(match) == sorted(emit.FILES) and not mismatch and not errors


def test_headers_name_generator_and_input_hash():
    digest = emit.input_hash()
    for name in emit.FILES:
        head = (REPO / "generated" / name).read_text().splitlines()[:3]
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
            "hold": 0.0, "decay": -s.sigma * k}[mode]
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
            xdot = np.array(funcs[f"vib_casadi_rhs_{mode}"](T, x, p)).ravel()
            y = np.array(funcs[f"vib_casadi_out_{mode}"](T, x, p)).ravel()
            np.testing.assert_allclose(xdot, xdot_ref, rtol=1e-11, atol=1e-9)
            np.testing.assert_allclose(y, [e_ref, u_ref], rtol=1e-11, atol=1e-12)


def test_jacobian_matches_finite_differences():
    funcs = {f.name(): f for f in closed_loop.functions()}
    s = Scenario.paper("exploratory", noise=Noise.smooth(0.05, (5.0, 50.0), 2, 1))
    p = s.to_vector()
    x = np.array([0.7, 3.0, 120.0])  # outside the tube: |e| - lam > 0 for grow_sqrt
    T = funcs["vib_casadi_time"](0.3, p)
    for mode in P.MODES:
        J = np.array(funcs[f"vib_casadi_jac_{mode}"](T, x, p))
        f = funcs[f"vib_casadi_rhs_{mode}"]
        fd = np.empty((3, 3))
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = 1e-6 * max(1.0, abs(x[j]))
            fd[:, j] = (np.array(f(T, x + dx, p)).ravel() - np.array(f(T, x - dx, p)).ravel()) / (2 * dx[j])
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
