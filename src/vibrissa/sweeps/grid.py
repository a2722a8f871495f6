"""The grid of a sweep: axes over Scenario fields (plus ``mode`` and ``noise_seed``),
their validation, and the scenarios of every grid point in flat (row-major) order.

Everything here runs before any point is integrated, so that a bad axis, value or grid
point is refused with a ValueError naming it before any work is done.
"""
from __future__ import annotations

import itertools
from typing import Any, Mapping

import numpy as np

from vibrissa.model.parameters import UNITS
from vibrissa.noise import Noise
from vibrissa.options import as_real, check_count
from vibrissa.scenario import PAPER_MODES, Scenario, scenario_fields

__all__ = ["SPECIAL_AXES", "AxisError", "grid_scenarios", "check_axes", "build_grid", "as_scenario",
           "axis_units"]

#: Axes that are not Scenario fields: the paper mode (sets ref_amp and ref_freq from
#: ``PAPER_MODES``) and the seed of ``Noise.smooth`` (with the ``noise=`` keyword).
SPECIAL_AXES = ("mode", "noise_seed")
#: Scenario fields whose values are structures, not sweep axes, and what to sweep instead.
STRUCTURED = {
    "noise": "sweep noise_seed=[...] with noise=dict(bound=..., band=(lo, hi), count=...), "
             "or fix the base scenario's noise",
    "plant_params": "sweep each plant parameter by its name (e.g. k_bend=[...])",
}
#: Largest noise seed: the seeds are an int64 coordinate of the sweep's Dataset.
MAX_SEED = 2**63 - 1
#: Most points of one grid: each is a Scenario built before anything runs (~0.1 ms and
#: ~0.5 kB each), so 10**7 take minutes and gigabytes; a larger study is several sweeps.
MAX_POINTS = 10**7
_FIELDS = frozenset(scenario_fields())


class AxisError(ValueError):
    """A refused sweep axis: ``axis``, its name, and ``detail``, the reason, worded to follow
    the name (``": value 0.0 is invalid: ..."``, ``" is empty"``); the command line names
    its flag instead (``--lam: value 0.0 ...``)."""

    def __init__(self, axis: str, detail: str) -> None:
        self.axis, self.detail = axis, detail
        super().__init__(f"sweep axis {axis!r}{detail}")


_EXTRA_UNITS = {"phi0": "rad", "dphi0": "rad/s", "k0": "N m/rad", "t_end": "s"}


def axis_units(name: str) -> str:
    """Units of a Scenario field or of a shipped plant's parameter ('' when it has none,
    or for ``mode``/``noise_seed``)."""
    if name in UNITS or name in _EXTRA_UNITS:
        return UNITS.get(name, _EXTRA_UNITS.get(name, ""))
    from vibrissa.codegen.emit import SHIPPED_PLANTS
    from vibrissa.model.plants import plant

    for spec in SHIPPED_PLANTS:
        units = plant(spec).units
        if name in units:
            return units[name]
    return ""


def as_scenario(obj: Any, what: str) -> Scenario:
    if isinstance(obj, Scenario):
        return obj
    if isinstance(obj, Mapping):
        try:
            return Scenario.from_dict(obj)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{what}: {exc}") from None
    raise ValueError(f"{what} must be a Scenario (or a mapping of its fields), got {type(obj).__name__}")


def _axis_list(name: str, values: Any) -> list[Any]:
    if isinstance(values, np.ndarray):
        if values.ndim != 1:
            raise AxisError(name, f" must be a 1-D list of values, got an array of shape {values.shape}")
        values = values.tolist()
    elif isinstance(values, range):
        values = list(values)
    elif isinstance(values, (list, tuple)):
        values = [v.item() if isinstance(v, np.generic) else v for v in values]
    else:
        raise AxisError(name, f" must be a list of values, got {values!r}")
    if not values:
        raise AxisError(name, " is empty")
    return list(values)


