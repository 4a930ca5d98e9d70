"""Sphinx configuration of nao-walk's documentation.

Build (what ``.ci/run`` does, warnings as errors)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

Pages are Markdown (MyST). The API is autodoc of the packages, whose docstrings
are reST with two Markdown habits in module docstrings (Gymnasium's
convention for env docstrings): ``## Heading`` lines and pipe tables.
:func:`markdown_blocks_to_rst` turns those into reST before autodoc parses a
docstring, so the docstrings read well in ``help()`` and render here without
warnings. Every module of the packages is documented once: on the topic page
that names it in an ``automodule`` directive, or else on ``api.md``, which
this file completes with every module no other page names.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# the CLI shim (_cli.py) lives beside this file; the packages are installed
sys.path.insert(0, str(HERE))

project = "nao-walk"
author = "the nao-walk developers"
copyright = "the nao-walk developers, MIT License"

#: The packages whose every module the site documents.
PACKAGES = ("nao_walk_env", "optimizers", "nao_walk_runs", "baselines")
#: The page completed with the modules no topic page documents.
API_PAGE = "api"


def _version() -> str:
    """The package version, read from setup.cfg (its one source)."""
    match = re.search(r"^version\s*=\s*(\S+)", (ROOT / "setup.cfg").read_text(), re.MULTILINE)
    if match is None:
        raise RuntimeError("setup.cfg has no version")
    return match.group(1)


def _param_table() -> str:
    """The Markdown table of the 17 gait parameters, from :mod:`nao_walk_env.params`."""
    from nao_walk_env import params

    rows = ["| # | name | unit | low | high | meaning |", "|---|---|---|---|---|---|"]
    columns = zip(
        params.PARAM_NAMES, params.PARAM_UNITS, params.PARAM_LOW, params.PARAM_HIGH,
        params.PARAM_DOCS, strict=True,
    )  # fmt: skip
    for i, (name, unit, low, high, doc) in enumerate(columns):
        rows.append(f"| {i} | `{name}` | {unit} | {low:.4g} | {high:.4g} | {doc} |")
    return "\n".join(rows)


release = version = _version()

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinxarg.ext",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# the result folders' own notes (READMEs, reports, plans, run summaries) are
# pages too, listed by results.md; only the build output is not a source
exclude_patterns = ["_build"]

smartquotes = False  # defaults such as "pybullet" stay as written
myst_enable_extensions = ["colon_fence", "dollarmath", "substitution"]
myst_heading_anchors = 3
# Markdown links such as [x](#nao_walk_env.params) resolve against these domains only
myst_ref_domains = ["std", "py"]
myst_substitutions = {"param_table": _param_table()}

# a package documents what it defines; what it re-exports is documented where it is defined
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_preserve_defaults = True
# Gymnasium's own docstrings (Google style) are not nao-walk's to render
autodoc_inherit_docstrings = False

html_theme = "alabaster"
html_title = f"nao-walk {release}"
html_theme_options = {"description": "evolving and learning humanoid gaits"}

_HEADING = re.compile(r"^(#{1,6})\s+(\S.*?)\s*#*\s*$")
_COMMENT = re.compile(r"^\s*<!--.*-->\s*$")
_RULE = re.compile(r"^\|(\s*:?-+:?\s*\|)+\s*$")
# footnote marks such as (*) and (***): reST would read the stars as emphasis
_MARK = re.compile(r"\((\*+)\)")


def _cells(line: str) -> list[str]:
    """The cells of one pipe-table row (``\\|`` is a literal bar)."""
    parts = re.split(r"(?<!\\)\|", line.strip()[1:-1])
    return [p.strip().replace("\\|", "|") for p in parts]


def _list_table(rows: list[str]) -> list[str]:
    """A reST ``list-table`` of a Markdown pipe table (header, rule, body rows)."""
    out = [".. list-table::", "   :header-rows: 1", ""]
    for row in [rows[0], *rows[2:]]:
        cells = _cells(row)
        out.append(f"   * - {cells[0]}".rstrip())
        out.extend(f"     - {cell}".rstrip() for cell in cells[1:])
    out.append("")
    return out


def _escape_marks(line: str) -> str:
    return _MARK.sub(lambda m: "(" + "\\*" * len(m.group(1)) + ")", line)


def markdown_blocks_to_rst(lines: list[str]) -> list[str]:
    """Turn a docstring's Markdown headings and pipe tables into reST.

    Only unindented lines are read as Markdown, so literal blocks (indented
    after ``::``) pass unchanged. HTML comments on a line of their own (the
    markers around generated text) are dropped; footnote marks such as
    ``(*)`` are escaped.

    :param lines: the docstring's lines, as autodoc hands them on.
    :returns: the lines with each heading as a ``rubric`` and each pipe table
        (a header row, a ``|---|`` rule, body rows) as a ``list-table``.
    """
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        heading = _HEADING.match(line)
        if _COMMENT.match(line):
            out.append("")
        elif heading:
            out.extend(["", f".. rubric:: {heading.group(2)}", ""])
        elif line.startswith("|") and i + 1 < len(lines) and _RULE.match(lines[i + 1]):
            j = i + 2
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out.extend(["", *_list_table([_escape_marks(r) for r in lines[i:j]])])
            i = j
            continue
        else:
            out.append(line if line.startswith(" ") else _escape_marks(line))
        i += 1
    return out


def package_modules() -> list[str]:
    """Every public module of :data:`PACKAGES`, from the source tree.

    Private modules (a name part starting with ``_``, ``__init__`` aside) and
    ``__main__`` are left out.
    """
    names = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            if any(p.startswith("_") for p in parts):
                continue
            names.append(".".join(parts))
    return names


_AUTOMODULE = re.compile(r"^\s*\.\. automodule::\s*(\S+)", re.MULTILINE)


def _documented_elsewhere() -> set[str]:
    """The modules named by an ``automodule`` directive on a page other than the API page."""
    found: set[str] = set()
    for page in HERE.rglob("*.md"):
        if "_build" in page.parts or page == HERE / f"{API_PAGE}.md":
            continue
        found.update(_AUTOMODULE.findall(page.read_text()))
    return found


def _complete_api_page(app: Any, docname: str, source: list[str]) -> None:
    """``source-read`` hook: append the modules no topic page documents to the API page."""
    if docname != API_PAGE:
        return
    rest = [m for m in package_modules() if m not in _documented_elsewhere()]
    blocks = [f"## `{m}`\n\n```{{eval-rst}}\n.. automodule:: {m}\n```\n" for m in rest]
    source[0] += "\n" + "\n".join(blocks)


def _process_docstring(
    app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """``autodoc-process-docstring`` hook: convert the Markdown blocks in place."""
    lines[:] = markdown_blocks_to_rst(lines)


def setup(app: Any) -> dict[str, Any]:
    """Register the hooks."""
    app.connect("autodoc-process-docstring", _process_docstring)
    app.connect("source-read", _complete_api_page)
    return {"parallel_read_safe": True}
