"""``ngopt``: nevergrad's NGOpt portfolio (or any nevergrad optimizer), no hand-written search.

A thin plugin: nevergrad does all the optimizing; this module only maps the
ask/tell contract of :mod:`optimizers.base` onto nevergrad's.

- Install: ``pip install 'nao-walk[nevergrad]'``. Importing :mod:`optimizers`
  does not import nevergrad; constructing ``ngopt`` does (an
  :class:`ImportError` with that hint when it is missing).
- Parametrization: ``ng.p.Array(shape=(dim,), lower=-1, upper=1)``, the unit
  box; the base class maps it affinely to the user's ``[lower, upper]``. ``x0``
  is ignored: NGOpt starts from the box centre (``start="centre"``), or with
  ``start="uniform"`` from a uniform random point drawn from the optimizer's
  own generator, the same point ``cma``'s ``start="uniform"`` and ``paper-es``'s
  first individual draw at the same seed (the parametrization's initial value,
  which NGOpt's algorithms start from), so entries compare from the same starts.
- ``optimizer`` names any entry of ``nevergrad.optimizers.registry`` (default
  ``"NGOpt"``, the portfolio that picks an algorithm from the dimension, the
  budget and the number of workers). It is built with ``budget`` = the
  optimizer's budget and ``num_workers`` = ``batch``.
- ``batch`` (default 12): candidates per ask, told as one batch. 12 is ``cma``'s
  default population at the task's 17 dimensions, so both keep as many trials
  in flight per generation; NGOpt chooses its algorithm knowing it
  (``num_workers``), e.g. a batch-friendly CMA rather than a sequential Cobyla.
  The last batch is cut to the remaining budget (nevergrad takes any number of
  asks).
- Seeding: the parametrization's ``random_state`` is a ``RandomState`` on
  ``MT19937(SeedSequence(seed, spawn_key=(0, 0)))``. That is not enough: parts
  of nevergrad draw from the *global* ``np.random`` (an inner optimizer built
  from a dimension alone, as NGOpt's ``MetaModel`` builds its surrogate's
  Powell/DE, seeds itself from it: ``Parameter.random_state``), and nevergrad's
  own benchmarks make runs repeatable by seeding ``np.random`` and ``random``
  (``nevergrad/benchmark/xpbase.py``). So every call into nevergrad runs with
  the global ``np.random`` and ``random`` seeded from ``(seed, call kind, trial
  count)`` and their previous states restored afterwards (:func:`_seeded`):
  the caller's global streams are left as they were, and ask/tell is
  deterministic, so runs resume by replaying the trial log. (The NGOpt picks
  tried, MetaModel, Cobyla, CMA and a portfolio, repeat with the
  parametrization seeded alone; the global seeding covers the paths that do
  not, e.g. MetaModel's DE fallback. MetaModel's surrogate search also stops
  after 20 s of wall time, a limit a replay would catch as a mismatch.)
- Non-finite losses: nevergrad is never told a NaN or an infinity. An invalid
  trial of a batch with valid ones is told ``max(INVALID_LOSS, worst valid + 1)``
  (as ``cma`` does), so it ranks behind every valid one; a batch with no valid
  trial is told ``INVALID_LOSS`` throughout. Unlike ``cma``, every asked
  candidate is told: nevergrad's sequential algorithms (e.g. Cobyla, run in a
  thread) wait for each answer. Such trials are counted (``invalid trials``).
- ``recommend()``: ``provide_recommendation()`` (its value, clipped into the
  box), computed with the random states saved and restored, so calling it
  mid-run (held-out evaluations) does not change later candidates.
- nevergrad 1.0.12 (the last release) calls ``float()`` on a one-element array
  in ``MetaModel``'s surrogate (``metamodel.learn_on_k_best``), a ``TypeError``
  since numpy 2.4; nevergrad fixed it upstream (issue 1707) after that release.
  :func:`_nevergrad` applies the same fix (``.item()``) to that module's
  ``float`` only, only for nevergrad <= 1.0.12 with numpy >= 2.4.
"""

