"""vibrissa.sweep / sweep_points: grid layout, validation before work, determinism, agreement
with single simulations, failing points.

Layout and validation tests use a deterministic stand-in for the backend (a function of
the scenario fields) so that the expected value of every grid cell is known independently
of the sweep's ordering; the determinism and agreement tests use the real extension.
"""
from __future__ import annotations

import hashlib
import itertools
import json

import numpy as np
import pytest

import vibrissa
from vibrissa.noise import Noise
from vibrissa.options import SolverOptions
from vibrissa.scenario import PAPER_MODES, Scenario
from vibrissa.sweeps import backend
from vibrissa.sweeps import grid_scenarios, sweep, sweep_points
from vibrissa.sweeps.backend import METRICS

M = len(METRICS)


def fake_metrics(s: Scenario) -> np.ndarray:
    """A distinct, deterministic row per scenario (depends on every field)."""
    h = int(hashlib.sha256(s.to_json(sort_keys=True).encode()).hexdigest()[:12], 16)
    return s.gamma + 1e3 * s.sigma + 1e6 * s.t_d + 10.0 * s.ref_freq + np.arange(M) + (h % 9973) / 9973


class Spy:
    """Stand-in for vibrissa.sweeps.backend.evaluate that records its calls."""

    def __init__(self, fail=lambda s: None):
        self.calls = []
        self.fail = fail

    def __call__(self, scenarios, *, options, transient, workers):
        self.calls.append(dict(n=len(scenarios), options=options, transient=transient, workers=workers))
        metrics = np.array([fake_metrics(s) for s in scenarios]).reshape(len(scenarios), M)
        status = np.zeros(len(scenarios), dtype=np.int64)
        messages = [""] * len(scenarios)
        for i, s in enumerate(scenarios):
            why = self.fail(s)
            if why:
                status[i], messages[i] = 7, why
                metrics[i] = np.nan
        return backend.BatchResult(metrics, status, messages)


@pytest.fixture
def spy(monkeypatch):
    s = Spy()
    monkeypatch.setattr(backend, "evaluate", s)
    return s


BASE = Scenario.paper("foveal", adaptor="dual", t_end=3.0)


# ----------------------------------------------------------------------------- layout
def test_package_exposes_the_functions():
    assert vibrissa.sweep is sweep
    assert vibrissa.sweep_points is sweep_points


def test_grid_shape_coords_order_and_cell_values(spy):
    gammas, sigmas, tds = [50.0, 10.0, 200.0], [0.5, 0.05], [2.0, 0.25, 1.0, 0.5]
    ds = sweep(BASE, t_d=tds, gamma=gammas, sigma=sigmas, chunk=5, workers=1)
    assert ds["e_rms"].dims == ("t_d", "gamma", "sigma")
    assert dict(ds.sizes) == {"t_d": 4, "gamma": 3, "sigma": 2}
    assert ds["t_d"].values.tolist() == tds          # in the order given, not sorted
    assert ds["gamma"].values.tolist() == gammas
    assert ds["sigma"].values.tolist() == sigmas
    assert json.loads(ds.attrs["axes"]) == ["t_d", "gamma", "sigma"]
    assert Scenario.from_json(ds.attrs["base"]) == BASE
    assert json.loads(ds.attrs["solver"]) == SolverOptions().to_dict()
    assert ds.attrs["transient"] == 5.0 and ds.attrs["hysteresis"] == SolverOptions().hysteresis
    assert set(METRICS) | {"status", "message"} == set(ds.data_vars)
    for td, g, sg in itertools.product(tds, gammas, sigmas):
        want = fake_metrics(BASE.replace(t_d=td, gamma=g, sigma=sg))
        got = [ds[m].sel(t_d=td, gamma=g, sigma=sg).item() for m in METRICS]
        assert got == want.tolist()
    assert (ds.status.values == 0).all() and set(ds.message.values.ravel()) == {""}
    assert sum(c["n"] for c in spy.calls) == 24 and [c["n"] for c in spy.calls] == [5] * 4 + [4]


