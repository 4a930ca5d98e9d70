"""Three coupled phase oscillators with touch reset: eq. (1)-(2) of the paper.

Oscillator 1 gives the roll (sway) phase, oscillators 2 and 3 the pitch phase
of the left and right leg::

    dphi_i/dt = omega + sum_{j != i} K_ij sin(phi_i - phi_j + delta_ij) + F_i     (1)
    F_i       = (phi_touch - phi_i) delta(t - t_touch)                            (2)

Readings (``docs/method.md`` section 1), fixed here:

- Couplings are symmetric: ``K21 = K12 = K13 = K31`` (roll-leg) and
  ``K32 = K23`` (leg-leg). With ``sin(phi_i - phi_j + delta_ij)`` the locked
  state ``phi_i - phi_j = -delta_ij`` is stable for ``K < 0``.
- Offsets: legs anti-phase, ``delta_23 = pi``; the roll oscillator is locked in
  phase with the left leg (``delta_12 = 0``, ``delta_13 = pi``), so with the
  leg phase convention of :mod:`nao_walk_env.trajectory` (support on
  ``[0, pi)``) the sway ``sin(phi_1)`` is positive while the left foot
  supports: the body leans over the stance foot. ``delta_ji = -delta_ij``.
  The offsets are consistent around the loop (``delta_12 + delta_23 + delta_31 = 0``),
  so all three locks hold at once.
- The touch reset (2) is a jump of the leg's phase to ``phi_touch`` when its
  foot lands. A landing is a no-contact-to-contact transition within
  ``touch_window`` of ``phi_touch`` (default a quarter cycle either side:
  late swing or early support). Early landings jump the phase forward, late
  ones (the foot lags its target) pull it back, so the leg's support starts
  when the foot really lands. Transitions elsewhere (a toe scuffing at
  lift-off, a bounce in mid-support) are not landings and reset nothing.

Phases are kept in ``[0, 2 pi)``. Integration is explicit Euler at the
controller's cycle (20 ms); at ``omega <= 5 pi`` rad/s and ``|K| <= 10`` the
step ``omega dt`` stays below 0.32 rad.
"""

from __future__ import annotations

import math

from nao_walk_env import cycle_kernel

TWO_PI = 2.0 * math.pi

#: Default phase offsets delta_ij (rad), indices 0 = roll, 1 = left, 2 = right.
DEFAULT_DELTA: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, math.pi),
    (0.0, 0.0, math.pi),
    (-math.pi, -math.pi, 0.0),
)


def wrap(phase: float) -> float:
    """Wrap an angle (rad) into ``[0, 2 pi)``."""
    p = math.fmod(phase, TWO_PI)
    if p < 0.0:
        p += TWO_PI
    # fmod of a value just below 0 can round to exactly 2 pi
    return 0.0 if p >= TWO_PI else p


