"""SB3 / sb3-contrib policies on ``NaoWalkResidual-v0``: a policy modulates the CPG every cycle.

The same run folder as every other driver (:mod:`nao_walk_runs.runfolder`;
what this driver shares with :mod:`baselines.sb3_baseline` is in :mod:`baselines.common`):
each training *episode* (one 10 s trial, up to 500 control cycles) is one
line of ``trials.jsonl``, reset with :func:`nao_walk_runs.task.train_seed`
``(run seed, episode)``; the budget counts episodes, and training stops
exactly there (the episode after the budget is never started). Every
``holdout_every`` episodes and at the end the deterministic policy walks the
held-out seeds (the same ones as the open-loop gait's ``nao-walk evaluate
NAME --seed 0``, whose trials a zero policy reproduces bit for bit), and its
weights are saved as ``policy.pt`` (a torch state dict, loaded with
``weights_only=True``) beside ``policy.json`` (what is needed to rebuild it).

Using a saved policy (its observation, exact inference, episodes, loading)
is the run machinery's (:mod:`nao_walk_runs.policies`); this module trains,
and rebuilds its policies for that loader (:func:`rebuild_policy`). The
driver registers itself as ``sb3-residual`` (:data:`DRIVER`).

ARS and PPO runs resume (``--resume DIR``, also after ``kill -9``) from the
``checkpoint.pt`` written at the start of every ARS update
(:mod:`baselines.ars_checkpoint`) or PPO rollout (:mod:`baselines.ppo_checkpoint`,
which also walks the open episode again with its recorded actions): a resumed
run walks again what came after the checkpoint, bit for bit, so the run folder
ends as an uninterrupted run's. ``--resume DIR --budget N`` extends a killed or
complete ARS or PPO run to a larger budget: the run it would have been with that
budget from the start. SAC runs do not resume (their replay buffer would need
SB3's pickled checkpoints): started again, they reproduce their trials from the first.

    python -m baselines.sb3_residual --algo ars --budget 200 --env-kwargs rough --out runs/ars
    python -m baselines.sb3_residual --resume runs/ars [--budget 400]
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from baselines import ars_checkpoint, ppo_checkpoint
from baselines.checkpoint import CHECKPOINT_PT, read_state
from baselines.common import (
    POLICY,
    SB3Run,
    build_sb3_config,
    cli_inputs,
    cli_main,
    holdout_args,
    model_class,
    parse_cli,
    save_weights,
)
from baselines.episodes import n_envs, training_env
from baselines.exact_policy import exact_act
from nao_walk_runs.atomic import atomic_write_bytes, atomic_write_json
from nao_walk_runs.checks import check_env_kwargs
from nao_walk_runs.drivers import Driver
from nao_walk_runs.errors import RunError
from nao_walk_runs.evaluation import evaluation_record
from nao_walk_runs.policies import (
    OBS_SCALE,
    OBSERVATIONS,
    POLICY_JSON,
    Act,
    make_env,
    observation,
    read_policy,
    run_episodes,
)
from nao_walk_runs.runfolder import CONFIG, STATUS, RunFolder, best_record
from nao_walk_runs.task import WalkTask, is_count

ENV_ID = "nao_walk_env:NaoWalkResidual-v0"
#: The per-cycle envs these runs train on.
ENV_IDS = (ENV_ID, "nao_walk_env:NaoWalkResidual-v1")
#: A fine-tuning run's starting weights, copied into its folder (option ``init_policy``).
INIT_POLICY = "init_policy.pt"
#: The algorithms whose runs resume from ``checkpoint.pt``, with their checkpoint module.
RESUMABLE = {"ars": ars_checkpoint, "ppo": ppo_checkpoint}
#: Training episodes of a command-line run without ``--budget``.
DEFAULT_BUDGET = 200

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


def _model_class(algo: str) -> Any:
    """The SB3 class of one of :data:`ALGOS` (see :func:`baselines.common.model_class`)."""
    return model_class(algo, ALGOS, "RL baselines")


def _driver_options(algo: str, opts: Any) -> tuple[bool, str, dict[str, Any]]:
    """Take the driver's own options out of ``opts`` (edited in place), checked.

    :return: ``paired_seeds``, the observation set, and more ``config.json`` entries
        (``n_envs`` when it is not 1: absent means 1, so the configs of before stay).
    :raises ValueError: a bad value, or an option of another algorithm.
    """
    paired, observation, extra = False, "all", {}
    if not isinstance(opts, dict):
        return paired, observation, extra  # build_sb3_config refuses it
    if "paired_seeds" in opts:
        paired = opts.pop("paired_seeds")
        if algo != "ars":
            raise ValueError("paired_seeds is an option of ars only")
        if not isinstance(paired, bool):
            raise ValueError(f"paired_seeds must be true or false, got {paired!r}")
        if int(opts.get("n_eval_episodes", 1)) != 1:
            raise ValueError("paired_seeds needs n_eval_episodes 1")
    if "observation" in opts:
        observation = opts.pop("observation")
        if not isinstance(observation, str) or observation not in OBSERVATIONS:
            raise ValueError(
                f"observation must be one of {', '.join(OBSERVATIONS)}, got {observation!r}"
            )
    if "n_envs" in opts:
        n = opts.pop("n_envs")
        if not is_count(n):
            raise ValueError(f"n_envs must be a positive integer, got {n!r}")
        if n != 1 and algo != "ppo":
            raise ValueError("n_envs is an option of ppo only")
        if n != 1:
            extra["n_envs"] = int(n)
    return paired, observation, extra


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
    opts = dict(algo_kwargs or {}) if isinstance(algo_kwargs, Mapping) else algo_kwargs
    paired, observation, extra = _driver_options(algo, opts)
    init = None
    if isinstance(opts, dict) and "init_policy" in opts:
        init = init_policy_record(opts.pop("init_policy"), algo, observation)
    from nao_walk_env.gaits import env_version, resolve_gait

    ekw = dict(env_kwargs or {}) if isinstance(env_kwargs, Mapping) else env_kwargs
    base_name = None
    if isinstance(ekw, dict):
        # record the base gait as its vector: the run (and its saved policy) walks
        # the same base gait when the named gaits of nao_walk_env.GAITS change
        base = ekw.get("base_gait", "default")
        base_name = base if isinstance(base, str) else None
        ekw["base_gait"] = [float(v) for v in resolve_gait(base, env_version(env_id))]
    return build_sb3_config(
        ALGOS,
        algo,
        budget,
        seed,
        ekw,
        opts,
        model_cls=_model_class,
        env_id=env_id,
        seeds_per_candidate=1,
        holdout=holdout,
        holdout_every=holdout_every,
        holdout_seed=holdout_seed,
        budget_rule="a positive integer",
        obs_scale=[float(v) for v in OBS_SCALE],
        paired_seeds=paired,
        base_gait_name=base_name,
        observation=observation,
        init_policy=init,
        **extra,
    )


def init_policy_record(folder: Any, algo: str, obs_set: str) -> dict[str, str]:
    """Check a saved policy to start training from (option ``init_policy``); its record.

    A fine-tuning run starts from the weights of another run's ``policy.pt``
    instead of the algorithm's initial ones (ARS's zero policy). The record
    names the folder and the weights' SHA-256, which the run checks when it
    loads them; the run folder keeps a copy (``init_policy.pt``).

    :param folder: a folder with ``policy.json`` and its weights.
    :param algo: this run's algorithm.
    :param obs_set: this run's observation set (:data:`OBSERVATIONS`).
    :raises ValueError: not such a folder, another algorithm or observation set.
    """
    import hashlib

    if not isinstance(folder, str) or not folder:
        raise ValueError(f"init_policy must be a policy folder (a path), got {folder!r}")
    path = Path(folder)
    try:
        meta, weights = read_policy(path)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"init_policy {folder}: not a saved policy ({exc})") from exc
    if meta.get("algo") != algo or observation(meta) != obs_set:
        raise ValueError(
            f"init_policy {folder}: a {meta.get('algo')} policy on the "
            f"{observation(meta)!r} observation; this run is {algo} on {obs_set!r}"
        )
    return {"folder": str(path.resolve()), "weights_sha256": hashlib.sha256(weights).hexdigest()}


def _load_init_policy(model: Any, record: Mapping[str, str]) -> bytes:
    """Load the checked weights of :func:`init_policy_record` into ``model``; return their bytes."""
    import hashlib
    import io

    import torch

    folder = Path(record["folder"])
    _, data = read_policy(folder)
    if hashlib.sha256(data).hexdigest() != record["weights_sha256"]:
        raise RunError(f"init_policy {folder}: the weights changed since the run was configured")
    state = torch.load(io.BytesIO(data), weights_only=True, map_location="cpu")
    try:
        model.policy.load_state_dict(state)
        if hasattr(model, "weights"):  # ARS searches its own copy of the policy's vector
            model.weights = torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach()
    except RuntimeError as exc:
        msg = " ".join(str(exc).split())
        raise ValueError(f"init_policy {folder}: does not fit this run's policy: {msg}") from exc
    return data


def policy_act(model: Any) -> Act:
    """The deterministic policy of a model (scaled observation -> action), the same on any CPU.

    :func:`baselines.exact_policy.exact_act`: torch's float32 products differ
    between CPUs in their last bits, and a walk amplifies any difference.
    """
    return exact_act(model)


def _save_policy(model: Any, folder: Path, cfg: Mapping[str, Any]) -> None:
    """Save ``policy.pt`` and the ``policy.json`` that rebuilds the model around it."""
    save_weights(model, folder / POLICY)
    atomic_write_json(
        folder / POLICY_JSON,
        {
            "algo": cfg["algo"],
            "env_id": cfg["env_id"],
            "env_kwargs": cfg["env_kwargs"],
            "options": cfg["options"],
            "obs_scale": cfg["obs_scale"],
            "observation": cfg.get("observation", "all"),
            "weights": POLICY,
        },
    )


def rebuild_policy(meta: Mapping[str, Any], env: Any, weights: Path) -> Act:
    """The policy a run of this driver saved, rebuilt around its weights (``weights_only``).

    The loader is :func:`nao_walk_runs.policies.load_policy`, which reads
    ``policy.json`` and builds the env; this builds the model of ``meta``'s
    algorithm and options on it and loads the state dict.

    :param meta: the ``policy.json`` content.
    :param env: the env of :func:`nao_walk_runs.policies.make_env` for the policy.
    :param weights: the weights file (a torch state dict).
    :return: the exact deterministic policy (:func:`policy_act`).
    """
    import torch

    opts = copy.deepcopy(dict(meta["options"]))
    model = _model_class(meta["algo"])(opts.pop("policy", "MlpPolicy"), env, device="cpu", **opts)
    state = torch.load(weights, weights_only=True, map_location="cpu")
    model.policy.load_state_dict(state)
    return policy_act(model)


def resume_residual(out: Path, progress: bool = True, budget: int | None = None) -> dict:
    """Continue the killed ARS or PPO run in ``out`` with its own settings (module docstring).

    :param budget: a larger budget (episodes): extend the run, killed or complete, to the
        run it would have been with that budget (:mod:`baselines.ars_checkpoint`).
    :return: the ``best.json`` content (a complete run's own, unchanged, if not extended).
    :raises RunError: not a run folder of this driver, a non-ARS run, a smaller budget,
        a complete run without its checkpoint, a corrupt checkpoint.
    """
    from nao_walk_runs.runfolder import read_config, read_status

    out = Path(out)
    cfg = read_config(out)
    if cfg.get("env_id") not in ENV_IDS or "algo" not in cfg:
        raise RunError(f"{out} is not a run of this driver (python -m baselines.sb3_residual)")
    old = int(cfg["budget"])
    if budget is not None and (not is_count(budget) or budget < old):
        raise RunError(f"{out}: a resumed run's budget can only grow, from {old}; got {budget!r}")
    complete = bool(read_status(out).get("complete"))
    if complete and budget in (None, old):
        return json.loads((out / "best.json").read_text(encoding="utf-8"))
    if cfg["algo"] not in RESUMABLE:
        raise RunError(
            f"{out}: {cfg['algo']} runs do not resume (only {' and '.join(RESUMABLE)}'s); "
            "start it again with the same settings, which reproduces its trials"
        )
    if complete and read_checkpoint(out, cfg["algo"]) is None:
        raise RunError(f"{out}: the complete run has no {CHECKPOINT_PT} to extend it from")
    if budget is not None and budget != old:
        cfg = {**cfg, "budget": int(budget)}
    return run_residual_config(out, cfg, progress=progress, resume=True)


def run_residual_config(
    out: Path, cfg: Mapping[str, Any], progress: bool = True, resume: bool = False
) -> dict:
    """Train as ``cfg`` (from :func:`prepare_residual_config`) into the new run folder ``out``.

    :param out: the run folder.
    :param cfg: the run's config.
    :param progress: show a progress bar (episodes) on stderr.
    :param resume: continue the ARS run already in ``out`` (see :func:`resume_residual`).
    :return: the ``best.json`` content.
    """
    import torch

    torch.set_num_threads(1)  # one core per run: comparisons run runs side by side
    check_env_kwargs(cfg["env_kwargs"], cfg["env_id"])  # bad kwargs fail before any file
    ckpt = read_checkpoint(Path(out), cfg["algo"]) if resume else None
    task = WalkTask.from_config(cfg)
    base = [float(v) for v in _base_gait(cfg["env_kwargs"], cfg["env_id"])]
    phys = task.physical(base)
    model: Any = None

    def walk(eval_env: Any, seeds: list[int]) -> tuple[Any, dict[str, float], dict[str, Any]]:
        """The deterministic policy on the held-out seeds; the record names the base gait."""
        return (
            base,
            phys,
            evaluation_record(seeds, run_episodes(policy_act(model), eval_env, seeds)),
        )

    run = SB3Run(
        cfg,
        episodes_per_trial=1,
        make_eval_env=lambda: make_env(cfg["env_id"], cfg["env_kwargs"], observation(cfg)),
        walk=walk,
        save_policy=lambda: _save_policy(model, run.run_folder.dir, cfg),
        progress=progress,
    )
    env, loggers = training_env(cfg, run, task, base)
    model = _start(run, env, Path(out), resume)
    callback = None
    if cfg["algo"] == "ars":
        if resume:
            _resume(run, model, ckpt)
        callback = ars_checkpoint.checkpointer(run, torch.get_rng_state())
    elif cfg["algo"] == "ppo":
        if resume:
            _resume(run, model, ckpt, loggers)
        callback = ppo_checkpoint.checkpointer(run, loggers)
    try:
        run.train(model, _max_steps(cfg, model, resume), callback=callback, resumed=resume)
        if not run.holdout:  # no held-out evaluation saved it (holdout 0)
            _save_policy(model, run.run_folder.dir, cfg)
    finally:
        run.close(env)
    wall = time.time() - run.t0
    best = best_record(
        cfg, base, phys, run.last_holdout(), run.best_trial, policy=POLICY, policy_json=POLICY_JSON
    )
    extra = {
        "episodes": run.episodes,
        "wall time in total (s)": round(wall, 1),
        "policy": f"{POLICY} ({POLICY_JSON})",
    }
    return run.finish(best, extra, wall)


def _start(run: SB3Run, env: Any, out: Path, resume: bool) -> Any:
    """The model, built on ``env``; the run folder, created (or opened to resume).

    Bad option values (a policy name, ``n_steps=0``...) fail before any file exists.
    A fine-tuning run (``init_policy``) starts from the other run's weights, copied
    into its folder.

    :raises ValueError: options the algorithm's class refuses.
    """
    cfg = run.cfg
    opts = copy.deepcopy(dict(cfg["options"]))  # SB3 edits policy_kwargs in place
    policy = opts.pop("policy", "MlpPolicy")
    name = cfg["algo"]
    try:
        model_cls = _model_class(name)
        name = model_cls.__name__
        model = model_cls(policy, env, seed=int(cfg["seed"]), device="cpu", verbose=0, **opts)
        init = None
        if cfg.get("init_policy") and not resume:  # fine-tuning: the other run's weights
            init = _load_init_policy(model, cfg["init_policy"])
        run.folder = RunFolder.open(out) if resume else RunFolder.create(out, cfg)
        if init is not None:
            atomic_write_bytes(run.run_folder.dir / INIT_POLICY, init)
    except BaseException as exc:
        run.close(env)
        if isinstance(exc, AssertionError | TypeError):
            raise ValueError(f"bad options for {name}: {exc}") from exc
        raise
    return model


def read_checkpoint(folder: Path, algo: str = "ars") -> dict[str, Any] | None:
    """The resume state of ``algo``'s run in ``folder`` (None if there is none yet).

    :param folder: the run folder.
    :param algo: one of :data:`RESUMABLE`.
    :raises RunError: a corrupt or foreign ``checkpoint.pt``.
    """
    return read_state(folder, RESUMABLE[algo].CHECKPOINT_KEYS, algo)


def _resume(run: SB3Run, model: Any, ckpt: dict[str, Any] | None, loggers: Any = None) -> None:
    """Put a resumed run back at its checkpoint; record a larger budget if it got one.

    :param loggers: PPO's episode loggers (their open episodes are walked again).
    """
    folder, budget = run.run_folder, int(run.cfg["budget"])
    extended = folder.read_config()["budget"]
    if extended != budget:  # a larger budget: the run is no longer complete
        folder.event({"event": "budget", "from": extended, "to": budget})
        (folder.dir / STATUS).unlink(missing_ok=True)
        atomic_write_json(folder.dir / CONFIG, dict(run.cfg))
    if run.cfg["algo"] == "ppo":
        ppo_checkpoint.restore(run, model, ckpt, loggers)
    else:
        ars_checkpoint.restore(run, model, ckpt)


def _max_steps(cfg: Mapping[str, Any], model: Any, resume: bool) -> int:
    """An upper bound on the env steps of the budget (the env's cycles, with its control_dt)."""
    kw = cfg["env_kwargs"]
    dt = float(kw.get("control_dt", 0.02))
    n_cycles = max(1, int(round(float(kw.get("trial_seconds", 10.0)) / dt)))
    # the envs side by side may have n_envs - 1 episodes open past the budget
    episodes = int(cfg["budget"]) + n_envs(cfg) - 1
    return episodes * n_cycles + 1 - (int(model.num_timesteps) if resume else 0)


def _base_gait(env_kwargs: Mapping[str, Any], env_id: str) -> np.ndarray:
    from nao_walk_env.gaits import env_version, resolve_gait

    base = env_kwargs.get("base_gait", "default")
    return np.asarray(resolve_gait(base, env_version(env_id)), dtype=np.float64)


#: This driver, registered as ``sb3-residual`` (setup.cfg's ``nao_walk_runs.drivers``).
DRIVER = Driver(
    kind="sb3-residual",
    summary="per-cycle policies: SB3, sb3-contrib",
    env_ids=ENV_IDS,
    names=lambda: tuple(ALGOS),
    prepare=prepare_residual_config,
    run=run_residual_config,
    resumes=lambda cfg: cfg.get("algo") in RESUMABLE,  # from checkpoint.pt
    load_policy=rebuild_policy,
)


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m baselines.sb3_residual --algo ars --budget 200 --out DIR``."""
    desc = "RL on NaoWalkResidual-v0 into a run folder"
    args = parse_cli(
        argv, desc, ALGOS, "ars", DEFAULT_BUDGET, seeds_per_candidate=False, resume=True
    )

    def run() -> dict[str, Any]:
        if args.resume:
            return resume_residual(
                Path(args.resume), progress=not args.no_progress, budget=args.budget
            )
        if args.budget is None:
            args.budget = DEFAULT_BUDGET
        env_kwargs, opts = cli_inputs(args)
        cfg = prepare_residual_config(
            args.algo, args.budget, args.seed, env_kwargs, opts, **holdout_args(args)
        )
        return run_residual_config(Path(args.out), cfg, progress=not args.no_progress)

    return cli_main("sb3_residual", run)


if __name__ == "__main__":
    raise SystemExit(main())
