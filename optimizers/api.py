"""Convenience entry points: :func:`make` an optimizer by name, :func:`minimize` a function.

Both need only numpy (and pycma for ``cma``); nothing here imports an env.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import Optimizer
from .registry import Registry, default_registry


def make(
    name: str,
    dim: int,
    seed: int = 0,
    budget: int = 1000,
    options: Any = None,
    bounds: Any = None,
    x0: Any = None,
    registry: Registry | None = None,
) -> Optimizer:
    """Create the registered optimizer ``name``.

    :param name: a registered name (``paper-es``, ``cma``, ``random`` or a plugin's).
    :param dim: dimension of the search space.
    :param seed: seed.
    :param budget: trial budget.
    :param options: options mapping or instance.
    :param bounds: ``(low, high)``; None means ``(-1, 1)``.
    :param x0: None or a start point inside the bounds.
    :param registry: where to look ``name`` up (default: :func:`default_registry`).
    :raises RegistryError: unknown name.
    :raises OptionsError: bad argument or option.
    """
    reg = registry if registry is not None else default_registry()
    return reg.create(
        name,
        dim=dim,
        seed=seed,
        budget=budget,
        options=options,
        bounds=(-1.0, 1.0) if bounds is None else bounds,
        x0=x0,
    )


@dataclass(frozen=True)
class MinimizeResult:
    """Outcome of :func:`minimize`.

    :param x: the best evaluated point (float64, ``(dim,)``), a valid one when any was.
    :param fun: ``fun(x)`` at that point.
    :param nfev: number of evaluations.
    :param optimizer: the optimizer's name.
    :param nit: number of generations (told batches).
    """

    x: np.ndarray
    fun: float
    nfev: int
    optimizer: str
    nit: int


def minimize(
    fun: Callable[[np.ndarray], float],
    dim: int,
    *,
    optimizer: str = "cma",
    budget: int,
    seed: int = 0,
    options: Any = None,
    bounds: Any = (-1.0, 1.0),
    x0: Any = None,
) -> MinimizeResult:
    """Minimize ``fun`` over the box with a registered optimizer (told ``fun(x)`` as the loss).

    A NaN or infinite ``fun(x)`` makes the trial invalid: it never becomes the
    result while a valid point exists; ``fun`` is NaN (or inf) only when no
    evaluation was finite.

    :param fun: the objective, called with a float64 array of shape ``(dim,)``.
    :param dim: dimension.
    :param optimizer: a registered name.
    :param budget: number of evaluations at most.
    :param seed: seed.
    :param options: the optimizer's options.
    :param bounds: ``(low, high)``.
    :param x0: None or a start point inside the bounds.
    """
    opt = make(optimizer, dim, seed=seed, budget=budget, options=options, bounds=bounds, x0=x0)
    fs: list[float] = []
    while not opt.done():
        xs = opt.ask()
        f = [float(fun(x.copy())) for x in xs]
        fs.extend(f)
        opt.tell(xs, f)
    x = opt.best().x
    assert opt.best_trial is not None
    return MinimizeResult(
        x=x, fun=fs[opt.best_trial], nfev=opt.n_told, optimizer=optimizer, nit=opt.generation
    )
