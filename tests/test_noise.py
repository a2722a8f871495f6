"""Smooth output noise: seeded, bounded as asked, class-R bounds hold on a fine grid."""
from __future__ import annotations

import numpy as np
import pytest

from vibrissa.noise import Noise


def test_seeded_and_reproducible():
    assert Noise.smooth(0.05, (10, 100), 5, seed=42) == Noise.smooth(0.05, (10, 100), 5, seed=42)
    assert Noise.smooth(0.05, (10, 100), 5, seed=42) != Noise.smooth(0.05, (10, 100), 5, seed=43)


def test_amplitudes_sum_to_the_bound_and_frequencies_in_band():
    comps = Noise.smooth(0.07, (10.0, 100.0), 6, seed=1)
    assert sum(a for a, _, _ in comps) == pytest.approx(0.07, rel=1e-14)
    assert all(10.0 <= w <= 100.0 and 0 <= ph < 2 * np.pi and a > 0 for a, w, ph in comps)


def test_closed_form_bounds_hold_and_derivatives_are_consistent():
    comps = Noise.smooth(0.05, (5.0, 50.0), 4, seed=9)
    t = np.linspace(0, 20, 400001)
    n, dn, ddn = Noise.evaluate(comps, t)
    bn, bdn, bddn = Noise.bounds(comps)
    assert np.abs(n).max() <= bn and np.abs(dn).max() <= bdn and np.abs(ddn).max() <= bddn
    # derivatives agree with central differences of the signal itself
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(n, h)[1:-1], dn[1:-1], atol=1e-4 * bdn)
    np.testing.assert_allclose(np.gradient(dn, h)[1:-1], ddn[1:-1], atol=1e-4 * bddn)


@pytest.mark.parametrize("kwargs,match", [
    (dict(bound=0.05, band=(10, 1), count=3, seed=0), "band"),
    (dict(bound=-0.05, band=(1, 10), count=3, seed=0), "bound"),
    (dict(bound=0.05, band=(1, 10), count=0, seed=0), "count"),
    (dict(bound=float("nan"), band=(1, 10), count=2, seed=0), "bound"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Noise.smooth(**kwargs)


def test_noise_exactly_at_the_bound_is_refused():
    """Bound (8) is strict: sum |a_i| < lam."""
    from vibrissa.scenario import Scenario

    with pytest.raises(ValueError, match=r"bound \(8\)"):
        Scenario(lam=0.2, noise=((0.2, 1.0, 0.0),))
    assert Scenario(lam=0.2, noise=((0.19, 1.0, 0.0),)).noise == ((0.19, 1.0, 0.0),)
