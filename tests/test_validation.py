"""Every bad input a clear error naming the field and the rule, before anything runs
(issue 13): huge integers, numpy values, wrong types in Scenario fields, noise, JSON,
t_eval, the limits and worker counts, and the command line (exit 2, one line)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vibrissa import Scenario, SolverOptions, simulate, simulate_many
from vibrissa.cli import main
from vibrissa.noise import Noise

SHORT = Scenario.paper("passive", t_end=0.5)


# ----------------------------------------------------------------------------- Scenario fields
@pytest.mark.parametrize("value", [np.float64(0.004), np.float32(0.5), np.int64(2), np.array(0.25),
                                   np.array(3, dtype=np.int8), 7, 10**300])
def test_numpy_and_python_numbers_become_floats(value):
    s = Scenario(a=value)
    assert type(s.a) is float and s.a == float(value)
    assert Scenario.from_json(s.to_json()) == s


@pytest.mark.parametrize("value, shown", [
    (10**400, "an integer of about 401 digits, too large for a float"),
    pytest.param(-(10**5000), "an integer of about 5001 digits", id="minus-10**5000"),
    (True, "True (bool)"), (np.bool_(False), "(bool)"), ("0.004", "'0.004' (str)"),
    (b"1", "(bytes)"), (1 + 0j, "(complex)"), (None, "None (NoneType)"),
    (np.array([0.004]), "(ndarray)"), ([0.004], "(list)"),
])
def test_non_numbers_and_huge_ints_name_the_field(value, shown):
    with pytest.raises(ValueError, match=r"^Scenario\.a must be a real number, finite and > 0, got ") as exc:
        Scenario(a=value)
    assert shown in str(exc.value)


def test_adaptor_numpy_strings_are_strings_and_arrays_are_refused():
    s = Scenario(adaptor=np.array("dual"))
    assert type(s.adaptor) is str and s.adaptor == "dual"
    assert json.loads(s.to_json())["adaptor"] == "dual"  # to_json used to fail
    assert Scenario(adaptor=np.str_("decay")).adaptor == "decay"
    for value in (np.array(["dual", "decay"]), np.array(["dual"]), ["dual"], 1, None, b"dual"):
        with pytest.raises(ValueError, match=r"^Scenario\.adaptor must be one of monotone, decay, dual, got "):
            Scenario(adaptor=value)


def test_allow_noise_over_bound_is_a_bool():
    assert Scenario(allow_noise_over_bound=np.bool_(True)).allow_noise_over_bound is True
    for value in (1, 0, "True", None, np.array([True])):
        with pytest.raises(ValueError, match=r"^Scenario\.allow_noise_over_bound must be True or False, got "):
            Scenario(allow_noise_over_bound=value)


def test_paper_mode_must_be_a_mode_name():
    assert Scenario.paper(np.str_("foveal")).ref_freq == 25.0
    for mode in (["passive"], None, 3, {"passive": 1}):
        with pytest.raises(ValueError, match="^mode must be one of passive, exploratory, foveal, got "):
            Scenario.paper(mode)


# ----------------------------------------------------------------------------- noise
@pytest.mark.parametrize("noise", [None, 5, 0.01, "abc", {"a": 1}, {(0.01, 1.0, 0.0)},
                                   (c for c in [(0.01, 1.0, 0.0)]), np.float64(0.1)])
def test_noise_that_is_not_a_sequence_of_triples_is_refused(noise):
    """Issue 13: noise=None or 5 gave TypeError: 'int' object is not iterable."""
    with pytest.raises(ValueError, match=r"^Scenario\.noise must be a sequence of \(amplitude rad, "
                                         r"omega rad/s, phase rad\) triples, \(\) for no noise, got "):
        Scenario(noise=noise)


@pytest.mark.parametrize("component, shown", [
    (("0.01", 1.0, 0.0), "amplitude must be a real number, finite, got '0.01' (str)"),
    ((0.01, True, 0.0), "omega must be a real number, finite, got True (bool)"),
    ((0.01, 1.0, 10**400), "phase must be a real number, finite, got an integer of about 401 digits"),
    ((0.01, 1.0, 1j), "phase must be a real number"),
    ((0.01, 1.0), "got (0.01, 1.0)"), ("abc", "got 'abc' (str)"), (0.01, "got 0.01"),
])
def test_noise_components_are_triples_of_numbers(component, shown):
    with pytest.raises(ValueError, match=r"^Scenario\.noise\[0\] must be a triple \(amplitude rad, "
                                         r"omega rad/s, phase rad\)") as exc:
        Scenario(noise=(component,))
    assert shown in str(exc.value)


def test_noise_as_arrays_and_lists():
    comps = ((0.01, 2.0, 0.5), (0.02, 3.0, 1.0))
    ref = Scenario(noise=comps)
    assert Scenario(noise=np.array(comps)) == ref
    assert Scenario(noise=[list(c) for c in comps]) == ref
    assert Scenario(noise=[np.array(c) for c in comps]) == ref
    assert Scenario(noise=np.empty((0, 3))).noise == () == Scenario(noise=[]).noise
    assert all(type(v) is float for c in Scenario(noise=np.array(comps)).noise for v in c)


def test_noise_smooth_checks_its_arguments():
    assert len(Noise.smooth(np.float64(0.05), (10, 100), np.int64(2), seed=np.int64(1))) == 2
    for kwargs, match in [(dict(count=True), "count must be an integer in 1..16"),
                          (dict(count=10**30), "count must be an integer in 1..16"),
                          (dict(bound="0.1"), "bound must be a real number"),
                          (dict(bound=10**400), "bound must be a real number.*too large"),
                          (dict(band=5), r"band must be \(omega_lo, omega_hi\)"),
                          (dict(band=("10", "100")), "band must be a real number"),
                          (dict(seed=-1), "seed must be an integer >= 0"),
                          (dict(seed=1.5), "seed must be an integer >= 0"),
                          (dict(seed=True), "seed must be an integer >= 0")]:
        args = dict(bound=0.05, band=(10.0, 100.0), count=3, seed=0) | kwargs
        with pytest.raises(ValueError, match=match):
            Noise.smooth(**args)


# ----------------------------------------------------------------------------- JSON and dicts
@pytest.mark.parametrize("text", ["5", "null", "[1, 2]", '"passive"', "true", "3.5"])
def test_json_that_is_not_an_object_is_refused(text):
    """Issue 13: Scenario.from_json('5') gave TypeError: 'int' object is not iterable."""
    with pytest.raises(ValueError, match=r"^a Scenario must be given as a mapping of its field names "
                                         r"to values \(a JSON object\), got "):
        Scenario.from_json(text)


def test_json_errors_name_the_field():
    with pytest.raises(ValueError, match=r"^Scenario\.noise must be a sequence"):
        Scenario.from_json('{"noise": 5}')
    with pytest.raises(ValueError, match=r"^Scenario\.gamma must be a real number.*'50' \(str\)"):
        Scenario.from_json('{"gamma": "50"}')
    with pytest.raises(ValueError, match=r"^Scenario\.gamma must be finite, got nan"):
        Scenario.from_json('{"gamma": NaN}')
    with pytest.raises(ValueError, match=r"^Scenario\.gamma must be finite, got inf"):
        Scenario.from_json('{"gamma": 1e400}')
    with pytest.raises(ValueError, match=r"^Scenario\.gamma must be a real number.*about 4001 digits"):
        Scenario.from_json('{"gamma": 1' + "0" * 4000 + "}")
    with pytest.raises(ValueError, match="^a Scenario JSON must be valid JSON: "):
        Scenario.from_json("{gamma: 1}")
    with pytest.raises(ValueError, match="^a Scenario JSON must be valid JSON: "):
        Scenario.from_json(b"\xff\xfe")
    with pytest.raises(ValueError, match=r"^Scenario\.from_json needs JSON text"):
        Scenario.from_json(5)
    with pytest.raises(ValueError, match="^Scenario has no field 1"):
        Scenario.from_dict({1: 2, "x": 3})
    assert Scenario.from_json(json.dumps({"noise": [[0.01, 2.0, 0.0]]})).noise == ((0.01, 2.0, 0.0),)


# ----------------------------------------------------------------------------- t_eval
@pytest.mark.parametrize("t_eval, match", [
    (np.array([0.0, 0.25 + 1j]), "got an array of complex numbers"),
    (np.array([0.0, 0.25 + 0j]), "got an array of complex numbers"),
    (np.ma.masked_array([0.0, 0.25], mask=[False, True]), "got a masked array"),
    (np.ma.masked_array([0.0, 0.25]), "got a masked array"),
    ([0.0, 10**400], r"t_eval\[1\] must be a real number, finite, got an integer of about 401 digits"),
    ([0.0, 2**64], r"t_eval must lie in"),
    (["0.1", "0.2"], "got an array of strings"),
    ("0.1", r"got '0.1' \(str\)"),
    ([True, False], "got an array of bools"),
    ([0.1, None], r"t_eval\[1\] must be a real number, finite, got None"),
    (0.25, r"t_eval must be 1-D, got shape \(\)"),
    ((x for x in (0.0, 0.1)), r"t_eval must be None or a 1-D sequence .* \(pass list\(\.\.\.\) or an array\)"),
    ([[0.1, 0.2]], r"t_eval must be 1-D, got shape \(1, 2\)"),
    ([0.1, [0.2, 0.3]], r"t_eval must be None or a 1-D sequence of real times"),
    ({0.1: 1}, r"t_eval must be None or a 1-D sequence of real times"),
    ([0.0, math.nan], "t_eval must be finite"),
    ([0.2, 0.1], "t_eval must be sorted"),
    ([0.0, 0.6], r"t_eval must lie in \[0, t_end\] = \[0, 0.5\] s, got values from 0.0 to 0.6 s"),
])
def test_bad_t_eval_is_refused_clearly(t_eval, match):
    """Issue 13: complex and masked t_eval were accepted silently (the imaginary part and
    the mask dropped), huge ints raised OverflowError, numeric strings were parsed."""
    with pytest.raises(ValueError, match=match):
        simulate(SHORT, t_eval)
    with pytest.raises(ValueError, match=match):
        simulate_many([SHORT], t_eval)


def test_t_eval_of_ints_and_float32_is_fine():
    ref = simulate(SHORT, np.array([0.0, 0.25, 0.5]))
    for t in ([0, 0.25, 0.5], np.array([0.0, 0.25, 0.5], dtype=np.float32), (0, np.float64(0.25), 0.5)):
        assert simulate(SHORT, t).k.tobytes() == ref.k.tobytes()


# ----------------------------------------------------------------------------- the other arguments
@pytest.mark.parametrize("workers", [0, -1, 2**31, 10**400, True, 1.0, "2", np.float64(2.0)])
def test_workers_are_refused_naming_the_field(workers):
    with pytest.raises(ValueError, match="^workers must be a positive integer <= 2\\*\\*31 - 1"):
        simulate_many([SHORT], workers=workers)


def test_workers_as_numpy_ints():
    assert simulate_many([SHORT], workers=np.int64(1))[0].status == "ok"
    assert simulate_many([SHORT], workers=np.array(2))[0].status == "ok"


@pytest.mark.parametrize("name", ["max_steps", "max_events"])
@pytest.mark.parametrize("value", [2**63, 2**62 + 1, 10**400, -(2**63), 2**64])
def test_limits_beyond_c_long_are_refused_before_anything_runs(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be a positive integer <= 2\*\*62, got "):
        simulate(SHORT, **{name: value})
    with pytest.raises(ValueError, match=rf"^{name} must be a positive integer"):
        simulate_many([SHORT], **{name: value})


def test_scenarios_argument_of_simulate_many():
    with pytest.raises(TypeError, match=r"^simulate_many\(\) takes a sequence of scenarios, got one Scenario"):
        simulate_many(SHORT)
    for value in (5, None, "abc", {"m": 1.0}):
        with pytest.raises(TypeError, match=r"^simulate_many\(\) scenarios must be a sequence of vibrissa.Scenario"):
            simulate_many(value)
    with pytest.raises(ValueError, match=r"^scenarios\[1\] must be a vibrissa.Scenario, got dict"):
        simulate_many([SHORT, SHORT.to_dict()])
    assert len(simulate_many(s for s in [SHORT, SHORT])) == 2
    with pytest.raises(ValueError, match=r"^scenario must be a vibrissa.Scenario, got dict \(Scenario.from_dict"):
        simulate(SHORT.to_dict())


def test_metrics_and_transient_are_checked_always():
    with pytest.raises(ValueError, match="^metrics must be True or False, got 'yes'"):
        simulate(SHORT, metrics="yes")
    with pytest.raises(ValueError, match="^metrics must be True or False, got 1"):
        simulate_many([SHORT], metrics=1)
    with pytest.raises(ValueError, match=r"^transient must be a real number"):
        simulate(SHORT, transient="5")  # also without metrics=True
    with pytest.raises(ValueError, match=r"^transient must be finite and >= 0"):
        simulate_many([SHORT], transient=-1.0)
    assert simulate(SHORT, metrics=np.bool_(True)).metrics is not None


# ----------------------------------------------------------------------------- command line
def _one_line_error(capsys, *needles):
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def _main(argv):
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors
        return exc.code


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--max-steps", "9223372036854775808"],
     "--max-steps must be a positive integer <= 2**62, got 9223372036854775808 (too large)"),
    (["simulate", "--max-events", "1" + "0" * 5000], "--max-events must be a positive integer"),
    (["simulate", "--max-steps", "1.5"], "--max-steps must be an integer, got '1.5'"),
    (["simulate", "--rtol", "1e-400"], "--rtol must be a number a float holds, got '1e-400': its "
                                       "magnitude is below the smallest a float holds"),
    (["simulate", "--rtol", "0"], "--rtol must be in [2.22e-15, 1), got 0.0"),
    (["simulate", "--atol", "abc"], "--atol must be a number, got 'abc'"),
    (["simulate", "--k-max=-inf"], "--k-max must be > 0 (inf allowed), got -inf"),
    (["simulate", "--k-max", "-inf"], "--k-max must be > 0 (inf allowed), got -inf"),
    (["sweep", "--gamma", "-inf", "--out", "s.zarr"], "--gamma: '-inf' is not finite"),
    (["reproduce", "--out", ""], "--out must name a folder, got ''"),
    (["simulate", "--mode", "passive", "--out", "missing/t.npz"],
     "--out: the folder 'missing' of 'missing/t.npz' does not exist"),
    (["simulate", "--mode", "sleepy"], "invalid choice: 'sleepy'"),
    (["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    (["sweep", "--workers", "2147483648", "--gamma", "1,2", "--out", "s.zarr"],
     "--workers must be a positive integer <= 2**31 - 1, got 2147483648 (too large)"),
    (["sweep", "--workers", "0", "--out", "s.zarr"], "--workers must be a positive integer"),
    (["sweep", "--chunk", "99999999999999999999999", "--out", "s.zarr"], "--chunk must be a positive integer"),
    (["sweep", "--transient", "nan", "--out", "s.zarr"], "--transient must be finite and >= 0 (s), got nan"),
    (["sweep", "--noise-bound", "-1", "--noise-seed", "1", "--out", "s.zarr"],
     "--noise-bound must be finite and >= 0 (rad), got -1.0"),
    (["sweep", "--gamma", "1:2:100000000000000000000000", "--out", "s.zarr"],
     "--gamma: count in '1:2:100000000000000000000000' must be a positive integer <= 10000000"),
    # a value starting like a negative number is the flag's value (argparse took '-1,2'
    # for an unknown flag: "expected one argument")
    (["sweep", "--gamma", "-1,2", "--out", "s.zarr"], "Scenario.gamma must be > 0, got -1.0"),
])
def test_cli_errors_are_one_line_with_flag_names(argv, needle, tmp_path, monkeypatch, capsys):
    """Issue 13: --max-steps 9223372036854775808 and --workers 2147483648 gave a 26-line
    traceback, exit 1; messages named Python keywords."""
    monkeypatch.chdir(tmp_path)
    assert _main(argv) == 2
    line = _one_line_error(capsys, needle)
    assert "max_steps" not in line and "workers must" not in line.replace("--workers must", "")
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("content, needle", [
    ("5", "a Scenario must be given as a mapping"), ("null", "got None"),
    ('{"noise": 5}', "Scenario.noise must be a sequence"), ("{", "a Scenario JSON must be valid JSON"),
    ('{"adaptor": ["dual"]}', "Scenario.adaptor must be one of"),
    ('{"t_end": 1' + "0" * 400 + "}", "Scenario.t_end must be a real number"),
])
@pytest.mark.parametrize("command", ["simulate", "analyze", "sweep"])
def test_cli_scenario_files_that_are_not_scenarios(command, content, needle, tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(content)
    extra = ["--out", str(tmp_path / "s.zarr")] if command == "sweep" else []
    assert _main([command, "--scenario", str(path), *extra]) == 2
    _one_line_error(capsys, needle)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_cli_negative_values_after_a_flag():
    from vibrissa.cli import build_parser

    args = build_parser().parse_args(["sweep", "--k0", "-1,2", "--lam", "-.5:1:3", "--out", "s.zarr"])
    assert args.sweep_specs == [("k0", "-1,2"), ("lam", "-.5:1:3")]
    args = build_parser().parse_args(["simulate", "--rtol", "-1e-6"])
    assert args.rtol == -1e-6  # then refused by its value check, naming --rtol


def test_cli_accepts_counts_in_scientific_notation(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(SHORT.to_json())
    assert main(["simulate", "--scenario", str(path), "--max-steps", "1e6", "--max-events", "10_000"]) == 0
    assert json.loads(capsys.readouterr().out.split("\nwrote")[0])["t_end"] == 0.5


def test_cli_simulate_out_prints_the_path_written(tmp_path, monkeypatch, capsys):
    """Issue 13: --out adir wrote adir.npz but printed 'wrote adir'."""
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "s.json"
    path.write_text(SHORT.to_json())
    assert main(["simulate", "--scenario", str(path), "--out", "adir"]) == 0
    out, err = capsys.readouterr()
    assert err.rstrip().endswith("wrote adir.npz")
    assert json.loads(out)["t_end"] == 0.5  # stdout: the summary alone
    assert (tmp_path / "adir.npz").is_file() and not (tmp_path / "adir").exists()
    assert main(["simulate", "--scenario", str(path), "--out", "b.npz"]) == 0
    assert capsys.readouterr().err.rstrip().endswith("wrote b.npz")


def test_trajectory_save_returns_the_path(tmp_path):
    traj = simulate(SHORT)
    assert traj.save(tmp_path / "t") == tmp_path / "t.npz"
    assert traj.save(str(tmp_path / "u.npz")) == tmp_path / "u.npz"


def test_solver_options_refusals_unchanged():
    # the one rule per field, whether given to SolverOptions, simulate or the command line
    with pytest.raises(ValueError, match=r"^max_steps must be a positive integer <= 2\*\*62, got 9223372036854775808"):
        SolverOptions(max_steps=2**63)


def test_cli_analyze_of_an_overflowing_plant(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"a": 1e300, "c": 1e300}))
    assert main(["analyze", "--scenario", str(path)]) == 2
    _one_line_error(capsys, "the plant's linearization overflows for these parameters", "a = 1e+300")
