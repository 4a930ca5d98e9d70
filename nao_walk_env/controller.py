"""The paper's walking controller: CPG -> foot trajectory -> IK -> PD, per 20 ms cycle.

Pure numpy/math glue of :mod:`cpg` (eq. 1-2), :mod:`trajectory` (eq. 3-6),
:mod:`ik`, :mod:`pd` and :mod:`stride` (eq. 7); no PyBullet here. One call of
:meth:`CPGController.step` is one agent cycle of the server: read the joint
angles and rates and the two feet's contact state, return one angular
velocity command per joint.

Joint order is :data:`JOINT_NAMES` (the server's perceptor names).
"""

from __future__ import annotations

import math

import numpy as np

from nao_walk_env.cpg import PhaseOscillators
from nao_walk_env.ik import ANKLE_TO_SOLE, leg_ik
from nao_walk_env.params import PARAM_INDEX
from nao_walk_env.pd import MAX_JOINT_SPEED, leg_gains, pd_velocity
from nao_walk_env.stride import StrideRule
from nao_walk_env.trajectory import foot_target

#: The 22 hinge joints, named as SimSpark's perceptors.
JOINT_NAMES: tuple[str, ...] = (
    "hj1", "hj2",
    "laj1", "laj2", "laj3", "laj4",
    "raj1", "raj2", "raj3", "raj4",
    "llj1", "llj2", "llj3", "llj4", "llj5", "llj6",
    "rlj1", "rlj2", "rlj3", "rlj4", "rlj5", "rlj6",
)  # fmt: skip
LEFT_LEG = slice(10, 16)
RIGHT_LEG = slice(16, 22)
UPPER_BODY = slice(0, 10)

#: Pose held by head and arms during the walk (rad): arms down beside the body,
#: slightly abducted and bent so they clear the thighs.
UPPER_BODY_POSE = np.array(
    [0.0, 0.0, -1.4, 0.15, 0.0, -0.3, -1.4, -0.15, 0.0, 0.3], dtype=np.float64
)
#: Gain holding head and arms (1/s): not evolved by the paper.
UPPER_BODY_GAIN = 20.0


def stance_pose(hip_height: float, lean: float = 0.0) -> np.ndarray:
    """All 22 joint angles (rad) of a standing pose with the soles flat under the hips.

    :param hip_height: hip-pitch axis above the ground (m).
    :param lean: forward lean of the torso (rad).
    """
    q = np.zeros(len(JOINT_NAMES))
    q[UPPER_BODY] = UPPER_BODY_POSE
    leg = _leg_angles(0.0, -hip_height, 0.0, lean)
    q[LEFT_LEG] = leg
    q[RIGHT_LEG] = leg
    return q


def _leg_angles(x: float, z: float, sway: float, lean: float) -> list[float]:
    """One leg's 6 joint targets (lj1..lj6, rad) for a sole target in the ground frame."""
    # the curve lives in a ground-aligned hip frame; the torso leans forward by
    # `lean`, so rotate the ankle target into the torso frame
    za = z + ANKLE_TO_SOLE
    c, s = math.cos(lean), math.sin(lean)
    xt, zt = c * x - s * za, s * x + c * za
    (hip_roll, hip_pitch, knee, ankle_pitch, _), _ = leg_ik(xt, 0.0, zt, foot_pitch=lean)
    # the roll oscillator sways both legs; the ankles undo it to keep the soles flat
    hip_roll -= sway
    return [0.0, hip_roll, hip_pitch, knee, ankle_pitch, -hip_roll]


