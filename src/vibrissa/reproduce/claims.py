"""The paper's qualitative claims (Sections V and VI) as a table.

Every claim is one small function registered in :data:`CLAIMS` with its id, where the
paper makes it, the paper's wording and the reading under which it is tested here.
The function takes the runs by case key and returns a :class:`Verdict`: reproduced or
not, and the numbers from the simulations that decide it. :func:`paper_claims`
evaluates the table in its order (the order of the paper).

Units in the evidence: times in s, angles in rad, k in N m/rad, M_u in N m.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable, Mapping, NamedTuple

import numpy as np

from vibrissa import metrics as M
from vibrissa.reproduce.formatting import fmt
from vibrissa.reproduce.run import CaseResult

#: The reading of "the error is captured" / "the strategy works": e is inside the tube
#: at t_end and at least this fraction of the time after the transient outside the gust
#: window (the gust is the excitation the loop should reveal, not suppress; the time
#: outside during the gust is reported separately, and the overall fraction in the table).
WORKS_INSIDE = 0.95

#: "Still works with noise": the noise may cost at most this fraction of the time inside
#: the tube, compared with the same case without noise.
NOISE_COST = 0.05

#: The runs a claim is decided from, by case key.
Runs = Mapping[str, CaseResult]


class Verdict(NamedTuple):
    """What a claim's test found."""

    reproduced: bool | None   # None: cannot be decided (e.g. horizon too short)
    evidence: str             # the deciding numbers, from the simulations


@dataclass
class Claim:
    """One claim of the paper with its verdict (a row of the claims table)."""

    id: str                   # short name of the claim in :data:`CLAIMS`
    where: str                # section / figure of the paper
    claim: str                # what the paper says
    reading: str              # how it is tested here
    reproduced: bool | None   # None: cannot be decided (e.g. horizon too short)
    evidence: str             # the numbers, from the simulations


@dataclass(frozen=True)
class ClaimCheck:
    """An entry of :data:`CLAIMS`: a claim of the paper and the function deciding it.

    ``reading`` is a text, or a function of the runs when it quotes a parameter of a case.
    """

    id: str
    where: str
    claim: str
    reading: str | Callable[[Runs], str]
    decide: Callable[[Runs], Verdict]

    def evaluate(self, runs: Runs) -> Claim:
        """Decide the claim from ``runs``. A verdict whose evidence (the deciding numbers)
        holds a NaN is undecided (``None``, shown as n/a), never yes or no."""
        verdict = self.decide(runs)
        if verdict.reproduced is not None and _NAN.search(verdict.evidence):
            verdict = Verdict(None, verdict.evidence + " (undecided: a deciding number is NaN)")
        reading = self.reading(runs) if callable(self.reading) else self.reading
        return Claim(self.id, self.where, self.claim, reading, verdict.reproduced, verdict.evidence)


#: A NaN as the evidence spells it (:func:`vibrissa.reproduce.formatting.fmt`, ``format_D``).
_NAN = re.compile(r"\bnan\b", re.IGNORECASE)

#: The claims in the order of the paper (filled by :func:`_claim` below).
CLAIMS: list[ClaimCheck] = []


def _claim(claim_id: str, where: str, claim: str, reading: str | Callable[[Runs], str]):
    """Register the decorated function as the test of a claim in :data:`CLAIMS`."""
    def register(decide: Callable[[Runs], Verdict]) -> Callable[[Runs], Verdict]:
        if any(c.id == claim_id for c in CLAIMS):
            raise ValueError(f"claim id {claim_id!r} registered twice")
        CLAIMS.append(ClaimCheck(claim_id, where, claim, reading, decide))
        return decide
    return register


def paper_claims(by_key: Runs) -> list[Claim]:
    """The qualitative claims of Sections V and VI, each decided from the simulations
    (``by_key``: the runs by case key)."""
    return [check.evaluate(by_key) for check in CLAIMS]


