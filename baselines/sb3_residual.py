"""SB3 / sb3-contrib policies on ``NaoWalkResidual-v0``: a policy modulates the CPG every cycle.

The same run folder as every other driver (:mod:`nao_walk_runs.runfolder`):
each training *episode* (one 10 s trial, up to 500 control cycles) is one
line of ``trials.jsonl``, reset with :func:`nao_walk_runs.task.train_seed`
``(run seed, episode)``; the budget counts episodes, and training stops
exactly there (the episode after the budget is never started). Every
``holdout_every`` episodes and at the end the deterministic policy walks the
held-out seeds (the same ones as the open-loop gait's ``nao-walk evaluate
NAME --seed 0``, whose trials a zero policy reproduces bit for bit), and its
weights are saved as ``policy.pt`` (a torch state dict, loaded with
``weights_only=True``) beside ``policy.json`` (what is needed to rebuild it).

Observations are scaled by fixed constants (:data:`OBS_SCALE`, no running
statistics to save), so the policy file is all a user needs.

    python -m baselines.sb3_residual --algo ars --budget 200 --env-kwargs rough --out runs/ars
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_runs.atomic import RunError, atomic_write_json
from nao_walk_runs.driver import check_env_kwargs, check_holdout
from nao_walk_runs.evaluation import holdout_seeds, report
from nao_walk_runs.runfolder import (
    PARTIAL,
    RunFolder,
    best_record,
    build_config,
    holdout_due,
    trial_record,
)
from nao_walk_runs.task import WalkTask, train_seed

ENV_ID = "nao_walk_env:NaoWalkResidual-v0"
POLICY, POLICY_JSON = "policy.pt", "policy.json"

#: Settings for budgets of a few hundred episodes on 2 cores. Small initial
#: action noise: the zero action is the base gait, so exploration starts near it.
ALGOS: dict[str, dict[str, Any]] = {
    "sac": {
        "learning_starts": 2000,
        "buffer_size": 100_000,
        "batch_size": 256,
        "gamma": 0.99,
        "tau": 0.02,
        "train_freq": 8,
        "gradient_steps": 4,
        "learning_rate": 3e-4,
        "policy_kwargs": {"net_arch": [128, 128], "log_std_init": -3.0},
    },
    "ppo": {
        "n_steps": 1024,
        "batch_size": 128,
        "n_epochs": 5,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "learning_rate": 3e-4,
        "clip_range": 0.2,
        "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -2.0},
    },
    "ars": {
        "n_delta": 4,
        "n_top": 2,
        "delta_std": 0.02,
        "learning_rate": 0.02,
        "zero_policy": True,
        "policy": "LinearPolicy",
    },
}


def obs_scale() -> np.ndarray:
    """Fixed observation scales (typical magnitudes) of the residual env's 60 entries."""
    return np.concatenate(
        [
            np.full(12, 1.0),  # leg joint angles (rad)
            np.full(12, 10.0),  # leg joint rates (rad/s)
            [0.3, 0.3],  # torso roll, pitch (rad)
            [3.0] * 3,  # gyro (rad/s)
            [10.0] * 3,  # accelerometer (m/s^2)
            [30.0] * 2,  # foot forces (N)
            [1.0] * 2,  # contacts
            [1.0] * 6,  # phases sin/cos
            [0.1],  # stride alpha (m)
            np.full(17, 1.0),  # base parameters (normalized)
        ]
    ).astype(np.float32)


#: See :func:`obs_scale`.
OBS_SCALE = obs_scale()


def _model_class(algo: str) -> Any:
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:  # optional part
        raise ImportError("RL baselines need: pip install 'nao-walk[sb3]'") from exc
    if algo == "ars":
        try:
            from sb3_contrib import ARS
        except ImportError as exc:
            raise ImportError("ARS needs sb3-contrib: pip install 'nao-walk[sb3]'") from exc
        return ARS
    return {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]


def check_options(model_cls: Any, options: Mapping[str, Any]) -> None:
    """Refuse option names the algorithm's constructor does not take (before any file exists).

    :raises ValueError: an unknown name.
    """
    import inspect

    # the drivers set seed, device and verbose themselves (as options: a TypeError later)
    fixed = {"self", "env", "seed", "device", "verbose", "_init_setup_model"}
    known = set(inspect.signature(model_cls.__init__).parameters) - fixed
    bad = sorted(set(options) - known)
    if bad:
        raise ValueError(
            f"unknown option(s) {', '.join(bad)} for {model_cls.__name__}; "
            f"known: {', '.join(sorted(known))}"
        )


