"""The command line: `vibrissa analyze` for people and programs, clear errors."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from vibrissa.cli import main
from vibrissa.scenario import Scenario


def test_analyze_json_is_machine_readable(capsys):
    assert main(["analyze", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["relative_degree"] == 2
    s = Scenario()
    assert report["G"]["value"] == pytest.approx(3 / (s.m * s.L**2), rel=1e-12)
    assert report["zero_dynamics"]["dimension"] == 0


def test_analyze_text_names_the_findings(capsys):
    assert main(["analyze", "--mode", "foveal"]) == 0
    text = capsys.readouterr().out
    for needle in ("Relative degree: 2", "High-frequency gain", "depends on y'", "zero dynamics",
                   "Units"):
        assert needle in text


def test_analyze_reads_a_scenario_file(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(Scenario(m=0.006).to_json())
    assert main(["analyze", "--json", "--scenario", str(path)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["G"]["value"] == pytest.approx(3 / (0.006 * 0.04**2), rel=1e-12)


def test_bad_scenario_file_gives_a_clear_error(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({**Scenario().to_dict(), "lam": -1.0}))
    assert main(["analyze", "--scenario", str(path)]) == 2
    assert "Scenario.lam must be > 0" in capsys.readouterr().err


def test_console_script_entry_point():
    out = subprocess.run([sys.executable, "-m", "vibrissa.cli", "analyze", "--json"],
                         capture_output=True, text=True, check=True).stdout
    assert json.loads(out)["relative_degree"] == 2


def test_missing_scenario_file_gives_a_clear_error(tmp_path, capsys):
    assert main(["simulate", "--scenario", str(tmp_path / "nope.json")]) == 2
    assert "No such file" in capsys.readouterr().err


def test_simulate_reruns_a_saved_scenario(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(Scenario.paper("passive", t_end=2.0).to_json())
    out = tmp_path / "traj.npz"
    assert main(["simulate", "--scenario", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    summary = json.loads(text[:text.rindex("}") + 1])
    assert summary["t_end"] == 2.0 and summary["stats"]["accepted"] > 0
    from vibrissa import Trajectory, simulate

    saved, again = Trajectory.load(out), simulate(Scenario.from_json(path.read_text()))
    np.testing.assert_array_equal(saved.k, again.k)
    assert saved.scenario == again.scenario and saved.stats == again.stats
    assert len(again.entries) != len(again.exits)  # so that the counts below tell them apart
    assert (summary["entries"], summary["exits"], summary["decay_starts"]) == (
        len(again.entries), len(again.exits), len(again.decay_starts))
    assert summary["k_final"] == again.k[-1] and summary["t_end"] == again.t[-1]


def test_simulate_out_must_name_a_trajectory_file(tmp_path, capsys):
    from vibrissa.cli import main

    for out in (str(tmp_path) + "/", str(tmp_path), "", str(tmp_path / ".npz")):
        assert main(["simulate", "--mode", "passive", "--out", out]) == 2
        assert "--out: a trajectory is saved to a file FILE.npz or FILE.nc" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_simulate_saves_what_was_computed(tmp_path, capsys):
    import vibrissa
    from vibrissa.cli import main

    out = tmp_path / "failed.nc"
    assert main(["simulate", "--mode", "foveal", "--max-steps", "100", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "simulation failed (max_steps)" in err and "wrote the trajectory up to t = " in err
    back = vibrissa.Trajectory.load(out)
    assert back.status == "max_steps" and back.t[-1] > 0


def test_a_non_utf8_argument_is_recorded_escaped(tmp_path, capsys):
    import os

    import vibrissa
    from vibrissa.cli import main

    out = os.fsdecode(os.fsencode(str(tmp_path)) + b"/odd\xff.nc")
    assert main(["simulate", "--mode", "passive", "--out", out]) == 0
    capsys.readouterr()
    back = vibrissa.Trajectory.load(out)
    assert back.t.size > 1 and [p.name for p in tmp_path.iterdir()] == [os.path.basename(out)]


def test_reproduce_out_that_is_a_file_is_refused(tmp_path, capsys):
    path = tmp_path / "taken"
    path.write_text("x")
    assert main(["reproduce", "--quick", "--out", str(path)]) == 2
    assert f"--out {str(path)!r} is an existing file, not a folder" in capsys.readouterr().err
    assert path.read_text() == "x"


def test_analyze_refuses_a_plant_beyond_the_state_size_at_once(capsys):
    import time

    start = time.perf_counter()
    assert main(["analyze", "--plant", "elastic:10"]) == 2
    assert "more than the integrator's limit" in capsys.readouterr().err
    assert time.perf_counter() - start < 30  # the symbolic check alone took > 60 s


def test_a_missing_compiler_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VIBRISSA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "/bin/false")
    assert main(["simulate", "--plant", "elastic:1", "--mode", "passive"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("vibrissa simulate: error: ") and "\n" not in err


def test_analyze_of_a_long_chain_says_that_it_takes_long_before_it_starts(monkeypatch, capsys):
    """The symbolic check of elastic:5 ... 7 takes 12 s to minutes: a progress line first."""
    from vibrissa.cli import main
    from vibrissa.model.plants import Plant

    class Started(Exception):
        pass

    def check(self, values=None):
        raise Started

    monkeypatch.setattr(Plant, "check", check)
    with pytest.raises(Started):
        main(["analyze", "--plant", "elastic:5"])
    assert "checking class (2) of elastic:5 (5 coordinates)" in capsys.readouterr().err