# ----------------------------------------------------------------------------- shared readings
CAPTURED_READING = (f"e is inside the tube at t_end, and inside at least {100 * WORKS_INSIDE:.0f} % of the "
                    "time after the transient outside the gust window G (the gust is the extra "
                    "perturbation to be detected, not suppressed)")


def _captured(r: CaseResult) -> Verdict:
    """The "captured" reading: e ends inside the tube, and outside the gust window it is
    inside at least ``WORKS_INSIDE`` of the time after the transient."""
    x, m = r.extra, r.metrics
    ok = x["inside_at_end"] and x["inside_excl_gust"] >= WORKS_INSIDE
    ev = (f"outside G inside {100 * x['inside_excl_gust']:.2f} % of the time after T_tr (overall "
          f"{100 * (1 - m['fraction_outside']):.2f} %), max|e| there {fmt(x['e_max_excl_gust'], 4)} rad "
          f"(lambda = {fmt(r.case.scenario.lam)}); the gust pushes e out for {fmt(x['outside_in_gust'])} s, "
          f"max|e| in G = {fmt(x['e_max_gust'], 4)} rad; {x['exits_after_transient']} exits after T_tr, "
          f"last entry at {fmt(x['last_entry'], 4)} s, inside at t_end: {x['inside_at_end']}")
    return Verdict(bool(ok), ev)


def _D(r: CaseResult, q: str) -> str:
    """``D_q = ...`` of the observable ``q`` (phi, e, k, u) in run ``r``."""
    return f"D_{q} = {M.format_D(r.metrics['gust_' + q])}"


def _mean(a: np.ndarray) -> float:
    return float(np.mean(a)) if len(a) else math.nan


# ----------------------------------------------------------------------------- V-A: passive, (3)
@_claim("passive_captured", "V-A, Fig. 11 left",
        "passive, (3): good stabilization, the output is captured by the tube", CAPTURED_READING)
def passive_captured(runs: Runs) -> Verdict:
    return _captured(runs["passive_monotone"])


@_claim("passive_gain_constant", "V-A, Fig. 11 right", "passive, (3): the gain converges to a constant value",
        f"k is constant from the last entry on, and that stretch lasts at least T_tr = "
        f"{fmt(M.T_TRANSIENT)} s")
def passive_gain_constant(runs: Runs) -> Verdict:
    pm = runs["passive_monotone"]
    x = pm.extra
    settled = x["inside_at_end"] and pm.case.scenario.t_end - x["last_entry"] >= M.T_TRANSIENT
    return Verdict(bool(settled and x["k_var_after_last_entry"] == 0.0),
                   f"k = {fmt(pm.metrics['k_final'], 4)} N m/rad constant (ptp "
                   f"{fmt(x['k_var_after_last_entry'])}) on [{fmt(x['last_entry'], 4)} s, t_end]; "
                   f"k(19 s) = {fmt(x['k_19'], 4)}")


@_claim("passive_torque_shows_gust", "V-A, Fig. 12",
        "passive, (3): the torque reflects the local disturbance around t = 20 s",
        f"M_u visible: D_u >= {fmt(M.VISIBLE)}")
def passive_torque_shows_gust(runs: Runs) -> Verdict:
    pm = runs["passive_monotone"]
    return Verdict(M.is_visible(pm.metrics["gust_u"]), f"{_D(pm, 'u')}; max|M_u| = {fmt(pm.metrics['u_max'])} N m")


# ----------------------------------------------------------------------------- V-B: exploratory, (3)
@_claim("exploratory_captured", "V-B, Fig. 13",
        "exploratory, (3): good tracking, the error is captured by the tube", CAPTURED_READING)
def exploratory_captured(runs: Runs) -> Verdict:
    return _captured(runs["exploratory_monotone"])


@_claim("exploratory_torque_weak", "V-B, Fig. 14",
        "exploratory, (3): the torque very weakly responds to the disturbance",
        f"M_u's response is weak, i.e. not visible: D_u < {fmt(M.VISIBLE)}")
