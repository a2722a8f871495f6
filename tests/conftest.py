"""Shared pytest hooks: the outcome counts of the property-based tests (test_properties.py)."""
from __future__ import annotations

import sys


def pytest_terminal_summary(terminalreporter):
    counts = next((getattr(m, "PROPERTY_OUTCOMES") for name, m in list(sys.modules.items())
                   if name.endswith("test_properties") and hasattr(m, "PROPERTY_OUTCOMES")), None)
    if not counts:
        return
    terminalreporter.section("property-based tests: outcomes")
    for prop, counter in counts.items():
        total = sum(counter.values())
        parts = ", ".join(f"{label}: {n}" for label, n in sorted(counter.items(), key=lambda kv: -kv[1]))
        terminalreporter.write_line(f"{prop} ({total} examples): {parts}")
