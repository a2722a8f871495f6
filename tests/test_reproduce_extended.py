"""``vibrissa reproduce --extended``: the elastic vibrissa next to the rod (figures,
scenarios, metrics table), on a short horizon; the shape geometry by hand."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from vibrissa import figures
from vibrissa import reproduce as R
from vibrissa.reproduce import extended as E
from vibrissa.scenario import Scenario

SHORT = 0.5   # s: every extended case, all figures, in a few seconds


# ----------------------------------------------------------------------------- geometry
def test_chain_points_of_a_two_link_chain_by_hand():
    # phi = 0.1, theta1 = -0.2: the base segment at 0.1 rad, the upper one at -0.1 rad
    # from the upright, each 0.02 m long
    x, z = figures.chain_points([0.1, -0.2], 0.04)
    l = 0.02
    np.testing.assert_allclose(x, [0.0, l * math.sin(0.1), l * math.sin(0.1) - l * math.sin(0.1)], atol=1e-15)
    np.testing.assert_allclose(z, [0.0, l * math.cos(0.1), 2 * l * math.cos(0.1)], rtol=1e-15)
    # numbers: joint (1.99667e-3, 1.99001e-2) m, tip (0, 3.98002e-2) m
    assert x[1] == pytest.approx(1.996668e-3, rel=1e-6) and z[1] == pytest.approx(1.990008e-2, rel=1e-6)
    assert abs(x[2]) < 1e-18 and z[2] == pytest.approx(3.980017e-2, rel=1e-6)


def test_chain_points_rod_three_links_and_rows():
    x, z = figures.chain_points([0.3], 0.04)          # the rigid rod: base and tip
    np.testing.assert_allclose([x[1], z[1]], [0.04 * math.sin(0.3), 0.04 * math.cos(0.3)], rtol=1e-15)
    q = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, -0.3]])  # two instants of a 3-link chain
    x, z = figures.chain_points(q, 0.03)
    assert x.shape == z.shape == (2, 4)
    np.testing.assert_allclose(z[0], [0.0, 0.01, 0.02, 0.03], rtol=1e-15)
    np.testing.assert_allclose(x[0], 0.0, atol=0.0)
    absolute = [0.1, 0.3, 0.0]
    np.testing.assert_allclose(x[1], np.concatenate([[0.0], np.cumsum(0.01 * np.sin(absolute))]), rtol=1e-15)
    np.testing.assert_allclose(np.hypot(np.diff(x[1]), np.diff(z[1])), 0.01, rtol=1e-14)   # segment lengths


def test_snapshot_times_around_the_gust_and_in_the_steady_oscillation():
    sc = Scenario.paper("exploratory", "dual", plant="elastic:2")
    (g_label, gust), (s_label, steady) = figures.snapshot_times(sc)
    np.testing.assert_allclose(gust, [18.0, 19.0, 20.0, 21.0, 22.0])
    assert steady.size == 4 and steady[0] > 23.0 and steady[-1] < sc.t_end
    np.testing.assert_allclose(np.diff(steady), 0.25 / sc.ref_freq)    # quarter periods of y_ref
    passive = Scenario.paper("passive", plant="elastic:3")
    np.testing.assert_allclose(np.diff(figures.snapshot_times(passive)[1][1]), 0.5 * math.pi / passive.F_omega)
    short = figures.snapshot_times(sc.replace(t_end=SHORT))
    for label, times in short:
        assert "beyond t_end = 0.5 s" in label
        np.testing.assert_allclose(times, [0.125, 0.25, 0.375, 0.5])


def test_extended_cases_cover_plants_modes_adaptors():
    cs = E.extended_cases()
    assert {(c.plant, c.mode, c.adaptor) for c in cs} == {
        (p, m, a) for p in ("rod", "elastic:2", "elastic:3") for m in ("passive", "exploratory", "foveal")
        for a in ("monotone", "dual")}
    assert len(cs) == 18 and len({c.key for c in cs}) == 18
    for c in cs:
        assert c.scenario == Scenario.paper(c.mode, c.adaptor, plant=c.plant)
        assert c.scenario.t_end == R.HORIZON == 40.0


# ----------------------------------------------------------------------------- end to end, short
@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce_extended")
    (out / "summary.md").write_text("# the paper's summary\n")   # as after the paper's part
    lines: list[str] = []
    written = R.reproduce_extended(out, t_end=SHORT, progress=lines.append)
    return out, written, lines


def test_extended_writes_every_figure_and_scenario(short_run):
    out, written, lines = short_run
    for mode in E.MODES:
        for adaptor in E.ADAPTORS:
            for kind in ("signals", "shapes"):
                for ext in ("png", "pdf"):
                    p = out / f"ext_{mode}_{adaptor}_{kind}.{ext}"
                    assert p.is_file() and p.stat().st_size > 0 and p in written, p
    for c in E.extended_cases(SHORT):
        js = out / f"ext_{c.key}.json"
        assert js in written and Scenario.from_json(js.read_text()) == c.scenario
    for name in ("extended.md", "extended.csv", "summary.md"):
        assert out / name in written
    assert sum(" extended case " in l for l in lines) == 18
    assert sum(" extended figure " in l for l in lines) == 12


def test_extended_metrics_table_has_a_row_per_plant_mode_adaptor(short_run):
    out, _, _ = short_run
    rows = list(csv.DictReader(open(out / "extended.csv")))
    keys = [(r["plant"], r["mode"], r["adaptor"]) for r in rows]
    assert sorted(keys) == sorted((c.plant, c.mode, c.adaptor) for c in E.extended_cases())
    for r in rows:
        assert float(r["t_end"]) == SHORT
        for col in E.METRIC_COLUMNS + E.COUNTER_COLUMNS + ("bend_max", "seconds", "us_per_step"):
            assert r[col] != "", col
        assert (float(r["bend_max"]) > 0.0) == (r["plant"] != "rod")
    # the numbers are the run metrics of the scenario (a re-run gives them exactly)
    from vibrissa import simulate

    r = next(r for r in rows if r["plant"] == "elastic:3" and r["mode"] == "foveal" and r["adaptor"] == "dual")
    m = simulate(Scenario.paper("foveal", "dual", plant="elastic:3", t_end=SHORT), metrics=True).metrics
    for key in E.METRIC_COLUMNS:   # NaN where a window does not fit the short horizon
        np.testing.assert_equal(float(r[key]), m[key], err_msg=key)
    assert m["k_max"] > 0 and m["u_max"] > 0
    assert int(r["accepted"]) == m["accepted"]
    md = (out / "extended.md").read_text()
    table = [l for l in md.split("## Run metrics")[1].split("##")[0].splitlines() if l.startswith("| ")]
    head, body = table[0], table[1:]
    assert "D_Mu" in head and "k(t_end)" in head and "theta" in head
    assert sorted(tuple(c.strip() for c in l.split("|")[1:4]) for l in body) == sorted(keys)
    assert f"t_end = {SHORT:g} s (shortened from the paper's 40 s)" in md
    assert "total wall time of the extended part" in md
    summary = (out / "summary.md").read_text()
    assert summary.startswith("# the paper's summary\n") and "## Extended: the elastic vibrissa" in summary
    assert sum(l.startswith("| elastic:2 |") for l in summary.splitlines()) == 6


def test_extended_figure_titles_state_the_horizon(short_run, monkeypatch):
    out, _, _ = short_run
    import matplotlib.pyplot as plt

    titles = []

    def save(fig, out_dir, stem):
        titles.append(fig.get_suptitle())
        plt.close(fig)
        return []
    monkeypatch.setattr(figures, "save", save)
    results = E.run_extended([c for c in E.extended_cases(SHORT) if c.mode == "passive" and c.adaptor == "dual"],
                             progress=lambda s: None)
    for job in E.figure_jobs(results):
        E.draw(job, out)
    assert len(titles) == 2
    for t in titles:
        assert "t_end = 0.5 s" in t and "rod vs elastic:2 vs elastic:3" in t


# ----------------------------------------------------------------------------- the command line
def test_cli_extended_flag_reaches_reproduce(monkeypatch, tmp_path):
    import vibrissa.reproduce
    from vibrissa.cli import main

    calls = []
    monkeypatch.setattr(vibrissa.reproduce, "reproduce", lambda out, **kw: calls.append((Path(out), kw)))
    assert main(["reproduce", "--out", str(tmp_path), "--extended", "--quick"]) == 0
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    # the default call is exactly as before --extended existed
    assert calls == [(tmp_path, {"quick": True, "extended": True}), (tmp_path, {"quick": False})]


def test_figures_refuse_what_they_cannot_draw():
    """Empty inputs and a failed run's missing states: a clear error, not numpy's (or a
    snapshot drawn from the state held past where the run stopped)."""
    import matplotlib

    matplotlib.use("Agg")
    from vibrissa import SimulationError, simulate

    s = Scenario.paper("passive", t_end=0.5)
    with pytest.raises(ValueError, match="nothing to plot: the trajectory has no computed samples of phi"):
        figures.fig_case(simulate(s, t_eval=[]), s, "phi", {}, "x")
    for fn in (lambda: figures.fig_plants({}, {}, "phi", {}, "x"), lambda: figures.fig_shapes({}, {}, "x")):
        with pytest.raises(ValueError, match="needs the trajectory of at least one plant"):
            fn()
    with pytest.raises(SimulationError) as info:
        simulate(s.replace(plant="elastic:2"), t_eval=np.linspace(0, 0.5, 51), max_steps=20)
    failed = info.value.trajectory
    with pytest.raises(ValueError, match=r"no computed state at t = 0.4 s: the trajectory \(status 'max_steps'\)"):
        figures.coordinates_at(failed, 0.4)