def exploratory_torque_weak(runs: Runs) -> Verdict:
    em, pm = runs["exploratory_monotone"], runs["passive_monotone"]
    return Verdict(not M.is_visible(em.metrics["gust_u"]),
                   f"{_D(em, 'u')} (passive: {_D(pm, 'u')}); max|M_u| = {fmt(em.metrics['u_max'])} N m")


# ----------------------------------------------------------------------------- V-C: foveal, (3)
@_claim("foveal_tracks", "V-C, Fig. 15", "foveal, (3): good tracking behaviour", CAPTURED_READING)
def foveal_tracks(runs: Runs) -> Verdict:
    fm = runs["foveal_monotone"]
    ok, ev = _captured(fm)
    return Verdict(ok, ev + f". Note: phi = 0 alone gives |e| = |y_ref| <= {fmt(fm.case.scenario.ref_amp)} rad")


@_claim("foveal_output_hides_gust", "V-C, Fig. 15",
        "foveal, (3): the gust is quite hard to detect in the system variable",
        f"phi and e hidden: D_phi < {fmt(M.VISIBLE)} and D_e < {fmt(M.VISIBLE)}")
def foveal_output_hides_gust(runs: Runs) -> Verdict:
    fm = runs["foveal_monotone"]
    return Verdict(not M.is_visible(fm.metrics["gust_phi"]) and not M.is_visible(fm.metrics["gust_e"]),
                   f"{_D(fm, 'phi')}, {_D(fm, 'e')}")


@_claim("foveal_torque_shows_gust", "V-C, Fig. 16",
        "foveal, (3): the control torque reflects the peak around t = 20 s", f"D_u >= {fmt(M.VISIBLE)}")
def foveal_torque_shows_gust(runs: Runs) -> Verdict:
    fm = runs["foveal_monotone"]
    return Verdict(M.is_visible(fm.metrics["gust_u"]), _D(fm, "u"))


@_claim("foveal_gain_hides_gust", "V-C, Fig. 16 / VI",
        "foveal, (3): ONLY the torque shows the gust (k does not; k becomes an indicator only with the "
        "improved adaptors, Sec. VI)",
        f"D_k < {fmt(M.VISIBLE)}")
def foveal_gain_hides_gust(runs: Runs) -> Verdict:
    fm = runs["foveal_monotone"]
    return Verdict(not M.is_visible(fm.metrics["gust_k"]),
                   f"{_D(fm, 'k')}: k rises from {fmt(fm.extra['k_19'], 4)} at 19 s to "
                   f"{fmt(fm.metrics['k_final'], 4)} N m/rad")


# ----------------------------------------------------------------------------- VI: the adaptors
@_claim("monotone_gain_nondecreasing", "VI, Figs. 11/13/15 right",
        "(3): k increases monotonically towards a limit and stays at its high value after the objective is "
        "achieved",
        "k nondecreasing on the grid and k(t_end) = max k, both to the integration accuracy "
        "rtol max|k| + atol")
def monotone_gain_nondecreasing(runs: Runs) -> Verdict:
    mono = [runs["passive_monotone"], runs["exploratory_monotone"], runs["foveal_monotone"]]
    return Verdict(
        all(r.extra["k_nondecreasing"] and r.metrics["k_max"] - r.metrics["k_final"] <= r.extra["k_tol"]
            for r in mono),
        "; ".join(f"{r.case.scenario.mode}: k_final = {fmt(r.metrics['k_final'], 6)}, k_max = "
                  f"{fmt(r.metrics['k_max'], 6)}, largest fall between samples "
                  f"{fmt(r.extra['k_largest_fall'])} (accuracy {fmt(r.extra['k_tol'])})"
                  for r in mono))


@_claim("decay_forced_into_tube", "VI, Fig. 17 left", "(9): the output is forced into the tube",
        "after the transient every excursion ends with an entry, i.e. e is inside at t_end (the "
        "paper itself says e leaves again, so staying inside is not claimed)")
