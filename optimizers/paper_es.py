"""``paper-es``: the (mu+lambda)-ES of Uchitane & Hatanaka (method.md section 4).

What the paper states, and how it is implemented here:

- (40+40)-ES: ``mu = 40`` parents, ``lam = 40`` offspring per generation, the
  best ``mu`` of the ``mu + lam`` survive (plus-selection).
- Initial population: uniform random individuals on ``[-1, 1]^17`` are drawn
  (``init_batch`` at a time) until ``mu`` of them advance at least
  ``init_distance`` metres; those are the first parents. The draws are real
  trials, counted in the budget and reported (``init_draws``). Batches run in
  parallel, so the last one may bring more acceptable individuals than
  needed: then the best ``mu`` of all accepted ones (by fitness) are kept.
- Mutation: zero-mean normal noise, standard deviation ``sigma`` in normalized
  units (the paper gives no step size), added to one parent drawn uniformly;
  the child is clipped to the bounds ``[-1, 1]``. Default 0.2: at the default
  600-trial budget it found 0.47 and 0.42 m/s gaits (seeds 0, 1) where 0.1
  found 0.41 and 0.33 m/s (README, "Optimizers at the default budget").
- Crossover with probability ``crossover_rate`` (5%): the child is the
  centroid of ``crossover_parents`` distinct parents drawn uniformly.
  **Reading:** the number of parents is not given; default 2 (intermediate
  recombination). The centroid is then mutated like any child
  (``mutate_after_crossover``), so crossover children also explore.
- Fitness, eq. (8), computed here from each trial's info, not by the env::

      f_i = d_i                                   if d_ave < s
            d_i - c1 |d_iy| - c2 sum_t |g_iy| dt   otherwise

  with ``d_i`` = ``forward_distance_m``, ``d_iy`` = ``sideways_drift_m``,
  ``sum_t |g_iy| dt`` = ``gyro_roll_integral_rad``. **Reading:** ``d_ave`` is
  the mean distance of the generation just evaluated (the ``lam`` offspring;
  for the first parents, the ``mu`` accepted individuals). At selection the
  parents are re-scored under the same branch as the offspring, so parents and
  offspring are always compared by one rule. During the initial draws fitness
  is distance alone. With ``latch_switch`` the penalized branch, once reached,
  is kept even if the mean falls back below ``s``.
- ``best()`` is the elite (best parent under the current branch) once the
  first parents exist, and the farthest initial draw before that. Under a
  fixed branch plus-selection never loses it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from nao_walk_env.fitness import penalized_fitness

from .base import BaseOptions, Optimizer, OptionsError, TrialResult, option


@dataclass(frozen=True)
class PaperESOptions(BaseOptions):
    """Options of ``paper-es``."""

    mu: int = option(40, "parents (and survivors) per generation; the paper's 40")
    lam: int = option(40, "offspring per generation; the paper's 40")
    sigma: float = option(0.2, "mutation standard deviation in normalized units ([-1, 1] range)")
    crossover_rate: float = option(0.05, "probability that a child comes from a centroid; paper 5%")
    crossover_parents: int = option(2, "parents averaged into a crossover child (not in the paper)")
    mutate_after_crossover: bool = option(True, "add mutation noise to crossover children too")
    init_distance: float = option(
        0.3, "forward distance (m) an initial random individual must reach to become a parent"
    )
    init_batch: int = option(40, "random individuals drawn per batch of the initial population")
    s: float = option(1.0, "eq. (8): mean generation distance (m) from which penalties apply")
    c1: float = option(1.0, "eq. (8): penalty per metre of |sideways drift| (env default)")
    c2: float = option(0.1, "eq. (8): penalty per radian of integrated |roll gyro| (env default)")
    latch_switch: bool = option(False, "keep the penalized branch once the mean has crossed s")


def _metrics(results: list[TrialResult]) -> np.ndarray:
    """Rows of (d, |d_y|, gyro integral) from the trials' info."""
    return np.array(
        [
            [
                float(r.info["forward_distance_m"]),
                abs(float(r.info["sideways_drift_m"])),
                float(r.info["gyro_roll_integral_rad"]),
            ]
            for r in results
        ],
        dtype=np.float64,
    ).reshape(-1, 3)


