"""The Nao's joint table and the canonical leg's joint targets (pure math, no engine).

:data:`JOINT_NAMES` fixes the order of every joint vector of the Nao
(controller commands, :mod:`nao_walk_env.sim` I/O, observations); another
robot's is its :class:`~nao_walk_env.robots.Robot`'s. :func:`leg_angles` is the
canonical leg of every robot (the Nao's order and signs); the standing pose is
:func:`nao_walk_env.robots.stance_pose`.
"""

from __future__ import annotations

import math

import numpy as np

from nao_walk_env.ik import NAO_LEG, LegGeometry

#: The 22 hinge joints, named as SimSpark's perceptors.
JOINT_NAMES: tuple[str, ...] = (
    "hj1", "hj2",
    "laj1", "laj2", "laj3", "laj4",
    "raj1", "raj2", "raj3", "raj4",
    "llj1", "llj2", "llj3", "llj4", "llj5", "llj6",
    "rlj1", "rlj2", "rlj3", "rlj4", "rlj5", "rlj6",
)  # fmt: skip
LEFT_LEG = slice(10, 16)
RIGHT_LEG = slice(16, 22)
LEGS = slice(10, 22)
UPPER_BODY = slice(0, 10)
#: Index of ankle pitch (lj5) and ankle roll (lj6) inside one leg's 6 joints.
ANKLE_PITCH, ANKLE_ROLL = 4, 5

#: Pose held by head and arms during the walk (rad): arms down beside the body,
#: slightly abducted and bent so they clear the thighs.
UPPER_BODY_POSE = np.array(
    [0.0, 0.0, -1.4, 0.15, 0.0, -0.3, -1.4, -0.15, 0.0, 0.3], dtype=np.float64
)


def leg_angles(
    x: float, z: float, sway: float, lean: float, leg: LegGeometry = NAO_LEG
) -> list[float]:
    """One leg's 6 canonical joint targets (the Nao's lj1..lj6, rad) for a sole target.

    :param x: sole target forward of the hip-pitch axis (m).
    :param z: sole target above the hip-pitch axis (m, negative).
    :param sway: hip roll of the sway (rad), undone at the ankle to keep the sole flat.
    :param lean: forward lean of the torso (rad).
    :param leg: the leg's link lengths (the Nao's by default).
    """
    # the curve lives in a ground-aligned hip frame; the torso leans forward by
    # `lean`, so rotate the ankle target into the torso frame
    za = z + leg.ankle_to_sole
    c, s = math.cos(lean), math.sin(lean)
    xt, zt = c * x - s * za, s * x + c * za
    (hip_roll, hip_pitch, knee, ankle_pitch, _), _ = leg.leg_ik(xt, 0.0, zt, foot_pitch=lean)
    # the roll oscillator sways both legs; the ankles undo it to keep the soles flat
    hip_roll -= sway
    return [0.0, hip_roll, hip_pitch, knee, ankle_pitch, -hip_roll]