def decay_forced_into_tube(runs: Runs) -> Verdict:
    x = runs["exploratory_decay"].extra
    return Verdict(bool(x["inside_at_end"]),
                   f"{x['n_excursions_excl_gust']} excursions after T_tr outside G, the longest "
                   f"{fmt(x['longest_excursion_excl_gust'])} s; "
                   f"inside {100 * x['inside_excl_gust']:.1f} % of that time; inside at t_end: "
                   f"{x['inside_at_end']}")


def _dwell_reading(key: str) -> Callable[[Runs], str]:
    """The reading of "k decreases after a t_d-stay", quoting t_d of case ``key``."""
    return lambda runs: (f"decay starts exist, each t_d = {fmt(runs[key].case.scenario.t_d)} s after the "
                         "latest entry, and k falls nowhere else on the grid")


def _decays_after_dwell(r: CaseResult) -> Verdict:
    """Every decay start t_d after the latest entry (to 1e-6 s), k falling only in decay phases."""
    x = r.extra
    td = r.case.scenario.t_d
    dw = x["dwell_before_decay"]
    dev = float(np.max(np.abs(dw - td))) if dw.size else math.nan
    return Verdict(bool(dw.size and dev <= 1e-6 and x["k_falls_outside_decay"] == 0),
                   f"{x['n_decay_starts']} decay starts; max |dwell - t_d| = {fmt(dev)} s; grid steps "
                   f"where k falls: {x['k_falls']}, outside a decay phase: {x['k_falls_outside_decay']}")


@_claim("decay_gain_falls_after_dwell", "VI, Fig. 17 right", "(9): k decreases after a t_d-stay of e in the tube",
        _dwell_reading("exploratory_decay"))
def decay_gain_falls_after_dwell(runs: Runs) -> Verdict:
    return _decays_after_dwell(runs["exploratory_decay"])


@_claim("dual_gain_falls_after_dwell", "VI, Fig. 19 right",
        "two exponents: k decreases after a t_d-stay of e in the tube", _dwell_reading("exploratory_dual"))
def dual_gain_falls_after_dwell(runs: Runs) -> Verdict:
    return _decays_after_dwell(runs["exploratory_dual"])


@_claim("decay_too_fast", "VI, Fig. 17", "(9): the decrease is too fast: e leaves the tube again",
        "some exit happens while k decays")
def decay_too_fast(runs: Runs) -> Verdict:
    n = runs["exploratory_decay"].extra["exits_while_decaying"]
    return Verdict(n > 0, f"{n} exits during a decay phase")


@_claim("dual_returns_faster", "VI, Figs. 17/19",
        "(9): k increases too slowly to force e back quickly; the two-exponent law forces e back into the "
        "tube very fast",
        "after the first decay start, excursions outside the tube are on average longer with "
        "(9) than with the two-exponent law")
def dual_returns_faster(runs: Runs) -> Verdict:
    xd = runs["exploratory_decay"].extra["excursions_after_decay"]
    xu = runs["exploratory_dual"].extra["excursions_after_decay"]
    md, mu = _mean(xd), _mean(xu)
    return Verdict(bool(len(xd) and len(xu) and md > mu),
                   f"(9): {len(xd)} excursions, mean {fmt(md)} s, max "
                   f"{fmt(float(np.max(xd)) if len(xd) else math.nan)} s; "
                   f"two exponents: {len(xu)} excursions, mean {fmt(mu)} s, max "
                   f"{fmt(float(np.max(xu)) if len(xu) else math.nan)} s")


@_claim("dual_switch_on_overshoot", "VI, Fig. 19 right",
        "two exponents: k increases very fast at the beginning (switching on), a tolerable overshoot of k "
        "at the beginning",
        f"the maximum of k falls in the first T_tr = {fmt(M.T_TRANSIENT)} s and exceeds every "
        "later value; k(1 s) larger than with (9)")
def dual_switch_on_overshoot(runs: Runs) -> Verdict:
    xu, xd = runs["exploratory_dual"].extra, runs["exploratory_decay"].extra
    return Verdict(bool(xu["k_max_transient"] > xu["k_max_after_transient"] and xu["k_at_1s"] > xd["k_at_1s"]),
                   f"max k on [0, T_tr] = {fmt(xu['k_max_transient'], 4)}, after = "
                   f"{fmt(xu['k_max_after_transient'], 4)} (max at t = {fmt(xu['t_k_max'], 4)} s); "
                   f"k(1 s) = {fmt(xu['k_at_1s'], 4)} vs (9): {fmt(xd['k_at_1s'], 4)} N m/rad")