def test_mode_axis_sets_the_paper_reference_and_noise_seed_axis(spy):
    noise = dict(bound=0.05, band=(10.0, 100.0), count=3)
    ds = sweep(BASE, mode=["passive", "foveal", "exploratory"], noise_seed=[3, 1], noise=noise)
    assert ds["mode"].values.tolist() == ["passive", "foveal", "exploratory"]
    assert ds["noise_seed"].values.tolist() == [3, 1]
    for mode, seed in itertools.product(PAPER_MODES, [3, 1]):
        amp, freq = PAPER_MODES[mode]
        s = BASE.replace(ref_amp=amp, ref_freq=freq, noise=Noise.smooth(0.05, (10.0, 100.0), 3, seed=seed))
        assert ds["k_max"].sel(mode=mode, noise_seed=seed).item() == fake_metrics(s)[1]
    assert json.loads(ds.attrs["noise"]) == {"bound": 0.05, "band": [10.0, 100.0], "count": 3}


def test_other_fields_are_sweepable(spy):
    ds = sweep(BASE, lam=[0.1, 0.3], dual_switch=[0.5, 1.0], kappa=[0.5], adaptor=["decay", "dual"])
    assert ds.e_rms.dims == ("lam", "dual_switch", "kappa", "adaptor")
    s = BASE.replace(lam=0.3, dual_switch=0.5, kappa=0.5, adaptor="decay")
    assert ds.e_rms.sel(lam=0.3, dual_switch=0.5, kappa=0.5, adaptor="decay").item() == fake_metrics(s)[4]


def test_grid_scenarios_flat_order_is_row_major():
    scen = grid_scenarios(BASE, gamma=[1.0, 2.0], sigma=[0.1, 0.2, 0.3])
    assert [(s.gamma, s.sigma) for s in scen] == list(itertools.product([1.0, 2.0], [0.1, 0.2, 0.3]))


def test_options_reach_the_backend(spy):
    want = SolverOptions(rtol=1e-8, atol=1e-11, hysteresis=1e-4)
    sweep(BASE, gamma=[1.0, 2.0], rtol=1e-8, atol=1e-11, hysteresis=1e-4, transient=2.0, workers=2)
    assert spy.calls == [dict(n=2, options=want, transient=2.0, workers=2)]
    # the same as an options object, or an object with overrides on top
    sweep(BASE, gamma=[1.0, 2.0], options=want, transient=2.0, workers=2)
    sweep_points([BASE, BASE.replace(gamma=2.0)], options=SolverOptions(rtol=1e-8), atol=1e-11,
                 hysteresis=1e-4, transient=2.0, workers=2)
    assert spy.calls[1:] == [dict(n=2, options=want, transient=2.0, workers=2)] * 2


