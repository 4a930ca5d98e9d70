"""Heading feedback through the hip yaw-pitch joints (NOT in the paper).

An optional controller extension (keyword ``heading_gain``), beyond the paper.
The paper's controller has no sense of direction: small asymmetries turn the
walk into a curve (the default gait drifts 3.3 m sideways in 30 s on average).
This module integrates the gyro's yaw rate (torso frame, the robot's own
sensor) into a heading estimate ``psi`` (rad, 0 at the start of the trial,
positive = turned left) and turns it into a turn command::

    u = clip(-heading_gain * psi, -YAW_LIMIT, YAW_LIMIT)      (rad; > 0 turns left)

The gyro (:func:`rotation_rate`) is read as a rate-integrating gyro: the
mean torso-frame angular velocity over the last 20 ms cycle (the rotation
between the torso orientations at the cycle's ends, divided by ``dt``), not a
point sample: a sample every 20 ms aliases the impacts of the steps, and on
the default gait its integral overstated the turn by about 0.4 rad in 30 s
(0.1 rad with the cycle mean). The torso-frame z rate is projected on the
vertical with the sensed tilt (:func:`heading_rate`, the yaw rate of the
z-y-x Euler angles): the torso leans forward by ``gamma`` and sways, and the
plain z rate overstated the turn by another 0.08 rad in 30 s.

How ``u`` turns the body (:func:`hip_yaw_targets`). The hip yaw-pitch joints
``llj1``/``rlj1`` of the server's model reach only ``[-pi/2, 0.017]`` rad:
negative angles rotate each foot *outward* (left foot toes to the left, right
foot toes to the right), so the left leg can only turn the body left and the
right leg only right (on the real Nao the two joints are one motor; here they
are separate joints, and we drive one at a time). A leg turns the body in
stance: its foot is rotated outward by ``|u|`` during its swing (in the air it
turns freely), lands rotated, and the yaw unwinds to 0 during the following
support, which rotates the torso over the planted foot by ``|u|`` per step.
The window over a leg's phase is ``w(phi) = (1 + cos phi) / 2`` (1 at
touchdown, 0 at lift-off, continuous), so with ``u > 0``::

    llj1 = -u w(phi_left),    rlj1 = 0          (turn left)

and mirrored for ``u < 0``. The axis of ``lj1`` is tilted 45 degrees in the
y-z plane, so a yaw of the joint also pitches the leg forward by about
``sin(45 deg) |lj1|``; :data:`PITCH_COUPLING` gives the first-order
correction the controller subtracts from the hip pitch (``lj3``). Measured in
the simulator (BENCHMARKS.md, "Controller extensions"): ``u > 0`` on the
left leg turns the body left, as derived.

Units: rad, rad/s, s.
"""

from __future__ import annotations

import math

#: Largest turn command (rad) of the hip yaw-pitch joints.
YAW_LIMIT = 0.2
#: Hip pitch added per rad of ``lj1`` (first order, both legs): the 45 degree axis.
PITCH_COUPLING = math.sqrt(0.5)


def rotation_rate(q_prev: tuple, q_now: tuple, dt: float) -> tuple[float, float, float]:
    """Mean angular velocity (rad/s, torso frame) turning ``q_prev`` into ``q_now`` in ``dt`` s.

    :param q_prev: torso orientation at the start of the cycle, quaternion (x, y, z, w).
    :param q_now: torso orientation at its end.
    :return: the rotation vector of ``conj(q_prev) q_now`` divided by ``dt``.
    """
    x1, y1, z1, w1 = q_prev
    x2, y2, z2, w2 = q_now
    # conj(q1) * q2 (Hamilton product, body-frame increment)
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    y = w1 * y2 + x1 * z2 - y1 * w2 - z1 * x2
    z = w1 * z2 - x1 * y2 + y1 * x2 - z1 * w2
    if w < 0.0:  # the shorter way round
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return 0.0, 0.0, 0.0
    k = 2.0 * math.atan2(n, w) / (n * dt)
    return k * x, k * y, k * z


def heading_rate(gyro: tuple, roll: float, pitch: float) -> float:
    """Rate of the heading (rad/s; z-y-x Euler yaw) from the torso-frame gyro and the tilt.

    :param gyro: torso-frame angular velocity (rad/s).
    :param roll: torso roll (rad), :func:`nao_walk_env.ankle.torso_tilt`.
    :param pitch: torso pitch (rad).
    """
    return (gyro[1] * math.sin(roll) + gyro[2] * math.cos(roll)) / math.cos(pitch)


def turn_command(heading: float, gain: float, limit: float = YAW_LIMIT) -> float:
    """Turn command (rad, > 0 turns left) steering the heading (rad) back to 0."""
    u = -gain * heading
    return limit if u > limit else (-limit if u < -limit else u)


def yaw_window(phi: float) -> float:
    """Weight of the turn in a leg's phase (rad): 1 at touchdown, 0 at lift-off."""
    return 0.5 * (1.0 + math.cos(phi))


def hip_yaw_targets(u: float, phi_left: float, phi_right: float) -> tuple[float, float]:
    """``(llj1, rlj1)`` targets (rad, <= 0) for turn command ``u`` (rad, > 0 turns left)."""
    if u >= 0.0:
        return -u * yaw_window(phi_left), 0.0
    return 0.0, u * yaw_window(phi_right)


class HeadingFeedback:
    """Heading estimate from the integrated gyro yaw rate, and its turn command.

    :param gain: rad of hip yaw-pitch per rad of heading error (>= 0).
    :param dt: control cycle (s).
    :param limit: the command's bound (rad).
    """

    def __init__(self, gain: float, dt: float, limit: float = YAW_LIMIT) -> None:
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f"heading gain must be >= 0, got {gain!r}")
        self.gain, self.dt, self.limit = float(gain), float(dt), float(limit)
        self.reset()

    def reset(self) -> None:
        """Start of a trial: heading 0."""
        self.heading = 0.0
        self.command = 0.0

    def update(self, yaw_rate: float) -> float:
        """Integrate one cycle's heading rate (rad/s); return the turn command (rad)."""
        self.heading += yaw_rate * self.dt
        self.command = turn_command(self.heading, self.gain, self.limit)
        return self.command
