"""The run metrics of ``docs/metrics.md``, declared once as a table.

Each :class:`Metric` names a reduction of one closed-loop signal (a state or output of
:mod:`vibrissa.model.automaton`) over a time window, or a run counter. Codegen writes
the observer metrics into ``generated/`` (``VIB_MET_*`` and a table that
``csrc/metrics.c`` interprets during the integration); the Python runtime
(:func:`vibrissa.simulate` with ``metrics=True``, the sweeps, the reproduction) and the
docs take names, units and descriptions from here.

Kinds computed by the C observer:

============== ==================================================================
``final``      the signal at t_end
``max``        max of the signal over the window (samples)
``max_abs``    max of |signal| over the window (samples)
``rms``        sqrt(integral of signal^2 / window length), Radau quadrature
``integral_sq`` integral of signal^2 over the window, Radau quadrature
``time_outside`` fraction of the window spent in modes that are not inside
``event_count`` number of events of one kind over [0, t_end]
``gust``       gust detectability D of the signal (``docs/metrics.md``)
============== ==================================================================

Kind ``counter`` is a solver counter of the run (``Trajectory.stats``), not observed.
Windows: ``run`` = [0, t_end], ``late`` = [T_tr, t_end] (T_tr the transient).
Samples: each substep's ends, the dense output at its interior Radau nodes, and at an
event the state once more with the new mode's outputs.
"""
from __future__ import annotations

from dataclasses import dataclass

from . import automaton as A

#: Default transient T_tr (s): "late" windows are [T_tr, t_end].
T_TRANSIENT = 5.0

#: Gust windows (kind ``gust``): centred on par[GUST_CENTRE], width GUST_SPAN * par[GUST_WIDTH].
GUST_CENTRE = "gust_time"
GUST_WIDTH = "gust_width"
GUST_SPAN = 6.0

#: Ranges up to this fraction of the signal's largest |q| over the windows count as zero.
PTP_FLOOR = 1e-12

#: A response to the gust is called *visible* when D >= VISIBLE, *hidden* otherwise.
VISIBLE = 2.0

KINDS = ("final", "max", "max_abs", "rms", "integral_sq", "time_outside", "event_count",
         "gust", "counter")


@dataclass(frozen=True)
class Metric:
    """One metric column: ``name``, ``kind`` (see the module docstring), the ``signal`` or
    ``event`` or ``counter`` it reduces, the ``window``, its UDUNITS ``units``, a
    ``long_name`` and a symbol for figures (LaTeX). ``windows='before'`` restricts a gust
    detectability's comparison windows to those before the gust."""

    name: str
    kind: str
    units: str
    long_name: str
    symbol: str
    signal: str | None = None
    window: str = "run"
    event: str | None = None
    counter: str | None = None
    windows: str = "all"

    @property
    def physical(self) -> bool:
        """Describes the solution (NaN for a run that did not finish), not the solver."""
        return self.kind != "counter"


METRICS: tuple[Metric, ...] = (
    Metric("k_final", "final", "N m/rad", "gain k at t_end", r"$k(t_\mathrm{end})$", signal="k"),
    Metric("k_max", "max", "N m/rad", "max of k over [0, t_end]", r"$\max k$", signal="k"),
    Metric("fraction_outside", "time_outside", "1", "fraction of [T_tr, t_end] spent outside the tube",
           r"$T_\mathrm{out}/(t_\mathrm{end}-T_\mathrm{tr})$", window="late"),
    Metric("e_max", "max_abs", "rad", "max |e| over [T_tr, t_end]", r"$\max|e|$", signal="e", window="late"),
    Metric("e_rms", "rms", "rad", "rms of e over [T_tr, t_end]", r"$e_\mathrm{rms}$", signal="e", window="late"),
    Metric("effort", "integral_sq", "N^2 m^2 s", "integral of M_u^2 over [0, t_end]", r"$\int M_u^2\,dt$",
           signal="u"),
    Metric("u_max", "max_abs", "N m", "max |M_u| over [0, t_end]", r"$\max|M_u|$", signal="u"),
    Metric("exits", "event_count", "1", "number of tube exits", "exits", event="exit"),
    Metric("gust_phi", "gust", "1", "gust detectability of phi", r"$D_\varphi$", signal="phi"),
    Metric("gust_u", "gust", "1", "gust detectability of M_u", r"$D_{M_u}$", signal="u"),
    Metric("gust_k", "gust", "1", "gust detectability of k", r"$D_k$", signal="k"),
    Metric("gust_e", "gust", "1", "gust detectability of e", r"$D_e$", signal="e"),
    Metric("gust_u_before", "gust", "1", "gust detectability of M_u against the windows before the gust",
           r"$D_{M_u}^-$", signal="u", windows="before"),
    Metric("gust_k_before", "gust", "1", "gust detectability of k against the windows before the gust",
           r"$D_k^-$", signal="k", windows="before"),
    Metric("accepted", "counter", "1", "accepted integrator steps", "steps", counter="accepted"),
    Metric("rejected", "counter", "1", "rejected integrator steps", "rejected", counter="rejected"),
    Metric("nfev", "counter", "1", "right-hand side evaluations", "nfev", counter="nfev"),
    Metric("njev", "counter", "1", "Jacobian evaluations", "njev", counter="njev"),
    Metric("nlu", "counter", "1", "LU decompositions", "nlu", counter="nlu"),
    Metric("events", "counter", "1", "events recorded (every kind: entries, exits, decay starts, exponent switches, slide starts and ends)", "events", counter="events"),
    Metric("floor_steps", "counter", "1", "steps at the step floor taken above the tolerance",
           "floor steps", counter="floor_steps"),
)

NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)
BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS}
#: The metrics the C observer computes, in the order of its output vector.
OBSERVED: tuple[Metric, ...] = tuple(m for m in METRICS if m.kind != "counter")

#: Signals a metric may name: the output coordinate, its rate, the gain, the outputs.
#: For any plant whose output is a coordinate, phi and dphi name that coordinate and its
#: rate (:meth:`vibrissa.model.parameters.Layout.signal_index`); the rod's state is
#: (phi, dphi, k).
SIGNALS: tuple[str, ...] = ("phi", "dphi", A.GAIN) + tuple(s.name for s in A.OUTPUTS)


def check(m: Metric) -> None:
    """Consistency of one declaration (ValueError naming the metric and the rule)."""
    def need(ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"metric {m.name!r}: {what}")

    need(m.kind in KINDS, f"kind must be one of {', '.join(KINDS)}")
    need(m.window in ("run", "late"), "window must be 'run' or 'late'")
    need(m.windows in ("all", "before"), "windows must be 'all' or 'before'")
    if m.kind in ("final", "max", "max_abs", "rms", "integral_sq", "gust"):
        need(m.signal in SIGNALS, f"signal must be one of {', '.join(SIGNALS)}")
    if m.kind == "event_count":
        need(m.event in A.EVENT_INDEX, f"event must be one of {', '.join(A.EVENT_INDEX)}")
    if m.kind == "counter":
        need(bool(m.counter), "a counter metric names its counter")


for _m in METRICS:
    check(_m)
if len(set(NAMES)) != len(NAMES):  # pragma: no cover - declaration error
    raise ValueError("metric names must be unique")
