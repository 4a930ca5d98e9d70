"""nao-walk: the RoboCup 3D Nao in PyBullet or MuJoCo, walking by the CPG of Uchitane & Hatanaka.

``import nao_walk_env`` registers ``NaoWalk-v0``/``-v1`` (one step = one whole
trial of a 17-parameter gait), ``NaoWalkResidual-v0``/``-v1`` (one step = one
20 ms control cycle, the action residuals on the CPG; v1: no self-collision,
as in SimSpark) and ``T1Walk-v0`` (the league's 2026 robot, the Booster T1 of
rcssservermj, :mod:`nao_walk_env.t1_walk_v0`; ``K1Walk-v0``, its K1), by
string entry point so the
physics engine loads on ``gym.make``, and exports the 17-parameter vector's
names, bounds and encoding, the shipped gaits (:data:`GAITS`,
:data:`DEFAULT_ACTION`), the residual channels' names and scales, the
controller's configuration (:class:`ControllerConfig`,
:mod:`nao_walk_env.config`) and the presets of the reset distribution
(:data:`PRESETS`, ``gym.make(..., preset="robust")``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from nao_walk_env.config import ControllerConfig, StrideReflexConfig
from nao_walk_env.controller import RESIDUAL_NAMES, RESIDUAL_SCALES
from nao_walk_env.gaits import DEFAULT_ACTION, DEFAULT_GAIT, GAIT_ENV_KWARGS, GAITS
from nao_walk_env.params import (
    N_PARAMS,
    PARAM_DOCS,
    PARAM_HIGH,
    PARAM_LOW,
    PARAM_NAMES,
    PARAM_UNITS,
    as_dict,
    decode,
    encode,
    from_dict,
)
from nao_walk_env.presets import PRESETS

__version__ = "0.2.0"

__all__ = [
    "ControllerConfig",
    "DEFAULT_ACTION",
    "DEFAULT_GAIT",
    "GAITS",
    "GAIT_ENV_KWARGS",
    "N_PARAMS",
    "PARAM_DOCS",
    "PARAM_HIGH",
    "PARAM_LOW",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "PRESETS",
    "RESIDUAL_NAMES",
    "RESIDUAL_SCALES",
    "StrideReflexConfig",
    "as_dict",
    "decode",
    "encode",
    "from_dict",
]

#: Control cycles of the default 10 s trial (20 ms each): one residual episode.
RESIDUAL_EPISODE_STEPS = 500

#: The registered envs and their entry points (v1: no self-collision, as in SimSpark).
_ENVS = {
    "NaoWalk-v0": "nao_walk_env.nao_walk_v0:NaoWalkEnv",
    "NaoWalk-v1": "nao_walk_env.nao_walk_v1:NaoWalkV1Env",
    "NaoWalkResidual-v0": "nao_walk_env.nao_walk_residual_v0:NaoWalkResidualEnv",
    "NaoWalkResidual-v1": "nao_walk_env.nao_walk_residual_v1:NaoWalkResidualV1Env",
    "T1Walk-v0": "nao_walk_env.t1_walk_v0:T1WalkEnv",
    "T1Walk-v1": "nao_walk_env.t1_walk_v1:T1WalkV1Env",
    "T1Walk-v2": "nao_walk_env.t1_walk_v2:T1WalkV2Env",
    "K1Walk-v0": "nao_walk_env.k1_walk_v0:K1WalkEnv",
}
for _id, _entry in _ENVS.items():
    if _id not in registry:
        steps = RESIDUAL_EPISODE_STEPS if _id.startswith("NaoWalkResidual") else None
        register(id=_id, entry_point=_entry, max_episode_steps=steps)


def env_class(env_id: str) -> type:
    """The class a registered env id (``"T1Walk-v2"`` or ``"nao_walk_env:T1Walk-v2"``) makes."""
    from importlib import import_module

    from gymnasium.envs.registration import spec

    short = env_id.split(":", 1)[-1]
    module, name = str(spec(short).entry_point).split(":")
    return getattr(import_module(module), name)


def env_robot(env_id: str):
    """The robot (:class:`nao_walk_env.robots.Robot`) a registered env id walks."""
    return env_class(env_id).robot
