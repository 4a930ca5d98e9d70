"""The ask/tell contract every optimizer implements (env-agnostic: numpy only).

An optimizer proposes batches of candidates in a box ``[lower, upper]``
(``ask``), receives the trials' losses back (``tell``) and reports whether it
is finished (``done``), its best evaluated candidate (``best``) and the point
it would deploy now (``recommend``). It **minimizes**, like
:func:`optimizers.minimize`, pycma, nevergrad and evosax: smaller is better.
To maximize a reward, tell its negation (:meth:`TrialResult.from_reward`).

A trial's result is a :class:`TrialResult`: ``loss`` (the figure to minimize),
optional named ``metrics`` an optimizer may use, and an opaque ``info``
mapping carried for reports and never read by an optimizer. Metric names the
built-ins understand (they keep their physical sign; only ``loss`` has a
direction):

- ``"distance"``: eq. (8)'s ``d_i``, larger is better (``paper-es``;
  ``-loss`` when absent);
- ``"penalty"``: eq. (8)'s ``c1 |d_iy| + c2 sum_t |g_iy| dt``, already weighted
  by whoever supplies it, ``>= 0`` (``paper-es``; 0 when absent).

A problem that gives no metrics is ranked by ``loss`` alone.

Non-finite numbers: a trial whose ``loss`` or any metric is NaN or infinite
is *invalid*. The loss it is ranked by is :data:`INVALID_LOSS` (``1e9``);
every comparison ranks valid trials first, so an invalid trial never becomes
``best()`` (or a ``paper-es`` parent) ahead of a valid one, whatever the
valid one's loss. Optimizers only see cleaned numbers: an invalid trial
reaches :meth:`Optimizer.rank_losses` and ``_tell`` with its loss replaced by
``INVALID_LOSS`` and its non-finite metrics by 0, and is flagged in
``self._valid`` (bool array of the batch): use the flag, not the numbers.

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

Until 0.1 the contract maximized (``tell`` took values, ``TrialResult.value``,
the hook ``fitness``). Code written for it fails loudly where that can be
detected: ``TrialResult(x)`` and ``TrialResult(value=...)`` raise, reading
``.value`` raises, and a subclass that overrides ``fitness`` or names
``_tell``'s third argument ``fitness`` is refused when it is defined. Plain
numbers told to :meth:`Optimizer.tell` cannot be checked: they are losses.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import Any, ClassVar, NamedTuple

import numpy as np

#: The loss an invalid (non-finite) trial is ranked by (valid trials always rank first).
INVALID_LOSS = 1e9

_OLD_VALUE = (
    "TrialResult.value (a figure to maximize) was replaced in nao-walk 0.2 by "
    "TrialResult.loss (a figure to minimize): write TrialResult(loss=-value, ...) or "
    "TrialResult.from_reward(value, ...), and read -result.loss"
)


def option(default: Any, doc: str) -> Any:
    """Declare an optimizer option: a dataclass field with a default and a doc line.

    A default of ``None`` declares a "number or None" option (annotate it
    ``float | None``).

    :param default: the default value (immutable).
    :param doc: one line shown by option listings.
    """
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True, init=False)
class TrialResult:
    """What one trial returned: a loss to minimize, metrics and info.

    Keyword-only, so that a 0.1 call ``TrialResult(reward)`` (then a value to
    maximize) fails instead of being read as a loss.

    :param loss: the figure to minimize (``f(x)``, or ``-reward``).
    :param metrics: optional named figures an optimizer may use (see the module doc).
    :param info: opaque JSON-friendly data for reports; never read by optimizers.
    :raises TypeError: on a positional argument or the 0.1 keyword ``value``.
    """

    loss: float
    metrics: Mapping[str, float]
    info: Mapping[str, Any]

    def __init__(
        self,
        *args: Any,
        loss: float | None = None,
        metrics: Mapping[str, float] | None = None,
        info: Mapping[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        if "value" in kwargs or args:
            raise TypeError(_OLD_VALUE)
        if kwargs:
            raise TypeError(f"TrialResult() got unexpected keyword(s) {', '.join(sorted(kwargs))}")
        if loss is None:
            raise TypeError("TrialResult() needs loss= (the figure to minimize)")
        object.__setattr__(self, "loss", float(loss))
        object.__setattr__(
            self, "metrics", {str(k): float(v) for k, v in dict(metrics or {}).items()}
        )
        object.__setattr__(self, "info", dict(info or {}))

    @classmethod
    def from_reward(
        cls,
        reward: float,
        metrics: Mapping[str, float] | None = None,
        info: Mapping[str, Any] | None = None,
    ) -> TrialResult:
        """The result of a trial whose figure is to be maximized: ``loss = -reward``.

        :param reward: the figure to maximize (e.g. an env's episode reward).
        :param metrics: as for :class:`TrialResult`.
        :param info: as for :class:`TrialResult`.
        """
        return cls(loss=-float(reward), metrics=metrics, info=info)

    @property
    def value(self) -> float:
        """Removed in 0.2 (it was the figure to maximize); raises with the replacement."""
        raise AttributeError(_OLD_VALUE)

    @property
    def finite(self) -> bool:
        """True when ``loss`` and every metric are finite."""
        return math.isfinite(self.loss) and all(math.isfinite(v) for v in self.metrics.values())

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly form ``{"loss": ..., "metrics": {...}, "info": {...}}``."""
        return {"loss": self.loss, "metrics": dict(self.metrics), "info": dict(self.info)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrialResult:
        """Inverse of :meth:`to_json` (``metrics`` and ``info`` may be missing).

        :param data: a mapping with ``loss`` and optionally ``metrics`` and ``info``.
        :raises ValueError: when ``loss`` is missing (a 0.1 mapping holds ``value``).
        """
        if "loss" not in data:
            raise ValueError(_OLD_VALUE if "value" in data else "a TrialResult needs 'loss'")
        return cls(
            loss=float(data["loss"]),
            metrics=dict(data.get("metrics") or {}),
            info=dict(data.get("info") or {}),
        )


class Best(NamedTuple):
    """What :meth:`Optimizer.best` returns.

    :param x: the best evaluated candidate (float64, ``(dim,)``, in the bounds).
    :param loss: the loss the optimizer ranked it by (:data:`INVALID_LOSS` if invalid).
    :param result: its trial result as told (None for a plugin that sets none).
    """

    x: np.ndarray
    loss: float
    result: TrialResult | None


class OptionsError(ValueError):
    """Unknown option name, a value of the wrong type, or a bad constructor argument."""


class ReplayMismatch(RuntimeError):
    """Replaying a trial log did not reproduce the logged candidates or ranked losses."""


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
    """Base class of the ask/tell contract (minimizing).

    Subclasses set ``Options`` and implement :meth:`_ask` and :meth:`_tell`
    (unit-box coordinates); they may override :meth:`validate`,
    :meth:`rank_losses` (default: each result's ``loss``), :meth:`_recommend_unit`,
    :meth:`_stopped`, :meth:`state_dict` and :meth:`report`. A subclass written
    for 0.1's maximizing hooks (``fitness``, ``_tell(..., fitness)``) is refused
    when it is defined (:class:`TypeError`).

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

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Refuse 0.1's maximizing hooks, which would now rank the batch backwards."""
        super().__init_subclass__(**kwargs)
        if "fitness" in vars(cls):
            raise TypeError(
                f"{cls.__qualname__} overrides fitness(), nao-walk 0.1's hook (a figure to "
                "maximize); since 0.2 optimizers minimize: override rank_losses(results) "
                "and return losses"
            )
        tell = vars(cls).get("_tell")
        if tell is not None and "fitness" in inspect.signature(tell).parameters:
            raise TypeError(
                f"{cls.__qualname__}._tell takes 'fitness', nao-walk 0.1's argument (a figure "
                "to maximize); since 0.2 it is _tell(candidates, results, losses), losses to "
                "minimize"
            )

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
        self._best_loss = math.inf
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

    def _tell(self, candidates: np.ndarray, results: list[TrialResult], losses: np.ndarray) -> None:
        """Update the state with one asked batch (unit box), its cleaned results and losses.

        ``losses`` are :meth:`rank_losses`'s (:data:`INVALID_LOSS` for an invalid
        trial); ``self._valid`` flags the batch's valid (finite) trials.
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

    def tell(self, candidates: np.ndarray, losses: Sequence[TrialResult | float]) -> list[float]:
        """Return the losses of the last asked batch, in the asked order (minimized).

        :param candidates: the array :meth:`ask` returned (checked bit for bit).
        :param losses: per candidate, a :class:`TrialResult` or a plain number, its
            loss: the figure to **minimize** (tell ``-reward`` for a reward).
        :return: the loss this optimizer ranked each candidate by (minimized; the
            told loss, or e.g. ``paper-es``'s eq. (8) negated; :data:`INVALID_LOSS`
            for an invalid trial).
        """
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask()")
        cand = np.ascontiguousarray(candidates, dtype=np.float64)
        if cand.shape != self._pending.shape or not np.array_equal(
            cand.view(np.uint64), self._pending.view(np.uint64)
        ):
            raise ValueError("tell() candidates differ from the ones ask() returned")
        results = [_as_result(r) for r in losses]
        if len(results) != len(cand):
            raise ValueError(f"tell() got {len(results)} losses for {len(cand)} candidates")
        valid = np.array([r.finite for r in results], dtype=bool)
        clean = [r if ok else _cleaned(r) for r, ok in zip(results, valid, strict=True)]
        self._valid = valid
        ranked = np.asarray(self.rank_losses(clean), dtype=np.float64)
        valid = valid & np.isfinite(ranked)
        self._valid = valid
        ranked = np.where(valid, ranked, INVALID_LOSS)
        unit = self._pending_unit
        self._pending = self._pending_unit = None
        self._tell(unit, clean, ranked)
        first = self.n_told
        self.n_told += len(cand)
        self.generation += 1
        self._update_best(unit, cand, results, ranked, valid, first)
        return [float(f) for f in ranked]

    def done(self) -> bool:
        """True when the budget is spent or the optimizer has stopped."""
        return self.n_asked >= self.budget or self._stopped()

    def best(self) -> Best:
        """The best evaluated candidate so far (the smallest loss, valid trials first).

        :return: ``Best(x, loss, result)``; ``x`` is an invalid trial's only while
            no valid trial was told (then ``loss`` is :data:`INVALID_LOSS`).
        :raises RuntimeError: before any tell.
        """
        if self._best_x is None:
            raise RuntimeError("best() before any tell()")
        return Best(self._best_x.copy(), self._best_loss, self._best_result)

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

    def rank_losses(self, results: Sequence[TrialResult]) -> np.ndarray:
        """The losses a batch of cleaned results is ranked by (minimized). Default: ``loss``.

        :param results: the batch's trial results.
        """
        return np.array([r.loss for r in results], dtype=np.float64)

    def _update_best(
        self,
        unit: np.ndarray,
        cand: np.ndarray,
        results: list[TrialResult],
        losses: np.ndarray,
        valid: np.ndarray,
        first: int,
    ) -> None:
        """Track the best-ever candidate (valid first; strictly smaller loss replaces)."""
        for i in range(len(losses)):
            if self._best_x is None or _better(
                bool(valid[i]), float(losses[i]), self._best_valid, self._best_loss
            ):
                self._set_best(
                    unit[i], cand[i], float(losses[i]), bool(valid[i]), results[i], first + i
                )

    def _set_best(
        self, u: np.ndarray, x: np.ndarray, loss: float, valid: bool, r: TrialResult, trial: int
    ) -> None:
        self._best_u = np.array(u, dtype=np.float64)
        self._best_x = np.array(x, dtype=np.float64)
        self._best_loss = loss
        self._best_valid = valid
        self._best_result = r
        self._best_trial = trial

    def state_dict(self) -> dict[str, Any]:
        """JSON summary of the state (checkpoints; compared on resume)."""
        return {
            "n_asked": self.n_asked,
            "n_told": self.n_told,
            "generation": self.generation,
            "best_loss": None if self._best_x is None else self._best_loss,
            "best_trial": self._best_trial,
            "rng": _jsonable(self.rng.bit_generator.state),
        }

    def report(self) -> dict[str, Any]:
        """Optimizer-specific figures for reports (JSON types)."""
        return {}


def _better(valid: bool, loss: float, best_valid: bool, best_loss: float) -> bool:
    """True when (valid, loss) ranks strictly ahead of (best_valid, best_loss)."""
    return (valid, -loss) > (best_valid, -best_loss)


def _as_result(r: Any) -> TrialResult:
    if isinstance(r, TrialResult):
        return r
    if isinstance(r, Real | np.floating | np.integer) and not isinstance(r, bool | np.bool_):
        return TrialResult(loss=float(r))
    raise TypeError(f"tell() losses must be TrialResult or numbers, got {r!r}")


def _cleaned(r: TrialResult) -> TrialResult:
    """The result with a non-finite loss set to INVALID_LOSS, non-finite metrics to 0."""
    return TrialResult(
        loss=r.loss if math.isfinite(r.loss) else INVALID_LOSS,
        metrics={k: v if math.isfinite(v) else 0.0 for k, v in r.metrics.items()},
        info=r.info,
    )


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


def read_record(record: Mapping[str, Any]) -> tuple[TrialResult, float | None]:
    """How :func:`replay` reads a record by default: ``(result, logged ranked loss)``.

    :param record: :meth:`TrialResult.to_json`'s keys (``loss``, optional ``metrics``
        and ``info``) and optionally ``ranked_loss``, what :meth:`Optimizer.tell`
        returned for the trial.
    """
    logged = record.get("ranked_loss")
    return TrialResult.from_json(record), None if logged is None else float(logged)


def replay(
    optimizer: Optimizer,
    records: Iterable[Mapping[str, Any]],
    on_told: Callable[[Optimizer], None] | None = None,
    x_key: str = "x",
    read: Callable[[Mapping[str, Any]], tuple[TrialResult, float | None]] = read_record,
) -> tuple[list[Mapping[str, Any]], np.ndarray | None]:
    """Replay logged trials through a fresh optimizer (resume by replay).

    Each asked batch must be fully present in ``records`` (keyed by ``trial``);
    replay stops at the first batch that is not. The replayed candidates must
    match the logged ones bit for bit (float64) and the losses ``tell``
    returns must equal the logged ones (when logged).

    :param optimizer: a fresh optimizer of the logged arguments.
    :param records: trial records with ``trial`` (int), ``x_key`` (the candidate
        as asked, user space) and what ``read`` reads.
    :param on_told: called with the optimizer after each replayed ``tell``
        (before the next ``ask``), e.g. to compare its state with a checkpoint.
    :param x_key: the records' key of the candidate.
    :param read: turns a record into the :class:`TrialResult` to tell and the
        ranked loss ``tell`` returned for it (None: not logged); default
        :func:`read_record`. A log that keeps a reward converts here.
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
        told = [read(r) for r in batch]
        ranked = optimizer.tell(cand, [result for result, _ in told])
        for i, (loss, (_, logged)) in enumerate(zip(ranked, told, strict=True)):
            if logged is not None and logged != loss:
                raise ReplayMismatch(
                    f"trial {start + i}: replayed ranked loss {loss!r} differs from the "
                    f"logged {logged!r}"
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
