"""``NaoWalk-v1``: ``NaoWalk-v0`` without self-collision, as in SimSpark.

The same env as :mod:`nao_walk_env.nao_walk_v0` (spaces, reward, keywords
and their Arguments table, ``engine`` among them), with one change of
dynamics: the robot's own bodies do not collide with each other.

Why: in ``NaoWalk-v0`` the lower arms press into the thighs at the stance
pose (after ``reset()``, 4-5 contact points with 7-70 N each, the shoulder
roll motors saturated at the torque limit), so every step the thighs rub
against arms held at full torque. SimSpark, whose robot this is, puts each
robot's bodies in one collision space with inner collision disabled: no two
of a robot's bodies ever touch physically (``docs/reference/self_collision.md``).

## Version history

- v1 (nao-walk 0.2): no self-collision. The shipped gaits were searched on
  v0; their v1 trials differ (``docs/results/engines/``).
- v0: :mod:`nao_walk_env.nao_walk_v0`.
"""

from __future__ import annotations

from nao_walk_env.nao_walk_v0 import NaoWalkEnv


class NaoWalkV1Env(NaoWalkEnv):
    """``NaoWalk-v0`` without self-collision; see the module docstrings."""

    self_collision = False
