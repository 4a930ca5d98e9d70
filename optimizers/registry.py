"""Optimizer registry: name -> factory, filled from the entry-point group.

Plugins declare themselves in their package metadata::

    [options.entry_points]
    nao_walk_env.optimizers =
        my-opt = my_package.module:MyOptimizer

and are found through :func:`importlib.metadata.entry_points`, so a third-party
package adds an optimizer without touching this code. The built-in optimizers
are also registered by name here, so a source checkout that is not installed
still finds them; an entry point naming the same object is not a duplicate.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib import metadata
from typing import Any

#: The entry-point group plugins use.
GROUP = "nao_walk_env.optimizers"

#: Built-ins, as ``module:attribute`` (same spelling as setup.cfg).
BUILTINS: dict[str, str] = {
    "paper-es": "optimizers.paper_es:PaperES",
    "cma": "optimizers.cma_es:CMAES",
    "random": "optimizers.random_search:RandomSearch",
}


class RegistryError(LookupError):
    """Unknown or duplicate optimizer name, or a plugin that fails to load."""


class Registry:
    """Maps optimizer names to factories.

    A factory is called ``factory(dim=, seed=, budget=, options=, bounds=, x0=)``
    (an :class:`~optimizers.base.Optimizer` subclass is one).
    """

    def __init__(self) -> None:
        self._targets: dict[str, str | Callable[..., Any]] = {}
        self._loaded: dict[str, Callable[..., Any]] = {}

    def register(self, name: str, factory: str | Callable[..., Any]) -> None:
        """Add ``name``; ``factory`` is a callable or a ``module:attribute`` string.

        :param name: the optimizer's name on the command line.
        :param factory: the optimizer class (or any callable returning one).
        :raises RegistryError: when ``name`` is taken by a different factory.
        """
        old = self._targets.get(name)
        if old is not None and _key(old) != _key(factory):
            raise RegistryError(
                f"optimizer name {name!r} registered twice: {_key(old)} and {_key(factory)}"
            )
        self._targets[name] = factory

    def names(self) -> list[str]:
        """Sorted registered names."""
        return sorted(self._targets)

    def get(self, name: str) -> Callable[..., Any]:
        """Return the factory of ``name``, importing it on first use.

        :param name: a registered name.
        :raises RegistryError: unknown name (the message lists the known ones) or import failure.
        """
        if name not in self._targets:
            raise RegistryError(
                f"unknown optimizer {name!r}; known: {', '.join(self.names()) or 'none'}"
            )
        if name not in self._loaded:
            target = self._targets[name]
            if isinstance(target, str):
                try:
                    module, _, attr = target.partition(":")
                    obj: Any = importlib.import_module(module)
                    for part in attr.split("."):
                        obj = getattr(obj, part)
                except Exception as exc:  # noqa: BLE001 - report any plugin failure
                    raise RegistryError(
                        f"optimizer {name!r} ({target}) failed to load: {exc}"
                    ) from exc
                target = obj
            self._loaded[name] = target
        return self._loaded[name]

    def create(
        self,
        name: str,
        dim: int,
        seed: int,
        budget: int,
        options: Any = None,
        bounds: Any = (-1.0, 1.0),
        x0: Any = None,
    ) -> Any:
        """Instantiate optimizer ``name``.

        :param name: registered name.
        :param dim: dimension of the search space.
        :param seed: seed.
        :param budget: trial budget.
        :param options: options mapping or instance.
        :param bounds: ``(low, high)``, scalars or arrays of shape ``(dim,)``.
        :param x0: None or a start point inside the bounds.
        """
        return self.get(name)(
            dim=dim, seed=seed, budget=budget, options=options, bounds=bounds, x0=x0
        )


def _key(factory: str | Callable[..., Any]) -> str:
    if isinstance(factory, str):
        return factory
    return f"{factory.__module__}:{factory.__qualname__}"


def load_entry_points(registry: Any, group: str = GROUP) -> None:
    """Register every entry point of ``group`` (without importing them yet).

    :param registry: the registry to fill: anything with ``register(name, target)``
        (the run machinery's driver registry uses this too).
    :param group: the entry-point group.
    """
    seen: dict[str, str] = {}
    for ep in metadata.entry_points(group=group):
        # The same distribution found twice on sys.path gives equal entry points.
        if seen.get(ep.name) == ep.value:
            continue
        seen[ep.name] = ep.value
        registry.register(ep.name, ep.value)


def default_registry() -> Registry:
    """A registry holding the built-ins and every installed plugin."""
    reg = Registry()
    for name, target in BUILTINS.items():
        reg.register(name, target)
    load_entry_points(reg)
    return reg
