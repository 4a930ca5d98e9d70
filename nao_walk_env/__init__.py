"""nao-walk: the RoboCup 3D Nao in PyBullet, walking by the CPG of Uchitane & Hatanaka.

``import nao_walk_env`` registers ``NaoWalk-v0`` (by string entry point, so
PyBullet loads on ``gym.make``) and exports the 17-parameter vector's names,
bounds and encoding, and the shipped default gait.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from nao_walk_env.gaits import DEFAULT_ACTION, DEFAULT_GAIT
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

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_ACTION",
    "DEFAULT_GAIT",
    "N_PARAMS",
    "PARAM_DOCS",
    "PARAM_HIGH",
    "PARAM_LOW",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "as_dict",
    "decode",
    "encode",
    "from_dict",
]

if "NaoWalk-v0" not in registry:
    register(id="NaoWalk-v0", entry_point="nao_walk_env.nao_walk_v0:NaoWalkEnv")
