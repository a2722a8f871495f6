"""The tables of ``docs/hybrid.md`` and ``docs/metrics.md``, written from the declarations.

Each document holds its generated part between the lines ``<!-- generated: NAME -->``
and ``<!-- end generated -->``; ``make generate`` rewrites them and
``make check-generated`` (and tests/test_codegen.py) fails when they are stale.
"""
from __future__ import annotations

import re
from pathlib import Path

from ..model import automaton as A
from ..model import charts as CH
from ..model import metrics as MET

BEGIN = "<!-- generated: {} -->"
END = "<!-- end generated -->"


def _row(cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def automaton_tables() -> str:
    """Markdown: modes, adaptors, and per adaptor its initial rule, watches, timers and
    transitions (vibrissa.model.automaton)."""
    out = ["Modes (kdot laws; s = |e| - lam):", "",
           _row(["mode", "kdot", "counts as"]), _row(["---"] * 3)]
    out += [_row([f"`{m.name}`", m.formula, "inside" if m.inside else "outside"]) for m in A.MODES]
    out += ["", "Switching functions: " + ", ".join(f"g_{g.name} = {g.formula}" for g in A.SWITCHING)
            + f"; clocks: {', '.join(A.CLOCKS)} (0 at t = 0).", ""]
    out += ["Events (listed in the Trajectory attribute):", "",
            _row(["event", "listed in", "meaning"]), _row(["---"] * 3)]
    out += [_row([ev.name, f"`{ev.record}`", ev.description]) for ev in A.EVENTS]
    for a in A.AUTOMATA:
        c = CH.chart(a.chart)
        out += ["", f"### Adaptor `{a.name}`", "", a.description + ".", "",
                f"Integrated in the `{c.name}` chart: x = {c.coordinates}"
                + "".join(f"; mode {m} in the `{ch}` chart: x = {CH.chart(ch).coordinates}"
                          for m, ch in a.mode_charts.items()) + ".", "",
                "Initial mode (first rule that holds at t = 0): "
                + "; ".join(f"{i.choice.mode}" + (f" if g_{i.choice.when.text()}" if i.choice.when else " otherwise")
                            + (f" (recorded as {i.event} at t = 0)" if i.event else "") for i in a.initial) + ".",
                "", _row(["in mode", "watches", "fires when", "new mode", "effect"]), _row(["---"] * 5)]
        for m in a.modes:
            for w in a.watches.get(m, ()):
                tr = a.transition(w.event, m)
                out.append(_row([m, w.event, "g_" + w.condition.text(), _targets(tr),
                                 ", ".join(f"{r} := t" for r in tr.resets) or "-"]))
            for w in a.checks.get(m, ()):
                tr = a.transition(w.event, m)
                out.append(_row([m, w.event, "g_" + w.condition.text() + " at a step's end", _targets(tr),
                                 ", ".join(f"{r} := t" for r in tr.resets) or "-"]))
            for tm in a.timers.get(m, ()):
                tr = a.transition(tm.event, m)
                out.append(_row([m, tm.event, f"t = {tm.clock} + {tm.delay}", _targets(tr),
                                 ", ".join(f"{r} := t" for r in tr.resets) or "-"]))
    return "\n".join(out)


def _targets(tr: A.Transition) -> str:
    return "; ".join(c.mode + (f" if g_{c.when.text()}" if c.when else (" otherwise" if len(tr.target) > 1 else ""))
                     for c in tr.target)


def metric_table() -> str:
    """Markdown: the metric columns (vibrissa.model.metrics)."""
    window = {"run": "[0, t_end]", "late": "[T_tr, t_end]"}
    out = [_row(["metric", "units", "definition", "kind", "window"]), _row(["---"] * 5)]
    for m in MET.METRICS:
        what = m.signal or m.event or m.counter or ""
        kind = m.kind + (f"({what})" if what else "") + (", windows before the gust" if m.windows == "before" else "")
        out.append(_row([f"`{m.name}`", m.units, m.long_name, kind, window[m.window] if m.kind != "counter" else "-"]))
    return "\n".join(out)


SECTIONS = {"hybrid.md": {"automaton": automaton_tables}, "metrics.md": {"metrics": metric_table}}


def render(text: str, parts: dict) -> str:
    """``text`` with every generated section replaced by its current content."""
    for name, fn in parts.items():
        pattern = re.compile(re.escape(BEGIN.format(name)) + r"\n.*?" + re.escape(END), re.S)
        if not pattern.search(text):
            raise ValueError(f"the document lacks the section {BEGIN.format(name)} ... {END}")
        text = pattern.sub(lambda _m: f"{BEGIN.format(name)}\n{fn()}\n{END}", text)
    return text


def update(docs_dir: str | Path) -> list[Path]:
    """Rewrite the generated sections in ``docs_dir``; return the files changed."""
    changed = []
    for name, parts in SECTIONS.items():
        path = Path(docs_dir) / name
        old = path.read_text()
        new = render(old, parts)
        if new != old:
            path.write_text(new)
            changed.append(path)
    return changed


def stale(docs_dir: str | Path) -> list[str]:
    """Names of the documents whose generated sections are out of date."""
    return [name for name, parts in SECTIONS.items()
            if render((Path(docs_dir) / name).read_text(), parts) != (Path(docs_dir) / name).read_text()]
