"""Output measurement noise n(t) = sum_i a_i sin(omega_i t + psi_i) (rad).

Finite sums of sinusoids are in the paper's class R (C^1 with absolutely continuous
derivative, bounded with bounded first and second derivatives), with
||n||_inf <= sum |a_i|, ||n'||_inf <= sum |a_i omega_i| and ||n''||_inf <= sum |a_i| omega_i^2
in closed form. Eq. (8) asks ||n||_inf < lambda; the project checks the bound sum |a_i|.
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike  # noqa: F401  (annotations)

from vibrissa.model.parameters import NOISE_MAX
from vibrissa.options import _unwrap, as_real, show

#: ((amplitude rad, omega rad/s, phase rad), ...)
NoiseComponents = tuple[tuple[float, float, float], ...]


def check_noise(components: Iterable[Sequence[float]], lam: float, *,
                allow_over_bound: bool = False, field_name: str = "noise") -> NoiseComponents:
    """Validate noise components: class R and the bound (8); return them as a tuple.

    Raises
    ------
    ValueError
        Naming the component and the rule it breaks: each component must be a finite
        triple with omega >= 0; at most ``NOISE_MAX`` components; and, unless
        ``allow_over_bound``, sum |a_i| < lam (eq. (8)).
    """
    if not _is_sequence(components):
        raise ValueError(f"{field_name} must be a sequence of (amplitude rad, omega rad/s, phase rad) "
                         f"triples, () for no noise, got {show(components)}")
    if isinstance(components, np.ndarray) and components.size == 0:
        components = ()
    if len(components) > NOISE_MAX:
        raise ValueError(f"{field_name} has {len(components)} components; at most {NOISE_MAX} are supported")
    out = []
    for i, comp in enumerate(components):
        triple = f"{field_name}[{i}] must be a triple (amplitude rad, omega rad/s, phase rad)"
        if not _is_sequence(comp) or len(comp) != 3:
            raise ValueError(f"{triple}, got {show(comp)}")
        values = []
        for what, v in zip(("amplitude", "omega", "phase"), comp):
            try:
                values.append(as_real(what, v))
            except ValueError as exc:
                raise ValueError(f"{triple} of real numbers: {exc}") from None
        amp, omega, phase = values
        if not all(math.isfinite(v) for v in (amp, omega, phase)):
            raise ValueError(f"{field_name}[{i}] must be finite (class R needs bounded n, n', n''), "
                             f"got {comp!r}")
        if omega < 0:
            raise ValueError(f"{field_name}[{i}]: omega must be >= 0 rad/s, got {omega!r}")
        out.append((amp, omega, phase))
    bound = sum(abs(a) for a, _, _ in out)
    if not allow_over_bound and bound >= lam:
        raise ValueError(
            f"{field_name} violates bound (8): sum |a_i| = {bound:.6g} rad must be < lam = {lam:.6g} rad "
            "(set allow_noise_over_bound=True to simulate it anyway)")
    return tuple(out)


def _is_sequence(value: Any) -> bool:
    """A list, tuple or numpy array of at least one dimension (not a string, mapping, set,
    generator or scalar: their order or length is not that of components)."""
    if isinstance(value, np.ndarray):
        return value.ndim >= 1
    return isinstance(value, (list, tuple))


class Noise:
    """Constructors and evaluation of smooth output noise."""

    @staticmethod
    def smooth(bound: float, band: tuple[float, float], count: int, seed: int) -> NoiseComponents:
        """Seeded random sum of ``count`` sinusoids with sum |a_i| = ``bound`` (rad).

        Angular frequencies are drawn uniformly in ``band`` = (omega_lo, omega_hi) rad/s,
        phases uniformly in [0, 2 pi), amplitude weights uniformly in [0.1, 1] and scaled
        so that the amplitudes add up to ``bound``. Same arguments, same components.

        Examples
        --------
        >>> comps = Noise.smooth(0.05, (10.0, 100.0), 3, seed=1)
        >>> round(sum(a for a, _, _ in comps), 12)
        0.05
        """
        count = _unwrap(count)
        if (isinstance(count, (bool, np.bool_)) or not isinstance(count, (int, np.integer))
                or not 1 <= count <= NOISE_MAX):
            raise ValueError(f"count must be an integer in 1..{NOISE_MAX}, got {show(count)}")
        count = int(count)
        bound = as_real("bound", bound, "finite and >= 0 rad")
        if not (math.isfinite(bound) and bound >= 0):
            raise ValueError(f"bound must be finite and >= 0 rad, got {bound!r}")
        if not _is_sequence(band) or len(band) != 2:
            raise ValueError(f"band must be (omega_lo, omega_hi) rad/s, got {show(band)}")
        lo, hi = (as_real("band", v, "0 <= omega_lo <= omega_hi (rad/s)") for v in band)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise ValueError(f"band must satisfy 0 <= omega_lo <= omega_hi (rad/s), got {band!r}")
        seed = _unwrap(seed)
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {show(seed)}")
        rng = np.random.default_rng(int(seed))
        omega = rng.uniform(lo, hi, count)
        phase = rng.uniform(0.0, 2.0 * math.pi, count)
        weight = rng.uniform(0.1, 1.0, count)
        amp = bound * weight / weight.sum()
        return tuple((float(a), float(w), float(p)) for a, w, p in zip(amp, omega, phase))

    @staticmethod
    def evaluate(components: NoiseComponents, t: "ArrayLike") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n(t), n'(t), n''(t) (rad, rad/s, rad/s^2) at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        n = np.zeros_like(t)
        dn = np.zeros_like(t)
        ddn = np.zeros_like(t)
        for amp, omega, phase in components:
            arg = omega * t + phase
            n += amp * np.sin(arg)
            dn += amp * omega * np.cos(arg)
            ddn -= amp * omega**2 * np.sin(arg)
        return n, dn, ddn

    @staticmethod
    def bounds(components: NoiseComponents) -> tuple[float, float, float]:
        """Closed-form bounds on ||n||, ||n'||, ||n''|| (sup norms), the class-R data."""
        return (float(sum(abs(a) for a, _, _ in components)),
                float(sum(abs(a * w) for a, w, _ in components)),
                float(sum(abs(a) * w * w for a, w, _ in components)))