class PhaseOscillators:
    """The CPG: roll, left-leg and right-leg phase oscillators (eq. 1-2).

    :param omega: base angular velocity shared by the three oscillators (rad/s).
    :param k12: roll-to-leg coupling ``K12 = K31`` (rad/s; stable locking for < 0).
    :param k23: left-right leg coupling (rad/s; stable locking for < 0).
    :param phi_touch: phase a leg is reset to when its foot lands (rad); 0 is
        the start of support in :func:`nao_walk_env.trajectory.foot_target`.
    :param touch_window: ``(lo, hi)`` phase offsets from ``phi_touch`` (rad)
        within which a contact is a landing; default ``(-pi/2, pi/2)``.
    :param delta: 3x3 phase offsets ``delta_ij`` (rad), antisymmetric.
    """

    def __init__(
        self,
        omega: float,
        k12: float,
        k23: float,
        phi_touch: float = 0.0,
        touch_window: tuple[float, float] = (-0.5 * math.pi, 0.5 * math.pi),
        delta: tuple[tuple[float, float, float], ...] = DEFAULT_DELTA,
    ) -> None:
        self.omega = float(omega)
        self.k12 = float(k12)
        self.k23 = float(k23)
        self.phi_touch = wrap(phi_touch)
        self.touch_window = (float(touch_window[0]), float(touch_window[1]))
        self.delta = tuple(tuple(float(v) for v in row) for row in delta)
        for i in range(3):
            for j in range(3):
                if abs(wrap(self.delta[i][j] + self.delta[j][i] + math.pi) - math.pi) > 1e-9:
                    raise ValueError("delta must be antisymmetric modulo 2 pi")
        # K_ij, symmetric (docs/method.md reading)
        self.k = (
            (0.0, self.k12, self.k12),
            (self.k12, 0.0, self.k23),
            (self.k12, self.k23, 0.0),
        )
        self.phi = [0.0, 0.0, math.pi]
        kernel = cycle_kernel.KERNEL  # compiled eq. (1) step, the same bits (or None)
        self._step_c = None if kernel is None else kernel.cpg_step

    def reset(self, phi: tuple[float, float, float] = (0.0, 0.0, math.pi)) -> None:
        """Set the three phases (rad): roll, left leg, right leg."""
        self.phi = [wrap(v) for v in phi]

    def derivative(
        self, phi: list[float] | tuple[float, ...], omega_offset: float = 0.0
    ) -> list[float]:
        """Right-hand side of eq. (1) without the touch term (rad/s).

        :param omega_offset: added to ``omega`` (rad/s); 0 changes no bit.
        """
        (_, k12, k13), (k21, _, k23), (k31, k32, _) = self.k
        (_, d12, d13), (d21, _, d23), (d31, d32, _) = self.delta
        p1, p2, p3 = phi
        w, sin = self.omega + omega_offset, math.sin
        # unrolled: this runs every 20 ms cycle
        return [
            w + k12 * sin(p1 - p2 + d12) + k13 * sin(p1 - p3 + d13),
            w + k21 * sin(p2 - p1 + d21) + k23 * sin(p2 - p3 + d23),
            w + k31 * sin(p3 - p1 + d31) + k32 * sin(p3 - p2 + d32),
        ]

    def touch_offset(self, leg: int) -> float:
        """The phase of ``leg`` (0 left, 1 right) from ``phi_touch``, in ``[-pi, pi)`` (rad)."""
        return wrap(self.phi[leg + 1] - self.phi_touch + math.pi) - math.pi

    def in_touch_window(self, leg: int) -> bool:
        """Whether a contact of ``leg`` (0 left, 1 right) now would be a landing."""
        off = self.touch_offset(leg)
        return self.touch_window[0] <= off < self.touch_window[1]

    def touch(self, leg: int) -> None:
        """Eq. (2): ``F_i = (phi_touch - phi_i) delta(t - t_touch)``, a jump to ``phi_touch``."""
        self.phi[leg + 1] = self.phi_touch

    def step(
        self, dt: float, touched: tuple[bool, bool] = (False, False), omega_offset: float = 0.0
    ) -> list[float]:
        """Advance the phases by ``dt`` seconds (eq. 1); then apply the touch reset (2).

        :param dt: time step (s).
        :param touched: whether the left / right foot's sensor went from no
            contact to contact during this step; it resets the phase only
            inside the touch window.
        :param omega_offset: added to ``omega`` for this step (rad/s), e.g. a
            policy's modulation; 0 changes no bit.
        :return: the new phases ``[roll, left, right]`` (rad, in ``[0, 2 pi)``).
        """
        if self._step_c is not None:
            self.phi = self._step_c(self.phi, self.omega, self.k, self.delta, dt, omega_offset)
        else:
            p1, p2, p3 = self.phi
            d1, d2, d3 = self.derivative(self.phi, omega_offset)
            # unrolled: this runs every 20 ms cycle
            self.phi = [wrap(p1 + dt * d1), wrap(p2 + dt * d2), wrap(p3 + dt * d3)]
        if touched[0] or touched[1]:
            for leg in (0, 1):
                if touched[leg] and self.in_touch_window(leg):
                    self.touch(leg)
        return self.phi

    def phase_differences(self) -> tuple[float, float]:
        """``(phi_1 - phi_2, phi_2 - phi_3)`` wrapped to ``[0, 2 pi)`` (rad)."""
        return wrap(self.phi[0] - self.phi[1]), wrap(self.phi[1] - self.phi[2])
