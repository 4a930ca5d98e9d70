"""Stance profile of the foot trajectory: eq. (3) or constant speed (NOT in the paper).

An optional controller extension (keyword ``stance_profile``), beyond the
paper. Eq. (3) moves the support foot as ``x = (alpha/2) cos(phi)``: its speed
``(alpha/2) omega |sin(phi)|`` peaks at mid-support at ``pi/2`` times the
mean support speed ``alpha omega / pi``. The linear profile removes that peak
from the support phase only: the swing of eq. (5)-(6) still moves the foot at
a peak of ``pi/2`` times its mean, and the hip, knee and ankle rates peak in
the swing, so the joint-speed ceiling of the controller is the same for both
profiles (``experiments/kinematic_ceiling.py``, BENCHMARKS.md "Kinematic
ceiling"). What the option changes is the support's timing (a constant
backward sweep instead of slow ends and a fast middle).

- ``"cosine"`` (default): eq. (3)-(6), exactly
  :func:`nao_walk_env.trajectory.foot_target` (the same function, same bits).
- ``"linear"``: during support (``0 <= phi < pi``) the foot moves backward at
  constant velocity, ``x = (alpha/2) (1 - 2 phi / pi)``, from ``+alpha/2`` to
  ``-alpha/2`` at ``z = -H``; the peak support speed equals the mean,
  ``alpha omega / pi`` (m/s, at phase rate ``omega`` rad/s). The swing
  (``pi <= phi < 2 pi``) is eq. (5)-(6) unchanged, so position is continuous
  at both joins (``x = -alpha/2`` at ``phi = pi``, ``+alpha/2`` at
  ``phi = 2 pi``); the foot's velocity jumps at the joins (swing ends and
  starts at rest in x).

Units: phase in rad, lengths in m (hip frame: x forward, z up, origin at the
hip-pitch axis).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from nao_walk_env.trajectory import foot_target

#: The accepted values of the ``stance_profile`` keyword.
STANCE_PROFILES: tuple[str, ...] = ("cosine", "linear")

_TWO_PI = 2.0 * math.pi


def foot_target_linear(phi: float, alpha: float, H: float, h: float) -> tuple[float, float]:  # noqa: N803
    """Foot (sole) target in the hip frame: constant-speed support, eq. (5)-(6) swing.

    :param phi: leg phase (rad), any value (taken modulo 2 pi).
    :param alpha: stride (m).
    :param H: hip height above the ground in support (m).
    :param h: foot lift at mid-swing (m).
    :return: ``(x, z)`` of the sole point under the ankle relative to the
        hip-pitch axis (m; x forward, z up).
    """
    phi = math.fmod(phi, _TWO_PI)
    if phi < 0.0:
        phi += _TWO_PI
    if phi < math.pi:
        return 0.5 * alpha * (1.0 - 2.0 * phi / math.pi), -H  # linear in phi
    return 0.5 * alpha * math.cos(phi), -H - h * math.sin(phi)  # (5), (6) as read


def foot_target_fn(profile: str) -> Callable[[float, float, float, float], tuple[float, float]]:
    """The foot trajectory of ``profile`` (one of :data:`STANCE_PROFILES`)."""
    if profile == "cosine":
        return foot_target
    if profile == "linear":
        return foot_target_linear
    raise ValueError(f"unknown stance_profile {profile!r}: expected one of {STANCE_PROFILES}")
