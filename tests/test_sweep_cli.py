"""`vibrissa sweep` / `vibrissa plot-sweep`: value specs, axis order, progress output, an
end-to-end run on a tiny grid with the real extension, and the figures."""
from __future__ import annotations

import io
import json
import itertools

import numpy as np
import pytest
import xarray as xr

from vibrissa.cli import build_parser, main
from vibrissa.scenario import PAPER_MODES, Scenario
from vibrissa.sweeps.cli import ProgressBar, parse_spec, sweep_request
from vibrissa.sweeps.plot import pareto_mask


# ----------------------------------------------------------------------------- specs
@pytest.mark.parametrize("text,start,stop,count", [("10:200:20", 10, 200, 20), ("0.25:2:8", 0.25, 2, 8),
                                                   ("1:1:1", 1, 1, 1), ("5:-5:3", 5, -5, 3)])
def test_ranges_are_inclusive_like_linspace(text, start, stop, count):
    values, is_axis = parse_spec(text)
    assert is_axis and values == np.linspace(start, stop, count).tolist()
    assert values[0] == start and values[-1] == stop and len(values) == count


def test_ranges_whose_span_overflows_give_their_values(recwarn):
    """-1e308:1e308: each end is finite, their difference is not; the values are those of
    linspace on the halved range, doubled (exactly), without numpy's overflow warnings."""
    values, is_axis = parse_spec("-1e308:1e308:3")
    assert is_axis and values == [-1e308, 0.0, 1e308]
    assert parse_spec("-1.7e308:1.7e308:5")[0] == (2 * np.linspace(-0.85e308, 0.85e308, 5)).tolist()
    assert not recwarn.list


def test_lists_single_values_and_kinds():
    assert parse_spec("0.05,0.1,0.2,0.5") == ([0.05, 0.1, 0.2, 0.5], True)
    assert parse_spec(" 40 ") == ([40.0], False)
    assert parse_spec("1e-3") == ([0.001], False)
    assert parse_spec("0:6:4", int, "noise_seed") == ([0, 2, 4, 6], True)
    assert parse_spec("passive,foveal", str, "mode") == (["passive", "foveal"], True)


@pytest.mark.parametrize("text,kind,match", [
    ("1:2", float, r"--gamma: range '1:2' must be start:stop:count"),
    ("1:2:3:4", float, r"must be start:stop:count"),
    ("1:2:x", float, r"count 'x' in '1:2:x' must be an integer"),
    ("1:2:0", float, r"count in '1:2:0' must be >= 1"),
    ("a,2", float, r"--gamma: 'a' is not a number"),
    ("1,,2", float, r"'' is not a number"),
    ("inf", float, r"'inf' is not finite"),
    ("0:5:4", int, r"does not give whole numbers"),
    ("1.5", int, r"'1.5' is not an integer"),
    ("", float, r"empty value"),
])
def test_bad_specs_are_refused_naming_the_option(text, kind, match):
    with pytest.raises(ValueError, match=match):
        parse_spec(text, kind, "gamma")


def _args(*argv):
    return build_parser().parse_args(["sweep", *argv])


def test_axes_follow_the_command_line_order_and_single_values_change_the_base():
    args = _args("--t-d", "0.5,1", "--mode", "foveal", "--gamma", "10:30:3", "--adaptor", "dual",
                 "--t-end", "4", "--F-amp", "0.2", "--out", "x.zarr")
    base, axes, noise = sweep_request(args)
    assert list(axes) == ["t_d", "gamma"]
    assert axes == {"t_d": [0.5, 1.0], "gamma": [10.0, 20.0, 30.0]}
    assert base == Scenario.paper("foveal", adaptor="dual", t_end=4.0, F_amp=0.2)
    assert noise is None
    base, axes, _ = sweep_request(_args("--mode", "passive,exploratory", "--sigma", "0.1", "--out", "x.nc"))
    assert axes == {"mode": ["passive", "exploratory"]} and base.sigma == 0.1


