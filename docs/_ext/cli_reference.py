"""A Sphinx directive that documents the ``vibrissa`` command from its argparse parser.

``.. cli-reference::`` (in an reStructuredText page: the content is parsed as rst) renders every subcommand of
:func:`vibrissa.cli.build_parser`: its usage, its description and every argument with its
help text, so the reference cannot drift from the parser.
"""
from __future__ import annotations

import argparse

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _helps(parser: argparse.ArgumentParser) -> dict[str, str]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return {a.dest: a.help or "" for a in action._choices_actions}
    return {}


def _rst_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace("*", "\\*").replace("`", "\\`").replace("|", "\\|")


def _argument_lines(parser: argparse.ArgumentParser) -> list[str]:
    lines: list[str] = []
    for group in parser._action_groups:
        actions = [a for a in group._group_actions if a.help != argparse.SUPPRESS
                   and not isinstance(a, argparse._SubParsersAction)]
        if not actions:
            continue
        lines += [f"**{_rst_escape(group.title or 'arguments')}**", ""]
        for a in actions:
            if a.option_strings:
                metavar = "" if a.nargs == 0 else " " + (a.metavar or a.dest.upper())
                name = ", ".join(f"{o}{metavar}" for o in a.option_strings)
            else:
                name = a.metavar or a.dest
            help_text = parser._get_formatter()._expand_help(a) if a.help else ""
            if a.choices and not isinstance(a.choices, dict):
                help_text += f" (choices: {', '.join(map(str, a.choices))})"
            lines += [f"``{name}``", f"   {_rst_escape(help_text) or '(no help text)'}", ""]
    return lines


def reference_rst() -> list[str]:
    from vibrissa.cli import build_parser

    parser = build_parser()
    lines = ["vibrissa", "-" * 8, "", _rst_escape(parser.description or ""), "", ".. code-block:: text", ""]
    lines += ["   " + ln for ln in parser.format_usage().strip().splitlines()] + [""]
    lines += _argument_lines(parser)
    if parser.epilog:
        lines += [_rst_escape(parser.epilog), ""]
    helps = _helps(parser)
    for name, sub in _subcommands(parser).items():
        title = f"vibrissa {name}"
        lines += [title, "-" * len(title), "", _rst_escape(helps.get(name, "")).rstrip(".") + ".", ""]
        if sub.description:
            lines += [_rst_escape(sub.description), ""]
        lines += [".. code-block:: text", ""] + ["   " + ln for ln in sub.format_usage().strip().splitlines()] + [""]
        lines += _argument_lines(sub)
        if sub.epilog:
            lines += [_rst_escape(sub.epilog), ""]
    return lines


class CliReference(Directive):
    has_content = False

    def run(self) -> list[nodes.Node]:
        container = nodes.section()
        container.document = self.state.document
        self.state.nested_parse(StringList(reference_rst(), source="vibrissa.cli.build_parser()"),
                                self.content_offset, container, match_titles=True)
        return container.children


def setup(app):
    app.add_directive("cli-reference", CliReference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
