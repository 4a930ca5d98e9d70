"""What the robot's limits allow the paper's controller: joint rates, reach, speed ceiling.

Pure numpy/math, no PyBullet. The commanded joint-angle trajectories of one
gait cycle are computed from the project's own functions
(:func:`nao_walk_env.stance_profile.foot_target_fn` for eq. (3)-(6) or the
linear stance, :func:`nao_walk_env.joints.leg_angles` for the IK of
:mod:`nao_walk_env.ik`), sampled finely in phase, with the controller's
clipping to the URDF joint ranges. Their rates are ``omega * dq/dphi``: in the
locked state of the CPG (eq. 1) every coupling term vanishes, so each phase
advances at exactly ``omega`` rad/s (touch resets, eq. 2, perturb this in the
simulation; they are not modelled here).

Definitions (SI units: m, rad, s):

- One **cycle** is one turn (``2 pi``) of a leg's phase, ``1/f = 2 pi/omega``
  seconds. Each leg supports for half a cycle (``0 <= phi < pi``, see
  :mod:`nao_walk_env.trajectory`) and moves its foot backward by ``alpha``
  relative to the hip; the legs are anti-phase, so the hip is carried by
  ``alpha`` every half cycle: the **tracked walking speed** is
  ``v = 2 alpha f = alpha omega / pi`` (what the gait would walk if every
  joint followed its target and the support foot did not slip).
- The **peak rate** of a joint is ``max_phi |dq/dt|`` over the cycle of its
  (clipped) target; the joints are **trackable** when every peak rate is at
  most the server's speed limit :data:`nao_walk_env.pd.MAX_JOINT_SPEED`
  (6.1395 rad/s). Rates scale linearly with ``omega`` at fixed geometry
  ``(alpha, H, h, gamma, roll)``, so the fastest trackable frequency of a
  geometry is ``MAX_JOINT_SPEED / rate_per_omega``.
- The **kinematic ceiling** of ``(H, h, gamma, profile)`` is the largest
  tracked speed ``alpha omega / pi`` over the strides whose targets stay inside
  the leg's reach and the URDF joint ranges, at the trackable ``omega`` of
  each stride (:func:`max_trackable_speed`).

The left leg is analysed (the right one runs the same curve half a cycle
later; its roll joints mirror the left's, with the same rates). Its roll
phase is the left leg's phase (``delta_12 = 0`` in :mod:`nao_walk_env.cpg`), so
``hip_roll = -roll sin(phi)`` and ``ankle_roll = +roll sin(phi)``.

Also here: :func:`static_knee_torque` (the knee torque of standing on one leg
at a hip height) and :func:`pd_loop_radius` (stability of the PD loop of
:mod:`nao_walk_env.pd` in an idealised one-cycle-delay velocity servo), used
by the derivation of the bounds in :mod:`nao_walk_env.params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nao_walk_env.ik import ANKLE_TO_SOLE, L1, L2, REACH_MAX, REACH_MIN
from nao_walk_env.joints import leg_angles
from nao_walk_env.pd import MAX_JOINT_SPEED
from nao_walk_env.stance_profile import STANCE_PROFILES, foot_target_fn

#: Joints of one leg analysed here, in this order (lj2..lj6 of the left leg).
JOINTS: tuple[str, ...] = ("hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
#: Server names of :data:`JOINTS` (left leg).
JOINT_SERVER_NAMES: tuple[str, ...] = ("llj2", "llj3", "llj4", "llj5", "llj6")
#: The left leg's joint ranges (rad), ``urdf/nao.urdf`` (= ``docs/reference/simspark_nao.md``):
#: hip roll -25..45 deg, hip pitch -25..100, knee -130..1, ankle pitch -45..75,
#: ankle roll -45..25. The controller clips its targets to them.
JOINT_LOW = np.radians([-25.0, -25.0, -130.0, -45.0, -45.0])
JOINT_HIGH = np.radians([45.0, 100.0, 1.0, 75.0, 25.0])
JOINT_LOW.setflags(write=False)
JOINT_HIGH.setflags(write=False)

#: The agent's control cycle (s): 20 ms, 50 Hz.
CONTROL_DT = 0.02
#: Motor torque limit of the environment (N m), ``robot.py``'s default.
TORQUE_LIMIT = 10.0
#: Total mass of the model (kg), ``docs/reference/simspark_nao.md``.
ROBOT_MASS = 4.607
#: Gravity (m/s^2).
GRAVITY = 9.81

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class CycleKinematics:
    """One gait cycle's commanded joint targets of the left leg and their rates.

    Arrays are sampled at ``phi`` (``n`` phases uniformly in ``[0, 2 pi)``);
    columns follow :data:`JOINTS`.
    """

    omega: float  #: phase rate (rad/s)
    alpha: float  #: stride (m)
    phi: np.ndarray  #: (n,) leg phase (rad)
    foot: np.ndarray  #: (n, 2) sole target (x, z) in the hip frame (m)
    q: np.ndarray  #: (n, 5) joint targets after the controller's clipping (rad)
    dq_dphi: np.ndarray  #: (n, 5) derivative of ``q`` in phase (rad/rad)
    ik_clamped: bool  #: some target was out of the leg's reach (IK clamped it)
    limits_hit: tuple[str, ...]  #: joints whose unclipped target left the URDF range

    @property
    def rates(self) -> np.ndarray:
        """(n, 5) joint target rates (rad/s): ``omega * dq/dphi``."""
        return self.omega * self.dq_dphi

    @property
    def rate_per_omega(self) -> dict[str, float]:
        """Peak ``|dq/dphi|`` per joint (rad of joint per rad of phase)."""
        return dict(zip(JOINTS, np.max(np.abs(self.dq_dphi), axis=0).tolist(), strict=True))

    @property
    def peak_rates(self) -> dict[str, float]:
        """Peak ``|dq/dt|`` per joint over the cycle (rad/s)."""
        return {k: self.omega * v for k, v in self.rate_per_omega.items()}

    @property
    def peak_rate(self) -> float:
        """The largest peak rate of any joint (rad/s)."""
        return max(self.peak_rates.values())

    @property
    def limiting_joint(self) -> str:
        """The joint with the largest peak rate."""
        r = self.peak_rates
        return max(r, key=r.__getitem__)

    @property
    def trackable(self) -> bool:
        """Whether every peak rate is within :data:`MAX_JOINT_SPEED`."""
        return self.peak_rate <= MAX_JOINT_SPEED

    @property
    def speed(self) -> float:
        """Tracked walking speed ``alpha omega / pi`` (m/s), :func:`walking_speed`."""
        return walking_speed(self.alpha, self.omega)

    @property
    def foot_speed(self) -> np.ndarray:
        """(n,) speed of the sole target relative to the hip (m/s)."""
        return self.omega * np.hypot(*_dphi(self.foot).T)


def walking_speed(alpha: float, omega: float) -> float:
    """Tracked walking speed (m/s) of stride ``alpha`` (m) at phase rate ``omega`` (rad/s).

    Each leg carries the hip by ``alpha`` in its half-cycle support and the
    legs alternate: ``2 alpha`` per cycle, ``v = 2 alpha f = alpha omega / pi``.
    """
    return alpha * omega / math.pi


def _dphi(y: np.ndarray) -> np.ndarray:
    """Periodic central difference of samples ``y`` (rows uniform in ``[0, 2 pi)``) in phase."""
    n = y.shape[0]
    return (np.roll(y, -1, axis=0) - np.roll(y, 1, axis=0)) * (n / (2.0 * _TWO_PI))


def cycle_kinematics(
    omega: float,
    alpha: float,
    H: float,  # noqa: N803
    h: float,
    gamma: float = 0.0,
    roll: float = 0.0,
    profile: str = "cosine",
    n: int = 720,
) -> CycleKinematics:
    """The left leg's commanded joint targets over one cycle and their rates.

    :param omega: phase rate (rad/s); the cycle lasts ``2 pi / omega`` s.
    :param alpha: stride (m), the curve's major axis.
    :param H: hip height above the ground in support (m).
    :param h: foot lift at mid-swing (m).
    :param gamma: forward lean of the torso (rad).
    :param roll: sway amplitude of hip and ankle roll (rad).
    :param profile: stance profile, one of :data:`STANCE_PROFILES`.
    :param n: phase samples per cycle (even; support and swing get ``n/2`` each).
    """
    if profile not in STANCE_PROFILES:
        raise ValueError(f"unknown profile {profile!r}: expected one of {STANCE_PROFILES}")
    if n < 8 or n % 2:
        raise ValueError(f"n must be an even number >= 8, got {n}")
    target = foot_target_fn(profile)
    phi = np.arange(n) * (_TWO_PI / n)
    foot = np.array([target(p, alpha, H, h) for p in phi.tolist()])
    sway = roll * np.sin(phi)
    raw = np.array(
        [
            leg_angles(x, z, s, gamma)[1:]
            for (x, z), s in zip(foot.tolist(), sway.tolist(), strict=True)
        ]
    )
    # reach is the hip-to-ankle distance, unchanged by the lean's rotation
    d = np.hypot(foot[:, 0], foot[:, 1] + ANKLE_TO_SOLE)
    ik_clamped = bool(np.any(d > REACH_MAX) or np.any(d < REACH_MIN))
    q = np.minimum(np.maximum(raw, JOINT_LOW), JOINT_HIGH)  # as the controller does
    hit = np.any((raw < JOINT_LOW - 1e-12) | (raw > JOINT_HIGH + 1e-12), axis=0)
    limits_hit = tuple(j for j, b in zip(JOINTS, hit.tolist(), strict=True) if b)
    return CycleKinematics(
        omega=float(omega),
        alpha=float(alpha),
        phi=phi,
        foot=foot,
        q=q,
        dq_dphi=_dphi(q),
        ik_clamped=ik_clamped,
        limits_hit=limits_hit,
    )


def gait_kinematics(params: dict[str, float], profile: str = "cosine", n: int = 720):
    """:func:`cycle_kinematics` of a gait's full stride (``alpha_max``), from its physical dict."""
    return cycle_kinematics(
        params["omega"],
        params["alpha_max"],
        params["H"],
        params["h"],
        params["gamma"],
        params["roll"],
        profile,
        n,
    )