def test_sweep_points_dimension_and_varying_fields(spy):
    pts = [BASE, BASE.replace(gamma=7.0), BASE.replace(gamma=9.0, adaptor="decay")]
    ds = sweep_points(pts, chunk=2)
    assert ds.e_rms.dims == ("point",) and ds.sizes["point"] == 3
    assert ds["gamma"].values.tolist() == [50.0, 7.0, 9.0]
    assert ds["adaptor"].values.tolist() == ["dual", "dual", "decay"]
    assert "sigma" not in ds.coords
    for i, s in enumerate(pts):
        assert ds.k_final.values[i] == fake_metrics(s)[0]
        rebuilt = Scenario.from_json(ds.attrs["base"]).replace(
            **{f: ds[f].values[i].item() if hasattr(ds[f].values[i], "item") else ds[f].values[i]
               for f in json.loads(ds.attrs["varying"])})
        assert rebuilt == s


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("axes,match", [
    (dict(gama=[1.0]), r"'gama' is not a Scenario field"),
    # it computed every point, then failed building the Dataset (a 2-D coordinate)
    (dict(plant_params=[{"k_bend": 0.01}, {"k_bend": 0.02}]),
     r"'plant_params': a sweep axis holds plain values; sweep each plant parameter by its name"),
    (dict(gamma=[]), r"'gamma' is empty"),
    (dict(gamma=5.0), r"'gamma' must be a list of values, got 5.0"),
    (dict(gamma="10,20"), r"'gamma' must be a list"),
    (dict(gamma=np.ones((2, 2))), r"'gamma' must be a 1-D list"),
    (dict(gamma=[10.0, -1.0]), r"axis 'gamma': value -1.0 is invalid: Scenario.gamma must be > 0"),
    (dict(sigma=[0.1, float("nan")]), r"axis 'sigma': value nan is invalid: Scenario.sigma must be finite"),
    (dict(t_d=[1.0, "2"]), r"axis 't_d': value '2' is invalid: Scenario.t_d must be a real number"),
    (dict(gamma=[1.0, 2.0, 1.0]), r"'gamma' repeats the value 1.0"),
    (dict(adaptor=["dual", "fast"]), r"axis 'adaptor': value 'fast' is invalid"),
    (dict(mode=["foveal", "sleepy"]), r"axis 'mode': value 'sleepy' is not one of passive"),
    (dict(mode=["foveal"], ref_amp=[0.1]), r"'mode' and 'ref_amp'"),
    (dict(noise_seed=[1, 2]), r"'noise_seed' needs noise="),
    (dict(noise_seed=[1, 2**63], noise=dict(bound=0.01, band=(10, 100), count=3)),
     r"'noise_seed': value 9223372036854775808 must be an integer in 0..2\*\*63 - 1"),
])
def test_invalid_axes_are_refused_before_any_work(spy, axes, match):
    with pytest.raises(ValueError, match=match):
        sweep(BASE, **axes)
    assert spy.calls == []


def test_noise_options_take_numpy_scalars_like_numbers(spy):
    noise = dict(bound=np.array(0.01), band=(np.float64(10), 100), count=np.array(3))
    ds = sweep(BASE, noise_seed=[np.int64(2), 5], noise=noise)
    assert json.loads(ds.attrs["noise"]) == {"bound": 0.01, "band": [10.0, 100.0], "count": 3}
    assert ds["noise_seed"].values.tolist() == [2, 5]


def test_invalid_grid_point_names_the_point(spy):
    # Each axis is valid alone, but lam = 0.05 with noise of bound 0.1 violates (8).
    with pytest.raises(ValueError, match=r"sweep point lam=0.05, noise_seed=0 is invalid: .*bound \(8\)"):
        sweep(BASE, lam=[0.3, 0.05], noise_seed=[0, 1], noise=dict(bound=0.1, band=(1, 50), count=2))
    assert spy.calls == []


