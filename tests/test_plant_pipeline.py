"""Plants through the whole pipeline: Scenario.plant -> generated C -> extension ->
Trajectory, sweeps and the CLI, for the shipped elastic chains and for a user-described
plant compiled at run time. Independent sides: a scipy integration of a hand-written
user plant, the rigid rod as the stiff limit of the elastic chain (with its rate), and
the class-(2) verdicts of tests/test_plants.py."""
from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import vibrissa
from vibrissa import Scenario, SimulationError, simulate, sweep
from vibrissa import plants
from vibrissa.model import parameters as P
from vibrissa.model.mechanics import MultibodySystem
from vibrissa.runtime_build import CompilerError, compile_plant
from user_plants import SPRING_ROD_PARAMETERS, spring_rod, spring_rod_build


# -- the shipped chains ----------------------------------------------------------------

@pytest.mark.parametrize("plant", ["elastic:2", "elastic:3"])
@pytest.mark.parametrize("adaptor", ["monotone", "decay", "dual"])
def test_elastic_runs_every_adaptor(plant, adaptor):
    sc = Scenario.paper("exploratory", adaptor, plant=plant, t_end=0.3)
    tr = simulate(sc)
    n = int(plant.split(":")[1])
    assert tr.status == "ok" and tr.q.shape == (len(tr.t), n) and tr.dq.shape == (len(tr.t), n)
    assert tr.coordinates == ("phi",) + tuple(f"theta{i}" for i in range(1, n))
    np.testing.assert_array_equal(tr.phi, tr.q[:, 0])
    np.testing.assert_array_equal(tr.dphi, tr.dq[:, 0])
    # the error is the base angle's: e = phi - y_ref (no noise)
    y_ref = sc.ref_amp * np.sin(2 * np.pi * sc.ref_freq * tr.t)
    np.testing.assert_allclose(tr.e, tr.phi - y_ref, atol=1e-15)
    assert np.all(np.isfinite(tr.q)) and np.any(tr.q[:, 1] != 0.0)   # the joint bends
    assert len(tr.entries) > 0


def test_elastic_results_do_not_depend_on_the_thread_count():
    scs = [Scenario.paper(m, a, plant="elastic:3", t_end=0.5) for m in ("exploratory", "foveal") for a in ("decay", "dual")]
    one = vibrissa.simulate_many(scs, workers=1)
    two = vibrissa.simulate_many(scs, workers=2)
    for a, b, sc in zip(one, two, scs):
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.k, b.k)
        assert a.stats == b.stats
        np.testing.assert_array_equal(a.k, simulate(sc).k)


def test_trajectory_files_carry_every_coordinate(tmp_path):
    from vibrissa.trajectory import Trajectory

    tr = simulate(Scenario.paper("exploratory", "decay", plant="elastic:3", t_end=0.2))
    ds = tr.to_xarray()
    assert list(ds.coordinate.values) == ["phi", "theta1", "theta2"]
    assert ds.q.attrs["units"] == "rad" and ds.dq.attrs["units"] == "rad/s"
    assert ds.phi.attrs["long_name"] == "base segment angle"
    for name in ("a.npz", "a.nc"):
        back = Trajectory.load(tr.save(tmp_path / name))
        np.testing.assert_array_equal(back.q, tr.q)
        np.testing.assert_array_equal(back.dq, tr.dq)
        assert back.scenario == tr.scenario
    rod = simulate(Scenario.paper("passive", t_end=0.2)).to_xarray()
    assert rod.phi.attrs == {"long_name": "rod angle", "units": "rad"}
    assert list(rod.coordinate.values) == ["phi"] and rod.q.shape == (rod.time.size, 1)


def test_each_plant_module_has_the_declared_tables():
    from vibrissa import _core
    from vibrissa.model import automaton as A
    from vibrissa.model import metrics as MET
    from vibrissa.runtime_build import core_for

    assert _core.PLANT == "rod" and _core.STATE_NAMES == P.STATE_NAMES == ("phi", "dphi", "k")
    for name in ("elastic:2", "elastic:3"):
        core = core_for(name)
        lay = P.layout(plants.plant(name))
        assert core.PLANT == name and core.STATE_NAMES == lay.state_names and core.NP == lay.np
        assert core.AUTOMATA == _core.AUTOMATA == tuple(a.name for a in A.AUTOMATA)
        assert core.MET_COUNT == len(MET.OBSERVED)


