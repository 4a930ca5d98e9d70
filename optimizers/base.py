"""The ask/tell contract every optimizer implements (env-agnostic: numpy only).

An optimizer proposes batches of candidates in a box ``[lower, upper]``
(``ask``), receives the trials' results back (``tell``) and reports whether it
is finished (``done``), its best evaluated candidate (``best``) and the point
it would deploy now (``recommend``). It is maximizing: larger is better.

A trial's result is a :class:`TrialResult`: ``value`` (the figure to maximize:
an env's reward, or ``-f(x)`` for a function to minimize), optional named
``metrics`` an optimizer may use, and an opaque ``info`` mapping carried for
reports and never read by an optimizer. Metric names the built-ins understand:

- ``"distance"``: eq. (8)'s ``d_i`` (``paper-es``; ``value`` when absent);
- ``"penalty"``: eq. (8)'s ``c1 |d_iy| + c2 sum_t |g_iy| dt``, already weighted
  by whoever supplies it, ``>= 0`` (``paper-es``; 0 when absent).

A problem that gives no metrics is scored by ``value`` alone.

Non-finite numbers: a trial whose ``value`` or any metric is NaN or infinite
is *invalid*. Its fitness is :data:`FLOOR` (``-1e9``); every comparison ranks
valid trials first, so an invalid trial never becomes ``best()`` (or a
``paper-es`` parent) ahead of a valid one, whatever the valid one's fitness.
Optimizers only see cleaned numbers: an invalid trial reaches ``fitness`` and
``_tell`` with its non-finite entries replaced by ``FLOOR`` and is flagged in
``self._valid`` (bool array of the batch).

Coordinates: internally every optimizer works in the unit box ``[-1, 1]^dim``
(``_ask`` returns unit-box points, ``_tell`` receives them); the base class maps
them affinely to and from the user's ``[lower, upper]``, so step sizes such as
``paper-es``'s ``sigma`` or ``cma``'s ``sigma0`` are in units of the box's
half-width. With the default bounds ``(-1, 1)`` the mapping is the identity
exactly (no arithmetic at all). Everything is float64.

Options are a typed dataclass (``Optimizer.Options``) whose fields carry a
default and a ``metadata["doc"]`` line (:func:`option`), so a CLI can list them
(:func:`describe_options`) and validate a JSON mapping before anything runs
(:func:`options_from_dict`).

Every optimizer draws its random numbers from a private
:class:`numpy.random.Generator` seeded from the seed (``SeedSequence(seed,
spawn_key=(0,))``), so ask/tell is deterministic: the state is restored by
replaying a trial log through a fresh optimizer of the same arguments
(:func:`replay`). Replayed candidates are checked bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import Any, ClassVar

import numpy as np

#: Fitness of an invalid (non-finite) trial.
FLOOR = -1e9


def option(default: Any, doc: str) -> Any:
    """Declare an optimizer option: a dataclass field with a default and a doc line.

    A default of ``None`` declares a "number or None" option (annotate it
    ``float | None``).

    :param default: the default value (immutable).
    :param doc: one line shown by option listings.
    """
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class TrialResult:
    """What one trial returned.

    :param value: the figure to maximize (an env's reward, or ``-f(x)``).
    :param metrics: optional named figures an optimizer may use (see the module doc).
    :param info: opaque JSON-friendly data for reports; never read by optimizers.
    """

    value: float
    metrics: Mapping[str, float] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(
            self, "metrics", {str(k): float(v) for k, v in dict(self.metrics).items()}
        )
        object.__setattr__(self, "info", dict(self.info))

    @property
    def finite(self) -> bool:
        """True when ``value`` and every metric are finite."""
        return math.isfinite(self.value) and all(math.isfinite(v) for v in self.metrics.values())

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly form ``{"value": ..., "metrics": {...}, "info": {...}}``."""
        return {"value": self.value, "metrics": dict(self.metrics), "info": dict(self.info)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrialResult:
        """Inverse of :meth:`to_json` (``metrics`` and ``info`` may be missing).

        :param data: a mapping with ``value`` and optionally ``metrics`` and ``info``.
        """
        return cls(
            value=float(data["value"]),
            metrics=dict(data.get("metrics") or {}),
            info=dict(data.get("info") or {}),
        )


class OptionsError(ValueError):
    """Unknown option name, a value of the wrong type, or a bad constructor argument."""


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
    if values is not None and not isinstance(values, Mapping):
        raise OptionsError(f"options must be a mapping or {cls.__name__}, got {values!r}")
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
    if default is None:  # "float or None"
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise OptionsError(f"option {name} must be a number or null, got {value!r}")
        return float(value)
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
            "type": "float | None" if f.default is None else type(f.default).__name__,
            "default": f.default,
            "doc": f.metadata.get("doc", ""),
        }
        for f in dataclasses.fields(cls)
    ]


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def _bound(v: Any, dim: int, what: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise OptionsError(f"{what} bound must be a number or an array of {dim}") from exc
    if a.ndim == 0:
        a = np.full(dim, float(a))
    if a.shape != (dim,):
        raise OptionsError(f"{what} bound must be a scalar or of shape ({dim},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise OptionsError(f"{what} bound must be finite")
    return a.copy()


class Optimizer:
    """Base class of the ask/tell contract (maximizing).

    Subclasses set ``Options`` and implement :meth:`_ask` and :meth:`_tell`
    (unit-box coordinates); they may override :meth:`validate`,
    :meth:`fitness` (default: ``value``), :meth:`_recommend_unit`,
    :meth:`_stopped`, :meth:`state_dict` and :meth:`report`.

    :param dim: dimension of the search space (``>= 1``).
    :param seed: seed (``>= 0``); the private generator is derived from it.
    :param budget: total number of trials the optimizer may ask for.
    :param options: an ``Options`` instance or a JSON mapping of option values.
    :param bounds: ``(low, high)``, each a scalar or an array of shape ``(dim,)``,
        finite, ``low < high`` everywhere.
    :param x0: None or a start point of shape ``(dim,)`` inside the bounds
        (used by optimizers that start from a point, e.g. ``cma``).
    :raises OptionsError: on any bad argument.
    """

    Options: ClassVar[type] = BaseOptions
    #: One line shown by option listings (defaults to the docstring's first line).
    summary: ClassVar[str] = ""

    def __init__(
        self,
        dim: int,
        seed: int = 0,
        budget: int = 1000,
        options: Any = None,
        bounds: Any = (-1.0, 1.0),
        x0: Any = None,
    ) -> None:
        if not _is_int(dim) or dim < 1:
            raise OptionsError(f"dim must be a positive integer, got {dim!r}")
        if not _is_int(seed) or seed < 0:
            raise OptionsError(f"seed must be a non-negative integer, got {seed!r}")
        if not _is_int(budget) or budget < 1:
            raise OptionsError(f"budget must be a positive integer, got {budget!r}")
        self.dim = int(dim)
        self.seed = int(seed)
        self.budget = int(budget)
        if bounds is None:
            bounds = (-1.0, 1.0)
        if isinstance(bounds, str | bytes) or len(bounds) != 2:
            raise OptionsError(f"bounds must be a pair (low, high), got {bounds!r}")
        self.lower = _bound(bounds[0], self.dim, "lower")
        self.upper = _bound(bounds[1], self.dim, "upper")
        if not np.all(self.lower < self.upper):
            raise OptionsError("bounds must satisfy low < high in every coordinate")
        self._identity = bool(np.all(self.lower == -1.0) and np.all(self.upper == 1.0))
        self._center = (self.lower + self.upper) / 2.0
        self._half = (self.upper - self.lower) / 2.0
        self.x0: np.ndarray | None = None
        self.x0_unit: np.ndarray | None = None
        if x0 is not None:
            try:
                x0a = np.array(x0, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise OptionsError(f"x0 must be an array of {self.dim} numbers") from exc
            if x0a.shape != (self.dim,):
                raise OptionsError(f"x0 must have shape ({self.dim},), got {x0a.shape}")
            if not np.all(np.isfinite(x0a)) or np.any(x0a < self.lower) or np.any(x0a > self.upper):
                raise OptionsError("x0 must be finite and inside the bounds")
            self.x0 = x0a
            self.x0_unit = self.to_unit(x0a)
        if not isinstance(options, self.Options):
            options = options_from_dict(self.Options, options)
        self.options = options
        # Private generator: never the global np.random. Spawn key (0,) is the
        # optimizer's (cma derives its restart seeds from (0, k)).
        self.rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(0,)))
        self.n_asked = 0
        self.n_told = 0
        self.generation = 0
        #: Per asked candidate of the last batch, how it was made ("init", "mutation", ...).
        self.last_origins: list[str] | None = None
        self._pending: np.ndarray | None = None  # user space, as returned by ask()
        self._pending_unit: np.ndarray | None = None
        self._valid = np.empty(0, dtype=bool)
        self._best_x: np.ndarray | None = None
        self._best_u: np.ndarray | None = None
        self._best_fitness = -math.inf
        self._best_valid = False
        self._best_result: TrialResult | None = None
        self._best_trial: int | None = None
        self.validate()

    # -- coordinates ------------------------------------------------------------
    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map unit-box points (``[-1, 1]``) to ``[lower, upper]`` (identity by default).

        :param u: array whose last axis has length ``dim``.
        """
        u = np.asarray(u, dtype=np.float64)
        if self._identity:
            return u.copy()
        return np.clip(self._center + self._half * u, self.lower, self.upper)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Map user-space points to the unit box (inverse of :meth:`from_unit`, clipped).

        :param x: array whose last axis has length ``dim``.
        """
        x = np.asarray(x, dtype=np.float64)
        if self._identity:
            return x.copy()
        return np.clip((x - self._center) / self._half, -1.0, 1.0)

    # -- to implement --------------------------------------------------------
    def validate(self) -> None:
        """Check option values; raise :class:`OptionsError` on a bad one."""

    def _ask(self, max_n: int) -> np.ndarray:
        """Return at most ``max_n`` candidates, shape ``(n, dim)``, float64 in [-1, 1]."""
        raise NotImplementedError

    def _tell(
        self, candidates: np.ndarray, results: list[TrialResult], fitness: np.ndarray
    ) -> None:
        """Update the state with one asked batch (unit box), its cleaned results and fitness.

        ``self._valid`` flags the batch's valid (finite) trials.
        """
        raise NotImplementedError

    def _stopped(self) -> bool:
        """True when the optimizer ends before its budget (e.g. no restarts left)."""
        return False

    def _recommend_unit(self) -> np.ndarray | None:
        """The point to deploy now in the unit box, or None for ``best()``'s."""
        return None

    # -- the contract -------------------------------------------------------
    def ask(self) -> np.ndarray:
        """Propose the next batch of candidates.

        :return: float64 array of shape ``(n, dim)`` inside ``[lower, upper]``,
            ``1 <= n <= budget - n_asked``.
        :raises RuntimeError: when :meth:`done` or a batch is still pending.
        """
        if self._pending is not None:
            raise RuntimeError("ask() called twice without tell()")
        if self.done():
            raise RuntimeError("ask() called on a finished optimizer")
        u = np.array(self._ask(self.budget - self.n_asked), dtype=np.float64)
        if u.ndim != 2 or u.shape[1] != self.dim or not 1 <= len(u) <= self.budget - self.n_asked:
            raise RuntimeError(f"{type(self).__name__}._ask returned shape {u.shape}")
        u = np.clip(u, -1.0, 1.0)
        self._pending_unit = u
        self._pending = self.from_unit(u)
        self.n_asked += len(u)
        return self._pending.copy()

    def tell(self, candidates: np.ndarray, results: Sequence[TrialResult | float]) -> list[float]:
        """Return the results of the last asked batch, in the asked order.

        :param candidates: the array :meth:`ask` returned (checked bit for bit).
        :param results: one :class:`TrialResult` or plain number (its ``value``)
            per candidate.
        :return: the fitness this optimizer assigned to each candidate (maximized;
            :data:`FLOOR` for an invalid trial).
        """
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask()")
        cand = np.ascontiguousarray(candidates, dtype=np.float64)
        if cand.shape != self._pending.shape or not np.array_equal(
            cand.view(np.uint64), self._pending.view(np.uint64)
        ):
            raise ValueError("tell() candidates differ from the ones ask() returned")
        results = [_as_result(r) for r in results]
        if len(results) != len(cand):
            raise ValueError(f"tell() got {len(results)} results for {len(cand)} candidates")
        valid = np.array([r.finite for r in results], dtype=bool)
        clean = [r if ok else _cleaned(r) for r, ok in zip(results, valid, strict=True)]
        self._valid = valid
        fit = np.asarray(self.fitness(clean), dtype=np.float64)
        valid = valid & np.isfinite(fit)
        self._valid = valid
        fit = np.where(valid, fit, FLOOR)
        unit = self._pending_unit
        self._pending = self._pending_unit = None
        self._tell(unit, clean, fit)
        first = self.n_told
        self.n_told += len(cand)
        self.generation += 1
        self._update_best(unit, cand, results, fit, valid, first)
        return [float(f) for f in fit]

    def done(self) -> bool:
        """True when the budget is spent or the optimizer has stopped."""
        return self.n_asked >= self.budget or self._stopped()

    def best(self) -> tuple[np.ndarray, float, TrialResult | None]:
        """The best evaluated candidate so far: ``(x (dim,) in the bounds, fitness, result)``."""
        if self._best_x is None:
            raise RuntimeError("best() before any tell()")
        return self._best_x.copy(), self._best_fitness, self._best_result

    def recommend(self) -> np.ndarray:
        """The point this optimizer would deploy now, float64 ``(dim,)`` inside the bounds.

        Default: ``best()[0]``; ``cma``: its distribution mean; ``paper-es``: its elite.

        :raises RuntimeError: before any tell, for optimizers that use ``best()``.
        """
        u = self._recommend_unit()
        if u is None:
            return self.best()[0]
        return self.from_unit(np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0))

    @property
    def best_trial(self) -> int | None:
        """Global trial index of :meth:`best` (0-based), or None before any tell."""
        return self._best_trial

    def fitness(self, results: Sequence[TrialResult]) -> np.ndarray:
        """Fitness of a batch of cleaned results (maximized). Default: ``value``.

        :param results: the batch's trial results.
        """
        return np.array([r.value for r in results], dtype=np.float64)

    def _update_best(
        self,
        unit: np.ndarray,
        cand: np.ndarray,
        results: list[TrialResult],
        fit: np.ndarray,
        valid: np.ndarray,
        first: int,
    ) -> None:
        """Track the best-ever candidate (valid first; strictly better replaces)."""
        for i in range(len(fit)):
            key = (bool(valid[i]), float(fit[i]))
            if self._best_x is None or key > (self._best_valid, self._best_fitness):
                self._set_best(
                    unit[i], cand[i], float(fit[i]), bool(valid[i]), results[i], first + i
                )

    def _set_best(
        self, u: np.ndarray, x: np.ndarray, f: float, valid: bool, r: TrialResult, trial: int
    ) -> None:
        self._best_u = np.array(u, dtype=np.float64)
        self._best_x = np.array(x, dtype=np.float64)
        self._best_fitness = f
        self._best_valid = valid
        self._best_result = r
        self._best_trial = trial

    def state_dict(self) -> dict[str, Any]:
        """JSON summary of the state (checkpoints; compared on resume)."""
        return {
            "n_asked": self.n_asked,
            "n_told": self.n_told,
            "generation": self.generation,
            "best_fitness": None if self._best_x is None else self._best_fitness,
            "best_trial": self._best_trial,
            "rng": _jsonable(self.rng.bit_generator.state),
        }

    def report(self) -> dict[str, Any]:
        """Optimizer-specific figures for reports (JSON types)."""
        return {}