class PaperES(Optimizer):
    """The paper's (40+40)-ES: rejection-sampled start, Gaussian mutation, 5% centroid
    crossover, plus-selection, eq. (8) fitness."""

    Options = PaperESOptions
    summary = "the paper's (40+40)-ES with eq. (8) fitness (Uchitane & Hatanaka)"

    def __init__(self, seed: int = 0, budget: int = 1000, options: Any = None) -> None:
        super().__init__(seed=seed, budget=budget, options=options)
        o = self.options
        self.init_draws = 0
        self.penalized = False  # branch of eq. (8) of the last generation
        self.switch_generation: int | None = None
        self.n_crossover = 0
        self.n_children = 0
        self.last_origins: list[str] = []
        self._init_x: list[np.ndarray] = []
        self._init_m: list[np.ndarray] = []
        self._init_trial: list[int] = []
        self._init_result: list[TrialResult] = []
        self.parents = np.empty((0, self.dim))
        self.parent_metrics = np.empty((0, 3))
        self.parent_fitness = np.empty(0)
        self.parent_trials: list[int] = []
        self.parent_results: list[TrialResult] = []
        self._batch_penalized = False
        del o

    def validate(self) -> None:
        o = self.options
        if o.mu < 1 or o.lam < 1 or o.init_batch < 1:
            raise OptionsError("mu, lam and init_batch must be >= 1")
        if not 0.0 <= o.crossover_rate <= 1.0:
            raise OptionsError("crossover_rate must be in [0, 1]")
        if not 1 <= o.crossover_parents <= o.mu:
            raise OptionsError("crossover_parents must be between 1 and mu")
        if o.sigma < 0:
            raise OptionsError("sigma must be >= 0")

    @property
    def initializing(self) -> bool:
        """True while the initial population is being drawn."""
        return len(self.parents) < self.options.mu

    # -- eq. (8) ---------------------------------------------------------------
    def _score(self, m: np.ndarray, penalized: bool) -> np.ndarray:
        o = self.options
        if not penalized:
            return m[:, 0].copy()
        return penalized_fitness(m[:, 0], m[:, 1], m[:, 2], o.c1, o.c2)

    def _branch(self, d_ave: float) -> bool:
        pen = bool(d_ave >= self.options.s)
        if self.options.latch_switch and self.penalized:
            pen = True
        return pen

    def fitness(self, results: list[TrialResult]) -> np.ndarray:
        """Eq. (8) over one generation (distance alone during the initial draws)."""
        m = _metrics(list(results))
        if self.initializing:
            self._batch_penalized = False
            return self._score(m, False)
        self._batch_penalized = self._branch(float(np.mean(m[:, 0])))
        return self._score(m, self._batch_penalized)

    # -- ask / tell --------------------------------------------------------------
    def _ask(self, max_n: int) -> np.ndarray:
        o = self.options
        if self.initializing:
            n = min(o.init_batch, max_n)
            self.last_origins = ["init"] * n
            return self.rng.uniform(-1.0, 1.0, size=(n, self.dim))
        n = min(o.lam, max_n)
        children = np.empty((n, self.dim))
        origins = []
        for k in range(n):
            if self.rng.random() < o.crossover_rate:
                idx = self.rng.choice(len(self.parents), size=o.crossover_parents, replace=False)
                child = self.parents[idx].mean(axis=0)
                if o.mutate_after_crossover:
                    child = child + self.rng.normal(0.0, o.sigma, self.dim)
                origins.append("crossover")
            else:
                child = self.parents[self.rng.integers(len(self.parents))] + self.rng.normal(
                    0.0, o.sigma, self.dim
                )
                origins.append("mutation")
            children[k] = child
        self.last_origins = origins
        self.n_children += n
        self.n_crossover += origins.count("crossover")
        return np.clip(children, -1.0, 1.0)

    def _tell(
        self, candidates: np.ndarray, results: list[TrialResult], fitness: np.ndarray
    ) -> None:
        o = self.options
        m = _metrics(results)
        first = self.n_told
        if self.initializing:
            self.init_draws += len(candidates)
            for k in range(len(candidates)):
                if m[k, 0] >= o.init_distance:
                    self._init_x.append(candidates[k])
                    self._init_m.append(m[k])
                    self._init_trial.append(first + k)
                    self._init_result.append(results[k])
            if len(self._init_x) >= o.mu:
                self.parents = np.array(self._init_x)
                self.parent_metrics = np.array(self._init_m)
                self.parent_trials = list(self._init_trial)
                self.parent_results = list(self._init_result)
                pen = self._branch(float(np.mean(self.parent_metrics[:, 0])))
                self._set_branch(pen)
                self._select(np.empty((0, self.dim)), np.empty((0, 3)), [], [])
            return
        self._set_branch(self._batch_penalized)
        self._select(candidates, m, list(range(first, first + len(candidates))), results)

    def _set_branch(self, penalized: bool) -> None:
        if penalized and not self.penalized and self.switch_generation is None:
            self.switch_generation = self.generation
        self.penalized = penalized

    def _select(
        self, x: np.ndarray, m: np.ndarray, trials: list[int], results: list[TrialResult]
    ) -> None:
        """Plus-selection: the best mu of parents + offspring, parents first on ties."""
        all_x = np.concatenate([self.parents, x])
        all_m = np.concatenate([self.parent_metrics, m])
        all_t = self.parent_trials + trials
        all_r = self.parent_results + list(results)
        f = self._score(all_m, self.penalized)
        order = np.argsort(-f, kind="stable")[: self.options.mu]
        self.parents = all_x[order]
        self.parent_metrics = all_m[order]
        self.parent_fitness = f[order]
        self.parent_trials = [all_t[i] for i in order]
        self.parent_results = [all_r[i] for i in order]

    def _update_best(
        self, cand: np.ndarray, results: list[TrialResult], fit: np.ndarray, first: int
    ) -> None:
        if self.initializing:
            super()._update_best(cand, results, fit, first)
            return
        self._best_x = self.parents[0].astype(np.float32)
        self._best_fitness = float(self.parent_fitness[0])
        self._best_result = self.parent_results[0]
        self._best_trial = self.parent_trials[0]

    # -- reporting ---------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        s = super().state_dict()
        s.update(
            {
                "init_draws": self.init_draws,
                "initializing": self.initializing,
                "penalized": self.penalized,
                "switch_generation": self.switch_generation,
                "parent_trials": list(self.parent_trials),
                "parent_fitness": [float(v) for v in self.parent_fitness],
                "n_crossover": self.n_crossover,
                "n_children": self.n_children,
            }
        )
        return s

    def report(self) -> dict[str, Any]:
        return {
            "initial random draws": self.init_draws,
            "initial population complete": not self.initializing,
            "eq. (8) penalized branch": self.penalized,
            "switched at generation": self.switch_generation,
            "crossover children": f"{self.n_crossover} of {self.n_children}",
        }
