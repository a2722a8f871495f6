"""Lookup of a declared item by name, with the error every declaration table gives."""
from __future__ import annotations

from typing import Mapping, Sequence, TypeVar

T = TypeVar("T")


def lookup(kind: str, items: Sequence[T], index: Mapping[str, int], name: str) -> T:
    """``items[index[name]]``, or a ValueError "<kind> must be one of <names>, got <name>"."""
    try:
        return items[index[name]]
    except (KeyError, TypeError):
        raise ValueError(f"{kind} must be one of {', '.join(index)}, got {name!r}") from None
