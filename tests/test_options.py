"""vibrissa.options: one declaration of the solver options (defaults, rules, CLI flags),
validation that names the field, the API's keywords, and one-way imports."""
from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vibrissa
from vibrissa import _core, options as O
from vibrissa.cli import build_parser, main
from vibrissa.options import SolverOptions, check_transient, check_workers, default_workers
from vibrissa.scenario import Scenario, scenario_fields
from vibrissa.simulation import simulate, simulate_many
from vibrissa.sweeps import backend, sweep, sweep_points
from vibrissa.sweeps.grid import SPECIAL_AXES

FIELDS = {f.name: f for f in dataclasses.fields(SolverOptions)}
NAMES = ("rtol", "atol", "hysteresis", "max_steps", "k_max", "max_events", "coordinates", "method",
         "sliding")
SHORT = Scenario.paper("exploratory", adaptor="dual", t_end=1.0)


# ----------------------------------------------------------------------------- defaults
def test_fields_and_defaults():
    assert tuple(FIELDS) == NAMES
    assert SolverOptions().to_dict() == {"rtol": 1e-6, "atol": 1e-9, "hysteresis": 1e-15,
                                         "max_steps": 10_000_000, "k_max": 1e12,
                                         "max_events": 1_000_000, "coordinates": "auto", "method": "radau5",
                                         "sliding": "on"}
    # the C core has no defaults of its own (they would be a second declaration)
    assert not hasattr(_core, "DEFAULT_HYSTERESIS")
    for f in FIELDS.values():
        assert f.metadata["unit"] and f.metadata["help"] and f.metadata["rule"]


def test_defaults_are_declared_once():
    """No DEFAULT_* copies; every signature that shows an option shows the field's default."""
    import vibrissa.simulation as sim
    import vibrissa.sweeps.api as api

    for module in (sim, api, backend):
        assert not [n for n in vars(module) if n.startswith("DEFAULT_")], module.__name__
    for func in (simulate, simulate_many, sweep, sweep_points, backend.evaluate):
        params = inspect.signature(func).parameters
        assert params["options"].default is None
        for name, f in FIELDS.items():
            assert params[name].default == f.default, (func.__name__, name)
            assert params[name].kind is inspect.Parameter.KEYWORD_ONLY


def test_what_reaches_the_core_is_todays_numbers():
    """simulate() and the sweep backend hand the C core exactly the default numbers (the
    values of the signatures before SolverOptions existed): results are bitwise equal to
    calling the extension with those literals."""
    p = SHORT.to_vector()[None, :]
    code = np.array([SHORT.adaptor_code], dtype=np.int32)
    x0 = SHORT.x0[None, :]
    t_end = np.array([SHORT.t_end])
    t = np.linspace(0.0, 1.0, 51)
    rec = _core.simulate_batch(p, code, x0, t_end, t, 1e-6, 1e-9, 1e-15, 10_000_000, 1e12,
                               1_000_000, 1, stages=3)[0]
    tr = simulate(SHORT, t)
    assert np.frombuffer(rec["x"], dtype=float).reshape(-1, 3)[:, 2].tobytes() == tr.k.tobytes()
    assert rec["stats"] == tr.stats
    met = _core.simulate_batch(p, code, x0, t_end, np.empty(0), 1e-8, 1e-9, 1e-15, 10_000_000,
                               1e12, 1_000_000, 1, transient=0.5, stages=3)[0]
    res = backend.evaluate([SHORT], rtol=1e-8, transient=0.5, workers=1)
    from vibrissa.model import metrics as MET
    observed = [i for i, m in enumerate(MET.METRICS) if m.kind != "counter"]
    assert np.frombuffer(met["metrics"], dtype=float).tobytes() == res.metrics[0, observed].tobytes()


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("changes, match", [
    (dict(rtol=0.0), r"rtol must be in \[2.22e-15, 1\), got 0.0"),
    (dict(rtol=1.0), r"rtol must be in \[2.22e-15, 1\)"),
    (dict(rtol=float("nan")), r"rtol must be in"),
    (dict(atol=0.0), r"atol must be finite and > 0, got 0.0"),
    (dict(atol=float("inf")), r"atol must be finite and > 0"),
    (dict(hysteresis=-1e-12), r"hysteresis must be finite and >= 0"),
    (dict(hysteresis=float("nan")), r"hysteresis must be finite and >= 0"),
    (dict(k_max=0.0), r"k_max must be > 0 \(inf allowed\)"),
    (dict(k_max=float("nan")), r"k_max must be > 0"),
    (dict(max_steps=0), r"max_steps must be a positive integer <= 2\*\*62, got 0"),
    (dict(max_events=-5), r"max_events must be a positive integer <= 2\*\*62"),
    (dict(max_steps=1.5), r"max_steps must be a positive integer .*got 1.5"),
    (dict(max_steps=1e6), r"max_steps must be a positive integer"),  # a float, even if whole
    (dict(max_events=np.float64(3.0)), r"max_events must be a positive integer"),
])
def test_invalid_values_name_the_field_and_the_rule(changes, match):
    with pytest.raises(ValueError, match=match):
        SolverOptions(**changes)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("value", [True, False, np.bool_(True), "1e-6", b"1", None, [1e-6],
                                   np.array([1e-6]), 1 + 2j])
