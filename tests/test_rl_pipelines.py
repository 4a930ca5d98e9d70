"""Both envs in the standard RL pipelines at default settings: Gymnasium vector
envs (sync and async), SB3's SubprocVecEnv (forkserver), RL Zoo with the shipped
hyperparameter files."""

from __future__ import annotations

import functools
import importlib.resources
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.vector import AutoresetMode

import nao_walk_env

SHORT = {"trial_seconds": 0.3}
# in spawned children the ids are not registered yet: the module prefix imports them
ONE_STEP = "nao_walk_env:NaoWalk-v0"
RESIDUAL = "nao_walk_env:NaoWalkResidual-v0"


def _hyperparams(algo: str):
    return importlib.resources.files("nao_walk_env") / "hyperparams" / f"{algo}.yml"


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_one_step_env(mode):
    # one-step episodes: SAME_STEP autoreset, or every other step is a dummy
    env = gym.make_vec(
        ONE_STEP,
        num_envs=2,
        vectorization_mode=mode,
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        **SHORT,
    )
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2, 32)
    actions = np.stack([nao_walk_env.DEFAULT_ACTION] * 2).astype(np.float32)
    for _ in range(2):
        obs, r, term, trunc, info = env.step(actions)
        assert term.all() and not trunc.any() and np.isfinite(r).all()
        # SAME_STEP: the trial's info is "final_info", the reset's is "info" itself
        assert info["final_info"]["sim_time_s"].shape == (2,)
        assert "physics" in info
    env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_residual_env(mode):
    env = gym.make_vec(RESIDUAL, num_envs=2, vectorization_mode=mode, trial_seconds=0.1)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2, 60)
    zero = np.zeros((2, 13), dtype=np.float32)
    for _ in range(5):  # the episode ends at the 5th cycle
        obs, r, term, trunc, info = env.step(zero)
    assert trunc.all() and not term.any()
    assert "trial_reward" in info and info["_trial_reward"].all()
    obs, r, term, trunc, info = env.step(zero)  # NEXT_STEP autoreset: a reset step
    assert np.array_equal(r, [0.0, 0.0])
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [ONE_STEP, RESIDUAL])
def test_sb3_subproc_vec_env_forkserver(env_id):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # build the env inside each worker: a PyBullet client does not survive a new process
    factory = functools.partial(gym.make, env_id, **SHORT)
    venv = SubprocVecEnv([factory, factory], start_method="forkserver")
    venv.seed(0)
    obs = venv.reset()
    n = venv.action_space.shape[0]
    for _ in range(2):
        obs, r, done, infos = venv.step(np.zeros((2, n), dtype=np.float32))
        assert np.isfinite(r).all() and len(infos) == 2
    venv.close()
    assert obs.shape[0] == 2


def test_hyperparameter_files_are_installed_in_rl_zoo_format():
    # every registered id of the kinds each algorithm trains (ARS: the residual env only)
    import gymnasium as gym

    ids = sorted(i for i in gym.registry if i.startswith("NaoWalk"))
    kinds = {"sac": ("NaoWalk-", "NaoWalkResidual-"), "ppo": ("NaoWalk-", "NaoWalkResidual-"),
             "ars": ("NaoWalkResidual-",)}  # fmt: skip
    for algo, prefixes in kinds.items():
        path = _hyperparams(algo)
        assert path.is_file(), path
        conf = yaml.safe_load(path.read_text())
        assert sorted(conf) == [i for i in ids if i.startswith(prefixes)], algo
        for env_id, hp in conf.items():
            assert "policy" in hp and "n_timesteps" in hp
            if env_id.startswith("NaoWalk-"):  # one step, one trial
                assert hp["gamma"] == 0.0
            elif algo != "ars":
                assert hp["gamma"] == 0.99


def _zoo(tmp_path, algo: str, env_id: str, n: int, env_kwargs: str):
    pytest.importorskip("rl_zoo3")
    cmd = [
        sys.executable, "-m", "rl_zoo3.train",
        "--algo", algo, "--env", env_id, "--gym-packages", "nao_walk_env",
        "--conf-file", str(_hyperparams(algo)), "-n", str(n),
        "--env-kwargs", env_kwargs, "--log-folder", str(tmp_path),
        "--eval-freq", "-1", "--save-freq", "-1", "--seed", "0",
        "--n-eval-envs", "1", "--verbose", "0",
    ]  # fmt: skip
    env = dict(os.environ, CUDA_VISIBLE_DEVICES="")
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    models = list((tmp_path / algo).glob(f"{env_id}_*/{env_id}.zip"))
    assert models, list(tmp_path.rglob("*"))


@pytest.mark.slow
def test_rl_zoo_trains_sac_on_the_residual_env(tmp_path):
    _zoo(tmp_path, "sac", "NaoWalkResidual-v0", 150, "trial_seconds:0.5")


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "ppo", "ars"])
def test_rl_zoo_trains_each_shipped_file_on_the_newest_residual_env(tmp_path, algo):
    """The shipped files train today's env, ``NaoWalkResidual-v1``, through rl_zoo3.train."""
    n = {"sac": 150, "ppo": 64, "ars": 50}[algo]
    _zoo(tmp_path, algo, "NaoWalkResidual-v1", n, "trial_seconds:0.5")


@pytest.mark.slow
def test_rl_zoo_trains_ppo_on_the_one_step_env(tmp_path):
    # n_envs 2 x n_steps 32 = one PPO update of 64 short trials
    _zoo(tmp_path, "ppo", "NaoWalk-v0", 64, "trial_seconds:0.2")
