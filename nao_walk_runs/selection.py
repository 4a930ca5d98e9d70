"""Choosing apart from judging: no choice is ever made on a claim set.

A study chooses (a run among runs, a gait among candidates, a setting among
settings, the start over a search's answer) on the ``validation`` set or on a
search's own held-out seeds, and claims on the claim sets (``claim1``...
``claim3``, :data:`nao_walk_runs.task.CLAIM_SETS`), which no choice touched.
The claim sets' reset seeds are recognizable by construction
(:func:`nao_walk_runs.task.named_seed`: at or above ``2**31``, odd, and their
set's residue modulo 8), so every chooser of the tooling checks its evidence
here, by set label and by reset seed, and refuses claim-set evidence with one
:class:`SelectionError`, whatever the label says.

- :func:`named_set_of`: the named set a reset seed belongs to, or None.
- :func:`check_choosable`: refuse evidence from a claim set.
- :func:`choose`: the best of scored candidates, the evidence checked first.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Mapping
from typing import Any, TypeVar

from .task import CLAIM_SETS, EVAL_SETS, NAMED_SEED_BASE

K = TypeVar("K", bound=Hashable)


class SelectionError(ValueError):
    """A choice asked to rest on a claim set (one line; exit code 2 at the command line)."""


def named_set_of(reset_seed: int) -> str | None:
    """The named evaluation set whose seeds ``reset_seed`` is one of, by construction.

    :param reset_seed: a reset seed.
    :return: a name of :data:`~nao_walk_runs.task.EVAL_SETS`, or None (a training
        or held-out seed: below ``2**31``, or even).
    """
    s = int(reset_seed)
    if s < NAMED_SEED_BASE or s >= 2 * NAMED_SEED_BASE or s % 2 == 0:
        return None
    return EVAL_SETS[(s % 8 - 1) // 2]


def check_choosable(
    labels: Iterable[str | int] = (), reset_seeds: Iterable[int] = (), what: str = "a choice"
) -> None:
    """Refuse to choose on a claim set: by a set label, or by a reset seed of one.

    :param labels: the evaluation sets the evidence was walked on (names or
        evaluation seeds).
    :param reset_seeds: the evidence's reset seeds.
    :param what: what is being chosen, for the message.
    :raises SelectionError: any label is a claim set, or any reset seed a claim set's.
    """
    bad = sorted({str(lab) for lab in labels if lab in CLAIM_SETS})
    if not bad:
        bad = sorted({n for s in reset_seeds if (n := named_set_of(s)) in CLAIM_SETS})
    if bad:
        raise SelectionError(
            f"{what} would rest on the claim set(s) {', '.join(bad)}: claim sets carry "
            "claims, choices are made on the validation set (or a search's held-out seeds)"
        )


def choose(
    scores: Mapping[K, Any],
    key: Callable[[Any], Any] = lambda v: v,
    *,
    labels: Iterable[str | int] = (),
    reset_seeds: Iterable[int] = (),
    what: str = "a choice",
) -> K:
    """The candidate of highest ``key(score)``, after checking the evidence (first wins ties).

    :param scores: candidate -> its score (in the order that breaks ties).
    :param key: the score's sort key.
    :param labels: the evaluation sets the scores were walked on.
    :param reset_seeds: the scores' reset seeds.
    :param what: what is being chosen, for the message.
    :raises SelectionError: the evidence is from a claim set.
    :raises ValueError: no candidate.
    """
    check_choosable(labels, reset_seeds, what)
    if not scores:
        raise ValueError(f"{what}: no candidate to choose from")
    return max(scores, key=lambda c: key(scores[c]))


def card_evidence(card: Mapping[str, Any]) -> tuple[list[str | int], list[int]]:
    """The set labels and reset seeds a gait card (condition -> row) was walked on.

    :param card: a card of :func:`nao_walk_runs.conditions.gait_card` (rows may carry
        ``sets`` and ``per_episode``).
    """
    labels: list[str | int] = []
    seeds: list[int] = []
    for row in card.values():
        if not isinstance(row, Mapping):
            continue
        labels += list(row.get("sets") or {})
        seeds += [int(e["reset_seed"]) for e in row.get("per_episode") or () if "reset_seed" in e]
    return labels, seeds
