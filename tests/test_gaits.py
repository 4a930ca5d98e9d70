"""The shipped gaits: each is the final recommendation of one ``nao-walk optimize`` run
(its records copied from ``docs/results/gaits-v1/<name>/seed<S>/``, its ``best.json``
there and the rest in ``<name>/records.tar.gz``, and for the ``-v0``
gaits from ``docs/results/<name>/``, to ``tests/data/gaits/<name>/``), and the names work
wherever a gait is taken, per env version."""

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
    # where the run kept its start, its recommendation beside it (chosen on the validation set)
    rec = best["recommendation"] if best.get("kept_start") else best
    assert status["complete"] and rec["holdout"]["final"]
    assert cfg["optimizer"] in default_registry().names()
    assert cfg["argv"][1] == "optimize"  # found by nao-walk optimize, no other search loop
    # the shipped parameters are the run's recommendation, as the env gets them (float32)
    assert list(GAIT_PARAMS[name]) == list(PARAM_NAMES)
    np.testing.assert_array_equal(
        np.float32(GAITS[name]), np.float32(rec["normalized"]), err_msg=name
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


def test_a_plain_name_means_the_gait_shipped_for_the_env_version():
    """On ``-v0`` envs ``default`` is ``default-v0`` (what was recorded there walks as it did)."""
    from nao_walk_env.gaits import GAIT_NAMES, env_version, gait_name
    from nao_walk_runs.cli.common import load_gait
    from nao_walk_runs.task import WalkTask

    assert env_version("NaoWalk-v0") == 0 and env_version("nao_walk_env:NaoWalkResidual-v1") == 1
    assert env_version(None) == 1
    with pytest.raises(ValueError, match="version suffix"):
        env_version("NaoWalk")
    for name in GAIT_NAMES:
        assert gait_name(name, 0) == f"{name}-v0" and gait_name(name, 1) == name
        assert gait_name(f"{name}-v0", 1) == f"{name}-v0"
        np.testing.assert_array_equal(resolve_gait(name, 0), GAITS[f"{name}-v0"])
        assert load_gait(name, "nao_walk_env:NaoWalk-v0")["normalized"] == [
            float(v) for v in GAITS[f"{name}-v0"]
        ]
        assert load_gait(name)["env_id"] == "nao_walk_env:NaoWalk-v1"
        assert load_gait(f"{name}-v0")["env_id"] == "nao_walk_env:NaoWalk-v0"
    assert GAIT_ENV_KWARGS["rough-ext"] == GAIT_ENV_KWARGS["rough-ext-v0"]
    for env_id, name in (("NaoWalk-v0", "default-v0"), ("NaoWalk-v1", "default")):
        np.testing.assert_array_equal(WalkTask(env_id=f"nao_walk_env:{env_id}").x0, GAITS[name])
    for env_id, name in (("NaoWalkResidual-v0", "default-v0"), ("NaoWalkResidual-v1", "default")):
        env = gym.make(env_id)
        try:
            assert np.array_equal(env.unwrapped.base_gait, GAITS[name])
        finally:
            env.close()


def test_the_shipped_gaits_are_the_gait_search_reports():
    """``nao_walk_env.GAITS`` holds what ``experiments/gait_search.py report`` chose."""
    from nao_walk_env.gaits import GAIT_NAMES

    report = Path(__file__).resolve().parents[1] / "docs" / "results" / "gaits-v1" / "gaits.json"
    chosen = json.loads(report.read_text())
    assert set(chosen) == set(GAIT_NAMES)
    for name, entry in chosen.items():
        assert [float(v) for v in GAITS[name]] == entry["normalized"], name
        # the same values (a start kept is shipped as its -v0 entry's values)
        np.testing.assert_allclose(
            from_dict(GAIT_PARAMS[name]), from_dict(entry["params"]), rtol=1e-6, err_msg=name
        )
        assert GAIT_ENV_KWARGS.get(name, {}) == entry["env_kwargs"], name
