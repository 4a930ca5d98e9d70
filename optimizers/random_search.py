"""``random``: uniform random search in the box, the floor every optimizer must beat.

Candidates are drawn independently and uniformly (in the unit box, mapped
affinely to ``[lower, upper]``) from the optimizer's private generator,
``batch_size`` at a time (the batch only sets how many trials run in
parallel; results do not depend on it other than through the draw order,
which is fixed by the seed). Trials are ranked by their ``loss``; ``best()``
(and ``recommend()``) is the best valid trial so far. ``x0`` is ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import BaseOptions, Optimizer, OptionsError, TrialResult, option


@dataclass(frozen=True)
class RandomSearchOptions(BaseOptions):
    """Options of ``random``."""

    batch_size: int = option(16, "candidates per ask (trials evaluated in parallel)")


class RandomSearch(Optimizer):
    """Uniform random search (the baseline)."""

    Options = RandomSearchOptions
    summary = "uniform random search in the box (the floor)"

    def validate(self) -> None:
        if self.options.batch_size < 1:
            raise OptionsError("batch_size must be >= 1")

    def _ask(self, max_n: int) -> np.ndarray:
        n = min(self.options.batch_size, max_n)
        self.last_origins = ["random"] * n
        return self.rng.uniform(-1.0, 1.0, size=(n, self.dim))

    def _tell(self, candidates: np.ndarray, results: list[TrialResult], losses: np.ndarray) -> None:
        del candidates, results, losses  # stateless apart from best(), kept by the base

    def report(self) -> dict[str, Any]:
        return {}
