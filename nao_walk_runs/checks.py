"""Checks of a run's settings that every driver shares, made before any file exists.

The backend and its workers, the held-out settings and the env's keyword
arguments of a run or a comparison: each check raises one
:class:`~nao_walk_runs.errors.RunError` naming what is wrong (the command line
prints it as one line), so bad input fails before a run folder is created.
The drivers build the rest of a config themselves
(:func:`nao_walk_runs.driver.prepare_config`, the SB3 drivers' own).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from .backends import BACKENDS, import_ray
from .errors import RunError
from .task import ENV_ID, is_count


def check_backend(backend: str, workers: int) -> None:
    """Validate a backend name and worker count (a run's or a comparison's).

    :param backend: one of :data:`nao_walk_runs.backends.BACKENDS` (``ray`` is imported).
    :param workers: episodes (or runs) at once.
    :raises RunError: unknown backend, or a non-positive worker count.
    :raises ImportError: ``ray`` without Ray installed.
    """
    if backend not in BACKENDS:
        raise RunError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend == "ray":
        import_ray()
    if not is_count(workers):
        raise RunError(f"workers must be a positive integer, got {workers!r}")


def check_holdout(holdout: int, holdout_every: int | None) -> None:
    """Validate held-out settings.

    :param holdout: held-out episodes per evaluation (0: none).
    :param holdout_every: evaluation period in training episodes (None: at the end only).
    :raises RunError: negative count, or a non-positive period.
    """
    if not is_count(holdout, 0):
        raise RunError(f"holdout must be an integer >= 0, got {holdout!r}")
    if holdout_every is not None and not is_count(holdout_every):
        raise RunError(f"holdout every must be a positive integer, got {holdout_every!r}")


def check_env_kwargs(env_kwargs: Mapping[str, Any], env_id: str = ENV_ID) -> None:
    """Build and close the env once, so bad keyword arguments fail before any file exists.

    :param env_kwargs: the env's keyword arguments.
    :param env_id: the env id.
    :raises RunError: the env rejects them.
    """
    import gymnasium as gym

    try:
        env = gym.make(env_id, **dict(env_kwargs))
    except Exception as exc:
        raise RunError(f"bad env kwargs {json.dumps(dict(env_kwargs))}: {exc}") from exc
    env.close()
