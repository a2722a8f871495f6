"""``vibrissa reproduce``: the paper's results from the model, into one folder.

Every simulation of Sections V and VI runs through the compiled extension
(:func:`vibrissa.simulate`); the folder then holds

- ``analysis.json`` / ``analysis.txt``: the normal-form report of the plant;
- Fig. 10 and Figs. 11-20 in the paper's layout, and one figure per Section-VI noise
  case (PNG at 300 dpi and PDF), each with its scenario as JSON under the same stem
  (``vibrissa simulate --scenario FILE`` re-runs it);
- ``summary.md`` / ``summary.csv``: the modelling decisions, the metrics of every case
  (``docs/metrics.md``), and the paper's qualitative claims, each with the number from
  the simulation that decides whether it reproduces.
"""
from __future__ import annotations

import csv
import inspect
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from vibrissa import figures
from vibrissa import metrics as M
from vibrissa.noise import Noise
from vibrissa.scenario import Scenario

#: Horizon (s): the paper states none; its gust is centred at 20 s, so twice that.
HORIZON = 40.0
#: Horizon of ``quick=True`` (s): short, but the gust window [17, 23] s still fits.
QUICK_HORIZON = 25.0
#: Output samples per period of the fastest signal in a case (reference or noise), and
#: the lowest sampling rate (Hz) when nothing oscillates fast. Enough to draw the
#: curves and to take window extrema to about 0.3 % of a sinusoid's range.
SAMPLES_PER_PERIOD = 40
MIN_RATE = 200.0

#: Section VI noise inside the bound (8): sum of sinusoids, sum |a_i| = lam / 4, four
#: components with angular frequencies in 20-200 rad/s (3-32 Hz: faster than F, in the
#: range of the references), one seed for every case so all cases see the same n(t).
NOISE_BOUND_FRACTION = 0.25
NOISE_BAND = (20.0, 200.0)
NOISE_COUNT = 4
NOISE_SEED = 8
#: The demonstration over the bound: one slow sinusoid (1-4 rad/s) of amplitude 1.5 lam,
#: so ||n||_inf really reaches the bound and the loop can follow y_ref - n.
OVER_BOUND_FRACTION = 1.5
OVER_BOUND_BAND = (1.0, 4.0)
OVER_BOUND_COUNT = 1

#: The reading of "the error is captured" / "the strategy works": e is inside the tube
#: at t_end and at least this fraction of the time after the transient outside the gust
#: window (the gust is the excitation the loop should reveal, not suppress; the time
#: outside during the gust is reported separately, and the overall fraction in the table).
WORKS_INSIDE = 0.95

#: "Still works with noise": the noise may cost at most this fraction of the time inside
#: the tube, compared with the same case without noise.
NOISE_COST = 0.05

ADAPTOR_LABEL = {"monotone": "adaptor (3)", "decay": "adaptor (9)", "dual": "two-exponent adaptor"}


@dataclass(frozen=True)
class Case:
    """One simulation and the figures drawn from it.

    ``figures`` holds (stem, layout) pairs; layouts: ``pair_phi`` / ``pair_e`` (the
    output or error with the lambda-strip | gain k), ``torque`` (M_u), ``case_phi`` /
    ``case_e`` (those three panels in one figure), ``over_bound`` (measured vs true
    error under noise over the bound (8)).
    """

    key: str
    title: str
    scenario: Scenario
    group: str                  # 'paper', 'noise-free', 'noise', 'over-bound', 'printed'
    figures: tuple[tuple[str, str, str], ...] = ()   # (stem, layout, caption)


@dataclass
class Result:
    case: Case
    traj: Any
    metrics: dict
    seconds: float
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------- cases
def in_bound_noise(lam: float) -> tuple:
    """The Section-VI noise components inside the bound (8) (see ``NOISE_*``)."""
    return Noise.smooth(NOISE_BOUND_FRACTION * lam, NOISE_BAND, NOISE_COUNT, NOISE_SEED)


def over_bound_noise(lam: float) -> tuple:
    """The noise of the demonstration: ||n||_inf = 1.5 lam (over (8))."""
    return Noise.smooth(OVER_BOUND_FRACTION * lam, OVER_BOUND_BAND, OVER_BOUND_COUNT, NOISE_SEED)


