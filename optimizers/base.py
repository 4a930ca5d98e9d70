"""The ask/tell contract every optimizer plugin implements.

An optimizer proposes batches of normalized candidates (``ask``), receives the
trials' results back (``tell``) and reports whether it is finished (``done``)
and its best individual (``best``). It is maximizing: larger fitness is better.

Options are a typed dataclass (``Optimizer.Options``) whose fields carry a
default and a ``metadata["doc"]`` line, so ``nao-walk optimizers`` can list
them and the CLI can validate ``--options JSON`` before anything is written.

Every optimizer draws its random numbers from a private
:class:`numpy.random.Generator` seeded from the run seed, so ask/tell is
deterministic: the state is restored by replaying the trial log through a fresh
optimizer of the same seed and options (:func:`replay`). Replayed candidates
are checked bit for bit against the logged ones.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from nao_walk_env.params import N_PARAMS

#: Dimension of the search space (the paper's 17-parameter individual).
DIM = N_PARAMS


def option(default: Any, doc: str) -> Any:
    """Declare an optimizer option: a dataclass field with a default and a doc line.

    :param default: the default value (immutable).
    :param doc: one line shown by ``nao-walk optimizers``.
    """
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class TrialResult:
    """What one trial returned: the env's reward and its info dict (JSON types)."""

    reward: float
    info: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly form ``{"reward": ..., "info": {...}}``."""
        return {"reward": float(self.reward), "info": dict(self.info)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrialResult:
        """Inverse of :meth:`to_json`.

        :param data: a mapping with ``reward`` and ``info``.
        """
        return cls(reward=float(data["reward"]), info=dict(data["info"]))


class OptionsError(ValueError):
    """Unknown option name or a value of the wrong type."""


class ReplayMismatch(RuntimeError):
    """Replaying a trial log did not reproduce the logged candidates or fitness."""


@dataclass(frozen=True)
class BaseOptions:
    """Options shared by every optimizer (none yet; subclasses add fields)."""


def options_from_dict(cls: type, values: Mapping[str, Any] | None) -> Any:
    """Build an options dataclass from a JSON mapping, checking names and types.

    :param cls: the options dataclass.
    :param values: user values; missing names take their defaults.
    :raises OptionsError: unknown name or a value of the wrong type.
    """
    values = dict(values or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise OptionsError(
            f"unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(fields)) or 'none'}"
        )
    out = {}
    for name, value in values.items():
        default = fields[name].default
        out[name] = _coerce(name, value, default)
    return cls(**out)


def _coerce(name: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise OptionsError(f"option {name} must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise OptionsError(f"option {name} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise OptionsError(f"option {name} must be a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise OptionsError(f"option {name} must be a string, got {value!r}")
        return value
    return value


def describe_options(cls: type) -> list[dict[str, Any]]:
    """List an options dataclass: name, type, default and doc of each field.

    :param cls: the options dataclass.
    """
    return [
        {
            "name": f.name,
            "type": type(f.default).__name__,
            "default": f.default,
            "doc": f.metadata.get("doc", ""),
        }
        for f in dataclasses.fields(cls)
    ]


class Optimizer:
    """Base class of the ask/tell contract (maximizing).

    Subclasses set ``Options`` and implement :meth:`_ask` and :meth:`_tell`;
    they may override :meth:`fitness` (default: the env's reward),
    :meth:`state_dict` and :meth:`report`.

    :param seed: run seed; the private generator is derived from it.
    :param budget: total number of trials the optimizer may ask for.
    :param options: an ``Options`` instance or a JSON mapping of option values.
    """

    Options: ClassVar[type] = BaseOptions
    #: One line shown by ``nao-walk optimizers`` (defaults to the docstring's first line).
    summary: ClassVar[str] = ""

    def __init__(
        self,
        seed: int = 0,
        budget: int = 1000,
        options: Any = None,
    ) -> None:
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise OptionsError(f"budget must be a positive integer, got {budget!r}")
        if not isinstance(options, self.Options):
            options = options_from_dict(self.Options, options)
        self.options = options
        self.seed = int(seed)
        self.budget = budget
        self.dim = DIM
        # Private generator: never the global np.random. Spawn key 0 is the
        # optimizer's; runs.trial_seed uses spawn key 1 for reset seeds.
        self.rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(0,)))
        self.n_asked = 0
        self.n_told = 0
        self.generation = 0
        self._pending: np.ndarray | None = None
        self._best_x: np.ndarray | None = None
        self._best_fitness = -math.inf
        self._best_result: TrialResult | None = None
        self._best_trial: int | None = None
        self.validate()

    # -- to implement --------------------------------------------------------
    def validate(self) -> None:
        """Check option values; raise :class:`OptionsError` on a bad one."""

    def _ask(self, max_n: int) -> np.ndarray:
        """Return at most ``max_n`` candidates, shape ``(n, 17)``, float64 in [-1, 1]."""
        raise NotImplementedError

    def _tell(
        self, candidates: np.ndarray, results: list[TrialResult], fitness: np.ndarray
    ) -> None:
        """Update the state with one asked batch and its fitness values."""
        raise NotImplementedError

    def _stopped(self) -> bool:
        """True when the optimizer ends before its budget (e.g. no restarts left)."""
        return False

    # -- the contract -------------------------------------------------------
    def ask(self) -> np.ndarray:
        """Propose the next batch of normalized candidates.

        :return: float32 array of shape ``(n, 17)`` in ``[-1, 1]``, ``n >= 1``.
        :raises RuntimeError: when :meth:`done` or a batch is still pending.
        """
        if self._pending is not None:
            raise RuntimeError("ask() called twice without tell()")
        if self.done():
            raise RuntimeError("ask() called on a finished optimizer")
        x = np.asarray(self._ask(self.budget - self.n_asked), dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim or not 1 <= len(x) <= self.budget - self.n_asked:
            raise RuntimeError(f"{type(self).__name__}._ask returned shape {x.shape}")
        x = np.clip(x, -1.0, 1.0).astype(np.float32)
        self._pending = x
        self.n_asked += len(x)
        return x.copy()

    def tell(self, candidates: np.ndarray, results: Sequence[TrialResult]) -> list[float]:
        """Return the results of the last asked batch, in the asked order.

        :param candidates: the array :meth:`ask` returned (checked for equality).
        :param results: one :class:`TrialResult` per candidate.
        :return: the fitness of each candidate (as this optimizer defines it).
        """
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask()")
        cand = np.asarray(candidates, dtype=np.float32)
        if cand.shape != self._pending.shape or not np.array_equal(cand, self._pending):
            raise ValueError("tell() candidates differ from the ones ask() returned")
        results = list(results)
        if len(results) != len(cand):
            raise ValueError(f"tell() got {len(results)} results for {len(cand)} candidates")
        fit = np.asarray(self.fitness(results), dtype=np.float64)
        fit = np.where(np.isfinite(fit), fit, -1e9)
        self._pending = None
        self._tell(cand.astype(np.float64), results, fit)
        first = self.n_told
        self.n_told += len(cand)
        self.generation += 1
        self._update_best(cand, results, fit, first)
        return [float(f) for f in fit]

    def done(self) -> bool:
        """True when the budget is spent or the optimizer has stopped."""
        return self.n_asked >= self.budget or self._stopped()

    def best(self) -> tuple[np.ndarray, float, TrialResult | None]:
        """The best candidate so far: ``(normalized float32 (17,), fitness, result)``."""
        if self._best_x is None:
            raise RuntimeError("best() before any tell()")
        return self._best_x.copy(), self._best_fitness, self._best_result

    @property
    def best_trial(self) -> int | None:
        """Global trial index of :meth:`best` (0-based), or None before any tell."""
        return self._best_trial

    def fitness(self, results: Sequence[TrialResult]) -> np.ndarray:
        """Fitness of a batch (maximized). Default: the env's reward.

        :param results: the batch's trial results.
        """
        return np.array([r.reward for r in results], dtype=np.float64)

    def _update_best(
        self, cand: np.ndarray, results: list[TrialResult], fit: np.ndarray, first: int
    ) -> None:
        """Track the best-ever candidate (strictly better replaces; ties keep the first)."""
        i = int(np.argmax(fit))
        if fit[i] > self._best_fitness:
            self._best_fitness = float(fit[i])
            self._best_x = cand[i].copy()
            self._best_result = results[i]
            self._best_trial = first + i

    def state_dict(self) -> dict[str, Any]:
        """JSON summary of the state, written in checkpoints and compared on resume."""
        return {
            "n_asked": self.n_asked,
            "n_told": self.n_told,
            "generation": self.generation,
            "best_fitness": None if self._best_x is None else self._best_fitness,
            "best_trial": self._best_trial,
            "rng": _jsonable(self.rng.bit_generator.state),
        }

    def report(self) -> dict[str, Any]:
        """Optimizer-specific figures for ``summary.md`` (JSON types)."""
        return {}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    return obj


def replay(
    optimizer: Optimizer,
    records: Iterable[Mapping[str, Any]],
    on_told: Callable[[Optimizer], None] | None = None,
) -> tuple[list[Mapping[str, Any]], np.ndarray | None]:
    """Replay logged trials through a fresh optimizer (resume by replay).

    Each asked batch must be fully present in ``records`` (keyed by ``trial``);
    replay stops at the first batch that is not. The replayed candidates must
    match the logged ``normalized`` values bit for bit (float32) and the
    recomputed fitness must match the logged ``fitness``.

    :param optimizer: a fresh optimizer of the logged seed, budget and options.
    :param records: trial records with ``trial``, ``normalized``, ``reward``,
        ``info`` and ``fitness``.
    :param on_told: called with the optimizer after each replayed ``tell``
        (before the next ``ask``), e.g. to compare its state with a checkpoint.
    :return: ``(consumed, pending)``: the records told, in trial order, and the
        candidates of the first batch not fully logged (asked, not yet told;
        the caller evaluates its missing trials and tells), or None when the
        optimizer is done.
    :raises ReplayMismatch: when the log was not produced by this optimizer.
    """
    by_index = {int(r["trial"]): r for r in records}
    used: list[Mapping[str, Any]] = []
    while not optimizer.done():
        start = optimizer.n_asked
        # Peek: do we have this whole batch? We must ask to know its size.
        cand = optimizer.ask()
        idx = range(start, start + len(cand))
        if not all(i in by_index for i in idx):
            # Leave the batch pending: the caller evaluates the missing trials.
            return used, cand
        batch = [by_index[i] for i in idx]
        check_candidates(cand, batch, start)
        results = [TrialResult(float(r["reward"]), dict(r["info"])) for r in batch]
        fit = optimizer.tell(cand, results)
        for i, (f, r) in enumerate(zip(fit, batch, strict=True)):
            if "fitness" in r and r["fitness"] is not None and float(r["fitness"]) != f:
                raise ReplayMismatch(
                    f"trial {start + i}: replayed fitness {f!r} differs from logged "
                    f"{r['fitness']!r}"
                )
        used.extend(batch)
        if on_told is not None:
            on_told(optimizer)
    return used, None


def check_candidates(cand: np.ndarray, records: Sequence[Mapping[str, Any]], start: int) -> None:
    """Assert that asked candidates equal the logged ones bit for bit.

    :param cand: the candidates just asked, float32 ``(n, 17)``.
    :param records: the logged records of the same trials.
    :param start: global index of the first one (for the message).
    :raises ReplayMismatch: on any difference.
    """
    logged = np.asarray([r["normalized"] for r in records], dtype=np.float32)
    if logged.shape != cand.shape or not np.array_equal(
        logged.view(np.uint32), cand.astype(np.float32).view(np.uint32)
    ):
        bad = start
        if logged.shape == cand.shape:
            rows = np.nonzero(np.any(logged != cand, axis=1))[0]
            bad = start + int(rows[0]) if len(rows) else start
        raise ReplayMismatch(
            f"replayed candidate of trial {bad} differs from the logged one: the trial log "
            "was written by a different optimizer version, seed or options"
        )
