"""The adaptive closed loop's hybrid automaton, declared once as data.

Everything discrete about the lambda-tracker lives here: the adaptor *modes* with their
gain laws kdot, which of them count as inside the tube, the *switching functions* whose
zero crossings are events, per adaptor the *watched* conditions of each mode, the
*timers* (events at a clock plus a parameter), the *transition table* (event -> new mode,
clock resets) and the *initial mode rule*, plus the closed-loop state and output layout.

:mod:`vibrissa.codegen` turns this module into tables in ``generated/`` that the C
runtime (``csrc/hybrid.c``) interprets without any adaptor-specific branch; the Python
runtime, the metrics and ``docs/hybrid.md`` read the same objects. Adding an adaptor
law is one :class:`Mode` (if its kdot law is new) and one :class:`Automaton` here, then
``make generate``.

Conventions: a :class:`Condition` ``(g, sign, offset, strict)`` holds when
``sign * (g - offset) > 0`` (strict) or ``>= 0``; ``offset`` is 0 or the run option
``hysteresis`` (rad). Units SI, angles in rad, k in N m/rad.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import casadi as ca

from ._names import lookup
from .charts import CHART_INDEX, chart as _chart

#: Offset added under the square root of the grow_sqrt law in the Jacobian used by
#: Newton iterations only (keeps it finite on the tube boundary s = 0); rad.
SQRT_JACOBIAN_OFFSET = 1e-20


# ----------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class Signal:
    """A named component of the state or output vector, with its SI unit."""

    name: str
    unit: str
    long_name: str


#: The last component of the closed-loop state x = (q, q', k) (the rest is the plant's:
#: :class:`vibrissa.model.parameters.Layout`); the run limit ``k_max`` bounds it.
GAIN_SIGNAL = Signal("k", "N m/rad", "adaptive gain")
GAIN = GAIN_SIGNAL.name


def __getattr__(name: str):
    # STATE: the default plant's (the rod's) closed-loop state, derived from its layout
    # (vibrissa.model.parameters.ROD.state), not declared here
    if name == "STATE":
        from .parameters import ROD

        return ROD.state
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
#: Closed-loop outputs y (evaluated in the mode active at each point), in vector order.
OUTPUTS: tuple[Signal, ...] = (
    Signal("e", "rad", "tracking error"),
    Signal("u", "N m", "control torque M_u"),
)


# ----------------------------------------------------------------------------- modes
def _grow_sq(s, k, par, jacobian_form):
    return par["gamma"] * s**2


def _grow_sqrt(s, k, par, jacobian_form):
    shift = SQRT_JACOBIAN_OFFSET if jacobian_form else 0.0
    return par["gamma"] * ca.sqrt(ca.fmax(s, 0.0) + shift)


def _hold(s, k, par, jacobian_form):
    return 0 * k


def _decay(s, k, par, jacobian_form):
    return -par["sigma"] * k


@dataclass(frozen=True)
class Mode:
    """One adaptor mode: a smooth gain law kdot(s, k, par) and whether it is inside.

    ``law(s, k, par, jacobian_form)`` returns kdot (N m/(rad s)); ``jacobian_form`` asks
    for the expression whose derivative the Newton Jacobian uses (it may regularise a
    law that is not differentiable at s = 0). ``oscillates``: the law makes s oscillate
    about a sliding offset just outside the tube (the square-root law), so a chart with
    s' as a component weighs its error against the oscillation's speed scale
    (:data:`vibrissa.model.charts.OSCILLATION_RATE_SCALE`)."""

    name: str
    law: Callable
    inside: bool
    formula: str
    oscillates: bool = False


#: Every mode, in the order of the integer codes of the generated C.
MODES: tuple[Mode, ...] = (
    Mode("grow_sq", _grow_sq, False, "gamma s^2"),
    Mode("grow_sqrt", _grow_sqrt, False, "gamma sqrt(s)", oscillates=True),
    Mode("hold", _hold, True, "0"),
    Mode("decay", _decay, True, "-sigma k"),
    Mode("slide", _grow_sqrt, False, "gamma sqrt(s), the oscillation about the sliding offset not resolved",
         oscillates=True),
)
MODE_INDEX: dict[str, int] = {m.name: i for i, m in enumerate(MODES)}


def mode(name: str) -> Mode:
    """The :class:`Mode` called ``name`` (ValueError naming the choices otherwise)."""
    return lookup("mode", MODES, MODE_INDEX, name)


# ----------------------------------------------------------------------------- switching
@dataclass(frozen=True)
class SwitchingFunction:
    """g(t, s, clocks, par, derived), s = |e| - lam as the chart knows it (rad), derived
    a mapping of quantities the closed loop computes at the state (``settle``: the
    margin of :func:`vibrissa.model.charts.settle_margin`, ``slide_keep``: that of
    :func:`vibrissa.model.charts.slide_keep`): its zero crossings are events."""

    name: str
    expr: Callable
    formula: str


#: The switching functions, in vector order (generated as one function g).
SWITCHING: tuple[SwitchingFunction, ...] = (
    SwitchingFunction("tube", lambda t, s, clk, par, d: s, "|e| - lam"),
    SwitchingFunction("dual", lambda t, s, clk, par, d: s - par["dual_switch"], "|e| - lam - dual_switch"),
    SwitchingFunction("dwell", lambda t, s, clk, par, d: t - clk["t_E"] - par["t_d"], "t - t_E - t_d"),
    SwitchingFunction("settled", lambda t, s, clk, par, d: d["settle"],
                      "SLIDE_SETTLE s - (amplitude of the oscillation about the sliding offset)"),
    SwitchingFunction("slide_keep", lambda t, s, clk, par, d: d["slide_keep"],
                      "min(s / SLIDE_FLOOR - 1, 1 - |s'| / (omega s SLIDE_W_BACK))"),
)
SWITCH_INDEX: dict[str, int] = {g.name: i for i, g in enumerate(SWITCHING)}

#: The charts the slide mode is entered from and integrated in (the switching
#: functions' slide quantities are computed there only).
SLIDE_CHARTS: tuple[str, ...] = ("tube", "slide")

#: Discrete clocks of the automaton (times of past events), in vector order; all 0 at t = 0.
CLOCKS: tuple[str, ...] = ("t_E",)


@dataclass(frozen=True)
class Event:
    """An event kind and the Trajectory attribute listing its times; ``option`` names a
    run option (:class:`vibrissa.options.SolverOptions`, "on" or "off") whose value "off"
    switches the event off (it is never watched)."""

    name: str
    record: str
    description: str
    option: str | None = None


#: Every event kind, in the order of the integer codes (1, 2, ...; 0 is "none").
EVENTS: tuple[Event, ...] = (
    Event("entry", "entries", "e enters the tube"),
    Event("exit", "exits", "e leaves the tube"),
    Event("dwell", "decay_starts", "the dwell time t_d after the last entry has passed"),
    Event("exponent", "exponent_switches", "s crosses dual_switch (two-exponent law)"),
    Event("settle", "slide_starts", "the oscillation about the sliding offset has decayed below SLIDE_SETTLE of it",
          option="sliding"),
    Event("unsettle", "slide_ends", "the slide mode's conditions end (s below SLIDE_FLOOR, or the offset moving fast)"),
)
EVENT_INDEX: dict[str, int] = {ev.name: i + 1 for i, ev in enumerate(EVENTS)}


@dataclass(frozen=True)
class Condition:
    """Holds when sign * (g - offset) > 0 (strict) or >= 0; offset 0 or 'hysteresis'."""

    g: str
    sign: float
    strict: bool
    offset: str | None = None

    def text(self) -> str:
        inner = self.g if self.offset is None else f"{self.g} - {self.offset}"
        rel = (">" if self.strict else ">=") if self.sign > 0 else ("<" if self.strict else "<=")
        return f"{inner} {rel} 0"


@dataclass(frozen=True)
class Watch:
    """A located event: fires where ``condition`` starts to hold."""

    event: str
    condition: Condition


@dataclass(frozen=True)
class Timer:
    """A timed event: fires at t = clock + par[delay]; steps are clipped to end there."""

    event: str
    clock: str
    delay: str


@dataclass(frozen=True)
class Choice:
    """Go to ``mode`` if ``when`` holds at the switching point (None: always)."""

    mode: str
    when: Condition | None = None


@dataclass(frozen=True)
class Transition:
    """On ``event`` in one of ``sources``: the first choice that holds gives the new mode;
    the clocks in ``resets`` are set to the event time."""

    event: str
    sources: tuple[str, ...]
    target: tuple[Choice, ...]
    resets: tuple[str, ...] = ()


@dataclass(frozen=True)
class Initial:
    """Initial mode rule: the first choice that holds at t = 0; ``event`` (if any) is
    recorded at t = 0 and its transition's clock resets applied, as if it had fired."""

    choice: Choice
    event: str | None = None


