"""The simulation layer: one interface (:class:`Simulation`), one binding per engine.

``make_sim(engine, **settings)`` builds the binding of ``engine``:
``"pybullet"`` (the default; :class:`~nao_walk_env.sim.pybullet_sim.PyBulletSim`)
or ``"mujoco"`` (:class:`~nao_walk_env.sim.mujoco_sim.MuJoCoSim`, the extra
``pip install 'nao-walk[mujoco]'``). Each binding imports its engine only
when it is built, so the envs import neither until ``gym.make``.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from nao_walk_env.sim.base import Simulation

__all__ = ["DEFAULT_ENGINE", "ENGINES", "Simulation", "check_engine", "make_sim"]

#: The engines and their bindings (module, class).
ENGINES: dict[str, tuple[str, str]] = {
    "pybullet": ("nao_walk_env.sim.pybullet_sim", "PyBulletSim"),
    "mujoco": ("nao_walk_env.sim.mujoco_sim", "MuJoCoSim"),
}
DEFAULT_ENGINE = "pybullet"
#: The pip line that installs each engine.
INSTALL_HINT = {
    "pybullet": "pip install pybullet",
    "mujoco": "pip install 'nao-walk[mujoco]'",
}


def check_engine(engine: Any) -> str:
    """``engine`` if it names a known engine, else ``ValueError`` naming the known ones."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}: expected one of {tuple(ENGINES)}")
    return engine


def binding(engine: str) -> type[Simulation]:
    """The binding class of ``engine``; ``ImportError`` with the install line if it is absent."""
    module, name = ENGINES[check_engine(engine)]
    try:
        mod = import_module(module)
    except ImportError as e:
        # only the engine itself missing gets the hint; a broken binding stays loud
        if e.name not in (engine, "pybullet_data"):
            raise
        raise ImportError(
            f"engine={engine!r} needs the {engine} package: {INSTALL_HINT[engine]}"
        ) from e
    return getattr(mod, name)


def make_sim(engine: str = DEFAULT_ENGINE, **settings: Any) -> Simulation:
    """A new simulation of ``engine`` with the binding's keyword ``settings``."""
    return binding(engine)(**settings)
