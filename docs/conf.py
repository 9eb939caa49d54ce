"""Sphinx configuration: the API from the Google docstrings, the pages and demos as MyST."""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import jupytext

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

project = "fenics_sph"
author = "fenics_sph developers"
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # attributes as fields: properties documented once
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
myst_heading_anchors = 3
html_theme = "alabaster"
# a short name in a type hint that two modules define (keyword.model.Part, parts.Part) links to
# the first; the hints are checked by mypy, not by Sphinx
suppress_warnings = ["myst.header", "ref.python"]

#: a literal or role span (``x``, `x`, :role:`x`): left as it is
_SPAN = re.compile(r"(``.+?``|:?[\w:]*`[^`]+`_?)")
#: an LS-DYNA keyword (*MAT_ELASTIC, *PART): the star is not emphasis
_KEYWORD = re.compile(r"(?<![\\*\w])\*(?=[A-Z][A-Z0-9_]+)")


def _plain_text(line: str) -> str:
    """Escape the docstrings' plain-text notation outside literals: *KEYWORD and |x| norms."""
    parts = _SPAN.split(line)
    for k in range(0, len(parts), 2):
        parts[k] = _KEYWORD.sub(r"\\*", parts[k]).replace("|", r"\|")
    return "".join(parts)


def _escape(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = [_plain_text(line) for line in lines]


def setup(app: Any) -> None:
    """Escape before napoleon turns the Google sections into fields (priority 400 < 500)."""
    app.connect("autodoc-process-docstring", _escape, priority=400)


def _demos() -> None:
    """The Jupytext light-format demos as MyST pages in docs/demos/ (not executed)."""
    out = ROOT / "docs" / "demos"
    out.mkdir(exist_ok=True)
    names = []
    for demo in sorted((ROOT / "demos").glob("demo_*.py")):
        notebook = jupytext.read(demo, fmt="py:light")
        jupytext.write(notebook, out / f"{demo.stem}.md", fmt="md")
        names.append(demo.stem)
    toc = "\n".join(names)
    (out / "index.md").write_text(
        f"# Demos\n\nThe demos of `demos/`, in the order of their names (run them with\n"
        f"`python demos/<name>.py`; CI runs them in serial and under `mpiexec`).\n\n"
        f"```{{toctree}}\n:maxdepth: 1\n\n{toc}\n```\n",
        encoding="utf-8",
    )


_demos()
