"""Test conditions of a gait, and its card: held-out results under each.

A gait is judged by how it holds up off the floor it was tuned on. Each
condition of :data:`CONDITIONS` (defined with the envs' presets,
:mod:`nao_walk_env.presets`) is a set of env keyword arguments laid over
the gait's own (a gait found with a controller extension keeps it); each is
run on the same held-out reset seeds (:func:`~nao_walk_runs.task.holdout_seed`,
odd, never a training seed), one episode per seed.

A card is walked on one or more evaluation sets: by default the three claim
sets (:data:`~nao_walk_runs.task.CLAIM_SETS`, seeds no search or selection
ever scores on, :func:`~nao_walk_runs.task.named_seed`), pooled per
condition. Each row of a gait with :data:`TARGETS` gets a status
(:func:`row_status`): ``met`` only when the 95 % interval clears the target,
``missed`` when it lies wholly on the wrong side, otherwise ``not shown``.

``nao-walk card NAME|best.json`` prints the card;
``docs/results/gaits/`` holds the shipped gaits' cards.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nao_walk_env.config import controller_keys
from nao_walk_env.presets import CONDITIONS

from .backends import EnvRunner, make_backend
from .evaluation import evaluate_action, set_seeds
from .task import ENV_ID, summarize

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


#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Target:
    """What one row of a gait's card must show.

    :param no_fall: the no-fall count target as ``(k, n)`` (a rate of ``k / n``), or None.
    :param min_speed_mps: mean forward speed to reach (m/s), or None.
    :param max_drift_m: mean absolute sideways drift to stay below (m), or None.
    """

    no_fall: tuple[int, int] | None = None
    min_speed_mps: float | None = None
    max_drift_m: float | None = None

    def describe(self) -> str:
        """The target as the card prints it."""
        parts = []
        if self.no_fall is not None:
            parts.append(f">= {self.no_fall[0]}/{self.no_fall[1]}")
        if self.min_speed_mps is not None:
            parts.append(f">= {self.min_speed_mps:.2f} m/s")
        if self.max_drift_m is not None:
            parts.append(f"drift < {self.max_drift_m:.1f} m")
        return ", ".join(parts)


#: gait name -> condition -> target, on the claim sets (issue 20, item 5).
TARGETS: dict[str, dict[str, Target]] = {
    "default": {
        "flat": Target(no_fall=(59, 60), min_speed_mps=0.40),
        "physics": Target(no_fall=(57, 60)),
        "pushes": Target(no_fall=(54, 60)),
        "long": Target(no_fall=(57, 60), max_drift_m=1.0),
    },
    "fast": {"flat": Target(no_fall=(59, 60), min_speed_mps=0.58)},
    "rough": {
        "rough1": Target(no_fall=(54, 60), min_speed_mps=0.20),
        "long": Target(min_speed_mps=0.12),
    },
}

#: The statuses of a row with a target.
MET, MISSED, NOT_SHOWN = "met", "missed", "not shown"


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """The Wilson 95 % interval of a rate of ``k`` in ``n``.

    :param k: successes (0 <= k <= n).
    :param n: trials (>= 1).
    """
    from scipy.stats import binomtest  # here: the CLI imports this module for its parser

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def mean_interval(values: Sequence[float]) -> list[float] | None:
    """The normal 95 % interval of a mean, ``mean +- 1.96 sd / sqrt(n)`` (sample sd).

    :param values: the per-episode values.
    :return: ``[low, high]``; None for fewer than two values (no spread, nothing shown).
    """
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return None
    half = Z95 * float(v.std(ddof=1)) / math.sqrt(v.size)
    return [float(v.mean()) - half, float(v.mean()) + half]


def _status(ci: Sequence[float] | None, target: float, above: bool) -> str:
    """Met when the interval ``ci`` clears the target, missed when it lies wholly short.

    :param ci: ``[low, high]``, or None (no interval: not shown).
    :param target: the target value.
    :param above: whether the value must reach the target (else stay below it).
    """
    if ci is None:
        return NOT_SHOWN
    lo, hi = ci
    if above:
        return MET if lo >= target else MISSED if hi < target else NOT_SHOWN
    return MET if hi < target else MISSED if lo >= target else NOT_SHOWN


def row_status(row: Mapping[str, Any], target: Target) -> dict[str, str]:
    """The status of each part of a target, and of the row (``"row"``).

    The row is met when every part is, missed when any part is, else not shown.

    :param row: a pooled card row: ``no_fall``, ``episodes``, ``no_fall_ci95``,
        ``speed_ci95``, ``abs_drift_ci95``.
    :param target: the row's target.
    """
    parts: dict[str, str] = {}
    if target.no_fall is not None:
        rate = target.no_fall[0] / target.no_fall[1]
        parts["no_fall"] = _status(row["no_fall_ci95"], rate, True)
    if target.min_speed_mps is not None:
        parts["speed"] = _status(row["speed_ci95"], target.min_speed_mps, True)
    if target.max_drift_m is not None:
        parts["drift"] = _status(row["abs_drift_ci95"], target.max_drift_m, False)
    got = set(parts.values())
    parts["row"] = MISSED if MISSED in got else MET if got == {MET} else NOT_SHOWN
    return parts


def episodes_to_meet(k: int, n: int) -> int:
    """The fewest episodes, all without a fall, whose Wilson lower bound reaches ``k / n``.

    What a card needs per condition before a no-fall target can be "met" at all.

    :param k: the target count.
    :param n: of this many.
    """
    rate = k / n
    if rate >= 1.0:
        raise ValueError("a target rate of 1 is never cleared by an interval")
    # Wilson's lower bound of m/m is m / (m + z^2)
    return math.ceil(rate * Z95**2 / (1.0 - rate) - 1e-9)


def set_label(label: str | int) -> str:
    """The name of an evaluation set in a card: its name, or ``seed S``."""
    return label if isinstance(label, str) else f"seed {int(label)}"


def _set_summary(eps: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One evaluation set's summary (``summarize``'s keys and ``no_fall``)."""
    s = summarize([(e["reward"], e) for e in eps])
    return {**s, "no_fall": s["episodes"] - s["falls"]}


