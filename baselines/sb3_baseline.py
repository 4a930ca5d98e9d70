"""Stable-Baselines3 (and sb3-contrib ARS) on NaoWalk-v0, on the same budget and run folder.

SB3 drives its own loop (``learn()`` calls ``env.step()``), so this module is
a driver, not an ask/tell plugin. A wrapper turns each env step into one
*trial* of the run folder (the same ``trials.jsonl`` / ``holdout.jsonl`` /
``best.json`` / ``curve.png`` / ``summary.md`` as ``nao-walk optimize``,
built by the same :mod:`nao_walk_runs.runfolder` functions; what this driver
shares with :mod:`baselines.sb3_residual` is in :mod:`baselines.common`):

- the step's action is scored on K = ``seeds_per_candidate`` reset seeds
  (:func:`nao_walk_runs.task.train_seed` ``(run seed, trial, k)``, the same
  rule as the optimizers) and the agent receives the mean reward, so the
  budget counts episodes at any K;
- every ``holdout_every`` episodes and at the end, the deterministic policy
  is run on the held-out seeds (the same ones as every other entry of a
  comparison) and its weights are saved as ``policy.pt`` (a torch state
  dict, loadable with ``weights_only=True``; never a pickle).

With one-step episodes ``gamma`` is 0: PPO's advantage is ``r - V(s)``, and
SAC/TD3's critics fit the reward surface over the (nearly constant) start
observation.

    python -m baselines.sb3_baseline --algo sac --budget 600 --seed 0 --out runs/sac

No resume: SB3's own checkpoints hold pickles, which this project does not
write; a killed run keeps every finished trial in ``trials.jsonl``, and
starting it again from scratch reproduces the same trials.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.common import (
    POLICY,
    BudgetSpent,
    SB3Run,
    build_sb3_config,
    cli_inputs,
    cli_main,
    holdout_args,
    model_class,
    parse_cli,
    save_weights,
)
from nao_walk_runs.checks import check_env_kwargs
from nao_walk_runs.drivers import Driver
from nao_walk_runs.errors import RunError
from nao_walk_runs.evaluation import evaluate_policy
from nao_walk_runs.runfolder import RunFolder, best_record, trial_record
from nao_walk_runs.task import ENV_ID, WalkTask

#: Algorithms and the settings that make sense for one-step episodes on 2 cores.
ALGOS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 10, "gamma": 0.0},
    "sac": {"learning_starts": 64, "gamma": 0.0, "train_freq": 1},
    "td3": {"learning_starts": 64, "gamma": 0.0},
    "ars": {"n_delta": 8, "n_top": 4, "delta_std": 0.05, "learning_rate": 0.02},
}


def _model_class(algo: str) -> Any:
    """The SB3 class of one of :data:`ALGOS` (see :func:`baselines.common.model_class`)."""
    return model_class(algo, ALGOS, "SB3 baselines")


#: The one-step envs these runs train on (a trial per episode).
ENV_IDS = (ENV_ID, "nao_walk_env:NaoWalk-v1")


def _env_id(env_id: str) -> str:
    """The full id of one of :data:`ENV_IDS` (given full or short)."""
    for e in ENV_IDS:
        if env_id in (e, e.split(":")[-1]):
            return e
    raise ValueError(f"SB3 one-step runs train on {', '.join(ENV_IDS)}, not {env_id!r}")


def prepare_sb3_config(
    algo: str,
    budget: int,
    seed: int,
    env_kwargs: Mapping[str, Any] | None = None,
    algo_kwargs: Mapping[str, Any] | None = None,
    *,
    seeds_per_candidate: int = 1,
    holdout: int = 20,
    holdout_every: int | None = None,
    holdout_seed: int = 0,
    env_id: str = ENV_ID,
) -> dict[str, Any]:
    """Validate an SB3 run and return its ``config.json`` (nothing written).

    :param algo: one of :data:`ALGOS`.
    :param budget: training episodes.
    :param seed: run seed (SB3's seed and the training reset seeds).
    :param env_kwargs: NaoWalk-v0 keyword arguments.
    :param algo_kwargs: overrides of :data:`ALGOS` settings.
    :param seeds_per_candidate: K.
    :param holdout: held-out episodes per evaluation.
    :param holdout_every: evaluation period in episodes (None: at the end only).
    :param holdout_seed: held-out seed.
    :param env_id: one of :data:`ENV_IDS`.
    :raises ValueError: unknown algorithm or bad budget; ImportError without SB3.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(ALGOS)}")
    return build_sb3_config(
        ALGOS,
        algo,
        budget,
        seed,
        env_kwargs,
        algo_kwargs,
        model_cls=_model_class,
        env_id=_env_id(env_id),
        seeds_per_candidate=seeds_per_candidate,
        holdout=holdout,
        holdout_every=holdout_every,
        holdout_seed=holdout_seed,
    )


