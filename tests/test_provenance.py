"""Outputs carry their own provenance and conventions: a sweep's zarr and netCDF opened
with plain xarray, scenario JSON and trajectory files, the command line's version."""
from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from datetime import datetime, timezone

import numpy as np
import pytest
import xarray as xr

import vibrissa
from vibrissa import _core, provenance
from vibrissa.cli import main
from vibrissa.model import metrics as MET
from vibrissa.model.units import parse_unit
from vibrissa.options import SolverOptions, option_names
from vibrissa.scenario import Scenario

BASE = Scenario.paper("foveal", adaptor="dual", t_end=0.4, gust_time=0.2, gust_width=0.02)
AXES = dict(gamma=[20.0, 50.0], adaptor=["decay", "dual"], sigma=[0.2])

# UDUNITS-2 symbols the outputs may use, and the grammar of one unit string:
# products by spaces, one or more '/', integer powers by '^', parentheses.
_SYMBOLS = {"1", "rad", "s", "m", "kg", "N", "Hz"}
_UNIT = re.compile(r"^[A-Za-z0-9 ^/()\-]+$")


def assert_udunits(unit: str, where: str) -> None:
    assert isinstance(unit, str) and unit, where
    assert "*" not in unit and _UNIT.match(unit), f"{where}: {unit!r} is not in the one notation"
    for atom in re.findall(r"[A-Za-z]+|\d+(?![\d^])", re.sub(r"\^-?\d+", "", unit)):
        assert atom in _SYMBOLS, f"{where}: unknown symbol {atom!r} in {unit!r}"
    parse_unit(re.sub(r"(?<=[\w)]) (?=[\w(])", "*", unit))  # a dimension, no syntax error
    try:
        import cf_units  # optional: the UDUNITS-2 library itself
    except ImportError:
        return
    cf_units.Unit(unit)


def check_conventions(ds: xr.Dataset, call_text: str) -> None:
    # global provenance
    a = ds.attrs
    assert a["Conventions"] == "CF-1.10"
    assert a["title"].startswith("vibrissa parameter sweep")
    assert vibrissa.__version__ in a["source"] and a["vibrissa_version"] == vibrissa.__version__
    stamp, rest = a["history"].split(": ", 1)
    created = datetime.strptime(stamp, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=timezone.utc)
    assert abs((datetime.now(timezone.utc) - created).total_seconds()) < 3600
    assert call_text in rest and f"(vibrissa {vibrissa.__version__})" in rest
    assert a["date_created"] == stamp
    want = SolverOptions().to_dict()
    for name in option_names():
        assert a[f"solver_{name}"] == want[name], name
    assert a["transient"] == 5.0 and a["transient_units"] == "s"
    for key, value in a.items():
        assert not (isinstance(value, str) and value.strip().lower() == "default"), key
    # every variable and coordinate: long_name; units on the numeric ones that are not flags
    for name, var in ds.variables.items():
        assert var.attrs.get("long_name"), f"{name} has no long_name"
        numeric = var.dtype.kind in "biuf"
        if numeric and "flag_values" not in var.attrs:
            assert_udunits(var.attrs.get("units"), name)
        else:
            assert "units" not in var.attrs, name
    for m in MET.METRICS:
        assert ds[m.name].attrs["long_name"] == m.long_name
        assert ds[m.name].attrs["units"] == provenance.udunits(m.units)
        if m.kind == "counter":
            assert ds[m.name].dtype == np.int64, m.name
        else:
            assert ds[m.name].dtype == np.float64, m.name
    assert ds.gamma.attrs["units"] == "N m/(rad^3 s)" and ds.sigma.attrs["units"] == "1/s"
    # status: a CF flag variable with the extension's names
    st = ds["status"]
    assert st.dtype == np.int64
    assert list(np.asarray(st.attrs["flag_values"])) == list(range(len(_core.STATUS_NAMES)))
    assert st.attrs["flag_meanings"].split() == list(_core.STATUS_NAMES)
    assert (st.values == 0).all()


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    root = tmp_path_factory.mktemp("provenance")
    for ext in ("zarr", "nc"):
        vibrissa.sweep(BASE, out=root / f"s.{ext}", workers=1, **AXES)
    return root


def test_zarr_opened_with_plain_xarray_carries_units_long_names_and_provenance(stored):
    with xr.open_zarr(stored / "s.zarr") as ds:
        check_conventions(ds.load(), "vibrissa.sweep(base, gamma=[20.0, 50.0]")


def test_netcdf_opened_with_plain_xarray_carries_units_long_names_and_provenance(stored):
    with xr.open_dataset(stored / "s.nc", engine="h5netcdf") as ds:
        check_conventions(ds.load(), "vibrissa.sweep(base, gamma=[20.0, 50.0]")
        # the same numbers as the zarr store
        with xr.open_zarr(stored / "s.zarr") as z:
            for m in MET.NAMES:
                np.testing.assert_array_equal(ds[m].values, z[m].values)