def alpha_reach(H: float) -> float:  # noqa: N803
    """Longest stride (m) whose support ends stay within the leg's reach at hip height ``H``.

    The ankle is ``H - 0.05`` m below the hip in support; the ends of the
    support segment, ``x = +-alpha/2``, must be within ``L1 + L2`` (0.2201 m) of
    the hip. 0 when ``H`` itself is out of reach.
    """
    za = H - ANKLE_TO_SOLE
    return 2.0 * math.sqrt(max(0.0, REACH_MAX * REACH_MAX - za * za))


def _valid(k: CycleKinematics) -> bool:
    return not k.ik_clamped and not k.limits_hit


def alpha_valid(
    H: float,  # noqa: N803
    h: float,
    gamma: float = 0.0,
    roll: float = 0.0,
    profile: str = "cosine",
    n: int = 720,
    upper: float | None = None,
) -> float:
    """Longest stride (m) whose targets stay within reach and the URDF ranges (bisection).

    :param upper: search no further than this (m); default :func:`alpha_reach`.
    :return: the stride, or ``nan`` if even stepping in place (``alpha = 0``) leaves them.
    """
    hi = alpha_reach(H) if upper is None else min(upper, alpha_reach(H))
    if not _valid(cycle_kinematics(1.0, 0.0, H, h, gamma, roll, profile, n)):
        return math.nan
    if _valid(cycle_kinematics(1.0, hi, H, h, gamma, roll, profile, n)):
        return hi
    lo = 0.0
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        if _valid(cycle_kinematics(1.0, mid, H, h, gamma, roll, profile, n)):
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class Ceiling:
    """The fastest trackable gait of a geometry (:func:`max_trackable_speed`)."""

    speed: float  #: tracked speed at the ceiling (m/s)
    alpha: float  #: its stride (m)
    omega: float  #: its phase rate (rad/s), the fastest trackable at that stride
    limiting_joint: str  #: the joint whose peak rate reaches the limit
    alpha_valid: float  #: longest stride inside reach and joint ranges (m)

    @property
    def frequency(self) -> float:
        """Cycle frequency ``omega / (2 pi)`` (Hz)."""
        return self.omega / _TWO_PI


