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

Units: rad/s, s, m. The settings, their defaults and checks:
:class:`~nao_walk_env.config.StrideReflexConfig` (env keywords ``reflex_*``).
"""

from __future__ import annotations

from nao_walk_env.config import StrideReflexConfig


class StrideReflex:
    """Latched yaw-rate-energy detector; see the module docstring.

    :param config: the reflex's settings, checked there
        (:class:`~nao_walk_env.config.StrideReflexConfig`: threshold,
        stride cap, time constant, landing window and time); the reflex
        needs it on (``threshold > 0``). A ``tau`` below ``dt`` is ``dt``: the
        last cycle's square.
    :param dt: control cycle (s).
    """

    def __init__(self, config: StrideReflexConfig, dt: float) -> None:
        if not isinstance(config, StrideReflexConfig):
            raise TypeError(f"config must be a StrideReflexConfig, got {config!r}")
        if not config.on:
            raise ValueError(
                "reflex_threshold must be a positive number for a StrideReflex "
                f"(0 is no reflex), got {config.threshold!r}"
            )
        self.config = config
        self.threshold = config.threshold
        self.stride = config.stride
        self.tau = config.tau
        self.dt = float(dt)
        self._k = min(1.0, self.dt / self.tau)
        self.landing_window = config.landing_window
        self.landing_after = config.landing_after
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
