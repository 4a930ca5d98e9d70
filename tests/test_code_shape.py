"""The code's shape rules that no linter holds: functions under 80 lines."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = (
    "nao_walk_env",
    "nao_walk_runs",
    "optimizers",
    "baselines",
    "urdf",
    "benchmarks",
    "experiments",
)
#: The longest function a module may hold (lines, docstring included).
MAX_LINES = 80


def test_no_function_over_80_lines():
    long = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_LINES:
                        long.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({n})")
    assert not long, "functions over 80 lines: " + ", ".join(long)
