"""Stable-Baselines3 algorithms on NaoWalk-v0, on the same trial budget and run folder.

SB3 drives its own loop (``learn()`` calls ``env.step()``), so this module is
a driver, not an ask/tell plugin: a wrapper logs every trial (one episode =
one step) through :class:`nao_walk_runs.runfolder.RunWriter`, the same
``trials.jsonl`` / ``best.json`` / ``curve.png`` / ``summary.md`` as
``nao-walk optimize``, with reset seeds from the same ``trial_seed(run seed,
trial index)``, so a researcher compares like with like. Fitness is the env's
reward. With one-step episodes PPO's advantage is ``r - V(s)`` and SAC/TD3's
critics fit the reward surface over the (nearly constant) start observation.

    python -m baselines.sb3_baseline --algo sac --budget 600 --seed 0 --out runs/sac

No resume: SB3's own checkpoints hold pickles, which this project does not
write; a killed run keeps every finished trial in ``trials.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from nao_walk_runs.backends import trial_seed
from nao_walk_runs.runfolder import RunError, RunWriter, make_record, package_versions
from optimizers.base import TrialResult

ENV_ID = "nao_walk_env:NaoWalk-v0"
#: Algorithms and the settings that make sense for one-step episodes on 2 cores.
ALGOS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 10, "gamma": 0.0},
    "sac": {"learning_starts": 64, "gamma": 0.0, "train_freq": 1},
    "td3": {"learning_starts": 64, "gamma": 0.0},
}


class TrialLogger(gym.Wrapper):
    """Seeds every reset from the run seed and logs every trial to the run folder.

    :param env: a NaoWalk-v0 env.
    :param writer: the run folder writer.
    :param run_seed: seed of the run (reset seeds derive from it).
    :param budget: number of trials; ``learn()`` is sized to it.
    """

    def __init__(self, env: gym.Env, writer: RunWriter, run_seed: int, budget: int) -> None:
        super().__init__(env)
        self.writer, self.run_seed, self.budget = writer, int(run_seed), int(budget)
        self.trials = 0
        self.records: list[dict[str, Any]] = []
        self._seed = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._seed = trial_seed(self.run_seed, self.trials)
        return self.env.reset(seed=self._seed, options=options)

    def step(self, action: np.ndarray):
        obs, reward, terminated, truncated, info = self.env.step(action)
        a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
        rec = make_record(
            self.trials, self.trials, 0, self._seed, a, TrialResult(float(reward), info), reward
        )
        self.writer.log_trial(rec)
        self.records.append(rec)
        self.trials += 1
        return obs, reward, terminated, truncated, info


def run_sb3(
    algo: str,
    budget: int,
    seed: int,
    out: Path,
    env_kwargs: dict[str, Any] | None = None,
    algo_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train ``algo`` for ``budget`` trials, logging a run folder; return ``best.json``.

    :param algo: ``ppo``, ``sac`` or ``td3``.
    :param budget: number of trials (= env steps).
    :param seed: run seed (SB3's seed and the reset seeds).
    :param out: new run folder.
    :param env_kwargs: NaoWalk-v0 keyword arguments.
    :param algo_kwargs: overrides of :data:`ALGOS` settings.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(ALGOS)}")
    try:
        import stable_baselines3 as sb3
        import stable_baselines3.common.callbacks  # noqa: F401
    except ImportError as exc:  # optional part
        raise ImportError("SB3 baselines need: pip install 'nao-walk[sb3]'") from exc
    settings = {**ALGOS[algo], **(algo_kwargs or {})}
    env_kwargs = dict(env_kwargs or {})
    config = {
        "format": 1,
        "optimizer": f"sb3-{algo}",
        "options": settings,
        "budget": int(budget),
        "seed": int(seed),
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "backend": "serial",
        "workers": 1,
        "versions": {**package_versions(), "stable-baselines3": sb3.__version__},
        "argv": sys.argv,
    }
    env = gym.make(ENV_ID, **env_kwargs)
    writer = RunWriter.create(Path(out), config)
    logged = TrialLogger(env, writer, seed, budget)
    model_cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
    model = model_cls("MlpPolicy", logged, seed=int(seed), device="cpu", verbose=0, **settings)

    class _Budget(sb3.common.callbacks.BaseCallback):
        """Stop at exactly ``budget`` trials (PPO would finish its rollout otherwise)."""

        def _on_step(self) -> bool:
            return logged.trials < budget

    t0 = time.perf_counter()
    model.learn(total_timesteps=int(budget), callback=_Budget())
    wall = time.perf_counter() - t0
    env.close()
    records = logged.records
    rec = max(records, key=lambda r: r["fitness"])
    best = {
        "optimizer": config["optimizer"],
        "seed": config["seed"],
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        **{k: rec[k] for k in ("fitness", "trial", "generation", "reset_seed", "reward")},
        "normalized": rec["normalized"],
        "physical": rec["physical"],
        "info": rec["info"],
    }
    writer.write_best(best)
    falls = sum(bool(r["info"].get("fell")) for r in records)
    writer.write_reports(
        config,
        records,
        best,
        {"trials": len(records), "wall time (s)": round(wall, 1), "trials that fell": falls},
    )
    return best


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m baselines.sb3_baseline --algo sac --budget 600``."""
    ap = argparse.ArgumentParser(description="SB3 on NaoWalk-v0 into a nao-walk run folder")
    ap.add_argument("--algo", default="sac", help=f"one of {', '.join(ALGOS)}")
    ap.add_argument("--budget", type=int, default=600, help="number of trials (600)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env-kwargs", default="{}", help="env keyword arguments (JSON object)")
    ap.add_argument("--out", required=True, help="new run folder")
    args = ap.parse_args(argv)
    try:
        env_kwargs = json.loads(args.env_kwargs)
        if not isinstance(env_kwargs, dict):
            raise ValueError("--env-kwargs must be a JSON object")
        if args.budget < 1:
            raise ValueError("--budget must be >= 1")
        best = run_sb3(args.algo, args.budget, args.seed, Path(args.out), env_kwargs)
    except (ValueError, ImportError, RunError) as exc:  # JSONDecodeError is a ValueError
        print(f"sb3_baseline: {exc}", file=sys.stderr)
        return 2
    info = best["info"]
    print(
        f"best: trial {best['trial']}, reward {best['reward']:.3f}, "
        f"distance {info['forward_distance_m']:.3f} m, fell {info['fell']}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