def test_bools_strings_and_other_types_are_refused(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be "):
        SolverOptions(**{name: value})


def test_huge_ints_are_refused_clearly():
    assert SolverOptions(max_steps=2**62, max_events=2**62).max_steps == 2**62
    for value in (2**62 + 1, 2**63, 10**30):
        with pytest.raises(ValueError, match=r"max_steps must be a positive integer <= 2\*\*62, got .*too large"):
            SolverOptions(max_steps=value)
    # too large even to print (Python refuses str() of ints over 4300 digits)
    with pytest.raises(ValueError, match=r"max_events .* an integer of about 5001 digits"):
        SolverOptions(max_events=10**5000)
    for name in ("rtol", "atol", "hysteresis", "k_max"):
        with pytest.raises(ValueError, match=rf"{name} must be a real number.*too large for a float"):
            SolverOptions(**{name: 10**400})
    # big ints that fit a float are numbers like any other
    assert SolverOptions(k_max=10**300).k_max == 1e300


def test_numpy_scalars_and_0d_arrays_are_accepted_as_python_numbers():
    o = SolverOptions(rtol=np.float64(1e-7), atol=np.array(1e-10), hysteresis=np.float32(0.0),
                      max_steps=np.int64(1000), k_max=np.array(np.inf), max_events=np.array(7, dtype=np.uint16))
    assert o == SolverOptions(rtol=1e-7, atol=1e-10, hysteresis=0.0, max_steps=1000, k_max=math.inf,
                              max_events=7)
    for name in NAMES:
        if FIELDS[name].metadata["kind"] != "choice":
            assert type(getattr(o, name)) is (int if name.startswith("max_") else float)
    assert type(SolverOptions(coordinates=np.str_("tube")).coordinates) is str
    assert type(SolverOptions(k_max=5).k_max) is float


def test_replace_to_dict_from_dict():
    o = SolverOptions(rtol=1e-8, k_max=math.inf)
    assert o.replace(hysteresis=0.0) == SolverOptions(rtol=1e-8, k_max=math.inf, hysteresis=0.0)
    assert o.replace() is o
    assert SolverOptions.from_dict(o.to_dict()) == o
    assert SolverOptions.from_dict(json.loads(json.dumps(o.to_dict()))) == o
    assert SolverOptions.from_dict({"atol": 1e-12}) == SolverOptions(atol=1e-12)
    with pytest.raises(ValueError, match=r"unknown options 'tol', 'hyst'"):
        SolverOptions.from_dict({"rtol": 1e-6, "tol": 1, "hyst": 2})
    with pytest.raises(ValueError, match="needs a mapping"):
        SolverOptions.from_dict([("rtol", 1e-6)])
    with pytest.raises(TypeError, match=r"unknown option 'k_cap'"):
        o.replace(k_cap=1.0)
    with pytest.raises(ValueError, match="rtol must be in"):
        o.replace(rtol=5.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.rtol = 1e-3  # type: ignore[misc]
    assert hash(o) == hash(SolverOptions(rtol=1e-8, k_max=math.inf))


def test_workers_and_transient():
    assert check_workers(None) == default_workers() >= 1
    assert check_workers(np.int64(3)) == 3 and type(check_workers(np.int64(3))) is int
    for bad in (0, -1, True, 1.5, "2", 2**31, 10**5000):
        with pytest.raises(ValueError, match=r"^workers must be a positive integer <= 2\*\*31 - 1"):
            check_workers(bad)
    assert check_transient(0) == 0.0 and check_transient(np.array(2.5)) == 2.5
    for bad in (-1.0, math.nan, math.inf, "5", True, 10**400):
        with pytest.raises(ValueError, match=r"^transient must be"):
            check_transient(bad)
    with pytest.raises(ValueError, match="transient must be finite and >= 0"):
        backend.evaluate([SHORT], transient=-1.0)


# ----------------------------------------------------------------------------- the API
def test_options_object_equals_keywords_bitwise():
    t = np.linspace(0.0, 1.0, 101)
    a = simulate(SHORT, t, options=SolverOptions(rtol=1e-8))
    b = simulate(SHORT, t, rtol=1e-8)
    c = simulate(SHORT, t, 1e-8)                        # positional, as before SolverOptions
    d = simulate(SHORT, t, SolverOptions(rtol=1e-8))    # the options object positionally
    for other in (b, c, d):
        for name in ("phi", "dphi", "k", "e", "u", "entries", "exits", "exponent_switches"):
            assert getattr(a, name).tobytes() == getattr(other, name).tobytes(), name
        assert a.stats == other.stats
    assert a.options == SolverOptions(rtol=1e-8).to_dict()
    # keywords override the object; positional rtol, atol keep their old places
    e = simulate(SHORT, t, options=SolverOptions(rtol=1e-8), atol=1e-12, hysteresis=1e-7)
    f = simulate(SHORT, t, 1e-8, 1e-12, hysteresis=1e-7)
    assert e.k.tobytes() == f.k.tobytes() and e.options == f.options
    assert e.options == {**SolverOptions().to_dict(), "rtol": 1e-8, "atol": 1e-12, "hysteresis": 1e-7}
    many = simulate_many([SHORT], t, SolverOptions(rtol=1e-8), workers=1)
    assert many[0].k.tobytes() == a.k.tobytes()
    assert simulate_many([SHORT], t, rtol=1e-8, workers=1)[0].k.tobytes() == a.k.tobytes()


def test_unknown_keywords_and_wrong_options_are_type_errors():
    with pytest.raises(TypeError, match=r"simulate\(\) got unknown options 'rtl', 'k_cap'"):
        simulate(SHORT, rtl=1e-6, k_cap=1.0)
    with pytest.raises(TypeError, match=r"simulate_many\(\) got unknown option 'nthreads'"):
        simulate_many([SHORT], nthreads=2)
    with pytest.raises(TypeError, match=r"sweep_points\(\) got unknown option 'gamma'"):
        sweep_points([SHORT], gamma=[1.0])
    with pytest.raises(TypeError, match=r"evaluate\(\) got unknown option 'tol'"):
        backend.evaluate([SHORT], tol=1e-6)
    with pytest.raises(TypeError, match=r"options must be a vibrissa.SolverOptions .*from_dict"):
        simulate(SHORT, options={"rtol": 1e-8})
    with pytest.raises(TypeError, match=r"options must be a vibrissa.SolverOptions or None, got str"):
        sweep(SHORT, options="fast", gamma=[1.0])
    with pytest.raises(TypeError, match=r"multiple values for 'rtol'"):
        simulate(SHORT, None, 1e-8, rtol=1e-7)
    with pytest.raises(TypeError, match=r"at most 2 positional tolerances"):
        simulate(SHORT, None, 1e-8, 1e-11, 1e-10)
    with pytest.raises(TypeError, match=r"positional tolerances only"):
        simulate(SHORT, None, SolverOptions(), 1e-11)
    # invalid values through the keywords: ValueError naming the field
    with pytest.raises(ValueError, match=r"max_steps must be a positive integer <= 2\*\*62"):
        simulate(SHORT, max_steps=2**70)
    with pytest.raises(ValueError, match=r"^workers must be"):
        simulate_many([SHORT], workers=2**40)


def test_option_names_do_not_clash_with_sweep_axes():
    """sweep(**kwargs) tells solver options from axes by name."""
    assert not set(NAMES) & (set(scenario_fields()) | set(SPECIAL_AXES))


def test_sweep_records_the_options(tmp_path):
    ds = sweep(SHORT, gamma=[10.0, 20.0], k_max=math.inf, rtol=1e-7, transient=0.25, workers=1,
               out=tmp_path / "s.nc")
    want = SolverOptions(rtol=1e-7, k_max=math.inf)
    assert SolverOptions.from_dict(json.loads(ds.attrs["solver"])) == want
    manifest = json.loads(ds.attrs["sweep_manifest"])
    assert manifest["options"] == want.to_dict() and manifest["transient"] == 0.25
    assert (ds.attrs["rtol"], ds.attrs["hysteresis"], ds.attrs["transient"]) == (1e-7, 1e-15, 0.25)
    again = sweep(SHORT, gamma=[10.0, 20.0], options=want, transient=0.25, workers=2,
                  out=tmp_path / "s.nc", resume=True)   # the same sweep: nothing to compute
    assert again.e_rms.values.tobytes() == ds.e_rms.values.tobytes()
    with pytest.raises(ValueError, match=r"refusing to resume .*options.atol"):
        sweep(SHORT, gamma=[10.0, 20.0], options=want.replace(atol=1e-10), transient=0.25,
              out=tmp_path / "s.nc", resume=True)


# ----------------------------------------------------------------------------- command line
def _subparser(name):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices[name]


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_cli_flags_are_the_api_names(command):
    p = _subparser(command)
    by_flag = {s: a for a in p._actions for s in a.option_strings}
    for name, f in FIELDS.items():
        flag = "--" + name.replace("_", "-")
        action = by_flag[flag]
        assert action.dest == name and action.default == f.default
        unit = "dimensionless" if f.metadata["unit"] == "1" else f.metadata["unit"]
        assert unit in action.help and "default" in action.help, action.help
    assert "--k-cap" not in by_flag
    args = p.parse_args(["--max-steps", "5", "--k-max", "inf", "--hysteresis", "0"]
                        + (["--out", "x.zarr"] if command == "sweep" else []))
    assert O.solver_options_from_args(args) == SolverOptions(max_steps=5, k_max=math.inf, hysteresis=0.0)
    with pytest.raises(SystemExit):
        p.parse_args(["--k-cap", "1"])


def test_cli_transient_help_has_unit_and_default():
    action = next(a for a in _subparser("sweep")._actions if "--transient" in a.option_strings)
    assert action.default == O.T_TRANSIENT and "(s; default 5)" in action.help


def test_cli_simulate_uses_the_options(tmp_path, capsys):
    sc = SHORT.replace(t_end=0.3)
    path = tmp_path / "s.json"
    path.write_text(sc.to_json())
    out = tmp_path / "t.npz"
    assert main(["simulate", "--scenario", str(path), "--rtol", "1e-8", "--hysteresis", "1e-7",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    saved = vibrissa.Trajectory.load(out)
    assert saved.options == SolverOptions(rtol=1e-8, hysteresis=1e-7).to_dict()
    assert saved.k.tobytes() == simulate(sc, rtol=1e-8, hysteresis=1e-7).k.tobytes()
    assert main(["simulate", "--scenario", str(path), "--rtol", "2"]) == 2
    assert "rtol must be in [2.22e-15, 1), got 2.0" in capsys.readouterr().err
    assert main(["simulate", "--scenario", str(path), "--max-steps", "10"]) == 1  # the run stops: its status
    assert "max_steps" in capsys.readouterr().err


# ----------------------------------------------------------------------------- imports
def _vibrissa_imports(module) -> set[str]:
    """Every vibrissa module a module's source imports, at the top or inside functions."""
    tree = ast.parse(Path(inspect.getsourcefile(module)).read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in found if m.startswith("vibrissa")}


def test_imports_go_one_way():
    import vibrissa.simulation as sim
    import vibrissa.sweeps.api as api
    import vibrissa.sweeps.grid as grid
    import vibrissa.sweeps.store as store

    assert _vibrissa_imports(O) <= {"vibrissa.metrics", "vibrissa.metrics.T_TRANSIENT"}
    assert not {m for m in _vibrissa_imports(sim) if m.startswith("vibrissa.sweeps")}
    for module in (backend, grid, store):
        assert not {m for m in _vibrissa_imports(module)
                    if m.startswith(("vibrissa.sweeps.api", "vibrissa.sweeps.cli", "vibrissa.sweeps.plot"))}
    assert "vibrissa.sweeps.cli" not in _vibrissa_imports(api)


def test_importing_simulation_does_not_import_the_sweeps():
    code = ("import sys, vibrissa.simulation; "
            "print(sorted(m for m in sys.modules if m.startswith('vibrissa.sweeps')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    for first in ("vibrissa.sweeps.backend", "vibrissa.sweeps.store", "vibrissa.sweeps.cli",
                  "vibrissa.options", "vibrissa.sweeps"):
        subprocess.run([sys.executable, "-c", f"import {first}"], check=True)


def test_coordinates_choose_the_chart_of_every_run():
    """coordinates='auto' is each adaptor's declared chart; a chart name applies to every
    adaptor (the same physical law in other state coordinates: results agree to the
    tolerance, not bitwise); anything else is refused naming the choices."""
    sc = Scenario.paper("exploratory", "monotone", t_end=2.0)
    auto, tube, phys = (simulate(sc, rtol=1e-9, coordinates=c) for c in ("auto", "tube", "physical"))
    assert auto.k.tobytes() == phys.k.tobytes()          # monotone declares the physical chart
    assert auto.options["coordinates"] == "auto"
    dual = sc.replace(adaptor="dual", t_end=0.1)
    # the dual adaptor declares the tube chart (its slide mode another: off here)
    assert (simulate(dual, coordinates="auto", sliding="off").k.tobytes()
            == simulate(dual, coordinates="tube", sliding="off").k.tobytes())
    assert abs(phys.k[-1] - tube.k[-1]) <= 1e-7 * tube.k[-1]
    assert len(phys.entries) == len(tube.entries)
    with pytest.raises(ValueError, match=r"coordinates must be one of auto, physical, tube"):
        SolverOptions(coordinates="polar")
    with pytest.raises(ValueError, match=r"coordinates must be one of"):
        SolverOptions(coordinates=1.0)
