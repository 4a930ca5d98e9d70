"""Trial reward: the paper's later-stage fitness of one trial, as signed terms.

The env's reward is the second line of the paper's eq. (8)::

    reward = d - c1 |d_y| - c2 sum_t |g_y(t)| dt  [- fall_penalty if fell]

``d``: forward distance of the torso from its start (m), ``d_y``: its
sideways displacement (m), ``g_y``: the roll gyro (rad/s), so the last sum is
the integral of the roll rate's magnitude (rad) (``docs/method.md`` section 4).

Eq. (8) itself switches on the generation's mean distance ``d_ave``::

    fitness_i = d_i                                      if d_ave < s
                d_i - c1 |d_iy| - c2 sum_t |g_iy(t)|     otherwise     (8)

The switch depends on the whole generation, so it is the optimizer's:
``paper-es`` (:mod:`optimizers.paper_es`, which imports nothing of the env)
applies it to the distance and the weighted penalty the run machinery reads
from these terms (:meth:`nao_walk_runs.task.WalkTask.metrics`). This module
keeps only the per-trial terms, so the weights ``c1``, ``c2`` are applied in
one place.
"""

from __future__ import annotations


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
