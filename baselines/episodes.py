"""The per-cycle driver's training episodes (:mod:`baselines.sb3_residual`): which reset seed
each one gets, where the budget stops them, and how each finished one becomes a trial.

With one env (every algorithm's default), episode ``n`` is the ``n``-th trial and
gets the training seed of ``n`` (or, with ARS's ``paired_seeds``, its antithetic
twin's). PPO may step ``n_envs`` envs side by side (one batched policy call for
all of them, SB3's ``DummyVecEnv``): the episodes are then numbered in the order
they start (:class:`Starts`), each env's open episode keeps its number, and
trials are logged in the order the episodes end, each naming its reset seed.
The budget counts trials: the env that logs the last one stops training on its
next reset, and the episodes still open in the other envs are dropped.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.common import BudgetSpent, SB3Run
from nao_walk_runs.policies import episode_info, make_env, observation
from nao_walk_runs.runfolder import trial_record
from nao_walk_runs.task import WalkTask, train_seed


class Starts:
    """The number the next episode started by any of the envs gets (``n_envs`` > 1)."""

    def __init__(self) -> None:
        self.next = 0

    def take(self) -> int:
        """The next episode's number."""
        n, self.next = self.next, self.next + 1
        return n


class EpisodeLogger(gym.Wrapper):
    """Seeds each reset from the run seed; logs each finished episode as a trial.

    :param env: the training env (:func:`nao_walk_runs.policies.make_env`).
    :param run: the run's state (its config, trials and held-out evaluations).
    :param task: the run's task.
    :param base: the base gait (normalized), which each trial record names.
    :param starts: the episode numbers shared by the envs stepped side by side, or None
        for one env (episode number = trials so far: ARS may reset twice per episode).
    """

    def __init__(
        self, env: Any, run: SB3Run, task: WalkTask, base: list[float], starts: Starts | None = None
    ) -> None:
        super().__init__(env)
        self.run, self.task, self.base, self.starts = run, task, base, starts
        self.phys = task.physical(base)
        cfg = run.cfg
        self.run_seed, self.budget = int(cfg["seed"]), int(cfg["budget"])
        self.n_pair = int(cfg["options"].get("n_delta", 8)) if cfg.get("paired_seeds") else 0
        self.reset_seed = 0
        #: The open episode's number and its actions so far (PPO's checkpoint walks them
        #: again); only PPO's are kept, the other algorithms' steps skip the copy.
        self.index = 0
        self.actions: list[np.ndarray] = []
        self.record = cfg.get("algo") == "ppo"

    def seed_index(self, trial: int) -> int:
        """Which training seed episode ``trial`` gets: its own, or with ``paired_seeds``
        its antithetic twin's. ARS evaluates ``w + delta_i`` (i < n) then ``w - delta_i``,
        one episode each, so episodes ``i`` and ``i + n`` of each block of ``2 n``
        share a floor and the update compares the pair on the same terrain."""
        if not self.n_pair:
            return trial
        block, j = divmod(trial, 2 * self.n_pair)
        return block * self.n_pair + j % self.n_pair

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        del seed
        if self.run.trials >= self.budget:
            raise BudgetSpent  # the episode after the budget is never started
        self.index = self.run.trials if self.starts is None else self.starts.take()
        self.reset_seed = train_seed(self.run_seed, self.seed_index(self.index), 0)
        self.actions = []
        return self.env.reset(seed=self.reset_seed, options=options)

    def step(self, action: np.ndarray):
        if self.record:
            self.actions.append(np.array(action, copy=True))
        obs, reward, term, trunc, info = self.env.step(action)
        if term or trunc:
            r, inf = float(info["trial_reward"]), episode_info(info)
            res = self.task.result([(r, inf)])
            n = self.run.trials
            eps = [{"k": 0, "reset_seed": self.reset_seed, "reward": r, "info": inf}]
            value = -res.loss  # the trial's reward
            rec = trial_record(n, n, 0, self.base, self.phys, eps, value, res.metrics, value)
            self.run.log_trial(rec)
            self.run.evaluate(final=False)
        return obs, reward, term, trunc, info


def n_envs(cfg: Mapping[str, Any]) -> int:
    """The envs a run steps side by side (``n_envs`` in its config; 1 if absent)."""
    return int(cfg.get("n_envs", 1))


def training_env(
    cfg: Mapping[str, Any], run: SB3Run, task: WalkTask, base: list[float]
) -> tuple[Any, list[EpisodeLogger]]:
    """The env the model trains on, and its episode loggers (one per env).

    One env is given to SB3 as it is (SB3 wraps it in ``Monitor`` and
    ``DummyVecEnv``); several are wrapped so here, in order, sharing one :class:`Starts`.
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    n = n_envs(cfg)
    starts = Starts() if n > 1 else None
    loggers = [
        EpisodeLogger(
            make_env(cfg["env_id"], cfg["env_kwargs"], observation(cfg)), run, task, base, starts
        )
        for _ in range(n)
    ]
    if n == 1:
        return loggers[0], loggers
    return DummyVecEnv([lambda lg=lg: Monitor(lg) for lg in loggers]), loggers
