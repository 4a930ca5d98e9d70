"""Layers point one way: the run machinery (``nao_walk_runs``) never imports the drivers
(``baselines``), which use it; importing it loads neither them nor torch."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

from conftest import REPO, cli_env

RUNS = REPO / "nao_walk_runs"
#: Imported only by the drivers (or the policies they load), never by importing the machinery.
DRIVER_SIDE = ("baselines", "torch", "stable_baselines3", "sb3_contrib")


def _imported_names(path: Path) -> list[tuple[int, str]]:
    """Every module an import statement of ``path`` names (inside functions too)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
    return out


def test_no_import_of_the_drivers_in_the_run_machinery():
    """Lazy imports inside functions included: an import the next test cannot see."""
    files = sorted(RUNS.rglob("*.py"))
    assert RUNS / "policies.py" in files and RUNS / "cli" / "__init__.py" in files
    bad = [
        f"{p.relative_to(REPO)}:{line}: {name}"
        for p in files
        for line, name in _imported_names(p)
        if name.split(".")[0] == "baselines"
    ]
    assert bad == []


def test_importing_every_module_loads_no_driver_and_no_torch():
    code = (
        "import importlib, json, pkgutil, sys, nao_walk_runs as pkg\n"
        "names = [m.name for m in pkgutil.walk_packages(pkg.__path__, 'nao_walk_runs.')]\n"
        "for n in names: importlib.import_module(n)\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {DRIVER_SIDE!r})\n"
        "print(json.dumps({'modules': names, 'loaded': bad}))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
        env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.splitlines()[-1])
    for name in ("policies", "drivers", "compare", "stats", "checks", "cli", "cli.evaluate"):
        assert f"nao_walk_runs.{name}" in res["modules"], name
    assert res["loaded"] == []
