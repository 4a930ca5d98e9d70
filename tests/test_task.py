"""The walking task: reset-seed rules, env-kwargs presets, and K episodes -> one result."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import REPO, SHORT

import nao_walk_env
from nao_walk_runs.atomic import RunError
from nao_walk_runs.task import (
    ENV_ID,
    PRESETS,
    WalkTask,
    holdout_seed,
    resolve_env_kwargs,
    train_seed,
)

RUN_SEEDS = (0, 1, 2, 7, 123, 2**31 - 1)


def test_train_seeds_even_holdout_seeds_odd_and_disjoint():
    train = {train_seed(s, i, k) for s in RUN_SEEDS for i in range(300) for k in range(3)}
    hold = {holdout_seed(s, j) for s in RUN_SEEDS for j in range(300)}
    assert all(t % 2 == 0 for t in train)
    assert all(h % 2 == 1 for h in hold)
    assert not train & hold
    # distinct per (run seed, trial, k) and per (seed, episode): no collisions here
    assert len(train) == len(RUN_SEEDS) * 300 * 3
    assert len(hold) == len(RUN_SEEDS) * 300
    # within what env.reset(seed=...) takes, whatever the inputs
    assert all(0 <= v < 2**31 for v in train | hold)
    assert 0 <= train_seed(2**40, 10**9, 5) < 2**31 and holdout_seed(2**40, 10**9) % 2 == 1
    # the default k is 0
    assert train_seed(3, 4) == train_seed(3, 4, 0) != train_seed(3, 4, 1)
    assert train_seed(3, 4) != train_seed(4, 4)
    assert holdout_seed(0, 0) != holdout_seed(1, 0)


def test_seeds_are_deterministic_across_processes():
    """Same seeds in a fresh interpreter (no hash randomization, no global state)."""
    here = [train_seed(5, 17, 1), holdout_seed(0, 3), train_seed(0, 0, 0), holdout_seed(9, 0)]
    code = (
        "from nao_walk_runs.task import train_seed, holdout_seed;"
        "print([train_seed(5, 17, 1), holdout_seed(0, 3), train_seed(0, 0, 0), holdout_seed(9, 0)])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONHASHSEED": "123"},
        check=True,
    ).stdout
    assert json.loads(out) == here
    assert train_seed(5, 17, 1) == here[0]  # and repeated calls agree


def test_train_seeds_of_a_task_follow_the_rule():
    task = WalkTask(SHORT, seeds_per_candidate=3)
    assert task.train_seeds(4, 7) == [train_seed(4, 7, k) for k in range(3)]
    assert WalkTask().train_seeds(4, 7) == [train_seed(4, 7, 0)]


def test_resolve_env_kwargs_presets_json_and_overrides():
    assert resolve_env_kwargs(None) == {}
    assert resolve_env_kwargs("flat") == {}
    assert resolve_env_kwargs(" robust ") == PRESETS["robust"]
    rough = resolve_env_kwargs("rough")
    assert rough["terrain"] == "rough" and rough["push_count"] == 3
    rough["push_count"] = 99  # a copy: the preset is not changed
    assert PRESETS["rough"]["push_count"] == 3
    assert resolve_env_kwargs('{"trial_seconds": 0.3, "touch_feedback": false}') == {
        "trial_seconds": 0.3,
        "touch_feedback": False,
    }
    assert resolve_env_kwargs({"trial_seconds": 0.3}) == {"trial_seconds": 0.3}
    over = resolve_env_kwargs({"preset": "rough", "terrain_amplitude": 0.02, "trial_seconds": 1})
    assert over == {**PRESETS["rough"], "terrain_amplitude": 0.02, "trial_seconds": 1}
    assert resolve_env_kwargs('{"preset": "robust", "push_count": 1}') == {
        **PRESETS["robust"],
        "push_count": 1,
    }
    assert resolve_env_kwargs('{"preset": "flat"}') == {}


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ('{"preset": "lava"}', "unknown preset 'lava'; known: flat, robust, rough"),
        ({"preset": "lava", "trial_seconds": 1}, "unknown preset 'lava'"),
        ("lava", "neither a preset (flat, robust, rough, noise, rough1, rough2, physics,"),
        ("lava", "long, long-rough1) nor valid JSON"),
        ("{bad json", "nor valid JSON"),
        ("[1, 2]", "must be a JSON object or a preset name"),
        ([1, 2], "must be a JSON object or a preset name"),
    ],
)
def test_resolve_env_kwargs_rejects(spec, message):
    with pytest.raises(RunError) as ei:
        resolve_env_kwargs(spec)
    assert message in str(ei.value)


@pytest.mark.parametrize("k", [0, -1, 1.5, True, "2"])
def test_seeds_per_candidate_must_be_a_positive_integer(k):
    with pytest.raises(RunError, match="seeds per candidate must be a positive integer"):
        WalkTask(SHORT, seeds_per_candidate=k)


def test_box_start_and_config_round_trip():
    task = WalkTask({"trial_seconds": 0.3}, seeds_per_candidate=2)
    assert task.dim == 17 and task.bounds == (-1.0, 1.0)
    assert task.x0.dtype == np.float64
    # the default gait of the task's env version (NaoWalk-v0: default-v0)
    np.testing.assert_array_equal(task.x0, np.asarray(nao_walk_env.GAITS["default-v0"], np.float64))
    task.x0[0] = 5.0  # a copy each time
    assert task.x0[0] != 5.0
    assert task.action(task.x0).dtype == np.float32
    phys = task.physical(task.x0)
    assert list(phys) == task.param_names() and len(phys) == 17
    cfg = task.config()
    assert cfg["env_id"] == ENV_ID and cfg["seeds_per_candidate"] == 2 and cfg["dim"] == 17
    assert cfg["engine"] == "pybullet"  # resolved when the env kwargs do not name it
    again = WalkTask.from_config(json.loads(json.dumps(cfg)))
    assert again.config() == cfg and again.env_kwargs == task.env_kwargs
    # a recorded start point wins over the shipped default (which may change)
    moved = WalkTask(start=[0.25] * 17)
    assert WalkTask.from_config({**cfg, "x0": [0.25] * 17}).config()["x0"] == [0.25] * 17
    np.testing.assert_array_equal(moved.x0, np.full(17, 0.25))
    with pytest.raises(RunError, match="start point must be 17 finite numbers"):
        WalkTask(start=[0.0] * 16)
    assert task.default_options("paper-es") == {"init_threshold": 0.3}
    assert task.default_options("cma") == {}


def _episodes(env_kwargs, action, seeds):
    env = gym.make(ENV_ID, **env_kwargs)
    try:
        out = []
        for s in seeds:
            env.reset(seed=s)
            _, r, _, _, info = env.step(np.asarray(action, dtype=np.float32))
            out.append((float(r), dict(info)))
        return out
    finally:
        env.close()


def test_result_means_over_k_real_episodes_with_eq8_metrics():
    # non-default weights: the penalty must use the env's own c1 and c2
    kw = {"trial_seconds": 0.5, "c1": 2.0, "c2": 0.5}
    task = WalkTask(kw, seeds_per_candidate=3)
    seeds = task.train_seeds(0, 0)
    eps = _episodes(kw, nao_walk_env.DEFAULT_ACTION, seeds)
    rewards = [r for r, _ in eps]
    assert len(set(rewards)) == 3  # different reset seeds, different episodes
    for r, info in eps:
        m = task.metrics(r, info)
        assert set(m) == {"distance", "penalty"}
        assert m["distance"] == info["forward_distance_m"]
        assert m["penalty"] == -(info["reward_drift"] + info["reward_gyro"])
        want = 2.0 * abs(info["sideways_drift_m"]) + 0.5 * info["gyro_roll_integral_rad"]
        assert m["penalty"] == pytest.approx(want, rel=1e-12, abs=1e-15)
        assert m["penalty"] > 0.0
    res = task.result(eps)
    assert res.loss == -float(np.mean(rewards))  # the optimizers minimize
    assert res.metrics["distance"] == float(np.mean([i["forward_distance_m"] for _, i in eps]))
    pens = [-(i["reward_drift"] + i["reward_gyro"]) for _, i in eps]
    assert res.metrics["penalty"] == float(np.mean(pens))
    assert res.info["episodes"] == 3
    assert res.info["falls"] == sum(i["fell"] for _, i in eps)
    assert res.info["forward_distance_m"] == res.metrics["distance"]
    # one episode: the result is that episode
    one = task.result(eps[:1])
    assert one.loss == -rewards[0] and one.metrics == task.metrics(*eps[0])
    with pytest.raises(ValueError, match="at least one episode"):
        task.result([])
