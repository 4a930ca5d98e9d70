"""PPO's resume state for the per-cycle driver (:mod:`baselines.sb3_residual`).

At the start of every PPO rollout :func:`checkpointer` writes ``checkpoint.pt``
atomically: the policy's and Adam's state dicts, the torch, numpy and Python
random states (torch samples the actions, numpy shuffles the minibatches),
the step and update counts, the trials so far, the run's elapsed time, and
for each env its open episode's number and actions so far (a rollout of
``n_steps`` ends inside episodes). It is a torch file of tensors and numbers, loaded with
``weights_only=True``; never a pickle, so no env or buffer is stored.

:func:`restore` puts a resumed run back at the start of that rollout: the
trials and held-out evaluations logged after it are dropped; each open episode
is walked again from its reset with its recorded actions, which puts the env
(physics, oscillators, observation) where it was, bit for bit, since the env is
deterministic; then PPO's observation and state are set and training goes on.
The rollout buffer is empty at a rollout's start, so nothing else is lost.

A complete run keeps its last checkpoint (the start of the rollout its budget
cut short), so it can be extended to a larger budget: with the driver's
constant learning rate and clip range PPO's updates do not depend on the
budget, so the extended run is the run that had the larger budget from the start.
"""

from __future__ import annotations

import random
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines.checkpoint import trim_run, write_state
from baselines.common import SB3Run
from nao_walk_runs.errors import RunError

#: What a PPO ``checkpoint.pt`` holds: name -> type ("tensor", "state" = a state dict).
CHECKPOINT_KEYS: dict[str, Any] = {
    "algo": str,
    "policy": "state",
    "optimizer": "state",
    "torch_rng": "tensor",
    "numpy_rng": "tensor",
    "numpy_rng_pos": int,
    "numpy_gauss": "tensor",
    "python_rng": "tensor",
    "python_gauss": "tensor",
    "episode_actions": "tensor",
    "episode_steps": "tensor",
    "episode_index": "tensor",
    "started": int,
    "trials": int,
    "num_timesteps": int,
    "n_updates": int,
    "elapsed_s": float,
}


def _random_states() -> dict[str, Any]:
    """The torch, numpy and Python random states, as tensors and numbers."""
    import torch

    _, keys, pos, has_gauss, gauss = np.random.get_state()
    version, py_state, py_gauss = random.getstate()
    del version  # always 3 (Mersenne Twister)
    return {
        "torch_rng": torch.get_rng_state(),
        "numpy_rng": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
        "numpy_rng_pos": int(pos),
        # [has_gauss, cached value]: numpy's Box-Muller cache
        "numpy_gauss": torch.tensor([float(has_gauss), float(gauss)], dtype=torch.float64),
        "python_rng": torch.tensor(py_state, dtype=torch.int64),
        "python_gauss": torch.tensor(
            [py_gauss is not None, 0.0 if py_gauss is None else py_gauss], dtype=torch.float64
        ),
    }


def _set_random_states(ckpt: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(ckpt["torch_rng"])
    has_gauss, gauss = (float(v) for v in ckpt["numpy_gauss"])
    keys = ckpt["numpy_rng"].numpy().astype(np.uint32)
    np.random.set_state(("MT19937", keys, ckpt["numpy_rng_pos"], int(has_gauss), gauss))
    has_py, py_gauss = (float(v) for v in ckpt["python_gauss"])
    py_state = tuple(int(v) for v in ckpt["python_rng"])
    random.setstate((3, py_state, py_gauss if has_py else None))


def checkpointer(run: SB3Run, loggers: Sequence[Any]) -> Any:
    """The SB3 callback that writes ``checkpoint.pt`` at the start of each PPO rollout.

    :param run: the run (its trials and start time).
    :param loggers: the envs' :class:`~baselines.episodes.EpisodeLogger` (their open
        episodes: number and actions so far), in the order of the model's envs.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):
        def _on_rollout_start(self) -> None:
            m = self.model
            dim = int(np.prod(m.action_space.shape))
            steps = [len(lg.actions) for lg in loggers]
            acts = np.zeros((len(loggers), max(steps, default=0), dim), np.float32)
            for i, lg in enumerate(loggers):
                if lg.actions:
                    acts[i, : steps[i]] = np.stack(lg.actions).reshape(steps[i], dim)
            starts = loggers[0].starts
            state = {
                "algo": "ppo",
                "policy": m.policy.state_dict(),
                "optimizer": m.policy.optimizer.state_dict(),
                **_random_states(),
                "episode_actions": torch.from_numpy(acts),
                "episode_steps": torch.tensor(steps, dtype=torch.int64),
                "episode_index": torch.tensor([lg.index for lg in loggers], dtype=torch.int64),
                "started": run.trials if starts is None else int(starts.next),
            }
            write_state(run, m, state)

        def _on_step(self) -> bool:
            return True

    return Checkpoint()


def _walk_again(model: Any, ckpt: dict[str, Any], loggers: Sequence[Any], where: Any) -> None:
    """Walk each env's open episode again from its reset; set PPO's last observation."""
    venv, starts = model.env, loggers[0].starts
    n = len(loggers)
    if len(venv.envs) != n or ckpt["episode_steps"].shape != (n,):
        raise RunError(f"{where}: the checkpoint's {len(ckpt['episode_steps'])} envs are not {n}")
    space = venv.observation_space
    last = np.zeros((n, *space.shape), dtype=space.dtype)  # as DummyVecEnv holds them
    for i, env in enumerate(venv.envs):  # each env's Monitor, around its logger
        if starts is not None:
            starts.next = int(ckpt["episode_index"][i])  # the open episode keeps its number
        obs, _ = env.reset()
        for k, a in enumerate(ckpt["episode_actions"][i, : int(ckpt["episode_steps"][i])]):
            obs, _, term, trunc, _ = env.step(a.numpy())
            if term or trunc:
                raise RunError(
                    f"{where}: env {i}'s open episode ended at step {k + 1} when walked "
                    "again: the env did not repeat itself"
                )
        last[i] = obs
    if starts is not None:
        starts.next = ckpt["started"]
    model._last_obs = last
    model._last_episode_starts = ckpt["episode_steps"].numpy() == 0


def restore(run: SB3Run, model: Any, ckpt: dict[str, Any] | None, loggers: Sequence[Any]) -> None:
    """Put a resumed PPO run back at the start of its checkpoint's rollout.

    Drops from ``trials.jsonl`` and ``holdout.jsonl`` what came after the
    checkpoint, walks each env's open episode again with its recorded actions
    (through the model's own envs), and sets PPO's last observations from them.

    :param loggers: the envs' episode loggers, in the order of the model's envs.
    :raises RunError: a checkpoint that does not fit the run, or an episode
        that does not walk again as it did (the env is not deterministic).
    """
    where = run.run_folder.dir
    trim_run(run, 0 if ckpt is None else ckpt["trials"])
    if ckpt is None:  # killed before the first rollout: a fresh start
        return
    try:
        model.policy.load_state_dict(ckpt["policy"])
        model.policy.optimizer.load_state_dict(ckpt["optimizer"])
    except (RuntimeError, KeyError, ValueError) as exc:
        raise RunError(f"{where}: the checkpoint's policy does not fit this run's") from exc
    _walk_again(model, ckpt, loggers, where)
    run.t0 = time.time() - ckpt["elapsed_s"]
    model.num_timesteps = ckpt["num_timesteps"]
    model._n_updates = ckpt["n_updates"]
    _set_random_states(ckpt)
