"""Leg inverse kinematics of the SimSpark Nao: sagittal plane plus roll.

Frames (URDF convention, metres, radians): x forward, y left, z up, origin
at the hip, where the hip-roll and hip-pitch axes cross. Joint signs are the
server's (``urdf/nao.urdf``): positive hip pitch swings the leg forward,
negative knee bends the shank backward, positive ankle pitch lifts the toes,
positive hip roll moves the leg to +y.

Geometry (``docs/reference/simspark_nao.md``, leg bodies): the knee axis sits 0.120 m below
and 0.005 m in front of the hip-pitch axis, the ankle axis 0.100 m straight
below the knee, the sole 0.050 m below the ankle axis. The ankle-roll axis is
5 mm below the ankle-pitch axis; the IK treats them as crossing (the foot
stays level, so this only shifts the sole sideways by ``0.005 sin(roll)``).

The solution is unique: the knee bends forward of the hip-ankle line (a
backward-bending knee, ``knee <= 0``), as in the paper. Targets out of reach
are clamped along the hip-to-ankle ray to the nearest reachable distance
(``|L1 - L2| .. L1 + L2``); the result is always finite. Joint limits are not
applied here (the controller clips targets to the URDF limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Thigh vector hip-pitch axis -> knee axis at zero pose (x, z) in m.
THIGH = (0.005, -0.120)
#: Shank length knee axis -> ankle axis (m), straight down at zero pose.
SHANK = 0.100
#: Ankle-pitch axis to sole (m).
ANKLE_TO_SOLE = 0.050


@dataclass(frozen=True)
class LegGeometry:
    """A leg of hip roll/pitch, knee and ankle pitch/roll from its link lengths.

    Any robot whose leg is a thigh vector ``(x, z)`` from the hip-pitch axis to
    the knee axis, a straight shank and a sole below the ankle axis: the Nao
    (:data:`NAO_LEG`) and the Booster T1 (:mod:`nao_walk_env.robots`). The
    joint signs are the Nao's (module docstring); a robot description maps them
    onto its own joints.

    :param thigh: hip-pitch axis -> knee axis at zero pose, ``(x, z)`` (m).
    :param shank: knee axis -> ankle axis, straight down at zero pose (m).
    :param ankle_to_sole: ankle-pitch axis to the sole (m).
    """

    thigh: tuple[float, float]
    shank: float
    ankle_to_sole: float

    def __post_init__(self) -> None:
        l1, l2 = math.hypot(*self.thigh), float(self.shank)
        c = {
            "l1": l1,
            "l2": l2,
            #: angle of the thigh vector forward of straight down at zero pose (rad)
            "thigh_offset": math.atan2(self.thigh[0], -self.thigh[1]),
            "reach_max": l1 + l2,
            "reach_min": abs(l1 - l2),
            # the law of cosines' constant parts, folded once (the same values as written out)
            "l1_sq": l1 * l1,
            "l2_sq": l2 * l2,
            "two_l1": 2.0 * l1,
            "l1_sq_plus_l2_sq": l1 * l1 + l2 * l2,
            "two_l1_l2": 2.0 * l1 * l2,
        }
        for k, v in c.items():
            object.__setattr__(self, k, v)

    @property
    def length(self) -> float:
        """Hip-pitch axis to sole, straight leg (m): the scale of the bounds in metres."""
        return self.reach_max + self.ankle_to_sole

    def sagittal_ik(self, x: float, z: float) -> tuple[float, float, bool]:
        """Hip pitch and knee (rad) putting the ankle at ``(x, z)``; and whether it was clamped."""
        d = math.hypot(x, z)
        clamped = False
        if d > self.reach_max:
            d, clamped = self.reach_max, True
        elif d < self.reach_min:
            d, clamped = self.reach_min, True
        # direction of the hip->ankle line, measured forward from straight down
        psi = math.atan2(x, -z) if (x != 0.0 or z != 0.0) else 0.0
        cos_knee = (self.l1_sq_plus_l2_sq - d * d) / self.two_l1_l2
        cos_hip = (self.l1_sq + d * d - self.l2_sq) / (self.two_l1 * d)
        # clamped to [-1, 1] as max(-1.0, min(1.0, c)) would (a NaN to 1.0), without the calls
        if not -1.0 < cos_knee < 1.0:
            cos_knee = -1.0 if cos_knee < 1.0 else 1.0
        if not -1.0 < cos_hip < 1.0:
            cos_hip = -1.0 if cos_hip < 1.0 else 1.0
        beta = math.acos(cos_knee)  # interior angle at the knee
        a = math.acos(cos_hip)  # thigh forward of the hip-ankle line
        hip_pitch = psi + a - self.thigh_offset
        knee = self.thigh_offset - (math.pi - beta)
        return hip_pitch, knee, clamped

    def leg_ik(
        self, x: float, y: float, z: float, foot_pitch: float = 0.0
    ) -> tuple[tuple[float, float, float, float, float], bool]:
        """Joint angles putting the ankle axis at ``(x, y, z)`` relative to the hip.

        :param x: ankle target forward of the hip (m).
        :param y: ankle target to the left of the hip (m).
        :param z: ankle target above the hip (m; negative below).
        :param foot_pitch: wanted sole pitch relative to the torso's sole plane
            (rad, same sign as the pitch joints); 0 keeps the sole parallel to it.
        :return: ``((hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll), clamped)``
            in rad; ``clamped`` tells whether the target was out of reach.
        """
        # hip roll turns the leg plane onto the target; the leg then reaches
        # sqrt(y^2 + z^2) down in that plane (no link has a lateral offset)
        hip_roll = math.atan2(y, -z) if (y != 0.0 or z != 0.0) else 0.0
        down = math.hypot(y, z)
        hip_pitch, knee, clamped = self.sagittal_ik(x, -down)
        ankle_pitch = foot_pitch - hip_pitch - knee
        ankle_roll = -hip_roll  # keep the sole parallel to the torso in roll
        return (hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll), clamped

    def leg_fk(
        self, hip_roll: float, hip_pitch: float, knee: float, ankle_pitch: float, ankle_roll: float
    ) -> tuple[tuple[float, float, float], float, float]:
        """Forward kinematics: ankle position (m) and sole pitch and roll (rad), hip frame.

        :return: ``((x, y, z), foot_pitch, foot_roll)`` of the ankle axis.
        """
        t = hip_pitch + self.thigh_offset
        s = hip_pitch + knee
        # in the (rolled) leg plane, angles measured forward from straight down
        xs = self.l1 * math.sin(t) + self.l2 * math.sin(s)
        zs = -self.l1 * math.cos(t) - self.l2 * math.cos(s)
        # roll the leg plane about the x axis by hip_roll: (0, 0, zs) -> (0, -zs sin, zs cos)
        y = -zs * math.sin(hip_roll)
        z = zs * math.cos(hip_roll)
        return (xs, y, z), hip_pitch + knee + ankle_pitch, hip_roll + ankle_roll


#: The SimSpark Nao's leg (the module docstring's geometry).
NAO_LEG = LegGeometry(THIGH, SHANK, ANKLE_TO_SOLE)
L1 = NAO_LEG.l1
L2 = NAO_LEG.l2
#: Angle of the thigh vector forward of straight down at zero pose (rad).
THIGH_OFFSET = NAO_LEG.thigh_offset
REACH_MAX = NAO_LEG.reach_max
REACH_MIN = NAO_LEG.reach_min
# the compiled kernel (nao_walk_env/_cycle.c) reads these at import: the Nao's leg
_L1_SQ, _L2_SQ, _TWO_L1 = NAO_LEG.l1_sq, NAO_LEG.l2_sq, NAO_LEG.two_l1
_L1_SQ_PLUS_L2_SQ, _TWO_L1_L2 = NAO_LEG.l1_sq_plus_l2_sq, NAO_LEG.two_l1_l2
#: The Nao's leg, as functions (the names this module has always exported).
leg_ik = NAO_LEG.leg_ik
leg_fk = NAO_LEG.leg_fk
