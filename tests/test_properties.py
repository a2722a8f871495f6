"""Property-based tests (hypothesis) of every public entry point's input handling.

Oracle, for any input: a finite result, or a ValueError/TypeError whose message names a
field (or flag) and says what it must be, or a SimulationError with a status name as its
reason; never anything else. The command line (``vibrissa.cli.main`` with random argument
lists) exits 0, 1 (a run that stopped with a status) or 2, never with a traceback; an
exit 2 is one line on stderr, an exit 1 one line and the partial trajectory's path.

Runs stay tiny: scenarios have horizons of at most 0.2 s, valid ``max_steps`` and
``max_events`` are small, the CLI's runs are capped the same way (the heavy entry points
are wrapped to cap their limits; ``reproduce`` is stubbed), sweeps have at most 27 points.

The default run draws a few hundred examples (profile ``vibrissa``, derandomized so that
CI sees the same examples every time); the ``slow`` tests draw >= 5000 (profile
``vibrissa-slow``, random). Outcome counts are printed at the end of the pytest run
(``tests/conftest.py``).
"""
from __future__ import annotations

import dataclasses

import collections
import contextlib
import io
import json
import math
import os
import re
import tempfile
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vibrissa
from vibrissa import Scenario, SimulationError, SolverOptions, Trajectory
from vibrissa import _core
from vibrissa.model.parameters import ADAPTORS
from vibrissa.options import option_names
from vibrissa.scenario import PAPER_MODES, scenario_fields

settings.register_profile("vibrissa", deadline=None, database=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                 HealthCheck.filter_too_much])
settings.register_profile("vibrissa-slow", parent=settings.get_profile("vibrissa"), derandomize=False)

#: Examples per property: (default run, slow run).
EXAMPLES = {"scenario": (90, 1500), "json": (50, 800), "options": (50, 700), "simulate": (80, 1000),
            "simulate_many": (20, 300), "sweep": (20, 300), "cli": (50, 700)}

#: Outcome counts per property, printed by tests/conftest.py.
PROPERTY_OUTCOMES: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)

FIELDS = tuple(scenario_fields())
#: Words a refusal may name: fields, options, arguments, flags.
NAMES = set(FIELDS) | set(option_names()) | {
    "t_eval", "workers", "metrics", "transient", "scenario", "scenarios", "mode", "options",
    "chunk", "noise_seed", "noise", "count", "bound", "band", "seed", "out", "resume",
    "overwrite", "sweep axis", "axis", "base", "simulate", "simulate_many", "sweep", "SolverOptions",
    "Scenario", "progress"}
_NAME_RE = re.compile(r"(--[a-z][a-z-]*|\b(?:" + "|".join(sorted(map(re.escape, NAMES), key=len, reverse=True)) + r")\b)")
STATUS = set(_core.STATUS_NAMES) - {"ok"}

# valid limits are small: every run stays short whatever else is drawn
SMALL_STEPS = 20_000
SMALL_EVENTS = 2_000


_RULE_WORDS = ("must", "no field", "unknown", "got", "exclude", "needs", "takes", "repeats",
               "is empty", "is not", "invalid", "at most", "refusing")


def _names_a_field(message: str) -> bool:
    """The message names a field, option or flag and says what is wrong with it."""
    return bool(_NAME_RE.search(message)) and any(w in message for w in _RULE_WORDS)


def _finite_trajectory(traj: Trajectory) -> None:
    for name in ("t", "phi", "dphi", "k", "e", "u"):
        assert np.all(np.isfinite(getattr(traj, name))), name
    assert traj.status == "ok"


def outcome(prop: str, call):
    """Run ``call`` under the oracle; count and return the outcome's label."""
    try:
        result = call()
    except SimulationError as exc:
        assert exc.reason in STATUS, exc.reason
        assert exc.trajectory is not None and math.isfinite(exc.t)
        label = f"SimulationError({exc.reason})"
    except (ValueError, TypeError) as exc:
        assert _names_a_field(str(exc)), f"{type(exc).__name__} naming no field: {exc}"
        assert "Traceback" not in str(exc)
        label = f"{type(exc).__name__} (refused)"
    else:
        label = "ok"
        if isinstance(result, Trajectory):
            _finite_trajectory(result)
        elif isinstance(result, list):
            for r in result:
                if isinstance(r, SimulationError):
                    assert r.reason in STATUS
                else:
                    _finite_trajectory(r)
            label = f"ok ({sum(isinstance(r, SimulationError) for r in result)} of {len(result)} failed)"
    PROPERTY_OUTCOMES[prop][label] += 1
    return label


