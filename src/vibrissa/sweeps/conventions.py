"""CF-style names, units and attributes of a sweep's Dataset.

Every variable and coordinate of a sweep gets a ``long_name``; every numeric one that is
not a flag gets UDUNITS ``units`` in one notation (:func:`vibrissa.provenance.udunits`):
the metrics from the metric table (:mod:`vibrissa.model.metrics`), the axes from the
Scenario fields' units (:mod:`vibrissa.model.parameters`). The solver counters are int64;
``status`` is a CF flag variable (``flag_values``, ``flag_meanings`` from the extension's
``STATUS_NAMES``) and, like the text variables (``message``, ``mode``, ``adaptor``),
has no ``units``. The figures read their labels from here too (:func:`axis_label`).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from vibrissa import provenance
from vibrissa.model import metrics as _MET
from vibrissa.sweeps.grid import axis_units

__all__ = ["FIELDS", "field_long_name", "field_symbol", "coord_attrs", "metric_variables",
           "dataset_attrs", "axis_label", "metric_label", "status_names"]

#: long name and LaTeX symbol of each Scenario field (and the special axes).
FIELDS: dict[str, tuple[str, str]] = {
    "m": ("rod mass", "$m$"),
    "c": ("support spring stiffness", "$c$"),
    "d": ("support damping coefficient", "$d$"),
    "L": ("rod length", "$L$"),
    "a": ("height of spring and damper above the pivot", "$a$"),
    "g": ("gravitational acceleration", "$g$"),
    "F_amp": ("amplitude of the permanent excitation force", r"$F_0$"),
    "F_omega": ("angular frequency of the permanent excitation", r"$\omega_F$"),
    "gust_amp": ("gust amplitude", r"$F_\mathrm{gust}$"),
    "gust_time": ("gust centre time", r"$t_\mathrm{gust}$"),
    "gust_width": ("gust width", r"$w_\mathrm{gust}$"),
    "ref_amp": ("reference amplitude", r"$\hat y_\mathrm{ref}$"),
    "ref_freq": ("reference frequency", r"$f_\mathrm{ref}$"),
    "adaptor": ("adaptor law", "adaptor"),
    "lam": ("tube radius lambda", r"$\lambda$"),
    "gamma": ("adaptation gain gamma", r"$\gamma$"),
    "sigma": ("decay rate of the gain", r"$\sigma$"),
    "t_d": ("dwell time inside the tube before decay", r"$t_d$"),
    "dual_switch": ("distance from the tube where the dual law changes exponent", r"$s_\mathrm{dual}$"),
    "kappa": ("derivative weight of the lambda-tracker", r"$\kappa$"),
    "k0": ("initial gain", r"$k_0$"),
    "phi0": ("initial rod angle", r"$\varphi_0$"),
    "dphi0": ("initial rod angular rate", r"$\dot\varphi_0$"),
    "t_end": ("horizon", r"$t_\mathrm{end}$"),
    "noise": ("output noise components (amplitude rad, omega rad/s, phase rad) as JSON", "noise"),
    "allow_noise_over_bound": ("noise over the bound (8) allowed", "over bound"),
    "mode": ("paper mode of operation (sets ref_amp, ref_freq)", "mode"),
    "noise_seed": ("seed of Noise.smooth (see the noise attribute)", "noise seed"),
    "point": ("index of the point in the list of scenarios", "point"),
}


def field_long_name(name: str) -> str:
    return FIELDS.get(name, (name, name))[0]


def field_symbol(name: str) -> str:
    return FIELDS.get(name, (name, name))[1]


def status_names() -> tuple[str, ...]:
    """The point status names, by code (the extension's ``STATUS_NAMES``; 0 = ``ok``)."""
    from vibrissa import simulation as sim

    return tuple(sim._need_core().STATUS_NAMES)


def coord_attrs(name: str, values: Any) -> dict[str, Any]:
    """``long_name`` (and ``units`` for a numeric coordinate) of an axis."""
    attrs: dict[str, Any] = {"long_name": field_long_name(name)}
    kind = np.asarray(values).dtype.kind
    if kind in "biuf":
        attrs["units"] = provenance.udunits(axis_units(name) or "1")
    return attrs


def metric_variables(dims: tuple[str, ...], shape: tuple[int, ...], metrics: np.ndarray,
                     status: np.ndarray, messages: Sequence[str]) -> dict[str, Any]:
    """The metric variables (float64; the counters int64), ``status`` and ``message``."""
    import xarray as xr

    out: dict[str, Any] = {}
    for j, m in enumerate(_MET.METRICS):
        column = np.asarray(metrics[:, j])
        # counters are whole numbers (int64); a column that is not (never from the
        # extension) is kept as it is rather than truncated
        if m.kind == "counter" and np.isfinite(column).all() and (column == np.round(column)).all():
            column = column.astype(np.int64)
        attrs = {"long_name": m.long_name, "units": provenance.udunits(m.units)}
        if m.kind == "counter":
            attrs["comment"] = "solver counter of the run (Trajectory.stats)"
        out[m.name] = xr.Variable(dims, column.reshape(shape), attrs)
    names = status_names()
    out["status"] = xr.Variable(dims, np.asarray(status).astype(np.int64).reshape(shape), {
        "long_name": "integration status of the point (0 = finished)",
        "flag_values": np.arange(len(names), dtype=np.int64),
        "flag_meanings": " ".join(names),
    })
    out["message"] = xr.Variable(dims, np.array(list(messages), dtype=object).reshape(shape),
                                 {"long_name": "failure message of the point ('' when finished)"})
    return out


def dataset_attrs(title: str, call: str, options: Any, transient: float,
                  extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The global attributes: CF provenance (:func:`vibrissa.provenance.global_attrs`), the
    solver options one by one (``solver_rtol``, ...), the transient T_tr (s)."""
    attrs = provenance.global_attrs(title, call, options.to_dict(), extra)
    attrs["transient"] = float(transient)
    attrs["transient_units"] = "s"
    return attrs


def describe_axes(order: Sequence[tuple[str, Sequence[Any]]]) -> str:
    return " x ".join(f"{name} ({len(values)})" for name, values in order) or "one point"


def title_of(base: Any, order: Sequence[tuple[str, Sequence[Any]]]) -> str:
    """``vibrissa sweep of the <mode> case, adaptor <name>: gamma (3) x sigma (2)``."""
    names = [name for name, _ in order]
    where = "paper modes" if "mode" in names else (f"{base.mode} case" if base.mode else "custom reference")
    law = "" if "adaptor" in names else f", adaptor {base.adaptor}"
    return f"vibrissa parameter sweep of the {where}{law}: {describe_axes(order)}"


def tex_units(units: str) -> str:
    """Units for a figure label: exponents as superscripts (``rad$^{3}$``).

    >>> tex_units("N m/(rad^3 s)")
    'N m/(rad$^{3}$ s)'
    """
    import re

    return re.sub(r"\^(-?\d+)", r"$^{\1}$", units)


def axis_label(ds: Any, name: str) -> str:
    """Symbol and unit of a dimension for a figure axis: ``$\\gamma$ [N m/(rad^3 s)]``."""
    units = ds[name].attrs.get("units") if name in ds.variables else None
    units = units or (provenance.udunits(axis_units(name)) if axis_units(name) else None)
    sym = field_symbol(name)
    return f"{sym} [{tex_units(units)}]" if units and units != "1" else sym


def metric_label(ds: Any, name: str) -> str:
    """Symbol and unit of a metric from the metric table: ``$e_\\mathrm{rms}$ [rad]``."""
    m = _MET.BY_NAME.get(name)
    sym = m.symbol if m else name
    units = provenance.udunits(m.units) if m else ds[name].attrs.get("units", "")
    return f"{sym} [{tex_units(units)}]" if units and units != "1" else sym
