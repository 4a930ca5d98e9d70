"""One source per setting: the keyword declarations, the envs' signatures, the docs and presets."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env
from nao_walk_env import config, keyword_docs
from nao_walk_env.config import (
    ENV_SPECS,
    PRESET_SPEC,
    RESIDUAL_SPECS,
    ControllerConfig,
    StrideReflexConfig,
    controller_keys,
    resolve_keywords,
    setting,
)
from nao_walk_env.controller import CPGController
from nao_walk_env.params import decode
from nao_walk_env.presets import CONDITIONS, PRESETS, preset_keywords


def _env_class(env_id: str) -> type:
    module, name = nao_walk_env._ENVS[env_id].split(":")
    return getattr(importlib.import_module(module), name)


ENV_IDS = tuple(nao_walk_env._ENVS)


# -- the agreement: signatures, specs, configuration and documented tables -----------


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_signature_equals_the_specs(env_id):
    from nao_walk_env.base_env import _overridden

    cls = _env_class(env_id)
    own = RESIDUAL_SPECS if env_id.startswith("NaoWalkResidual") else ()
    # an env of another robot declares the same keywords with its own defaults
    assert cls.keyword_specs == _overridden(own + ENV_SPECS, cls.spec_overrides)
    params = inspect.signature(cls).parameters
    expected = [(s.name, s.default) for s in (PRESET_SPEC, *cls.keyword_specs)]
    assert [(p.name, p.default) for p in params.values()] == expected
    # the controller's fields are among them, under their flat names
    keys = controller_keys()
    assert [s.name for s in ENV_SPECS if s.name in keys] == list(keys)
    assert [s.default for s in ENV_SPECS if s.name in keys] == list(
        ControllerConfig().keywords().values()
    )


def test_every_default_passes_its_own_check_unchanged():
    for s in (PRESET_SPEC, *RESIDUAL_SPECS, *ENV_SPECS):
        assert s.check(s.name, s.default) == s.default, s.name
    # the controller's defaults are the configuration's (written once)
    assert inspect.signature(CPGController).parameters["config"].default == ControllerConfig()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_committed_docstrings_equal_the_generated_tables(env_id):
    cls = _env_class(env_id)
    doc = sys.modules[cls.__module__].__doc__
    block = keyword_docs.keyword_docs(cls.keyword_specs)
    assert f"{keyword_docs.BEGIN}\n{block}\n{keyword_docs.END}" in doc
    # read back from the committed text: one row per keyword, in the signature's order
    rows = [line for line in doc.splitlines() if line.startswith("| ``")]
    names = [row.split("``")[1] for row in rows]
    assert names == list(inspect.signature(cls).parameters)
    # the drift issue 19 found: the reflex's info entries in every env's notes
    assert "``reflex_by_landing``" in doc and "``reflex_landing_range_rad``" in doc


def test_no_generated_block_is_stale_and_the_check_says_so(capsys):
    assert keyword_docs.stale() == []
    assert keyword_docs.main(["--check"]) == 0
    assert capsys.readouterr().out == ""


def test_a_docstring_without_one_block_is_refused():
    with pytest.raises(ValueError, match="not exactly one"):
        keyword_docs.with_block("no markers", "x", "m")
    text = f"a\n{keyword_docs.BEGIN}\nold\n{keyword_docs.END}\nb"
    assert keyword_docs.with_block(text, "new", "m") == (
        f"a\n{keyword_docs.BEGIN}\nnew\n{keyword_docs.END}\nb"
    )


# -- the configuration ---------------------------------------------------------------


def test_controller_config_is_frozen_normalized_and_round_trips_its_keywords():
    kw = {"heading_gain": 1, "reflex_threshold": 2, "reflex_landing_window": [-0.5, 1]}
    c = ControllerConfig.from_keywords(kw)
    assert c.heading_gain == 1.0 and type(c.heading_gain) is float
    assert c.reflex.landing_window == (-0.5, 1.0) and c.reflex.on
    assert c.reflex == StrideReflexConfig(threshold=2.0, landing_window=(-0.5, 1.0))
    assert not ControllerConfig().reflex.on
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.heading_gain = 2.0
    assert ControllerConfig.from_keywords(c.keywords()) == c
    assert list(c.keywords()) == list(controller_keys())


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"heading_gain": -1.0}, "heading_gain must be a non-negative number, got -1.0"),
        ({"ankle_gain": math.nan}, "ankle_gain must be a non-negative number"),
        ({"stance_profile": "square"}, r"stance_profile must be one of \('cosine', 'linear'\)"),
        ({"stride_update": 1}, "stride_update must be True or False, got 1"),
        ({"reflex_tau": 0.0}, "reflex_tau must be a positive number"),
        ({"reflex_stride": True}, "reflex_stride must be a non-negative number, got True"),
        ({"reflex_threshold": 1.0, "reflex_landing_window": (1.0, 0.5)}, "-pi <= low < high"),
        ({"reflex_landing_window": (0.4, 1.5)}, "it needs reflex_threshold > 0"),
    ],
)
def test_a_bad_controller_keyword_is_one_error_naming_it(kw, message):
    with pytest.raises(ValueError, match=message):
        ControllerConfig.from_keywords(kw)


def test_unknown_keywords_are_a_type_error_suggesting_the_close_ones():
    with pytest.raises(TypeError, match="'reflex_treshold'; did you mean 'reflex_threshold'"):
        ControllerConfig.from_keywords({"reflex_treshold": 1.0})
    with pytest.raises(TypeError, match="unexpected keyword argument 'trial_second'"):
        gym.make("NaoWalk-v1", trial_second=1.0)
    with pytest.raises(TypeError, match="did you mean 'residual_scale'"):
        gym.make("NaoWalkResidual-v1", residual_scal=0.5)
    with pytest.raises(TypeError, match="ControllerConfig"):
        CPGController(decode(nao_walk_env.DEFAULT_ACTION), 0.02, [0] * 22, [1] * 22, {})


@pytest.mark.parametrize("spec", [*RESIDUAL_SPECS, *ENV_SPECS], ids=lambda s: s.name)
def test_every_keyword_refuses_a_value_of_no_type_by_name(spec):
    with pytest.raises(ValueError, match=spec.name if spec.name != "engine" else "unknown engine"):
        resolve_keywords((*RESIDUAL_SPECS, *ENV_SPECS), None, {spec.name: object()})


def test_the_rules_between_keywords():
    specs = (*RESIDUAL_SPECS, *ENV_SPECS)
    with pytest.raises(ValueError, match="rough_fraction < 1"):
        resolve_keywords(specs, None, {"rough_fraction": 0.5})
    with pytest.raises(ValueError, match="residual_after_reflex needs the stride reflex"):
        resolve_keywords(specs, None, {"residual_after_reflex": True})
    # pushes come after the first second: a shorter trial has no time for them
    with pytest.raises(ValueError, match="push_count > 0 needs a trial longer than 1 s"):
        resolve_keywords(specs, "pushes", {"trial_seconds": 1.0})
    assert resolve_keywords(specs, None, {"push_count": 3, "trial_seconds": 0.5})["push_count"] == 3
    kw = resolve_keywords(specs, None, {"residual_after_reflex": True, "reflex_threshold": 1})
    assert kw["reflex_threshold"] == 1.0 and list(kw) == [s.name for s in specs]


# -- the env keeps what it resolved ---------------------------------------------------


def test_the_env_stores_each_keyword_once_and_records_them_resolved():
    env = gym.make("NaoWalk-v1", trial_seconds=1, reflex_threshold=2, terrain_seed=np.int64(3))
    u = env.unwrapped
    env.close()
    assert u.preset is None
    assert dict(u.keywords) == {
        **{s.name: s.default for s in ENV_SPECS},
        "trial_seconds": 1.0,
        "reflex_threshold": 2.0,
        "terrain_seed": 3,
        # None is the engine's own, recorded resolved (nao_walk_env.sim.ENGINE_DEFAULTS)
        "physics_substeps": 4,
        "friction": 1.0,
    }
    assert u.controller_config == ControllerConfig.from_keywords({"reflex_threshold": 2.0})
    assert u.trial_seconds == 1.0 and type(u.terrain_seed) is int
    for key in controller_keys():  # the controller's live in its configuration only
        assert not hasattr(u, key)
    with pytest.raises(TypeError):
        u.keywords["trial_seconds"] = 2.0  # read-only


# -- presets ---------------------------------------------------------------------------


def test_a_preset_gives_its_keywords_and_explicit_ones_override_them():
    env = gym.make("NaoWalk-v1", preset="rough", terrain_amplitude=0.02, trial_seconds=1.2)
    u = env.unwrapped
    assert u.preset == "rough"
    expect = {**PRESETS["rough"], "terrain_amplitude": 0.02, "trial_seconds": 1.2}
    for k, v in expect.items():
        assert u.keywords[k] == (tuple(v) if isinstance(v, list) else v), k
    # the same trial as with the keywords written out
    ref = gym.make("NaoWalk-v1", **expect)
    got = [e.reset(seed=5) for e in (env, ref)]
    steps = [e.step(nao_walk_env.DEFAULT_ACTION) for e in (env, ref)]
    env.close()
    ref.close()
    assert np.array_equal(got[0][0], got[1][0]) and got[0][1] == got[1][1]
    assert steps[0][1] == steps[1][1] and steps[0][4] == steps[1][4]
    assert steps[0][4]["physics"]["terrain_floor"] is not None


def test_an_unknown_preset_is_one_error_naming_the_known_ones():
    with pytest.raises(ValueError, match="unknown preset 'moon'; known: flat, robust, rough"):
        gym.make("NaoWalk-v1", preset="moon")
    with pytest.raises(ValueError, match="unknown preset 3"):
        preset_keywords(3)


def test_presets_are_written_once_and_handed_out_as_copies():
    kw = preset_keywords("robust")
    kw["randomize_friction"][0] = 0.0
    assert PRESETS["robust"]["randomize_friction"] == [0.6, 1.2]
    assert PRESETS["physics"].items() <= PRESETS["robust"].items()
    assert PRESETS["rough"] == {**PRESETS["robust"], **PRESETS["rough1"]}
    for name, (kw, _) in CONDITIONS.items():
        assert kw == PRESETS[name]
    # every preset is keywords the envs take
    for name in PRESETS:
        resolve_keywords(ENV_SPECS, name, {})
    # the run machinery takes the env package's presets and conditions
    from nao_walk_runs import conditions, task

    assert task.PRESETS is PRESETS and conditions.CONDITIONS is CONDITIONS
    assert task.resolve_env_kwargs("rough2") == PRESETS["rough2"]


# -- a new controller keyword: one field plus its implementation ------------------------


def _with_toe_gain() -> type:
    toe = setting(0.0, "rad/rad", "toe pitch per rad of tilt (*)", config.non_negative)
    return dataclasses.make_dataclass(
        "WithToeGain", [("toe_gain", float, toe)], bases=(ControllerConfig,), frozen=True
    )


def test_a_new_config_field_is_a_keyword_a_table_row_and_a_checked_env_keyword():
    sub = _with_toe_gain()
    assert controller_keys(sub) == (*controller_keys(), "toe_gain")
    specs = config.env_specs(sub)
    row = "| ``toe_gain`` | 0.0 | rad/rad | toe pitch per rad of tilt (*) |"
    assert row in keyword_docs.keyword_docs(specs)

    class ToeEnv(_env_class("NaoWalk-v1")):
        controller_config_class = sub

    assert inspect.signature(ToeEnv).parameters["toe_gain"].default == 0.0
    env = ToeEnv(toe_gain=0.5, trial_seconds=0.1)
    env.close()
    assert env.controller_config.toe_gain == 0.5 and env.keywords["toe_gain"] == 0.5
    with pytest.raises(ValueError, match="toe_gain must be a non-negative number"):
        ToeEnv(toe_gain=-1.0)


def test_a_field_added_to_the_config_reaches_controller_keys_without_other_edits():
    """In a fresh interpreter, the configuration class replaced by one with a new field
    before the envs and the run machinery are imported, as an edit of its source would."""
    code = """
import dataclasses, inspect, json
import nao_walk_env.config as config
config.ControllerConfig = dataclasses.make_dataclass(
    "ControllerConfig",
    [("toe_gain", float, config.setting(0.0, "rad/rad", "toe pitch (*)", config.non_negative))],
    bases=(config.ControllerConfig,), frozen=True)
from nao_walk_runs.conditions import CONTROLLER_KEYS
from nao_walk_env.nao_walk_v1 import NaoWalkV1Env
from nao_walk_env.keyword_docs import keyword_docs
print(json.dumps({
    "keys": sorted(CONTROLLER_KEYS),
    "signature": list(inspect.signature(NaoWalkV1Env).parameters),
    "table": keyword_docs(NaoWalkV1Env.keyword_specs),
}))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    got = json.loads(out.splitlines()[-1])
    assert "toe_gain" in got["keys"] and set(controller_keys()) < set(got["keys"])
    assert "toe_gain" in got["signature"]
    assert "| ``toe_gain`` | 0.0 | rad/rad | toe pitch (*) |" in got["table"]
