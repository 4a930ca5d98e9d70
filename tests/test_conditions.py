"""``nao-walk card``: a gait under the test conditions, on held-out seeds."""

from __future__ import annotations

import json

import pytest

import nao_walk_env
from nao_walk_runs.cli import main
from nao_walk_runs.conditions import CONDITIONS, check_conditions, gait_card
from nao_walk_runs.evaluation import evaluate_action, holdout_seeds, named_seeds


def test_unknown_condition_is_refused():
    with pytest.raises(ValueError, match="unknown condition 'moon'; known: flat"):
        check_conditions(["flat", "moon"])
    with pytest.raises(ValueError, match="no condition"):
        check_conditions([])


def test_card_lays_each_condition_over_the_gaits_own_kwargs():
    x = nao_walk_env.DEFAULT_ACTION
    card = gait_card(
        x, {"stance_profile": "linear"}, ["rough1"], episodes=1, seed=5, backend="serial"
    )
    kw = card["rough1"]["env_kwargs"]
    assert kw == {"stance_profile": "linear", **CONDITIONS["rough1"][0]}
    # the same figures as a plain held-out evaluation under those kwargs
    ref = evaluate_action(x, kw, holdout_seeds(5, 1), backend_name="serial")
    assert card["rough1"]["per_episode"] == ref["per_episode"]


def test_card_pools_its_sets_and_keeps_each_sets_figures():
    x = nao_walk_env.DEFAULT_ACTION
    card = gait_card(x, {}, ["flat"], episodes=1, sets=[5, "claim1"], backend="serial")
    row = card["flat"]
    assert list(row["sets"]) == ["seed 5", "claim1"] and row["episodes"] == 2
    # each set's figures are those of its own held-out evaluation
    for label, seeds in (("seed 5", holdout_seeds(5, 1)), ("claim1", named_seeds("claim1", 1))):
        ref = evaluate_action(x, {}, seeds, backend_name="serial")
        assert row["sets"][label]["distance_mean_m"] == ref["distance_mean_m"]
        assert row["sets"][label]["no_fall"] == 1 - ref["falls"]
    dist = [e["forward_distance_m"] for e in row["per_episode"]]
    assert row["distance_mean_m"] == pytest.approx(sum(dist) / 2)
    assert "target" not in row  # no targets given