def _as_result(r: Any) -> TrialResult:
    if isinstance(r, TrialResult):
        return r
    if isinstance(r, Real | np.floating | np.integer) and not isinstance(r, bool | np.bool_):
        return TrialResult(value=float(r))
    raise TypeError(f"tell() results must be TrialResult or numbers, got {r!r}")


def _cleaned(r: TrialResult) -> TrialResult:
    """The result with every non-finite number replaced by FLOOR (info untouched)."""
    fix = lambda v: v if math.isfinite(v) else FLOOR  # noqa: E731
    return TrialResult(fix(r.value), {k: fix(v) for k, v in r.metrics.items()}, r.info)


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
    x_key: str = "x",
) -> tuple[list[Mapping[str, Any]], np.ndarray | None]:
    """Replay logged trials through a fresh optimizer (resume by replay).

    Each asked batch must be fully present in ``records`` (keyed by ``trial``);
    replay stops at the first batch that is not. The replayed candidates must
    match the logged ones bit for bit (float64) and the recomputed fitness
    must match the logged ``fitness`` (when logged).

    :param optimizer: a fresh optimizer of the logged arguments.
    :param records: trial records with ``trial`` (int), ``x_key`` (the candidate
        as asked, user space), ``value``, optional ``metrics``, ``info`` and ``fitness``.
    :param on_told: called with the optimizer after each replayed ``tell``
        (before the next ``ask``), e.g. to compare its state with a checkpoint.
    :param x_key: the records' key of the candidate.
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
        check_candidates(cand, batch, start, x_key=x_key)
        results = [
            TrialResult(float(r["value"]), dict(r.get("metrics") or {}), dict(r.get("info") or {}))
            for r in batch
        ]
        fit = optimizer.tell(cand, results)
        for i, (f, r) in enumerate(zip(fit, batch, strict=True)):
            if r.get("fitness") is not None and float(r["fitness"]) != f:
                raise ReplayMismatch(
                    f"trial {start + i}: replayed fitness {f!r} differs from logged "
                    f"{r['fitness']!r}"
                )
        used.extend(batch)
        if on_told is not None:
            on_told(optimizer)
    return used, None


def check_candidates(
    cand: np.ndarray, records: Sequence[Mapping[str, Any]], start: int, x_key: str = "x"
) -> None:
    """Assert that asked candidates equal the logged ones bit for bit (float64).

    :param cand: the candidates just asked, ``(n, dim)``.
    :param records: the logged records of the same trials.
    :param start: global index of the first one (for the message).
    :param x_key: the records' key of the candidate.
    :raises ReplayMismatch: on any difference.
    """
    cand = np.ascontiguousarray(cand, dtype=np.float64)
    try:
        logged = np.ascontiguousarray([r[x_key] for r in records], dtype=np.float64)
    except (KeyError, ValueError, TypeError) as exc:
        raise ReplayMismatch(f"trial records from {start} lack a valid {x_key!r}") from exc
    if logged.shape != cand.shape or not np.array_equal(
        logged.view(np.uint64), cand.view(np.uint64)
    ):
        bad = start
        if logged.shape == cand.shape:
            rows = np.nonzero(np.any(logged.view(np.uint64) != cand.view(np.uint64), axis=1))[0]
            bad = start + int(rows[0]) if len(rows) else start
        raise ReplayMismatch(
            f"replayed candidate of trial {bad} differs from the logged one: the trial log "
            "was written by a different optimizer version, seed, bounds or options"
        )
