"""Mistakes a user makes at the command line and with files: refused before any work, or
the work kept (each case from an audit's reproducer)."""
from __future__ import annotations

import json
import os
import re
import signal

import numpy as np
import pytest

import vibrissa
from vibrissa.cli import main
from vibrissa.scenario import Scenario
from vibrissa.sweeps import SweepStoreError


def _summary(out: str) -> dict:
    return json.loads(out[:out.rindex("}") + 1])


# ----------------------------------------------------------------------------- simulate --out
def test_simulate_out_whose_file_would_be_a_folder_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / "x.npz").mkdir()  # --out x writes x.npz
    assert main(["simulate", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--out:" in err and "is a folder" in err


def test_simulate_out_with_a_name_too_long_for_its_temporary_file_is_refused(tmp_path, capsys):
    name = "a" * 245 + ".nc"  # a legal name, but the temporary name next to it is not
    assert main(["simulate", "--out", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert "--out: cannot write" in err and "too long" in err
    assert list(tmp_path.iterdir()) == []


def test_a_ctrl_c_while_the_finished_run_is_written_lets_the_write_end(tmp_path, monkeypatch, capsys):
    real_save = vibrissa.Trajectory.save

    def save_interrupted(self, path):
        os.kill(os.getpid(), signal.SIGINT)  # the user presses Ctrl-C during the write
        return real_save(self, path)

    monkeypatch.setattr(vibrissa.Trajectory, "save", save_interrupted)
    out = tmp_path / "late.npz"
    assert main(["simulate", "--mode", "passive", "--out", str(out)]) == 130
    assert "finishing the write" in capsys.readouterr().err
    back = vibrissa.Trajectory.load(out)
    assert back.ok and back.t[-1] == Scenario().t_end


def test_netcdf_suffix_in_any_case(tmp_path):
    tr = vibrissa.simulate(Scenario.paper("passive", t_end=0.5))
    written = tr.save(tmp_path / "run.NC")
    assert written.name == "run.NC"  # not run.NC.npz
    back = vibrissa.Trajectory.load(written)
    np.testing.assert_array_equal(back.k, tr.k)


# ----------------------------------------------------------------------------- the case flags
def test_adaptor_and_mode_change_a_scenario_file(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(Scenario.paper("passive", "monotone", t_end=0.5, gamma=7.0).to_json())
    out = tmp_path / "t.npz"
    assert main(["simulate", "--scenario", str(path), "--adaptor", "dual", "--mode", "foveal",
                 "--out", str(out)]) == 0
    sc = vibrissa.Trajectory.load(out).scenario
    assert (sc.adaptor, sc.gamma, sc.t_end) == ("dual", 7.0, 0.5)
    foveal = Scenario.paper("foveal")
    assert (sc.ref_amp, sc.ref_freq) == (foveal.ref_amp, foveal.ref_freq)
    assert main(["simulate", "--scenario", str(path), "--out", str(out)]) == 0  # the file's own
    assert vibrissa.Trajectory.load(out).scenario.adaptor == "monotone"


@pytest.mark.parametrize("flag", ["--scenario", "--plant"])
def test_an_empty_case_flag_is_refused(flag, capsys):
    assert main(["simulate", flag, ""]) == 2
    assert f"{flag} must not be empty" in capsys.readouterr().err


# ----------------------------------------------------------------------------- files
def test_a_netcdf_file_without_time_is_refused(tmp_path):
    tr = vibrissa.simulate(Scenario.paper("passive", t_end=0.2))
    ds = tr.to_xarray()
    bad = ds.drop_vars("time")
    path = tmp_path / "bad.nc"
    bad.to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ValueError, match="no 'time' coordinate"):
        vibrissa.Trajectory.load(path)


def test_a_trajectory_of_an_unregistered_plant_names_the_remedy(tmp_path):
    from vibrissa.model import plants

    tr = vibrissa.simulate(Scenario.paper("passive", t_end=0.2))
    path = tr.save(tmp_path / "t.npz")
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    data = json.loads(str(arrays["scenario"]))
    data["plant"] = "never_registered"
    arrays["scenario"] = np.array(json.dumps(data))
    np.savez(path, **arrays)
    assert "never_registered" not in plants.registered_names()
    with pytest.raises(ValueError, match="register that plant"):
        vibrissa.Trajectory.load(path)


def test_a_dataset_that_is_not_a_trajectory_names_what_is_wrong():
    """from_xarray of a dataset lacking a variable or an attribute, or of something else:
    a ValueError or TypeError saying what, not a KeyError from inside."""
    ds = vibrissa.simulate(Scenario.paper("passive", t_end=0.2)).to_xarray()
    assert vibrissa.Trajectory.from_xarray(ds).status == "ok"
    with pytest.raises(ValueError, match=r"the dataset is not a trajectory written by "
                                         r"Trajectory.to_xarray \(KeyError: .*phi"):
        vibrissa.Trajectory.from_xarray(ds.drop_vars("phi"))
    stripped = ds.copy()
    del stripped.attrs["status"]
    with pytest.raises(ValueError, match="KeyError: 'status'"):
        vibrissa.Trajectory.from_xarray(stripped)
    with pytest.raises(TypeError, match="needs an xarray.Dataset, got int"):
        vibrissa.Trajectory.from_xarray(5)
    for path in (5, None):
        with pytest.raises(TypeError, match="Trajectory.load needs a path"):
            vibrissa.Trajectory.load(path)


def test_unregister_takes_a_name_too():
    from vibrissa import plants

    p = plants.register(plants.Plant("named_only", plants.rod().parameters, plants.rod().build, ("phi",)))
    assert "named_only" in plants.registered_names()
    plants.unregister("named_only")
    assert "named_only" not in plants.registered_names()
    plants.unregister("named_only")  # no longer registered: nothing to do
    plants.register(p)
    plants.unregister(p)
    assert "named_only" not in plants.registered_names()
    with pytest.raises(ValueError, match="unregister needs a Plant or a registered plant's name, got int"):
        plants.unregister(5)


# ----------------------------------------------------------------------------- sweeps
def test_a_large_integer_noise_seed_is_read_exactly():
    from vibrissa.sweeps.cli import parse_spec

    values, is_axis = parse_spec("9007199254740993,9007199254740992", int, "noise_seed")
    assert values == [9007199254740993, 9007199254740992] and is_axis


def test_a_grid_beyond_the_limit_is_refused_before_it_is_built(monkeypatch):
    from vibrissa.sweeps import grid

    monkeypatch.setattr(grid, "MAX_POINTS", 1000)
    with pytest.raises(ValueError, match="the sweep grid has 1024 points"):
        vibrissa.sweep(Scenario.paper("passive", t_end=0.01), gamma=list(range(1, 33)),
                       sigma=[0.01 * i for i in range(1, 33)])


def test_a_plant_that_cannot_be_built_fails_the_sweep_before_any_point(tmp_path, monkeypatch):
    from vibrissa import simulation
    from vibrissa.runtime_build import CompilerError

    real = simulation._need_core

    def need_core(plant="rod"):
        if plant == "elastic:2":
            raise CompilerError("no compiler here")
        return real(plant)

    monkeypatch.setattr(simulation, "_need_core", need_core)
    out = tmp_path / "mix.zarr"
    with pytest.raises(CompilerError):
        vibrissa.sweep(Scenario.paper("passive", t_end=0.05), plant=["rod", "elastic:2"],
                       gamma=[1.0, 2.0], chunk=1, out=out, transient=0.0)
    assert list(tmp_path.iterdir()) == []  # no point computed, no parts left


def test_plot_sweep_refuses_an_out_inside_the_store_and_an_empty_one(tmp_path, capsys):
    out = tmp_path / "s.zarr"
    vibrissa.sweep(Scenario.paper("passive", t_end=0.05), gamma=[1.0, 2.0], out=out, transient=0.0)
    for bad, needle in ((str(out / "plots"), "is inside the sweep"), ("", "--out must name a folder")):
        assert main(["plot-sweep", str(out), "--x", "gamma", "--out", bad]) == 2
        assert needle in capsys.readouterr().err


def test_plot_sweep_refuses_a_dimension_fixed_twice(capsys):
    assert main(["plot-sweep", "any.zarr", "--fix", "gamma=10", "--fix", "gamma=50"]) == 2
    assert "--fix 'gamma=50': gamma is fixed twice" in capsys.readouterr().err


def test_a_chart_the_plant_has_not_is_refused_naming_coordinates():
    sc = Scenario.paper("passive", "dual", plant="elastic:2:tip", allow_not_class2=True, t_end=0.1)
    for call in (lambda: vibrissa.simulate(sc, coordinates="tube"),
                 lambda: vibrissa.simulate_many([sc], coordinates="tube"),
                 lambda: vibrissa.sweep(sc, gamma=[1.0, 2.0], coordinates="tube", transient=0.0)):
        with pytest.raises(ValueError, match="coordinates='tube': plant 'elastic:2:tip' has no tube chart"):
            call()


def test_max_events_counts_every_recorded_kind():
    """The slide's starts and ends count towards max_events, as the option says (the
    events counter also holds the entry recorded at t = 0, which is no transition)."""
    from vibrissa import SimulationError
    from vibrissa.options import SolverOptions

    assert "slide starts and ends" in SolverOptions.__dataclass_fields__["max_events"].metadata["help"]
    sc = Scenario.paper("passive", "dual", t_end=2.0)
    tr = vibrissa.simulate(sc, metrics=True)
    assert tr.slide_starts.size > 0
    assert tr.entries[0] == 0.0
    after_start = int(tr.metrics["events"]) - 1
    vibrissa.simulate(sc, max_events=after_start)
    with pytest.raises(SimulationError, match="max_events"):
        vibrissa.simulate(sc, max_events=after_start - 1)


def test_a_failed_final_write_says_that_every_point_is_saved(tmp_path, monkeypatch, capsys):
    from vibrissa.sweeps import store

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    out = tmp_path / "s.zarr"
    monkeypatch.setattr(store, "write_dataset", full_disk)
    args = ["sweep", "--mode", "passive", "--gamma", "1,2", "--t-end", "0.05", "--transient", "0",
            "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "all 2 points are saved in" in err and "--resume" in err
    monkeypatch.undo()
    assert main(args + ["--resume"]) == 0  # the points are not computed again
    assert "0 failed" in capsys.readouterr().out and out.exists()


# ----------------------------------------------------------------------------- flags named
@pytest.mark.parametrize("argv, needle", [
    (["sweep", "--gamma", "-1"], "--gamma -1: Scenario.gamma must be > 0"),
    (["sweep", "--lam", "0:1:3"], "--lam: value 0.0 is invalid: Scenario.lam must be > 0"),
    (["sweep", "--lam", "0.1,0.1"], "--lam repeats the value 0.1"),
    (["sweep", "--k-bend", "0.02"], "--k-bend: the plant 'rod' (the scenario's plant) has no parameter"),
    (["sweep", "--plant", "rod,elastic:2", "--k-bend", "0.02"],
     "--k-bend: the plant 'rod' (on the --plant axis) has no parameter 'k_bend'"),
    (["sweep", "--plant", "rod,elastic:2", "--k-bend", "0.02,0.03"],
     "--k-bend: the plant 'rod' (on the 'plant' axis) has no parameter 'k_bend'"),
    (["sweep", "--gamma", "1e-400"], "--gamma: '1e-400': its magnitude is below the smallest"),
    (["sweep", "--noise-seed", "1", "--noise-bound", "1e-400"], "--noise-bound must be a number a float"),
    (["simulate", "--atol", "1e-400"], "--atol must be a number a float holds, got '1e-400'"),
    (["simulate", "--rtol", "1e400"], "above the largest a float holds"),
])
def test_a_refused_value_names_its_flag(argv, needle, tmp_path, capsys):
    if argv[0] == "sweep":
        argv = argv + ["--out", str(tmp_path / "s.zarr")]
    try:
        code = main(argv)
    except SystemExit as exc:  # refused by the parser
        code = exc.code
    assert code == 2
    assert needle in " ".join(capsys.readouterr().err.split())
    assert list(tmp_path.iterdir()) == []


def test_a_plant_parameter_applies_to_every_plant_on_the_plant_axis(tmp_path):
    from vibrissa.sweeps import grid_scenarios
    from vibrissa.cli import build_parser
    from vibrissa.sweeps.cli import sweep_request

    base = Scenario(plant="elastic:2", plant_params={"k_bend": 0.02, "d_bend": 2e-5})
    points = grid_scenarios(base, plant=["elastic:2", "elastic:3"], k_bend=[0.03, 0.04])
    assert [(s.plant, dict(s.plant_params)) for s in points] == [
        (p, {"k_bend": k, "d_bend": 2e-5}) for p in ("elastic:2", "elastic:3") for k in (0.03, 0.04)]
    args = build_parser().parse_args(["sweep", "--plant", "elastic:2,elastic:3", "--k-bend", "0.02",
                                      "--out", str(tmp_path / "s.zarr")])
    base, axes, noise = sweep_request(args)
    assert [dict(s.plant_params) for s in grid_scenarios(base, noise=noise, **axes)] == [{"k_bend": 0.02}] * 2


def test_plot_sweep_names_what_it_cannot_read(tmp_path, capsys):
    (tmp_path / "e.zarr").mkdir()
    (tmp_path / "f.nc").write_bytes(b"not netCDF")
    (tmp_path / "folder").mkdir()
    for name, needle in (("e.zarr", "cannot be read as a sweep file"), ("f.nc", "cannot be read as a sweep file"),
                         ("folder", "is not a sweep file"), ("absent.zarr", "does not exist")):
        assert main(["plot-sweep", str(tmp_path / name)]) == 2
        assert needle in capsys.readouterr().err


def test_plot_sweep_warns_of_a_store_whose_values_changed(tmp_path, caplog):
    import shutil

    import xarray as xr

    out = tmp_path / "s.nc"
    vibrissa.sweep(Scenario.paper("passive", t_end=0.05), gamma=[1.0, 2.0], out=out, transient=0.0)
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        changed = ds.load()
    changed["k_max"][0] = 1e3  # a value changed after the write
    changed.to_netcdf(tmp_path / "t.nc", engine="h5netcdf")
    shutil.move(tmp_path / "t.nc", out)
    with caplog.at_level("WARNING", logger="vibrissa.sweeps"):
        assert main(["plot-sweep", str(out), "--x", "gamma", "--out", str(tmp_path / "p")]) == 0
    assert "is damaged: its values do not match the digest" in caplog.text


# ----------------------------------------------------------------------------- unusable --out
@pytest.mark.parametrize("where", ["under_a_file", "name_too_long"])
def test_an_unusable_output_place_is_refused_naming_out_before_any_work(where, tmp_path, capsys, monkeypatch):
    """A folder that would have to be made under a file, or a name longer than the file
    system takes: the API names ``out``, the command line ``--out``, and nothing is
    created or computed (each case an OSError from deep inside before)."""
    (tmp_path / "base.json").write_text("{}")
    name = {"under_a_file": "base.json/s", "name_too_long": "a" * 300}[where]
    why = {"under_a_file": "is a file, not a folder",
           "name_too_long": "(longer than the file system allows|File name too long)"}[where]
    monkeypatch.chdir(tmp_path)
    base = Scenario.paper("foveal", t_end=0.05)
    with pytest.raises(SweepStoreError, match=rf"^out '{name}.zarr' cannot be used: .*{why}"):
        vibrissa.sweep(base, gamma=[1.0, 2.0], out=f"{name}.zarr")
    assert main(["sweep", "--gamma", "1,2", "--out", f"{name}.zarr"]) == 2
    assert f"--out '{name}.zarr' cannot be used" in capsys.readouterr().err
    for flag in (["reproduce", "--out", name], ["plot-sweep", "none.zarr", "--out", name]):
        assert main(flag) == 2
        err = capsys.readouterr().err
        assert f"--out '{name}' cannot be used" in err and re.search(why, err), err
    with pytest.raises(ValueError, match=name[:9]):
        vibrissa.simulate(base).save(f"{name}.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.json"]


def test_save_to_something_not_a_path_is_a_type_error():
    tr = vibrissa.simulate(Scenario.paper("foveal", t_end=0.05))
    with pytest.raises(TypeError, match="a trajectory is saved to a path .* got int"):
        tr.save(5)