@dataclass(frozen=True)
class Automaton:
    """The hybrid automaton of one adaptor.

    ``watches`` and ``timers`` map a mode to what it watches, in priority order (earlier
    wins when two events fall at the same time); modes not listed watch nothing.
    ``chart`` names the coordinates the integrator uses (:mod:`vibrissa.model.charts`),
    ``mode_charts`` those of modes integrated in another chart (the state is mapped
    through physical coordinates at the switch). ``checks`` maps a mode to conditions
    tested at the end of every accepted step, not located in time: for a switch where
    the law does not change (the event is at the step's end)."""

    name: str
    description: str
    chart: str
    modes: tuple[str, ...]
    initial: tuple[Initial, ...]
    watches: Mapping[str, tuple[Watch, ...]]
    timers: Mapping[str, tuple[Timer, ...]] = field(default_factory=dict)
    transitions: tuple[Transition, ...] = ()
    mode_charts: Mapping[str, str] = field(default_factory=dict)
    checks: Mapping[str, tuple[Watch, ...]] = field(default_factory=dict)

    def chart_of(self, mode: str) -> str:
        """The chart mode ``mode`` is integrated in."""
        return self.mode_charts.get(mode, self.chart)

    def transition(self, event: str, source: str) -> Transition:
        for tr in self.transitions:
            if tr.event == event and source in tr.sources:
                return tr
        raise KeyError(f"{self.name}: no transition for {event!r} from {source!r}")


