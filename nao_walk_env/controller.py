"""The paper's walking controller: CPG -> foot trajectory -> IK -> PD, per 20 ms cycle.

Pure numpy/math glue of :mod:`cpg` (eq. 1-2), :mod:`trajectory` (eq. 3-6),
:mod:`ik`, :mod:`pd` and :mod:`stride` (eq. 7); no PyBullet here. One call of
:meth:`CPGController.step` is one agent cycle of the server: read the joint
angles and rates and the two feet's contact state, return one angular
velocity command per joint.

Joint order is :data:`nao_walk_env.joints.JOINT_NAMES` (the server's perceptor
names). An optional residual vector (:data:`RESIDUAL_NAMES`) modulates the
generator's inputs each cycle; zero residuals give the paper's controller bit
for bit.

Optional extensions beyond the paper, each off by default (then the paper's
controller, bit for bit), are set by a
:class:`~nao_walk_env.config.ControllerConfig`: ``stance_profile``
(:mod:`nao_walk_env.stance_profile`), ``heading_gain``
(:mod:`nao_walk_env.heading`), ``ankle_gain`` (:mod:`nao_walk_env.ankle`) and
the stride reflex, ``reflex`` (:mod:`nao_walk_env.stride_reflex`). The three
feedbacks read the torso's IMU, passed to :meth:`CPGController.step` as
``torso``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from nao_walk_env import cycle_kernel
from nao_walk_env.ankle import ankle_correction, torso_tilt
from nao_walk_env.config import ControllerConfig
from nao_walk_env.cpg import PhaseOscillators
from nao_walk_env.heading import (
    HeadingFeedback,
    heading_rate,
    hip_yaw_targets,
)
from nao_walk_env.joints import ANKLE_PITCH, ANKLE_ROLL, leg_angles
from nao_walk_env.joints import JOINT_NAMES as JOINT_NAMES  # re-exported
from nao_walk_env.lookahead import extrapolate
from nao_walk_env.params import PARAM_INDEX
from nao_walk_env.pd import leg_gains, pd_velocity_list
from nao_walk_env.robots import NAO, Robot
from nao_walk_env.robots import stance_pose as stance_pose  # re-exported
from nao_walk_env.stance_profile import foot_target_fn
from nao_walk_env.stride import StrideRule
from nao_walk_env.stride_reflex import StrideReflex

#: Gain holding head and arms (1/s): not evolved by the paper.
UPPER_BODY_GAIN = 20.0

#: Residual channels :meth:`CPGController.step` accepts, in physical units, in
#: this order (see :mod:`nao_walk_env.nao_walk_residual_v0` for why these).
RESIDUAL_NAMES: tuple[str, ...] = (
    "d_omega",  # rad/s, added to the oscillators' base angular velocity (eq. 1)
    "d_alpha",  # m, added to the stride of eq. (7) (the ellipse's major axis)
    "d_h",  # m, added to the foot lift at mid-swing (eq. 6)
    "d_gamma",  # rad, added to the torso's forward lean
    "d_roll",  # rad, added to the sway amplitude
    "d_x_left",  # m, left sole target forward
    "d_z_left",  # m, left sole target up
    "d_x_right",  # m, right sole target forward
    "d_z_right",  # m, right sole target up
    "d_ankle_pitch_left",  # rad, added to llj5's target
    "d_ankle_roll_left",  # rad, added to llj6's target
    "d_ankle_pitch_right",  # rad, added to rlj5's target
    "d_ankle_roll_right",  # rad, added to rlj6's target
)
N_RESIDUALS = len(RESIDUAL_NAMES)
#: Physical size of one action unit of each channel in ``NaoWalkResidual-v0`` at
#: ``residual_scale=1`` (rad/s, m, m, rad, rad, m, m, m, m, rad, rad, rad, rad).
RESIDUAL_SCALES = np.array(
    [2.0, 0.03, 0.01, 0.05, 0.03, 0.02, 0.01, 0.02, 0.01, 0.1, 0.05, 0.1, 0.05], dtype=np.float64
)
RESIDUAL_SCALES.setflags(write=False)

#: The paper's controller (every extension off).
DEFAULT_CONFIG = ControllerConfig()


class CPGController:
    """Closed-loop CPG walking controller of Uchitane & Hatanaka.

    :param params: physical parameter vector (17,), see :mod:`nao_walk_env.params`.
    :param dt: control cycle (s); the server's is 0.02.
    :param joint_low: lower joint limits (rad), order :data:`JOINT_NAMES`.
    :param joint_high: upper joint limits (rad).
    :param config: how the controller runs beyond the 17 parameters: the touch
        reset of eq. (2) and the stride rule of eq. (7) (the paper's two
        ablations) and the extensions beyond the paper, each off by default
        (:class:`~nao_walk_env.config.ControllerConfig`; the default is the
        paper's controller).
    :param min_air_s: a new contact counts only after the foot was off the
        ground at least this long (s), so contact chatter is not counted.
    :param max_speed: joint speed limit for the PD output (rad/s); None: the robot's.
    :param robot: the robot driven (:mod:`nao_walk_env.robots`; the Nao by default):
        its joints, legs and held pose; the joint vectors are in its order.

    A touchdown (a step: the event of eq. (2) and (7)) is a new contact inside
    the oscillator's touch window (:meth:`PhaseOscillators.in_touch_window`);
    new contacts elsewhere in the cycle are counted in ``other_contacts``.
    """

    def __init__(
        self,
        params: np.ndarray,
        dt: float,
        joint_low: np.ndarray,
        joint_high: np.ndarray,
        config: ControllerConfig = DEFAULT_CONFIG,
        min_air_s: float = 0.04,
        max_speed: float | None = None,
        robot: Robot = NAO,
    ) -> None:
        if not isinstance(config, ControllerConfig):
            raise TypeError(f"config must be a ControllerConfig, got {config!r}")
        self.config = config
        self.robot = robot
        self.leg = robot.leg
        self._to_robot = None if robot.canonical_legs else robot.to_robot_leg
        p = np.asarray(params, dtype=np.float64)
        self.params = p
        g = PARAM_INDEX
        self.dt = float(dt)
        self.H = float(p[g["H"]])
        self.h = float(p[g["h"]])
        self.gamma = float(p[g["gamma"]])
        self.roll = float(p[g["roll"]])
        self.touch_feedback = config.touch_feedback
        self.max_speed = float(robot.max_joint_speed if max_speed is None else max_speed)
        self.joint_low = np.asarray(joint_low, dtype=np.float64)
        self.joint_high = np.asarray(joint_high, dtype=np.float64)
        self.cpg = PhaseOscillators(p[g["omega"]], p[g["K12"]], p[g["K23"]])
        self.stride = StrideRule(p[g["stride"]], p[g["alpha_max"]], enabled=config.stride_update)
        leg_p, leg_d = leg_gains(p[g["p_gain1"] : g["d_gain4"] + 1])
        order = list(robot.leg_order)  # the gains follow the joints, without their signs
        leg_p, leg_d = leg_p[order], leg_d[order]
        held = robot.n_held
        self.p_gain = np.concatenate([np.full(held, UPPER_BODY_GAIN), leg_p, leg_p])
        self.d_gain = np.concatenate([np.zeros(held), leg_d, leg_d])
        # the per-cycle arithmetic runs on Python floats (pd_velocity_list)
        self._p_list, self._d_list = self.p_gain.tolist(), self.d_gain.tolist()
        low, high = self.joint_low.tolist(), self.joint_high.tolist()
        self._leg_low, self._leg_high = low[robot.legs], high[robot.legs]
        # the held joints' targets are a constant pose: clipped once
        pose, lows, highs = list(robot.held_pose), low[robot.held], high[robot.held]
        self._upper_targets = [
            min(max(v, lo), hi) for v, lo, hi in zip(pose, lows, highs, strict=True)
        ]
        self.min_air_cycles = max(1, int(round(min_air_s / self.dt)))
        self.foot_target = foot_target_fn(config.stance_profile)
        gain = config.heading_gain
        self.heading = HeadingFeedback(gain, self.dt) if gain > 0.0 else None
        self.ankle_gain = config.ankle_gain
        self.lookahead = config.target_lookahead
        self.reflex = StrideReflex(config.reflex, self.dt) if config.reflex.on else None
        #: whether :meth:`step` needs the torso IMU (``torso``)
        self.uses_torso = (
            self.heading is not None or self.ankle_gain > 0.0 or self.reflex is not None
        )
        self.tilt = (0.0, 0.0)  # (roll, pitch) of the torso, rad, when ankle_gain > 0
        # compiled (the same bits): the targets of eq. (3)'s cosine profile
        # without the torso feedbacks, and every controller's PD
        kernel = cycle_kernel.KERNEL if cycle_kernel.fits(robot) else None
        self._targets_c = (
            kernel.targets
            if kernel is not None and config.stance_profile == "cosine" and not self.uses_torso
            else None
        )
        self._pd = pd_velocity_list if kernel is None else kernel.pd
        # the constants the kernel reads every cycle, unboxed once (the same bits)
        if kernel is None:
            self._gains = (self._p_list, self._d_list)
        else:
            self._gains = (cycle_kernel.packed(self._p_list), cycle_kernel.packed(self._d_list))
            self._leg_low_c = cycle_kernel.packed(self._leg_low)
            self._leg_high_c = cycle_kernel.packed(self._leg_high)
        self.reset()

    def reset(self) -> None:
        """Start of a trial: left leg at the start of support, right at the start of swing."""
        self.cpg.reset((0.0, 0.0, math.pi))
        self.stride.reset()
        self.air_cycles = [0, 0]  # both soles are down at the start
        self.touchdowns = [0, 0]
        self.touchdown_order: list[str] = []  # "L"/"R" in the order the feet landed
        self.other_contacts = [0, 0]
        self.q_target_prev: list[float] | None = None  # the targets the PD last got
        self._raw_prev: list[float] | None = None  # the last targets before the lookahead
        if self.heading is not None:
            self.heading.reset()
        if self.reflex is not None:
            self.reflex.reset()
        self.tilt = (0.0, 0.0)

    def _feedback(self, left: list[float], right: list[float], gamma: float) -> None:
        """Add the heading and ankle feedbacks (extensions) to the legs' targets, in place."""
        _, phi_l, phi_r = self.cpg.phi
        if self.heading is not None:
            yl, yr = hip_yaw_targets(self.heading.command, phi_l, phi_r)
            coupling = self.robot.yaw_pitch_coupling  # the Nao's 45 degree yaw axis pitches
            left[0] += yl
            left[2] += coupling * yl
            right[0] += yr
            right[2] += coupling * yr
        if self.ankle_gain > 0.0:
            roll, pitch = self.tilt
            for leg, phi in ((left, phi_l), (right, phi_r)):
                dp, dr = ankle_correction(roll, pitch, gamma, self.ankle_gain, phi)
                leg[ANKLE_PITCH] += dp
                leg[ANKLE_ROLL] += dr

    def targets(self, residual: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
        """Joint angle targets (rad) for the current phases and stride.

        :param residual: optional (:data:`N_RESIDUALS`,) offsets in physical
            units, order :data:`RESIDUAL_NAMES`; all zeros give the same bits as None.
        """
        return np.array(self.target_list(_as_list(residual)))

    def target_list(self, residual: list[float] | None = None) -> list[float]:
        """:meth:`targets` as a list of floats (the per-cycle path)."""
        if self._targets_c is not None:
            return self._targets_c(
                self.cpg.phi,
                self.stride.alpha,
                self.H,
                self.h,
                self.gamma,
                self.roll,
                residual,
                self._upper_targets,
                self._leg_low_c,
                self._leg_high_c,
            )
        phi_roll, phi_l, phi_r = self.cpg.phi
        if residual is None:
            sway = self.roll * math.sin(phi_roll)
            alpha = self.stride.alpha
            xl, zl = self.foot_target(phi_l, alpha, self.H, self.h)
            xr, zr = self.foot_target(phi_r, alpha, self.H, self.h)
            gamma = self.gamma
            left = leg_angles(xl, zl, sway, gamma, self.leg)
            right = leg_angles(xr, zr, sway, gamma, self.leg)
        else:
            # x + 0.0 == x and max(0, x) == x for x >= 0: zero residuals change no bit
            (_, d_alpha, d_h, d_gamma, d_roll, dxl, dzl, dxr, dzr, apl, arl, apr, arr) = residual
            sway = (self.roll + d_roll) * math.sin(phi_roll)
            alpha = max(0.0, self.stride.alpha + d_alpha)
            h = max(0.0, self.h + d_h)
            gamma = self.gamma + d_gamma
            xl, zl = self.foot_target(phi_l, alpha, self.H, h)
            xr, zr = self.foot_target(phi_r, alpha, self.H, h)
            left = leg_angles(xl + dxl, zl + dzl, sway, gamma, self.leg)
            right = leg_angles(xr + dxr, zr + dzr, sway, gamma, self.leg)
            left[ANKLE_PITCH] += apl
            left[ANKLE_ROLL] += arl
            right[ANKLE_PITCH] += apr
            right[ANKLE_ROLL] += arr
        if self.uses_torso:
            self._feedback(left, right, gamma)
        if self._to_robot is not None:  # the canonical leg onto the robot's joints
            left, right = self._to_robot(left), self._to_robot(right)
        # clipped to the joint limits as np.minimum(np.maximum(v, lo), hi) would
        # (the same bits; conditional expressions cost a third of min/max calls)
        return self._upper_targets + [
            lo if v < lo else (hi if v > hi else v)
            for v, lo, hi in zip(left + right, self._leg_low, self._leg_high, strict=True)
        ]

    def detect_contacts(self, contact: tuple[bool, bool]) -> tuple[bool, bool]:
        """Per foot: no contact (for at least ``min_air_s``) to contact."""
        out = [False, False]
        for i in (0, 1):
            if contact[i]:
                out[i] = self.air_cycles[i] >= self.min_air_cycles
                self.air_cycles[i] = 0
            else:
                self.air_cycles[i] += 1
        return out[0], out[1]

    def step(
        self,
        q: Sequence[float] | np.ndarray,
        qd: Sequence[float] | np.ndarray,
        contact: tuple[bool, bool],
        residual: Sequence[float] | np.ndarray | None = None,
        torso: tuple[tuple, tuple, tuple] | None = None,
    ) -> np.ndarray:
        """One control cycle: sensors in, joint velocity commands (rad/s) out.

        :param q: joint angles (rad), order :data:`JOINT_NAMES`.
        :param qd: joint angular velocities (rad/s).
        :param contact: whether the left / right sole touches the ground.
        :param residual: optional (:data:`N_RESIDUALS`,) modulation of this
            cycle in physical units (order :data:`RESIDUAL_NAMES`): ``d_omega``
            speeds up the oscillators for this cycle, the others offset the
            targets. None or all zeros: the paper's controller, bit for bit.
        :param torso: the torso IMU now, ``(x axis, z axis, gyro)``: the torso's
            axes in the world (unit vectors) and the gyro, the torso-frame mean
            angular velocity over the last cycle (rad/s,
            :func:`nao_walk_env.heading.rotation_rate`). Needed when
            :attr:`uses_torso` (heading or ankle feedback), ignored otherwise.
        """
        return np.array(
            self.step_list(_as_list(q), _as_list(qd), contact, _as_list(residual), torso)
        )

    def step_list(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        contact: tuple[bool, bool],
        residual: list[float] | None = None,
        torso: tuple[tuple, tuple, tuple] | None = None,
    ) -> list[float]:
        """:meth:`step` on floats, the commands as a list (the per-cycle path of the trial)."""
        q_target, prev = self._next_targets(q, qd, contact, residual, torso)
        p_gain, d_gain = self._gains
        return self._pd(q_target, prev, q, qd, p_gain, d_gain, self.dt, self.max_speed)

    def step_targets(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        contact: tuple[bool, bool],
        residual: list[float] | None = None,
        torso: tuple[tuple, tuple, tuple] | None = None,
    ) -> tuple[list[float], list[float]]:
        """One control cycle for a motor that runs the PD itself: the targets, not the commands.

        The arguments are :meth:`step_list`'s. For motors that take a PD command
        (the league server's ``(q, dq, kp, kd, tau)``; ``motor="pd"`` of
        :class:`~nao_walk_env.sim.league_sim.LeagueSim`), which close the loop
        at every physics step with this controller's gains
        (:func:`nao_walk_env.pd.motor_pd_gains`).

        :return: ``(q_target, qd_target)``: the joint angle targets (rad) and
            their rate (rad/s; the change since the last cycle's over ``dt``, 0
            in the first cycle), the ``dq*/dt`` of :func:`nao_walk_env.pd.pd_velocity`.
        """
        q_target, prev = self._next_targets(q, qd, contact, residual, torso)
        if prev is None:
            return q_target, [0.0] * len(q_target)
        dt = self.dt
        return q_target, [(t - t0) / dt for t, t0 in zip(q_target, prev, strict=True)]

    def _next_targets(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        contact: tuple[bool, bool],
        residual: list[float] | None,
        torso: tuple[tuple, tuple, tuple] | None,
    ) -> tuple[list[float], list[float] | None]:
        """Advance the generator one cycle; this cycle's targets and the last cycle's.

        With ``target_lookahead`` L > 0 the targets are extrapolated L cycles
        ahead along their last change, ``q* + L (q* - q*_prev)``, for commands
        that act late (:mod:`nao_walk_env.lookahead`).
        """
        if self.uses_torso:
            if torso is None:
                raise ValueError("heading/ankle/reflex feedback needs the torso IMU (torso=...)")
            ax, az, gyro = torso
            self.tilt = roll, pitch = torso_tilt(ax, az)
            if self.heading is not None:
                self.heading.update(heading_rate(gyro, roll, pitch))
            # the reflex acts before this cycle's touchdowns, which then count up
            # to the capped alpha_max
            if self.reflex is not None and self.reflex.update(gyro[2]):
                self.stride.cap(self.reflex.stride)
        new_contact = self.detect_contacts(contact)
        if residual is None:
            self.cpg.step(self.dt)  # eq. (1)
        else:
            # omega + d_omega, kept >= 0; with d_omega = 0 the same bits as above
            d_omega = max(residual[0], -self.cpg.omega)
            self.cpg.step(self.dt, omega_offset=d_omega)
        if new_contact[0] or new_contact[1]:
            for leg in (0, 1):
                if not new_contact[leg]:
                    continue
                if self.cpg.in_touch_window(leg):
                    # a landing: the touchdown of eq. (2) and (7)
                    self.touchdowns[leg] += 1
                    self.touchdown_order.append("LR"[leg])
                    self.stride.touchdown()
                    reflex = self.reflex
                    if (
                        reflex is not None
                        and reflex.landing_window is not None
                        and reflex.landing(self.cpg.touch_offset(leg))
                    ):
                        self.stride.cap(reflex.stride)  # the landing-phase trigger
                    if self.touch_feedback:
                        self.cpg.touch(leg)
                else:
                    self.other_contacts[leg] += 1  # a scuff in swing or a bounce in support
        q_target = self.target_list(residual)
        if self.lookahead:
            raw_prev, self._raw_prev = self._raw_prev, q_target
            q_target = extrapolate(q_target, raw_prev, self.lookahead)
        prev, self.q_target_prev = self.q_target_prev, q_target
        return q_target, prev


def _as_list(residual: Sequence[float] | np.ndarray | None) -> list[float] | None:
    """A residual vector as a list of floats (None stays None)."""
    if residual is None or type(residual) is list:
        return residual
    return np.asarray(residual, dtype=np.float64).tolist()
