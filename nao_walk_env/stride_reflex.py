"""A stride reflex: shorten the stride when the walk turns unsteady (NOT in the paper).

An optional controller extension (keyword ``reflex_threshold``), beyond the
paper. The paper's stride rule, eq. (7), lengthens the stride at every
touchdown up to ``alpha_max`` and never shortens it. On a rough floor the
default gait's 8 cm stride falls on almost every floor, while a 3 cm stride
crosses most of them (BENCHMARKS.md, "Stride against survival"); on flat
ground the long stride is twice as fast. Flat and rough ground look alike to
the robot for the first second or so (the stride is still short), and then
the rough floor shakes the torso about its vertical axis much more: the
reflex senses that with the gyro and, from then on, caps the stride.

The sensed quantity is the *yaw-rate energy*, an exponential moving average
of the squared torso-frame z rate ``g_z`` (the gyro of
:func:`nao_walk_env.heading.rotation_rate`, the mean over the last cycle)::

    e_t = e_{t-1} + (dt / tau) (g_z,t^2 - e_{t-1}),    e_0 = 0       (rad^2/s^2)

The reflex *fires* at the first cycle with ``e_t > threshold`` and stays on
for the rest of the trial (a latch: a gait that is shortened because the
floor is rough stays short, instead of lengthening again as soon as the short
stride has calmed the torso). While on, the stride rule's ``alpha`` and
``alpha_max`` are capped at ``stride`` (:meth:`StrideRule.cap`), at once.

Why the yaw rate: on the default gait the pitch and roll rates are dominated
by the gait's own rhythm on either floor, while the yaw rate stays small on
flat ground; over 12 flat and 12 rough 1 cm training episodes its energy
(``tau`` 0.6 s) separated the floors from 1.5-3 s on, 1-5 s before the
rough-floor falls (BENCHMARKS.md, "A stride reflex").

**A second, earlier trigger: the landing phase** (optional, ``landing_window``).
At every landing (a touchdown inside the touch window, eq. (2)) the CPG knows
how far the leg's phase is from ``phi_touch`` when the foot actually lands:
the *landing offset* ``wrap(phi_i - phi_touch + pi) - pi`` (rad), the jump
the touch reset is about to make. On flat ground the walk is periodic and the
offset settles near one value (about 0.93 rad for the default gait, with
excursions to 0.45-1.3 in its start-up and its rare phase slips); on a rough
floor every landing meets a different height, and offsets below 0.4 or above
1.5 appear within a few steps of leaving the start pad, typically 0.7-0.9 s
before the yaw-rate energy passes its threshold (BENCHMARKS.md, "A stride
reflex"). The reflex also fires at the first landing after ``landing_after``
seconds whose offset lies outside ``landing_window = (low, high)``; the latch
and the cap are the same.

Units: rad/s, s, m.
"""

from __future__ import annotations

import math


class StrideReflex:
    """Latched yaw-rate-energy detector; see the module docstring.

    :param threshold: energy ``e`` (rad^2/s^2) above which the reflex fires (> 0).
    :param stride: stride cap (m) once fired (>= 0).
    :param tau: time constant of the moving average (s, > 0; below ``dt`` it
        is ``dt``: the last cycle's square).
    :param dt: control cycle (s).
    :param landing_window: ``(low, high)`` landing offsets (rad, low < high) outside
        which a landing fires the reflex; None: the yaw trigger only.
    :param landing_after: trial time (s, >= 0) before which landings do not fire it
        (the start pad and the gait's start-up).
    """

    def __init__(
        self,
        threshold: float,
        stride: float,
        tau: float,
        dt: float,
        landing_window: tuple[float, float] | None = None,
        landing_after: float = 1.0,
    ) -> None:
        for name, v, low, kind in (
            ("reflex_threshold", threshold, 0.0, "positive"),
            ("reflex_stride", stride, None, "non-negative"),
            ("reflex_tau", tau, 0.0, "positive"),
        ):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not (ok and (v >= 0.0 if low is None else v > low)):
                raise ValueError(f"{name} must be a {kind} number, got {v!r}")
        self.threshold = float(threshold)
        self.stride = float(stride)
        self.tau = float(tau)
        self.dt = float(dt)
        self._k = min(1.0, self.dt / self.tau)
        self.landing_window = check_landing_window(landing_window)
        ok = isinstance(landing_after, (int, float)) and not isinstance(landing_after, bool)
        if not (ok and math.isfinite(landing_after) and landing_after >= 0.0):
            raise ValueError(
                f"reflex_landing_after must be a non-negative number, got {landing_after!r}"
            )
        self.landing_after = float(landing_after)
        # landings in cycles (1-based, as update counts them) after this one can fire it
        self._after_cycle = int(round(self.landing_after / self.dt))
        self.reset()

    def reset(self) -> None:
        """Start of a trial: no energy, not fired."""
        self.energy = 0.0
        #: the largest energy so far (rad^2/s^2): what a threshold must stay above on flat ground
        self.peak = 0.0
        self.fired = False
        self.cycles = 0
        #: the cycle count at which the reflex fired (None: not yet)
        self.fired_cycle: int | None = None
        #: whether a landing (not the yaw-rate energy) fired it
        self.fired_by_landing = False
        #: the lowest and highest landing offsets (rad) that counted and did not fire it
        #: (None: none yet): what a window must contain on flat ground
        self.landing_range: tuple[float, float] | None = None

    def update(self, yaw_rate: float) -> bool:
        """One cycle's torso-frame z rate (rad/s) in; whether the reflex is on."""
        self.cycles += 1
        self.energy = e = self.energy + self._k * (yaw_rate * yaw_rate - self.energy)
        if e > self.peak:
            self.peak = e
        if not self.fired and self.energy > self.threshold:
            self.fired = True
            self.fired_cycle = self.cycles
        return self.fired

    def landing(self, offset: float) -> bool:
        """A landing's offset from ``phi_touch`` (rad, in [-pi, pi)) in; whether the reflex is on.

        Called at each landing of the cycle, after :meth:`update`.
        """
        window = self.landing_window
        if self.fired or window is None or self.cycles <= self._after_cycle:
            return self.fired
        if offset < window[0] or offset > window[1]:
            self.fired = self.fired_by_landing = True
            self.fired_cycle = self.cycles
        else:
            r = self.landing_range
            self.landing_range = (
                (offset, offset) if r is None else (min(r[0], offset), max(r[1], offset))
            )
        return self.fired

    @property
    def fired_time_s(self) -> float | None:
        """Trial time (s) at the end of the cycle in which the reflex fired, or None."""
        return None if self.fired_cycle is None else self.fired_cycle * self.dt


def check_landing_window(
    value: object, reflex_threshold: float | None = None
) -> tuple[float, float] | None:
    """``reflex_landing_window`` as ``(low, high)`` floats (rad), or None; ``ValueError`` if bad.

    :param reflex_threshold: if given, a window also needs the reflex on (> 0).
    """
    if value is not None and reflex_threshold is not None and not reflex_threshold > 0.0:
        raise ValueError(
            "reflex_landing_window is a trigger of the stride reflex: it needs reflex_threshold > 0"
        )
    if value is None:
        return None
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError("a string")
        low, high = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"reflex_landing_window must be None or (low, high) in rad, got {value!r}"
        ) from e
    if not (math.isfinite(low) and math.isfinite(high) and -math.pi <= low < high <= math.pi):
        raise ValueError(
            f"reflex_landing_window must be (low, high) with -pi <= low < high <= pi, got {value!r}"
        )
    return low, high
