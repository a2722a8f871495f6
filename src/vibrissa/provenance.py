"""Provenance and conventions of vibrissa's output files.

Every file vibrissa writes says which package version wrote it, when and how:

- sweep datasets (:func:`vibrissa.sweep`, ``vibrissa sweep``) carry CF-style global
  attributes (:func:`global_attrs`): ``Conventions``, ``title``, ``source`` with the
  package version, ``history`` with the creation time and the command
  line or API call, ``date_created``, and the solver options one attribute each;
- every variable and coordinate carries ``long_name`` and UDUNITS ``units``
  (:func:`udunits` writes every unit in one notation: products with a space, ``N m/rad``);
- scenario JSON and trajectory files record ``vibrissa_version``.

The command that produced a file is taken from :func:`command`: the ``vibrissa`` command
line sets it (:func:`recording_command`); an API call records itself instead.
"""
from __future__ import annotations

import contextlib
import functools
import contextvars
import datetime as _dt
import re
import shlex
from typing import Any, Iterator, Mapping, Sequence

__all__ = ["version", "udunits", "now_iso", "command", "recording_command", "history_line",
           "global_attrs", "describe_call", "CONVENTIONS", "VERSION_KEY"]

#: The CF conventions the sweep datasets follow.
CONVENTIONS = "CF-1.10"

#: Key under which scenario JSON and trajectory files record the package version.
VERSION_KEY = "vibrissa_version"

_COMMAND: contextvars.ContextVar[str | None] = contextvars.ContextVar("vibrissa_command", default=None)


@functools.lru_cache(maxsize=None)
def version() -> str:
    """The installed package version (from its metadata; ``pyproject.toml`` holds it).

    >>> import vibrissa
    >>> version() == vibrissa.__version__
    True
    """
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _version

    try:
        return _version("vibrissa")
    except PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
        return "0+unknown"


def udunits(unit: str) -> str:
    """A unit in the one notation of vibrissa's outputs: UDUNITS-2 syntax with a space
    for products (``N m/rad``, ``N s/m``, ``N m/(rad^3 s)``); ``1`` for dimensionless.

    The parameter table (:mod:`vibrissa.model.parameters`) writes products with ``*``;
    every output goes through this function.

    >>> udunits("N*m/(rad^3*s)"), udunits("N*s/m"), udunits(""), udunits("1")
    ('N m/(rad^3 s)', 'N s/m', '1', '1')
    """
    text = re.sub(r"\s*\*\s*", " ", str(unit).strip())
    text = re.sub(r"\s+", " ", text)
    return text or "1"


def now_iso() -> str:
    """The current UTC time, ISO 8601 to the second (``2026-01-31T12:00:00Z``)."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def command() -> str | None:
    """The command line being run (set by :func:`recording_command`), or None."""
    return _COMMAND.get()


def printable(text: object) -> str:
    """``str(text)`` with the bytes of an OS string (argument, file name) that are not
    UTF-8 written as ``\\xNN``: storable in any file format and printable on any terminal."""
    return str(text).encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


@contextlib.contextmanager
def recording_command(argv: Sequence[str]) -> Iterator[None]:
    """While active, outputs record ``vibrissa ARGV...`` as the command that made them
    (bytes of an argument that are not UTF-8 written as ``\\xNN``, so that every file
    format can store the line)."""
    token = _COMMAND.set(" ".join(["vibrissa", *(shlex.quote(printable(a)) for a in argv)]))
    try:
        yield
    finally:
        _COMMAND.reset(token)


def describe_call(func: str, args: Sequence[str] = (), kwargs: Mapping[str, Any] | None = None,
                  limit: int = 400) -> str:
    """``func(arg, key=value, ...)`` for a history line; long values are shortened.

    >>> describe_call("vibrissa.sweep", ["base"], {"gamma": [10, 50]})
    'vibrissa.sweep(base, gamma=[10, 50])'
    """
    def short(v: Any) -> str:
        text = repr(v)
        return text if len(text) <= 80 else text[:77] + "..."

    parts = list(args) + [f"{k}={short(v)}" for k, v in (kwargs or {}).items()]
    text = f"{func}({', '.join(parts)})"
    return text if len(text) <= limit else text[:limit - 4] + "...)"


def history_line(call: str) -> str:
    """One CF ``history`` line: ``<UTC time>: <command line, or call> (vibrissa <version>)``."""
    return f"{now_iso()}: {command() or call} (vibrissa {version()})"


def global_attrs(title: str, call: str, solver: Mapping[str, Any],
                 extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """CF-style global attributes of a dataset made by ``call``.

    ``solver`` (``SolverOptions.to_dict()``) becomes one attribute per option,
    ``solver_<name>``. ``extra`` is merged last.
    """
    created = now_iso()
    attrs: dict[str, Any] = {
        "Conventions": CONVENTIONS,
        "title": title,
        "source": f"vibrissa {version()} (Radau IIA 5 hybrid-automaton integrator, generated C)",
        "history": f"{created}: {command() or call} (vibrissa {version()})",
        "date_created": created,
        "vibrissa_version": version(),
        "references": "Behn, Scharff, Merker: Modeling of Animal Vibrissae: Adaptive Control of "
                      "Multi-body Systems under Output Noise",
    }
    for name, value in solver.items():
        attrs[f"solver_{name}"] = value
    attrs.update(extra or {})
    return attrs