def test_noise_seed_options():
    base, axes, noise = sweep_request(_args("--noise-seed", "4", "--noise-bound", "0.05",
                                            "--noise-band", "20,80", "--out", "x.zarr"))
    assert axes == {"noise_seed": [4]}
    assert noise == {"bound": 0.05, "band": (20.0, 80.0), "count": 3}
    with pytest.raises(ValueError, match="--noise-seed needs --noise-bound"):
        sweep_request(_args("--noise-seed", "1,2", "--out", "x.zarr"))
    with pytest.raises(ValueError, match="--noise-bound needs --noise-seed"):
        sweep_request(_args("--noise-bound", "0.1", "--out", "x.zarr"))


def test_cli_errors_are_clear(tmp_path, capsys):
    assert main(["sweep", "--gamma", "1:2", "--out", str(tmp_path / "s.zarr")]) == 2
    assert "range '1:2' must be start:stop:count" in capsys.readouterr().err
    assert main(["sweep", "--adaptor", "dual,fast", "--out", str(tmp_path / "s.zarr")]) == 2
    assert "'fast' is not one of" in capsys.readouterr().err
    assert main(["sweep", "--gamma", "1,-2", "--out", str(tmp_path / "s.zarr")]) == 2
    assert "--gamma: value -2.0 is invalid" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sweep", "--gam", "1,2", "--out", "s.zarr"])  # no abbreviations of field names
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- progress
def test_progress_plain_lines_when_not_a_tty():
    buf = io.StringIO()
    bar = ProgressBar(buf, tty=False, interval=0.0)
    bar(0, 10)
    bar(4, 10)
    bar(10, 10)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 3 and "\r" not in buf.getvalue()
    assert lines[1].startswith("sweep: 4/10 points (40.0%)") and "points/s" in lines[1] and "ETA" in lines[1]
    assert lines[2].startswith("sweep: 10/10 points (100.0%)") and lines[2].endswith("ETA 00:00")


def test_progress_rate_and_eta_are_from_this_session():
    bar = ProgressBar(io.StringIO(), tty=False)
    bar._t0, bar._done0 = 100.0, 40  # resumed with 40 points already on disk
    line = bar.line(60, 100, 110.0)  # 20 points in 10 s
    assert "60/100" in line and "2.0 points/s" in line and "ETA 00:20" in line


def test_progress_on_a_terminal_is_a_tqdm_bar_that_starts_at_the_stored_points():
    buf = io.StringIO()
    bar = ProgressBar(buf, tty=True)
    bar(40, 100)  # resumed with 40 points already on disk
    assert bar._bar is not None and bar._bar.n == 40 and bar._bar.total == 100
    bar(70, 100)
    assert bar._bar.n == 70
    bar(100, 100)
    assert bar._bar is None  # closed at the end
    text = buf.getvalue()
    assert "sweep" in text and "100/100" in text and "point" in text


# ----------------------------------------------------------------------------- pareto
def test_pareto_mask_against_brute_force():
    rng = np.random.default_rng(5)
    obj = rng.integers(0, 6, size=(80, 3)).astype(float)  # many ties
    obj[3, 1] = np.nan
    want = []
    for i, a in enumerate(obj):
        dominated = any((b <= a).all() and (b < a).any() for j, b in enumerate(obj)
                        if j != i and not np.isnan(b).any())
        want.append(not np.isnan(a).any() and not dominated)
    assert pareto_mask(obj).tolist() == want
    assert 0 < sum(want) < 80