from __future__ import annotations

import contextlib
import difflib
import random
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import INVALID_LOSS, BaseOptions, Optimizer, OptionsError, TrialResult, option

INSTALL_HINT = "pip install 'nao-walk[nevergrad]'"

#: Spawn keys below the optimizer's ``(0,)``: the parametrization and the per-call seeds.
_PARAM_KEY = (0, 0)
_CALL_KEY = 1
_BUILD, _ASK, _TELL, _RECOMMEND = 0, 1, 2, 3


def _nevergrad() -> Any:
    """Import nevergrad (with the numpy >= 2.4 fix for nevergrad <= 1.0.12).

    :raises ImportError: when nevergrad is not installed, with the install hint.
    """
    try:
        import nevergrad as ng  # noqa: PLC0415  (lazily: importing optimizers needs numpy only)
        from nevergrad.optimization import metamodel  # noqa: PLC0415
    except ImportError as exc:
        raise ImportError(
            f"the ngopt optimizer needs nevergrad: {INSTALL_HINT} (or pip install nevergrad)"
        ) from exc
    if _version(ng.__version__) <= (1, 0, 12) and _version(np.__version__) >= (2, 4):
        metamodel.float = _scalar_float  # shadows the builtin in that module only
    return ng


def _version(text: str) -> tuple[int, ...]:
    """``"1.0.12"`` -> ``(1, 0, 12)`` (stops at the first non-numeric part)."""
    out = []
    for part in text.split("."):
        digits = part[: len(part) - len(part.lstrip("0123456789"))]
        if not digits:
            break
        out.append(int(digits))
        if digits != part:
            break
    return tuple(out)


def _scalar_float(value: Any) -> float:
    """``float()`` that also takes a one-element array (numpy < 2.4's behaviour, upstream's fix).

    :param value: a number or an array of exactly one element.
    """
    if isinstance(value, np.ndarray) and value.size == 1:
        return float(value.item())
    return float(value)


def _call_seed(seed: int, kind: int, count: int) -> int:
    """The global-RNG seed of one call into nevergrad (``kind``: build, ask, tell, recommend).

    :param seed: the optimizer's seed.
    :param kind: which call.
    :param count: trials asked (ask) or told (tell, recommend) before the call.
    """
    ss = np.random.SeedSequence(int(seed), spawn_key=(0, _CALL_KEY, int(kind), int(count)))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """Run a block of nevergrad calls with the global ``np.random`` and ``random`` seeded.

    Both are restored afterwards. scipy's and scikit-learn's ``RuntimeWarning``
    are silenced in the block: MetaModel's surrogate search (scipy's Powell on
    a fitted quadratic) overflows far outside the data by the hundreds, and
    nevergrad handles the result.

    :param seed: the seed of the block.
    """
    np_state, py_state = np.random.get_state(), random.getstate()
    np.random.seed(seed)
    random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"(scipy|sklearn)\.")
            yield
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)


@dataclass(frozen=True)
class NGOptOptions(BaseOptions):
    """Options of ``ngopt``."""

    optimizer: str = option("NGOpt", "name in nevergrad.optimizers.registry (NGOpt: the portfolio)")
    batch: int = option(12, "candidates per ask (nevergrad's num_workers; cma's popsize at 17)")
    start: str = option(
        "centre", "centre: the box centre; uniform: a random point from the seed (as cma's)"
    )


