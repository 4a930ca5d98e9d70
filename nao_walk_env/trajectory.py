"""From a leg's phase to its foot position: eq. (3)-(6) of the paper (Fig. 3).

In the sagittal plane of the hip (x forward, z up, origin at the hip-pitch
axis, metres), each leg's phase runs around a closed curve: the straight
major axis of an ellipse at ``z = -H`` (support) and the upper half ellipse
(swing)::

    x_support = (alpha / 2) cos(phi)        (3)
    z_support = -H                          (4)
    x_swing   = (alpha / 2) cos(phi)        (5)
    z_swing   = -H + h cos(phi)             (6)  as printed

Reading (``docs/method.md`` section 2): (6) as printed would put the swing foot
below the ground for half the swing; the intended curve is the upper half
ellipse. We parametrise both halves by one phase ``phi`` in ``[0, 2 pi)``:

- support, ``0 <= phi < pi``: ``x = (alpha/2) cos(phi)`` runs backward from
  ``+alpha/2`` to ``-alpha/2`` at ``z = -H``;
- swing, ``pi <= phi < 2 pi``: ``x = (alpha/2) cos(phi)`` runs forward again
  and ``z = -H - h sin(phi)``, i.e. lifted by ``h |sin(phi)|``, at most ``h``
  at ``phi = 3 pi / 2``.

Position is continuous at both joins (``phi = 0`` and ``pi``, where
``sin(phi) = 0``), and ``phi_touch = 0`` is where swing ends.
"""

from __future__ import annotations

import math


def foot_target(phi: float, alpha: float, H: float, h: float) -> tuple[float, float]:  # noqa: N803
    """Foot (sole) target in the hip frame for leg phase ``phi``, eq. (3)-(6).

    :param phi: leg phase (rad), any value (taken modulo 2 pi).
    :param alpha: stride, the ellipse's major axis (m).
    :param H: hip height above the ground in support (m).
    :param h: foot lift at mid-swing, the ellipse's minor semi-axis (m).
    :return: ``(x, z)`` of the sole point under the ankle, relative to the
        hip-pitch axis (m; x forward, z up).
    """
    phi = math.fmod(phi, 2.0 * math.pi)
    if phi < 0.0:
        phi += 2.0 * math.pi
    x = 0.5 * alpha * math.cos(phi)  # (3), (5)
    if phi < math.pi:
        return x, -H  # (4)
    return x, -H - h * math.sin(phi)  # (6), upper half ellipse


def in_support(phi: float) -> bool:
    """Whether phase ``phi`` (rad) is on the support segment of the curve."""
    return math.fmod(phi, 2.0 * math.pi) % (2.0 * math.pi) < math.pi
