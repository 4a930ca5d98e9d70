"""The shipped gaits: each is the final recommendation of one ``nao-walk optimize`` run
(its records copied from ``docs/results/<name>/`` to ``tests/data/gaits/<name>/``), and the
names work wherever a gait is taken."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env
from nao_walk_env.gaits import GAIT_ENV_KWARGS, GAIT_PARAMS, GAITS, resolve_gait
from nao_walk_env.params import PARAM_NAMES, decode, from_dict
from nao_walk_runs.conditions import controller_kwargs
from optimizers.registry import default_registry

RESULTS = Path(__file__).resolve().parent / "data" / "gaits"


def test_default_is_the_default_action():
    """The ``default`` gait is what the envs take when given none, and its action decodes back."""
    assert {"default", "fast", "rough"} <= set(GAITS)
    assert np.array_equal(GAITS["default"], nao_walk_env.DEFAULT_ACTION)
    # the normalized action carries the physical values (to its float32 precision)
    np.testing.assert_allclose(
        decode(nao_walk_env.DEFAULT_ACTION), from_dict(GAIT_PARAMS["default"]), rtol=1e-6
    )
    env = gym.make("NaoWalkResidual-v1")
    try:
        assert np.array_equal(env.unwrapped.base_gait, GAITS["default"])
    finally:
        env.close()


@pytest.mark.parametrize("name", sorted(GAITS))
def test_each_gait_is_its_runs_recommendation(name):
    folder = RESULTS / name
    best = json.loads((folder / "best.json").read_text())
    cfg = json.loads((folder / "config.json").read_text())
    status = json.loads((folder / "status.json").read_text())
    assert status["complete"] and best["holdout"]["final"]
    assert cfg["optimizer"] in default_registry().names()
    assert cfg["argv"][1] == "optimize"  # found by nao-walk optimize, no other search loop
    # the shipped parameters are the run's recommendation, as the env gets them (float32)
    assert list(GAIT_PARAMS[name]) == list(PARAM_NAMES)
    np.testing.assert_array_equal(
        np.float32(GAITS[name]), np.float32(best["normalized"]), err_msg=name
    )
    # a gait found with a controller extension keeps it
    assert GAIT_ENV_KWARGS.get(name, {}) == controller_kwargs(cfg["env_kwargs"])


@pytest.mark.parametrize("name", sorted(GAITS))
def test_names_resolve_everywhere(name):
    from nao_walk_runs.cli.common import load_gait as _load_best

    assert np.array_equal(resolve_gait(name), GAITS[name])
    best = _load_best(name)
    assert best["normalized"] == [float(v) for v in GAITS[name]]
    assert best["env_kwargs"] == GAIT_ENV_KWARGS.get(name, {})
    assert np.all(np.abs(GAITS[name]) <= 1.0)


@pytest.mark.parametrize("name", sorted(GAITS))
def test_each_search_start_is_shipped(name):
    """``--x0 docs/results/<name>/start.json`` gives the run's recorded start."""
    from nao_walk_runs.cli.common import load_gait as _load_best

    cfg = json.loads((RESULTS / name / "config.json").read_text())
    assert _load_best(str(RESULTS / name / "start.json"))["normalized"] == cfg["x0"]