def cases(quick: bool = False) -> list[Case]:
    """Every case of Sections V and VI, in the order of the paper."""
    t_end = QUICK_HORIZON if quick else HORIZON
    P = lambda mode, adaptor, **kw: Scenario.paper(mode, adaptor, t_end=t_end, **kw)  # noqa: E731
    out = [
        Case("passive_monotone", "passive mode, adaptor (3)", P("passive", "monotone"), "paper", (
            ("fig11_passive_monotone", "pair_phi",
             r"Fig. 11: output $\varphi$ and $\lambda$-strip (left), gain $k$ (right); passive, (3)"),
            ("fig12_passive_monotone", "torque", r"Fig. 12: control torque $M_u$; passive, (3)"))),
        Case("exploratory_monotone", "exploratory mode (5), adaptor (3)", P("exploratory", "monotone"),
             "paper", (
                 ("fig13_exploratory_monotone", "pair_e",
                  r"Fig. 13: error $e$ with $\lambda$-strip (left), gain $k$ (right); exploratory, (3)"),
                 ("fig14_exploratory_monotone", "torque", r"Fig. 14: control torque $M_u$; exploratory, (3)"))),
        Case("foveal_monotone", "foveal mode (6), adaptor (3)", P("foveal", "monotone"), "paper", (
            ("fig15_foveal_monotone", "pair_e",
             r"Fig. 15: error $e$ with $\lambda$-strip (left), gain $k$ (right); foveal, (3)"),
            ("fig16_foveal_monotone", "torque", r"Fig. 16: control torque $M_u$; foveal, (3)"))),
        Case("exploratory_decay", "exploratory mode (5), adaptor (9)", P("exploratory", "decay"), "paper", (
            ("fig17_exploratory_decay", "pair_e",
             r"Fig. 17: error $e$ and $\lambda$-strip (left), gain $k$ (right); exploratory, (9)"),
            ("fig18_exploratory_decay", "torque", r"Fig. 18: control torque $M_u$; exploratory, (9)"))),
        Case("exploratory_dual", "exploratory mode (5), two-exponent adaptor", P("exploratory", "dual"),
             "paper", (
                 ("fig19_exploratory_dual", "pair_e",
                  r"Fig. 19: error $e$ and $\lambda$-strip (left), gain $k$ (right); exploratory, two exponents"),
                 ("fig20_exploratory_dual", "torque",
                  r"Fig. 20: control torque $M_u$; exploratory, two exponents"))),
    ]
    # The remaining adaptor/mode pairs without noise: the baselines of the noise cases.
    for mode in ("passive", "foveal"):
        for adaptor in ("decay", "dual"):
            key = f"{mode}_{adaptor}"
            left = "case_phi" if mode == "passive" else "case_e"
            out.append(Case(key, f"{mode} mode, {ADAPTOR_LABEL[adaptor]}", P(mode, adaptor), "noise-free", (
                (f"extra_{key}", left, f"{mode}, {ADAPTOR_LABEL[adaptor]}, no noise (not in the paper)"),)))
    for mode in ("passive", "exploratory", "foveal"):
        for adaptor in ("monotone", "decay", "dual"):
            sc = P(mode, adaptor)
            sc = sc.replace(noise=in_bound_noise(sc.lam))
            key = f"noise_{mode}_{adaptor}"
            out.append(Case(key, f"{mode} mode, {ADAPTOR_LABEL[adaptor]}, output noise inside (8)", sc, "noise", (
                (key, "case_e",
                 rf"Sec. VI: {mode}, {ADAPTOR_LABEL[adaptor]}, noise $\sum|a_i|$ = {sc.noise_bound:.3g} rad"
                 rf" < $\lambda$"),)))
    sc = P("exploratory", "monotone")
    sc = sc.replace(noise=over_bound_noise(sc.lam), allow_noise_over_bound=True)
    out.append(Case("noise_over_bound", "exploratory mode, adaptor (3), noise over the bound (8)", sc,
                    "over-bound", (
                        ("noise_over_bound_exploratory_monotone", "over_bound",
                         r"Sec. VI: noise over the bound (8), $\|n\|_\infty \geq \lambda$: the loop "
                         r"$\lambda$-tracks $y_{ref} - n$; exploratory, (3)"),)))
    # The printed support factor L^2/a^2 = 100 of eq. (1), reached with a = 10 m (the
    # factor a^2 = 100 m^2): the passive case of Fig. 11 under the literal reading.
    out.append(Case("printed_factor_passive", "passive mode, adaptor (3), printed factor L^2/a^2 = 100",
                    P("passive", "monotone", a=10.0), "printed"))
    return out


def sample_rate(scenario: Scenario) -> float:
    """Output rate (Hz) for a case: ``SAMPLES_PER_PERIOD`` per period of its fastest
    oscillation (reference frequency, noise components), at least ``MIN_RATE``."""
    rates = [MIN_RATE]
    if scenario.ref_amp != 0.0:
        rates.append(SAMPLES_PER_PERIOD * scenario.ref_freq)
    rates += [SAMPLES_PER_PERIOD * w / (2 * math.pi) for a, w, _ in scenario.noise if a != 0.0]
    return max(rates)


def sample_times(scenarios: Scenario | Sequence[Scenario]) -> np.ndarray:
    """One output grid on [0, t_end] fine enough for every given scenario (see
    :func:`sample_rate`); the scenarios must share t_end."""
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    ends = {sc.t_end for sc in scenarios}
    if len(ends) != 1:
        raise ValueError(f"the scenarios must share t_end to share a grid, got {sorted(ends)}")
    t_end = ends.pop()
    n = int(math.ceil(t_end * max(sample_rate(sc) for sc in scenarios))) + 1
    return np.linspace(0.0, t_end, n)


# ----------------------------------------------------------------------------- running
def _simulation():
    """The module with ``simulate`` / ``simulate_many``."""
    from vibrissa import simulation

    return simulation


def simulation_defaults() -> dict[str, Any]:
    """The integrator's keyword defaults (rtol, atol, hysteresis) as it declares them."""
    out = {}
    for name, p in inspect.signature(_simulation().simulate).parameters.items():
        if name in ("rtol", "atol", "hysteresis") and p.default is not inspect.Parameter.empty:
            out[name] = p.default
    return out


def run_cases(selected: Sequence[Case], *, simulator: Callable | None = None,
              progress: Callable[[str], None] = print) -> list[Result]:
    """Simulate every case with the integrator's defaults and compute its metrics.

    All cases share one output grid (:func:`sample_times`) and run in one call of
    ``simulate_many`` (threads in the extension), unless ``simulator`` (with the
    signature of :func:`vibrissa.simulate`) is given, which is then called per case.
    The integrator's defaults are used on purpose: a saved scenario JSON re-run by
    ``vibrissa simulate --scenario FILE`` integrates the very same solution.
    """
    selected = list(selected)
    n = len(selected)
    t_eval = sample_times([c.scenario for c in selected])
    trajs, seconds = [], []
    if simulator is None:
        sim = _simulation()
        progress(f"simulating {n} cases in one batch ({t_eval.size} output samples each)")
        t0 = time.perf_counter()
        batch = sim.simulate_many([c.scenario for c in selected], t_eval=t_eval)
        wall = time.perf_counter() - t0
        for case, res in zip(selected, batch):
            if isinstance(res, Exception):
                raise RuntimeError(f"case {case.key}: the simulation stopped early: {res}") from res
        trajs, seconds = list(batch), [wall] * n
    else:
        for case in selected:
            t0 = time.perf_counter()
            trajs.append(simulator(case.scenario, t_eval=t_eval))
            seconds.append(time.perf_counter() - t0)
    results = []
    for i, (case, traj, sec) in enumerate(zip(selected, trajs, seconds), 1):
        res = Result(case, traj, M.run_metrics(traj, case.scenario), sec)
        res.extra = case_extras(res)
        results.append(res)
        st = getattr(traj, "stats", {}) or {}
        how = f"in one batch of {n}, {sec:.2f} s" if simulator is None else f"in {sec:.2f} s"
        progress(f"[{i}/{n}] case {case.key} done {how}: {len(traj.entries)} entries, "
                 f"{len(traj.exits)} exits, {len(traj.decay_starts)} decay starts, "
                 f"{st.get('accepted', '?')} steps")
    return results


