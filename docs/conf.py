"""Sphinx configuration of the vibrissa docs site (``make docs``).

Markdown pages through myst-parser, numpydoc docstrings, the PyData theme; the tutorial
is a sphinx-gallery script executed at build time; the CLI reference is generated from
``vibrissa.cli.build_parser()`` (``_ext/cli_reference.py``). The build needs no network.
"""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import vibrissa  # noqa: E402  (the installed package: its docstrings and its version)

project = "vibrissa"
author = "vibrissa developers"
copyright = "2026, vibrissa developers"
release = vibrissa.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "cli_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "tutorial_src/GALLERY_HEADER.rst", "**.ipynb_checkpoints",
                    "sg_execution_times.rst"]
templates_path: list[str] = []
smartquotes = False  # keep "--flag" and quotes as typed (command lines)

# -- Markdown ------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# -- API reference -------------------------------------------------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# -- Tutorial (executed at build time) -------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": ["tutorial_src"],
    "gallery_dirs": ["tutorial"],
    "filename_pattern": r"plot_",
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "show_signature": False,
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    "plot_gallery": "True",
    "write_computation_times": False,
}

# -- HTML ----------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"vibrissa {release}"
html_static_path: list[str] = []
html_theme_options = {
    "navbar_align": "left",
    "header_links_before_dropdown": 10,
    "show_toc_level": 2,
    "navigation_with_keys": False,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
    "secondary_sidebar_items": ["page-toc"],
    "use_edit_page_button": False,
}
html_sidebars: dict[str, list[str]] = {"**": []}  # the navigation bar holds the (flat) site
html_last_updated_fmt = None
html_show_sourcelink = False


# -- Docstrings: plain-text absolute values ------------------------------------------
# The docstrings write absolute values as |e|, |k|, sum |a_i|; reStructuredText would read
# them as substitution references. Escape the bars outside literal spans.
import re  # noqa: E402

_BARS = re.compile(r"(?<![\\|])\|(?=[^\s|])([^|\n]{1,40}?)(?<=[^\s|])\|(?!\|)")


def _escape_bars(line: str) -> str:
    parts = re.split(r"(``.*?``|`[^`]*`)", line)
    return "".join(p if p.startswith("`") else _BARS.sub(r"\\|\1\\|", p) for p in parts)


def _plain_absolute_values(app, what, name, obj, options, lines):
    in_literal = False
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith(">>>") or stripped.startswith("..."):
            continue
        if in_literal and stripped and not line.startswith((" ", "\t")):
            in_literal = False
        if not in_literal:
            lines[i] = _escape_bars(line)
        if stripped.endswith("::"):
            in_literal = True


def setup(app):
    app.connect("autodoc-process-docstring", _plain_absolute_values)
