"""The automaton and metric declarations as C tables (``generated/vib_tables.c``) and
as the enums and indices of ``generated/vib_model.h``.

The C types are those of ``csrc/automaton.h`` and ``csrc/metrics.h``; the values come
from :mod:`vibrissa.model.automaton` and :mod:`vibrissa.model.metrics` only.
"""
from __future__ import annotations

from ..model import automaton as A
from ..model import charts as CH
from ..model import metrics as MET
from ..model import parameters as P


def c_name(prefix: str, name: str) -> str:
    return f"{prefix}_{name.upper()}"


def chart_code(lay: P.Layout, name: str) -> int:
    """The C index of chart ``name`` for the layout's plant: its position among the
    charts that apply (:func:`vibrissa.model.charts.charts_of`), or that of ``physical``
    if it does not apply (an automaton's chart falls back to physical coordinates)."""
    names = [c.name for c in CH.charts_of(lay)]
    return names.index(name) if name in names else names.index("physical")


def header_lines(lay: P.Layout = P.ROD) -> list[str]:
    """Enums and indices of the declarations, for vib_model.h."""
    charts = CH.charts_of(lay)
    out = [f"#define VIB_NCHARTS {len(charts)}  /* state coordinates: {', '.join(c.name for c in charts)} */",
           "enum { " + ", ".join(f"{c_name('VIB_CHART', c.name)} = {i}" for i, c in enumerate(charts)) + " };",
           f"#define VIB_NMODES {len(A.MODES)}",
           "enum { " + ", ".join(f"{c_name('VIB_MODE', m.name)} = {i}" for i, m in enumerate(A.MODES)) + " };",
           f"#define VIB_NAUTOMATA {len(A.AUTOMATA)}  /* adaptors: {', '.join(a.name for a in A.AUTOMATA)} */",
           f"#define VIB_NEVENTS {len(A.EVENTS)}",
           "enum { VIB_EV_NONE = 0, " + ", ".join(f"{c_name('VIB_EV', ev.name)} = {A.EVENT_INDEX[ev.name]}"
                                                   for ev in A.EVENTS) + " };",
           f"#define VIB_NCLOCKS {len(A.CLOCKS)}  /* ({', '.join(A.CLOCKS)}) */",
           f"#define VIB_X_GAIN {lay.gain_index}  /* the state bounded by k_max */",
           "",
           f"#define VIB_NMET {len(MET.OBSERVED)}  /* observer metrics: {', '.join(m.name for m in MET.OBSERVED)} */",
           "enum { " + ", ".join(f"{c_name('VIB_MK', k)} = {i}" for i, k in enumerate(MET.KINDS)) + " };",
           f"#define VIB_MET_GUST_CENTRE {lay.index[MET.GUST_CENTRE]}  /* parameter index */",
           f"#define VIB_MET_GUST_WIDTH {lay.index[MET.GUST_WIDTH]}  /* parameter index */",
           f"#define VIB_MET_GUST_SPAN {MET.GUST_SPAN!r}",
           f"#define VIB_MET_PTP_FLOOR {MET.PTP_FLOOR!r}"]
    return out


def _cond(c: A.Condition | None) -> str:
    if c is None:
        return "{0, 0.0, 0, 0}"
    return (f"{{{A.SWITCH_INDEX[c.g]}, {c.sign!r}, {int(c.strict)}, {int(c.offset == 'hysteresis')}}}"
            f" /* {c.text()} */")


def _choice(ch: A.Choice, event: str | None = None) -> str:
    ev = A.EVENT_INDEX[event] if event else 0
    return f"{{{c_name('VIB_MODE', ch.mode)}, {int(ch.when is not None)}, {_cond(ch.when)}, {ev}}}"