# ----------------------------------------------------------------------------- per-case numbers
def decay_intervals(traj: Any, t_end: float) -> list[tuple[float, float]]:
    """[decay start, the next exit (or t_end)] for every decay start."""
    exits = np.sort(np.asarray(traj.exits, dtype=float))
    out = []
    for ds in np.sort(np.asarray(traj.decay_starts, dtype=float)):
        later = exits[exits > ds]
        out.append((float(ds), float(later[0]) if later.size else float(t_end)))
    return out


def k_tolerance(traj: Any) -> float:
    """The accuracy to which sampled k is meaningful: rtol max|k| + atol of the run.

    Between step points the output comes from the collocation polynomial, which may
    wiggle by that much even where k is monotone at every step point."""
    opts = dict(getattr(traj, "options", {}) or {})
    defaults = simulation_defaults()
    rtol = float(opts.get("rtol", defaults.get("rtol", 1e-6)))
    atol = float(opts.get("atol", defaults.get("atol", 1e-9)))
    return rtol * float(np.max(np.abs(traj.k))) + atol


def case_extras(res: Result) -> dict[str, Any]:
    """Derived numbers of one case that the summary and the claims use."""
    traj, sc = res.traj, res.case.scenario
    t = np.asarray(traj.t, dtype=float)
    k = np.asarray(traj.k, dtype=float)
    e = np.asarray(traj.e, dtype=float)
    entries = np.sort(np.asarray(traj.entries, dtype=float))
    exits = np.sort(np.asarray(traj.exits, dtype=float))
    ds = np.sort(np.asarray(traj.decay_starts, dtype=float))
    t_end = float(sc.t_end)
    T_tr = M.T_TRANSIENT
    g_lo, g_hi = M.gust_window(sc.gust_time, sc.gust_width)
    dk = np.diff(k)
    k_tol = k_tolerance(traj)
    x: dict[str, Any] = {
        "k_19": M.value_at(t, k, 19.0) if t[-1] >= 19.0 else math.nan,
        "t_k_max": float(t[int(np.argmax(k))]),
        "k_tol": k_tol,
        "k_largest_fall": float(max(0.0, -dk.min())) if dk.size else 0.0,
        "k_nondecreasing": bool(np.all(dk >= -k_tol)),
        "n_entries": int(entries.size), "n_exits": int(exits.size), "n_decay_starts": int(ds.size),
        "last_exit": float(exits[-1]) if exits.size else math.nan,
        "last_entry": float(entries[-1]) if entries.size else math.nan,
        "exits_after_transient": int(np.count_nonzero(exits >= T_tr)),
    }
    x["inside_at_end"] = bool(entries.size and (not exits.size or entries[-1] > exits[-1]))
    if x["inside_at_end"]:
        sel = t >= entries[-1]
        x["e_max_after_last_entry"] = float(np.abs(e[sel]).max())
        x["k_var_after_last_entry"] = float(np.ptp(k[sel]))
    else:
        x["e_max_after_last_entry"] = math.nan
        x["k_var_after_last_entry"] = math.nan
    # Time outside the tube after the transient, split into the gust window G and the rest.
    spans = M.outside_intervals(entries, exits, t_end)
    in_g = M.time_outside(spans, max(g_lo, T_tr), min(g_hi, t_end))
    total = M.time_outside(spans, T_tr, t_end)
    rest_len = (t_end - T_tr) - max(0.0, min(g_hi, t_end) - max(g_lo, T_tr))
    x["outside_in_gust"] = in_g
    x["inside_excl_gust"] = 1.0 - (total - in_g) / rest_len if rest_len > 0 else math.nan
    late = t >= T_tr
    gust = (t >= g_lo) & (t <= g_hi)
    x["e_max_gust"] = float(np.abs(e[gust]).max()) if np.any(gust) else math.nan
    x["e_max_excl_gust"] = float(np.abs(e[late & ~gust]).max()) if np.any(late & ~gust) else math.nan
    # Dwell before each decay start (from the latest entry before it).
    dwell = []
    for d in ds:
        before = entries[entries <= d]
        dwell.append(float(d - before[-1]) if before.size else math.nan)
    x["dwell_before_decay"] = np.asarray(dwell)
    # Where k falls on the grid (by more than the integration accuracy), and whether each
    # such sample interval lies in a decay phase [decay start, next exit].
    phases = decay_intervals(traj, t_end)
    falling = np.nonzero(dk < -k_tol)[0]
    slack = t[1] - t[0] if t.size > 1 else 0.0
    stray = [j for j in falling
             if not any(a - slack <= t[j] and t[j + 1] <= b + slack for a, b in phases)]
    x["k_falls"] = int(falling.size)
    x["k_falls_outside_decay"] = int(len(stray))
    x["exits_while_decaying"] = int(sum(1 for xt in exits if any(a < xt <= b for a, b in phases)))
    first_decay = float(ds[0]) if ds.size else math.inf
    x["excursions_after_decay"] = M.excursions(entries, exits, t_end, after=first_decay)
    rest = [(a, b) for a, b in spans if a >= T_tr and (b < g_lo or a > g_hi)]
    x["n_excursions_excl_gust"] = len(rest)
    x["longest_excursion_excl_gust"] = float(max((b - a for a, b in rest), default=0.0))
    # D against the windows before the gust only (the later windows hold the aftermath of
    # the gust itself, e.g. the decay of k that the gust's growth of k started).
    for q in ("k", "u"):
        x[f"D_{q}_before"] = M.gust_detectability(t, getattr(traj, q), gust_time=sc.gust_time,
                                                   gust_width=sc.gust_width, t_transient=T_tr,
                                                   t_end=min(g_hi, t_end))
    x["k_at_1s"] = M.value_at(t, k, 1.0)
    x["k_max_transient"] = float(k[~late].max()) if np.any(~late) else math.nan
    x["k_max_after_transient"] = float(k[late].max())
    if sc.noise:
        n, _, _ = Noise.evaluate(sc.noise, t)
        true_e = np.asarray(traj.phi, dtype=float) - figures.reference(t, sc)
        rest = late & ~gust
        x["noise_max"] = float(np.abs(n).max())
        x["true_e_max_excl_gust"] = float(np.abs(true_e[rest]).max())
        x["true_e_outside_excl_gust"] = float(np.mean(np.abs(true_e[rest]) >= sc.lam))
        x["tracks_minus_n_excl_gust"] = float(np.abs(true_e[rest] + n[rest]).max())
    return x


