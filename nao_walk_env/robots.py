"""The robots the controller walks: one description each, no engine here.

A :class:`Robot` is what the paper's controller and the trial need to know of a
humanoid: its joints (named as the server's perceptors, in the order of every
joint vector), which of them form the two legs and in which order and sign,
the leg's link lengths for the IK (:class:`~nao_walk_env.ik.LegGeometry`), the
pose the other joints hold, the stance the trial starts from, the feet, the 17
parameters' bounds and the fall rule's height. The controller
(:class:`~nao_walk_env.controller.CPGController`) reads it and has no branch on
which robot it drives.

The controller computes a leg in one *canonical* order and sign convention, the
Nao's (:mod:`nao_walk_env.ik`): ``(hip yaw, hip roll, hip pitch, knee, ankle
pitch, ankle roll)``; positive hip pitch swings the leg forward, the knee bends
negative, positive ankle pitch lifts the toes, positive roll moves the leg to
+y. :attr:`Robot.leg_order` and :attr:`Robot.leg_sign` map that onto a robot's
own joints: the identity for the Nao (its trials stay bit for bit what they
were, ``tests/test_robots.py``).

Robots:

- :data:`NAO`: the RoboCup 3D (SimSpark) Nao, ``docs/reference/simspark_nao.md``;
  on every engine.
- :data:`T1`: the Booster T1 of the league's MuJoCo server ``rcssservermj``
  (package ``rcsssmj`` 0.2.1, its ``resources/robots/T1/robot.xml``: 23 hinges,
  31.6 kg); on ``engine="mujoco"`` only (its model is MJCF), from the installed
  package (``pip install 'nao-walk[league]'``), and through the server itself
  (:mod:`nao_walk_env.sim.league_server`).

Bounds in metres (``H``, ``h``, ``stride``, ``alpha_max``) scale with the leg's
length (hip-pitch axis to sole, straight): the T1's are the Nao's times
0.5583 / 0.2701 = 2.067; the others (frequency, couplings, lean, gains, sway)
are the Nao's (:func:`nao_walk_env.params.bounds_for_leg`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nao_walk_env.ik import NAO_LEG, LegGeometry
from nao_walk_env.joints import JOINT_NAMES, UPPER_BODY_POSE, leg_angles
from nao_walk_env.params import bounds_for_leg

#: The canonical leg joints, the order the controller computes a leg in.
CANONICAL_LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")


@dataclass(frozen=True)
class Robot:
    """One humanoid as the controller, the trial and the bindings see it.

    :param name: the ``robot=`` keyword's value.
    :param joint_names: every hinge, named as the server's perceptors; the order
        of every joint vector (commands, sensors, observations).
    :param model_joints: the same joints' names in the model file.
    :param n_held: the joints before the legs (head, arms, waist): they hold
        :attr:`held_pose`; the legs follow, left then right, 6 joints each.
    :param held_pose: the angles (rad) the held joints keep during a walk.
    :param leg_order: per leg joint of the robot, the canonical joint it is
        (index into :data:`CANONICAL_LEG`).
    :param leg_sign: per canonical joint, the sign of the robot's joint (+1: the Nao's).
    :param leg: the leg's link lengths for the IK.
    :param start_hip_height: hip-pitch axis above the ground at the start (m).
    :param torso_above_hip: the torso body's origin above the hip-pitch axis (m).
    :param feet: the foot bodies (left, right) in the model.
    :param yaw_pitch_coupling: hip pitch per rad of hip yaw the heading feedback
        adds (the Nao's hip yaw-pitch axis is tilted 45 degrees; 0 for a pure yaw).
    :param max_joint_speed: the PD output's speed limit (rad/s).
    :param torque_limit: the motors' default torque limit (N m, every joint);
        None: each joint's own range in the model.
    :param fall_height: the fall rule's default torso height (m).
    :param foot_force_high: the observations' bound on a foot's normal force (N).
    :param engines: the engines that have this robot's model.
    :param model: the model's source: a shipped stem, or ``"rcsssmj:<robot>"``.
    :param effectors: the league server's effector names of the joints (its commands).
    :param place_height: the torso's height when the league server places the robot
        upright with its joints at zero (m).
    :param motor_kv: the velocity servo's gain per joint through the league server's
        PD (N m s/rad, :mod:`nao_walk_env.sim.league_sim`).
    """

    name: str
    joint_names: tuple[str, ...]
    model_joints: tuple[str, ...]
    n_held: int
    held_pose: tuple[float, ...]
    leg_order: tuple[int, ...]
    leg_sign: tuple[float, ...]
    leg: LegGeometry
    start_hip_height: float
    torso_above_hip: float
    feet: tuple[str, str]
    yaw_pitch_coupling: float
    max_joint_speed: float
    torque_limit: float | None
    fall_height: float
    foot_force_high: float
    engines: tuple[str, ...]
    model: str
    effectors: tuple[str, ...] = ()
    place_height: float | None = None
    motor_kv: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if len(self.model_joints) != n or self.n_held + 12 != n:
            raise ValueError(f"{self.name}: {n} joints must be {self.n_held} held + 2 legs of 6")
        if len(self.held_pose) != self.n_held or sorted(self.leg_order) != list(range(6)):
            raise ValueError(f"{self.name}: bad held pose or leg order")

    @property
    def n_joints(self) -> int:
        """How many hinges."""
        return len(self.joint_names)

    @property
    def held(self) -> slice:
        """The held joints (head, arms, waist) in every joint vector."""
        return slice(0, self.n_held)

    @property
    def legs(self) -> slice:
        """Both legs, left then right."""
        return slice(self.n_held, self.n_held + 12)

    @property
    def left_leg(self) -> slice:
        return slice(self.n_held, self.n_held + 6)

    @property
    def right_leg(self) -> slice:
        return slice(self.n_held + 6, self.n_held + 12)

    @property
    def canonical_legs(self) -> bool:
        """Whether the legs are in the canonical order and signs (no mapping to apply)."""
        return self.leg_order == tuple(range(6)) and all(s == 1.0 for s in self.leg_sign)

    @property
    def param_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The 17 parameters' lower and upper bounds (physical units) for this leg."""
        return bounds_for_leg(self.leg.length)

    def to_robot_leg(self, canonical: list[float]) -> list[float]:
        """One leg's 6 canonical values in the robot's joint order and signs."""
        sign = self.leg_sign
        return [sign[c] * canonical[c] for c in self.leg_order]

    def stance_pose(self, hip_height: float, lean: float = 0.0) -> np.ndarray:
        """Every joint angle (rad) of a standing pose, soles flat under the hips.

        :param hip_height: hip-pitch axis above the ground (m).
        :param lean: forward lean of the torso (rad).
        """
        q = np.zeros(self.n_joints)
        q[self.held] = self.held_pose
        leg = leg_angles(0.0, -hip_height, 0.0, lean, self.leg)
        if not self.canonical_legs:
            leg = self.to_robot_leg(leg)
        q[self.left_leg] = leg
        q[self.right_leg] = leg
        return q


#: The RoboCup 3D (SimSpark) Nao.
NAO = Robot(
    name="nao",
    joint_names=JOINT_NAMES,
    model_joints=JOINT_NAMES,
    n_held=10,
    held_pose=tuple(UPPER_BODY_POSE.tolist()),
    leg_order=(0, 1, 2, 3, 4, 5),
    leg_sign=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    leg=NAO_LEG,
    start_hip_height=0.25,
    torso_above_hip=0.115,
    feet=("l_foot", "r_foot"),
    yaw_pitch_coupling=math.sqrt(0.5),
    max_joint_speed=6.1395,
    torque_limit=10.0,
    fall_height=0.2,
    foot_force_high=500.0,
    engines=("pybullet", "mujoco", "ode"),
    model="nao",
)

#: T1 leg, read off rcsssmj 0.2.1's robot.xml: hip pitch -> roll 0.020 m down, roll ->
#: yaw 0.081854, yaw -> knee (-0.014, -0.134); knee -> ankle pitch 0.28; ankle pitch ->
#: roll 0.012, roll -> sole 0.030 (the foot box's half height 0.015 under its centre 0.015).
T1_LEG = LegGeometry((-0.014, -(0.020 + 0.081854 + 0.134)), 0.28, 0.012 + 0.030)

_T1_JOINTS = (
    "hj1", "hj2",
    "laj1", "laj2", "laj3", "laj4",
    "raj1", "raj2", "raj3", "raj4",
    "tj1",
    "llj1", "llj2", "llj3", "llj4", "llj5", "llj6",
    "rlj1", "rlj2", "rlj3", "rlj4", "rlj5", "rlj6",
)  # fmt: skip
_T1_MODEL_JOINTS = (
    "AAHead_yaw", "Head_pitch",
    "Left_Shoulder_Pitch", "Left_Shoulder_Roll", "Left_Elbow_Pitch", "Left_Elbow_Yaw",
    "Right_Shoulder_Pitch", "Right_Shoulder_Roll", "Right_Elbow_Pitch", "Right_Elbow_Yaw",
    "Waist",
    "Left_Hip_Pitch", "Left_Hip_Roll", "Left_Hip_Yaw",
    "Left_Knee_Pitch", "Left_Ankle_Pitch", "Left_Ankle_Roll",
    "Right_Hip_Pitch", "Right_Hip_Roll", "Right_Hip_Yaw",
    "Right_Knee_Pitch", "Right_Ankle_Pitch", "Right_Ankle_Roll",
)  # fmt: skip

#: The Booster T1 of rcssservermj (the league's robot from 2026).
T1 = Robot(
    name="t1",
    joint_names=_T1_JOINTS,
    model_joints=_T1_MODEL_JOINTS,
    n_held=11,
    # arms down and a little out (shoulder roll), clear of the thighs; head and waist straight
    held_pose=(0.0, 0.0, 0.0, -1.25, 0.0, 0.0, 0.0, 1.25, 0.0, 0.0, 0.0),
    # the T1's leg chain is pitch, roll, yaw, knee, ankle pitch, ankle roll
    leg_order=(2, 1, 0, 3, 4, 5),
    # its pitch axes are +y: positive hip pitch swings the leg back, the knee bends
    # positive, positive ankle pitch lowers the toes (the Nao's opposite)
    leg_sign=(1.0, 1.0, -1.0, -1.0, -1.0, 1.0),
    leg=T1_LEG,
    # the Nao's start at the same share of the straight leg (0.25 of 0.2701 m)
    start_hip_height=round(0.25 / NAO_LEG.length * T1_LEG.length, 4),
    torso_above_hip=0.1155,
    feet=("left_foot_link", "right_foot_link"),
    yaw_pitch_coupling=0.0,
    # no speed limit in the server's model; ours, the order of the T1's leg motors
    max_joint_speed=12.0,
    torque_limit=None,
    # the Nao's 0.2 m at the same share of the leg
    fall_height=round(0.2 / NAO_LEG.length * T1_LEG.length, 3),
    # the Nao's 500 N at the same weight ratio (31.6 kg against 4.6 kg), rounded up
    foot_force_high=3500.0,
    engines=("mujoco", "rcssservermj"),
    model="rcsssmj:T1",
    effectors=(
        "he1", "he2", "lae1", "lae2", "lae3", "lae4", "rae1", "rae2", "rae3", "rae4", "te1",
        "lle1", "lle2", "lle3", "lle4", "lle5", "lle6",
        "rle1", "rle2", "rle3", "rle4", "rle5", "rle6",
    ),  # fmt: skip
    # robot.xml's torso height, where the server places a player
    place_height=0.6735,
    # 2 for head, arms and waist, 10 for the legs: the server steps the actuators
    # explicitly (Euler), so a stiff servo on a light joint oscillates; legs at 15
    # chatter (joint rates of 3 rad/s at rest), at 6 the stance sags and falls, 10 holds
    # it (python benchmarks/league_motor_gain.py)
    motor_kv=(2.0,) * 11 + (10.0,) * 12,
)

#: K1 leg, read off rcsssmj 0.2.1's robot.xml: hip pitch -> roll 0.026 m down, roll ->
#: yaw (0.012, -0.0485), yaw -> knee (-0.014, -0.117); knee -> ankle 0.24519; ankle ->
#: sole 0.038 (the foot box's half height 0.018 under its centre 0.020).
K1_LEG = LegGeometry((0.012 - 0.014, -(0.026 + 0.0485 + 0.117)), 0.24519, 0.020 + 0.018)

#: The Booster K1 of rcssservermj (22 hinges, 19.7 kg): the seam's second league robot.
K1 = Robot(
    name="k1",
    joint_names=JOINT_NAMES,  # the Nao's perceptor names: head, arms, legs, no waist
    model_joints=(
        "AAHead_yaw", "Head_pitch",
        "ALeft_Shoulder_Pitch", "Left_Shoulder_Roll", "Left_Elbow_Pitch", "Left_Elbow_Yaw",
        "ARight_Shoulder_Pitch", "Right_Shoulder_Roll", "Right_Elbow_Pitch", "Right_Elbow_Yaw",
        "Left_Hip_Pitch", "Left_Hip_Roll", "Left_Hip_Yaw",
        "Left_Knee_Pitch", "Left_Ankle_Pitch", "Left_Ankle_Roll",
        "Right_Hip_Pitch", "Right_Hip_Roll", "Right_Hip_Yaw",
        "Right_Knee_Pitch", "Right_Ankle_Pitch", "Right_Ankle_Roll",
    ),  # fmt: skip
    n_held=10,
    held_pose=(0.0, 0.0, 0.0, -1.25, 0.0, 0.0, 0.0, 1.25, 0.0, 0.0),
    leg_order=(2, 1, 0, 3, 4, 5),  # pitch, roll, yaw, knee, ankle pitch, ankle roll: the T1's
    leg_sign=(1.0, 1.0, -1.0, -1.0, -1.0, 1.0),
    leg=K1_LEG,
    start_hip_height=round(0.25 / NAO_LEG.length * K1_LEG.length, 4),
    torso_above_hip=0.077,
    feet=("left_foot_link", "right_foot_link"),
    yaw_pitch_coupling=0.0,
    max_joint_speed=12.0,
    torque_limit=None,
    fall_height=round(0.2 / NAO_LEG.length * K1_LEG.length, 3),
    foot_force_high=2500.0,  # the Nao's 500 N at the weight ratio 19.7 / 4.6, rounded up
    engines=("mujoco", "rcssservermj"),
    model="rcsssmj:K1",
    effectors=(
        "he1", "he2", "lae1", "lae2", "lae3", "lae4", "rae1", "rae2", "rae3", "rae4",
        "lle1", "lle2", "lle3", "lle4", "lle5", "lle6",
        "rle1", "rle2", "rle3", "rle4", "rle5", "rle6",
    ),  # fmt: skip
    # robot.xml puts the torso 1.0 m up (a drop); placed here on its soles, zero pose
    place_height=round(0.077 + K1_LEG.length, 4),
    # its lighter arms chatter at 1 N m s/rad already (elbow rates of 20 rad/s at rest): 0.5
    motor_kv=(0.5,) * 10 + (10.0,) * 12,
)

#: The robots by their ``robot=`` name.
ROBOTS: dict[str, Robot] = {r.name: r for r in (NAO, T1, K1)}


def get_robot(name: str | Robot) -> Robot:
    """The robot of ``name`` (a :class:`Robot` passes through); ``ValueError`` naming the known."""
    if isinstance(name, Robot):
        return name
    if not isinstance(name, str) or name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}: expected one of {tuple(ROBOTS)}")
    return ROBOTS[name]


def stance_pose(hip_height: float, lean: float = 0.0, robot: Robot = NAO) -> np.ndarray:
    """Every joint angle (rad) of ``robot``'s standing pose (:meth:`Robot.stance_pose`)."""
    return robot.stance_pose(hip_height, lean)
