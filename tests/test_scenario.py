"""Scenario: paper defaults, modes, validation messages, JSON round trip, vector layout."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vibrissa.model import parameters as P
from vibrissa.noise import Noise
from vibrissa.scenario import PAPER_MODES, Scenario


def test_defaults_are_the_papers_numbers():
    s = Scenario()
    assert (s.m, s.c, s.d, s.L, s.a, s.g) == (0.003, 5.7, 0.2, 0.04, 0.004, 9.81)
    assert (s.lam, s.gamma, s.k0, s.kappa, s.sigma, s.t_d) == (0.2, 50.0, 0.0, 1.0, 0.2, 1.0)
    assert math.isclose(s.a, s.L / 10)
    assert math.isclose(s.J0, s.m * s.L**2 / 3)


@pytest.mark.parametrize("mode,amp,freq", [("passive", 0.0, 0.0), ("exploratory", 0.8, 5.0),
                                           ("foveal", 0.2, 25.0)])
def test_paper_modes(mode, amp, freq):
    s = Scenario.paper(mode, adaptor="dual")
    assert (s.ref_amp, s.ref_freq, s.adaptor, s.mode) == (amp, freq, "dual", mode)


def test_unknown_mode_and_adaptor_are_refused_by_name():
    with pytest.raises(ValueError, match="mode must be one of"):
        Scenario.paper("sleepy")
    with pytest.raises(ValueError, match="Scenario.adaptor must be one of"):
        Scenario(adaptor="fast")


@pytest.mark.parametrize("name", ["m", "L", "a", "lam", "gamma", "sigma", "t_d", "kappa", "t_end"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_fields_are_refused(name, value):
    with pytest.raises(ValueError, match=rf"Scenario\.{name} must be > 0"):
        Scenario(**{name: value})


@pytest.mark.parametrize("name", ["c", "d"])
def test_negative_spring_or_damper_is_refused(name):
    with pytest.raises(ValueError, match=rf"Scenario\.{name} must be >= 0"):
        Scenario(**{name: -0.1})
    Scenario(**{name: 0.0})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused(value):
    with pytest.raises(ValueError, match=r"Scenario\.gamma must be finite"):
        Scenario(gamma=value)


def test_non_numbers_are_refused():
    with pytest.raises(ValueError, match=r"Scenario\.m must be a real number"):
        Scenario(m="3 g")
    with pytest.raises(ValueError, match=r"Scenario\.k0 must be a real number"):
        Scenario(k0=True)


def test_noise_over_the_bound_is_refused_unless_asked_for():
    loud = ((0.15, 10.0, 0.0), (0.1, 3.0, 1.0))
    with pytest.raises(ValueError, match=r"bound \(8\).*0\.25.*< lam = 0\.2"):
        Scenario(noise=loud)
    s = Scenario(noise=loud, allow_noise_over_bound=True)
    assert s.noise_bound == pytest.approx(0.25)


def test_noise_components_are_checked():
    with pytest.raises(ValueError, match=r"noise\[0\] must be a triple"):
        Scenario(noise=((0.01, 2.0),))
    with pytest.raises(ValueError, match=r"noise\[1\]: omega must be >= 0"):
        Scenario(noise=((0.01, 2.0, 0.0), (0.01, -2.0, 0.0)))
    with pytest.raises(ValueError, match=r"noise\[0\] must be finite"):
        Scenario(noise=((math.nan, 2.0, 0.0),))
    with pytest.raises(ValueError, match="at most"):
        Scenario(noise=((1e-4, 1.0, 0.0),) * (P.NOISE_MAX + 1))


def test_replace_validates_and_refuses_unknown_fields():
    s = Scenario.paper("foveal")
    assert s.replace(gamma=10.0).gamma == 10.0
    with pytest.raises(ValueError, match=r"Scenario.sigma must be > 0"):
        s.replace(sigma=0.0)
    with pytest.raises(ValueError, match="no field 'gama'"):
        s.replace(gama=1.0)


def test_json_round_trip_with_noise():
    s = Scenario.paper("exploratory", adaptor="decay", noise=Noise.smooth(0.05, (10, 100), 4, seed=3))
    text = s.to_json()
    assert Scenario.from_json(text) == s
    assert json.loads(text)["adaptor"] == "decay"
    with pytest.raises(ValueError, match="no field 'colour'"):
        Scenario.from_dict({**s.to_dict(), "colour": "red"})


def test_parameter_vector_layout():
    noise = ((0.01, 2.0, 0.5), (0.02, 3.0, 1.5))
    s = Scenario.paper("foveal", noise=noise)
    p = s.to_vector()
    assert p.shape == (P.NP,) and p.dtype == np.float64
    for name in P.SCALAR_NAMES:
        assert p[P.INDEX[name]] == getattr(s, name)
    assert list(p[P.NOISE_AMP:P.NOISE_AMP + 3]) == [0.01, 0.02, 0.0]
    assert list(p[P.NOISE_OMEGA:P.NOISE_OMEGA + 2]) == [2.0, 3.0]
    assert list(p[P.NOISE_PHASE:P.NOISE_PHASE + 2]) == [0.5, 1.5]
    assert set(PAPER_MODES) == {"passive", "exploratory", "foveal"}


def test_deeply_nested_json_and_non_string_parameter_names_are_value_errors():
    with pytest.raises(ValueError, match="nested too deeply"):
        Scenario.from_json("[" * 100000 + "]" * 100000)
    for bad in ([[[1], 2]], {(1,): 2.0}, [[3, 0.1]]):
        with pytest.raises(ValueError, match=r"Scenario.plant_params: parameter names must be strings"):
            Scenario(plant="elastic:2", plant_params=bad)
    with pytest.raises(ValueError, match=r"parameter names must be strings"):
        Scenario.from_json('{"plant": "elastic:2", "plant_params": [[[1], 2]]}')