# ----------------------------------------------------------------------------- figures
def _draw(res: Result, stem: str, layout: str, caption: str, out: Path) -> list[Path]:
    traj, sc, m = res.traj, res.case.scenario, res.metrics
    D = {"phi": m["gust_phi"], "e": m["gust_e"], "k": m["gust_k"], "u": m["gust_u"]}
    if layout in ("pair_phi", "pair_e"):
        fig = figures.fig_pair(traj, sc, layout.split("_")[1], D, caption)
    elif layout == "torque":
        fig = figures.fig_torque(traj, sc, D, caption)
    elif layout in ("case_phi", "case_e"):
        fig = figures.fig_case(traj, sc, layout.split("_")[1], D, caption)
    elif layout == "over_bound":
        fig = figures.fig_over_bound(traj, sc, D, caption)
    else:
        raise ValueError(f"unknown figure layout {layout!r}")
    paths = figures.save(fig, out, stem)
    js = out / f"{stem}.json"
    js.write_text(sc.to_json(indent=2) + "\n")
    return paths + [js]


def _draw_job(job: tuple, out: Path) -> tuple[str, list[Path], float]:
    t0 = time.perf_counter()
    r, stem, layout, caption = job
    return stem, _draw(r, stem, layout, caption, out), time.perf_counter() - t0


