"""Stable-Baselines3 (and sb3-contrib ARS) on NaoWalk-v0, on the same budget and run folder.

SB3 drives its own loop (``learn()`` calls ``env.step()``), so this module is
a driver, not an ask/tell plugin. A wrapper turns each env step into one
*trial* of the run folder (the same ``trials.jsonl`` / ``holdout.jsonl`` /
``best.json`` / ``curve.png`` / ``summary.md`` as ``nao-walk optimize``,
built by the same :mod:`nao_walk_runs.runfolder` functions):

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

import argparse
import copy
import json
import os
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_runs.atomic import RunError, share_mode
from nao_walk_runs.driver import check_env_kwargs, check_holdout
from nao_walk_runs.evaluation import evaluate_policy, holdout_seeds
from nao_walk_runs.runfolder import (
    PARTIAL,
    RunFolder,
    best_record,
    build_config,
    holdout_due,
    trial_record,
)
from nao_walk_runs.task import ENV_ID, WalkTask

#: Algorithms and the settings that make sense for one-step episodes on 2 cores.
ALGOS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 10, "gamma": 0.0},
    "sac": {"learning_starts": 64, "gamma": 0.0, "train_freq": 1},
    "td3": {"learning_starts": 64, "gamma": 0.0},
    "ars": {"n_delta": 8, "n_top": 4, "delta_std": 0.05, "learning_rate": 0.02},
}
POLICY = "policy.pt"


class _BudgetSpent(Exception):
    """An algorithm asked for a step past the budget."""


def _model_class(algo: str) -> Any:
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:  # optional part
        raise ImportError("SB3 baselines need: pip install 'nao-walk[sb3]'") from exc
    if algo == "ars":
        try:
            from sb3_contrib import ARS
        except ImportError as exc:
            raise ImportError("ARS needs sb3-contrib: pip install 'nao-walk[sb3]'") from exc
        return ARS
    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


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
    :raises ValueError: unknown algorithm or bad budget; ImportError without SB3.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(ALGOS)}")
    if algo_kwargs is not None and not isinstance(algo_kwargs, Mapping):
        raise ValueError("algorithm options must be a JSON object")
    from baselines.sb3_residual import check_options

    check_options(_model_class(algo), algo_kwargs or {})
    check_holdout(holdout, holdout_every)
    task = WalkTask(dict(env_kwargs or {}), ENV_ID, seeds_per_candidate)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < seeds_per_candidate:
        raise ValueError(f"budget must be an integer >= {seeds_per_candidate}, got {budget!r}")
    return build_config(
        f"sb3-{algo}",
        {**ALGOS[algo], **dict(algo_kwargs or {})},
        budget,
        seed,
        task.config(),
        holdout=holdout,
        holdout_every=holdout_every,
        holdout_seed=holdout_seed,
        extra_versions=("stable-baselines3", "sb3-contrib", "torch"),
        algo=algo,
    )


def _save_policy(model: Any, path: Path) -> None:
    import torch

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        torch.save(model.policy.state_dict(), tmp)
        share_mode(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def run_sb3_config(out: Path, cfg: Mapping[str, Any], progress: bool = True) -> dict[str, Any]:
    """Train as ``cfg`` (from :func:`prepare_sb3_config`) into the new run folder ``out``.

    :return: the ``best.json`` content.
    """
    import gymnasium as gym
    import torch

    torch.set_num_threads(1)  # one core per run: comparisons run runs side by side
    algo = cfg["algo"]
    model_cls = _model_class(algo)
    task = WalkTask.from_config(cfg)
    k, seed, budget = task.seeds_per_candidate, int(cfg["seed"]), int(cfg["budget"])
    folder = RunFolder.create(Path(out), cfg)
    t0 = time.time()
    env = gym.make(cfg["env_id"], **cfg["env_kwargs"])
    eval_env = None
    records: list[dict[str, Any]] = []
    holdout: list[dict[str, Any]] = []
    best_trial: dict[str, Any] | None = None
    pbar = None
    if progress:
        from tqdm import tqdm

        pbar = tqdm(total=budget, unit="episode", file=sys.stderr, dynamic_ncols=True)

    class TrialLogger(gym.Wrapper):
        """One step = one trial: the action on K seeded episodes, mean reward returned."""

        def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
            del seed
            self._seeds = task.train_seeds(int(cfg["seed"]), len(records))
            return self.env.reset(seed=self._seeds[0], options=options)

        def step(self, action: np.ndarray):
            nonlocal best_trial
            if len(records) >= budget // k:
                raise _BudgetSpent  # ARS ignores the callback's stop inside an iteration
            a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
            obs, reward, terminated, truncated, info = self.env.step(a)
            eps = [{"k": 0, "reset_seed": self._seeds[0], "reward": float(reward), "info": info}]
            for j in range(1, k):
                self.env.reset(seed=self._seeds[j])
                _, r, _, _, inf = self.env.step(a)
                eps.append({"k": j, "reset_seed": self._seeds[j], "reward": float(r), "info": inf})
            res = task.result([(e["reward"], e["info"]) for e in eps])
            x = a.astype(np.float64)
            rec = trial_record(
                len(records),
                len(records),
                0,
                x,
                task.physical(x),
                eps,
                res.value,
                res.metrics,
                res.value,
            )
            folder.log_trial(rec)
            records.append(rec)
            if best_trial is None or rec["fitness"] > best_trial["fitness"]:
                best_trial = rec
            if pbar is not None:
                pbar.update(k)
            return obs, float(res.value), terminated, truncated, info

    logged = TrialLogger(env)
    settings = copy.deepcopy(dict(cfg["options"]))  # SB3 edits policy_kwargs in place
    model = model_cls("MlpPolicy", logged, seed=seed, device="cpu", verbose=0, **settings)

    def evaluate(final: bool) -> None:
        nonlocal eval_env
        episodes = len(records) * k
        done = {h["due"] for h in holdout}
        due = [d for d in holdout_due(cfg, episodes) if d not in done]
        if final:
            due.append("final")
        n = int(cfg["holdout"])
        if not due or n <= 0:
            return
        if due == ["final"] and holdout and holdout[-1]["at_trials"] == len(records):
            # nothing was learned since the last evaluation: the same policy, the same figures
            rec = {**holdout[-1], "due": "final", "covers": ["final"], "final": True}
            folder.log_holdout(rec)
            holdout.append(rec)
            return
        if eval_env is None:
            eval_env = gym.make(cfg["env_id"], **cfg["env_kwargs"])
        seeds = holdout_seeds(int(cfg["holdout_seed"]), n)
        first: list[np.ndarray] = []

        def act(obs: np.ndarray) -> np.ndarray:
            a = np.clip(model.predict(obs, deterministic=True)[0], -1.0, 1.0)
            if not first:
                first.append(np.asarray(a, dtype=np.float64))
            return a

        res = evaluate_policy(act, eval_env, seeds)
        x = first[0]
        rec = {
            "due": due[-1],
            "covers": due,
            "final": due[-1] == "final",
            "at_episodes": episodes,
            "at_trials": len(records),
            "generation": len(records),
            "normalized": [float(v) for v in x],
            "physical": task.physical(x),
            "holdout_seed": int(cfg["holdout_seed"]),
            "policy": POLICY,
            **res,
        }
        folder.log_holdout(rec)
        holdout.append(rec)
        _save_policy(model, folder.dir / POLICY)
        if pbar is not None:
            pbar.set_postfix_str(
                f"held-out {rec['episodes'] - rec['falls']}/{rec['episodes']} no fall, "
                f"{rec['distance_mean_m']:.2f} m"
            )

    from stable_baselines3.common.callbacks import BaseCallback

    class _Budget(BaseCallback):
        """Stop at exactly the budget; held-out evaluations when due."""

        def _on_step(self) -> bool:
            evaluate(final=False)
            return len(records) < budget // k

    try:
        try:
            model.learn(total_timesteps=budget // k, callback=_Budget())
        except _BudgetSpent:
            pass  # the unfinished iteration is dropped: the policy of the last update stays
        evaluate(final=True)
    finally:
        env.close()
        if eval_env is not None:
            eval_env.close()
        if pbar is not None:
            pbar.close()
    wall = time.time() - t0
    if holdout:
        h = holdout[-1]
        hold = {kk: v for kk, v in h.items() if kk not in ("normalized", "physical")}
        best = best_record(cfg, h["normalized"], h["physical"], hold, best_trial, policy=POLICY)
    else:
        x = np.asarray(best_trial["normalized"]) if best_trial else task.x0
        best = best_record(cfg, x, task.physical(x), None, best_trial)
    folder.write_best(best)
    extra = {
        "trials": len(records),
        "episodes": len(records) * k,
        "seeds per candidate": k,
        "wall time in total (s)": round(wall, 1),
    }
    folder.write_reports(cfg, records, holdout, best, extra)
    (folder.dir / PARTIAL).unlink(missing_ok=True)
    folder.write_status(
        {
            "complete": True,
            "trials": len(records),
            "episodes": len(records) * k,
            "budget": budget,
            "holdout_evaluations": len(holdout),
            "wall_time_s": round(wall, 3),
        }
    )
    folder.close()
    return best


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


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m baselines.sb3_baseline --algo sac --budget 600``."""
    from nao_walk_runs.task import resolve_env_kwargs

    ap = argparse.ArgumentParser(description="SB3 on NaoWalk-v0 into a nao-walk run folder")
    ap.add_argument("--algo", default="sac", help=f"one of {', '.join(ALGOS)}")
    ap.add_argument("--budget", type=int, default=600, help="training episodes (600)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env-kwargs", default=None, help="env kwargs: JSON object or preset name")
    ap.add_argument("--options", default=None, help="algorithm settings (JSON object)")
    ap.add_argument("--seeds-per-candidate", type=int, default=1, help="K reset seeds per step")
    ap.add_argument("--holdout", type=int, default=20, help="held-out episodes (20)")
    ap.add_argument("--holdout-every", type=int, default=None, help="held-out period (episodes)")
    ap.add_argument("--holdout-seed", type=int, default=0, help="held-out seed (0)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--out", required=True, help="new run folder")
    args = ap.parse_args(argv)
    try:
        env_kwargs = resolve_env_kwargs(args.env_kwargs)
        opts = json.loads(args.options) if args.options else None
        best = run_sb3(
            args.algo,
            args.budget,
            args.seed,
            Path(args.out),
            env_kwargs,
            opts,
            progress=not args.no_progress,
            seeds_per_candidate=args.seeds_per_candidate,
            holdout=args.holdout,
            holdout_every=args.holdout_every,
            holdout_seed=args.holdout_seed,
        )
    except (ValueError, ImportError, RunError) as exc:  # JSONDecodeError is a ValueError
        print(f"sb3_baseline: {exc}", file=sys.stderr)
        return 2
    h = best.get("holdout")
    if h:
        print(
            f"held-out: {h['episodes'] - h['falls']}/{h['episodes']} without a fall, "
            f"distance {h['distance_mean_m']:.3f} m"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
