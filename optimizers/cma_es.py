"""``cma``: CMA-ES through pycma (``cma.CMAEvolutionStrategy``), no hand-written CMA.

- pycma works in the unit box ``[-1, 1]^dim`` (pycma's ``BoundTransform``
  with bounds ``[-1, 1]``); the base class maps it affinely to the user's
  ``[lower, upper]``, so ``sigma0`` is in units of the box's half-width.
- Start: the constructor's ``x0`` (mapped to the unit box), the box centre
  when None. With ``start="uniform"`` the start is instead a uniform random
  point of the box drawn from the seed: the same point as ``paper-es``'s first
  initial random individual of that seed, so the two can be compared from the
  same random starts (the run machinery then does not treat ``x0`` as the
  search's start: ``starts_from_x0`` is false).
- ``popsize`` 0 (default) means pycma's own default for the dimension,
  ``4 + floor(3 ln dim)``.
- Seeded privately: start ``k`` (0 the first, ``k`` the ``k``-th restart) uses
  ``randn=np.random.RandomState(restart_seed(seed, k)).randn`` with
  :func:`restart_seed` drawn from ``np.random.SeedSequence(seed, spawn_key=(0, k))``,
  so no two (seed, start) pairs share a stream, and ``seed=nan``, so pycma
  never seeds or draws from the global ``np.random``; ``verb_log=0`` and
  ``verbose=-9`` keep it from writing ``outcmaes/`` or printing. Its own state
  is a pickle, so runs resume by replaying the trial log (ask/tell is
  deterministic).
- pycma minimizes and is told the losses as they are. Invalid (non-finite)
  trials of a batch with valid ones are told as worse than the batch's worst
  valid one.
- A batch with no valid trial is not told at all: it carries no ranking, and
  told as equal values it would make pycma stop (``tolfun``/
  ``tolflatfitness``) and spend a restart from an invalid point. The batch
  is resampled from the unchanged distribution instead (pycma's own
  rejection sampling, as in ``ask_and_eval``; the step size is kept, so a
  transient failure does not blow up the search), until valid trials come
  or the budget is spent. Such batches are counted (``resampled batches``).
- Stopping: pycma stops on its own criteria, for example after a single
  iteration when every candidate has the same loss. While budget remains and
  fewer than ``restarts`` restarts were made, a fresh CMA-ES is started from
  the best valid candidate so far (from the start point when there is none),
  with ``sigma0`` and the next seed; after that the optimizer ends cleanly
  (``done()`` is true, budget unspent).
- The last batch is cut to the remaining budget; such a partial batch updates
  ``best()`` but is not told to pycma (it requires a full population).
- ``recommend()``: the distribution mean (``es.result.xfavorite``, the mean
  mapped through the bound transform), clipped into the box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import INVALID_LOSS, BaseOptions, Optimizer, OptionsError, TrialResult, _better, option


def restart_seed(seed: int, k: int) -> int:
    """The RandomState seed of start ``k`` (0: the first start) for ``seed``.

    :param seed: the optimizer's seed (``>= 0``).
    :param k: start index.
    """
    ss = np.random.SeedSequence(int(seed), spawn_key=(0, int(k)))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def default_popsize(dim: int) -> int:
    """pycma's default population size, ``4 + floor(3 ln dim)``."""
    return 4 + int(3 * math.log(dim))


@dataclass(frozen=True)
class CMAESOptions(BaseOptions):
    """Options of ``cma``."""

    popsize: int = option(0, "population size; 0: pycma's default 4 + floor(3 ln dim) (12 at 17)")
    sigma0: float = option(0.3, "initial step size in units of the box half-width")
    restarts: int = option(9, "restarts allowed when pycma stops early (then the run ends)")
    start: str = option(
        "x0", "x0: start at x0 (the box centre without one); uniform: a random point from the seed"
    )