def _draw_all(jobs: list[tuple], out: Path, progress: Callable[[str], None]) -> list[Path]:
    """Render the figures, on a process pool of the machine's cores (matplotlib is
    single-threaded); the figure files do not depend on the order."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from vibrissa.options import default_workers

    written: list[Path] = []
    workers = min(default_workers(), len(jobs))
    if workers <= 1:
        done = (_draw_job(job, out) for job in jobs)
        for k, (stem, paths, dt) in enumerate(done, 1):
            written += paths
            progress(f"[{k}/{len(jobs)}] figure {stem} done in {dt:.2f} s")
        return written
    from concurrent.futures import as_completed

    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(_draw_job, job, out) for job in jobs]
        for k, fut in enumerate(as_completed(futures), 1):
            stem, paths, dt = fut.result()
            written += paths
            progress(f"[{k}/{len(jobs)}] figure {stem} done in {dt:.2f} s")
    return written


# ----------------------------------------------------------------------------- claims
@dataclass
class Claim:
    where: str          # section / figure of the paper
    claim: str          # what the paper says
    reading: str        # how it is tested here
    reproduced: bool | None   # None: cannot be decided (e.g. horizon too short)
    evidence: str       # the numbers, from the simulations


def _fmt(x: float, digits: int = 3) -> str:
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf"
    return f"{x:.{digits}g}"


def _captured(r: Result) -> tuple[bool, str]:
    """The "captured" reading: e ends inside the tube, and outside the gust window it is
    inside at least ``WORKS_INSIDE`` of the time after the transient."""
    x, m = r.extra, r.metrics
    ok = x["inside_at_end"] and x["inside_excl_gust"] >= WORKS_INSIDE
    ev = (f"outside G inside {100 * x['inside_excl_gust']:.2f} % of the time after T_tr (overall "
          f"{100 * (1 - m['fraction_outside']):.2f} %), max|e| there {_fmt(x['e_max_excl_gust'], 4)} rad "
          f"(lambda = {_fmt(r.case.scenario.lam)}); the gust pushes e out for {_fmt(x['outside_in_gust'])} s, "
          f"max|e| in G = {_fmt(x['e_max_gust'], 4)} rad; {x['exits_after_transient']} exits after T_tr, "
          f"last entry at {_fmt(x['last_entry'], 4)} s, inside at t_end: {x['inside_at_end']}")
    return bool(ok), ev


def _D(r: Result, q: str) -> str:
    return f"D_{q} = {M.format_D(r.metrics['gust_' + q])}"


def _mean(a: np.ndarray) -> float:
    return float(np.mean(a)) if len(a) else math.nan


def paper_claims(by_key: dict[str, Result]) -> list[Claim]:
    """The qualitative claims of Sections V and VI, each decided from the simulations."""
    C: list[Claim] = []
    captured_reading = (f"e is inside the tube at t_end, and inside at least {100 * WORKS_INSIDE:.0f} % of the "
                        "time after the transient outside the gust window G (the gust is the extra "
                        "perturbation to be detected, not suppressed)")

    pm = by_key["passive_monotone"]
    ok, ev = _captured(pm)
    C.append(Claim("V-A, Fig. 11 left", "passive, (3): good stabilization, the output is captured by the tube",
                   captured_reading, ok, ev))
    x = pm.extra
    settled = x["inside_at_end"] and pm.case.scenario.t_end - x["last_entry"] >= M.T_TRANSIENT
    C.append(Claim("V-A, Fig. 11 right", "passive, (3): the gain converges to a constant value",
                   f"k is constant from the last entry on, and that stretch lasts at least T_tr = "
                   f"{_fmt(M.T_TRANSIENT)} s",
                   bool(settled and x["k_var_after_last_entry"] == 0.0),
                   f"k = {_fmt(pm.metrics['k_final'], 4)} N m/rad constant (ptp "
                   f"{_fmt(x['k_var_after_last_entry'])}) on [{_fmt(x['last_entry'], 4)} s, t_end]; "
                   f"k(19 s) = {_fmt(x['k_19'], 4)}"))
    C.append(Claim("V-A, Fig. 12", "passive, (3): the torque reflects the local disturbance around t = 20 s",
                   f"M_u visible: D_u >= {_fmt(M.VISIBLE)}", M.is_visible(pm.metrics["gust_u"]),
                   f"{_D(pm, 'u')}; max|M_u| = {_fmt(pm.metrics['u_max'])} N m"))

    em = by_key["exploratory_monotone"]
    ok, ev = _captured(em)
    C.append(Claim("V-B, Fig. 13", "exploratory, (3): good tracking, the error is captured by the tube",
                   captured_reading, ok, ev))
    C.append(Claim("V-B, Fig. 14", "exploratory, (3): the torque very weakly responds to the disturbance",
                   f"M_u's response is weak, i.e. not visible: D_u < {_fmt(M.VISIBLE)}",
                   not M.is_visible(em.metrics["gust_u"]),
                   f"{_D(em, 'u')} (passive: {_D(pm, 'u')}); max|M_u| = {_fmt(em.metrics['u_max'])} N m"))

    fm = by_key["foveal_monotone"]
    ok, ev = _captured(fm)
    C.append(Claim("V-C, Fig. 15", "foveal, (3): good tracking behaviour", captured_reading, ok,
                   ev + f". Note: phi = 0 alone gives |e| = |y_ref| <= {_fmt(fm.case.scenario.ref_amp)} rad"))
    C.append(Claim("V-C, Fig. 15", "foveal, (3): the gust is quite hard to detect in the system variable",
                   f"phi and e hidden: D_phi < {_fmt(M.VISIBLE)} and D_e < {_fmt(M.VISIBLE)}",
                   not M.is_visible(fm.metrics["gust_phi"]) and not M.is_visible(fm.metrics["gust_e"]),
                   f"{_D(fm, 'phi')}, {_D(fm, 'e')}"))
    C.append(Claim("V-C, Fig. 16", "foveal, (3): the control torque reflects the peak around t = 20 s",
                   f"D_u >= {_fmt(M.VISIBLE)}", M.is_visible(fm.metrics["gust_u"]), _D(fm, "u")))
    C.append(Claim("V-C, Fig. 16 / VI", "foveal, (3): ONLY the torque shows the gust (k does not; k "
                   "becomes an indicator only with the improved adaptors, Sec. VI)",
                   f"D_k < {_fmt(M.VISIBLE)}", not M.is_visible(fm.metrics["gust_k"]),
                   f"{_D(fm, 'k')}: k rises from {_fmt(fm.extra['k_19'], 4)} at 19 s to "
                   f"{_fmt(fm.metrics['k_final'], 4)} N m/rad"))

    mono = [pm, em, fm]
    C.append(Claim("VI, Figs. 11/13/15 right", "(3): k increases monotonically towards a limit and stays at "
                   "its high value after the objective is achieved",
                   "k nondecreasing on the grid and k(t_end) = max k, both to the integration accuracy "
                   "rtol max|k| + atol",
                   all(r.extra["k_nondecreasing"] and r.metrics["k_max"] - r.metrics["k_final"] <= r.extra["k_tol"]
                       for r in mono),
                   "; ".join(f"{r.case.scenario.mode}: k_final = {_fmt(r.metrics['k_final'], 6)}, k_max = "
                             f"{_fmt(r.metrics['k_max'], 6)}, largest fall between samples "
                             f"{_fmt(r.extra['k_largest_fall'])} (accuracy {_fmt(r.extra['k_tol'])})"
                             for r in mono)))

    ed, eu = by_key["exploratory_decay"], by_key["exploratory_dual"]
    x = ed.extra
    forced = x["inside_at_end"]
    C.append(Claim("VI, Fig. 17 left", "(9): the output is forced into the tube",
                   "after the transient every excursion ends with an entry, i.e. e is inside at t_end (the "
                   "paper itself says e leaves again, so staying inside is not claimed)",
                   bool(forced),
                   f"{x['n_excursions_excl_gust']} excursions after T_tr outside G, the longest "
                   f"{_fmt(x['longest_excursion_excl_gust'])} s; "
                   f"inside {100 * x['inside_excl_gust']:.1f} % of that time; inside at t_end: "
                   f"{x['inside_at_end']}"))
    for r, where, name in ((ed, "VI, Fig. 17 right", "(9)"), (eu, "VI, Fig. 19 right", "two exponents")):
        x = r.extra
        td = r.case.scenario.t_d
        dw = x["dwell_before_decay"]
        dev = float(np.max(np.abs(dw - td))) if dw.size else math.nan
        C.append(Claim(where, f"{name}: k decreases after a t_d-stay of e in the tube",
                       f"decay starts exist, each t_d = {_fmt(td)} s after the latest entry, and k "
                       "falls nowhere else on the grid",
                       bool(dw.size and dev <= 1e-6 and x["k_falls_outside_decay"] == 0),
                       f"{x['n_decay_starts']} decay starts; max |dwell - t_d| = {_fmt(dev)} s; grid steps "
                       f"where k falls: {x['k_falls']}, outside a decay phase: {x['k_falls_outside_decay']}"))
    C.append(Claim("VI, Fig. 17", "(9): the decrease is too fast: e leaves the tube again",
                   "some exit happens while k decays", ed.extra["exits_while_decaying"] > 0,
                   f"{ed.extra['exits_while_decaying']} exits during a decay phase"))
    xd, xu = ed.extra["excursions_after_decay"], eu.extra["excursions_after_decay"]
    md, mu = _mean(xd), _mean(xu)
    C.append(Claim("VI, Figs. 17/19", "(9): k increases too slowly to force e back quickly; the two-exponent "
                   "law forces e back into the tube very fast",
                   "after the first decay start, excursions outside the tube are on average longer with "
                   "(9) than with the two-exponent law",
                   bool(len(xd) and len(xu) and md > mu),
                   f"(9): {len(xd)} excursions, mean {_fmt(md)} s, max {_fmt(float(np.max(xd)) if len(xd) else math.nan)} s; "
                   f"two exponents: {len(xu)} excursions, mean {_fmt(mu)} s, max "
                   f"{_fmt(float(np.max(xu)) if len(xu) else math.nan)} s"))
    xu_ = eu.extra
    C.append(Claim("VI, Fig. 19 right", "two exponents: k increases very fast at the beginning (switching on), "
                   "a tolerable overshoot of k at the beginning",
                   f"the maximum of k falls in the first T_tr = {_fmt(M.T_TRANSIENT)} s and exceeds every "
                   "later value; k(1 s) larger than with (9)",
                   bool(xu_["k_max_transient"] > xu_["k_max_after_transient"]
                        and xu_["k_at_1s"] > ed.extra["k_at_1s"]),
                   f"max k on [0, T_tr] = {_fmt(xu_['k_max_transient'], 4)}, after = "
                   f"{_fmt(xu_['k_max_after_transient'], 4)} (max at t = {_fmt(xu_['t_k_max'], 4)} s); "
                   f"k(1 s) = {_fmt(xu_['k_at_1s'], 4)} vs (9): {_fmt(ed.extra['k_at_1s'], 4)} N m/rad"))
    C.append(Claim("VI, Figs. 19/20", "two exponents: the solitary excitation is detectable by observing the "
                   "gain k instead of M_u",
                   f"D_k >= {_fmt(M.VISIBLE)} and D_k > D_u",
                   bool(M.is_visible(eu.metrics["gust_k"]) and eu.metrics["gust_k"] > eu.metrics["gust_u"]),
                   f"{_D(eu, 'k')}, {_D(eu, 'u')} (with (9): {_D(ed, 'k')}, {_D(ed, 'u')}). Against the "
                   f"windows before the gust only: D_k = {M.format_D(eu.extra['D_k_before'])}, D_u = "
                   f"{M.format_D(eu.extra['D_u_before'])}; after G the decay of k started by the gust moves k "
                   f"more than the gust did. The torque "
                   f"spikes at the square-root law's exits (max|M_u| = {_fmt(eu.metrics['u_max'])} N m, "
                   f"{eu.metrics['exits']} exits)"))

    noisy = [r for r in by_key.values() if r.case.group == "noise"]
    works = []
    for r in noisy:
        base = by_key.get(r.case.key.removeprefix("noise_"))
        drop = base.extra["inside_excl_gust"] - r.extra["inside_excl_gust"] if base else math.nan
        works.append((r, drop, base))
    C.append(Claim("VI, (8)", "with ||n||_inf < lambda the adaptive strategies still work (as without noise)",
                   f"for every adaptor on every mode, the noise costs less than {100 * NOISE_COST:.0f} "
                   "percentage points of the time inside the tube (after T_tr, outside G) compared with the "
                   "same case without noise, and the run finishes with bounded k",
                   bool(works) and all(b is not None and d < NOISE_COST for _, d, b in works),
                   "; ".join(f"{r.case.key.removeprefix('noise_')}: {100 * r.extra['inside_excl_gust']:.1f} %"
                             + (f" vs {100 * b.extra['inside_excl_gust']:.1f} % without noise" if b else "")
                             + f", k_max {_fmt(r.metrics['k_max'])}"
                             + (f" vs {_fmt(b.metrics['k_max'])}" if b else "")
                             for r, d, b in works)))
    ob = by_key["noise_over_bound"]
    x = ob.extra
    lam = ob.case.scenario.lam
    ok, _ = _captured(ob)
    C.append(Claim("VI, (8)", "with ||n||_inf >= lambda the controller lambda-tracks the wrong signal y_ref - n",
                   "the measured e meets the captured reading while the true error phi - y_ref leaves the tube "
                   "(both outside G, after T_tr)",
                   bool(ok and x["true_e_max_excl_gust"] > lam),
                   f"max|n| = {_fmt(x['noise_max'])} rad >= lambda = {_fmt(lam)}; e inside "
                   f"{100 * x['inside_excl_gust']:.1f} % of the time, |phi - (y_ref - n)| = |e| <= "
                   f"{_fmt(x['tracks_minus_n_excl_gust'], 4)} rad; true error outside the tube in "
                   f"{100 * x['true_e_outside_excl_gust']:.1f} % of the samples, max|phi - y_ref| = "
                   f"{_fmt(x['true_e_max_excl_gust'])} rad"))
    return C


# ----------------------------------------------------------------------------- summary
STAT_KEYS = ("accepted", "rejected", "nfev", "njev", "nlu")

COLUMNS = (
    ("case", "case"), ("group", "group"), ("mode", "mode"), ("adaptor", "adaptor"),
    ("noise_bound", "noise sum|a_i| [rad]"), ("t_end", "t_end [s]"),
    ("k_19", "k(19 s)"), ("k_final", "k(t_end)"), ("k_max", "max k"),
    ("fraction_outside", "outside after T_tr"), ("e_max", "max|e| after T_tr [rad]"),
    ("e_rms", "rms e after T_tr [rad]"), ("u_max", "max|M_u| [N m]"), ("effort", "int M_u^2 [N^2 m^2 s]"),
    ("exits", "exits"), ("n_entries", "entries"), ("n_decay_starts", "decay starts"),
    ("gust_phi", "D_phi"), ("gust_u", "D_Mu"), ("gust_k", "D_k"), ("gust_e", "D_e"),
    ("accepted", "accepted steps"), ("rejected", "rejected steps"), ("nfev", "nfev"), ("njev", "njev"),
    ("nlu", "nlu"), ("seconds", "wall [s]"),
)


def _row(r: Result) -> dict[str, Any]:
    sc, m, x = r.case.scenario, r.metrics, r.extra
    stats = dict(getattr(r.traj, "stats", {}) or {})
    row = {"case": r.case.key, "group": r.case.group, "mode": sc.mode or "", "adaptor": sc.adaptor,
           "noise_bound": sc.noise_bound, "t_end": sc.t_end, "k_19": x["k_19"], "n_entries": x["n_entries"],
           "n_decay_starts": x["n_decay_starts"], "seconds": r.seconds}
    row.update({k: m[k] for k in ("k_final", "k_max", "fraction_outside", "e_max", "e_rms", "u_max", "effort",
                                  "exits", "gust_phi", "gust_u", "gust_k", "gust_e")})
    for key in STAT_KEYS:
        row[key] = stats.get(key, "")
    return row


def _cell(key: str, v: Any) -> str:
    if isinstance(v, str):
        return v
    if key.startswith("gust_"):
        return M.format_D(v)
    if key == "fraction_outside":
        return f"{100 * v:.2f} %"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return _fmt(float(v), 4)


def write_csv(results: Sequence[Result], path: Path) -> Path:
    """One row per case, every column of the summary table, numbers at full precision."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([k for k, _ in COLUMNS])
        for r in results:
            row = _row(r)
            w.writerow([row[k] if isinstance(row[k], str) else repr(float(row[k])) if isinstance(
                row[k], float) else row[k] for k, _ in COLUMNS])
    return path


