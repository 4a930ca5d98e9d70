"""The paper's 17-parameter individual: names, physical bounds, units, encode/decode.

The order is the paper's (Uchitane & Hatanaka, section 4; ``docs/method.md`` section 4)::

    (omega, K12 (= K31), K23, H, h, gamma,
     p_gain1, d_gain1, p_gain2, d_gain2, p_gain3, d_gain3, p_gain4, d_gain4,
     roll, stride, alpha_max)

The paper gives no bounds; ours are chosen to be physically sensible for the
SimSpark Nao (joint speed limit 6.1395 rad/s, hip-to-sole 0.27 m standing):

- ``omega`` spans 0.5-2.5 Hz: faster stepping is a shuffle the joints cannot
  track at 6.14 rad/s with a useful stride.
- ``K12``, ``K23`` are <= 0: in the form ``sin(phi_i - phi_j + delta_ij)`` of
  eq. (1) the locked state is stable only for negative coupling.
- ``H`` (hip height above the ground) from 0.17 m (deep crouch) to 0.265 m
  (just short of the straight leg, 0.27 m, where the knee IK is singular).
- ``alpha_max`` up to 0.20 m: reachable from the deepest crouch
  (``leg_ik`` clamps anything beyond the leg's reach).
- PD gains: ``p`` in 1/s (velocity command per radian of error), ``d``
  dimensionless (velocity command per rad/s of error rate); pairs 1-3 for hip
  pitch, knee and ankle pitch, pair 4 shared by hip roll and ankle roll.

The normalized action is the affine image of ``[low, high]`` on ``[-1, 1]``.
"""

from __future__ import annotations

import math

import numpy as np

#: Parameter names in the paper's order.
PARAM_NAMES: tuple[str, ...] = (
    "omega",
    "K12",
    "K23",
    "H",
    "h",
    "gamma",
    "p_gain1",
    "d_gain1",
    "p_gain2",
    "d_gain2",
    "p_gain3",
    "d_gain3",
    "p_gain4",
    "d_gain4",
    "roll",
    "stride",
    "alpha_max",
)

#: Units of each parameter, same order as :data:`PARAM_NAMES`.
PARAM_UNITS: tuple[str, ...] = (
    "rad/s",
    "rad/s",
    "rad/s",
    "m",
    "m",
    "rad",
    "1/s",
    "1",
    "1/s",
    "1",
    "1/s",
    "1",
    "1/s",
    "1",
    "rad",
    "m/touchdown",
    "m",
)

#: One-line meaning of each parameter.
PARAM_DOCS: tuple[str, ...] = (
    "base angular velocity of all three oscillators, eq. (1)",
    "roll-to-leg coupling K12 = K31 (= K21 = K13), eq. (1)",
    "left-right leg coupling K23 (= K32), eq. (1)",
    "hip height above the ground during support, eq. (4)",
    "foot lift at mid-swing (ellipse minor axis), eq. (6)",
    "forward lean of the upper body",
    "PD proportional gain, hip pitch",
    "PD derivative gain, hip pitch",
    "PD proportional gain, knee",
    "PD derivative gain, knee",
    "PD proportional gain, ankle pitch",
    "PD derivative gain, ankle pitch",
    "PD proportional gain, hip roll and ankle roll",
    "PD derivative gain, hip roll and ankle roll",
    "sway amplitude of hip roll and ankle roll",
    "stride increment per touchdown, eq. (7)",
    "maximal stride (ellipse major axis), eq. (7)",
)

_TWO_PI = 2.0 * math.pi

#: Lower physical bounds, same order as :data:`PARAM_NAMES`.
PARAM_LOW = np.array(
    [
        0.5 * _TWO_PI,  # omega
        -10.0,  # K12
        -10.0,  # K23
        0.17,  # H
        0.005,  # h
        -0.10,  # gamma
        1.0,  # p_gain1
        0.0,  # d_gain1
        1.0,  # p_gain2
        0.0,  # d_gain2
        1.0,  # p_gain3
        0.0,  # d_gain3
        1.0,  # p_gain4
        0.0,  # d_gain4
        0.0,  # roll
        0.002,  # stride
        0.0,  # alpha_max
    ],
    dtype=np.float64,
)

#: Upper physical bounds, same order as :data:`PARAM_NAMES`.
PARAM_HIGH = np.array(
    [
        2.5 * _TWO_PI,  # omega
        0.0,  # K12
        0.0,  # K23
        0.265,  # H
        0.06,  # h
        0.40,  # gamma
        60.0,  # p_gain1
        0.5,  # d_gain1
        60.0,  # p_gain2
        0.5,  # d_gain2
        60.0,  # p_gain3
        0.5,  # d_gain3
        60.0,  # p_gain4
        0.5,  # d_gain4
        0.20,  # roll
        0.04,  # stride
        0.20,  # alpha_max
    ],
    dtype=np.float64,
)

N_PARAMS = len(PARAM_NAMES)
PARAM_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}


def decode(action: np.ndarray) -> np.ndarray:
    """Map a normalized action in ``[-1, 1]^17`` to physical values (float64).

    :param action: normalized CPG vector, shape ``(17,)``; not clipped here.
    :return: physical parameter vector in the units of :data:`PARAM_UNITS`.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (N_PARAMS,):
        raise ValueError(f"expected a parameter vector of shape ({N_PARAMS},), got {a.shape}")
    return PARAM_LOW + (a + 1.0) * 0.5 * (PARAM_HIGH - PARAM_LOW)


def encode(physical: np.ndarray) -> np.ndarray:
    """Map physical parameter values to the normalized action (float32).

    :param physical: physical values, shape ``(17,)``, in the units of :data:`PARAM_UNITS`.
    :return: normalized vector; inside ``[-1, 1]`` when the values are within bounds.
    """
    x = np.asarray(physical, dtype=np.float64)
    if x.shape != (N_PARAMS,):
        raise ValueError(f"expected a parameter vector of shape ({N_PARAMS},), got {x.shape}")
    return (2.0 * (x - PARAM_LOW) / (PARAM_HIGH - PARAM_LOW) - 1.0).astype(np.float32)


def as_dict(physical: np.ndarray) -> dict[str, float]:
    """Name each physical value: ``{"omega": ..., ...}`` (JSON-friendly floats)."""
    return {n: float(v) for n, v in zip(PARAM_NAMES, np.asarray(physical), strict=True)}


def from_dict(values: dict[str, float]) -> np.ndarray:
    """Inverse of :func:`as_dict`; every name must be present, no others."""
    missing = set(PARAM_NAMES) - set(values)
    extra = set(values) - set(PARAM_NAMES)
    if missing or extra:
        raise ValueError(f"bad parameter names: missing {sorted(missing)}, unknown {sorted(extra)}")
    return np.array([float(values[n]) for n in PARAM_NAMES], dtype=np.float64)
