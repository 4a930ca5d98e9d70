"""An outside optimizer plugin: (1+1) hill climbing, found only through its entry point.

It lives outside ``optimizers/`` and is registered by the ``entry_points.txt``
of the ``nao_walk_demo_plugin-0.1.0.dist-info`` directory beside it: put this
directory on ``PYTHONPATH`` and ``importlib.metadata`` finds it, exactly as it
finds an installed third-party package.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from optimizers.base import BaseOptions, Optimizer, option


@dataclass(frozen=True)
class HillClimbOptions(BaseOptions):
    """Options of ``demo-hill``."""

    sigma: float = option(0.2, "mutation standard deviation (units of the box half-width)")


class HillClimb(Optimizer):
    """(1+1) hill climbing from the box centre, or from ``x0`` (a demo plugin)."""

    Options = HillClimbOptions
    summary = "demo plugin: (1+1) hill climbing"

    def _ask(self, max_n: int) -> np.ndarray:
        # Unit-box coordinates; the base class maps them to the user's bounds.
        if self._best_u is not None:
            center = self._best_u
        elif self.x0_unit is not None:
            center = self.x0_unit
        else:
            center = np.zeros(self.dim)
        self.last_origins = ["mutation"]
        return (center + self.rng.normal(0.0, self.options.sigma, self.dim))[None, :]

    def _tell(self, candidates, results, losses) -> None:
        del candidates, results, losses  # the base class keeps the best (smallest loss)
