"""``paper-es``: the (mu+lambda)-ES of Uchitane & Hatanaka (docs/method.md section 4).

What the paper states, and how it is implemented here (env-agnostic: every
number comes from the trials' :class:`~optimizers.base.TrialResult`). The
measurements behind the defaults the paper leaves open (``sigma``, the
crossover reading) are in ``docs/results/optimizers-notes.md``.

- (40+40)-ES: ``mu = 40`` parents, ``lam = 40`` offspring per generation, the
  best ``mu`` of the ``mu + lam`` survive (plus-selection; parents first on ties).
- Initial population: uniform random individuals in the box are drawn
  (``init_batch`` at a time) until ``mu`` of them reach ``init_threshold``
  (their distance, see below, ``>= init_threshold``); those are the first
  parents. ``init_threshold`` None (default) accepts every valid draw, so for
  a generic problem the first ``mu`` draws are the parents; an env run sets
  it to the distance (m) a random gait must walk. The draws are real trials,
  counted in the budget and reported (``init_draws``). Batches run in
  parallel, so the last one may bring more acceptable individuals than
  needed: then the best ``mu`` of all accepted ones (by fitness) are kept. If
  the budget runs out first, ``best()`` is the best draw.
- Mutation: zero-mean normal noise, standard deviation ``sigma`` in units of
  the box's half-width, added to one parent drawn uniformly; the child is
  clipped to the box. The paper gives no step size; the default 0.2 was
  chosen by measurement on the walking task.
- Crossover with probability ``crossover_rate`` (5%): the child is the
  centroid of parents. **Reading:** the paper does not give the number of
  parents; its word (重心, centre of mass) reads most naturally as the
  centroid of the whole parent set, ``crossover_parents = 0`` (the default);
  ``k >= 2`` averages ``k`` distinct parents drawn uniformly. The paper does
  not say that the centroid child is mutated: ``mutate_after_crossover``
  False (default) leaves it as is. This reading is also the best or tied
  best of the variants measured (``experiments/crossover.py``), so it is
  kept. An all-parent centroid child is one point per generation (several
  such children of one generation coincide).
- Fitness, eq. (8), from each trial's metrics (maximized, as in the paper)::

      f_i = d_i                 if d_ave < s
            d_i - penalty_i     otherwise

  with ``d_i`` = ``metrics["distance"]`` (``-loss`` when absent) and
  ``penalty_i`` = ``metrics["penalty"]`` (0 when absent), the problem's
  already weighted ``c1 |d_iy| + c2 sum_t |g_iy| dt`` (so the weights have one
  source: whoever supplies the penalty). For a problem without a penalty the
  two branches agree and ``s`` is irrelevant. ``tell`` returns (and
  ``best()`` reports) the loss ``-f_i``, like every optimizer. **Reading:**
  ``d_ave`` is "the average over all individuals of that generation": with
  plus-selection the generation is the ``mu`` current parents and the
  ``lam`` offspring just evaluated, so ``d_ave`` is the mean distance over
  both (valid trials only); for the first parents, the mean over the
  accepted initial individuals. At selection the parents are re-scored under
  the same branch as the offspring, so parents and offspring are always
  compared by one rule. During the initial draws fitness is distance alone.
  With ``latch_switch`` the penalized branch, once reached, is kept even if
  the mean falls back below ``s``.
- Non-finite trials (loss or a metric NaN/inf) are invalid: loss
  ``INVALID_LOSS``, never a parent ahead of a valid trial, never accepted
  into the initial population, and left out of ``d_ave`` (they cannot switch
  the branch). Scoring only uses the base class's cleaned numbers.
- ``best()`` and ``recommend()`` are the elite (best parent under the current
  branch) once the first parents exist, the best initial draw before that.
  Under a fixed branch plus-selection never loses it.

Remedies for the elite's luck (options, all off by default: with the defaults
this is the paper's ES, candidate for candidate). Plus-selection keeps a parent
scored once, on one reset seed, for as long as it survives, so over a long run
the elite drifts to individuals whose single score was a lucky outlier.

- ``rescore_parents``: every generation asks the ``mu`` surviving parents again
  (origin ``"rescore"``, each a fresh trial: a run gives every trial index its
  own reset seeds) before the ``lam`` offspring, in one batch of ``mu + lam``.
  A parent's distance and penalty are the means over all its valid
  evaluations so far, and eq. (8) is applied to those means under the
  generation's branch; offspring have their one evaluation. A lucky score is
  thus averaged away once the parent survives a few generations. ``d_ave`` is
  the mean distance over the generation's *fresh* valid trials (the parents'
  new evaluations and the offspring), not over stored scores. A non-finite
  re-evaluation is a failure of the parent: it marks the parent invalid for
  good (it ranks behind every valid individual, so it is dropped as soon as
  ``mu`` valid ones exist). Cost: ``mu`` extra trials per generation, counted
  in the budget like every trial (``report()``'s "parent re-evaluations"). A
  budget cut mid-generation asks the parents first, then as many offspring as
  fit (possibly none). ``tell`` returns each trial's own eq. (8) score (a
  re-evaluation's single score, not its parent's mean); ``best()`` and
  ``recommend()`` are the elite by its mean score (``best().result`` and
  ``best_trial`` are the elite's first evaluation); the elite can still be
  an offspring scored once, until the next generation asks it again
  (``report()``'s "elite's evaluations").
- ``selection = "comma"``: (mu, lam)-selection, the next parents are the best
  ``mu`` of the ``lam`` offspring only, so no score survives a generation.
  Needs ``lam >= mu``; (40, 40) has no selection pressure at all (every
  offspring survives), so use e.g. ``mu = 20, lam = 40`` or ``mu = 40, lam =
  80``. Only when fewer than ``mu`` offspring are valid (or a budget cut
  leaves fewer than ``mu``) do the best old parents fill the places, so an
  invalid trial never becomes a parent ahead of a valid one. ``d_ave`` is the
  mean over the offspring (the generation being selected). The elite can be
  lost: ``best()`` is the best single-scored trial seen since the first
  parents, its score recomputed under the current branch (as plus-selection
  does for its parents), and ``recommend()`` the current best parent (the
  best offspring of the last generation), the point comma-selection would
  deploy. With comma, re-scoring parents is pointless (they do not survive)
  and refused.
- ``K > 1``: scoring each candidate on K reset seeds (the run machinery's
  ``--seeds-per-candidate``, a property of the task, not of this optimizer)
  averages every score, offspring's included, at K times the episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import INVALID_LOSS, BaseOptions, Optimizer, OptionsError, TrialResult, option

#: eq. (8)'s fitness of an invalid trial (the loss INVALID_LOSS, negated).
_INVALID_FITNESS = -INVALID_LOSS


@dataclass(frozen=True)
class PaperESOptions(BaseOptions):
    """Options of ``paper-es``."""

    mu: int = option(40, "parents (and survivors) per generation; the paper's 40")
    lam: int = option(40, "offspring per generation; the paper's 40")
    sigma: float = option(0.2, "mutation standard deviation in units of the box half-width")
    crossover_rate: float = option(0.05, "probability that a child comes from a centroid; paper 5%")
    crossover_parents: int = option(
        0, "parents averaged into a crossover child: 0 all mu (the centroid), k >= 2 k of them"
    )
    mutate_after_crossover: bool = option(
        False, "add mutation noise to crossover children too (the paper does not say so)"
    )
    init_threshold: float | None = option(
        None, "distance an initial random draw must reach to become a parent; null: any draw"
    )
    init_batch: int = option(40, "random individuals drawn per batch of the initial population")
    s: float = option(
        1.0, "eq. (8): mean generation distance from which penalties apply (moot without one)"
    )
    latch_switch: bool = option(False, "keep the penalized branch once the mean has crossed s")
    rescore_parents: bool = option(
        False, "re-evaluate the mu parents every generation; parents ranked by their mean score"
    )
    selection: str = option(
        "plus", "plus: best mu of parents and offspring (the paper); comma: of offspring only"
    )


def _distance_penalty(results: list[TrialResult]) -> tuple[np.ndarray, np.ndarray]:
    """Per trial: eq. (8)'s d_i (metric ``distance``, else ``-loss``) and weighted penalty."""
    d = np.array([r.metrics.get("distance", -r.loss) for r in results], dtype=np.float64)
    p = np.array([r.metrics.get("penalty", 0.0) for r in results], dtype=np.float64)
    return d, p