# ----------------------------------------------------------------------------- strategies
huge_ints = st.sampled_from([2**31, 2**62 + 1, 2**63, 2**64, 10**30, 10**400, -(2**63) - 1])
numpy_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(np.float64),
    st.integers(-(2**63), 2**63 - 1).map(np.int64),
    st.floats(-1e3, 1e3).map(np.float32),
    st.floats(-1e3, 1e3).map(np.array),           # 0-d arrays
    st.booleans().map(np.bool_),
)
junk = st.one_of(
    st.none(), st.booleans(), st.text(max_size=6), st.binary(max_size=3),
    st.sampled_from(["1.0", "nan", "dual", "passive", "", "1e400"]),
    st.complex_numbers(max_magnitude=10.0), huge_ints,
    st.lists(st.floats(-1, 1), max_size=3), st.just(np.array([1.0, 2.0])), st.just(np.array(["dual", "decay"])),
    st.just({"a": 1}), st.just(object()),
)
any_value = st.one_of(junk, numpy_numbers, st.integers(), st.floats())


def weighted(common: st.SearchStrategy, rare: st.SearchStrategy, one_in: int = 10) -> st.SearchStrategy:
    """``rare`` about once in ``one_in`` draws, else ``common``."""
    return st.integers(0, one_in - 1).flatmap(lambda i: rare if i == 0 else common)


def near(default: float) -> st.SearchStrategy:
    """Plausible values around a field's default, sometimes an edge value."""
    scale = abs(default) or 1.0
    typical = st.floats(0.1, 10.0).map(lambda f: default * f if default else f - 5.0)
    edge = st.sampled_from([0.0, -scale, scale * 1e-12, scale * 1e12, 5e-324, 1e-300, 1e300])
    return weighted(typical | typical.map(np.float64) | typical.map(np.array), edge, 8)


def plausible(name: str) -> st.SearchStrategy:
    if name == "adaptor":
        return st.sampled_from(ADAPTORS).flatmap(lambda a: st.sampled_from([a, np.str_(a), np.array(a)]))
    if name in ("allow_noise_over_bound", "allow_not_class2"):
        return st.booleans() | st.booleans().map(np.bool_)
    if name == "plant":
        return st.sampled_from(["rod", "elastic:2", "elastic:3"])
    if name == "plant_params":
        return st.dictionaries(st.sampled_from(["k_bend", "d_bend"]), st.floats(0.0, 0.1), max_size=2)
    if name == "noise":  # sum |a_i| <= 0.16 < lam
        triple = st.tuples(st.floats(-0.04, 0.04), st.floats(0.0, 200.0), st.floats(-4, 4))
        return (st.lists(triple, max_size=4).map(tuple) | st.lists(triple, min_size=1, max_size=4).map(np.array)
                | st.lists(triple.map(list), max_size=4))
    if name == "t_end":  # keep runs short
        return st.floats(1e-6, 0.2) | st.sampled_from([5e-324, 1e-300, 1e-12])
    return near(getattr(Scenario(), name))


def mistake(name: str) -> st.SearchStrategy:
    """A value of the wrong type or out of range for the field ``name``."""
    if name == "noise":
        bad = st.lists(st.one_of(st.lists(any_value, max_size=4), st.tuples(any_value, any_value, any_value)),
                       min_size=1, max_size=3)
        return junk | bad | st.lists(st.tuples(st.floats(), st.floats(), st.floats()), min_size=1, max_size=2)
    if name == "t_end":
        return st.sampled_from([0.0, -1.0, math.inf, math.nan, 10**400]) | junk
    return junk | numpy_numbers.filter(lambda v: not _realish(v) or name != "t_end") | huge_ints | st.floats()


@st.composite
def with_mistakes(draw, names, plausible_of, mistake_of, mistakes=(0, 0, 0, 1, 1, 2)):
    """Keyword arguments: plausible values for a random subset of ``names``, then some of
    them (a number drawn from ``mistakes``) replaced by a mistake."""
    names = sorted(names)
    present = draw(st.lists(st.sampled_from(names), unique=True, max_size=len(names)))
    out = {k: draw(plausible_of(k)) for k in present}
    for _ in range(draw(st.sampled_from(mistakes))):
        k = draw(st.sampled_from(names))
        out[k] = draw(mistake_of(k))
    return out


def _realish(v) -> bool:
    try:
        return not isinstance(v, (bool, np.bool_)) and np.isreal(v) and math.isfinite(float(v))
    except (TypeError, ValueError, OverflowError):
        return False


