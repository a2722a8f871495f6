"""How numbers are written in the summary and the claims' evidence."""
from __future__ import annotations

import math

import numpy as np


def fmt(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits (``%g``); integers as they are, and
    ``nan`` / ``inf`` spelled out."""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf"
    return f"{x:.{digits}g}"