class TrialLogger(gym.Wrapper):
    """One step = one trial: the action on K seeded episodes, mean reward returned.

    :param env: the training env (``NaoWalk-v0``).
    :param run: the run's state (its config and trials).
    :param task: the run's task.
    """

    def __init__(self, env: Any, run: SB3Run, task: WalkTask) -> None:
        super().__init__(env)
        self.run, self.task = run, task
        self.run_seed = int(run.cfg["seed"])
        self.trials = int(run.cfg["budget"]) // task.seeds_per_candidate
        self.seeds: list[int] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        del seed
        self.seeds = self.task.train_seeds(self.run_seed, self.run.trials)
        return self.env.reset(seed=self.seeds[0], options=options)

    def step(self, action: np.ndarray):
        run, task = self.run, self.task
        if run.trials >= self.trials:
            raise BudgetSpent  # ARS ignores the callback's stop inside an iteration
        a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(a)
        eps = [{"k": 0, "reset_seed": self.seeds[0], "reward": float(reward), "info": info}]
        for j in range(1, task.seeds_per_candidate):
            self.env.reset(seed=self.seeds[j])
            _, r, _, _, inf = self.env.step(a)
            eps.append({"k": j, "reset_seed": self.seeds[j], "reward": float(r), "info": inf})
        res = task.result([(e["reward"], e["info"]) for e in eps])
        x = a.astype(np.float64)
        n = run.trials
        value = -res.loss  # the mean reward
        rec = trial_record(n, n, 0, x, task.physical(x), eps, value, res.metrics, value)
        run.log_trial(rec)
        return obs, float(value), terminated, truncated, info