class CPGController:
    """Closed-loop CPG walking controller of Uchitane & Hatanaka.

    :param params: physical parameter vector (17,), see :mod:`nao_walk_env.params`.
    :param dt: control cycle (s); the server's is 0.02.
    :param joint_low: lower joint limits (rad), order :data:`JOINT_NAMES`.
    :param joint_high: upper joint limits (rad).
    :param touch_feedback: apply the touch phase reset of eq. (2).
    :param stride_update: apply the stride update rule of eq. (7).
    :param min_air_s: a new contact counts only after the foot was off the
        ground at least this long (s), so contact chatter is not counted.

    A touchdown (a step: the event of eq. (2) and (7)) is a new contact inside
    the oscillator's touch window (:meth:`PhaseOscillators.in_touch_window`);
    new contacts elsewhere in the cycle are counted in ``other_contacts``.
    :param max_speed: joint speed limit for the PD output (rad/s).
    """

    def __init__(
        self,
        params: np.ndarray,
        dt: float,
        joint_low: np.ndarray,
        joint_high: np.ndarray,
        touch_feedback: bool = True,
        stride_update: bool = True,
        min_air_s: float = 0.04,
        max_speed: float = MAX_JOINT_SPEED,
    ) -> None:
        p = np.asarray(params, dtype=np.float64)
        self.params = p
        g = PARAM_INDEX
        self.dt = float(dt)
        self.H = float(p[g["H"]])
        self.h = float(p[g["h"]])
        self.gamma = float(p[g["gamma"]])
        self.roll = float(p[g["roll"]])
        self.touch_feedback = bool(touch_feedback)
        self.max_speed = float(max_speed)
        self.joint_low = np.asarray(joint_low, dtype=np.float64)
        self.joint_high = np.asarray(joint_high, dtype=np.float64)
        self.cpg = PhaseOscillators(p[g["omega"]], p[g["K12"]], p[g["K23"]])
        self.stride = StrideRule(p[g["stride"]], p[g["alpha_max"]], enabled=stride_update)
        leg_p, leg_d = leg_gains(p[g["p_gain1"] : g["d_gain4"] + 1])
        self.p_gain = np.concatenate([np.full(10, UPPER_BODY_GAIN), leg_p, leg_p])
        self.d_gain = np.concatenate([np.zeros(10), leg_d, leg_d])
        self.min_air_cycles = max(1, int(round(min_air_s / self.dt)))
        self.reset()

    def reset(self) -> None:
        """Start of a trial: left leg at the start of support, right at the start of swing."""
        self.cpg.reset((0.0, 0.0, math.pi))
        self.stride.reset()
        self.air_cycles = [0, 0]  # both soles are down at the start
        self.touchdowns = [0, 0]
        self.touchdown_order: list[str] = []  # "L"/"R" in the order the feet landed
        self.other_contacts = [0, 0]
        self.q_target_prev: np.ndarray | None = None

    def targets(self) -> np.ndarray:
        """Joint angle targets (rad) for the current phases and stride."""
        phi_roll, phi_l, phi_r = self.cpg.phi
        sway = self.roll * math.sin(phi_roll)
        alpha = self.stride.alpha
        q = np.empty(len(JOINT_NAMES))
        q[UPPER_BODY] = UPPER_BODY_POSE
        xl, zl = foot_target(phi_l, alpha, self.H, self.h)
        xr, zr = foot_target(phi_r, alpha, self.H, self.h)
        q[LEFT_LEG] = _leg_angles(xl, zl, sway, self.gamma)
        q[RIGHT_LEG] = _leg_angles(xr, zr, sway, self.gamma)
        return np.minimum(np.maximum(q, self.joint_low), self.joint_high)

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

    def step(self, q: np.ndarray, qd: np.ndarray, contact: tuple[bool, bool]) -> np.ndarray:
        """One control cycle: sensors in, joint velocity commands (rad/s) out.

        :param q: joint angles (rad), order :data:`JOINT_NAMES`.
        :param qd: joint angular velocities (rad/s).
        :param contact: whether the left / right sole touches the ground.
        """
        new_contact = self.detect_contacts(contact)
        self.cpg.step(self.dt)  # eq. (1)
        for leg in (0, 1):
            if not new_contact[leg]:
                continue
            if self.cpg.in_touch_window(leg):
                # a landing: the touchdown of eq. (2) and (7)
                self.touchdowns[leg] += 1
                self.touchdown_order.append("LR"[leg])
                self.stride.touchdown()
                if self.touch_feedback:
                    self.cpg.touch(leg)
            else:
                self.other_contacts[leg] += 1  # a scuff in swing or a bounce in support
        q_target = self.targets()
        if self.q_target_prev is None:
            qd_target = np.zeros_like(q_target)
        else:
            qd_target = (q_target - self.q_target_prev) / self.dt
        self.q_target_prev = q_target
        return pd_velocity(q_target, q, qd_target, qd, self.p_gain, self.d_gain, self.max_speed)
