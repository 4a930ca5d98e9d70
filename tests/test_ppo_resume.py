"""PPO runs of the per-cycle driver resume after a kill at any point, and extend to a larger
budget, bit for bit.

A run is killed (``os._exit``, no clean-up, as ``kill -9``) in a child process,
right after a given trial was logged or in the middle of an episode; ``--resume``
then finishes it, and its run folder must be the uninterrupted run's: the same
trials, held-out evaluations, policy and best record. Rollouts of 16 steps end
inside the 20-cycle episodes, so a checkpoint usually holds an open episode,
which the resumed run walks again with its recorded actions.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import REPO, cli_env, same_residual_run

pytest.importorskip("stable_baselines3")

from baselines.sb3_residual import (  # noqa: E402
    CHECKPOINT_PT,
    main,
    prepare_residual_config,
    read_checkpoint,
    resume_residual,
    run_residual_config,
)
from nao_walk_runs.atomic import RunError  # noqa: E402

ENV = {"trial_seconds": 0.4, "terrain": "rough", "terrain_amplitude": 0.01}
#: Rollouts of 16 steps (episodes: at most 20), 2 epochs of minibatches of 8.
OPTS = {"n_steps": 16, "batch_size": 8, "n_epochs": 2}
BUDGET, SEED, HOLDOUT, EVERY = 14, 5, 2, 6
FILES = ("trials.jsonl", "holdout.jsonl", "policy.json", "status.json")

#: Runs the driver in a child that dies (os._exit, no clean-up) right after trial K is
#: logged ("trial"), or right after env step K of the run ("step": inside an episode).
KILLER = """
import json, os, sys
from pathlib import Path
from baselines import common, episodes
from baselines.sb3_residual import run_residual_config
out, cfg, mode, k = Path(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3], int(sys.argv[4])
if mode == "trial":
    log = common.SB3Run.log_trial
    def log_trial(self, rec):
        log(self, rec)
        if self.trials == k:
            os._exit(9)
    common.SB3Run.log_trial = log_trial
else:
    step, n = episodes.EpisodeLogger.step, [0]
    def env_step(self, action):
        out = step(self, action)
        n[0] += 1
        if n[0] == k:
            os._exit(9)
        return out
    episodes.EpisodeLogger.step = env_step
run_residual_config(out, cfg, progress=False)
"""


#: Three envs side by side: rollouts of 3 x 6 steps.
OPTS3 = {"n_steps": 6, "batch_size": 6, "n_epochs": 2, "n_envs": 3}


def _cfg(budget: int = BUDGET, opts: dict = OPTS) -> dict:
    return prepare_residual_config(
        "ppo", budget, SEED, ENV, dict(opts), holdout=HOLDOUT, holdout_every=EVERY
    )


def _kill(out, cfg, mode: str, k: int) -> None:
    r = subprocess.run(
        [sys.executable, "-c", KILLER, str(out), json.dumps(cfg), mode, str(k)],
        capture_output=True, text=True, timeout=300, env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 9, r.stderr
    assert not (out / "status.json").exists()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run."""
    out = tmp_path_factory.mktemp("ppo") / "ref"
    run_residual_config(out, _cfg(), progress=False)
    return out


@pytest.fixture(scope="module")
def reference3(tmp_path_factory):
    """The uninterrupted run on three envs side by side."""
    out = tmp_path_factory.mktemp("ppo3") / "ref"
    run_residual_config(out, _cfg(opts=OPTS3), progress=False)
    return out


@pytest.mark.slow
@pytest.mark.parametrize(("mode", "k"), [("trial", 3), ("trial", 6), ("trial", 13),
                                         ("step", 16), ("step", 41), ("step", 90)])  # fmt: skip