class NGOpt(Optimizer):
    """nevergrad's NGOpt (or another nevergrad optimizer) in the box."""

    Options = NGOptOptions
    summary = "nevergrad's NGOpt portfolio (or any nevergrad optimizer) in the box"

    def __init__(
        self,
        dim: int,
        seed: int = 0,
        budget: int = 1000,
        options: Any = None,
        bounds: Any = (-1.0, 1.0),
        x0: Any = None,
    ) -> None:
        self._ngmod = _nevergrad()
        super().__init__(dim=dim, seed=seed, budget=budget, options=options, bounds=bounds, x0=x0)
        ng = self._ngmod
        init = np.zeros(self.dim)
        if self.options.start == "uniform":
            init = self.rng.uniform(-1.0, 1.0, size=self.dim)  # as cma draws its uniform start
        with _seeded(_call_seed(self.seed, _BUILD, 0)):  # building the Array draws from np.random
            param = ng.p.Array(init=init, lower=-1.0, upper=1.0)
            param.random_state = np.random.RandomState(
                np.random.MT19937(np.random.SeedSequence(self.seed, spawn_key=_PARAM_KEY))
            )
            self._ng = ng.optimizers.registry[self.options.optimizer](
                parametrization=param, budget=self.budget, num_workers=self.options.batch
            )
        self._asked: list[Any] = []
        self.invalid_told = 0

    def validate(self) -> None:
        o = self.options
        if o.batch < 1:
            raise OptionsError("batch must be >= 1")
        if o.start not in ("centre", "uniform"):
            raise OptionsError(f"start must be 'centre' or 'uniform', got {o.start!r}")
        names = sorted(self._ngmod.optimizers.registry)
        if o.optimizer not in names:
            close = difflib.get_close_matches(o.optimizer, names, n=5)
            some = close or ["NGOpt", "CMA", "TwoPointsDE", "PSO", "OnePlusOne"]
            raise OptionsError(
                f"unknown nevergrad optimizer {o.optimizer!r}; e.g. {', '.join(some)} "
                f"({len(names)} in nevergrad.optimizers.registry)"
            )

    def _ask(self, max_n: int) -> np.ndarray:
        n = min(self.options.batch, max_n)
        with _seeded(_call_seed(self.seed, _ASK, self.n_asked)):
            self._asked = [self._ng.ask() for _ in range(n)]
        self.last_origins = [self.options.optimizer] * n
        return np.array([np.asarray(c.value, dtype=np.float64) for c in self._asked])

    def _tell(self, candidates: np.ndarray, results: list[TrialResult], losses: np.ndarray) -> None:
        del candidates, results  # nevergrad is told its own candidate objects
        valid = self._valid
        told = np.array(losses, dtype=np.float64)
        if np.any(valid) and not np.all(valid):
            told = np.where(valid, told, max(INVALID_LOSS, float(np.max(told[valid])) + 1.0))
        elif not np.any(valid):
            told = np.full(len(told), INVALID_LOSS)
        self.invalid_told += int(np.sum(~valid))
        with _seeded(_call_seed(self.seed, _TELL, self.n_told)):
            for cand, loss in zip(self._asked, told, strict=True):
                self._ng.tell(cand, float(loss))
        self._asked = []

    def _recommend_unit(self) -> np.ndarray | None:
        state = self._ng.parametrization.random_state.get_state()
        try:
            with _seeded(_call_seed(self.seed, _RECOMMEND, self.n_told)):
                rec = self._ng.provide_recommendation()
        finally:
            self._ng.parametrization.random_state.set_state(state)
        return np.clip(np.asarray(rec.value, dtype=np.float64), -1.0, 1.0)

    def selected(self) -> str:
        """The algorithm nevergrad runs: its ``optim``'s name (NGOpt's pick), else its name."""
        inner = getattr(self._ng, "optim", None)
        return str(getattr(inner, "name", None) or self._ng.name)

    def state_dict(self) -> dict[str, Any]:
        s = super().state_dict()
        s.update(
            {
                "nevergrad_optimizer": self.options.optimizer,
                "selected": self.selected(),
                "nevergrad_num_ask": int(self._ng.num_ask),
                "nevergrad_num_tell": int(self._ng.num_tell),
                "invalid_told": self.invalid_told,
            }
        )
        return s

    def report(self) -> dict[str, Any]:
        return {
            "nevergrad optimizer": self.options.optimizer,
            "selected by it": self.selected(),
            "nevergrad version": str(self._ngmod.__version__),
            "batch (num_workers)": self.options.batch,
            "invalid trials (told as a large finite loss)": self.invalid_told,
        }