@_claim("dual_gain_shows_gust", "VI, Figs. 19/20",
        "two exponents: the solitary excitation is detectable by observing the gain k instead of M_u",
        f"D_k >= {fmt(M.VISIBLE)} and D_k > D_u")
def dual_gain_shows_gust(runs: Runs) -> Verdict:
    eu, ed = runs["exploratory_dual"], runs["exploratory_decay"]
    return Verdict(bool(M.is_visible(eu.metrics["gust_k"]) and eu.metrics["gust_k"] > eu.metrics["gust_u"]),
                   f"{_D(eu, 'k')}, {_D(eu, 'u')} (with (9): {_D(ed, 'k')}, {_D(ed, 'u')}). Against the "
                   f"windows before the gust only: D_k = {M.format_D(eu.extra['D_k_before'])}, D_u = "
                   f"{M.format_D(eu.extra['D_u_before'])}; after G the decay of k started by the gust moves k "
                   f"more than the gust did. The torque "
                   f"spikes at the square-root law's exits (max|M_u| = {fmt(eu.metrics['u_max'])} N m, "
                   f"{eu.metrics['exits']} exits)")


# ----------------------------------------------------------------------------- VI: noise, bound (8)
@_claim("noise_inside_bound_works", "VI, (8)",
        "with ||n||_inf < lambda the adaptive strategies still work (as without noise)",
        f"for every adaptor on every mode, the noise costs less than {100 * NOISE_COST:.0f} "
        "percentage points of the time inside the tube (after T_tr, outside G) compared with the "
        "same case without noise, and the run finishes with bounded k")
def noise_inside_bound_works(runs: Runs) -> Verdict:
    works = []   # (noisy run, loss of the fraction inside, the same case without noise)
    for r in (r for r in runs.values() if r.case.group == "noise"):
        base = runs.get(r.case.key.removeprefix("noise_"))
        drop = base.extra["inside_excl_gust"] - r.extra["inside_excl_gust"] if base else math.nan
        works.append((r, drop, base))
    return Verdict(bool(works) and all(b is not None and d < NOISE_COST for _, d, b in works),
                   "; ".join(f"{r.case.key.removeprefix('noise_')}: {100 * r.extra['inside_excl_gust']:.1f} %"
                             + (f" vs {100 * b.extra['inside_excl_gust']:.1f} % without noise" if b else "")
                             + f", k_max {fmt(r.metrics['k_max'])}"
                             + (f" vs {fmt(b.metrics['k_max'])}" if b else "")
                             for r, d, b in works))


@_claim("noise_over_bound_tracks_wrong_signal", "VI, (8)",
        "with ||n||_inf >= lambda the controller lambda-tracks the wrong signal y_ref - n",
        "the measured e meets the captured reading while the true error phi - y_ref leaves the tube "
        "(both outside G, after T_tr)")
def noise_over_bound_tracks_wrong_signal(runs: Runs) -> Verdict:
    ob = runs["noise_over_bound"]
    x = ob.extra
    lam = ob.case.scenario.lam
    ok, _ = _captured(ob)
    return Verdict(bool(ok and x["true_e_max_excl_gust"] > lam),
                   f"max|n| = {fmt(x['noise_max'])} rad >= lambda = {fmt(lam)}; e inside "
                   f"{100 * x['inside_excl_gust']:.1f} % of the time, |phi - (y_ref - n)| = |e| <= "
                   f"{fmt(x['tracks_minus_n_excl_gust'], 4)} rad; true error outside the tube in "
                   f"{100 * x['true_e_outside_excl_gust']:.1f} % of the samples, max|phi - y_ref| = "
                   f"{fmt(x['true_e_max_excl_gust'])} rad")