class PaperES(Optimizer):
    """The paper's (40+40)-ES: rejection-sampled start, Gaussian mutation, 5% centroid
    crossover, plus-selection, eq. (8) fitness (options: parent re-scoring, comma)."""

    Options = PaperESOptions
    summary = "the paper's (40+40)-ES with eq. (8) fitness (Uchitane & Hatanaka)"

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
        self.init_draws = 0
        self.penalized = False  # branch of eq. (8) of the last generation
        self.switch_generation: int | None = None
        self.d_ave: float | None = None  # eq. (8)'s mean of the last generation
        self.n_crossover = 0
        self.n_children = 0
        self.n_rescored = 0  # parent re-evaluations (trials) asked and told
        self._init: list[tuple[np.ndarray, float, float, int, TrialResult]] = []
        self.parents = np.empty((0, self.dim))
        self.parent_distance = np.empty(0)  # mean over the parent's valid evaluations
        self.parent_penalty = np.empty(0)  # likewise
        self.parent_fitness = np.empty(0)
        self.parent_trials: list[int] = []  # each parent's first evaluation
        self.parent_results: list[TrialResult] = []
        self.parent_n = np.empty(0)  # valid evaluations per parent (1 without re-scoring)
        self.parent_valid = np.empty(0, dtype=bool)  # False after a non-finite re-evaluation
        self._parent_sum_d = np.empty(0)
        self._parent_sum_p = np.empty(0)
        self._batch_penalized = False
        self._n_rescore = 0  # re-evaluations at the head of the pending batch
        self._comma_best: tuple[float, float] | None = None  # best()'s distance, penalty
        self._selected_init = False  # the last tell formed the first parents

    @property
    def comma(self) -> bool:
        """True under (mu, lam)-selection."""
        return self.options.selection == "comma"

    def validate(self) -> None:
        o = self.options
        if o.mu < 1 or o.lam < 1 or o.init_batch < 1:
            raise OptionsError("mu, lam and init_batch must be >= 1")
        if not 0.0 <= o.crossover_rate <= 1.0:
            raise OptionsError("crossover_rate must be in [0, 1]")
        if o.crossover_parents != 0 and not 2 <= o.crossover_parents <= o.mu:
            raise OptionsError("crossover_parents must be 0 (all mu) or between 2 and mu")
        if not o.sigma >= 0:
            raise OptionsError("sigma must be >= 0")
        if o.init_threshold is not None and not np.isfinite(o.init_threshold):
            raise OptionsError("init_threshold must be finite or null")
        if o.selection not in ("plus", "comma"):
            raise OptionsError(f"selection must be 'plus' or 'comma', got {o.selection!r}")
        if o.selection == "comma" and o.lam < o.mu:
            raise OptionsError(
                f"selection 'comma' needs lam >= mu (got mu={o.mu}, lam={o.lam}): the parents "
                "are chosen among the lam offspring only; e.g. mu=20, lam=40"
            )
        if o.selection == "comma" and o.rescore_parents:
            raise OptionsError(
                "rescore_parents has no effect with selection 'comma' (parents do not survive)"
            )

    @property
    def initializing(self) -> bool:
        """True while the initial population is being drawn."""
        return len(self.parents) < self.options.mu

    # -- eq. (8) ---------------------------------------------------------------
    @staticmethod
    def _score(d: np.ndarray, p: np.ndarray, valid: np.ndarray, penalized: bool) -> np.ndarray:
        f = d - p if penalized else d.copy()
        return np.where(valid & np.isfinite(f), f, _INVALID_FITNESS)

    def _branch(self, d_ave: float) -> bool:
        self.d_ave = d_ave
        pen = bool(d_ave >= self.options.s)
        if self.options.latch_switch and self.penalized:
            pen = True
        return pen

    def rank_losses(self, results: list[TrialResult]) -> np.ndarray:
        """Eq. (8) over one generation, negated (distance alone during the initial draws).

        Each trial is scored on its own evaluation (a parent's re-evaluation too).

        :param results: the batch's cleaned trial results.
        """
        d, p = _distance_penalty(list(results))
        valid = self._valid
        if self.initializing:
            self._batch_penalized = False
            return -self._score(d, p, valid, False)
        if self.options.rescore_parents or self.comma:
            self._batch_penalized = self._fresh_branch(d[valid])
        else:
            # d_ave: the generation is the mu parents and the lam offspring (valid ones).
            pool = np.concatenate([self.parent_distance, d[valid]])
            self._batch_penalized = self._branch(float(np.mean(pool)))
        return -self._score(d, p, valid, self._batch_penalized)

    def _fresh_branch(self, fresh: np.ndarray) -> bool:
        """Eq. (8)'s branch from the generation's fresh valid distances (re-scoring, comma).

        Without any, the valid parents' mean distances stand in; without those
        the branch stays as it is.

        :param fresh: the distances of the batch's valid trials.
        """
        if fresh.size == 0:
            fresh = self.parent_distance[self.parent_valid]
        if fresh.size == 0:
            return self.penalized
        return self._branch(float(np.mean(fresh)))

    # -- ask / tell --------------------------------------------------------------
    def _ask(self, max_n: int) -> np.ndarray:
        o = self.options
        self._n_rescore = 0
        if self.initializing:
            n = min(o.init_batch, max_n)
            self.last_origins = ["init"] * n
            return self.rng.uniform(-1.0, 1.0, size=(n, self.dim))
        if o.rescore_parents:
            self._n_rescore = min(len(self.parents), max_n)
            max_n -= self._n_rescore
        n = min(o.lam, max_n)
        children, origins = self._children(n)
        self.last_origins = ["rescore"] * self._n_rescore + origins
        self.n_children += n
        self.n_crossover += origins.count("crossover")
        return np.concatenate([self.parents[: self._n_rescore], np.clip(children, -1.0, 1.0)])

    def _children(self, n: int) -> tuple[np.ndarray, list[str]]:
        """``n`` offspring of the parents (mutation or crossover) and their origins."""
        o = self.options
        children = np.empty((n, self.dim))
        origins = []
        centroid = self.parents.mean(axis=0)
        for k in range(n):
            if self.rng.random() < o.crossover_rate:
                if o.crossover_parents == 0:
                    child = centroid.copy()
                else:
                    idx = self.rng.choice(
                        len(self.parents), size=o.crossover_parents, replace=False
                    )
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
        return children, origins

    def _tell(self, candidates: np.ndarray, results: list[TrialResult], losses: np.ndarray) -> None:
        del losses  # eq. (8) is recomputed at selection, parents and offspring under one branch
        d, p = _distance_penalty(results)
        valid = self._valid
        first = self.n_told
        self._selected_init = False
        if self.initializing:
            self._tell_init(candidates, results, d, p, valid, first)
            return
        self._set_branch(self._batch_penalized)
        r = self._n_rescore
        if r:
            self._add_evaluations(d[:r], p[:r], valid[:r])
            candidates, results = candidates[r:], results[r:]
            d, p, valid, first = d[r:], p[r:], valid[r:], first + r
        n = len(candidates)
        self._select(
            np.concatenate([self.parents, candidates]),
            np.concatenate([self._parent_sum_d, d]),
            np.concatenate([self._parent_sum_p, p]),
            np.concatenate([self.parent_n, np.ones(n)]),
            np.concatenate([self.parent_valid, valid]),
            self.parent_trials + list(range(first, first + n)),
            self.parent_results + list(results),
            offspring_first=self.comma,
        )

    def _tell_init(
        self,
        candidates: np.ndarray,
        results: list[TrialResult],
        d: np.ndarray,
        p: np.ndarray,
        valid: np.ndarray,
        first: int,
    ) -> None:
        """One batch of initial draws; the first parents once mu are accepted."""
        o = self.options
        self.init_draws += len(candidates)
        for k in range(len(candidates)):
            if valid[k] and (o.init_threshold is None or d[k] >= o.init_threshold):
                self._init.append((candidates[k], d[k], p[k], first + k, results[k]))
        if len(self._init) >= o.mu:
            x, dd, pp, tt, rr = zip(*self._init, strict=True)
            pen = self._branch(float(np.mean(dd)))
            self._set_branch(pen)
            self._select(
                np.array(x),
                np.array(dd),
                np.array(pp),
                np.ones(len(x)),
                np.ones(len(x), bool),
                list(tt),
                list(rr),
            )
            self._selected_init = True

    def _add_evaluations(self, d: np.ndarray, p: np.ndarray, valid: np.ndarray) -> None:
        """Fold the parents' re-evaluations (in parent order) into their means.

        A non-finite re-evaluation marks its parent invalid for good.
        """
        r = len(d)
        self.n_rescored += r
        self._parent_sum_d[:r] += np.where(valid, d, 0.0)
        self._parent_sum_p[:r] += np.where(valid, p, 0.0)
        self.parent_n[:r] += valid
        self.parent_valid[:r] &= valid

    def _set_branch(self, penalized: bool) -> None:
        if penalized and not self.penalized and self.switch_generation is None:
            self.switch_generation = self.generation
        self.penalized = penalized

    def _select(
        self,
        x: np.ndarray,
        sum_d: np.ndarray,
        sum_p: np.ndarray,
        n: np.ndarray,
        valid: np.ndarray,
        trials: list[int],
        results: list[TrialResult],
        offspring_first: bool = False,
    ) -> None:
        """The best mu by eq. (8) on mean distance and penalty, valid first.

        Plus-selection: earlier entries (parents) first on ties. Comma
        (``offspring_first``): valid offspring before valid parents, which only
        fill places the valid offspring cannot.

        :param x: the pool (the parents first, then the offspring).
        :param sum_d: per entry, the sum of its valid evaluations' distances.
        :param sum_p: likewise for the penalties.
        :param n: per entry, its valid evaluations (>= 1 for a valid entry).
        :param valid: per entry, False when any of its evaluations was not finite.
        :param trials: per entry, the index of its first evaluation.
        :param results: per entry, its first evaluation's result.
        :param offspring_first: comma-selection's order.
        """
        valid = valid & (n > 0)
        safe = np.maximum(n, 1.0)
        d, p = sum_d / safe, sum_p / safe
        f = self._score(d, p, valid, self.penalized)
        keys: tuple[np.ndarray, ...] = (-f, ~valid)
        if offspring_first:
            is_parent = np.arange(len(x)) < len(self.parents)
            keys = (-f, is_parent, ~valid)
        order = np.lexsort(keys)[: self.options.mu]  # stable: parents first on ties
        self.parents = x[order]
        self.parent_distance = d[order]
        self.parent_penalty = p[order]
        self.parent_fitness = f[order]
        self.parent_trials = [trials[i] for i in order]
        self.parent_results = [results[i] for i in order]
        self.parent_n = n[order]
        self.parent_valid = valid[order]
        self._parent_sum_d = sum_d[order]
        self._parent_sum_p = sum_p[order]

    def _update_best(
        self,
        unit: np.ndarray,
        cand: np.ndarray,
        results: list[TrialResult],
        losses: np.ndarray,
        valid: np.ndarray,
        first: int,
    ) -> None:
        if self.initializing:
            super()._update_best(unit, cand, results, losses, valid, first)
            return
        if self.comma and not self._selected_init:
            self._update_comma_best(unit, cand, results, valid, first)
            return
        self._set_best(
            self.parents[0],
            self.from_unit(self.parents[0]),
            -float(self.parent_fitness[0]),
            bool(self.parent_valid[0]),
            self.parent_results[0],
            self.parent_trials[0],
        )
        if self.comma:
            self._comma_best = (float(self.parent_distance[0]), float(self.parent_penalty[0]))

    def _update_comma_best(
        self,
        unit: np.ndarray,
        cand: np.ndarray,
        results: list[TrialResult],
        valid: np.ndarray,
        first: int,
    ) -> None:
        """Comma: best() is the best single-scored trial seen, all under the current branch."""
        assert self._comma_best is not None
        bd, bp = self._comma_best
        keep = np.array([self._best_valid])
        self._best_loss = -float(
            self._score(np.array([bd]), np.array([bp]), keep, self.penalized)[0]
        )
        d, p = _distance_penalty(results)
        f = self._score(d, p, valid, self.penalized)
        for i in range(len(cand)):
            if (bool(valid[i]), float(f[i])) > (self._best_valid, -self._best_loss):
                self._set_best(
                    unit[i], cand[i], -float(f[i]), bool(valid[i]), results[i], first + i
                )
                self._comma_best = (float(d[i]), float(p[i]))

    def _recommend_unit(self) -> np.ndarray | None:
        return None if self.initializing else self.parents[0].copy()

    # -- reporting ---------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        s = super().state_dict()
        s.update(
            {
                "init_draws": self.init_draws,
                "initializing": self.initializing,
                "penalized": self.penalized,
                "switch_generation": self.switch_generation,
                "d_ave": self.d_ave,
                "parent_trials": list(self.parent_trials),
                "parent_fitness": [float(v) for v in self.parent_fitness],
                "n_crossover": self.n_crossover,
                "n_children": self.n_children,
            }
        )
        if self.options.rescore_parents:  # only then: old runs' checkpoints stay comparable
            s["n_rescored"] = self.n_rescored
            s["parent_evaluations"] = [int(v) for v in self.parent_n]
            s["parent_valid"] = [bool(v) for v in self.parent_valid]
        if self.comma:
            s["selection"] = "comma"
        return s

    def report(self) -> dict[str, Any]:
        out = {
            "initial random draws": self.init_draws,
            "initial population complete": not self.initializing,
            "eq. (8) penalized branch": self.penalized,
            "eq. (8) last d_ave": self.d_ave,
            "switched at generation": self.switch_generation,
            "crossover children": f"{self.n_crossover} of {self.n_children}",
        }
        if self.options.rescore_parents:
            out["parent re-evaluations (trials)"] = self.n_rescored
            out["elite's evaluations"] = int(self.parent_n[0]) if len(self.parent_n) else None
            out["parents' mean evaluations"] = (
                round(float(np.mean(self.parent_n)), 2) if len(self.parent_n) else None
            )
        if self.comma:
            o = self.options
            out["selection"] = f"comma ({o.mu}, {o.lam}): recommend() is the best parent"
        return out
