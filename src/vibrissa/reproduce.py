"""``vibrissa reproduce``: the paper's results from the model, into one folder."""
from __future__ import annotations

import json
from pathlib import Path

from vibrissa import figures
from vibrissa.scenario import Scenario


def reproduce(out: Path, *, quick: bool = False) -> list[Path]:
    """Write the analysis report and the figures into ``out``; return the paths."""
    from vibrissa.model.report import analysis_report, format_report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = Scenario.paper("passive")
    report = analysis_report(base)
    written = [out / "analysis.json", out / "analysis.txt"]
    written[0].write_text(json.dumps(report, indent=2) + "\n")
    written[1].write_text(format_report(report) + "\n")
    print(f"[1/2] analysis report -> {written[1]}")
    written += figures.fig10_excitation(base, out)
    (out / "fig10_excitation.json").write_text(base.to_json(indent=2) + "\n")
    print(f"[2/2] Fig. 10 -> {out / 'fig10_excitation.png'}")
    return written