def _mode_spec(lay: P.Layout, a: A.Automaton, mode: str, indent: str) -> list[str]:
    lines = [f"{indent}[{c_name('VIB_MODE', mode)}] = {{"]
    for field, watches in (("watch", a.watches), ("check", a.checks)):  # located / step-end
        ws = watches.get(mode, ())
        lines.append(f"{indent}    .n_{field} = {len(ws)},")
        if ws:
            lines.append(f"{indent}    .{field} = {{")
            for w in ws:
                lines.append(f"{indent}        {{{c_name('VIB_EV', w.event)}, {_cond(w.condition)}}},")
            lines.append(f"{indent}    }},")
    ts = a.timers.get(mode, ())
    lines.append(f"{indent}    .n_timer = {len(ts)},")
    if ts:
        lines.append(f"{indent}    .timer = {{")
        for tm in ts:
            lines.append(f"{indent}        {{{c_name('VIB_EV', tm.event)}, {A.CLOCKS.index(tm.clock)}, "
                         f"{lay.index[tm.delay]}}}, /* at {tm.clock} + {tm.delay} */")
        lines.append(f"{indent}    }},")
    on = [tr for tr in a.transitions if mode in tr.sources]
    if on:
        lines.append(f"{indent}    .on = {{")
        for tr in on:
            resets = sum(1 << A.CLOCKS.index(r) for r in tr.resets)
            choices = ", ".join(_choice(ch) for ch in tr.target)
            lines.append(f"{indent}        [{c_name('VIB_EV', tr.event)}] = {{{len(tr.target)}, {{{choices}}}, "
                         f"{resets}u}},")
        lines.append(f"{indent}    }},")
    lines.append(f"{indent}}},")
    return lines


def source(lay: P.Layout = P.ROD) -> str:
    """The text of vib_tables.c for the layout's plant."""
    out = ['#include "automaton.h"', '#include "metrics.h"', "",
           "const int VIB_MODE_INSIDE[VIB_NMODES] = {"
           + ", ".join(f"[{c_name('VIB_MODE', m.name)}] = {int(m.inside)}" for m in A.MODES) + "};",
           "const char *const VIB_MODE_NAMES[VIB_NMODES] = {"
           + ", ".join(f'"{m.name}"' for m in A.MODES) + "};",
           'const char *const VIB_EVENT_RECORDS[VIB_NEVENTS + 1] = {""'
           + "".join(f', "{ev.record}"' for ev in A.EVENTS) + "};",
           "const char *const VIB_STATE_NAMES[VIB_NX] = {" + ", ".join(f'"{n}"' for n in lay.state_names) + "};",
           "", "const hyb_chart VIB_CHARTS[VIB_NCHARTS] = {"]
    for c in CH.charts_of(lay):
        atol, hyst = c.scales(lay)
        fixed = tuple(0.0 if v is None else v for v in c.expand(c.atol_rtol, lay))
        out.append(f'    {{"{c.name}", {int(c.sided)}, {{' + ", ".join(repr(v) for v in atol)
                   + "}, {" + ", ".join(repr(v) for v in hyst) + f"}}, {c.atol_min!r}, {{"
                   + ", ".join(repr(v) for v in fixed) + f"}}}}, /* x = {c.coordinates} */")
    out += ["};",
           "", "const hyb_automaton VIB_AUTOMATA[VIB_NAUTOMATA] = {"]
    for a in A.AUTOMATA:
        out.append(f"    {{ /* {a.description} */")
        out.append(f'        .name = "{a.name}",')
        out.append(f"        .chart = {c_name('VIB_CHART', CH.charts_of(lay)[chart_code(lay, a.chart)].name)},")
        out.append("        .mode_chart = {" + ", ".join(
            f"[{c_name('VIB_MODE', m)}] = {c_name('VIB_CHART', CH.charts_of(lay)[chart_code(lay, a.chart_of(m))].name)}"
            for m in a.modes) + "},")
        out.append(f"        .n_initial = {len(a.initial)},")
        out.append("        .initial = {" + ", ".join(_choice(i.choice, i.event) for i in a.initial) + "},")
        out.append("        .mode = {")
        for m in a.modes:
            out += _mode_spec(lay, a, m, "            ")
        out.append("        },")
        out.append("    },")
    out += ["};", "", "const met_spec VIB_METRICS[VIB_NMET] = {"]
    for m in MET.OBSERVED:
        sig = lay.signal_index(m.signal) if m.signal else 0
        ev = A.EVENT_INDEX[m.event] if m.event else 0
        out.append(f"    {{{c_name('VIB_MK', m.kind)}, {sig}, {int(m.window == 'late')}, {ev}, "
                   f"{int(m.windows == 'before')}}}, /* {m.name} */")
    out += ["};", ""]
    return "\n".join(out)
