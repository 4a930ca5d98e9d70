"""The simulation layer: one interface (:class:`Simulation`), one binding per engine.

``make_sim(engine, **settings)`` builds the binding of ``engine``:
``"pybullet"`` (the default; :class:`~nao_walk_env.sim.pybullet_sim.PyBulletSim`)
``"mujoco"`` (:class:`~nao_walk_env.sim.mujoco_sim.MuJoCoSim`, the extra
``pip install 'nao-walk[mujoco]'``) or ``"ode"``
(:class:`~nao_walk_env.sim.ode_sim.OdeSim`: ODE as SimSpark configures it, the
paper's physics; Debian's ``libode-dev`` at install); ``"rcssservermj"`` (the
RoboCup 3D league's MuJoCo server itself, for its robots:
:class:`~nao_walk_env.sim.league_server.ServerSim`). Each binding imports its engine only
when it is built, so the envs import neither until ``gym.make``.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from nao_walk_env.robots import Robot, get_robot
from nao_walk_env.sim.base import Simulation

__all__ = ["DEFAULT_ENGINE", "ENGINE_DEFAULTS", "ENGINES", "Simulation", "check_engine", "make_sim"]

#: The engines and their bindings (module, class).
ENGINES: dict[str, tuple[str, str]] = {
    "pybullet": ("nao_walk_env.sim.pybullet_sim", "PyBulletSim"),
    "mujoco": ("nao_walk_env.sim.mujoco_sim", "MuJoCoSim"),
    "ode": ("nao_walk_env.sim.ode_sim", "OdeSim"),
    "rcssservermj": ("nao_walk_env.sim.league_server", "ServerSim"),
}
DEFAULT_ENGINE = "pybullet"
#: What the env keywords left at None mean on each engine: SimSpark's one 20 ms step
#: and no Coulomb limit on ``ode`` (friction None), the 5 ms substeps and friction 1.0
#: the fast engines were tuned with elsewhere.
ENGINE_DEFAULTS: dict[str, dict[str, Any]] = {
    "pybullet": {"physics_substeps": 4, "friction": 1.0},
    "mujoco": {"physics_substeps": 4, "friction": 1.0},
    "ode": {"physics_substeps": 1, "friction": None},
    "rcssservermj": {"physics_substeps": 4, "friction": 1.0},
}
#: The pip line that installs each engine.
INSTALL_HINT = {
    "pybullet": "pip install pybullet",
    "mujoco": "pip install 'nao-walk[mujoco]'",
    "ode": "apt-get install libode-dev, then reinstall nao-walk",
    "rcssservermj": "pip install 'nao-walk[league]'",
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


#: Bindings of robots whose model comes from a package (``Robot.model`` "<package>:<name>"),
#: by (package, engine): the league's robots in-process and through the server itself.
MODEL_BINDINGS: dict[tuple[str, str], tuple[str, str]] = {
    ("rcsssmj", "mujoco"): ("nao_walk_env.sim.league_sim", "LeagueSim"),
    ("rcsssmj", "rcssservermj"): ("nao_walk_env.sim.league_server", "ServerSim"),
}


def make_sim(
    engine: str = DEFAULT_ENGINE, robot: str | Robot = "nao", **settings: Any
) -> Simulation:
    """A new simulation of ``engine`` with ``robot`` and the binding's keyword ``settings``.

    :raises ValueError: an unknown robot, or an engine that has no model of it.
    """
    robot = get_robot(robot)
    check_engine(engine)
    if engine not in robot.engines:
        raise ValueError(
            f"robot={robot.name!r} has no model for engine={engine!r}: it runs on "
            f"{', '.join(repr(e) for e in robot.engines)}"
        )
    source = robot.model.split(":", 1)[0] if ":" in robot.model else None
    if source is None:
        return binding(engine)(**settings)
    module, name = MODEL_BINDINGS[(source, engine)]
    return getattr(import_module(module), name)(robot=robot, **settings)