scenario_kwargs = with_mistakes(FIELDS, plausible, mistake)


@st.composite
def short_scenarios(draw) -> Scenario:
    """Valid scenarios with short horizons (anything the validation lets through)."""
    mode = draw(st.sampled_from(sorted(PAPER_MODES)))
    adaptor = draw(st.sampled_from(ADAPTORS))
    changes = draw(st.fixed_dictionaries({}, optional={
        name: near(getattr(Scenario(), name)) for name in
        ("gamma", "sigma", "t_d", "lam", "dual_switch", "kappa", "k0", "phi0", "dphi0", "gust_time",
         "gust_width", "F_amp", "m", "c", "d")}))
    noise = draw(weighted(st.just(()), plausible("noise"), 3))
    t_end = draw(plausible("t_end"))
    try:
        return Scenario.paper(mode, adaptor, t_end=t_end, noise=noise, **changes)
    except ValueError:
        return Scenario.paper(mode, adaptor, t_end=t_end)


OPTION_PLAUSIBLE = {
    "rtol": st.floats(1e-10, 1e-2), "atol": st.floats(1e-12, 1e-6), "hysteresis": st.floats(0.0, 1e-6),
    "max_steps": st.integers(1, SMALL_STEPS) | st.integers(1, SMALL_STEPS).map(np.int64),
    "k_max": st.floats(1e-3, 1e12) | st.just(math.inf),
    "max_events": st.integers(1, SMALL_EVENTS) | st.integers(1, SMALL_EVENTS).map(np.array),
    "coordinates": st.sampled_from(["auto", "physical", "tube"]) | st.sampled_from(["tube"]).map(np.str_),
}
OPTION_MISTAKES = {
    "rtol": st.sampled_from([0.0, 1.0, 5.0, 1e-20, -1e-6]) | st.floats() | junk | numpy_numbers,
    "atol": st.sampled_from([0.0, -1.0, math.inf]) | st.floats() | junk,
    "hysteresis": st.sampled_from([-1e-12, math.nan, math.inf]) | junk,
    "max_steps": st.sampled_from([0, -1, 1.5, 1e6, 2**62 + 1, 2**63, 10**400]) | huge_ints | junk,
    "k_max": st.sampled_from([0.0, -1.0, math.nan, -math.inf]) | junk,
    "max_events": st.sampled_from([0, -5, 2.0, 2**64]) | huge_ints | junk,
    "coordinates": st.sampled_from(["", "Tube", "polar", None, 1.0]) | junk,
}
option_kwargs = with_mistakes(tuple(OPTION_PLAUSIBLE), OPTION_PLAUSIBLE.__getitem__, OPTION_MISTAKES.__getitem__)
#: for the runs: mostly valid options, so that most examples integrate
run_option_kwargs = with_mistakes(tuple(OPTION_PLAUSIBLE), OPTION_PLAUSIBLE.__getitem__,
                                  OPTION_MISTAKES.__getitem__, mistakes=(0, 0, 0, 0, 0, 1))

t_eval_mistakes = st.one_of(
    st.lists(st.floats(), min_size=1, max_size=4),
    st.lists(st.floats(0.0, 0.3), min_size=2, max_size=6),  # unsorted, beyond t_end
    st.lists(st.floats(0.0, 0.1), min_size=1, max_size=4).map(lambda v: np.array(sorted(v)) + 0j),
    st.lists(st.floats(0.0, 0.1), min_size=1, max_size=4).map(lambda v: np.ma.masked_array(sorted(v))),
    st.lists(st.sampled_from([0, 10**400, "0.1", True, None, 1j]), min_size=1, max_size=3),
    st.just(np.zeros((2, 2))), st.just([0.0, [0.1]]), junk,
)


@st.composite
def t_evals_for(draw, t_end: float):
    """None, sorted times in [0, t_end] (as list or array, ints too), or a mistake."""
    good = st.one_of(
        st.none(),
        st.lists(st.floats(0.0, 1.0), max_size=6).map(lambda v: sorted(x * t_end for x in v)),
        st.lists(st.floats(0.0, 1.0), min_size=1, max_size=6).map(lambda v: np.array(sorted(v)) * t_end),
        st.just([0]), st.just(np.array([], dtype=float)))
    return draw(weighted(good, t_eval_mistakes, 4))


