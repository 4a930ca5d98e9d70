"""The paper's 17-parameter individual: names, physical bounds, units, encode/decode.

The order is the paper's (Uchitane & Hatanaka, section 4; ``docs/method.md`` section 4)::

    (omega, K12 (= K31), K23, H, h, gamma,
     p_gain1, d_gain1, p_gain2, d_gain2, p_gain3, d_gain3, p_gain4, d_gain4,
     roll, stride, alpha_max)

The paper gives no bounds; every bound here is ours. Each range below is
derived from the SimSpark Nao's limits (``docs/reference/simspark_nao.md``:
joint speed 6.1395 rad/s, thigh 0.120 m + shank 0.100 m, ankle axis 0.050 m
above the sole, the URDF joint ranges, motor torque 10 N m), the agent's 20 ms
control cycle, the stability of the oscillators' coupling, or a measurement.
The figures are computed by :mod:`nao_walk_env.kinematics_limits` (commanded
joint targets of one cycle from this project's trajectory and IK, with the
controller's clipping to the joint ranges; tracked speed
``v = alpha omega / pi``) and printed by ``experiments/kinematic_ceiling.py``
(BENCHMARKS.md, "Kinematic ceiling of the paper's controller");
``tests/test_params.py`` checks every claim. Where the box is deliberately
wider than what the joints can track, it says so: an optimizer must be able to
step over the edge of the trackable region to find it, and the PD clips every
command to the speed limit, so an untrackable gait is a lagging gait, not an
invalid one.

The joint-speed ceiling of *tracked* gaits (the key to ``omega``, ``H``, ``h``,
``alpha_max``; measured gaits lag their targets and may walk faster, so it is no
bound on measured speed: docs/studies/kinematic-ceiling.md).
Joint rates are ``omega * dq/dphi``: at fixed geometry they scale with the
frequency, so the speed limit caps the product of stride and frequency, not
the frequency. The cosine timing of eq. (3) moves the support foot at a peak
of ``pi/2`` times its mean speed, and the swing of eq. (5)-(6) does the same
(with the lift on top), so the swing's knee and ankle set the limit and the
linear stance profile raises no ceiling. The fastest trackable tracked speed
(gamma 0, roll 0, any frequency, best of the benchmark's ``H`` grid): 0.646 m/s
at ``h = 0.005`` (``H = 0.245``, stride 0.067 m at 4.8 Hz), 0.52 m/s at
``h = 0.02``, 0.48 at ``h = 0.03``, 0.25 at ``h = 0.06`` (these three at
``H = 0.23``); at ``H = 0.17`` 0.43 m/s at most (the ankle's range allows strides
of 0.042 m only), at ``H = 0.265`` 0.44 (the straight knee). Within the
box's 2.5 Hz the best is 0.620 m/s (``H = 0.245``, ``h = 0.005``, stride 0.124
m). The shipped DEFAULT_GAIT (2.41 Hz, stride 0.109 m) commands peak rates of
6.3 / 7.2 / 7.0 rad/s (hip / knee / ankle pitch), the long CMA-ES run's best
(2.50 Hz, 0.127 m) 6.75 / 8.12 / 7.42 rad/s: both beyond the limit (their
strides are trackable only up to 2.05 and 1.89 Hz). Even stepping in place,
the default's 2.9 cm lift at 2.41 Hz needs 6.7 rad/s of knee.

Per parameter (SI units; "trackable" = every commanded peak rate <= 6.1395 rad/s):

- ``omega`` in ``[0.5, 2.5]`` Hz (times ``2 pi``). Upper: the control-rate rule:
  a half cycle (one support, one swing) must span at least 10 control cycles
  of 20 ms, so that the swing's lift and the touch window (a quarter cycle
  either side of touchdown, 5 cycles at 2.5 Hz) are resolved:
  ``f_max = 1 / (2 * 10 * 0.02 s) = 2.5 Hz`` (the Euler step of eq. (1) is then
  ``omega dt <= 0.314`` rad). It is not a joint-speed bound: the joint-speed
  ceiling of a small lift lies at 4.8 Hz with a short stride, which this rule
  excludes (5 control cycles per half cycle). Lower: at 0.5 Hz a support
  lasts 1 s (50 control cycles), 5-6 times the time constant
  ``sqrt(z/g)`` ~ 0.18 s of the body's inverted pendulum (centre of mass
  ~0.3 m up): a quasi-static walk, kept so that slow, high-lift gaits are in
  the box (the ceiling of ``h = 0.06`` lies at 0.6-1.2 Hz); the full stride
  0.2 m is trackable there (2.2-2.5 rad/s at ``H = 0.20-0.23``, ``h = 0.005``).
  Deliberately wider: the box's fastest corner (2.5 Hz, stride 0.2 m) is
  untrackable at every ``(H, h, gamma, roll)`` corner: 2.45 (``H = 0.17``, ankle
  clipped at 75 deg) to 20.9 (``H = 0.265``, knee at the straight leg) times
  the speed limit; 1.8-2.1 times at valid interior heights (``H = 0.20-0.245``,
  ``h = 0.005``).
- ``K12``, ``K23`` in ``[-10, 0]`` rad/s. Sign: with ``sin(phi_i - phi_j + delta_ij)``
  in eq. (1) the locked state's Jacobian is minus the coupling triangle's
  weighted Laplacian, eigenvalues ``0``, ``3 K12``, ``K12 + 2 K23``: the lock is
  stable only for negative couplings (0 = uncoupled, only touch feedback).
  Magnitude: at ``|K| = 10`` the locking rates are at most 30 1/s, so the
  explicit Euler step of the 20 ms cycle contracts a phase error by the
  factor ``1 - 30 * 0.02 = 0.4`` without overshoot (monotone below
  ``rate * dt < 1``, i.e. ``|K| < 16.7``; unstable beyond ``rate * dt = 2``).
- ``H`` in ``[0.17, 0.265]`` m. Upper: 5 mm short of the straight leg (hip to
  sole ``0.1201 + 0.100 + 0.050 = 0.2701`` m), where the knee's IK is singular;
  at 0.265 m strides beyond 0.094 m are out of reach (the IK clamps them) and
  the knee's rate grows without bound towards the straight leg (ceiling 0.44
  m/s against 0.65 at 0.245). The full 0.2 m stride is inside reach for
  ``H <= 0.246`` (``2 sqrt(0.2201^2 - (H - 0.05)^2) >= 0.2``). Lower: standing
  at 0.17 m needs 65 deg of ankle pitch (limit 75 deg) and -112 deg of knee
  (limit -130 deg); the static knee torque of the whole robot's weight on one
  leg is 4.1 N m (``static_knee_torque``), 41 % of the 10 N m motor. Deliberately
  wider than the region of long strides: the ankle's 75 deg limits the valid
  stride to 0.042 m at ``H = 0.17`` (h 5 mm); the full 0.2 m stride stays
  inside the joint ranges only for ``H`` from 0.20 (h 5 mm), 0.21 (2 cm),
  0.225 (4 cm), 0.24 (6 cm) to 0.245 m.
- ``h`` in ``[0.005, 0.06]`` m. Lower: a lift of 5 mm, half the 1 cm cells of
  the rough terrain; lift costs speed (ceiling 0.65 m/s at 5 mm, 0.52 at
  2 cm), so the floor must sit where the fastest trackable gaits are. Upper:
  at 6 cm the mid-swing ankle (``H - 0.05 - h`` below the hip) stays within the
  knee's -130 deg (>= 0.091 m) for ``H >= 0.201`` and within the ankle's 75 deg
  for ``H >= 0.208``; deliberately wider than useful: at 6 cm the ceiling is
  at most 0.25 m/s, and at lower hips the controller clips the lift.
- ``gamma`` in ``[-0.10, 0.40]`` rad. The lean shifts hip pitch by exactly
  ``gamma`` and changes neither knee nor ankle pitch, so it changes no joint
  rate; it is bounded by the hip-pitch range (-25..100 deg) and by balance.
  Upper: at 0.40 rad the front foot of the full stride at ``H = 0.17`` reaches
  the hip's 100 deg; the upper body (2.5 kg, centre ~0.14 m above the hip)
  moves the whole-body centre of mass ~0.03 m forward, inside the foot (toe
  0.11 m ahead of the ankle), at a static hip torque of ~1.4 N m. Lower: a
  small backward lean, so the optimizer sees upright (0) from both sides; at
  -0.10 the hip's -25 deg shortens the valid stride at ``H = 0.245`` from 0.200
  to 0.190 m.
- ``p_gain1..4`` in ``[1, 60]`` 1/s. Upper: in an idealised velocity servo (the
  joint moves at the command for the 20 ms cycle, the measured rate is the
  last command; ``kinematics_limits.pd_loop_radius``) the PD loop is stable iff
  ``d < 1`` and ``p dt < 2 (1 - d)``: ``p < 100`` at ``d = 0``, the deadbeat gain is
  ``1/dt = 50``. 60 is beyond deadbeat; the corner ``(p, d) = (60, 0.5)`` is
  deliberately wider than that idealised stability edge (``d < 0.4`` at
  ``p = 60``): the real joint (torque 10 N m, inertia) is not an ideal servo and
  the speed clip bounds any oscillation. Lower: 1 1/s is a 1 s time constant,
  as long as a 1 Hz cycle: tracking lag ``qd*/p`` of radians; deliberately wide
  (no walk there), so the search sees the edge.
- ``d_gain1..4`` in ``[0, 0.5]``. Upper: ``d < 1`` is necessary (determinant of
  the idealised loop ``-d``), and ``d = 0.5`` is the stability edge at the
  deadbeat gain ``p = 50``. The d term ``d (qd* - qd)`` vanishes when a joint
  tracks its target's rate, so the steady lag is ``qd*/p`` whatever ``d``: a
  larger ``d`` adds no feed-forward (a true feed-forward would be a new
  controller term, not a wider bound). Lower: 0, no derivative action.
- ``roll`` in ``[0, 0.20]`` rad. Trackable everywhere: hip and ankle roll
  ``-/+ roll sin(phi)`` peak at ``roll * omega <= 0.2 * 5 pi = 3.14`` rad/s, 0.51
  of the speed limit at the fastest corner. Upper: ``H sin(0.2)`` = 0.034-0.053
  m of sideways shift, up to the hip's half width 0.055 m (pelvis centre over
  the stance foot at full height); +-0.2 rad is inside hip roll and ankle roll
  (+-25 deg on the inner side). Lower: no sway.
- ``stride`` in ``[0.002, 0.04]`` m per touchdown, eq. (7). Upper: the full
  stride 0.2 m in 5 touchdowns (2.5 cycles, 1 s at 2.5 Hz); far larger
  increments are the ablation of eq. (7) (the full stride at once). Lower: a
  10 s trial at 2.5 Hz has 50 touchdowns, reaching 0.1 m at 0.002 m each:
  deliberately wide, ramps longer than the trial are in the box.
  (DEFAULT_GAIT: 0.0165, its 0.109 m in 7 touchdowns.)
- ``alpha_max`` in ``[0, 0.20]`` m. Upper: reach: +-0.1 m is inside the leg's
  0.2201 m for ``H <= 0.246`` (0.094 m at 0.265); the ceiling's best strides
  reach 0.18 m (``H = 0.23``, ``h = 0.03``, 1.3 Hz). Deliberately wider than
  trackable at high frequency: at 2.5 Hz the trackable stride is at most
  0.124 m (``H = 0.245``, ``h = 0.005``), 0.10 at ``h = 0.02`` (``H = 0.23``); the
  box lets the optimizer trade stride for frequency. Lower: 0, stepping in
  place (the start of eq. (7)).
- PD gains: ``p`` in 1/s (velocity command per radian of error), ``d``
  dimensionless (velocity command per rad/s of error rate); pairs 1-3 for hip
  pitch, knee and ankle pitch, pair 4 shared by hip roll and ankle roll.

Bound changes the analysis recommends for a future box (NOT applied: the
studies running on this box must stay valid; a new box ships with new gait
searches): ``H`` in ``[0.20, 0.245]`` (below, the ankle's range cuts the stride;
above, the reach and the straight knee cut the ceiling); ``h`` at most 0.04 m
(the ceiling at 6 cm is <= 0.25 m/s); ``p`` at most 50 1/s (the deadbeat gain:
the idealised loop is then stable over all of ``d`` in ``[0, 0.5]``), or keep 60
with ``d`` at most 0.4; keep ``omega`` at 2.5 Hz (the control-rate rule binds
before the joint-speed ceiling of small lifts); keep ``alpha_max`` at 0.2, the
couplings, ``gamma``, ``roll`` and ``stride``. A parametrisation by speed
(``alpha * f``) instead of frequency would put more of the box inside the
trackable region; that is a change of the individual, not of a bound.

The normalized action is the affine image of ``[low, high]`` on ``[-1, 1]``.
"""