def check_noise_options(noise: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The noise options of a ``noise_seed`` axis, checked and normalised (None: none):
    ``dict(bound=rad, band=(omega_lo, omega_hi) rad/s, count=components)``."""
    if noise is None:
        return None
    if not isinstance(noise, Mapping):
        raise ValueError(f"noise must be dict(bound=..., band=(lo, hi), count=...), got {noise!r}")
    keys = {"bound", "band", "count"}
    unknown = sorted(set(noise) - keys)
    if unknown:
        raise ValueError(f"noise has no option {unknown[0]!r} (expected bound, band, count)")
    absent = sorted(keys - set(noise))
    if absent:
        raise ValueError(f"noise needs {absent[0]!r} (noise=dict(bound=..., band=(lo, hi), count=...))")
    raw = noise["band"]
    if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__") or len(raw) != 2:
        raise ValueError(f"noise band must be (omega_lo, omega_hi) rad/s, got {raw!r}")
    band = [as_real(f"noise band[{i}] (rad/s)", v) for i, v in enumerate(raw)]
    opts = {"bound": as_real("noise bound (rad)", noise["bound"]), "band": band,
            "count": check_count("noise count", noise["count"])}
    Noise.smooth(opts["bound"], tuple(band), opts["count"], seed=0)  # validates, names the rule
    return opts


def _axis_changes(base: Scenario, name: str, values: list[Any], noise: dict[str, Any] | None,
                  plant_bases: Mapping[str, Scenario]) -> tuple[list[Any], list[dict[str, Any]]]:
    """Normalised coordinate values of one axis and the Scenario changes of each value.

    A plant parameter's value is checked with every plant the grid runs (``plant_bases``:
    each plant's base scenario), as its points will hold it."""
    coords: list[Any] = []
    seen: set[Any] = set()  # the values so far, for the repeat check (a list lookup is quadratic)
    changes: list[dict[str, Any]] = []
    own = name not in _FIELDS and name not in SPECIAL_AXES
    for v in values:
        if name == "mode":
            if not isinstance(v, str) or v not in PAPER_MODES:
                raise AxisError("mode", f": value {v!r} is not one of {', '.join(PAPER_MODES)}")
            ref_amp, ref_freq = PAPER_MODES[v]
            change = {"ref_amp": ref_amp, "ref_freq": ref_freq}
        elif name == "noise_seed":
            if isinstance(v, np.integer):
                v = int(v)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_SEED:
                raise AxisError("noise_seed", f": value {v!r} must be an integer in 0..2**63 - 1")
            assert noise is not None
            change = {"noise": Noise.smooth(noise["bound"], tuple(noise["band"]), noise["count"], seed=v)}
        else:
            change = {name: v}
        for b in (plant_bases.values() if own else (base,)):
            try:
                s = b.replace(**change)
            except (TypeError, ValueError) as exc:
                raise AxisError(name, f": value {v!r} is invalid: {exc}") from None
        if name not in SPECIAL_AXES:
            v = getattr(s, name)  # numbers as float, as the Scenario stores them
        if v in seen:
            raise AxisError(name, f" repeats the value {v!r}")
        seen.add(v)
        coords.append(v)
        changes.append(change)
    return coords, changes


def _plant_bases(base: Scenario, axes: Mapping[str, Any]) -> dict[str, Scenario]:
    """The base scenario of each plant the grid runs: the base's own plant, or each valid
    value of a ``plant`` axis with the base's ``plant_params`` (which that plant must
    have: the axis check refuses the value otherwise)."""
    if "plant" not in axes:
        return {base.plant: base}
    out: dict[str, Scenario] = {}
    for v in _axis_list("plant", axes["plant"]):
        if isinstance(v, str) and v not in out:
            try:
                out[v] = base.replace(plant=v)
            except (TypeError, ValueError):
                pass  # refused by the plant axis's own check, naming the value
    return out


def check_axes(base: Scenario, axes: Mapping[str, Any], noise: Mapping[str, Any] | None
                ) -> tuple[list[tuple[str, list[Any]]], list[list[dict[str, Any]]], dict | None]:
    """The axes in order, as (name, coordinate values), the Scenario changes of each value,
    and the noise options; an :class:`AxisError` (a ValueError) names a refused axis.

    A plant parameter (``k_bend``) may be an axis where every plant the grid runs (the
    base's, or each one on a ``plant`` axis) has it."""
    plant_bases = _plant_bases(base, axes)
    own = {n for b in plant_bases.values() for n in b.plant_values} - _FIELDS
    known = (_FIELDS | own) - set(STRUCTURED)
    for name in axes:
        if name in STRUCTURED:
            raise AxisError(name, f": a sweep axis holds plain values; {STRUCTURED[name]}")
        if name not in known and name not in SPECIAL_AXES:
            plants = ", ".join(plant_bases)
            plant_note = f"; plant parameters of {plants}: {', '.join(sorted(own))}" if own else ""
            raise AxisError(name, f" is not a Scenario field "
                                  f"(fields: {', '.join(sorted(_FIELDS - set(STRUCTURED)))}; "
                                  f"also mode, noise_seed{plant_note})")
        if name in own:
            lacking = [p for p, b in plant_bases.items() if name not in b.plant_values]
            if lacking:
                raise AxisError(name, f": the plant {lacking[0]!r} (on the 'plant' axis) has no "
                                      f"parameter {name!r}; sweep the plants that have it separately")
    if "mode" in axes:
        for clash in ("ref_amp", "ref_freq"):
            if clash in axes:
                raise ValueError(f"sweep axes 'mode' and {clash!r} both set {clash}; sweep only one")
    opts = check_noise_options(noise)
    if "noise_seed" in axes and opts is None:
        raise ValueError("sweep axis 'noise_seed' needs noise=dict(bound=..., band=(lo, hi), count=...)")
    if "noise_seed" in axes and base.noise:
        raise ValueError("sweep axis 'noise_seed' makes each point's noise (Noise.smooth), which would "
                         "replace the base scenario's own noise: give a base without noise (noise=())")
    if opts is not None and "noise_seed" not in axes:
        raise ValueError("noise= gives the noise of a 'noise_seed' axis; add noise_seed=[...] "
                         "(or set the base scenario's noise for a fixed noise)")
    order, changes = [], []
    for name, values in axes.items():
        coords, ch = _axis_changes(base, name, _axis_list(name, values), opts, plant_bases)
        order.append((name, coords))
        changes.append(ch)
    return order, changes, opts


def _describe_point(order: list[tuple[str, list[Any]]], index: tuple[int, ...]) -> str:
    return ", ".join(f"{name}={coords[i]!r}" for (name, coords), i in zip(order, index))


def grid_scenarios(base: Scenario, *, noise: Mapping[str, Any] | None = None,
                   **axes: Any) -> list[Scenario]:
    """The scenarios of the grid :func:`sweep` evaluates, in flat (row-major) order.

    Every scenario is constructed (and so validated) here; a value that fails is refused
    with a ValueError naming the axis and the value, or the grid point.
    """
    base = as_scenario(base, "sweep base")
    order, changes, _ = check_axes(base, axes, noise)
    return build_grid(base, order, changes)


def build_grid(base: Scenario, order: list[tuple[str, list[Any]]],
                changes: list[list[dict[str, Any]]]) -> list[Scenario]:
    """The scenario of every grid point, the last axis varying fastest (ValueError for a
    grid of more than MAX_POINTS points or with an invalid point)."""
    size = 1
    for _, c in order:
        size *= len(c)
    if size > MAX_POINTS:
        shape = " x ".join(str(len(c)) for _, c in order)
        raise ValueError(f"the sweep grid has {size} points ({shape}), more than the {MAX_POINTS:.0e} "
                         f"one sweep holds; split the study into several sweeps")
    scenarios = []
    for index in itertools.product(*(range(len(c)) for _, c in order)):
        merged: dict[str, Any] = {}
        for axis, i in enumerate(index):
            merged.update(changes[axis][i])
        try:
            scenarios.append(base.replace(**merged) if merged else base)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"sweep point {_describe_point(order, index)} is invalid: {exc}") from None
    return scenarios