def pooled_row(per_set: Mapping[str, Sequence[Mapping[str, Any]]]) -> dict[str, Any]:
    """One condition's card row from its episodes per evaluation set.

    :param per_set: set label -> the set's per-episode rows (``evaluation_record``'s).
    :return: the pooled summary (``summarize``'s keys), ``no_fall`` with its Wilson
        interval, the speed and drift 95 % intervals of the mean (None for one
        episode), ``sets``
        (per-set summaries) and the pooled ``per_episode`` rows, in set order.
    """
    rows = [e for eps in per_set.values() for e in eps]
    pooled = summarize([(e["reward"], e) for e in rows])
    k = pooled["episodes"] - pooled["falls"]
    return {
        **pooled,
        "no_fall": k,
        "no_fall_ci95": list(wilson_interval(k, pooled["episodes"])),
        "speed_ci95": mean_interval([e["mean_forward_speed_mps"] for e in rows]),
        "abs_drift_ci95": mean_interval([abs(e["sideways_drift_m"]) for e in rows]),
        "sets": {name: _set_summary(eps) for name, eps in per_set.items()},
        "per_episode": rows,
    }


def gait_card(
    x: Sequence[float],
    base_kwargs: Mapping[str, Any] | None = None,
    conditions: Sequence[str] = tuple(CONDITIONS),
    episodes: int = 20,
    seed: int = 123,
    *,
    sets: Sequence[str | int] | None = None,
    targets: Mapping[str, Target] | None = None,
    backend: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
    env_id: str = ENV_ID,
) -> dict[str, dict[str, Any]]:
    """Held-out results of one gait under each condition, pooled over evaluation sets.

    :param x: the gait's normalized 17 parameters.
    :param base_kwargs: the gait's own env kwargs (e.g. a controller extension);
        each condition's kwargs are laid over them.
    :param conditions: names of :data:`CONDITIONS`, in the card's order.
    :param episodes: held-out episodes per condition and set.
    :param seed: the evaluation seed when ``sets`` is None (one set).
    :param sets: the evaluation sets: names of :data:`~nao_walk_runs.task.EVAL_SETS`
        or int evaluation seeds (the same reset seeds in every condition).
    :param targets: condition -> target (a gait's :data:`TARGETS`); rows with one
        get ``target`` and ``status``.
    :param backend: ``serial``, ``process`` or ``ray``.
    :param workers: workers per condition.
    :param ray_address: Ray cluster address.
    :param env_id: the env (``NaoWalk-v0``, the shipped gaits', or ``NaoWalk-v1``).
    :return: condition name -> :func:`pooled_row` plus ``"env_kwargs"``.
    """
    labels = list(sets) if sets is not None else [seed]
    seeds = {set_label(s): set_seeds(s, episodes) for s in labels}
    flat = [r for ss in seeds.values() for r in ss]
    out: dict[str, dict[str, Any]] = {}
    for name in check_conditions(list(conditions)):
        kw = {**dict(base_kwargs or {}), **CONDITIONS[name][0]}
        runner = EnvRunner(dict(kw), env_id)
        with make_backend(backend, runner, workers, ray_address=ray_address) as be:
            eps = evaluate_action(x, kw, flat, be)["per_episode"]
        per_set, i = {}, 0
        for label, ss in seeds.items():
            per_set[label], i = eps[i : i + len(ss)], i + len(ss)
        row: dict[str, Any] = {"env_kwargs": kw, **pooled_row(per_set)}
        target = (targets or {}).get(name)
        if target is not None:
            row["target"] = target.describe()
            row["status"] = row_status(row, target)
        out[name] = row
    return out


def _ci(ci: Sequence[float] | None, digits: int) -> str:
    """A mean's 95 % interval as a card cell shows it (nothing without one)."""
    return "" if ci is None else f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def card_rows(card: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The card as markdown table rows (header included).

    Speed and drift cells carry the 95 % interval of their mean (from two episodes on).
    """
    rows = [
        "| condition | no fall | per set | 95 % interval | distance (m) | speed (m/s) "
        "| abs. drift (m) | target | status |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in card.items():
        n = int(r["episodes"])
        per = ", ".join(f"{s['no_fall']}/{s['episodes']}" for s in r["sets"].values())
        lo, hi = r["no_fall_ci95"]
        status = r["status"]["row"] if "status" in r else ""
        rows.append(
            f"| {name}: {CONDITIONS[name][1]} | {r['no_fall']}/{n} | {per} "
            f"| [{lo:.2f}, {hi:.2f}] "
            f"| {r['distance_mean_m']:.2f} +- {r['distance_std_m']:.2f} "
            f"| {r['speed_mean_mps']:.3f} +- {r['speed_std_mps']:.3f}{_ci(r['speed_ci95'], 3)} "
            f"| {r['abs_drift_mean_m']:.2f}{_ci(r['abs_drift_ci95'], 2)} "
            f"| {r.get('target', '')} | {status} |"
        )
    return rows