def test_rod_is_the_default_and_unchanged():
    a = simulate(Scenario.paper("foveal", "decay", t_end=1.0))
    b = simulate(Scenario.paper("foveal", "decay", plant="rod", t_end=1.0))
    np.testing.assert_array_equal(a.k, b.k)
    assert a.q.shape == (len(a.t), 1) and a.coordinates == ("phi",)
    assert P.layout(plants.rod()).state_names == ("phi", "dphi", "k")


def test_stiff_chain_converges_to_the_rod():
    """k_bend -> infinity (1e3 ... 1e5 times the default; d_bend scaled as sqrt(k_bend):
    the same damping ratio of the bending mode): the chain's base angle, gain and torque
    approach the rigid rod's at the rate 1/k_bend of a static deflection
    (theta ~ torque / k_bend)."""
    t = np.linspace(0.0, 1.0, 201)
    rod = simulate(Scenario.paper("exploratory", "monotone", t_end=1.0), t_eval=t, rtol=1e-9, atol=1e-12)
    k0, d0 = plants.bending_defaults(2)
    errs = []
    for f in (1e3, 1e4, 1e5):
        sc = Scenario.paper("exploratory", "monotone", plant="elastic:2", t_end=1.0,
                            k_bend=k0 * f, d_bend=d0 * math.sqrt(f))
        tr = simulate(sc, t_eval=t, rtol=1e-9, atol=1e-12)
        errs.append([np.max(np.abs(getattr(tr, v) - getattr(rod, v))) / np.max(np.abs(getattr(rod, v)))
                     for v in ("phi", "k", "u")])
    errs = np.array(errs)
    rates = errs[:-1] / errs[1:]            # per factor 10 in k_bend: first order (measured
    # 10.5, 9.5, 9.6 then 10.1, 9.8, 9.9 for phi, k, u; below f = 1e3 the pre-asymptotic
    # range, where the bending mode's share in the torque still falls faster)
    assert np.all(errs[-1] < [1e-5, 1e-5, 1e-3]), errs
    assert np.all(rates > 8.0) and np.all(rates < 12.5), (errs, rates)


def test_a_plant_beyond_the_integrators_state_is_refused_before_its_symbolic_check():
    """elastic:8 has 17 states (the integrator holds 16): refused at once, before the
    class-(2) check, which takes minutes at that size."""
    import time

    sc = Scenario.paper("foveal", "dual", plant="elastic:8", t_end=0.05)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"'elastic:8': its closed-loop state has 17 components .* limit 16"):
        simulate(sc)
    assert time.perf_counter() - t0 < 20.0


@pytest.mark.parametrize("name", ["elastic:0", "elastic:02", "elastic:\u00b2", "elastic:\u0661",
                                  "elastic:65", "elastic:10000000", "elastic:2:foo", "elastic:-1",
                                  "elastic: 2", "Elastic:2"])
def test_plant_names_are_canonical_and_bounded(name):
    with pytest.raises(ValueError, match=r"Scenario.plant: unknown plant .*N = 1\.\.64"):
        Scenario(plant=name)


def test_a_sweep_with_a_point_not_of_class2_is_refused_before_any_integration(tmp_path):
    from vibrissa import sweep

    sc = Scenario.paper("foveal", "dual", plant="elastic:2", t_end=0.05)
    out = tmp_path / "s.nc"
    with pytest.raises(ValueError, match=r"sweep point 2: Scenario.plant 'elastic:2' is not of class \(2\)"):
        sweep(sc, k_bend=[0.0132, 0.02, 1e-300], chunk=1, workers=1, out=out)
    assert list(tmp_path.iterdir()) == []


