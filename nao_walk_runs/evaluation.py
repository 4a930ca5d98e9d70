"""Held-out evaluation: a gait (or a policy) over reset seeds no search used.

Every figure nao-walk reports as a result comes from here: the success rate
(no fall), distance, speed and drift over ``N`` held-out reset seeds
(:func:`nao_walk_runs.task.holdout_seed`, odd, so never a training seed),
with their spread; or over a named evaluation set (:func:`named_seeds`:
the validation set and the claim sets, which no search scores on).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .backends import Backend, EnvRunner, Job, make_backend
from .task import ENV_ID, EPISODE_KEYS, holdout_seed, named_seed, summarize


def holdout_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds of ``episodes`` held-out episodes for evaluation seed ``seed``."""
    return [holdout_seed(seed, j) for j in range(int(episodes))]


def named_seeds(name: str, episodes: int) -> list[int]:
    """The reset seeds of the first ``episodes`` episodes of the named evaluation set ``name``.

    :param name: one of :data:`nao_walk_runs.task.EVAL_SETS` (``validation``, ``claim1``...).
    :param episodes: number of episodes.
    :raises ValueError: an unknown set name.
    """
    return [named_seed(name, j) for j in range(int(episodes))]


def set_seeds(label: str | int, episodes: int) -> list[int]:
    """The reset seeds of one evaluation set: a named set, or an evaluation seed's held-out seeds.

    :param label: a name of :data:`nao_walk_runs.task.EVAL_SETS`, or an int evaluation
        seed (:func:`holdout_seeds`).
    :param episodes: number of episodes.
    """
    if isinstance(label, str):
        return named_seeds(label, episodes)
    return holdout_seeds(int(label), episodes)


def episode_row(reset_seed: int, reward: float, info: Mapping[str, Any]) -> dict[str, Any]:
    """The per-episode entry of an evaluation report."""
    return {"reset_seed": int(reset_seed), "reward": float(reward)} | {
        k: info.get(k) for k in EPISODE_KEYS
    }


def evaluation_record(
    seeds: Sequence[int], episodes: Sequence[tuple[float, Mapping[str, Any]]]
) -> dict[str, Any]:
    """An evaluation's record: its summary figures plus per-episode rows.

    What a held-out evaluation logs (``holdout.jsonl``) and ``nao-walk evaluate
    --json`` writes.

    :param seeds: the reset seeds.
    :param episodes: ``(reward, info)`` of each, in order.
    """
    return {
        **summarize(episodes),
        "per_episode": [episode_row(s, r, i) for s, (r, i) in zip(seeds, episodes, strict=True)],
    }


def evaluate_action(
    x: Sequence[float],
    env_kwargs: Mapping[str, Any],
    seeds: Sequence[int],
    backend: Backend | None = None,
    *,
    env_id: str = ENV_ID,
    backend_name: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Run one gait on each reset seed (one episode each) and summarize.

    :param x: the normalized 17 parameters.
    :param env_kwargs: env keyword arguments.
    :param seeds: reset seeds.
    :param backend: a running backend to use (its env kwargs must be ``env_kwargs``);
        else one is made and closed.
    :param env_id: the env id.
    :param backend_name: backend to make when ``backend`` is None.
    :param workers: its workers.
    :param ray_address: Ray cluster address.
    """
    a = np.asarray(x, dtype=np.float32)
    jobs = [Job(j, a, int(s)) for j, s in enumerate(seeds)]
    if backend is not None:
        results = backend.run(jobs)
    else:
        runner = EnvRunner(dict(env_kwargs), env_id)
        with make_backend(backend_name, runner, workers, ray_address=ray_address) as be:
            results = be.run(jobs)
    return evaluation_record(seeds, [(r.reward, r.info) for r in results])


def evaluate_policy(
    act: Callable[[np.ndarray], np.ndarray],
    env: Any,
    seeds: Sequence[int],
) -> dict[str, Any]:
    """Run a policy (observation -> action) on each reset seed of a one-step env.

    :param act: the deterministic policy.
    :param env: a NaoWalk-v0 env (one step per episode).
    :param seeds: reset seeds.
    """
    eps = []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        _, reward, _, _, info = env.step(np.asarray(act(obs), dtype=np.float32))
        eps.append((float(reward), dict(info)))
    return evaluation_record(seeds, eps)
