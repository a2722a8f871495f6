"""The elastic two-segment vibrissa: the generated closed loop (vibrissa.simulate,
plant "elastic:2") against the independent scipy reference on the hand-written double
pendulum with springs (tests/reference.py, tests/handwritten.py), in the three adaptors.

Compared as in tests/test_agreement.py (errors relative to each signal's scale, event
counts equal, event times close), plus the bending joint theta1 and its rate."""
from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import vibrissa
from vibrissa import Scenario, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as R  # noqa: E402
from test_agreement import assert_agrees, deviations  # noqa: E402

# (mode, adaptor, horizon s, changes): decay with a short dwell so that decays start;
# the dual adaptor's bounce sequence at the onset of sliding is expensive in scipy.
CASES = [
    ("exploratory", "monotone", 1.0, {}),
    ("foveal", "decay", 0.5, {"t_d": 0.02}),
    ("exploratory", "dual", 0.03, {}),
]


def as_reference_input(sc: Scenario) -> SimpleNamespace:
    """The scenario's fields with the plant's parameters written out (the reference
    takes no defaults from the model)."""
    d = {f: getattr(sc, f) for f in sc.to_dict()}
    d["plant_params"] = {"k_bend": sc.k_bend, "d_bend": sc.d_bend}
    return SimpleNamespace(**d)


_REFERENCES: dict = {}


def reference(sc: Scenario, t: np.ndarray, rtol: float, atol: float, h: float):
    """The scipy reference of ``sc`` on ``t``, computed once per test session."""
    key = (sc.to_json(), t.tobytes(), rtol, atol, h)
    if key not in _REFERENCES:
        _REFERENCES[key] = R.simulate_reference(as_reference_input(sc), t, rtol=rtol, atol=atol,
                                                hysteresis=h, max_events=20000)
    return _REFERENCES[key]


@pytest.mark.parametrize("mode, adaptor, T, changes", CASES)
def test_elastic_two_link_agrees_with_the_reference(mode, adaptor, T, changes):
    h = 0.0 if adaptor != "dual" else vibrissa.SolverOptions().hysteresis
    sc = Scenario.paper(mode, adaptor, plant="elastic:2", t_end=T, **changes)
    t = np.linspace(0.0, T, 201)
    # the monotone case shares the tighter reference of test_elastic_error_shrinks_with_rtol
    ref = reference(sc, t, *((1e-12, 1e-15) if adaptor == "monotone" else
                             (1e-11, 1e-14) if adaptor != "dual" else (1e-10, 1e-13)), h)
    tr = simulate(sc, t, rtol=1e-9, atol=1e-12, hysteresis=h)
    dev = deviations(tr, ref, as_reference_input(sc))
    assert_agrees(dev, 1e-6, 1e-6, f"elastic:2 {mode} {adaptor}")
    for name, scale in (("q", 1.0), ("dq", 1.0)):
        a, b = getattr(tr, name)[:, 1], getattr(ref, name)[:, 1]
        assert np.abs(a - b).max() <= 1e-6 * max(np.abs(b).max(), 1e-12), name
    assert sum(dev["n_" + e][0] for e in ("entries", "exits", "decay_starts")) > 0


def test_elastic_error_shrinks_with_rtol():
    """The extension's error against the reference falls with rtol (monotone,
    exploratory, 1 s): no plateau between rtol 1e-6 and 1e-10."""
    sc = Scenario.paper("exploratory", "monotone", plant="elastic:2", t_end=1.0)
    t = np.linspace(0.0, 1.0, 201)
    ref = reference(sc, t, 1e-12, 1e-15, 0.0)
    errs = []
    for rtol in (1e-6, 1e-8, 1e-10):
        tr = simulate(sc, t, rtol=rtol, atol=rtol * 1e-3, hysteresis=0.0)
        errs.append(max(np.abs(tr.k - ref.k).max() / np.abs(ref.k).max(),
                        np.abs(tr.phi - ref.phi).max() / np.abs(ref.phi).max()))
    assert errs[0] > 10 * errs[1] > 100 * errs[2], errs