def test_not_class2_is_refused_unless_allowed():
    sc = Scenario.paper("exploratory", plant="elastic:2:tip", t_end=0.05)
    with pytest.raises(ValueError, match="not of class \\(2\\).*high-frequency gain G.*not Hurwitz"):
        simulate(sc)
    # with the opt-out it is integrated; what goes wrong (the upright tip output is not
    # minimum phase) is reported as a status, after the run got under way (unbounded, it
    # stops with its step too small at t = 0.027 s after 4.8 M steps)
    with pytest.raises(SimulationError) as info:
        simulate(sc.replace(allow_not_class2=True), max_steps=100_000)
    exc = info.value
    assert exc.reason in ("step_too_small", "max_steps", "nonfinite", "k_max") and exc.t > 0.0
    assert exc.trajectory is not None and exc.trajectory.q.shape[1] == 2


def test_scenario_plant_fields():
    sc = Scenario.paper("foveal", "dual", plant="elastic:3", k_bend=0.03)
    assert sc.k_bend == 0.03 and sc.d_bend == plants.bending_defaults(3)[1]
    assert Scenario.from_json(sc.to_json()) == sc
    assert Scenario.from_dict(json.loads(sc.to_json())) == sc
    p = sc.to_vector()
    lay = sc.layout
    assert p.shape == (lay.np,) and p[lay.index["k_bend"]] == 0.03 and p[lay.index["lam"]] == sc.lam
    assert sc.x0.shape == (lay.nx,) == (7,)
    # a rod scenario saved before plants existed loads as the rod
    old = {k: v for k, v in Scenario().to_dict().items() if k not in ("plant", "plant_params", "allow_not_class2")}
    assert Scenario.from_dict(old) == Scenario()
    with pytest.raises(ValueError, match="Scenario.plant: unknown plant 'elastic:x'"):
        Scenario(plant="elastic:x")
    with pytest.raises(ValueError, match="no field 'k_bend'"):
        Scenario().replace(k_bend=1.0)
    with pytest.raises(ValueError, match="plant_params: unknown parameter 'm'.*Scenario field"):
        Scenario(plant="elastic:2", plant_params={"m": 1.0})
    with pytest.raises(ValueError, match="support height a"):
        Scenario(plant="elastic:3", a=0.02)
    with pytest.raises(ValueError, match="k_bend.*finite"):
        Scenario(plant="elastic:2", plant_params={"k_bend": math.nan})


def test_sweep_over_the_bending_stiffness_equals_simulate():
    base = Scenario.paper("exploratory", "decay", plant="elastic:2", t_end=2.0)
    ds = sweep(base, k_bend=[0.005, 0.05], workers=2)
    assert (ds.status.values == 0).all()
    for i, kb in enumerate(ds.k_bend.values):
        tr = simulate(base.replace(k_bend=float(kb)), metrics=True)
        assert float(ds.k_final.values[i]) == tr.metrics["k_final"]
    with pytest.raises(ValueError, match="plant parameters of elastic:2: d_bend, k_bend"):
        sweep(base, k_bnd=[1.0])


