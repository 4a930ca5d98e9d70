"""Shared fixtures and helpers: short-trial env kwargs, one Ray session per test run,
the CLI runner, and readers of run-folder logs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

# MuJoCo picks its OpenGL backend when first imported: headless, that must be EGL
# (or OSMesa), set before any test imports mujoco (nao_walk_env.sim.mujoco_sim
# sets it too, but only if it is the first to import mujoco)
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

#: Short trials for tests (the env's default is 10 s).
SHORT = {"trial_seconds": 0.3}

REPO = Path(__file__).resolve().parents[1]

#: The shipped default gait of nao-walk 0.1 (physical values), frozen here: the
#: golden regression trials and the kinematic figures of the tests are its, so
#: they stay fixed when the shipped gaits (nao_walk_env.GAITS) change.
GAIT_V0: dict[str, float] = {
    "omega": 15.1506,
    "K12": -1.8738,
    "K23": -6.8976,
    "H": 0.2255,
    "h": 0.0293,
    "gamma": 0.1782,
    "p_gain1": 34.6246,
    "d_gain1": 0.0167,
    "p_gain2": 28.1348,
    "d_gain2": 0.1234,
    "p_gain3": 28.5669,
    "d_gain3": 0.0452,
    "p_gain4": 28.2617,
    "d_gain4": 0.1573,
    "roll": 0.1158,
    "stride": 0.0165,
    "alpha_max": 0.1087,
}


def gait_v0_action():
    """:data:`GAIT_V0` as a normalized float32 action."""
    import numpy as np

    from nao_walk_env.params import encode, from_dict

    return np.asarray(encode(from_dict(GAIT_V0)), dtype=np.float32)


#: info entries that are not deterministic (only present when the env reports them).
NONDETERMINISTIC = ("wall_time_s",)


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


def cli_env(extra: dict | None = None) -> dict:
    """The environment of a CLI subprocess (this venv, the repo importable)."""
    e = dict(os.environ)
    e.update(extra or {})
    return e


def run_cli(
    *args: str, env: dict | None = None, timeout: float = 120, cwd: Path | None = None
) -> subprocess.CompletedProcess:
    """Run ``python -m nao_walk_runs.cli ARGS`` in a subprocess (text output)."""
    return subprocess.run(
        [sys.executable, "-m", "nao_walk_runs.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=cli_env(env),
        cwd=cwd or REPO,
    )


def start_cli(*args: str, cwd: Path | None = None) -> subprocess.Popen:
    """Start ``python -m nao_walk_runs.cli ARGS`` (stderr piped, stdout discarded)."""
    return subprocess.Popen(
        [sys.executable, "-m", "nao_walk_runs.cli", *args],
        cwd=cwd or REPO,
        env=cli_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def error_lines(stderr: str) -> list[str]:
    """The non-empty stderr lines, without pybullet's import banner."""
    return [x for x in stderr.splitlines() if x.strip() and not x.startswith("pybullet build")]


def strip_nondeterministic(obj: Any) -> Any:
    """``obj`` without :data:`NONDETERMINISTIC` keys at any depth."""
    if isinstance(obj, dict):
        return {k: strip_nondeterministic(v) for k, v in obj.items() if k not in NONDETERMINISTIC}
    if isinstance(obj, list):
        return [strip_nondeterministic(v) for v in obj]
    return obj


def read_jsonl(path: Path) -> list[dict]:
    """All records of a JSON-lines file ([] when absent), non-deterministic entries dropped."""
    p = Path(path)
    if not p.exists():
        return []
    return [strip_nondeterministic(json.loads(x)) for x in p.read_text().splitlines() if x]


def read_trials(run_dir: Path) -> list[dict]:
    """trials.jsonl records (episode infos without non-deterministic entries)."""
    return read_jsonl(Path(run_dir) / "trials.jsonl")


def read_holdout(run_dir: Path) -> list[dict]:
    """holdout.jsonl records."""
    return read_jsonl(Path(run_dir) / "holdout.jsonl")


def read_best(run_dir: Path) -> dict:
    """best.json without non-deterministic entries."""
    return strip_nondeterministic(json.loads((Path(run_dir) / "best.json").read_text()))


def assert_same_log(a: Path, b: Path) -> None:
    """Two JSON-lines logs hold the same records; byte for byte when fully deterministic."""
    ta, tb = Path(a).read_text(), Path(b).read_text()
    if not any(k in ta or k in tb for k in NONDETERMINISTIC):
        assert ta == tb, f"{a} and {b} differ"
    else:
        assert read_jsonl(a) == read_jsonl(b), f"{a} and {b} differ"


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    folder = Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def same_residual_run(a: Path, b: Path, files: tuple[str, ...]) -> None:
    """Two per-cycle run folders are the same run: ``files`` (wall time aside), the policy's
    weights and the best record; the second keeps its checkpoint (it can be extended)."""
    import torch

    for name in files:
        ta, tb = (a / name).read_text(), (b / name).read_text()
        if name == "status.json":  # wall time aside
            ta, tb = (
                {k: v for k, v in json.loads(t).items() if k != "wall_time_s"} for t in (ta, tb)
            )
        assert ta == tb, name
    pa = torch.load(a / "policy.pt", weights_only=True)
    pb = torch.load(b / "policy.pt", weights_only=True)
    assert pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)
    assert read_best(a) == read_best(b)
    assert (b / "checkpoint.pt").exists()
