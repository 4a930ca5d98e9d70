"""Ankle feedback from the torso's tilt, for uneven ground (NOT in the paper).

An optional controller extension (keyword ``ankle_gain``), beyond the paper.
The paper's controller is open loop in posture: the feet follow fixed curves
whatever the torso does, so a bump under a foot tips the body. This module
adds the classic ankle strategy: the torso's sensed tilt, relative to the
posture the gait wants (forward lean ``gamma``, upright in roll), is fed back
to the ankle targets of the support leg, turning the planted foot against the
tilt::

    d_ankle_pitch = -ankle_gain * (pitch - gamma) * w(phi)
    d_ankle_roll  = +ankle_gain * roll * w(phi)             (each clipped to ANKLE_LIMIT)

``pitch`` is the forward lean and ``roll`` the lean to the right (rad; the
signs of PyBullet's Euler angles). Signs: the pitch joints turn about -y
(positive ankle pitch lifts the toes) and the roll joints about +x; with the
foot planted, a forward lean of the body raises the ankle pitch and a lean
to the right lowers the ankle roll, so these corrections push back.
``w(phi) = sin(phi)`` on the support half (``0 <= phi < pi``) and 0 in swing:
the support leg only, faded in after touchdown and out before lift-off so the
targets stay continuous.

Units: rad; the gain is rad of ankle correction per rad of torso tilt.
"""

from __future__ import annotations

import math

#: Largest ankle correction (rad) on each of pitch and roll.
ANKLE_LIMIT = 0.15


def torso_tilt(ax: tuple, az: tuple) -> tuple[float, float]:
    """``(roll, pitch)`` of the torso (rad): its z-y-x Euler angles, as PyBullet's.

    Roll is the lean to the right, pitch the forward lean; neither depends on
    the heading. (The envs observe these two angles as the torso's tilt.)

    :param ax: torso x axis (forward) in the world.
    :param az: torso z axis (up) in the world.
    """
    # the torso y axis is az x ax; only its z component is needed
    ay_z = az[0] * ax[1] - az[1] * ax[0]
    pitch = math.asin(max(-1.0, min(1.0, -ax[2])))
    return math.atan2(ay_z, az[2]), pitch


def support_window(phi: float) -> float:
    """Weight of the feedback in a leg's phase (rad): ``sin(phi)`` in support, 0 in swing."""
    phi = math.fmod(phi, 2.0 * math.pi)
    if phi < 0.0:
        phi += 2.0 * math.pi
    return math.sin(phi) if phi < math.pi else 0.0


def ankle_correction(
    roll: float, pitch: float, lean: float, gain: float, phi: float, limit: float = ANKLE_LIMIT
) -> tuple[float, float]:
    """``(d_ankle_pitch, d_ankle_roll)`` (rad) of one leg at phase ``phi`` (rad).

    :param roll: torso lean to the right (rad).
    :param pitch: torso forward lean (rad).
    :param lean: forward lean the gait wants (rad, ``gamma``).
    :param gain: rad of ankle correction per rad of tilt (>= 0).
    """
    w = gain * support_window(phi)
    dp = -w * (pitch - lean)
    dr = w * roll
    return max(-limit, min(limit, dp)), max(-limit, min(limit, dr))