from __future__ import annotations

import math

import numpy as np

from nao_walk_env.ik import NAO_LEG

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

#: Lower physical bounds, same order as :data:`PARAM_NAMES`. Each bound's derivation is in
#: the module docstring (tests/test_params.py checks it); do not change a value without
#: new gait searches.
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

#: Upper physical bounds, same order as :data:`PARAM_NAMES` (derivation: module docstring).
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


#: The parameters in metres: their bounds scale with the leg (:func:`bounds_for_leg`).
METRE_PARAMS: tuple[str, ...] = ("H", "h", "stride", "alpha_max")
#: The Nao's leg, hip-pitch axis to sole, straight (m): the length the bounds above are for.
NAO_LEG_LENGTH = NAO_LEG.length


def bounds_for_leg(length: float) -> tuple[np.ndarray, np.ndarray]:
    """The bounds for a leg of ``length`` (m, hip-pitch axis to sole, straight).

    The bounds in metres (:data:`METRE_PARAMS`) scale by ``length`` over the
    Nao's; the others are the Nao's. The Nao's leg gives :data:`PARAM_LOW` and
    :data:`PARAM_HIGH` themselves (the same arrays).
    """
    if length == NAO_LEG_LENGTH:
        return PARAM_LOW, PARAM_HIGH
    scale = np.ones(N_PARAMS)
    scale[[PARAM_INDEX[n] for n in METRE_PARAMS]] = float(length) / NAO_LEG_LENGTH
    low, high = PARAM_LOW * scale, PARAM_HIGH * scale
    low.setflags(write=False)
    high.setflags(write=False)
    return low, high