# Conditions shared by the adaptors.
INSIDE_NOW = Condition("tube", -1.0, True)                      # |e| - lam < 0
EXITED = Condition("tube", +1.0, False, offset="hysteresis")    # |e| - lam >= h
BELOW_SWITCH = Condition("dual", -1.0, True)                     # |e| - lam < dual_switch
AT_OR_ABOVE_SWITCH = Condition("dual", +1.0, False)              # |e| - lam >= dual_switch
SETTLED = Condition("settled", +1.0, False)                      # oscillation below the resolution
SLIDE_ENDS = Condition("slide_keep", -1.0, True)                 # below the floor, or too fast

_ENTRY = Transition("entry", ("grow_sq", "grow_sqrt", "slide"), (Choice("hold"),), resets=("t_E",))

#: The adaptors, in the order of their integer codes.
AUTOMATA: tuple[Automaton, ...] = (
    Automaton(
        "monotone", "adaptor (3): kdot = gamma max(0, s)^2; k never decays", "physical",
        modes=("grow_sq", "hold"),
        initial=(Initial(Choice("hold", INSIDE_NOW), "entry"), Initial(Choice("grow_sq"))),
        watches={"grow_sq": (Watch("entry", INSIDE_NOW),), "hold": (Watch("exit", EXITED),)},
        transitions=(_ENTRY, Transition("exit", ("hold",), (Choice("grow_sq"),))),
    ),
    Automaton(
        "decay", "adaptor (9): grow gamma s^2 outside, hold for t_d after an entry, then decay", "physical",
        modes=("grow_sq", "hold", "decay"),
        initial=(Initial(Choice("hold", INSIDE_NOW), "entry"), Initial(Choice("grow_sq"))),
        watches={"grow_sq": (Watch("entry", INSIDE_NOW),), "hold": (Watch("exit", EXITED),),
                 "decay": (Watch("exit", EXITED),)},
        timers={"hold": (Timer("dwell", "t_E", "t_d"),)},
        transitions=(_ENTRY, Transition("exit", ("hold", "decay"), (Choice("grow_sq"),)),
                     Transition("dwell", ("hold",), (Choice("decay"),))),
    ),
    Automaton(
        "dual", "two-exponent adaptor: as (9), with gamma sqrt(s) for s < dual_switch", "tube",
        modes=("grow_sq", "grow_sqrt", "hold", "decay", "slide"),
        initial=(Initial(Choice("hold", INSIDE_NOW), "entry"),
                 Initial(Choice("grow_sqrt", BELOW_SWITCH)), Initial(Choice("grow_sq"))),
        watches={"grow_sq": (Watch("entry", INSIDE_NOW), Watch("exponent", BELOW_SWITCH)),
                 "grow_sqrt": (Watch("entry", INSIDE_NOW), Watch("exponent", AT_OR_ABOVE_SWITCH)),
                 "slide": (Watch("entry", INSIDE_NOW), Watch("exponent", AT_OR_ABOVE_SWITCH),
                           Watch("unsettle", SLIDE_ENDS)),
                 "hold": (Watch("exit", EXITED),), "decay": (Watch("exit", EXITED),)},
        timers={"hold": (Timer("dwell", "t_E", "t_d"),)},
        transitions=(_ENTRY,
                     Transition("exit", ("hold", "decay"),
                                (Choice("grow_sqrt", BELOW_SWITCH), Choice("grow_sq"))),
                     Transition("dwell", ("hold",), (Choice("decay"),)),
                     Transition("exponent", ("grow_sq",), (Choice("grow_sqrt"),)),
                     Transition("exponent", ("grow_sqrt", "slide"), (Choice("grow_sq"),)),
                     Transition("settle", ("grow_sqrt",), (Choice("slide"),)),
                     Transition("unsettle", ("slide",), (Choice("grow_sqrt"),))),
        mode_charts={"slide": "slide"},
        checks={"grow_sqrt": (Watch("settle", SETTLED),)},
    ),
)
AUTOMATON_INDEX: dict[str, int] = {a.name: i for i, a in enumerate(AUTOMATA)}


