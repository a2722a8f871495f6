"""Options of a run: the integrator's tolerances and limits, worker threads, the transient.

:class:`SolverOptions` is the one place where the integrator's options are declared:
their names, defaults, units, rules and help texts. :func:`vibrissa.simulate`,
:func:`vibrissa.simulate_many`, :func:`vibrissa.sweep`, :func:`vibrissa.sweep_points` take
either a ``SolverOptions`` or the same names as keywords (``rtol=1e-8``), and the command
line generates its flags (``--rtol``, ``--max-steps``, ...) and their help from the fields.

A ``SolverOptions`` always holds concrete, validated values (Python ``float`` / ``int``);
the C core receives exactly these numbers.

Besides the solver options this module validates the worker count (:func:`check_workers`,
:func:`default_workers`) and the transient T_tr of the sweep metrics
(:func:`check_transient`), which is not a solver option: it changes what is measured,
not how the closed loop is integrated.

Its value checks (:func:`as_real`, :func:`check_count`, :func:`as_flag`,
:func:`as_choice`) are the one conversion of user input for every kind of value: the
Scenario fields and noise components (``vibrissa.scenario``, ``vibrissa.noise``), the
options here, and the command line's flags (:func:`cli_type`). They accept Python
numbers of any size, numpy scalars and 0-d arrays, refuse bools where numbers are wanted,
strings where numbers are wanted and the reverse, and raise a ValueError naming the field
and the rule.
"""
from __future__ import annotations

import dataclasses
import decimal
import inspect
import math
import numbers
import os
import sys
import textwrap
from dataclasses import dataclass, field, fields
from typing import Any, Callable, Mapping, Sequence, TypeVar

import numpy as np

from .model import charts as _charts

from vibrissa.metrics import T_TRANSIENT

__all__ = ["SolverOptions", "option_names", "resolve_options", "split_option_overrides",
           "takes_solver_options", "add_solver_arguments", "solver_options_from_args", "option_help",
           "default_workers", "check_workers", "check_count", "check_transient", "T_TRANSIENT",
           "MAX_COUNT", "MAX_WORKERS", "as_real", "as_flag", "as_choice", "show", "check_real",
           "cli_type", "float_text", "FloatRangeError", "check_cli_args", "CLI_CHECKS", "METHODS"]

#: Largest value of an integer limit (``max_steps``, ``max_events``): the C core holds
#: them in a 64-bit ``long long``; 2**62 leaves room for its counters to pass the limit.
MAX_COUNT = 2**62
#: Largest worker count: the C core takes the thread count as a C ``int``.
MAX_WORKERS = 2**31 - 1
#: Smallest rtol: 10 machine epsilons (the bound the C core checks as well).
RTOL_MIN = 10 * float(np.finfo(float).eps)

_COUNT_TEXT = {MAX_COUNT: "2**62", MAX_WORKERS: "2**31 - 1"}


# ----------------------------------------------------------------------------- value checks
def _show(value: Any) -> str:
    """``repr`` of a rejected value, short, and safe for huge ints (whose str conversion
    Python refuses beyond 4300 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        digits = int(abs(value).bit_length() * math.log10(2)) + 1
        return f"{'-' if value < 0 else ''}an integer of about {digits} digits"
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    if isinstance(value, (bool, np.bool_, str, bytes)) or not isinstance(value, numbers.Real):
        text += f" ({type(value).__name__})"
    return text


def _unwrap(value: Any) -> Any:
    """A 0-d numpy array as its scalar; anything else unchanged."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value[()]
    return value