def make_env(env_id: str, env_kwargs: Mapping[str, Any], **extra: Any) -> Any:
    """The residual env with the fixed observation scaling of the policies."""
    import gymnasium as gym
    from gymnasium.wrappers import TransformObservation

    env = gym.make(env_id, **{**dict(env_kwargs), **extra})
    space = gym.spaces.Box(
        (env.observation_space.low / OBS_SCALE).astype(np.float32),
        (env.observation_space.high / OBS_SCALE).astype(np.float32),
    )
    return TransformObservation(env, lambda o: (o / OBS_SCALE).astype(np.float32), space)


def episode_info(info: Mapping[str, Any]) -> dict[str, Any]:
    """The last cycle's info with the trial's reward terms under ``NaoWalk-v0``'s names."""
    out = dict(info)
    for k in ("reward_forward", "reward_drift", "reward_gyro", "reward_fall"):
        out[k] = float(info[f"trial_{k}"])
    return out


def prepare_residual_config(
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
    """Validate a residual-env run and return its ``config.json`` (nothing written).

    :raises ValueError: unknown algorithm, bad budget, K != 1; ImportError without SB3.
    """
    if algo not in ALGOS:
        raise ValueError(
            f"unknown algorithm {algo!r} for the residual env; known: {', '.join(ALGOS)}"
        )
    if seeds_per_candidate != 1:
        raise ValueError(
            "seeds per candidate must be 1 for a per-cycle policy (it acts per episode)"
        )
    if algo_kwargs is not None and not isinstance(algo_kwargs, Mapping):
        raise ValueError("algorithm options must be a JSON object")
    check_options(_model_class(algo), algo_kwargs or {})
    check_holdout(holdout, holdout_every)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"budget must be a positive integer, got {budget!r}")
    task = WalkTask(dict(env_kwargs or {}), env_id, 1)
    settings = {**ALGOS[algo], **dict(algo_kwargs or {})}
    return build_config(
        f"sb3-{algo}",
        settings,
        budget,
        seed,
        task.config(),
        holdout=holdout,
        holdout_every=holdout_every,
        holdout_seed=holdout_seed,
        extra_versions=("stable-baselines3", "sb3-contrib", "torch"),
        algo=algo,
        obs_scale=[float(v) for v in OBS_SCALE],
    )


