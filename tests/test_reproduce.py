"""``vibrissa reproduce``: every figure (PNG + PDF + scenario JSON) and the summary, end to end."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from vibrissa import figures
from vibrissa import reproduce as R
from vibrissa.scenario import Scenario

PAPER_FIGURES = [f"fig{n}" for n in range(10, 21)]


# ----------------------------------------------------------------------------- without simulating
def test_cases_cover_sections_v_and_vi():
    cs = R.cases(quick=False)
    stems = [stem for c in cs for stem, _, _ in c.figures]
    assert len(stems) == len(set(stems)), "figure stems must be unique"
    for n in range(11, 21):
        assert sum(s.startswith(f"fig{n}_") for s in stems) == 1, n
    noisy = [c for c in cs if c.group == "noise"]
    assert {(c.scenario.mode, c.scenario.adaptor) for c in noisy} == {
        (m, a) for m in ("passive", "exploratory", "foveal") for a in ("monotone", "decay", "dual")}
    for c in noisy:
        assert 0 < c.scenario.noise_bound < c.scenario.lam and not c.scenario.allow_noise_over_bound
    over = [c for c in cs if c.group == "over-bound"]
    assert len(over) == 1 and over[0].scenario.allow_noise_over_bound
    assert over[0].scenario.noise_bound >= over[0].scenario.lam
    assert all(c.scenario.t_end == R.HORIZON for c in cs)
    assert all(c.scenario.t_end == R.QUICK_HORIZON for c in R.cases(quick=True))
    # the quick horizon still holds the gust window
    assert R.QUICK_HORIZON >= 20.0 + 3.0


def test_sample_times_resolve_the_fastest_signal():
    fov = Scenario.paper("foveal", t_end=2.0)
    t = R.sample_times(fov)
    assert t[0] == 0.0 and t[-1] == 2.0
    assert 1.0 / (t[1] - t[0]) >= R.SAMPLES_PER_PERIOD * fov.ref_freq
    noisy = Scenario.paper("passive", t_end=2.0, noise=((0.01, 300.0, 0.0),))
    t = R.sample_times(noisy)
    assert 2 * math.pi / 300.0 / (t[1] - t[0]) >= R.SAMPLES_PER_PERIOD - 1e-9


def test_claims_table_has_one_entry_per_claim_of_the_paper():
    ids = [c.id for c in R.CLAIMS]
    assert len(ids) == 19 and len(set(ids)) == 19
    for c in R.CLAIMS:
        assert c.where and c.claim and c.reading and callable(c.decide), c.id


def test_envelope_keeps_every_extremum_and_the_time_order():
    t = np.linspace(0.0, 10.0, 200001)
    q = np.sin(2 * np.pi * 7 * t) + (np.abs(t - 3.3) < 1e-4) * 5.0   # one-sample spike
    tt, qq = figures.envelope(t, q, columns=500)
    assert tt.size == 1000 and np.all(np.diff(tt) >= 0)
    assert qq.max() == q.max() and qq.min() == q.min()
    short_t, short_q = figures.envelope(t[:100], q[:100], columns=500)
    assert short_t.size == 100


# ----------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce_quick")
    lines = []
    written = R.reproduce(out, quick=True, progress=lines.append)
    return out, written, lines


def _figure_stems():
    return ["fig10_excitation"] + [stem for c in R.cases(quick=True) for stem, _, _ in c.figures]


def test_quick_reproduce_writes_every_figure_with_its_scenario(quick_run):
    out, written, lines = quick_run
    for stem in _figure_stems():
        for ext in ("png", "pdf", "json"):
            p = out / f"{stem}.{ext}"
            assert p.is_file() and p.stat().st_size > 0, p
            assert p in written
        Scenario.from_json((out / f"{stem}.json").read_text())   # a valid scenario
    for n in PAPER_FIGURES:
        assert any(s.startswith(n + "_") for s in _figure_stems()), n
    # PNG at print resolution: 300 dpi in the pHYs chunk (pixels per metre)
    png = (out / "fig13_exploratory_monotone.png").read_bytes()
    i = png.index(b"pHYs")
    ppm = int.from_bytes(png[i + 4:i + 8], "big")
    assert round(ppm * 0.0254) == 300
    # progress: one line per case and per figure
    n_cases = len(R.cases(quick=True))
    assert sum(l.startswith("[") and " case " in l for l in lines) == n_cases
    assert any(f"[{n_cases}/{n_cases}] case" in l for l in lines)


def test_quick_summary_md_and_csv(quick_run):
    out, _, _ = quick_run
    md = (out / "summary.md").read_text()
    for needle in ("Modelling decisions", "lambda = 0.2 rad", "a^2", "L^2/a^2", "sum of sinusoids",
                   "hysteresis", "Horizon", "The paper's claims", "D_Mu", "nfev", "njev", "nlu"):
        assert needle.lower() in md.lower(), needle
    rows = list(csv.DictReader(open(out / "summary.csv")))
    keys = [c.key for c in R.cases(quick=True)]
    assert [r["case"] for r in rows] == keys
    for r in rows:
        assert float(r["t_end"]) == R.QUICK_HORIZON
        assert float(r["k_max"]) >= float(r["k_final"]) - 1e-15
        assert 0.0 <= float(r["fraction_outside"]) <= 1.0
        for col in ("gust_phi", "gust_u", "gust_k", "accepted", "nfev"):
            assert r[col] != "", col
    # Markdown tables: every row has as many (unescaped) cell separators as its header
    import re
    table = []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            table.append(len(re.findall(r"(?<!\\)\|", line)))
        elif table:
            assert len(set(table)) == 1, table
            table = []
    # the claim table has a verdict on every row
    claim_rows = [l for l in md.splitlines() if l.startswith("| ") and ("**yes**" in l or "**no**" in l)]
    assert len(claim_rows) >= 15


def test_saved_scenario_reruns_the_same_trajectory(quick_run):
    out, _, _ = quick_run
    from vibrissa import simulation as sim

    path = out / "fig17_exploratory_decay.json"
    sc = Scenario.from_json(path.read_text())
    case = next(c for c in R.cases(quick=True) if c.key == "exploratory_decay")
    assert sc == case.scenario
    grid = R.sample_times([c.scenario for c in R.cases(quick=True)])   # the grid reproduce used
    a = sim.simulate(case.scenario, t_eval=grid)
    b = sim.simulate(sc, t_eval=grid, metrics=True)
    for name in ("t", "phi", "dphi", "k", "e", "u", "entries", "exits", "decay_starts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # ... and gives exactly the numbers of the summary, which came from the batch run
    row = next(r for r in csv.DictReader(open(out / "summary.csv")) if r["case"] == "exploratory_decay")
    m = R.case_metrics(b, sc)
    for key in ("k_final", "k_max", "fraction_outside", "e_max", "u_max", "gust_u", "gust_k"):
        assert m[key] == float(row[key]), key
    assert m["exits"] == int(row["exits"])


def test_cli_reruns_a_saved_scenario(quick_run):
    pytest.importorskip("vibrissa.simulation")
    import contextlib
    import io

    from vibrissa.cli import main

    out, _, _ = quick_run
    path = out / "fig13_exploratory_monotone.json"
    row = next(r for r in csv.DictReader(open(out / "summary.csv")) if r["case"] == "exploratory_monotone")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["simulate", "--scenario", str(path)]) == 0
    cli = json.loads(buf.getvalue())
    # the stepping does not depend on the output grid: same solution, same events
    assert cli["k_final"] == pytest.approx(float(row["k_final"]), rel=1e-12)
    assert cli["exits"] == int(row["exits"])


@pytest.mark.slow
def test_full_reproduce(tmp_path):
    t0 = __import__("time").perf_counter()
    R.reproduce(tmp_path, quick=False, progress=lambda s: None)
    wall = __import__("time").perf_counter() - t0
    for stem in ["fig10_excitation"] + [s for c in R.cases() for s, _, _ in c.figures]:
        for ext in ("png", "pdf", "json"):
            assert (tmp_path / f"{stem}.{ext}").is_file()
    rows = list(csv.DictReader(open(tmp_path / "summary.csv")))
    assert all(float(r["t_end"]) == R.HORIZON for r in rows)
    assert wall < 60.0, f"the full reproduction took {wall:.1f} s"


# ----------------------------------------------------------------------------- robustness
def test_figures_are_renamed_into_place_and_their_pdf_bytes_repeat(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def draw():
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1])
        return fig
    first = figures.save(draw(), tmp_path, "f")
    pdf = (tmp_path / "f.pdf").read_bytes()
    figures.save(draw(), tmp_path, "f")
    assert (tmp_path / "f.pdf").read_bytes() == pdf  # no creation date in it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.pdf", "f.png"] == [p.name for p in sorted(first)]


def test_a_claim_whose_deciding_number_is_nan_is_undecided():
    from vibrissa.reproduce.claims import ClaimCheck, Verdict

    check = ClaimCheck("x", "here", "a claim", "a reading", lambda runs: Verdict(True, "D_u = nan"))
    claim = check.evaluate({})
    assert claim.reproduced is None and "undecided: a deciding number is NaN" in claim.evidence
    ok = ClaimCheck("y", "here", "a claim", "a reading", lambda runs: Verdict(False, "D_u = 0.5 (finance)"))
    assert ok.evaluate({}).reproduced is False


def test_cases_shorter_than_the_transient_give_numbers_and_undecided_claims():
    """On a 2-s horizon (before T_tr = 5 s and the gust) the cases still run; what
    cannot be decided is n/a, never yes or no from a NaN."""
    import dataclasses

    from vibrissa.reproduce.claims import paper_claims
    from vibrissa.reproduce.run import run_cases

    short = [dataclasses.replace(c, scenario=c.scenario.replace(t_end=2.0)) for c in R.cases(quick=True)]
    import re

    results = run_cases(short, progress=lambda line: None)
    claims = paper_claims({r.case.key: r for r in results})
    undecided = [c for c in claims if c.reproduced is None]
    assert undecided  # the gust (at 20 s) is not in a 2-s run: its claims cannot be decided
    for claim in claims:
        if re.search(r"\bnan\b", claim.evidence):
            assert claim.reproduced is None, claim


def test_a_case_that_stops_early_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    from vibrissa import simulation
    from vibrissa.cli import main
    from vibrissa.trajectory import SimulationError

    def one_fails(scenarios, **kwargs):  # the batch's answer when its first case stops early
        failed = SimulationError("stopped: max_steps", t=1.0, state=np.zeros(3), reason="max_steps")
        return [failed] + [None] * (len(scenarios) - 1)
    monkeypatch.setattr(simulation, "simulate_many", one_fails)
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    first = R.cases(quick=True)[0].key
    last = err.splitlines()[-1]  # after the progress lines
    assert last.startswith(f"vibrissa reproduce: error: case {first}: the simulation stopped early")
    assert "Traceback" not in err


def test_reproduce_refuses_to_run_while_a_spawned_worker_starts(tmp_path, monkeypatch):
    """A script calling vibrissa.reproduce() at its top level is imported again by every
    spawned figure worker; there the call is refused at once (nothing simulated or
    written) instead of re-running every case."""
    import multiprocessing

    monkeypatch.setattr(multiprocessing.current_process(), "_inheriting", True, raising=False)
    for call in (lambda: R.reproduce(tmp_path / "a", quick=True), lambda: R.reproduce_extended(tmp_path / "b")):
        with pytest.raises(RuntimeError, match="if __name__ == \"__main__\":"):
            call()
    assert list(tmp_path.iterdir()) == []