def automaton(name: str) -> Automaton:
    """The :class:`Automaton` of adaptor ``name`` (ValueError naming the choices)."""
    return lookup("adaptor", AUTOMATA, AUTOMATON_INDEX, name)


def modes_in_chart(chart: str) -> tuple[str, ...]:
    """The modes a run can integrate in the chart, in :data:`MODES` order: those the
    automata integrate there (their chart, their modes' charts), and in a chart the run
    option ``coordinates`` may name, every mode of every automaton."""
    anywhere = _chart(chart).selectable
    return tuple(m.name for m in MODES
                 if any(m.name in a.modes and (anywhere or a.chart_of(m.name) == chart) for a in AUTOMATA))


def check(a: Automaton) -> None:
    """Consistency of one declaration: names exist, every watched or timed event of a
    mode has a transition from it, every target mode is one of the automaton's modes,
    and a Choice list ends with an unconditional choice. Raises ValueError."""
    def need(ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"automaton {a.name!r}: {what}")

    for m in a.modes:
        need(m in MODE_INDEX, f"unknown mode {m!r}")
    need(a.chart in CHART_INDEX, f"unknown chart {a.chart!r}")
    for m, c in a.mode_charts.items():
        need(m in a.modes, f"chart of {m!r}, which is not one of its modes")
        need(c in CHART_INDEX, f"unknown chart {c!r} of mode {m!r}")

    def check_choices(choices, where):
        need(len(choices) > 0 and choices[-1].when is None, f"{where}: the last choice must be unconditional")
        for c in choices:
            need(c.mode in a.modes, f"{where}: target {c.mode!r} is not one of its modes")
            if c.when is not None:
                need(c.when.g in SWITCH_INDEX, f"{where}: unknown switching function {c.when.g!r}")

    check_choices([i.choice for i in a.initial], "initial rule")
    for m, ws in list(a.watches.items()) + list(a.timers.items()) + list(a.checks.items()):
        need(m in a.modes, f"watches of {m!r}, which is not one of its modes")
        for w in ws:
            need(w.event in EVENT_INDEX, f"unknown event {w.event!r}")
            a.transition(w.event, m)
            if isinstance(w, Watch):
                need(w.condition.g in SWITCH_INDEX, f"unknown switching function {w.condition.g!r}")
                need(w.condition.offset in (None, "hysteresis"), "offset must be None or 'hysteresis'")
            else:
                need(w.clock in CLOCKS, f"unknown clock {w.clock!r}")
    for tr in a.transitions:
        check_choices(tr.target, f"transition {tr.event} from {tr.sources}")
        for r in tr.resets:
            need(r in CLOCKS, f"unknown clock {r!r}")


for _a in AUTOMATA:
    check(_a)
