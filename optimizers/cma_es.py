"""``cma``: CMA-ES through pycma (``cma.CMAEvolutionStrategy``), no hand-written CMA.

- Bounds ``[-1, 1]`` (pycma's ``BoundTransform``), so every asked candidate is
  inside the normalized box.
- Seeded privately: ``randn=np.random.RandomState(seed).randn`` and
  ``seed=nan``, so pycma never seeds or draws from the global ``np.random``;
  ``verb_log=0`` and ``verbose=-9`` keep it from writing ``outcmaes/`` or
  printing. Its own state is a pickle, so runs resume by replaying the trial
  log (ask/tell is deterministic).
- pycma minimizes; it is told ``-fitness`` (fitness = the env's reward).
- Stopping: pycma stops on its own criteria, for example after a single
  iteration when every candidate has the same fitness (all fall alike:
  ``tolfun``/``tolflatfitness``). While budget remains and fewer than
  ``restarts`` restarts were made, a fresh CMA-ES is started from the best
  candidate so far (from ``x0`` when none is better than the start), with
  ``sigma0`` and the next RandomState seed (``seed + 1000 * restart``); after
  that the optimizer ends cleanly (``done()`` is true, budget unspent).
- The last batch is cut to the remaining budget; such a partial batch updates
  ``best()`` but is not told to pycma (it requires a full population).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import BaseOptions, Optimizer, OptionsError, TrialResult, option


@dataclass(frozen=True)
class CMAESOptions(BaseOptions):
    """Options of ``cma``."""

    popsize: int = option(12, "population size (pycma's default for 17 dimensions is 12)")
    sigma0: float = option(0.3, "initial step size in normalized units ([-1, 1] range)")
    x0: str = option("default", "start: 'default' (nao_walk_env.DEFAULT_ACTION) or 'center' (0)")
    restarts: int = option(9, "restarts allowed when pycma stops early (then the run ends)")


class CMAES(Optimizer):
    """CMA-ES (pycma) on the normalized 17-parameter box, with restarts on early stop."""

    Options = CMAESOptions
    summary = "CMA-ES through pycma, bounds [-1, 1], restarts when pycma stops"

    def __init__(self, seed: int = 0, budget: int = 1000, options: Any = None) -> None:
        super().__init__(seed=seed, budget=budget, options=options)
        self.restart_count = 0
        self.stop_reasons: list[dict[str, Any]] = []
        self._x0 = self._start_point()
        self._es = self._new_es(self._x0)
        self._asked: list[np.ndarray] | None = None
        self._finished = False

    def validate(self) -> None:
        o = self.options
        if o.popsize < 2:
            raise OptionsError("popsize must be >= 2")
        if not o.sigma0 > 0:
            raise OptionsError("sigma0 must be > 0")
        if o.x0 not in ("default", "center"):
            raise OptionsError("x0 must be 'default' or 'center'")
        if o.restarts < 0:
            raise OptionsError("restarts must be >= 0")

    def _start_point(self) -> np.ndarray:
        if self.options.x0 == "center":
            return np.zeros(self.dim)
        import nao_walk_env  # noqa: PLC0415  (the env package, lazily)

        return np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float64).copy()

    def _new_es(self, x0: np.ndarray) -> Any:
        import cma  # noqa: PLC0415

        o = self.options
        rs_seed = (self.seed + 1000 * self.restart_count) % (2**32)
        opts = {
            "bounds": [-1.0, 1.0],
            "popsize": o.popsize,
            "randn": np.random.RandomState(rs_seed).randn,
            "seed": np.nan,
            "verb_log": 0,
            "verbose": -9,
            "verb_disp": 0,
        }
        return cma.CMAEvolutionStrategy(np.clip(x0, -1.0, 1.0).tolist(), o.sigma0, opts)

    def _ask(self, max_n: int) -> np.ndarray:
        self._asked = [np.asarray(x, dtype=np.float64) for x in self._es.ask()]
        return np.array(self._asked[:max_n])

    def _tell(
        self, candidates: np.ndarray, results: list[TrialResult], fitness: np.ndarray
    ) -> None:
        assert self._asked is not None
        if len(candidates) < len(self._asked):
            self._asked = None  # partial last batch: best() only
            return
        self._es.tell(self._asked, (-fitness).tolist())
        self._asked = None
        stop = self._es.stop()
        if stop and self.n_asked < self.budget:
            self.stop_reasons.append({"generation": self.generation, "stop": _plain(stop)})
            if self.restart_count >= self.options.restarts:
                self._finished = True
                return
            self.restart_count += 1
            # Best so far includes this batch: base updates it after _tell, so look here too.
            start = self._x0
            best_f = self._best_fitness
            i = int(np.argmax(fitness))
            if fitness[i] > best_f:
                start, best_f = candidates[i], fitness[i]
            elif self._best_x is not None:
                start = self._best_x.astype(np.float64)
            self._es = self._new_es(start)

    def _stopped(self) -> bool:
        return self._finished

    def state_dict(self) -> dict[str, Any]:
        s = super().state_dict()
        s.update(
            {
                "restart_count": self.restart_count,
                "finished": self._finished,
                "cma_countiter": int(self._es.countiter),
                "cma_sigma": float(self._es.sigma),
                "cma_mean": [float(v) for v in self._es.mean],
            }
        )
        return s

    def report(self) -> dict[str, Any]:
        return {
            "restarts": self.restart_count,
            "pycma stops": "; ".join(
                f"gen {r['generation']}: {', '.join(r['stop'])}" for r in self.stop_reasons
            )
            or "none",
            "ended before budget": self._finished,
        }


def _plain(stop: dict[str, Any]) -> dict[str, Any]:
    return {str(k): (float(v) if isinstance(v, int | float) else str(v)) for k, v in stop.items()}
