"""Test conditions of a gait, and its card: held-out results under each.

A gait is judged by how it holds up off the floor it was tuned on. Each
condition of :data:`CONDITIONS` (defined with the envs' presets,
:mod:`nao_walk_env.presets`) is a set of env keyword arguments laid over
the gait's own (a gait found with a controller extension keeps it); each is
run on the same held-out reset seeds (:func:`~nao_walk_runs.task.holdout_seed`,
odd, never a training seed), one episode per seed.

``nao-walk card NAME|best.json`` prints the card;
``docs/results/gaits/`` holds the shipped gaits' cards.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from nao_walk_env.config import controller_keys
from nao_walk_env.presets import CONDITIONS

from .backends import EnvRunner, make_backend
from .evaluation import evaluate_action, holdout_seeds

#: Env kwargs that define the controller (beyond the paper's, when set), which
#: a gait keeps in every condition; all other kwargs of a run (its training
#: distribution) are replaced by the condition's. The flat keywords of
#: :class:`~nao_walk_env.config.ControllerConfig`, derived from its fields.
CONTROLLER_KEYS = frozenset(controller_keys())


def controller_kwargs(env_kwargs: Mapping[str, Any] | None) -> dict[str, Any]:
    """The :data:`CONTROLLER_KEYS` entries of a run's env kwargs (its gait's controller)."""
    return {k: v for k, v in (env_kwargs or {}).items() if k in CONTROLLER_KEYS}


def check_conditions(names: Sequence[str]) -> list[str]:
    """The names, checked against :data:`CONDITIONS`.

    :raises ValueError: an unknown name (the message lists the known ones).
    """
    out = []
    for n in names:
        if n not in CONDITIONS:
            raise ValueError(f"unknown condition {n!r}; known: {', '.join(CONDITIONS)}")
        out.append(n)
    if not out:
        raise ValueError("no condition given")
    return out


def gait_card(
    x: Sequence[float],
    base_kwargs: Mapping[str, Any] | None = None,
    conditions: Sequence[str] = tuple(CONDITIONS),
    episodes: int = 20,
    seed: int = 123,
    *,
    backend: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
) -> dict[str, dict[str, Any]]:
    """Held-out results of one gait under each condition.

    :param x: the gait's normalized 17 parameters.
    :param base_kwargs: the gait's own env kwargs (e.g. a controller extension);
        each condition's kwargs are laid over them.
    :param conditions: names of :data:`CONDITIONS`, in the card's order.
    :param episodes: held-out episodes per condition.
    :param seed: the evaluation seed (the same held-out seeds in every condition).
    :param backend: ``serial``, ``process`` or ``ray``.
    :param workers: workers per condition.
    :param ray_address: Ray cluster address.
    :return: condition name -> :func:`~nao_walk_runs.evaluation.report` plus
        ``"env_kwargs"``.
    """
    seeds = holdout_seeds(seed, episodes)
    out: dict[str, dict[str, Any]] = {}
    for name in check_conditions(list(conditions)):
        kw = {**dict(base_kwargs or {}), **CONDITIONS[name][0]}
        runner = EnvRunner(dict(kw))
        with make_backend(backend, runner, workers, ray_address=ray_address) as be:
            res = evaluate_action(x, kw, seeds, be)
        out[name] = {"env_kwargs": kw, **res}
    return out


def card_rows(card: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The card as markdown table rows (header included)."""
    rows = [
        "| condition | no fall | distance (m) | speed (m/s) | abs. drift (m) |",
        "|---|---|---|---|---|",
    ]
    for name, r in card.items():
        n = int(r["episodes"])
        ok = n - int(r["falls"])
        rows.append(
            f"| {name}: {CONDITIONS[name][1]} | {ok}/{n} "
            f"| {r['distance_mean_m']:.2f} +- {r['distance_std_m']:.2f} "
            f"| {r['speed_mean_mps']:.3f} +- {r['speed_std_mps']:.3f} "
            f"| {r['abs_drift_mean_m']:.2f} |"
        )
    return rows