def _as_real(name: str, value: Any, rule: str) -> float:
    """``value`` as a float; ``rule`` (e.g. "finite and > 0") is named when it is refused."""
    value = _unwrap(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, {rule}, got {_show(value)}")
    try:
        x = float(value)
    except (OverflowError, ValueError, TypeError):
        x = None
    if x is None or (math.isinf(x) and not isinstance(value, (float, np.floating))):
        # an int (or Fraction, ...) beyond the float range: never silently inf
        raise ValueError(f"{name} must be a real number, {rule}, got {_show(value)}, "
                         f"too large for a float (largest {sys.float_info.max:.4g})") from None
    return x


def as_real(name: str, value: Any, rule: str = "finite") -> float:
    """``value`` as a Python float, or a ValueError naming ``name`` and ``rule``.

    Python ints of any size (those beyond the float range are refused, not rounded to
    inf), floats, numpy integer and floating scalars and 0-d arrays are numbers; bools,
    strings, complex numbers, None and arrays of more than one value are not. The range
    (``rule``) is the caller's to check; it is named in the message.
    """
    return _as_real(name, value, rule)


def as_flag(name: str, value: Any) -> bool:
    """``value`` as a bool: True, False, numpy bools and 0-d bool arrays; numbers, strings
    and None are refused (ValueError naming ``name``)."""
    value = _unwrap(value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name} must be True or False, got {_show(value)}")


def as_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` as one of the strings ``choices`` (a numpy string scalar or 0-d string
    array counts as a string); anything else is refused by a ValueError naming ``name``
    and the choices."""
    value = _unwrap(value)
    if isinstance(value, str) and value in choices:
        return str(value)
    raise ValueError(f"{name} must be one of {', '.join(choices)}, got {_show(value)}")


def show(value: Any) -> str:
    """Short ``repr`` of a rejected value for a message (safe for huge ints)."""
    return _show(value)


def check_count(name: str, value: Any, limit: int = MAX_COUNT) -> int:
    """``value`` as a Python int in [1, limit]; bools, floats, strings are refused.

    Accepts Python ints of any size (refusing those over ``limit`` by a ValueError naming
    ``name`` and the limit), numpy integers and 0-d integer arrays.
    """
    rule = f"a positive integer <= {_COUNT_TEXT.get(limit, limit)}"
    value = _unwrap(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be {rule}, got {_show(value)}")
    value = int(value)
    if value < 1:
        raise ValueError(f"{name} must be {rule}, got {_show(value)}")
    if value > limit:
        raise ValueError(f"{name} must be {rule}, got {_show(value)} (too large)")
    return value


def default_workers() -> int:
    """The machine's cores available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def check_workers(value: Any) -> int:
    """Worker threads: a positive integer, or None for :func:`default_workers`."""
    if value is None:
        return default_workers()
    try:
        return check_count("workers", value, MAX_WORKERS)
    except ValueError as exc:
        raise ValueError(f"{exc} (None: all available cores)") from None


def check_real(name: str, value: Any, rule: str, ok: Callable[[float], bool]) -> float:
    """``value`` as a float for which ``ok`` holds, or a ValueError naming ``name`` and
    ``rule`` (e.g. ``check_real("bound", b, "finite and >= 0 (rad)", lambda x: x >= 0)``;
    NaN and inf are refused unless ``ok`` accepts them)."""
    x = _as_real(name, value, rule)
    if not ok(x):
        raise ValueError(f"{name} must be {rule}, got {x!r}")
    return x


def check_transient(value: Any, name: str = "transient") -> float:
    """The transient T_tr (s) of the sweep metrics: finite and >= 0 (default
    :data:`vibrissa.metrics.T_TRANSIENT`). Metrics "after the transient" are over
    [T_tr, t_end] (docs/metrics.md)."""
    rule = "finite and >= 0 (s)"
    x = _as_real(name, value, rule)
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError(f"{name} must be {rule}, got {x!r}")
    return x


# ----------------------------------------------------------------------------- the options
#: The integration methods: Radau IIA by its order, and its stage count (csrc/radau5.h).
#: 'radau9' takes a fraction of 'radau5''s steps from rtol 1e-6 to 1e-10; at rtol 1e-11
#: and below its steps grow faster than 'radau5''s (README, Numerics, "Two orders").
METHODS = {"radau5": 3, "radau9": 5}


def _real(default: float, unit: str, text: str, rule: str, ok: Callable[[float], bool]) -> Any:
    return field(default=default, metadata={"kind": "real", "unit": unit, "help": text,
                                            "rule": rule, "ok": ok})


def _choice(default: str, choices: tuple[str, ...], text: str) -> Any:
    return field(default=default, metadata={"kind": "choice", "unit": "1", "help": text, "choices": choices,
                                            "rule": "one of " + ", ".join(choices)})


def _count(default: int, unit: str, text: str) -> Any:
    return field(default=default, metadata={"kind": "count", "unit": unit, "help": text,
                                            "rule": f"a positive integer <= {_COUNT_TEXT[MAX_COUNT]}"})


@dataclass(frozen=True)
class SolverOptions:
    """Tolerances and limits of one closed-loop integration (csrc/radau5.c, csrc/hybrid.c).

    Every field is validated on construction (also by :meth:`replace` and
    :meth:`from_dict`); an invalid value raises a ValueError naming the field and the rule.
    Numbers may be Python or numpy scalars or 0-d arrays; they are stored as ``float`` or
    ``int``. The fields' ``metadata`` holds ``unit``, ``help`` and ``rule``, from which the
    command line's flags are generated.

    Examples
    --------
    >>> SolverOptions(rtol=1e-8).replace(hysteresis=0.0).to_dict()["hysteresis"]
    0.0
    >>> SolverOptions.from_dict(SolverOptions().to_dict()) == SolverOptions()
    True
    """

    rtol: float = _real(
        1e-6, "1", "relative tolerance of the Radau IIA error control; the global error comes out near rtol",
        f"in [{RTOL_MIN:.3g}, 1)", lambda x: RTOL_MIN <= x < 1.0)
    atol: float = _real(
        1e-9, "rad, rad/s, N m/rad", "absolute tolerance, for each state (phi, dphi, k) in its own unit",
        "finite and > 0", lambda x: math.isfinite(x) and x > 0.0)
    # Measured (benchmarks/hysteresis.py, docs/hybrid.md); the C core has no default of
    # its own: every caller passes all options.
    hysteresis: float = _real(
        1e-15, "rad", "tube-exit hysteresis h: an exit counts once |e| - lam reaches h",
        "finite and >= 0", lambda x: math.isfinite(x) and x >= 0.0)
    max_steps: int = _count(10_000_000, "steps", "step attempts allowed per run")
    k_max: float = _real(
        1e12, "N m/rad", "a run stops when |k| exceeds this; inf for no limit",
        "> 0 (inf allowed)", lambda x: x > 0.0)
    max_events: int = _count(1_000_000, "events", "events allowed per run after t = 0: every kind "
                                                  "the automaton records (entries, exits, decay starts, "
                                                  "exponent switches, slide starts and ends)")
    # docs/hybrid.md, Coordinates: 'auto' is each adaptor's declared chart (the tube chart
    # for the two-exponent law); 'physical' with hysteresis=1e-10 is the earlier,
    # approximate integration of that law, kept for comparisons and fast exploratory sweeps.
    coordinates: str = _choice(
        "auto", ("auto",) + tuple(c.name for c in _charts.CHARTS if c.selectable),
        "state coordinates the integrator uses: auto (each adaptor's own chart) or one chart for every adaptor")
    method: str = _choice(
        "radau5", tuple(METHODS),
        "integration method: Radau IIA of order 5 (3 stages) or of order 9 (5 stages: fewer, "
        "costlier steps; the faster one from rtol 1e-6 to 1e-10, not below 1e-11)")
    # docs/hybrid.md, "The slide mode": 'off' resolves the two-exponent law's oscillation
    # about its sliding offset throughout, s' to rtol of its own size (the unreduced
    # integration, for comparisons).
    sliding: str = _choice(
        "on", ("on", "off"),
        "two-exponent adaptor: resolve the oscillation about the sliding offset as finely as the "
        "offset (s' weighed against the oscillation's speed) and stop resolving it once it has "
        "decayed (the slide mode), or resolve it throughout")

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _check_field(f, getattr(self, f.name)))

    def replace(self, **changes: Any) -> "SolverOptions":
        """A copy with some fields changed (validated again); unknown names: TypeError."""
        _refuse_unknown(changes, "SolverOptions.replace()", TypeError)
        return dataclasses.replace(self, **changes) if changes else self

    def to_dict(self) -> dict[str, Any]:
        """Every field as a plain (JSON-ready) mapping, in declaration order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SolverOptions":
        """Inverse of :meth:`to_dict`; absent keys take the defaults, unknown keys are
        refused (ValueError naming them)."""
        if not isinstance(data, Mapping):
            raise ValueError(f"SolverOptions.from_dict needs a mapping, got {_show(data)}")
        _refuse_unknown(data, "SolverOptions", ValueError)
        return cls(**data)


def _check_field(f: dataclasses.Field, value: Any, name: str | None = None) -> float | int:
    """One field's value, validated; ``name`` (default the field's) starts the message."""
    meta = f.metadata
    name = name or f.name
    if meta["kind"] == "count":
        return check_count(name, value)
    if meta["kind"] == "choice":
        return as_choice(name, value, meta["choices"])
    x = _as_real(name, value, meta["rule"])
    if not meta["ok"](x):
        raise ValueError(f"{name} must be {meta['rule']}, got {x!r}")
    return x


def option_names() -> tuple[str, ...]:
    """The names of the solver options (the :class:`SolverOptions` fields), in order."""
    return tuple(f.name for f in fields(SolverOptions))


def _refuse_unknown(names: Mapping[str, Any], where: str, exc: type[Exception]) -> None:
    unknown = [k for k in names if k not in option_names()]
    if unknown:
        listed = ", ".join(repr(k) for k in unknown)
        raise exc(f"{where} got unknown option{'s' if len(unknown) > 1 else ''} {listed} "
                  f"(solver options: {', '.join(option_names())})")


# ----------------------------------------------------------------------------- the API's keywords
def resolve_options(options: SolverOptions | None, overrides: Mapping[str, Any],
                    caller: str) -> SolverOptions:
    """The options of a call ``caller(..., options=options, **overrides)``.

    ``options`` (default ``SolverOptions()``) with the keyword ``overrides`` applied;
    a keyword that is not a solver option raises TypeError naming it, an invalid value
    ValueError naming the field.
    """
    if options is not None and not isinstance(options, SolverOptions):
        hint = " (SolverOptions.from_dict makes one from a dict)" if isinstance(options, Mapping) else ""
        raise TypeError(f"{caller}() options must be a vibrissa.SolverOptions or None, "
                        f"got {type(options).__name__}{hint}")
    _refuse_unknown(overrides, f"{caller}()", TypeError)
    if options is None:
        return SolverOptions(**overrides)
    return options.replace(**overrides)


def split_option_overrides(kwargs: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``kwargs`` split into (solver options, the rest), by name."""
    names = option_names()
    return ({k: v for k, v in kwargs.items() if k in names},
            {k: v for k, v in kwargs.items() if k not in names})


F = TypeVar("F", bound=Callable[..., Any])


def takes_solver_options(func: F) -> F:
    """Declare the solver options as keyword-only parameters of ``func`` in its signature.

    ``func`` takes them through a ``**`` parameter; its signature (``help()``,
    ``inspect.signature``) then lists each :class:`SolverOptions` field with the field's
    default, which applies unless ``options`` or the keyword sets it. A ``**`` parameter
    named ``option_overrides`` is replaced by the fields; another (``**axes``) stays after them.
    In its docstring, a line ``{solver_options}`` becomes one numpy-style entry per field
    (its help, unit and default) and ``{solver_option_names}`` the fields' names.
    """
    sig = inspect.signature(func)
    params = list(sig.parameters.values())
    if not params or params[-1].kind is not inspect.Parameter.VAR_KEYWORD:
        raise TypeError(f"{func.__qualname__} needs a ** parameter to take the solver options")
    if func.__doc__:
        func.__doc__ = _fill_option_docs(func.__doc__)
    declared = [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                                  annotation=f.type) for f in fields(SolverOptions)]
    rest = [] if params[-1].name == "option_overrides" else [params[-1]]
    func.__signature__ = sig.replace(parameters=params[:-1] + declared + rest)  # type: ignore[attr-defined]
    return func


def _fill_option_docs(doc: str) -> str:
    """``doc`` with the placeholders of :func:`takes_solver_options` filled in."""
    doc = doc.replace("{solver_option_names}", ", ".join(f"``{f.name}``" for f in fields(SolverOptions)))
    lines = []
    for line in doc.split("\n"):
        if line.strip() == "{solver_options}":
            pad = line[:len(line) - len(line.lstrip())]
            for f in fields(SolverOptions):
                lines += [pad + f.name] + textwrap.wrap(option_help(f.name), 88, initial_indent=pad + "    ",
                                                        subsequent_indent=pad + "    ")
        else:
            lines.append(line)
    return "\n".join(lines)


# ----------------------------------------------------------------------------- command line
def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def option_help(name: str) -> str:
    """Help text of one solver option: what it is, its unit and its default."""
    f = next(f for f in fields(SolverOptions) if f.name == name)
    unit = "dimensionless" if f.metadata["unit"] == "1" else f.metadata["unit"]
    kind = f.metadata["kind"]
    default = f"{f.default:_}" if kind == "count" else f.default if kind == "choice" else f"{f.default:g}"
    return f"{f.metadata['help']} ({unit}; default {default})"


def _count_text(text: str) -> int | None:
    """The integer a command-line text denotes (``12``, ``10_000``, ``1e6``), or None."""
    import decimal

    text = text.strip()
    try:
        return int(text)
    except ValueError:  # not an integer literal (or over 4300 digits)
        pass
    try:
        d = decimal.Decimal(text.replace("_", ""))
    except decimal.InvalidOperation:
        return None
    if not d.is_finite() or d != d.to_integral_value():
        return None
    if d.adjusted() > 4000:  # beyond every limit; not worth building
        return (1 if d > 0 else -1) * 10**4001
    return int(d)


class FloatRangeError(ValueError):
    """A nonzero number written in text that a float holds only as 0 or inf."""


def float_text(text: str) -> float:
    """``float(text)`` (its ValueError for text that is no number), refusing by a
    :class:`FloatRangeError` a nonzero number that a float holds only as 0 or inf
    (``1e-400``, ``1e400``): it would otherwise be refused, or taken, as that.

    >>> float_text("1e-300")
    1e-300
    """
    x = float(text)
    if x == 0.0 or math.isinf(x):
        try:
            exact = decimal.Decimal(text.strip())
        except decimal.InvalidOperation:
            return x
        if exact.is_finite() and exact != 0:
            raise FloatRangeError(
                f"its magnitude is {'below the smallest' if x == 0.0 else 'above the largest'} a float "
                f"holds ({5e-324 if x == 0.0 else sys.float_info.max:.4g}), so it would be {x!r}")
    return x


def cli_type(flag: str, kind: type) -> Callable[[str], Any]:
    """An argparse ``type=`` for the flag ``flag``: the text as ``kind`` (``int``: also
    ``1e6``, any size; ``float``), refused as "FLAG must be an integer/a number". The range
    is checked after parsing (:func:`check_cli_args`), by the flag's value check."""
    import argparse

    def parse(text: str) -> Any:
        if kind is int:
            value = _count_text(text)
            if value is None:
                raise argparse.ArgumentTypeError(f"{flag} must be an integer, got {text!r}")
            return value
        try:
            return float_text(text)
        except FloatRangeError as exc:
            raise argparse.ArgumentTypeError(f"{flag} must be a number a float holds, got {text!r}: "
                                             f"{exc}") from None
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number, got {text!r}") from None

    parse.__name__ = kind.__name__
    return parse


#: Value checks of the command line's flags that are not solver options, by dest:
#: (flag, check(flag, value)); None (the flag not given) means the default.
CLI_CHECKS: dict[str, tuple[str, Callable[[str, Any], Any]]] = {
    "workers": ("--workers", lambda flag, v: check_count(flag, v, MAX_WORKERS)),
    "chunk": ("--chunk", check_count),
    "transient": ("--transient", lambda flag, v: check_transient(v, flag)),
    "noise_count": ("--noise-count", check_count),
    "noise_bound": ("--noise-bound", lambda flag, v: check_real(
        flag, v, "finite and >= 0 (rad)", lambda x: 0.0 <= x < math.inf)),
}


def check_cli_args(args: Any) -> None:
    """Check the values of a parsed command line (an argparse Namespace) before anything
    runs: the solver options and the flags of :data:`CLI_CHECKS` that it has. A ValueError
    names the flag (``--max-steps``), not the Python keyword."""
    if all(hasattr(args, name) for name in option_names()):
        solver_options_from_args(args)
    for dest, (flag, check) in CLI_CHECKS.items():
        value = getattr(args, dest, None)
        if value is not None:
            check(flag, value)


def add_solver_arguments(parser: Any) -> None:
    """Add ``--rtol``, ``--atol``, ``--hysteresis``, ``--max-steps``, ``--k-max``,
    ``--max-events`` (one per :class:`SolverOptions` field) to an argparse parser; the
    parsed values (defaults included) go to :func:`solver_options_from_args`."""
    group = parser.add_argument_group("solver options")
    for f in fields(SolverOptions):
        if f.metadata["kind"] == "choice":
            group.add_argument(_flag(f.name), dest=f.name, default=f.default, choices=f.metadata["choices"],
                               help=option_help(f.name))
            continue
        group.add_argument(_flag(f.name), dest=f.name, default=f.default, metavar=f.name.upper(),
                           type=cli_type(_flag(f.name), int if f.metadata["kind"] == "count" else float),
                           help=option_help(f.name))


def solver_options_from_args(args: Any) -> SolverOptions:
    """The :class:`SolverOptions` of a command line parsed with :func:`add_solver_arguments`;
    an invalid value is a ValueError naming the flag (``--max-steps must be ...``)."""
    values = {f.name: _check_field(f, getattr(args, f.name), _flag(f.name)) for f in fields(SolverOptions)}
    return SolverOptions(**values)
