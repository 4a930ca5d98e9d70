"""Every registered optimizer runs end to end on the real env (short trials, serial)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SHORT

from nao_walk_runs.driver import build_config, run_optimization
from optimizers.registry import default_registry

#: Tiny options so that each optimizer runs a few generations in a few trials.
TINY = {
    "paper-es": {"mu": 3, "lam": 3, "init_distance": -1.0, "init_batch": 4},
    "cma": {"popsize": 4},
    "random": {"batch_size": 4},
}


@pytest.mark.parametrize("name", default_registry().names())
def test_optimizer_conformance(name, tmp_path):
    reg = default_registry()
    budget = 14
    cfg = build_config(name, TINY.get(name, {}), budget, 1, SHORT, backend="serial")
    out = tmp_path / name
    res = run_optimization(out, cfg, progress=False, registry=reg)
    trials = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    assert 1 <= len(trials) <= budget and res["trials"] == len(trials)
    assert [t["trial"] for t in trials] == list(range(len(trials)))
    x = np.array([t["normalized"] for t in trials])
    assert x.shape[1] == 17 and np.all(np.abs(x) <= 1.0)
    assert all(np.isfinite(t["fitness"]) for t in trials)
    best = json.loads((out / "best.json").read_text())
    assert best["trial"] in {t["trial"] for t in trials}
    assert best["normalized"] == trials[best["trial"]]["normalized"]
    assert (out / "summary.md").exists() and (out / "curve.png").exists()