class CMAES(Optimizer):
    """CMA-ES (pycma) in the box, with restarts on early stop."""

    Options = CMAESOptions
    summary = "CMA-ES through pycma in the box, restarts when pycma stops"

    def __init__(
        self,
        dim: int,
        seed: int = 0,
        budget: int = 1000,
        options: Any = None,
        bounds: Any = (-1.0, 1.0),
        x0: Any = None,
    ) -> None:
        super().__init__(dim=dim, seed=seed, budget=budget, options=options, bounds=bounds, x0=x0)
        self.popsize = self.options.popsize or default_popsize(self.dim)
        self.restart_count = 0
        self.resampled = 0  # full batches without a valid trial, not told to pycma
        self.stop_reasons: list[dict[str, Any]] = []
        if self.options.start == "uniform":
            # the optimizer's private generator, as paper-es draws its first individual
            self._start = self.rng.uniform(-1.0, 1.0, size=self.dim)
        elif self.x0_unit is None:
            self._start = np.zeros(self.dim)
        else:
            self._start = self.x0_unit.copy()
        self._es = self._new_es(self._start)
        self._asked: list[np.ndarray] | None = None
        self._finished = False

    def validate(self) -> None:
        o = self.options
        if o.popsize != 0 and o.popsize < 2:
            raise OptionsError("popsize must be 0 (pycma's default) or >= 2")
        if not o.sigma0 > 0:
            raise OptionsError("sigma0 must be > 0")
        if o.restarts < 0:
            raise OptionsError("restarts must be >= 0")
        if o.start not in ("x0", "uniform"):
            raise OptionsError(f"start must be 'x0' or 'uniform', got {o.start!r}")

    @property
    def starts_from_x0(self) -> bool:
        """Whether the search starts from the constructor's ``x0`` (``start="x0"``)."""
        return self.options.start == "x0"

    def _new_es(self, x0: np.ndarray) -> Any:
        import cma  # noqa: PLC0415  (lazily: importing optimizers needs numpy only)

        opts = {
            "bounds": [-1.0, 1.0],
            "popsize": self.popsize,
            "randn": np.random.RandomState(restart_seed(self.seed, self.restart_count)).randn,
            "seed": np.nan,
            "verb_log": 0,
            "verbose": -9,
            "verb_disp": 0,
        }
        return cma.CMAEvolutionStrategy(np.clip(x0, -1.0, 1.0).tolist(), self.options.sigma0, opts)

    def _ask(self, max_n: int) -> np.ndarray:
        self._asked = [np.asarray(x, dtype=np.float64) for x in self._es.ask()]
        out = np.array(self._asked[:max_n])
        self.last_origins = ["cma"] * len(out)
        return out

    def _tell(self, candidates: np.ndarray, results: list[TrialResult], losses: np.ndarray) -> None:
        assert self._asked is not None
        if len(candidates) < len(self._asked):
            self._asked = None  # partial last batch: best() only
            return
        valid = self._valid
        if not np.any(valid):
            self._asked = None  # resampled at the next ask; pycma learns nothing from it
            self.resampled += 1
            return
        loss = np.array(losses, dtype=np.float64)
        if not np.all(valid):
            worst = float(np.max(loss[valid]))
            loss = np.where(valid, loss, max(INVALID_LOSS, worst + 1.0))
        self._es.tell(self._asked, loss.tolist())
        self._asked = None
        stop = self._es.stop()
        if stop and self.n_asked < self.budget:
            self.stop_reasons.append({"generation": self.generation, "stop": _plain(stop)})
            if self.restart_count >= self.options.restarts:
                self._finished = True
                return
            self.restart_count += 1
            self._es = self._new_es(self._restart_point(candidates, losses))

    def _restart_point(self, candidates: np.ndarray, losses: np.ndarray) -> np.ndarray:
        """The best valid candidate so far, this batch included; the start point if none.

        The base updates ``best()`` after ``_tell``, so this batch is looked at here.
        """
        start, key = self._start, (False, math.inf)
        if self._best_u is not None and self._best_valid:
            start, key = self._best_u, (True, self._best_loss)
        for i in range(len(losses)):
            if self._valid[i] and _better(True, float(losses[i]), *key):
                start, key = candidates[i], (True, float(losses[i]))
        return np.array(start, dtype=np.float64)

    def _stopped(self) -> bool:
        return self._finished

    def _recommend_unit(self) -> np.ndarray | None:
        return np.asarray(self._es.result.xfavorite, dtype=np.float64)

    def state_dict(self) -> dict[str, Any]:
        s = super().state_dict()
        s.update(
            {
                "popsize": self.popsize,
                "restart_count": self.restart_count,
                "resampled": self.resampled,
                "finished": self._finished,
                "cma_countiter": int(self._es.countiter),
                "cma_sigma": float(self._es.sigma),
                "cma_mean": [float(v) for v in self._es.mean],
            }
        )
        return s

    def report(self) -> dict[str, Any]:
        return {
            "population size": self.popsize,
            "start": self.options.start,
            "restarts": self.restart_count,
            "resampled batches (no valid trial)": self.resampled,
            "pycma stops": "; ".join(
                f"gen {r['generation']}: {', '.join(r['stop'])}" for r in self.stop_reasons
            )
            or "none",
            "ended before budget": self._finished,
        }


def _plain(stop: dict[str, Any]) -> dict[str, Any]:
    return {str(k): (float(v) if isinstance(v, int | float) else str(v)) for k, v in stop.items()}
