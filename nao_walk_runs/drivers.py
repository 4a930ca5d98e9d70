"""The drivers that train into run folders, found by name: built in or declared by a package.

A *driver* runs one training run into a run folder (:mod:`nao_walk_runs.runfolder`)
on an episode budget: the ask/tell loop of :mod:`nao_walk_runs.driver` (every
optimizer plugin), or an RL library's own loop (:mod:`baselines`'s SB3
drivers). ``nao-walk compare`` plans and runs its entries through this
registry, so it knows no driver by name, and ``nao-walk evaluate``/``replay``
load a trained policy through the driver of its env.

Drivers declare themselves in their package metadata, like the optimizers::

    [options.entry_points]
    nao_walk_runs.drivers =
        sb3 = baselines.sb3_baseline:DRIVER

The entry point's name is the driver's :attr:`Driver.kind`, recorded as each
run's ``kind`` in ``compare.json``; its object is a :class:`Driver`. The
ask/tell driver is also registered here, so a source checkout that is not
installed still finds it. A kind registered twice with different objects is
refused, and so is an entry name two drivers take on the same env.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optimizers import registry as entry_points

from .errors import RunError
from .policies import Act

#: The entry-point group drivers use.
GROUP = "nao_walk_runs.drivers"


@dataclass(frozen=True)
class Driver:
    """What the run machinery needs of a driver.

    :param kind: its name (the entry point's), recorded as a run's ``kind``.
    :param summary: what it trains, in a few words (for listings and errors).
    :param env_ids: the envs it trains on (``nao_walk_env:NaoWalk-v0``...).
    :param names: the entry names it takes (optimizer or algorithm names).
    :param prepare: ``(name, budget, seed, env_kwargs, options, *, seeds_per_candidate,
        holdout, holdout_every, holdout_seed) -> config``: validate a run and return its
        ``config.json`` content, nothing written; raises ``ValueError``, ``LookupError``
        or :class:`RunError` on bad input, ``ImportError`` for a missing optional package.
    :param run: ``(out, config, *, progress, resume)``: train into the run folder ``out``
        (``resume``: continue the unfinished run there).
    :param resumes: ``config -> bool``: an unfinished run of this config continues from
        its folder; if not, it starts again from scratch (and reproduces its trials).
    :param load_policy: ``(policy.json content, env, weights path) -> act``: rebuild a
        policy this driver saved (None: its runs save no ``policy.json``).
    """

    kind: str
    summary: str
    env_ids: tuple[str, ...]
    names: Callable[[], Sequence[str]]
    prepare: Callable[..., dict[str, Any]]
    run: Callable[..., Any]
    resumes: Callable[[Mapping[str, Any]], bool]
    load_policy: Callable[[Mapping[str, Any], Any, Path], Act] | None = None


def _ask_tell_prepare(
    name: str,
    budget: int,
    seed: int,
    env_kwargs: Mapping[str, Any],
    options: Mapping[str, Any] | None,
    **common: Any,
) -> dict[str, Any]:
    """:func:`nao_walk_runs.driver.prepare_config` of one run (serial: runs go side by side)."""
    from .driver import prepare_config

    return prepare_config(
        name, options, budget, seed, env_kwargs, backend="serial", workers=1, **common
    )


def _ask_tell_run(out: Path, config: Mapping[str, Any], *, progress: bool, resume: bool) -> Any:
    """:func:`nao_walk_runs.driver.run_optimization`, new or resumed."""
    from .driver import run_optimization

    return run_optimization(out, None if resume else config, resume=resume, progress=progress)


def _optimizer_names() -> list[str]:
    from optimizers.registry import default_registry as optimizers

    return optimizers().names()


#: The ask/tell driver: every optimizer plugin on ``NaoWalk-v0``, ``-v1`` and ``T1Walk-v0``-``v2``.
ASK_TELL = Driver(
    kind="optimize",
    summary="optimizer plugins, ask/tell",
    env_ids=("nao_walk_env:NaoWalk-v0", "nao_walk_env:NaoWalk-v1", "nao_walk_env:T1Walk-v0",
             "nao_walk_env:T1Walk-v1", "nao_walk_env:T1Walk-v2"),
    names=_optimizer_names,
    prepare=_ask_tell_prepare,
    run=_ask_tell_run,
    resumes=lambda config: True,
)

#: Built-ins, as ``module:attribute`` (same spelling as setup.cfg).
BUILTINS: dict[str, str] = {"optimize": "nao_walk_runs.drivers:ASK_TELL"}


def short_env_id(env_id: str) -> str:
    """``NaoWalk-v0`` of ``nao_walk_env:NaoWalk-v0`` (and of itself)."""
    return env_id.split(":")[-1]


class DriverRegistry:
    """Maps driver kinds to :class:`Driver` objects, loaded on first use."""

    def __init__(self) -> None:
        self._targets: dict[str, str | Driver] = {}
        self._loaded: dict[str, Driver] = {}

    def register(self, kind: str, target: str | Driver) -> None:
        """Add a driver: a :class:`Driver` or its ``module:attribute``.

        :param kind: the driver's name.
        :param target: the driver, or where to find it.
        :raises RunError: ``kind`` is taken by another target.
        """
        old = self._targets.get(kind)
        if old is not None and _key(old) != _key(target):
            raise RunError(f"driver {kind!r} registered twice: {_key(old)} and {_key(target)}")
        self._targets[kind] = target

    def kinds(self) -> list[str]:
        """Registered kinds, sorted."""
        return sorted(self._targets)

    def get(self, kind: str) -> Driver:
        """The driver of ``kind``, imported on first use.

        :raises RunError: unknown kind, a target that fails to load or is not a
            :class:`Driver` of that kind.
        """
        if kind not in self._targets:
            raise RunError(f"unknown driver {kind!r}; known: {', '.join(self.kinds()) or 'none'}")
        if kind not in self._loaded:
            target = self._targets[kind]
            if isinstance(target, str):
                try:
                    module, _, attr = target.partition(":")
                    target = getattr(importlib.import_module(module), attr)
                except Exception as exc:  # noqa: BLE001 - report any plugin failure
                    raise RunError(f"driver {kind!r} ({target}) failed to load: {exc}") from exc
            if not isinstance(target, Driver) or target.kind != kind:
                raise RunError(f"driver {kind!r} ({_key(self._targets[kind])}) is not its Driver")
            self._loaded[kind] = target
        return self._loaded[kind]

    def on(self, env_id: str) -> list[Driver]:
        """The drivers that train on ``env_id`` (full or short id), in kind order."""
        short = short_env_id(env_id)
        drivers = (self.get(k) for k in self.kinds())
        return [d for d in drivers if short in map(short_env_id, d.env_ids)]

    def env_ids(self) -> dict[str, str]:
        """Every env some driver trains on: short id -> full id."""
        return {short_env_id(e): e for k in self.kinds() for e in self.get(k).env_ids}

    def for_entry(self, name: str, env_id: str) -> Driver:
        """The one driver on ``env_id`` that takes the entry name ``name``.

        :raises RunError: no driver takes it (the message lists every name each
            driver takes there), or two do.
        """
        drivers = self.on(env_id)
        takers = [d for d in drivers if name in d.names()]
        if len(takers) > 1:
            kinds = " and ".join(d.kind for d in takers)
            raise RunError(f"{name!r} on {short_env_id(env_id)} is taken by drivers {kinds}")
        if not takers:
            known = "; ".join(f"{', '.join(sorted(d.names()))} ({d.summary})" for d in drivers)
            raise RunError(
                f"unknown optimizer {name!r} on {short_env_id(env_id)}; known: {known or 'none'}"
            )
        return takers[0]

    def for_policy(self, meta: Mapping[str, Any]) -> Driver:
        """The driver that rebuilds a saved policy (``policy.json`` content).

        :raises RunError: no installed driver loads policies on its env.
        :raises KeyError: ``meta`` has no ``env_id``.
        """
        env_id = str(meta["env_id"])
        loaders = [d for d in self.on(env_id) if d.load_policy is not None]
        if len(loaders) != 1:
            found = ", ".join(d.kind for d in loaders) or "none"
            raise RunError(f"no one driver loads policies on {env_id} (found: {found})")
        return loaders[0]


def _key(target: str | Driver) -> str:
    """How a registration names its target (equal keys: the same driver)."""
    return target if isinstance(target, str) else f"<Driver {target.kind!r} at {id(target):#x}>"


def load_entry_points(registry: DriverRegistry, group: str = GROUP) -> None:
    """Register every entry point of ``group`` (without importing them yet).

    :param registry: the registry to fill.
    :param group: the entry-point group.
    """
    entry_points.load_entry_points(registry, group)  # the optimizers' loader, same rules


def default_registry() -> DriverRegistry:
    """A registry holding the built-in driver and every installed one."""
    reg = DriverRegistry()
    for kind, target in BUILTINS.items():
        reg.register(kind, target)
    load_entry_points(reg)
    return reg
