"""``NaoWalkResidual-v1``: ``NaoWalkResidual-v0`` without self-collision, as in SimSpark.

The same env as :mod:`nao_walk_env.nao_walk_residual_v0` (spaces, rewards,
keywords), on the dynamics of ``NaoWalk-v1`` (:mod:`nao_walk_env.nao_walk_v1`):
the robot's own bodies do not collide. A zero action every cycle is the base
gait's ``NaoWalk-v1`` trial, bit for bit.

## Version history

- v1 (nao-walk 0.2): no self-collision.
- v0: :mod:`nao_walk_env.nao_walk_residual_v0`.
"""

from __future__ import annotations

from nao_walk_env.nao_walk_residual_v0 import NaoWalkResidualEnv


class NaoWalkResidualV1Env(NaoWalkResidualEnv):
    """``NaoWalkResidual-v0`` without self-collision; see the module docstrings."""

    self_collision = False