def decode(
    action: np.ndarray, low: np.ndarray = PARAM_LOW, high: np.ndarray = PARAM_HIGH
) -> np.ndarray:
    """Map a normalized action in ``[-1, 1]^17`` to physical values (float64).

    :param action: normalized CPG vector, shape ``(17,)``; not clipped here.
    :param low, high: the bounds (the Nao's by default; a robot's ``param_bounds``).
    :return: physical parameter vector in the units of :data:`PARAM_UNITS`.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (N_PARAMS,):
        raise ValueError(f"expected a parameter vector of shape ({N_PARAMS},), got {a.shape}")
    return low + (a + 1.0) * 0.5 * (high - low)


def encode(
    physical: np.ndarray, low: np.ndarray = PARAM_LOW, high: np.ndarray = PARAM_HIGH
) -> np.ndarray:
    """Map physical parameter values to the normalized action (float32).

    :param physical: physical values, shape ``(17,)``, in the units of :data:`PARAM_UNITS`.
    :param low, high: the bounds (the Nao's by default; a robot's ``param_bounds``).
    :return: normalized vector; inside ``[-1, 1]`` when the values are within bounds.
    """
    x = np.asarray(physical, dtype=np.float64)
    if x.shape != (N_PARAMS,):
        raise ValueError(f"expected a parameter vector of shape ({N_PARAMS},), got {x.shape}")
    return (2.0 * (x - low) / (high - low) - 1.0).astype(np.float32)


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
