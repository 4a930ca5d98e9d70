"""PD joint control producing angular velocity commands (``docs/method.md`` section 2).

The simulator's joints take angular velocity commands, so the PD output is
the commanded velocity (reading of the paper), clipped to the joint speed
limit of the server, 351.77 deg/s = 6.1395 rad/s::

    u = p (q* - q) + d (dq*/dt - dq/dt),   u clipped to [-u_max, u_max]

``p`` is in 1/s (rad/s of command per rad of error) and ``d`` is
dimensionless. The paper's 8 gains are one ``(p, d)`` pair each for hip pitch,
knee and ankle pitch, and one pair shared by hip roll and ankle roll.
"""

from __future__ import annotations

import numpy as np

#: SimSpark's joint speed limit for every leg joint (rad/s).
MAX_JOINT_SPEED = 6.1395


def pd_velocity(
    q_target: np.ndarray,
    q: np.ndarray,
    qd_target: np.ndarray,
    qd: np.ndarray,
    p_gain: np.ndarray,
    d_gain: np.ndarray,
    max_speed: float = MAX_JOINT_SPEED,
) -> np.ndarray:
    """Commanded joint angular velocities (rad/s), clipped to ``max_speed``.

    :param q_target: target angles (rad).
    :param q: measured angles (rad).
    :param qd_target: rate of the targets (rad/s).
    :param qd: measured angular velocities (rad/s).
    :param p_gain: proportional gains (1/s), broadcastable to ``q``.
    :param d_gain: derivative gains (dimensionless), broadcastable to ``q``.
    :param max_speed: speed limit (rad/s).
    """
    u = p_gain * (q_target - q) + d_gain * (qd_target - qd)
    # np.minimum/np.maximum: a third of np.clip's overhead on 22 values
    return np.minimum(np.maximum(u, -max_speed), max_speed)


def pd_velocity_list(
    q_target: list[float],
    q_target_prev: list[float] | None,
    q: list[float],
    qd: list[float],
    p_gain: list[float],
    d_gain: list[float],
    dt: float,
    max_speed: float = MAX_JOINT_SPEED,
) -> list[float]:
    """:func:`pd_velocity` on Python floats, the target rate from the last targets.

    The per-cycle path of the controller: on 22 values a list comprehension is
    cheaper than numpy's per-call overhead, and the same IEEE operations in the
    same order give the same bits. The clip is written as conditional
    expressions (a third of the cost of ``min(max(u, -m), m)``); it picks as
    ``np.minimum(np.maximum(u, -m), m)`` does, a NaN included. The parameters
    not listed here are :func:`pd_velocity`'s, one float per joint.

    :param q_target_prev: the last cycle's targets (rad), or None: a target rate of 0.
    :param dt: control cycle (s); ``dq*/dt = (q_target - q_target_prev) / dt``.
    """
    hi = max_speed
    lo = -hi
    if q_target_prev is None:
        return [
            lo if (u := p * (t - x) + d * (0.0 - v)) < lo else (hi if u > hi else u)
            for t, x, v, p, d in zip(q_target, q, qd, p_gain, d_gain, strict=True)
        ]
    return [
        lo if (u := p * (t - x) + d * ((t - t0) / dt - v)) < lo else (hi if u > hi else u)
        for t, t0, x, v, p, d in zip(q_target, q_target_prev, q, qd, p_gain, d_gain, strict=True)
    ]


def leg_gains(params_pd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Expand the paper's 8 gains to per-joint gains of one leg.

    :param params_pd: ``(p1, d1, p2, d2, p3, d3, p4, d4)``: hip pitch, knee,
        ankle pitch, roll pair.
    :return: ``(p, d)`` arrays for one leg's joints in the order
        ``(hip_yaw_pitch, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll)``
        (lj1..lj6). lj1, not driven by the CPG, holds 0 with the hip-pitch pair.
    """
    p1, d1, p2, d2, p3, d3, p4, d4 = (float(v) for v in params_pd)
    p = np.array([p1, p4, p1, p2, p3, p4])
    d = np.array([d1, d4, d1, d2, d3, d4])
    return p, d


def motor_pd_gains(
    p_gain: np.ndarray, d_gain: np.ndarray, kv: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's velocity PD as a torque PD run by the motor itself.

    A velocity servo of gain ``kv`` (N m s/rad; the league robots'
    ``Robot.motor_kv``) given the command ``u`` of :func:`pd_velocity` makes
    the torque ``kv (u - dq/dt)``, that is::

        tau = kv p (q* - q) + kv (1 + d) (d / (1 + d) dq*/dt - dq/dt)

    a PD of ``kp = kv p`` (N m/rad) and ``kd = kv (1 + d)`` (N m s/rad) towards
    ``q*`` at the rate ``d / (1 + d) dq*/dt``: the league server's motor
    command ``(q, dq, kp, kd, tau)`` with ``tau = 0``. The same torque while
    ``u`` is within the speed limit (the torque PD has none: the joint's torque
    range caps it); what changes is where the loop closes: at every physics
    step in the motor, not once a cycle in the agent, so a command that
    arrives a cycle late delays the targets but not the feedback.

    :param p_gain: the paper's proportional gains (1/s), per joint.
    :param d_gain: its derivative gains (dimensionless), per joint.
    :param kv: the velocity servo's gain (N m s/rad), per joint.
    :return: ``(kp, kd, rate_scale)``: the motor's gains and the factor
        ``d / (1 + d)`` of the target rate.
    """
    p = np.asarray(p_gain, dtype=float)
    d = np.asarray(d_gain, dtype=float)
    k = np.asarray(kv, dtype=float)
    return k * p, k * (1.0 + d), d / (1.0 + d)