@st.composite
def simulate_calls(draw):
    scenario = draw(weighted(short_scenarios(), any_value, 10))
    t_end = scenario.t_end if isinstance(scenario, Scenario) else 0.1
    return (scenario, draw(t_evals_for(t_end)), draw(run_option_kwargs),
            draw(weighted(st.booleans() | st.booleans().map(np.bool_), junk, 8)),
            draw(weighted(st.floats(0.0, 1.0), junk | st.sampled_from([-1.0, math.nan, 10**400]), 8)))


@st.composite
def simulate_many_calls(draw):
    scenarios = draw(weighted(st.lists(short_scenarios(), max_size=3),
                              st.lists(short_scenarios() | any_value, min_size=1, max_size=2)
                              | short_scenarios() | junk, 5))
    t_end = min((s.t_end for s in scenarios if isinstance(s, Scenario)), default=0.1) \
        if isinstance(scenarios, list) else 0.1
    workers = draw(weighted(st.sampled_from([None, 1, 2, np.int64(2), np.array(1)]),
                            st.sampled_from([0, -1, 2**31, 10**400, True, 1.5, "2"]) | junk, 6))
    return scenarios, draw(t_evals_for(t_end)), draw(run_option_kwargs), workers


def _capped(options: SolverOptions | None) -> SolverOptions:
    options = options or SolverOptions()
    return options.replace(max_steps=min(options.max_steps, SMALL_STEPS),
                           max_events=min(options.max_events, SMALL_EVENTS))


# ----------------------------------------------------------------------------- properties
def _scenario_property(kwargs):
    def call():
        s = Scenario(**kwargs)
        for f in FIELDS:
            v = getattr(s, f)
            assert type(v) is {"adaptor": str, "allow_noise_over_bound": bool, "noise": tuple, "plant": str,
                             "plant_params": tuple, "allow_not_class2": bool}.get(f, float), f
        assert np.all(np.isfinite(s.to_vector()))
        assert Scenario.from_json(s.to_json()) == s
        assert Scenario.from_dict(s.to_dict()) == s
        assert s.replace() == s
        return s
    outcome("scenario", call)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=8)


@st.composite
def json_texts(draw) -> str:
    kind = draw(st.integers(0, 3))
    if kind == 0:  # any JSON value
        return json.dumps(draw(json_values))
    if kind == 1:  # objects with real field names and JSON values
        return json.dumps(draw(st.dictionaries(st.sampled_from(FIELDS + ("colour",)),
                                               json_values | st.floats(0.01, 10), max_size=4)))
    if kind == 2:  # a valid scenario's JSON with one value replaced
        d = Scenario().to_dict()
        d[draw(st.sampled_from(FIELDS))] = draw(json_values)
        return json.dumps(d)
    return draw(st.text(max_size=20))  # mostly not JSON


def _json_property(text):
    def call():
        s = Scenario.from_json(text)
        assert Scenario.from_json(s.to_json()) == s
        return s
    outcome("json", call)


def _options_property(kwargs):
    def call():
        o = SolverOptions(**kwargs)
        assert SolverOptions.from_dict(json.loads(json.dumps(o.to_dict()))) == o
        kinds = {f.name: f.metadata["kind"] for f in dataclasses.fields(SolverOptions)}
        for name, v in o.to_dict().items():
            assert type(v) is {"count": int, "choice": str, "real": float}[kinds[name]]
        return o
    outcome("options", call)


def _simulate_property(scenario, t_eval, kwargs, metrics, transient):
    def call():
        return vibrissa.simulate(scenario, t_eval, metrics=metrics, transient=transient, **kwargs)
    label = outcome("simulate", call)
    if label == "ok" and metrics is True:
        pass  # metrics of a finished run: numbers or NaN (empty windows), checked by test_metrics


def _simulate_many_property(scenarios, t_eval, kwargs, workers):
    outcome("simulate_many", lambda: vibrissa.simulate_many(scenarios, t_eval, workers=workers, **kwargs))


AXIS_VALUES = {
    "gamma": st.floats(1.0, 200.0), "sigma": st.floats(0.01, 1.0), "t_d": st.floats(1e-3, 2.0),
    "lam": st.floats(0.05, 0.5), "kappa": st.floats(0.1, 2.0), "t_end": st.floats(1e-3, 0.02),
    "adaptor": st.sampled_from(ADAPTORS), "mode": st.sampled_from(sorted(PAPER_MODES)),
    "noise_seed": st.integers(0, 5),
}


