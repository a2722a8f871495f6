"""The docstring examples of the installed package run and give what they show."""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import numpy as np
import pytest

import vibrissa

SKIP = {"vibrissa.__main__"}


def _modules() -> list[str]:
    names = ["vibrissa"]
    for info in pkgutil.walk_packages(vibrissa.__path__, "vibrissa."):
        if info.name not in SKIP:
            names.append(info.name)
    return sorted(names)


def _with_examples() -> list[str]:
    finder = doctest.DocTestFinder()
    out = []
    for name in _modules():
        module = importlib.import_module(name)
        if any(t.examples for t in finder.find(module, name)):
            out.append(name)
    return out


@pytest.mark.parametrize("name", _with_examples())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    globs = {"np": np, "vibrissa": vibrissa}
    result = doctest.testmod(module, extraglobs=globs, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             report=True, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed"