def test_killed_ppo_run_resumes_to_the_uninterrupted_run(reference, tmp_path, mode, k):
    # trial 6: just before a held-out evaluation; trial 13: in the last rollout; steps 16,
    # 41, 90: at a rollout's end, and inside episodes between rollout boundaries
    out = tmp_path / "run"
    _kill(out, _cfg(), mode, k)
    ckpt = read_checkpoint(out, "ppo")
    assert ckpt is not None and ckpt["num_timesteps"] % OPTS["n_steps"] == 0
    resume_residual(out, progress=False)
    same_residual_run(reference, out, FILES)
    before = {n: (out / n).read_bytes() for n in FILES}
    resume_residual(out, progress=False)  # a complete run: nothing changes
    assert before == {n: (out / n).read_bytes() for n in FILES}


@pytest.mark.slow
def test_checkpoints_hold_open_episodes(tmp_path):
    """The kills above do test the walk-again path: rollouts end inside episodes."""
    out = tmp_path / "run"
    _kill(out, _cfg(), "step", 41)
    ckpt = read_checkpoint(out, "ppo")
    assert ckpt["num_timesteps"] == 32
    assert 0 < int(ckpt["episode_steps"][0]) < 20
    assert ckpt["episode_actions"].shape[:2] == (1, int(ckpt["episode_steps"][0]))


@pytest.mark.slow
def test_a_ppo_run_extended_to_a_larger_budget_is_the_longer_run(reference, tmp_path):
    out = tmp_path / "run"
    run_residual_config(out, _cfg(8), progress=False)
    with pytest.raises(RunError, match="can only grow"):
        resume_residual(out, progress=False, budget=7)
    assert main(["--resume", str(out), "--budget", str(BUDGET), "--no-progress"]) == 0
    same_residual_run(reference, out, FILES)


def test_foreign_and_corrupt_ppo_checkpoints_are_one_error(tmp_path, capsys):
    import torch

    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text(json.dumps(_cfg()))
    (out / "trials.jsonl").write_text("")
    for bad in (b"not a torch file", b""):
        (out / CHECKPOINT_PT).write_bytes(bad)
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        with pytest.raises(RunError, match="not a checkpoint of this driver"):
            resume_residual(out, progress=False)
        assert main(["--resume", str(out), "--no-progress"]) == 2
        assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lock"} == {
            k: v for k, v in before.items() if k != ".lock"
        }
    capsys.readouterr()
    torch.save({"weights": torch.zeros(3), "rng": torch.zeros(3)}, out / CHECKPOINT_PT)
    with pytest.raises(RunError, match="expected the entries"):
        read_checkpoint(out, "ppo")  # an ARS checkpoint is not PPO's
    assert read_checkpoint(tmp_path / "nowhere", "ppo") is None


@pytest.mark.slow
def test_three_envs_log_the_budget_each_episode_on_its_own_seed(reference3):
    trials = [json.loads(x) for x in (reference3 / "trials.jsonl").read_text().splitlines()]
    assert [t["trial"] for t in trials] == list(range(BUDGET))
    seeds = [t["episodes"][0]["reset_seed"] for t in trials]
    assert len(set(seeds)) == BUDGET  # numbered as they start: no seed twice
    assert json.loads((reference3 / "config.json").read_text())["n_envs"] == 3
    ckpt = read_checkpoint(reference3, "ppo")
    assert ckpt["episode_actions"].shape[0] == 3 and ckpt["started"] >= BUDGET


@pytest.mark.slow
@pytest.mark.parametrize(("mode", "k"), [("trial", 5), ("step", 40), ("step", 97)])
def test_a_killed_run_on_three_envs_resumes_to_the_uninterrupted_run(reference3, tmp_path, mode, k):
    out = tmp_path / "run"
    _kill(out, _cfg(opts=OPTS3), mode, k)
    resume_residual(out, progress=False)
    same_residual_run(reference3, out, FILES)


def test_n_envs_is_a_positive_count_and_ppos_only():
    for bad in (0, True, 2.5, "2"):
        with pytest.raises(ValueError, match="n_envs must be a positive integer"):
            _cfg(opts={**OPTS3, "n_envs": bad})
    with pytest.raises(ValueError, match="n_envs is an option of ppo only"):
        prepare_residual_config("ars", 4, SEED, ENV, {"n_envs": 2})
    assert "n_envs" not in _cfg(opts={**OPTS, "n_envs": 1})  # 1: the configs of before