@st.composite
def sweep_calls(draw):
    """A base, up to 3 axes of up to 3 values (<= 27 points of <= 0.02 s) and the other
    arguments: mostly valid, with mistakes now and then."""
    names = draw(st.lists(st.sampled_from(sorted(AXIS_VALUES)), max_size=3, unique=True))
    axes = {name: draw(st.lists(AXIS_VALUES[name], min_size=1, max_size=3, unique=True)) for name in names}
    if draw(st.integers(0, 2)) == 0:  # a mistake in the axes
        name = draw(st.sampled_from(sorted(AXIS_VALUES) + ["gama", "rtol", "max_steps", "noise"]))
        axes[name] = draw(st.one_of(
            st.lists(any_value | st.sampled_from(["passive", "fast", -1.0, 0.0]), max_size=3),
            st.just(np.array([[1.0]])), st.just(range(1, 3)), st.just([1.0, 1.0]), junk))
        if name == "t_end" and isinstance(axes[name], (list, range)) and any(
                _realish(v) and float(v) > 0.02 for v in axes[name]):
            axes[name] = [0.01]
    base = draw(weighted(st.sampled_from([Scenario(t_end=0.01), Scenario.paper("foveal", "dual", t_end=0.01),
                                          Scenario(t_end=0.01).to_dict()]),
                         st.sampled_from([5, None, "x", {"m": -1.0}, {"colour": 1}]), 6))
    good_noise = dict(bound=0.01, band=(10, 100), count=2) if "noise_seed" in axes else None
    kwargs = dict(
        workers=draw(weighted(st.sampled_from([None, 1, 2]), st.sampled_from([0, 2**31, True, "2", 1.5]), 6)),
        chunk=draw(weighted(st.sampled_from([None, 1, 5]), st.sampled_from([0, -1, 2**63, 1.5]), 6)),
        transient=draw(weighted(st.sampled_from([0.0, 0.005, 5.0]),
                                st.sampled_from([-1.0, math.nan, "5", 10**400]), 6)),
        noise=draw(weighted(st.just(good_noise),
                            st.sampled_from([dict(bound=-1, band=(10, 100), count=2), {"bound": 0.01}, 5,
                                             dict(bound=0.01, band=(10, 100), count=True)]), 6)))
    return base, axes, kwargs


def _sweep_property(base, axes, kwargs):
    def call():
        ds = vibrissa.sweep(base, options=SolverOptions(max_steps=SMALL_STEPS, max_events=SMALL_EVENTS),
                            **kwargs, **axes)
        status = ds.status.values
        assert status.size <= 27
        assert set(np.unique(status)) <= set(range(len(_core.STATUS_NAMES)))
        ok = status == 0
        assert np.all(np.isfinite(ds.k_final.values[ok]))
        return ds
    outcome("sweep", call)


# ----------------------------------------------------------------------------- the CLI
def _files(tmp: str) -> None:
    with open(os.path.join(tmp, "s.json"), "w") as f:
        f.write(Scenario.paper("passive", "decay", t_end=0.02).to_json())
    for name, text in (("five.json", "5"), ("null.json", "null"), ("noise.json", '{"noise": 5}'),
                       ("bad.json", "{"), ("x.txt", "not a sweep"),
                       ("huge.json", '{"a": 1e300, "c": 1e300, "t_end": 0.01}'),
                       ("tiny.json", '{"m": 1e-300, "t_end": 0.01}')):
        with open(os.path.join(tmp, name), "w") as f:
            f.write(text)


FLAGS = ["--mode", "--adaptor", "--scenario", "--out", "--rtol", "--atol", "--hysteresis",
         "--max-steps", "--k-max", "--max-events", "--json", "--gamma", "--sigma", "--t-d", "--t-end",
         "--lam", "--noise-seed", "--noise-bound", "--noise-band", "--noise-count", "--workers",
         "--chunk", "--transient", "--resume", "--overwrite", "--quiet", "--x", "--y", "--metric",
         "--fix", "--reduce", "--quick", "--bogus", "-h"]
VALUES = ["passive", "foveal", "exploratory", "dual", "decay", "monotone", "sleepy", "", "0", "1", "-1",
          "2", "1e-8", "1e6", "1.5", "nan", "inf", "-inf", "9223372036854775808", "2147483648",
          "1" + "0" * 30, "1" + "0" * 5000, "abc", "1,2", "0.1,0.2", "1:2:3", "0:1:0", "1:2",
          "1:2:100000000000000000000000", "0.01:0.02:2", "s.json", "five.json", "null.json",
          "noise.json", "bad.json", "nope.json", "huge.json", "tiny.json", "out.npz", "adir", ".", "s.zarr", "s.nc", "x.txt",
          "gamma", "sigma", "gamma=1", "e_rms", "mean", "10,100", "1,2,3"]
