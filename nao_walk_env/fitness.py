"""Trial reward and the paper's fitness, eq. (8).

The env's reward is the paper's later-stage fitness of one trial::

    reward = d - c1 |d_y| - c2 sum_t |g_y(t)| dt  [- fall_penalty if fell]

``d``: forward distance of the torso from its start (m), ``d_y``: its
sideways displacement (m), ``g_y``: the roll gyro (rad/s), so the last sum is
the integral of the roll rate's magnitude (rad) (``docs/method.md`` section 4).

Eq. (8) switches on the generation's mean distance ``d_ave``::

    fitness_i = d_i                                      if d_ave < s
                d_i - c1 |d_iy| - c2 sum_t |g_iy(t)|     otherwise     (8)

The switch depends on the whole generation, so it belongs to the optimizer;
:func:`paper_fitness` is the pure formula it uses.
"""

from __future__ import annotations

import numpy as np


def reward_terms(
    forward_m: float,
    drift_m: float,
    gyro_integral_rad: float,
    c1: float,
    c2: float,
    fell: bool = False,
    fall_penalty: float = 0.0,
) -> dict[str, float]:
    """Signed reward terms of one trial; their sum is the reward.

    :param forward_m: forward distance walked (m).
    :param drift_m: sideways displacement (m, signed).
    :param gyro_integral_rad: integral of ``|roll rate|`` over the trial (rad).
    :param c1: weight of the sideways drift (1/m * m = dimensionless).
    :param c2: weight of the roll-rate integral (m/rad).
    :param fell: whether the trial ended in a fall.
    :param fall_penalty: subtracted when the robot fell (m); 0 in the paper.
    :return: ``{"reward_forward", "reward_drift", "reward_gyro", "reward_fall"}``.
    """
    return {
        "reward_forward": float(forward_m),
        "reward_drift": -float(c1) * abs(float(drift_m)),
        "reward_gyro": -float(c2) * float(gyro_integral_rad),
        "reward_fall": -float(fall_penalty) if fell else 0.0,
    }


def penalized_fitness(d, d_y, gyro_integral, c1: float, c2: float):
    """Second line of eq. (8), ``d - c1 |d_y| - c2 sum |g_y|``; floats or numpy arrays.

    :param d: forward distance (m).
    :param d_y: sideways displacement (m).
    :param gyro_integral: integral of ``|roll rate|`` (rad).
    :param c1: drift weight; :param c2: gyro weight.
    """
    return d - c1 * np.abs(d_y) - c2 * gyro_integral


def paper_fitness(
    d: float, d_y: float, gyro_integral: float, d_ave: float, s: float, c1: float, c2: float
) -> float:
    """Eq. (8): distance alone while the generation's mean distance is below ``s``.

    :param d: forward distance of the individual (m).
    :param d_y: its sideways displacement (m).
    :param gyro_integral: integral of ``|roll rate|`` (rad).
    :param d_ave: mean forward distance over the generation (m).
    :param s: switch threshold (m).
    :param c1: drift weight; :param c2: gyro weight.
    """
    if d_ave < s:
        return float(d)
    return float(penalized_fitness(float(d), float(d_y), float(gyro_integral), c1, c2))