def test_the_command_line_is_the_history_of_its_sweep(tmp_path, capsys):
    out = tmp_path / "cli.nc"
    argv = ["sweep", "--mode", "foveal", "--adaptor", "dual", "--gamma", "20,50", "--t-end", "0.3",
            "--gust-time", "0.15", "--gust-width", "0.02", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert "vibrissa sweep --mode foveal --adaptor dual --gamma 20,50" in ds.attrs["history"]
        assert ds.gamma.attrs == {"long_name": "adaptation gain gamma", "units": "N m/(rad^3 s)"}


def test_udunits_notation():
    assert provenance.udunits("N*m/(rad^3*s)") == "N m/(rad^3 s)"
    assert provenance.udunits("N*s/m") == "N s/m"
    for unit in ("N m/rad", "N^2 m^2 s", "N m/(rad^3 s)", "m/s^2", "1/s", "rad/s", "1", "Hz"):
        assert_udunits(unit, unit)


def test_scenario_json_records_the_version_and_files_without_it_load():
    text = BASE.to_json()
    assert json.loads(text)["vibrissa_version"] == vibrissa.__version__
    assert Scenario.from_json(text) == BASE
    legacy = json.dumps(BASE.to_dict())  # as written before versions were recorded
    assert "vibrissa_version" not in legacy and Scenario.from_json(legacy) == BASE
    assert BASE.to_dict() == Scenario.from_json(text).to_dict()  # not a field


def test_trajectory_files_record_the_version_npz_and_netcdf(tmp_path):
    tr = vibrissa.simulate(BASE.replace(t_end=0.1), metrics=True)
    assert tr.vibrissa_version == vibrissa.__version__
    for name in ("t.npz", "t.nc"):
        tr.save(tmp_path / name)
        back = vibrissa.Trajectory.load(tmp_path / name)
        assert back.vibrissa_version == vibrissa.__version__
        for arr in vibrissa.Trajectory.ARRAYS:
            np.testing.assert_array_equal(getattr(back, arr), getattr(tr, arr), err_msg=arr)
        assert back.modes == tr.modes and back.stats == tr.stats and back.options == tr.options
        assert back.scenario == tr.scenario and back.status == tr.status
        assert json.dumps(back.metrics) == json.dumps(tr.metrics)  # NaN-aware equality
    # an .npz written before versions were recorded
    with np.load(tmp_path / "t.npz") as f:
        old = {k: f[k] for k in f.files if k != "vibrissa_version"}
    np.savez(tmp_path / "old.npz", **old)
    legacy = vibrissa.Trajectory.load(tmp_path / "old.npz")
    assert legacy.vibrissa_version is None
    # saved again, a trajectory keeps the version that computed it (none here), in both formats
    for name in ("again.npz", "again.nc"):
        assert vibrissa.Trajectory.load(legacy.save(tmp_path / name)).vibrissa_version is None
        older = dataclasses.replace(tr, vibrissa_version="0.0.1")
        assert vibrissa.Trajectory.load(older.save(tmp_path / name)).vibrissa_version == "0.0.1"


def test_trajectory_to_xarray_has_units_and_long_names():
    tr = vibrissa.simulate(BASE.replace(t_end=0.1), metrics=True)
    ds = tr.to_xarray()
    assert ds.attrs["Conventions"] == "CF-1.10" and vibrissa.__version__ in ds.attrs["source"]
    assert ds.time.attrs["units"] == "s" and ds.time.attrs["standard_name"] == "time"
    assert ds.phi.attrs == {"long_name": "rod angle", "units": "rad"}
    assert ds.k.attrs["units"] == "N m/rad" and ds.u.attrs["units"] == "N m"
    np.testing.assert_array_equal(ds.k.values, tr.k)
    np.testing.assert_array_equal(ds.time.values, tr.t)
    assert ds.metric_accepted.dtype == np.int64 and ds.metric_accepted.item() == tr.stats["accepted"]
    for name, var in ds.variables.items():
        assert var.attrs.get("long_name"), name
        if var.dtype.kind in "biuf":
            assert_udunits(var.attrs["units"], name)


def test_python_m_vibrissa_version():
    out = subprocess.run([sys.executable, "-m", "vibrissa", "--version"], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == f"vibrissa {vibrissa.__version__}" and out.stderr == ""
    from importlib.metadata import version

    assert vibrissa.__version__ == version("vibrissa")


def test_analyze_into_a_closed_pipe_exits_0_without_a_message():
    shell = subprocess.run(f"{sys.executable} -m vibrissa analyze | head -1; exit ${{PIPESTATUS[0]}}",
                           shell=True, executable="/bin/bash", capture_output=True, text=True)
    assert shell.returncode == 0 and shell.stderr == "" and shell.stdout.strip()
    # a reader that is gone before anything is written
    proc = subprocess.Popen([sys.executable, "-m", "vibrissa", "analyze"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read()
    proc.stderr.close()
    assert proc.wait() == 0 and err == b""


def test_top_level_help_is_plain_text():
    out = subprocess.run([sys.executable, "-m", "vibrissa", "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert "``" not in out and ":func:" not in out
    for flag in ("--version", "-v", "-q"):
        assert flag in out