COMMANDS = ["analyze", "simulate", "sweep", "plot-sweep", "reproduce", "bogus", "--help"]


@st.composite
def argument_lists(draw) -> list[str]:
    args = [draw(st.sampled_from(COMMANDS))]
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.integers(0, 9))
        if kind < 7:
            args += [draw(st.sampled_from(FLAGS)), draw(st.sampled_from(VALUES))]
        elif kind < 8:
            args.append(draw(st.sampled_from(FLAGS)))
        else:
            args.append(draw(st.sampled_from(VALUES) | st.text(max_size=4)))
    if args[0] == "sweep" and draw(st.booleans()):
        args += ["--out", "s.zarr", "--quiet"]
    if args[0] in ("simulate", "sweep", "analyze") and draw(st.booleans()):
        args += ["--scenario", draw(st.sampled_from(["s.json", "five.json", "noise.json", "nope.json",
                                                      "huge.json", "tiny.json"]))]
    return args


def _cli_property(argv):
    from vibrissa.cli import main
    from vibrissa.sweeps import api as sweep_api
    import vibrissa.simulation as sim

    real_simulate, real_sweep = sim.simulate, sweep_api.sweep

    def simulate(scenario, *a, options=None, **kw):  # capped limits: runs stay short
        return real_simulate(scenario, *a, options=_capped(options), **kw)

    def sweep(base, *a, options=None, **kw):
        return real_sweep(base, *a, options=_capped(options), **kw)

    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        _files(tmp)
        os.chdir(tmp)
        try:
            with mock.patch.object(sim, "simulate", simulate), mock.patch.object(sweep_api, "sweep", sweep), \
                    mock.patch("vibrissa.reproduce.reproduce", lambda out, quick=False: None), \
                    contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main(argv)
                except SystemExit as exc:  # argparse: --help (0) and its errors (2)
                    code = exc.code
        finally:
            os.chdir(cwd)
    text = err.getvalue()
    assert code in (0, 1, 2), (argv, code, text)
    assert "Traceback" not in text, (argv, text)
    lines = text.strip().splitlines()
    if code == 2:
        assert len(lines) == 1 and "error" in lines[0], (argv, text)
    if code == 1:  # a run that stopped: its status, and where its partial trajectory went
        assert "error" in lines[0] and all(l.startswith("wrote ") for l in lines[1:]), (argv, text)
    PROPERTY_OUTCOMES["cli"][f"exit {code}"] += 1


# ----------------------------------------------------------------------------- tests
def _both(name, strategy_args, body):
    """A default test and a slow one (more examples) of the same property."""
    n_default, n_slow = EXAMPLES[name]

    @settings(settings.get_profile("vibrissa"), max_examples=n_default)
    @given(st.tuples(*strategy_args))
    def default(args):
        body(*args)

    @pytest.mark.slow
    @settings(settings.get_profile("vibrissa-slow"), max_examples=n_slow)
    @given(st.tuples(*strategy_args))
    def slow(args):
        body(*args)

    return default, slow


test_scenario_construction, test_scenario_construction_slow = _both(
    "scenario", (scenario_kwargs,), _scenario_property)
test_scenario_json, test_scenario_json_slow = _both("json", (json_texts(),), _json_property)
test_solver_options, test_solver_options_slow = _both("options", (option_kwargs,), _options_property)
test_simulate, test_simulate_slow = _both("simulate", (simulate_calls(),), lambda c: _simulate_property(*c))
test_simulate_many, test_simulate_many_slow = _both(
    "simulate_many", (simulate_many_calls(),), lambda c: _simulate_many_property(*c))
test_sweep_arguments, test_sweep_arguments_slow = _both(
    "sweep", (sweep_calls(),), lambda call: _sweep_property(*call))
test_cli_arguments, test_cli_arguments_slow = _both("cli", (argument_lists(),), _cli_property)


def test_the_oracle_refuses_what_it_should():
    """The oracle itself: an error naming no field, or another exception, fails it."""
    with pytest.raises(AssertionError):
        outcome("self-test", lambda: (_ for _ in ()).throw(ValueError("bad")))
    with pytest.raises(KeyError):
        outcome("self-test", lambda: {}["x"])
    assert outcome("self-test", lambda: Scenario(m=-1.0)) == "ValueError (refused)"
    PROPERTY_OUTCOMES.pop("self-test")
