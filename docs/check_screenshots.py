"""Check that screenshots of the docs site show a rendered page (``make docs-screenshot``).

Each PNG must exist, be 1280 pixels wide, and not be blank: a rendered page has many
distinct colours and a good share of non-background pixels (text, figures, the theme's
navigation bar), which an empty or failed page does not.
"""
from __future__ import annotations

import sys

import numpy as np
from PIL import Image


def check(path: str) -> str:
    img = np.asarray(Image.open(path).convert("RGB"))
    h, w, _ = img.shape
    if w != 1280 or h < 800:
        raise SystemExit(f"{path}: unexpected size {w}x{h}")
    colours = len(np.unique(img.reshape(-1, 3), axis=0))
    background = np.all(img >= 245, axis=2).mean()
    if colours < 50 or background > 0.985:
        raise SystemExit(f"{path}: looks blank ({colours} colours, {100 * background:.1f}% background)")
    return f"{path}: {w}x{h}, {colours} colours, {100 * (1 - background):.1f}% ink"


if __name__ == "__main__":
    for p in sys.argv[1:]:
        print(check(p))