def trackable_omega(
    alpha: float,
    H: float,  # noqa: N803
    h: float,
    gamma: float = 0.0,
    roll: float = 0.0,
    profile: str = "cosine",
    n: int = 720,
    max_speed: float = MAX_JOINT_SPEED,
) -> float:
    """Fastest phase rate (rad/s) at which every joint's peak rate is <= ``max_speed``."""
    k = cycle_kinematics(1.0, alpha, H, h, gamma, roll, profile, n)
    return max_speed / k.peak_rate


def trackable_alpha(
    omega: float,
    H: float,  # noqa: N803
    h: float,
    gamma: float = 0.0,
    roll: float = 0.0,
    profile: str = "cosine",
    n: int = 720,
    max_speed: float = MAX_JOINT_SPEED,
) -> float:
    """Longest valid stride (m) whose peak rates at ``omega`` (rad/s) stay <= ``max_speed``.

    Bisection on the stride between 0 and :func:`alpha_valid` (the peak rate
    grows with the stride at fixed ``omega``); 0.0 if stepping in place
    (``alpha = 0``, the lift alone) already exceeds ``max_speed``; ``nan`` if no
    stride is valid.
    """
    hi = alpha_valid(H, h, gamma, roll, profile, n)
    if not math.isfinite(hi):
        return math.nan

    def ok(a: float) -> bool:
        return cycle_kinematics(omega, a, H, h, gamma, roll, profile, n).peak_rate <= max_speed

    if not ok(0.0):
        return 0.0
    if ok(hi):
        return hi
    lo = 0.0
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def max_trackable_speed(
    H: float,  # noqa: N803
    h: float,
    gamma: float = 0.0,
    profile: str = "cosine",
    roll: float = 0.0,
    alpha_limit: float | None = None,
    omega_limit: float | None = None,
    max_speed: float = MAX_JOINT_SPEED,
    n: int = 720,
) -> Ceiling:
    """The kinematic ceiling: the largest ``alpha omega / pi`` with all peak rates <= ``max_speed``.

    For each stride the fastest trackable ``omega`` is ``max_speed`` over the
    peak ``|dq/dphi|``; the product is maximised over strides from 0 to
    :func:`alpha_valid` (reach and joint ranges respected): a grid of 24
    strides, then golden-section refinement around the best.

    :param alpha_limit: cap on the stride (m), e.g. the box's ``alpha_max`` bound.
    :param omega_limit: cap on the phase rate (rad/s), e.g. the box's ``omega`` bound.
    :return: a :class:`Ceiling`; all-``nan`` when no stride is valid.
    """
    a_hi = alpha_valid(H, h, gamma, roll, profile, n, upper=alpha_limit)
    if not math.isfinite(a_hi) or a_hi <= 0.0:
        return Ceiling(math.nan, math.nan, math.nan, "", a_hi)

    def speed_at(alpha: float) -> tuple[float, float, str]:
        k = cycle_kinematics(1.0, alpha, H, h, gamma, roll, profile, n)
        w = max_speed / k.peak_rate
        if omega_limit is not None:
            w = min(w, omega_limit)
        return walking_speed(alpha, w), w, k.limiting_joint

    grid = np.linspace(a_hi / 24, a_hi, 24)
    speeds = [speed_at(a)[0] for a in grid.tolist()]
    i = int(np.argmax(speeds))
    lo = grid[max(i - 1, 0)] if i > 0 else 0.0
    hi = grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = speed_at(c)[0], speed_at(d)[0]
    for _ in range(20):
        if fc > fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = speed_at(c)[0]
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = speed_at(d)[0]
    best = max([(speeds[i], float(grid[i])), (fc, c), (fd, d)])
    v, w, joint = speed_at(best[1])
    return Ceiling(v, best[1], w, joint, a_hi)