def policy_act(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of a model (scaled observation -> action)."""
    return lambda obs: model.predict(obs, deterministic=True)[0]


def run_episodes(
    act: Callable[[np.ndarray], np.ndarray], env: Any, seeds: list[int]
) -> list[tuple[float, dict[str, Any]]]:
    """Walk one episode per reset seed; return ``(trial reward, trial info)`` of each."""
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        done = False
        info: dict[str, Any] = {}
        while not done:
            obs, _, term, trunc, info = env.step(act(obs))
            done = term or trunc
        out.append((float(info["trial_reward"]), episode_info(info)))
    return out


def _save_policy(model: Any, folder: Path, cfg: Mapping[str, Any]) -> None:
    import os
    import tempfile

    import torch

    from nao_walk_runs.atomic import share_mode

    fd, tmp = tempfile.mkstemp(prefix=f".{POLICY}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        torch.save(model.policy.state_dict(), tmp)
        share_mode(tmp)
        os.replace(tmp, folder / POLICY)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    atomic_write_json(
        folder / POLICY_JSON,
        {
            "algo": cfg["algo"],
            "env_id": cfg["env_id"],
            "env_kwargs": cfg["env_kwargs"],
            "options": cfg["options"],
            "obs_scale": cfg["obs_scale"],
            "weights": POLICY,
        },
    )


def load_policy(folder: Path) -> tuple[dict[str, Any], Callable[[np.ndarray], np.ndarray]]:
    """Rebuild a saved policy from ``policy.json`` + ``policy.pt`` (``weights_only=True``).

    :return: ``(policy.json content, act)`` where ``act`` maps a scaled observation to an action.
    :raises RunError: missing or corrupt files.
    """
    import pickle

    import torch

    folder = Path(folder)
    try:
        meta = json.loads((folder / POLICY_JSON).read_text(encoding="utf-8"))
        if not isinstance(meta, dict):
            raise ValueError(f"{POLICY_JSON} is not a JSON object")
        algo = meta["algo"]
        env = make_env(meta["env_id"], meta["env_kwargs"], trial_seconds=0.02)
        opts = copy.deepcopy(dict(meta["options"]))
        model = _model_class(algo)(opts.pop("policy", "MlpPolicy"), env, device="cpu", **opts)
        state = torch.load(folder / meta["weights"], weights_only=True, map_location="cpu")
        model.policy.load_state_dict(state)
        env.close()
    except (
        OSError,
        KeyError,
        ValueError,
        TypeError,  # bad env kwargs or options in policy.json
        AssertionError,
        RuntimeError,
        pickle.UnpicklingError,  # policy.pt not a torch file
    ) as exc:
        msg = " ".join(str(exc).split())
        raise RunError(f"{folder}: cannot load the policy: {type(exc).__name__}: {msg}") from exc
    return meta, policy_act(model)


class _BudgetSpent(Exception):
    """Raised at the reset that would start the episode after the budget."""


def run_residual_config(out: Path, cfg: Mapping[str, Any], progress: bool = True) -> dict:
    """Train as ``cfg`` (from :func:`prepare_residual_config`) into the new run folder ``out``.

    :return: the ``best.json`` content.
    """
    import gymnasium as gym
    import torch

    torch.set_num_threads(1)  # one core per run: comparisons run runs side by side
    algo = cfg["algo"]
    model_cls = _model_class(algo)
    check_env_kwargs(cfg["env_kwargs"], cfg["env_id"])  # bad kwargs fail before any file
    task = WalkTask.from_config(cfg)
    seed, budget = int(cfg["seed"]), int(cfg["budget"])
    base = [float(v) for v in _base_gait(cfg["env_kwargs"])]
    phys = task.physical(base)
    folder: RunFolder
    t0 = time.time()
    records: list[dict[str, Any]] = []
    holdout: list[dict[str, Any]] = []
    best_trial: dict[str, Any] | None = None
    state: dict[str, Any] = {"model": None, "eval_env": None}
    pbar = None
    if progress:
        from tqdm import tqdm

        pbar = tqdm(total=budget, unit="episode", file=sys.stderr, dynamic_ncols=True)

    def evaluate(final: bool) -> None:
        done = {h["due"] for h in holdout}
        due = [d for d in holdout_due(cfg, len(records)) if d not in done]
        if final and "final" not in done:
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
        if state["eval_env"] is None:
            state["eval_env"] = make_env(cfg["env_id"], cfg["env_kwargs"])
        seeds = holdout_seeds(int(cfg["holdout_seed"]), n)
        res = report(seeds, run_episodes(policy_act(state["model"]), state["eval_env"], seeds))
        rec = {
            "due": due[-1],
            "covers": due,
            "final": due[-1] == "final",
            "at_episodes": len(records),
            "at_trials": len(records),
            "generation": len(records),
            "normalized": base,
            "physical": phys,
            "holdout_seed": int(cfg["holdout_seed"]),
            "policy": POLICY,
            **res,
        }
        folder.log_holdout(rec)
        holdout.append(rec)
        _save_policy(state["model"], folder.dir, cfg)
        if pbar is not None:
            pbar.set_postfix_str(
                f"held-out {rec['episodes'] - rec['falls']}/{rec['episodes']} no fall, "
                f"{rec['distance_mean_m']:.2f} m"
            )

    class EpisodeLogger(gym.Wrapper):
        """Seeds each reset from the run seed; logs each finished episode as a trial."""

        def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
            del seed
            if len(records) >= budget:
                raise _BudgetSpent
            self._seed = train_seed(int(cfg["seed"]), len(records), 0)
            return self.env.reset(seed=self._seed, options=options)

        def step(self, action: np.ndarray):
            nonlocal best_trial
            obs, reward, term, trunc, info = self.env.step(action)
            if term or trunc:
                r, inf = float(info["trial_reward"]), episode_info(info)
                res = task.result([(r, inf)])
                rec = trial_record(
                    len(records),
                    len(records),
                    0,
                    base,
                    phys,
                    [{"k": 0, "reset_seed": self._seed, "reward": r, "info": inf}],
                    res.value,
                    res.metrics,
                    res.value,
                )
                folder.log_trial(rec)
                records.append(rec)
                if best_trial is None or rec["fitness"] > best_trial["fitness"]:
                    best_trial = rec
                if pbar is not None:
                    pbar.update(1)
                evaluate(final=False)
            return obs, reward, term, trunc, info

    env = EpisodeLogger(make_env(cfg["env_id"], cfg["env_kwargs"]))
    opts = copy.deepcopy(dict(cfg["options"]))  # SB3 edits policy_kwargs in place
    policy = opts.pop("policy", "MlpPolicy")
    try:  # bad option values (a policy name, n_steps=0...) fail before any file
        model = model_cls(policy, env, seed=seed, device="cpu", verbose=0, **opts)
        folder = RunFolder.create(Path(out), cfg)
    except BaseException as exc:
        env.close()
        if pbar is not None:
            pbar.close()
        if isinstance(exc, AssertionError | TypeError):
            raise ValueError(f"bad options for {model_cls.__name__}: {exc}") from exc
        raise
    state["model"] = model
    # an upper bound on the steps of the budget (the env's cycle count, with its control_dt)
    kw = cfg["env_kwargs"]
    dt = float(kw.get("control_dt", 0.02))
    n_cycles = max(1, int(round(float(kw.get("trial_seconds", 10.0)) / dt)))
    try:
        model.learn(total_timesteps=budget * n_cycles + 1)
    except _BudgetSpent:
        pass
    try:
        evaluate(final=True)
        if not holdout:  # no held-out evaluation saved it (holdout 0)
            _save_policy(model, folder.dir, cfg)
    finally:
        env.close()
        if state["eval_env"] is not None:
            state["eval_env"].close()
        if pbar is not None:
            pbar.close()
    wall = time.time() - t0
    if holdout:
        h = holdout[-1]
        hold = {k: v for k, v in h.items() if k not in ("normalized", "physical")}
    else:
        hold = None
    best = best_record(cfg, base, phys, hold, best_trial, policy=POLICY, policy_json=POLICY_JSON)
    folder.write_best(best)
    extra = {
        "episodes": len(records),
        "wall time in total (s)": round(wall, 1),
        "policy": f"{POLICY} ({POLICY_JSON})",
    }
    folder.write_reports(cfg, records, holdout, best, extra)
    (folder.dir / PARTIAL).unlink(missing_ok=True)
    folder.write_status(
        {
            "complete": True,
            "trials": len(records),
            "episodes": len(records),
            "budget": budget,
            "holdout_evaluations": len(holdout),
            "wall_time_s": round(wall, 3),
        }
    )
    folder.close()
    return best


def _base_gait(env_kwargs: Mapping[str, Any]) -> np.ndarray:
    from nao_walk_env.gaits import resolve_gait

    return np.asarray(resolve_gait(env_kwargs.get("base_gait", "default")), dtype=np.float64)


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m baselines.sb3_residual --algo ars --budget 200 --out DIR``."""
    from nao_walk_runs.task import resolve_env_kwargs

    ap = argparse.ArgumentParser(description="RL on NaoWalkResidual-v0 into a run folder")
    ap.add_argument("--algo", default="ars", help=f"one of {', '.join(ALGOS)}")
    ap.add_argument("--budget", type=int, default=200, help="training episodes (200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env-kwargs", default=None, help="env kwargs: JSON object or preset name")
    ap.add_argument("--options", default=None, help="algorithm settings (JSON object)")
    ap.add_argument("--holdout", type=int, default=20, help="held-out episodes (20)")
    ap.add_argument("--holdout-every", type=int, default=None, help="held-out period (episodes)")
    ap.add_argument("--holdout-seed", type=int, default=0, help="held-out seed (0)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--out", required=True, help="new run folder")
    args = ap.parse_args(argv)
    try:
        cfg = prepare_residual_config(
            args.algo,
            args.budget,
            args.seed,
            resolve_env_kwargs(args.env_kwargs),
            json.loads(args.options) if args.options else None,
            holdout=args.holdout,
            holdout_every=args.holdout_every,
            holdout_seed=args.holdout_seed,
        )
        best = run_residual_config(Path(args.out), cfg, progress=not args.no_progress)
    except (ValueError, ImportError, RunError) as exc:
        print(f"sb3_residual: {exc}", file=sys.stderr)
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