def run_sb3_config(out: Path, cfg: Mapping[str, Any], progress: bool = True) -> dict[str, Any]:
    """Train as ``cfg`` (from :func:`prepare_sb3_config`) into the new run folder ``out``.

    :param out: the new run folder.
    :param cfg: the run's config.
    :param progress: show a progress bar (episodes) on stderr.
    :return: the ``best.json`` content.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)  # one core per run: comparisons run runs side by side
    model_cls = _model_class(cfg["algo"])
    task = WalkTask.from_config(cfg)
    k, budget = task.seeds_per_candidate, int(cfg["budget"])
    folder = RunFolder.create(Path(out), cfg)
    env = gym.make(cfg["env_id"], **cfg["env_kwargs"])

    def walk(eval_env: Any, seeds: list[int]) -> tuple[Any, dict[str, float], dict[str, Any]]:
        """The deterministic policy on the held-out seeds; the record names its first action."""
        first: list[np.ndarray] = []

        def act(obs: np.ndarray) -> np.ndarray:
            a = np.clip(model.predict(obs, deterministic=True)[0], -1.0, 1.0)
            if not first:
                first.append(np.asarray(a, dtype=np.float64))
            return a

        res = evaluate_policy(act, eval_env, seeds)
        return first[0], task.physical(first[0]), res

    run = SB3Run(
        cfg,
        episodes_per_trial=k,
        make_eval_env=lambda: gym.make(cfg["env_id"], **cfg["env_kwargs"]),
        walk=walk,
        save_policy=lambda: save_weights(model, folder.dir / POLICY),
        progress=progress,
        folder=folder,
    )
    settings = copy.deepcopy(dict(cfg["options"]))  # SB3 edits policy_kwargs in place
    logged = TrialLogger(env, run, task)
    model = model_cls(
        "MlpPolicy", logged, seed=int(cfg["seed"]), device="cpu", verbose=0, **settings
    )

    class _Budget(BaseCallback):
        """Stop at exactly the budget; held-out evaluations when due."""

        def _on_step(self) -> bool:
            run.evaluate(final=False)
            return run.trials < budget // k

    try:
        run.train(model, budget // k, callback=_Budget())
    finally:
        run.close(env)
    return _finish(run, task)


def _finish(run: SB3Run, task: WalkTask) -> dict[str, Any]:
    """Write ``best.json`` (the last held-out policy's first action, else the best trial's)."""
    cfg = run.cfg
    wall = time.time() - run.t0
    hold = run.last_holdout()
    if hold is not None:
        h = run.holdout[-1]
        best = best_record(cfg, h["normalized"], h["physical"], hold, run.best_trial, policy=POLICY)
    else:
        bt = run.best_trial
        x = np.asarray(bt["normalized"]) if bt else task.x0
        best = best_record(cfg, x, task.physical(x), None, bt)
    extra = {
        "trials": run.trials,
        "episodes": run.episodes,
        "seeds per candidate": task.seeds_per_candidate,
        "wall time in total (s)": round(wall, 1),
    }
    return run.finish(best, extra, wall)


def run_sb3(
    algo: str,
    budget: int,
    seed: int,
    out: Path,
    env_kwargs: dict[str, Any] | None = None,
    algo_kwargs: dict[str, Any] | None = None,
    progress: bool = False,
    **holdout: Any,
) -> dict[str, Any]:
    """Validate and train ``algo`` for ``budget`` episodes into ``out``; return ``best.json``.

    :param holdout: ``seeds_per_candidate``, ``holdout``, ``holdout_every``, ``holdout_seed``.
    """
    cfg = prepare_sb3_config(algo, budget, seed, env_kwargs, algo_kwargs, **holdout)
    check_env_kwargs(cfg["env_kwargs"], cfg["env_id"])  # bad kwargs fail before any file
    return run_sb3_config(Path(out), cfg, progress=progress)


def _driver_run(
    out: Path, cfg: Mapping[str, Any], *, progress: bool, resume: bool
) -> dict[str, Any]:
    """:func:`run_sb3_config` as a :class:`~nao_walk_runs.drivers.Driver` runs it (never resumed).

    :raises RunError: asked to resume (these runs start again from scratch).
    """
    if resume:
        raise RunError(f"{out}: SB3 runs on NaoWalk-v0 do not resume; start them again")
    return run_sb3_config(Path(out), cfg, progress=progress)


#: This driver, registered as ``sb3`` (setup.cfg's ``nao_walk_runs.drivers``).
DRIVER = Driver(
    kind="sb3",
    summary="SB3, sb3-contrib on one-step episodes",
    env_ids=ENV_IDS,
    names=lambda: tuple(ALGOS),
    prepare=prepare_sb3_config,
    run=_driver_run,
    resumes=lambda cfg: False,  # SB3's own checkpoints are pickles
)


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m baselines.sb3_baseline --algo sac --budget 600``."""
    desc = "SB3 on NaoWalk-v0 into a nao-walk run folder"
    args = parse_cli(argv, desc, ALGOS, "sac", 600, seeds_per_candidate=True)

    def run() -> dict[str, Any]:
        env_kwargs, opts = cli_inputs(args)
        return run_sb3(
            args.algo,
            args.budget,
            args.seed,
            Path(args.out),
            env_kwargs,
            opts,
            progress=not args.no_progress,
            seeds_per_candidate=args.seeds_per_candidate,
            **holdout_args(args),
        )

    return cli_main("sb3_baseline", run)


if __name__ == "__main__":
    raise SystemExit(main())
