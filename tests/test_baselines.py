"""SB3 drivers write the same run folder as nao-walk optimize, on exactly the episode budget,
with held-out evaluations of the deterministic policy and its weights in policy.pt."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import error_lines, read_holdout, read_trials

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from baselines.sb3_baseline import _model_class, main  # noqa: E402
from nao_walk_runs.driver import prepare_config  # noqa: E402
from nao_walk_runs.task import holdout_seed, train_seed  # noqa: E402

ENV = {"trial_seconds": 0.2}
#: Tiny settings (the real defaults are in ALGOS); ARS evaluates 2 * n_delta = 4 per update.
TINY = {
    "ppo": {"n_steps": 4, "batch_size": 4, "n_epochs": 1},
    "sac": {"learning_starts": 4, "batch_size": 4},
    "ars": {"n_delta": 2, "n_top": 1},
}
BUDGET = 10  # not a multiple of PPO's rollout nor of ARS's update
#: config.json entries an SB3 run shares with an optimize run of the same settings.
SHARED = ("format", "budget", "seed", "env_id", "env_kwargs", "seeds_per_candidate", "dim",
          "bounds", "x0", "param_names", "holdout", "holdout_every", "holdout_seed")  # fmt: skip


@pytest.mark.parametrize("k", [1, 2])
@pytest.mark.parametrize("algo", ["ppo", "sac", "ars"])
def test_sb3_run_folder_on_budget(tmp_path, algo, k, capsys, monkeypatch):
    import gymnasium as gym
    import torch

    # where SB3's default logger would make its folder: the run must leave nothing there
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3-default-logger"))
    out = tmp_path / algo
    rc = main(
        ["--algo", algo, "--budget", str(BUDGET), "--seed", "3", "--seeds-per-candidate", str(k),
         "--holdout", "2", "--holdout-every", "4", "--options", json.dumps(TINY[algo]),
         "--env-kwargs", json.dumps(ENV), "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    assert "held-out: " in capsys.readouterr().out
    assert not (tmp_path / "sb3-default-logger").exists()
    recs = read_trials(out)
    # exactly the budget in episodes, even for PPO's rollouts and ARS's updates
    assert [r["trial"] for r in recs] == list(range(BUDGET // k))
    assert sum(len(r["episodes"]) for r in recs) == BUDGET
    for r in recs:
        assert [e["reset_seed"] for e in r["episodes"]] == [
            train_seed(3, r["trial"], j) for j in range(k)
        ]
        assert r["value"] == float(np.mean([e["reward"] for e in r["episodes"]]))
        assert r["fitness"] == r["value"] and set(r["metrics"]) == {"distance", "penalty"}
    status = json.loads((out / "status.json").read_text())
    assert status["complete"] and status["episodes"] == BUDGET and status["budget"] == BUDGET
    hold = read_holdout(out)
    assert [h["due"] for h in hold] == [4, 8, "final"]
    assert [h["at_episodes"] for h in hold] == [4, 8, BUDGET]
    for h in hold:
        assert [e["reset_seed"] for e in h["per_episode"]] == [holdout_seed(0, j) for j in (0, 1)]
        assert h["policy"] == "policy.pt"
    best = json.loads((out / "best.json").read_text())
    assert best["normalized"] == hold[-1]["normalized"] and best["policy"] == "policy.pt"
    assert best["holdout"]["at_episodes"] == BUDGET
    # policy.pt: a plain state dict of the final policy (no pickle)
    cfg = json.loads((out / "config.json").read_text())
    state = torch.load(out / "policy.pt", weights_only=True)
    env = gym.make(cfg["env_id"], **cfg["env_kwargs"])
    try:
        model = _model_class(algo)("MlpPolicy", env, seed=0, device="cpu", **cfg["options"])
        model.policy.load_state_dict(state)
        obs, _ = env.reset(seed=holdout_seed(0, 0))
        a = np.clip(model.predict(obs, deterministic=True)[0], -1.0, 1.0)
    finally:
        env.close()
    # the loaded policy acts as the one evaluated last
    assert [float(v) for v in np.asarray(a, dtype=np.float64)] == hold[-1]["normalized"]
    # config.json from the shared builder: an optimize run's keys plus the algorithm
    ref = prepare_config("random", None, BUDGET, 3, ENV, seeds_per_candidate=k, holdout=2,
                         holdout_every=4)  # fmt: skip
    assert set(cfg) == set(ref) | {"algo"}
    for key in SHARED:
        assert cfg[key] == ref[key], key
    assert cfg["optimizer"] == f"sb3-{algo}" and cfg["algo"] == algo
    assert all(cfg["options"][o] == v for o, v in TINY[algo].items())
    assert cfg["versions"]["stable-baselines3"] and cfg["versions"]["torch"]
    summary = (out / "summary.md").read_text()
    assert summary.count("training episodes that fell") == 1
    assert summary.splitlines()[2].startswith("**Result (held-out, 2 reset seeds")
    assert (out / "curve.png").read_bytes()[:4] == b"\x89PNG"


def test_sb3_bad_input_exit_2_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "x"
    argvs = [
        ["--algo", "dqn", "--budget", "5"],
        ["--algo", "sac", "--env-kwargs", "{bad"],
        ["--algo", "sac", "--env-kwargs", '{"terrain": "lava"}'],
        ["--algo", "sac", "--env-kwargs", '{"preset": "lava"}'],
        ["--algo", "sac", "--options", '{"nope": 1}'],
        ["--algo", "sac", "--options", "{bad"],
        ["--algo", "sac", "--budget", "1", "--seeds-per-candidate", "2"],
        ["--algo", "sac", "--holdout", "-1"],
    ]
    for argv in argvs:
        assert main([*argv, "--out", str(out), "--no-progress"]) == 2, argv
        err = error_lines(capsys.readouterr().err)
        assert len(err) == 1 and err[0].startswith("sb3_baseline: "), (argv, err)
        assert not out.exists(), argv
    assert list(tmp_path.iterdir()) == []
