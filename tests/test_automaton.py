"""The hybrid automaton is declared once (model/automaton.py) and interpreted by the C
runtime: the declaration is checked, the runtime has no adaptor- or layout-specific
code, and the generated docs tables follow the declaration."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from vibrissa.codegen import docs
from vibrissa.model import automaton as A
from vibrissa.model import metrics as MET

REPO = Path(__file__).resolve().parents[1]

#: Names the runtime must not know: adaptors, modes, events, states, outputs, parameters.
DECLARED_NAMES = ({a.name for a in A.AUTOMATA} | {m.name for m in A.MODES} | {e.name for e in A.EVENTS}
                  | {e.record for e in A.EVENTS} | {s.name for s in A.STATE + A.OUTPUTS}
                  | {g.name for g in A.SWITCHING if g.name != "tube"} | set(A.CLOCKS))


def _runtime_sources() -> dict[str, str]:
    out = {}
    for name in ("hybrid.c", "hybrid.h", "metrics.c", "metrics.h", "automaton.h", "module.c"):
        text = (REPO / "csrc" / name).read_text()
        if name == "module.c":  # its built-in stiff test problems are not the closed loop
            text = text.split("built-in test problems")[0]
        out[name] = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)  # code, not comments
    return out


def test_runtime_has_no_adaptor_or_layout_specific_code():
    for name, code in _runtime_sources().items():
        for word in (w for w in DECLARED_NAMES if len(w) > 1):  # k, e, u: loop variables
            assert not re.search(rf"\b{re.escape(word)}\b", code), (name, word)
        assert not re.search(r"VIB_P_\w+|VIB_MODE_(?!INSIDE|NAMES)[A-Z]|VIB_EV_[A-Z]", code), name
        assert not re.search(r"\b(x|y|x0|x1|xp|g|g_start)\[[0-9]\]", code), name


def test_every_declared_watch_has_its_transition_and_names_exist():
    for a in A.AUTOMATA:
        A.check(a)
        assert a.initial[-1].choice.when is None
    assert A.automaton("dual").transition("exit", "hold").target[0].mode == "grow_sqrt"


def test_declaration_errors_are_named():
    a = A.automaton("decay")
    with pytest.raises(ValueError, match="not one of its modes"):
        A.check(dataclasses.replace(a, modes=("grow_sq", "hold")))
    with pytest.raises(KeyError, match="no transition for 'dwell'"):
        A.check(dataclasses.replace(a, transitions=a.transitions[:2]))
    with pytest.raises(ValueError, match="last choice must be unconditional"):
        A.check(dataclasses.replace(a, initial=a.initial[:1]))
    with pytest.raises(ValueError, match="mode must be one of"):
        A.mode("sliding")


def test_extension_tables_match_the_declaration():
    from vibrissa import _core

    assert _core.AUTOMATA == tuple(a.name for a in A.AUTOMATA)
    assert _core.MODE_NAMES == tuple(m.name for m in A.MODES)
    assert _core.EVENT_RECORDS == tuple(e.record for e in A.EVENTS)
    assert _core.STATE_NAMES == tuple(s.name for s in A.STATE)
    assert _core.MET_COUNT == len(MET.OBSERVED)


def test_mode_sequence_agrees_with_the_event_lists():
    from vibrissa import Scenario, simulate

    for adaptor in ("monotone", "decay", "dual"):
        tr = simulate(Scenario.paper("exploratory", adaptor, t_end=6.0))
        assert tr.mode_times[0] == 0.0 and len(tr.modes) == len(tr.mode_times)
        inside = {m.name for m in A.MODES if m.inside}
        # every entry starts an inside stay, every exit an outside one (zero-length
        # stays at immediate events are merged away)
        starts_in = [t for t, m, prev in zip(tr.mode_times[1:], tr.modes[1:], tr.modes[:-1])
                     if m in inside and prev not in inside]
        entries = tr.entries[tr.entries > 0]
        assert set(starts_in) <= set(entries)
        decay = tr.intervals(modes="decay")
        assert [a for a, _ in decay] == [t for t in tr.decay_starts if t < tr.t[-1]]
        out = tr.intervals(inside=False)
        total = sum(b - a for a, b in out) + sum(b - a for a, b in tr.intervals(inside=True))
        assert total == pytest.approx(tr.t[-1], rel=1e-12)


def test_point_at_an_immediate_second_switch_has_the_last_mode():
    """With t_d below the event time tolerance the dwell expires at the entry itself: two
    switches at one time (entry to hold, then decay). The recorded point there, in step
    mode and at a requested time, carries the mode after the last one: u has
    kdot = -sigma k (hand formula (7) with the decay law), not the hold's kdot = 0."""
    from vibrissa import Scenario, simulate

    sc = Scenario.paper("exploratory", "decay", t_end=0.3, t_d=1e-13)
    tr = simulate(sc)
    entries = tr.entries[tr.entries > 0]
    assert entries.size > 0 and set(entries) <= set(tr.decay_starts)
    te = entries[0]
    tr_eval = simulate(sc, t_eval=np.array([0.0, te, 0.3]))
    w = 2 * np.pi * sc.ref_freq
    for r in (tr, tr_eval):
        i = int(np.flatnonzero(r.t == te)[0])
        e, k, u = r.e[i], r.k[i], r.u[i]
        de = r.dphi[i] - sc.ref_amp * w * np.cos(w * te)  # e' = phi' - y_ref' (no noise)
        u_decay = -(k * e + sc.kappa * (-sc.sigma * k * e + k * de))
        u_hold = -(k * e + sc.kappa * k * de)
        assert abs(u - u_decay) <= 1e-9 * abs(u_decay) < abs(u_hold - u_decay)


def test_generated_doc_tables_are_current():
    assert docs.stale(REPO / "docs") == []
    text = docs.automaton_tables()
    for a in A.AUTOMATA:
        assert f"### Adaptor `{a.name}`" in text
    assert all(f"`{m.name}`" in docs.metric_table() for m in MET.METRICS)