def decisions(results: Sequence[Result], sim_defaults: dict[str, Any]) -> list[str]:
    """The modelling decisions, with the reasons, as Markdown bullets."""
    by_key = {r.case.key: r for r in results}
    base = by_key["passive_monotone"].case.scenario
    printed = by_key.get("printed_factor_passive")
    lam = base.lam
    lines = [
        f"- **lambda = {_fmt(lam)} rad.** The paper prints \"lambda = 0.2 deg ~ 0.064 pi\"; "
        f"0.064 pi = {0.064 * math.pi:.4f}, which matches 0.2 only in rad (0.2 deg = "
        f"{math.radians(0.2):.5f} rad).",
        f"- **Support factor a^2 = {base.a ** 2:.3g} m^2 in eq. (1), not the printed L^2/a^2 = "
        f"{(base.L / base.a) ** 2:.3g}.** With c in N/m and d in N s/m, the printed (dimensionless) factor gives "
        "the spring and damper terms the unit N/m instead of N m; the mechanics of a spring/damper at height a "
        "give a^2 (the printed number is (L/a_bar)^2 with a_bar = L/a = 10, i.e. the same a^2)."
    ]
    if printed is not None:
        pm = printed.metrics
        lines.append(
            f"  Under the literal factor (a = {_fmt(printed.case.scenario.a)} m makes a^2 = 100) the passive case "
            f"never needs the controller: {pm['exits']} exits, {printed.extra['n_entries']} entries, max k = "
            f"{_fmt(pm['k_max'])}, max|M_u| = {_fmt(pm['u_max'])} N m, max|phi| after T_tr = "
            f"{_fmt(pm['e_max'])} rad, against the paper's Figs. 11-12 (case `printed_factor_passive`).")
    n_in = in_bound_noise(lam)
    n_over = over_bound_noise(lam)
    lines += [
        f"- **Output noise** (Sec. VI fixes no signal): a sum of sinusoids n(t) = sum a_i sin(omega_i t + "
        f"psi_i), smooth and in the class R, with ||n||_inf <= sum |a_i|, the bound checked against (8). Inside "
        f"the bound: `Noise.smooth({_fmt(NOISE_BOUND_FRACTION * lam)}, {NOISE_BAND}, {NOISE_COUNT}, "
        f"seed={NOISE_SEED})`, sum |a_i| = {_fmt(sum(abs(a) for a, _, _ in n_in))} rad = "
        f"{_fmt(NOISE_BOUND_FRACTION)} lambda, omega_i = "
        f"{', '.join(_fmt(w, 4) for _, w, _ in n_in)} rad/s (the same n(t) for every adaptor and mode; "
        f"n' enters M_u through d/dt(k e)). Over the bound: `Noise.smooth({_fmt(OVER_BOUND_FRACTION * lam)}, "
        f"{OVER_BOUND_BAND}, {OVER_BOUND_COUNT}, seed={NOISE_SEED})` with `allow_noise_over_bound=True`, slow "
        "enough for the loop to follow.",
        f"- **Horizon {_fmt(HORIZON)} s** (quick runs: {_fmt(QUICK_HORIZON)} s): the paper gives none; its gust "
        f"is centred at t = {_fmt(base.gust_time)} s. This run: t_end = {_fmt(base.t_end)} s.",
        f"- **Event logic:** integrator defaults " + ", ".join(f"{k} = {v!r}" for k, v in sim_defaults.items())
        + ". A hysteresis h > 0 recognises an exit only once |e| - lambda reaches h (docs/hybrid.md); it bounds "
        "the number of events where the solution slides along |e| = lambda (the square-root law is not "
        "Lipschitz there) and the results converge as h -> 0.",
        f"- **Metrics** (docs/metrics.md): transient T_tr = {_fmt(M.T_TRANSIENT)} s; gust window G = "
        f"[{_fmt(M.gust_window(base.gust_time, base.gust_width)[0])}, "
        f"{_fmt(M.gust_window(base.gust_time, base.gust_width)[1])}] s; D_q = ptp(q on G) / max ptp(q) on the "
        f"translates of G inside [T_tr, t_end]; *visible* when D >= {_fmt(M.VISIBLE)}. Extrema are taken on "
        f"the output grid ({SAMPLES_PER_PERIOD} samples per period of the fastest reference/noise component, at "
        f"least {_fmt(MIN_RATE)} Hz); the time outside the tube comes from the located events.",
        f"- **Reading of \"captured\" / \"works\":** e inside the tube at t_end and inside at least "
        f"{100 * WORKS_INSIDE:.0f} % of the time after T_tr outside the gust window G. The gust is the solitary "
        "excitation the loop is meant to reveal, so the time it pushes e out of the tube is reported next to "
        "the verdict (and the overall fraction in the table) rather than counted against the capture.",
    ]
    return lines