def test_card_cli_keeps_only_the_controller_of_a_runs_best(tmp_path, capsys):
    best = tmp_path / "best.json"
    best.write_text(
        json.dumps(
            {
                "normalized": [float(v) for v in nao_walk_env.DEFAULT_ACTION],
                # a training distribution (pushes) and a controller extension
                "env_kwargs": {"push_count": 3, "push_impulse": 0.5, "heading_gain": 0.5},
            }
        )
    )
    out_json, out_md = tmp_path / "card.json", tmp_path / "card.md"
    argv = ["card", str(best), "default", "--conditions", "flat", "--episodes", "1"]
    argv += ["--backend", "serial", "--json", str(out_json), "--md", str(out_md)]
    assert main(argv) == 0
    data = json.loads(out_json.read_text())
    assert data["gaits"][str(best)]["env_kwargs"] == {"heading_gain": 0.5}
    assert data["gaits"]["default"]["env_kwargs"] == {}
    assert data["gaits"][str(best)]["card"]["flat"]["env_kwargs"] == {"heading_gain": 0.5}
    md = out_md.read_text()
    assert "### default" in md and "| flat: flat floor" in md
    assert "/1 |" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["card", "default", "--conditions", "moon"], "unknown condition 'moon'"),
        (["card", "nope.json"], "nope.json: no such file"),
        (["card", "default", "--episodes", "0"], "--episodes must be >= 1"),
    ],
)
def test_card_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, msg):
    out = tmp_path / "card.json"
    assert main([*argv, "--json", str(out)]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()


def test_every_condition_makes_a_valid_env():
    import gymnasium as gym

    for kw, _ in CONDITIONS.values():
        env = gym.make("NaoWalk-v0", **kw)
        obs, _ = env.reset(seed=1)
        assert env.observation_space.contains(obs)
        env.close()


def test_report_exports_a_single_run_with_its_trial_log(tmp_path, capsys):
    import gzip

    from conftest import SHORT

    run = tmp_path / "run"
    argv = ["optimize", "--optimizer", "random", "--budget", "4", "--backend", "serial"]
    argv += ["--holdout", "2", "--env-kwargs", json.dumps(SHORT), "--out", str(run)]
    assert main([*argv, "--no-progress"]) == 0
    dest = tmp_path / "gait"
    assert main(["report", str(run), "--export", str(dest)]) == 0
    names = sorted(p.name for p in dest.iterdir())
    assert names == sorted(
        ["config.json", "status.json", "holdout.jsonl", "best.json", "summary.md", "curve.png",
         "trials.jsonl.gz"]
    )  # fmt: skip
    assert (
        gzip.decompress((dest / "trials.jsonl.gz").read_bytes())
        == (run / "trials.jsonl").read_bytes()
    )
    # the export is a gait file for evaluate/card
    assert main(["evaluate", str(dest), "--episodes", "1", "--backend", "serial"]) == 0
    capsys.readouterr()
    # a run folder without --export, and an unfinished run, are refused
    assert main(["report", str(run)]) == 2
    (run / "status.json").write_text(json.dumps({"complete": False}))
    assert main(["report", str(run), "--export", str(tmp_path / "x")]) == 2
    assert "not complete" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_controller_keys_are_every_controller_keyword_of_the_env() -> None:
    """CONTROLLER_KEYS: the keywords the env builds the controller's configuration from."""
    import inspect

    import gymnasium as gym

    from nao_walk_env.base_env import NaoWalkBase
    from nao_walk_env.config import ControllerConfig
    from nao_walk_env.controller import CPGController
    from nao_walk_runs.conditions import CONTROLLER_KEYS

    assert CONTROLLER_KEYS == set(ControllerConfig().keywords())
    assert CONTROLLER_KEYS <= set(inspect.signature(NaoWalkBase).parameters)
    assert "config" in inspect.signature(CPGController).parameters
    # each of them reaches the controller the env builds
    kw = {
        "stance_profile": "linear",
        "heading_gain": 0.5,
        "ankle_gain": 0.25,
        "reflex_threshold": 1.5,
        "reflex_stride": 0.02,
        "reflex_tau": 0.5,
        "reflex_landing_window": (0.4, 1.4),
        "reflex_landing_after": 0.5,
        "stride_update": False,
        "touch_feedback": False,
        "target_lookahead": 0.5,
    }
    assert set(kw) == CONTROLLER_KEYS
    env = gym.make("NaoWalk-v1", trial_seconds=0.1, **kw)
    env.reset(seed=0)
    env.step(env.action_space.sample() * 0)
    ctrl = env.unwrapped.trial.ctrl
    env.close()
    assert ctrl.config.keywords() == kw and ctrl.lookahead == 0.5
    assert ctrl.config == ControllerConfig.from_keywords(kw)


def test_card_judges_on_the_runs_env_or_env_id(tmp_path):
    import gymnasium as gym

    from nao_walk_runs.task import named_seed

    x = [float(v) for v in nao_walk_env.DEFAULT_ACTION]
    best = tmp_path / "best.json"
    best.write_text(json.dumps({"normalized": x, "env_kwargs": {}, "env_id": "NaoWalk-v1"}))
    out = tmp_path / "card.json"
    argv = ["card", str(best), "default", "--conditions", "flat", "--episodes", "1"]
    assert main([*argv, "--sets", "validation", "--backend", "serial", "--json", str(out)]) == 0
    gaits = json.loads(out.read_text())["gaits"]
    assert gaits[str(best)]["env_id"] == "nao_walk_env:NaoWalk-v1"
    assert gaits["default"]["env_id"] == "nao_walk_env:NaoWalk-v1"  # a name: where it was searched
    env = gym.make("nao_walk_env:NaoWalk-v1")
    env.reset(seed=named_seed("validation", 0))
    d = env.step(nao_walk_env.DEFAULT_ACTION)[4]["forward_distance_m"]
    env.close()
    got = gaits[str(best)]["card"]["flat"]["sets"]["validation"]
    assert got["distance_mean_m"] == d
    assert main([*argv[:2], "--env-id", "NaoWalk-v7", "--episodes", "1"]) == 2