# ----------------------------------------------------------------------------- end to end
def test_sweep_and_plot_end_to_end(tmp_path, capsys):
    out = tmp_path / "tiny.zarr"
    argv = ["sweep", "--mode", "foveal", "--adaptor", "dual", "--gamma", "20:80:2",
            "--sigma", "0.1,0.5", "--t-d", "0.5", "--t-end", "3", "--gust-time", "1.5",
            "--gust-width", "0.2", "--transient", "0.5", "--chunk", "3", "--workers", "2",
            "--out", str(out)]
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert "sweep: 4/4 points (100.0%)" in cap.err
    assert "gamma(2) x sigma(2) = 4 points, 0 failed" in cap.out
    with xr.open_zarr(out) as ds:
        assert ds.e_rms.dims == ("gamma", "sigma")
        assert ds.gamma.values.tolist() == [20.0, 80.0] and ds.sigma.values.tolist() == [0.1, 0.5]
        base = Scenario.from_json(ds.attrs["base"])
        assert (base.ref_amp, base.ref_freq) == PAPER_MODES["foveal"]
        assert (base.adaptor, base.t_d, base.t_end) == ("dual", 0.5, 3.0)
        assert (ds.status.values == 0).all() and np.isfinite(ds.k_max.values).all()
        stored = ds.load()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "exists; pass --resume to reuse it or --overwrite to replace it" in err
    assert "resume=True" not in err and "overwrite=True" not in err  # the CLI speaks flags
    assert main(argv + ["--resume"]) == 0

    from vibrissa.sweeps import sweep
    from vibrissa.sweeps.backend import METRICS
    direct = sweep(base, gamma=[20.0, 80.0], sigma=[0.1, 0.5], transient=0.5)
    for m in METRICS:
        assert np.array_equal(direct[m].values, stored[m].values, equal_nan=True), m

    plots = tmp_path / "plots"
    assert main(["plot-sweep", str(out), "--metric", "e_rms", "--metric", "k_max",
                 "--out", str(plots)]) == 0
    names = sorted(p.name for p in plots.iterdir())
    assert names == sorted(["heatmap_e_rms_gamma_sigma.png", "heatmap_e_rms_gamma_sigma.pdf",
                            "heatmap_k_max_gamma_sigma.png", "heatmap_k_max_gamma_sigma.pdf",
                            "tradeoff.png", "tradeoff.pdf", "pareto.csv"])
    for p in plots.iterdir():
        assert p.stat().st_size > 0
    assert (plots / "heatmap_e_rms_gamma_sigma.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (plots / "tradeoff.pdf").read_bytes()[:5] == b"%PDF-"
    rows = (plots / "pareto.csv").read_text().splitlines()
    assert rows[0] == "gamma,sigma,e_rms,k_max,gust_k" and len(rows) >= 2


def test_plot_sweep_reductions_and_fixing(tmp_path, monkeypatch):
    """Heatmap planes against hand-computed reductions (stand-in data, no integration)."""
    from vibrissa.sweeps.backend import METRIC_INFO
    from vibrissa.sweeps.plot import plot_sweep, select_plane

    rng = np.random.default_rng(0)
    dims = ("gamma", "sigma", "t_d")
    coords = {"gamma": [10.0, 20.0, 30.0], "sigma": [0.1, 0.2], "t_d": [0.5, 1.0, 2.0, 4.0]}
    shape = tuple(len(coords[d]) for d in dims)
    data = {m: (dims, rng.random(shape)) for m in METRIC_INFO}
    status = np.zeros(shape, dtype=np.int64)
    status[1, 0, 2] = 5
    ds = xr.Dataset({**data, "status": (dims, status), "message": (dims, np.full(shape, "", dtype=object))},
                    coords=coords)
    plane, notes = select_plane(ds, "gamma", "t_d", {}, "mean")
    e = ds.e_rms.values.copy()
    e[status != 0] = np.nan
    assert np.allclose(plane.e_rms.transpose("gamma", "t_d").values, np.nanmean(e, axis=1))
    assert notes == ["mean over sigma"]
    plane, notes = select_plane(ds, "gamma", "sigma", {"t_d": ("value", 1.1)}, "min")
    assert np.array_equal(plane.e_rms.transpose("gamma", "sigma").values, e[:, :, 1])
    assert notes == ["t_d=1"]
    plane, _ = select_plane(ds, "sigma", "t_d", {"gamma": ("index", 1)}, "max")
    assert np.isnan(plane.e_rms.transpose("sigma", "t_d").values[0, 2])
    with pytest.raises(ValueError, match="'kappa' is not a dimension"):
        select_plane(ds, "kappa", "gamma")
    files = plot_sweep(ds, tmp_path, x="t_d", y="gamma", metrics=["gust_k"], reduce="max",
                       error="fraction_outside")
    assert {f.name for f in files} == {"heatmap_gust_k_t_d_gamma.png", "heatmap_gust_k_t_d_gamma.pdf",
                                       "tradeoff.png", "tradeoff.pdf", "pareto.csv"}
    rows = (tmp_path / "pareto.csv").read_text().splitlines()
    assert rows[0] == "gamma,sigma,t_d,fraction_outside,k_max,gust_k"
    flat = [(g, s, t) for g, s, t in itertools.product(*(coords[d] for d in dims))]
    obj = np.column_stack([ds.fraction_outside.values.ravel(), ds.k_max.values.ravel(),
                           -ds.gust_k.values.ravel()])
    obj[status.ravel() != 0] = np.nan
    want = {flat[i] for i in np.flatnonzero(pareto_mask(obj))}
    got = {tuple(float(v) for v in r.split(",")[:3]) for r in rows[1:]}
    assert got == want


def test_tradeoff_without_detectability_ranks_error_and_gain(tmp_path):
    """gust_k is NaN when no comparison window fits: the optimum is over the other two."""
    from vibrissa.sweeps.backend import METRIC_INFO
    from vibrissa.sweeps.plot import tradeoff

    rng = np.random.default_rng(2)
    n = 30
    data = {m: (("point",), rng.random(n)) for m in METRIC_INFO}
    data["gust_k"] = (("point",), np.full(n, np.nan))
    ds = xr.Dataset({**data, "status": (("point",), np.zeros(n, dtype=np.int64))},
                    coords={"point": np.arange(n), "gamma": (("point",), np.linspace(1, 2, n))})
    tradeoff(ds, tmp_path)
    rows = (tmp_path / "pareto.csv").read_text().splitlines()
    assert rows[0] == "point,gamma,e_rms,k_max,gust_k"
    want = set(np.flatnonzero(pareto_mask(np.column_stack([ds.e_rms.values, ds.k_max.values]))).tolist())
    assert {int(r.split(",")[0]) for r in rows[1:]} == want and want


def test_cli_reports_points_stopped_by_a_run_limit(tmp_path, capsys):
    out = tmp_path / "cap.nc"
    assert main(["sweep", "--mode", "passive", "--k0", "0,5", "--k-max", "1", "--t-end", "1",
                 "--transient", "0.2", "--quiet", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "k0(2) = 2 points, 1 failed" in cap.out
    assert "first failure: k_max:" in cap.err and cap.err.count("sweep:") == 0  # --quiet
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds.status.values.tolist()[0] == 0 and ds.status.values.tolist()[1] != 0
        assert json.loads(ds.attrs["solver"])["k_max"] == 1.0


def _stand_in_sweep(shape=(3, 2, 4)):
    from vibrissa.sweeps.backend import METRIC_INFO

    dims = ("gamma", "sigma", "t_d")[: len(shape)]
    coords = dict(zip(dims, ([10.0, 20.0, 30.0], [0.1, 0.2], [0.5, 1.0, 2.0, 4.0])))
    rng = np.random.default_rng(1)
    data = {m: (dims, rng.random(shape)) for m in METRIC_INFO}
    return xr.Dataset({**data, "status": (dims, np.zeros(shape, dtype=np.int64)),
                       "message": (dims, np.full(shape, "", dtype=object))}, coords=coords)


def test_plot_sweep_refuses_to_fix_a_plotted_dimension(tmp_path, capsys):
    """issue 13: --fix on a dimension on --x or --y was silently ignored."""
    from vibrissa.sweeps.plot import plot_sweep, select_plane

    ds = _stand_in_sweep()
    with pytest.raises(ValueError, match=r"--fix gamma=20: gamma is plotted \(--x gamma\)"):
        select_plane(ds, "gamma", "sigma", {"gamma": ("value", 20.0)})
    with pytest.raises(ValueError, match=r"--fix sigma=#1: sigma is plotted \(--y sigma\)"):
        plot_sweep(ds, tmp_path / "p", x="gamma", y="sigma", fix={"sigma": ("index", 1)})
    assert not (tmp_path / "p").exists()  # refused before any file

    path = tmp_path / "s.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    assert main(["plot-sweep", str(path), "--x", "t_d", "--y", "gamma", "--fix", "gamma=10",
                 "--out", str(tmp_path / "q")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("vibrissa plot-sweep: error: --fix gamma=10: gamma is plotted (--y gamma); a plotted "
                   "dimension cannot be held at a value: fix another dimension or plot another one on --y")
    assert not (tmp_path / "q").exists()


def test_plot_sweep_default_axes_skip_the_fixed_dimensions(tmp_path):
    from vibrissa.sweeps.plot import plot_sweep

    files = plot_sweep(_stand_in_sweep(), tmp_path / "a", metrics=["e_rms"], fix={"sigma": ("index", 0)})
    assert "heatmap_e_rms_gamma_t_d.png" in {f.name for f in files}
    files = plot_sweep(_stand_in_sweep((3, 2)), tmp_path / "b", metrics=["e_rms"],
                       fix={"gamma": ("value", 20.0)})  # one free dimension left: a line plot
    assert "line_e_rms_sigma.png" in {f.name for f in files}


def test_interrupt_before_any_chunk_names_the_parts_folder(tmp_path, monkeypatch, capsys):
    """A plain KeyboardInterrupt (e.g. a second Ctrl-C while a cluster starts, or one during
    the final write, when every chunk is saved) ends in the one-line hint, true in either
    case, and exit status 130, not a traceback."""
    import vibrissa.sweeps.api as api

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(api, "sweep", interrupted)
    out = tmp_path / "s.zarr"
    rc = main(["sweep", "--mode", "foveal", "--gamma", "10,20", "--t-end", "0.1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 130
    assert "sweep interrupted; run the same command again with --resume" in err and "s.zarr.parts" in err


def test_plot_sweep_refuses_a_file_that_is_not_a_sweep_and_a_non_finite_fix(tmp_path, capsys):
    import vibrissa

    traj = vibrissa.simulate(Scenario.paper("passive", t_end=0.05)).save(tmp_path / "t.nc")
    assert main(["plot-sweep", str(traj), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a vibrissa sweep (no status or message variable)" in err and "\n" not in err
    assert main(["plot-sweep", str(traj), "--fix", "sigma=nan"]) == 2
    assert "--fix 'sigma=nan': the value must be finite" in capsys.readouterr().err


def test_a_scheduler_address_without_a_port_is_refused_at_once(tmp_path, capsys):
    pytest.importorskip("distributed")
    import time

    t0 = time.perf_counter()
    assert main(["sweep", "--t-end", "0.05", "--gamma", "10,20", "--out", str(tmp_path / "x.nc"),
                 "--scheduler", "foo"]) == 2
    assert "client 'foo' is not a dask scheduler address (missing port number" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 20.0
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [["--mode", "foveal,passive", "--ref-amp", "0.1"],
                                  ["--ref-amp", "0.1", "--mode", "foveal"],
                                  ["--mode", "foveal", "--ref-freq", "2,3"]])
def test_mode_and_an_explicit_reference_exclude_each_other(argv, tmp_path, capsys):
    assert main(["sweep", *argv, "--gamma", "10,20", "--out", str(tmp_path / "s.zarr")]) == 2
    err = capsys.readouterr().err
    assert "--mode sets ref_amp and ref_freq" in err and "given twice" not in err
    assert list(tmp_path.iterdir()) == []


def test_scenario_file_and_noise_flag_errors_name_the_flag(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_bytes(b"\xff\xfe")
    for argv, match in (
            (["--scenario", str(tmp_path / "missing.json")], "--scenario '"),
            (["--scenario", str(bad)], "is not UTF-8 text"),
            (["--noise-seed", "0,1", "--noise-bound", "0.01", "--noise-band", "100,10"],
             "--noise-bound / --noise-band / --noise-count: "),
            (["--noise-seed", "0,1", "--noise-bound", "0.01", "--noise-count", "17"],
             "--noise-bound / --noise-band / --noise-count: ")):
        assert main(["sweep", *argv, "--gamma", "10,20", "--out", str(tmp_path / "s.zarr")]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1, err
    assert main(["simulate", "--scenario", str(tmp_path / "missing.json")]) == 2
    assert "--scenario '" in capsys.readouterr().err and not (tmp_path / "s.zarr").exists()