def _md(text: Any) -> str:
    """A table cell: pipes escaped so |e| and ||n|| do not split the row."""
    return str(text).replace("|", "\\|")


def write_summary(results: Sequence[Result], claims: Sequence[Claim], out: Path, *,
                  sim_defaults: dict[str, Any], wall: float) -> Path:
    """``summary.md``: decisions, per-case table, events/solver table, claims."""
    lines = ["# Reproduction of Behn, Scharff, Merker: Sections V-VI", "",
             "Generated by `vibrissa reproduce`; every number below comes from the simulations of this run.", "",
             "## Modelling decisions", ""]
    lines += decisions(results, sim_defaults)
    lines += ["", "## Cases", ""]
    main_cols = ["case", "noise_bound", "k_19", "k_final", "k_max", "fraction_outside", "e_max", "u_max",
                 "exits", "gust_phi", "gust_u", "gust_k", "gust_e"]
    head = dict(COLUMNS)
    lines.append("| " + " | ".join(_md(head[c]) for c in main_cols) + " |")
    lines.append("|" + "---|" * len(main_cols))
    for r in results:
        row = _row(r)
        lines.append("| " + " | ".join(_md(_cell(c, row[c])) for c in main_cols) + " |")
    lines += ["", "## Events and solver statistics", ""]
    ev_cols = ["case", "n_entries", "exits", "n_decay_starts", "accepted", "rejected", "nfev", "njev", "nlu",
               "seconds"]
    lines.append("| " + " | ".join(_md(head[c]) for c in ev_cols) + " |")
    lines.append("|" + "---|" * len(ev_cols))
    for r in results:
        row = _row(r)
        lines.append("| " + " | ".join(_md(_cell(c, row[c])) for c in ev_cols) + " |")
    lines += ["", "## The paper's claims", "",
              "| # | where | claim | reading | reproduced | evidence |", "|---|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        rep = "n/a" if c.reproduced is None else ("**yes**" if c.reproduced else "**no**")
        lines.append(f"| {i} | {_md(c.where)} | {_md(c.claim)} | {_md(c.reading)} | {rep} | {_md(c.evidence)} |")
    n_yes = sum(1 for c in claims if c.reproduced)
    lines += ["", f"{n_yes} of {len(claims)} claims reproduce under these readings. Claims that do not are "
              "reported as they come out of the model; nothing was tuned towards the paper's figures.", "",
              f"Total wall time of the reproduction: {wall:.1f} s.", ""]
    path = out / "summary.md"
    path.write_text("\n".join(lines))
    return path


# ----------------------------------------------------------------------------- entry point
def reproduce(out: Path, *, quick: bool = False, simulator: Callable | None = None,
              progress: Callable[[str], None] = print) -> list[Path]:
    """Run every case, write the figures, their scenarios and the summary into ``out``.

    ``quick`` shortens the horizon to ``QUICK_HORIZON`` (all cases, all figures).
    ``simulator`` replaces :func:`vibrissa.simulate` (same signature); ``progress``
    receives one line per step. Returns the written paths.
    """
    from vibrissa.model.report import analysis_report, format_report

    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    selected = cases(quick)
    n_fig = sum(len(c.figures) for c in selected)
    base = Scenario.paper("passive", t_end=QUICK_HORIZON if quick else HORIZON)
    report = analysis_report(base)
    written = [out / "analysis.json", out / "analysis.txt"]
    written[0].write_text(json.dumps(report, indent=2) + "\n")
    written[1].write_text(format_report(report) + "\n")
    progress(f"analysis report -> {written[1]}")
    written += figures.fig10_excitation(base, out)
    (out / "fig10_excitation.json").write_text(base.to_json(indent=2) + "\n")
    written.append(out / "fig10_excitation.json")

    results = run_cases(selected, simulator=simulator, progress=progress)
    jobs = []
    for r in results:
        if not r.case.figures:
            js = out / f"case_{r.case.key}.json"
            js.write_text(r.case.scenario.to_json(indent=2) + "\n")
            written.append(js)
        jobs += [(r, stem, layout, caption) for stem, layout, caption in r.case.figures]
    written += _draw_all(jobs, out, progress)
    by_key = {r.case.key: r for r in results}
    claims = paper_claims(by_key)
    sim_defaults = simulation_defaults()
    written.append(write_csv(results, out / "summary.csv"))
    written.append(write_summary(results, claims, out, sim_defaults=sim_defaults,
                                 wall=time.perf_counter() - t_start))
    progress(f"summary -> {out / 'summary.md'} ({sum(1 for c in claims if c.reproduced)}/{len(claims)} "
             f"claims reproduce); total {time.perf_counter() - t_start:.1f} s")
    return written