def static_knee_torque(H: float, alpha: float = 0.0, mass: float = ROBOT_MASS) -> float:  # noqa: N803
    """Knee torque (N m) holding the whole robot's weight on one leg, foot at ``x = alpha/2``.

    The ground reaction is taken vertical through the ankle (quasi-static,
    no lean): the knee torque is the weight times the horizontal distance from
    the knee axis to the ankle axis. An upper bound of the static load (the
    stance leg's own mass below the knee is included in ``mass``).
    """
    x, z = 0.5 * alpha, -(H - ANKLE_TO_SOLE)
    d = math.hypot(x, z)
    cos_a = (L1 * L1 + d * d - L2 * L2) / (2.0 * L1 * d)
    a = math.acos(max(-1.0, min(1.0, cos_a)))  # thigh forward of the hip-ankle line
    psi = math.atan2(x, -z)
    knee_x = L1 * math.sin(psi + a)  # thigh direction psi + a from straight down
    return mass * GRAVITY * abs(knee_x - x)


def pd_loop_radius(p: float, d: float, dt: float = CONTROL_DT) -> float:
    """Spectral radius of the PD loop of :mod:`nao_walk_env.pd` in an idealised velocity servo.

    Model: the joint moves at the commanded velocity ``u_k`` for the whole
    cycle and the measured rate is the last command (``qd_k = u_{k-1}``). The
    tracking error ``e`` and the command obey ``u_k = p e_k - d u_{k-1}``,
    ``e_{k+1} = e_k - dt u_k`` (the target's rate enters as a forcing term
    only), with the matrix ``[[1 - p dt, d dt], [p, -d]]`` on ``(e, u_prev)``:
    trace ``1 - p dt - d``, determinant ``-d``. It is stable (radius < 1) iff
    ``0 <= d < 1`` and ``p dt < 2 (1 - d)`` (Jury). In steady tracking of a
    constant target rate the derivative term vanishes (``qd = qd*``), so the
    lag is ``qd*/p`` whatever ``d``: ``d`` adds no feed-forward.
    """
    m = np.array([[1.0 - p * dt, d * dt], [p, -d]])
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def cpg_lock_rates(k12: float, k23: float) -> tuple[float, float]:
    """Decay rates (1/s) of the two phase-difference modes at the CPG's locked state.

    Linearising eq. (1) at the lock (every ``sin`` argument 0, every ``cos``
    1), the Jacobian is minus the weighted Laplacian of the coupling triangle
    (edges ``K12``, ``K12`` (= ``K31``), ``K23``): eigenvalues ``0`` (the common
    phase), ``3 K12`` and ``K12 + 2 K23``. Both are negative (the lock is
    stable) iff the couplings are negative; the rates are their magnitudes.
    """
    return -3.0 * k12, -(k12 + 2.0 * k23)


def min_control_cycles_per_half(omega: float, dt: float = CONTROL_DT) -> float:
    """Control cycles in half a gait cycle (one support or one swing) at ``omega`` (rad/s)."""
    return math.pi / omega / dt


__all__ = [
    "CONTROL_DT",
    "Ceiling",
    "CycleKinematics",
    "JOINTS",
    "JOINT_HIGH",
    "JOINT_LOW",
    "JOINT_SERVER_NAMES",
    "MAX_JOINT_SPEED",
    "alpha_reach",
    "alpha_valid",
    "cpg_lock_rates",
    "cycle_kinematics",
    "gait_kinematics",
    "max_trackable_speed",
    "min_control_cycles_per_half",
    "pd_loop_radius",
    "static_knee_torque",
    "trackable_alpha",
    "trackable_omega",
    "walking_speed",
]