@pytest.mark.parametrize("kwargs,match", [
    (dict(noise=[(0.01, 1.0, 0.0)]), r"noise must be dict\(bound=..., band=\(lo, hi\), count=...\)"),
    (dict(noise=dict(bound=0.1, band=(1, 5))), r"noise needs 'count'"),
    (dict(noise=dict(bound=0.1, band=(1, 5), count=2, seed=3)), r"noise has no option 'seed'"),
    (dict(noise=dict(bound=0.1, band=(5, 1), count=2)), r"band must satisfy"),
    (dict(noise=dict(bound=10**400, band=(1, 5), count=2)), r"noise bound \(rad\) must be a real number, finite, got an integer of about 401"),
    (dict(noise=dict(bound=0.1, band=(1, 10**400), count=2)), r"noise band\[1\] \(rad/s\) must be a real number, finite"),
    (dict(noise=dict(bound=0.1, band="12", count=2)), r"noise band must be \(omega_lo, omega_hi\)"),
    (dict(noise=dict(bound=0.1, band=(True, 5), count=2)), r"noise band\[0\] \(rad/s\) must be"),
    (dict(noise=dict(bound=0.1, band=(1, 5), count=2.0)), r"noise count must be a positive integer"),
    (dict(rtol=0.0), r"rtol must be in \[2.22e-15, 1\)"),
    (dict(transient=-1.0), r"transient must be finite and >= 0"),
    (dict(hysteresis=-1.0), r"hysteresis must be finite and >= 0"),
    (dict(workers=0), r"workers must be a positive integer"),
    (dict(chunk=2.5), r"chunk must be a positive integer"),
    (dict(out="result.csv"), r"must end in .zarr or .nc"),
])
def test_invalid_options_are_refused_before_any_work(spy, kwargs, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    axes = dict(gamma=[1.0, 2.0])
    if "noise" in kwargs:
        axes["noise_seed"] = [0]
    with pytest.raises(ValueError, match=match):
        sweep(BASE, **kwargs, **axes)
    assert spy.calls == []
    assert list(tmp_path.iterdir()) == []


def test_failing_point_is_recorded_and_the_sweep_goes_on(monkeypatch):
    spy = Spy(fail=lambda s: "step size underflow at t = 1.5" if (s.gamma, s.sigma) == (20.0, 0.5) else None)
    monkeypatch.setattr(backend, "evaluate", spy)
    ds = sweep(BASE, gamma=[10.0, 20.0, 30.0], sigma=[0.1, 0.5], chunk=2)
    assert ds.status.sel(gamma=20.0, sigma=0.5).item() == 7
    assert ds.message.sel(gamma=20.0, sigma=0.5).item() == "step size underflow at t = 1.5"
    assert np.isnan(ds.e_rms.sel(gamma=20.0, sigma=0.5).item())
    ok = ds.status.values != 7
    assert ok.sum() == 5 and np.isfinite(ds.e_rms.values[ok]).all()
    assert ds.k_final.sel(gamma=30.0, sigma=0.5).item() == fake_metrics(BASE.replace(gamma=30.0, sigma=0.5))[0]


def test_wrongly_shaped_backend_result_is_an_error(monkeypatch):
    def short(scenarios, **kw):
        return backend.BatchResult(np.zeros((len(scenarios) - 1, M)), np.zeros(len(scenarios) - 1), [""])
    monkeypatch.setattr(backend, "evaluate", short)
    with pytest.raises(RuntimeError, match="sweep backend returned"):
        sweep(BASE, gamma=[1.0, 2.0])


def test_progress_reports_every_chunk(spy):
    seen = []
    sweep(BASE, gamma=[1.0, 2.0, 3.0, 4.0, 5.0], chunk=2, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(0, 5), (2, 5), (4, 5), (5, 5)]


# ----------------------------------------------------------------------------- real backend
SHORT = Scenario.paper("foveal", adaptor="dual", t_end=3.0, gust_time=1.5, gust_width=0.1)


def _same(a, b):
    for v in list(METRICS) + ["status"]:
        assert np.array_equal(a[v].values, b[v].values, equal_nan=True), v
    assert a.message.values.tolist() == b.message.values.tolist()


def test_results_do_not_depend_on_chunk_or_workers():
    base = SHORT.replace(t_end=1.2, gust_time=0.8)  # exits, dwells and the gust within it
    axes = dict(gamma=[10.0, 60.0, 200.0], sigma=[0.05, 0.5], t_d=[0.1, 0.25])
    ref = sweep(base, workers=1, chunk=12, transient=0.5, **axes)
    assert (ref.status.values == 0).all(), ref.message.values
    assert np.isfinite(ref.e_rms.values).all() and (ref.k_max.values > 0).all()
    assert (ref.exits.values > 0).all()
    for workers, chunk in [(2, 12), (2, 1), (1, 5), (2, 7)]:
        _same(ref, sweep(base, workers=workers, chunk=chunk, transient=0.5, **axes))
    # and the grid cells are the points evaluated one by one
    flat = grid_scenarios(base, **axes)
    pts = sweep_points(flat, workers=2, chunk=3, transient=0.5)
    for m in METRICS:
        assert np.array_equal(pts[m].values, ref[m].values.ravel(), equal_nan=True), m


def test_sweep_values_equal_single_simulations():
    from vibrissa import simulate


    scen = [SHORT.replace(gamma=g, sigma=sg) for g, sg in [(10.0, 0.05), (120.0, 0.5)]] + [
        Scenario.paper("passive", adaptor="decay", t_end=2.0)]
    ds = sweep_points(scen, transient=0.5)
    assert (ds.status.values == 0).all(), ds.message.values
    for i, s in enumerate(scen):
        traj = simulate(s)
        k_final, k_max = ds.k_final.values[i], ds.k_max.values[i]
        assert k_final == pytest.approx(traj.k[-1], rel=1e-12, abs=1e-300)
        # the sweep also samples the interior collocation nodes (docs/metrics.md): its
        # maximum includes the step points' and exceeds it by at most the dense
        # output's error (~ rtol)
        assert k_max >= np.max(traj.k)
        assert k_max == pytest.approx(np.max(traj.k), rel=1e-6)
        assert ds.exits.values[i] == len(traj.exits)
        assert ds.accepted.values[i] == traj.stats["accepted"]  # the same steps


@pytest.mark.slow
def test_full_horizon_foveal_sweep_equals_single_simulations():
    from vibrissa import simulate

    scen = [Scenario.paper("foveal", adaptor="dual", gamma=g, t_d=td) for g, td in [(10.0, 0.25), (200.0, 2.0)]]
    ds = sweep_points(scen)
    for i, s in enumerate(scen):
        traj = simulate(s)
        assert ds.k_final.values[i] == pytest.approx(traj.k[-1], rel=1e-12)
        assert ds.k_max.values[i] == pytest.approx(np.max(traj.k), rel=1e-12)
        assert ds.exits.values[i] == len(traj.exits)


def test_points_stopped_by_a_run_limit_are_recorded_and_the_others_finish():
    # k0 = 5 N m/rad already exceeds the cap k_max = 1: those points stop at once.
    ds = sweep(SHORT, k0=[0.0, 5.0], gamma=[10.0, 100.0], k_max=1.0, transient=0.5, chunk=3, workers=2)
    assert (ds.status.sel(k0=0.0).values == 0).all()
    assert (ds.status.sel(k0=5.0).values != 0).all()
    for msg in ds.message.sel(k0=5.0).values:
        assert "k_max" in msg and "exceeded" in msg
    assert np.isnan(ds.e_rms.sel(k0=5.0).values).all()
    alone = sweep(SHORT, gamma=[10.0, 100.0], k_max=1.0, transient=0.5)
    for m in METRICS:
        assert np.array_equal(ds[m].sel(k0=0.0).values, alone[m].values, equal_nan=True), m


def test_run_limits_are_validated_and_passed_on(spy):
    with pytest.raises(ValueError, match=r"max_steps must be a positive integer <= 2\*\*62"):
        sweep(BASE, gamma=[1.0], max_steps=0)
    with pytest.raises(ValueError, match="k_max must be > 0"):
        sweep(BASE, gamma=[1.0], k_max=-1.0)
    assert spy.calls == []


def test_points_shorter_than_the_transient_are_warned_about(spy, caplog):
    import logging

    with caplog.at_level(logging.WARNING, logger="vibrissa.sweeps"):
        sweep(BASE.replace(t_end=2.0), gamma=[1.0, 2.0])
    assert "2 of 2 points end at or before the transient T_tr = 5 s" in caplog.text
    assert "fraction_outside, e_max, e_rms" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="vibrissa.sweeps"):
        sweep(BASE.replace(t_end=2.0), gamma=[1.0, 2.0], transient=1.0)
    assert "transient" not in caplog.text


def test_a_noise_seed_axis_does_not_replace_the_base_noise_silently(spy):
    noisy = BASE.replace(noise=((0.001, 30.0, 0.0),))
    with pytest.raises(ValueError, match="would replace the base scenario's own noise"):
        sweep(noisy, noise_seed=[1, 2], noise=dict(bound=0.01, band=(10, 100), count=3))
    assert spy.calls == []
