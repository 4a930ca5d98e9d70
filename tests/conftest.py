"""Shared fixtures: short-trial env kwargs, one Ray session per test run, CLI runner."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

#: Short trials for tests (the env's default is 10 s).
SHORT = {"trial_seconds": 0.3}

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def short_env() -> dict:
    """Env kwargs of a short trial."""
    return dict(SHORT)


@pytest.fixture(scope="session")
def ray_session():
    """One local Ray session (2 CPUs, no dashboard) shared by every Ray test."""
    ray = pytest.importorskip("ray", reason="ray backend tests need pip install 'nao-walk[ray]'")
    if not ray.is_initialized():
        # address="local": always a fresh local instance, never a stale ray_current_cluster
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def run_cli(
    *args: str, env: dict | None = None, timeout: float = 120, cwd: Path | None = None
) -> subprocess.CompletedProcess:
    """Run ``python -m nao_walk_runs.cli ARGS`` in a subprocess (text output)."""
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "nao_walk_runs.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=e,
        cwd=cwd or REPO,
    )


def read_trials(run_dir: Path, drop=("wall_time_s",)) -> list[dict]:
    """trials.jsonl records without the non-deterministic info entries."""
    out = []
    for line in (Path(run_dir) / "trials.jsonl").read_text().splitlines():
        r = json.loads(line)
        r["info"] = {k: v for k, v in r["info"].items() if k not in drop}
        out.append(r)
    return out


def read_best(run_dir: Path) -> dict:
    """best.json without the non-deterministic info entries."""
    b = json.loads((Path(run_dir) / "best.json").read_text())
    b["info"].pop("wall_time_s", None)
    return b