def test_cli_plant(capsys):
    from vibrissa.cli import main

    assert main(["analyze", "--plant", "elastic:2", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["class2"] and rep["zero_dynamics"]["dimension"] == 2 and rep["zero_dynamics"]["minimum_phase"]
    assert main(["analyze", "--plant", "elastic:2:tip"]) == 0
    assert "not Hurwitz" in capsys.readouterr().out
    assert main(["simulate", "--plant", "elastic:3", "--mode", "foveal"]) == 0
    assert json.loads(capsys.readouterr().out)["t_end"] == 40.0
    assert main(["simulate", "--plant", "elastic:2:tip"]) == 2
    assert "not of class (2)" in capsys.readouterr().err


# -- a user-described plant, compiled at run time ----------------------------------------

def _sprung_rod(name="sprung_rod_test") -> plants.Plant:
    def build(par, F, M_u):
        s = MultibodySystem(gravity=par["g"])
        s.add_link("rod", par["m"], par["L"])
        s.add_joint_spring("base_spring", "rod", par["k_base"])
        s.add_joint_damper("base_damper", "rod", par["d_base"])
        s.add_point_force("tip_force", "rod", par["L"], F)
        s.add_joint_torque("control_torque", "rod", M_u)
        return s
    return plants.Plant(name, (plants.Parameter("m", "kg", 0.003), plants.Parameter("L", "m", 0.04),
                               plants.Parameter("k_base", "N*m/rad", 2e-3), plants.Parameter("d_base", "N*m*s/rad", 1e-5),
                               plants.Parameter("g", "m/s^2", 9.81)), build, coordinates=("phi",))


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VIBRISSA_CACHE", str(tmp_path))
    return tmp_path


def test_user_plant_against_scipy_on_a_hand_written_model(cache):
    """J phi'' = (L/2) m g sin phi - k_base phi - d_base phi' + L cos phi F + M_u, J = m L^2/3,
    with the lambda-tracker and the monotone law gamma max(0, |e| - lam)^2 (one smooth
    field at hysteresis 0: no events needed), integrated by scipy."""
    plant = _sprung_rod()
    vibrissa.compile(plant)
    sc = Scenario.paper("exploratory", "monotone", plant=plant.name, t_end=1.0, k_base=3e-3)
    t = np.linspace(0, 1.0, 101)
    tr = simulate(sc, t_eval=t, rtol=1e-10, atol=1e-13, hysteresis=0.0)

    m, L, g, kb, db = sc.m, sc.L, sc.g, 3e-3, 1e-5
    J = m * L**2 / 3
    w = 2 * np.pi * sc.ref_freq

    def f(t, x):
        phi, dphi, k = x
        e, de = phi - sc.ref_amp * np.sin(w * t), dphi - sc.ref_amp * w * np.cos(w * t)
        kd = sc.gamma * max(0.0, abs(e) - sc.lam) ** 2
        u = -(k * e + sc.kappa * (kd * e + k * de))
        F = sc.F_amp * np.cos(sc.F_omega * t) + sc.gust_amp * np.exp(-((t - sc.gust_time) / sc.gust_width) ** 2)
        return [dphi, ((L / 2) * m * g * np.sin(phi) - kb * phi - db * dphi + L * np.cos(phi) * F + u) / J, kd]

    ref = solve_ivp(f, (0, 1.0), [0, 0, 0], method="Radau", t_eval=t, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(tr.phi, ref.y[0], atol=2e-8)
    np.testing.assert_allclose(tr.k, ref.y[2], rtol=1e-6, atol=1e-12)


def test_user_plant_cache_and_errors(cache, monkeypatch):
    plant = _sprung_rod("sprung_rod_cache")
    mod = compile_plant(plant)
    built = list(cache.rglob("*.so"))
    assert len(built) == 1 and mod.PLANT == plant.name and mod.NX == 3
    mtime = built[0].stat().st_mtime_ns
    # the same plant again: loaded, not rebuilt
    from vibrissa import runtime_build

    runtime_build._LOADED.clear()
    compile_plant(plant)
    assert built[0].stat().st_mtime_ns == mtime and len(list(cache.rglob("*.so"))) == 1
    # readable by all (umask permitting), no temporaries left, the generated C kept
    import stat

    from vibrissa._files import umask

    assert stat.S_IMODE(built[0].stat().st_mode) == 0o755 & ~umask()
    assert not [p for p in cache.rglob("*") if p.name.startswith((".build-", "tmp"))]
    assert (built[0].parent / "generated" / "vib_model.c").is_file()
    # a damaged cache entry (a new file: the loaded one stays mapped) is built again, once
    whole = built[0].read_bytes()
    built[0].unlink()
    built[0].write_bytes(b"not an ELF file")
    runtime_build._LOADED.clear()
    assert compile_plant(plant).NX == 3 and built[0].stat().st_size > 0
    # ... also one copied in part, which the loader would map past its end (SIGBUS)
    for cut in (20_000, len(whole) // 2):
        built[0].unlink()
        built[0].write_bytes(whole[:cut])
        assert not runtime_build._whole_elf(built[0])
        runtime_build._LOADED.clear()
        assert compile_plant(plant).NX == 3 and runtime_build._whole_elf(built[0])
    # a registered name cannot be taken by another plant, nor a shipped name
    with pytest.raises(ValueError, match="another plant is registered"):
        plants.register(plant.with_output(lambda q, par: 2 * q[0], plant.name))
    with pytest.raises(ValueError, match="taken by a shipped plant"):
        plants.register(_sprung_rod("elastic:7"))
    # without a compiler: a clear error, no crash
    runtime_build._LOADED.clear()
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", str(cache))
    monkeypatch.setattr(runtime_build.sysconfig, "get_config_var", lambda name: None)
    before = sorted(cache.rglob("*"))
    with pytest.raises(CompilerError, match=r"\$CC is '/nonexistent/cc', whose program .* is not found"):
        compile_plant(_sprung_rod("sprung_rod_nocc"))  # a $CC that is not found is not skipped silently
    monkeypatch.delenv("CC")
    with pytest.raises(CompilerError, match="no C compiler"):
        compile_plant(_sprung_rod("sprung_rod_nocc"))
    assert sorted(cache.rglob("*")) == before  # nothing written without a compiler


CONCURRENT_BUILD = """
import sys
sys.path.insert(0, sys.argv[1])
from test_plant_pipeline import _sprung_rod
import vibrissa
mod = vibrissa.compile(_sprung_rod("sprung_rod_race"))
print(mod.NX)
"""


def test_concurrent_builds_of_one_plant_in_two_processes(cache, tmp_path):
    """Two processes build the same new plant at the same time: both load a whole
    extension (each builds in its own temporary folder; the output is renamed in)."""
    import subprocess
    import sys
    from pathlib import Path

    here = str(Path(__file__).parent)
    procs = [subprocess.Popen([sys.executable, "-c", CONCURRENT_BUILD, here], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-2000:] for o in outs]
    assert [o[0].strip() for o in outs] == ["3", "3"]
    assert len(list(cache.rglob("*.so"))) == 1
    assert not [p for p in cache.rglob("*") if p.name.startswith(".build-")]


def test_unwritable_cache_is_a_clear_error(tmp_path, monkeypatch):
    from vibrissa import runtime_build

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("VIBRISSA_CACHE", str(blocker))
    runtime_build._LOADED.clear()
    with pytest.raises(CompilerError, match="cache folder.*VIBRISSA_CACHE"):
        compile_plant(_sprung_rod("sprung_rod_nocache"))


def test_the_cache_follows_vibrissa_cache_then_xdg_cache_home(tmp_path, monkeypatch):
    from vibrissa.runtime_build import cache_dir

    monkeypatch.delenv("VIBRISSA_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "vibrissa" / "plants"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/xdg")  # not absolute: ignored, as the spec says
    assert cache_dir() == Path(os.path.expanduser("~")) / ".cache" / "vibrissa" / "plants"
    monkeypatch.setenv("VIBRISSA_CACHE", str(tmp_path / "own"))
    assert cache_dir() == tmp_path / "own" / "plants"


def test_a_killed_builds_folder_is_removed_by_the_next_build_and_a_running_ones_kept(tmp_path):
    from vibrissa.runtime_build import STALE_BUILD, _remove_stale_builds

    old, young, other = tmp_path / ".build-old", tmp_path / ".build-young", tmp_path / "generated"
    for folder in (old, young, other):
        (folder / "generated").mkdir(parents=True)
    past = time.time() - STALE_BUILD - 60
    os.utime(old, (past, past))
    os.utime(other, (past, past))
    _remove_stale_builds(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".build-young", "generated"]


def test_state_limit_is_enforced(cache):
    limit = vibrissa.runtime_build.state_limit()
    links = (limit - 1) // 2 + 1            # 2 N + 1 > limit
    with pytest.raises(ValueError, match="more than the integrator's limit"):
        compile_plant(plants.elastic(links))


def test_sweep_cli_over_a_plant_parameter(tmp_path):
    import xarray as xr

    from vibrissa.cli import main

    out = tmp_path / "bend.nc"
    assert main(["sweep", "--plant", "elastic:2", "--mode", "exploratory", "--k-bend", "0.005,0.05",
                 "--t-end", "1", "--out", str(out), "--quiet"]) == 0
    with xr.open_dataset(out) as ds:
        assert ds.k_bend.attrs["units"] == "N m/rad" and list(ds.k_bend.values) == [0.005, 0.05]
        assert (ds.status.values == 0).all()
        assert Scenario.from_json(ds.attrs["base"]).plant == "elastic:2"


def test_bad_user_plants_are_value_errors_naming_the_plant(cache):
    good = _sprung_rod("sprung_rod_bad")
    with pytest.raises(ValueError, match=r"a plant's name must be a non-empty string"):
        plants.Plant(5, good.parameters, good.build, coordinates=("phi",))
    with pytest.raises(ValueError, match=r"a plant's name must be a non-empty string"):
        plants.Plant(" ", good.parameters, good.build, coordinates=("phi",))
    with pytest.raises(ValueError, match=r"parameter k: default must be a finite real number, got 'abc'"):
        plants.Parameter("k", "N*m/rad", "abc")
    with pytest.raises(ValueError, match=r"a parameter's name must be an identifier"):
        plants.Parameter("k bend", "N*m/rad", 1.0)

    def broken(par, F, M_u):
        return par["nope"]
    bad = plants.Plant("sprung_rod_broken", good.parameters, broken, coordinates=("phi",))
    plants.register(bad)
    with pytest.raises(ValueError, match=r"plant 'sprung_rod_broken': its builder failed \(KeyError: 'nope'\)"):
        simulate(Scenario.paper("exploratory", plant="sprung_rod_broken", t_end=0.05))
    assert list(cache.rglob("*.so")) == []  # refused before anything was compiled


def test_plant_parameters_named_like_scenario_fields_are_refused(cache):
    """A parameter k0 took the initial gain's value (0) silently, t_end the horizon."""
    base = _sprung_rod("clash_rod")
    for name in ("k0", "t_end", "phi0"):
        params = tuple(dataclasses.replace(p, name=name) if p.name == "k_base" else p for p in base.parameters)
        with pytest.raises(ValueError, match=rf"parameter names \['{name}'\] are Scenario fields"):
            compile_plant(dataclasses.replace(base, name=f"clash_{name}", parameters=params))
    assert "clash_k0" not in plants.registered_names()


def test_a_plant_that_does_not_build_is_not_left_registered(cache, monkeypatch):
    from vibrissa import runtime_build

    plant = _sprung_rod("fails_to_build")
    monkeypatch.setattr(runtime_build, "_compiler", lambda: ["/bin/false"])
    with pytest.raises(CompilerError):
        compile_plant(plant)
    assert plant.name not in plants.registered_names()
    fixed = _sprung_rod("fails_to_build")  # a new definition under the same name: free to register
    plants.register(fixed)
    plants.unregister(fixed)


@pytest.mark.parametrize("output, match", [
    (lambda q, par: 1 / 0, r"its output map failed \(ZeroDivisionError"),
    (lambda q, par: "phi", r"must return an expression of q, got str"),
    (lambda q, par: ca.vertcat(q[0], q[0]), r"must return one scalar"),
])
def test_a_bad_output_map_is_named(output, match):
    with pytest.raises(ValueError, match=match):
        spring_rod("bad_output", output=output).check()


def test_an_input_that_enters_nonlinearly_fails_the_check():
    def build(par, F, M_u):
        return spring_rod_build(par, F, M_u * M_u + M_u)
    report = plants.Plant("nonaffine", SPRING_ROD_PARAMETERS, build, ("phi",)).check()
    assert report.failed == ("the input M_u does not enter affinely (class (2) needs x' = f(x) + g(x) M_u)",)


def test_equations_that_are_nan_at_the_parameters_fail_the_check():
    def build(par, F, M_u):
        return spring_rod_build({**par, "k_base": ca.sqrt(par["k_base"] - 1.0)}, F, M_u)  # NaN at k_base < 1
    report = plants.Plant("nan_rod", SPRING_ROD_PARAMETERS, build, ("phi",)).check()
    assert any("not finite at the rest point" in f for f in report.failed), report.failed
    assert plants.Plant("nan_rod", SPRING_ROD_PARAMETERS, build, ("phi",)).check({"k_base": 2.0}).failed == ()
