"""The league's robots in-process: rcssservermj's T1 on this project's MuJoCo binding.

:class:`LeagueSim` is :class:`~nao_walk_env.sim.mujoco_sim.MuJoCoSim` (floors,
pushes, masses, restore, frames) with the robot and the physics of the RoboCup
3D league's MuJoCo server ``rcssservermj`` (package ``rcsssmj`` 0.2.1, which
pins ``mujoco==3.5.0``; ``pip install 'nao-walk[league]'``):

- the robot is the installed package's own ``resources/robots/<name>/robot.xml``,
  attached to the world as the server attaches it (``MjSpec`` frame
  ``attach_body`` of its ``torso``); no copy of its meshes is shipped here;
- the options are the server's world's: 5 ms steps, 4 per 20 ms agent cycle,
  MuJoCo's defaults otherwise (Euler integrator, pyramidal cone, Newton solver
  with 100 iterations), air density 1.2 and viscosity 2e-5;
- the motors are the server's: per joint a torque, a position and a velocity
  actuator, the server's command ``(q, dq, kp, kd, tau)`` giving
  ``kp (q - q_now) + kd (dq - dq_now) + tau``, the sum clipped to the joint's
  torque range (``actuatorfrcrange``). The paper's controller commands joint
  velocities, as SimSpark's motors take them: here each is sent as
  ``(q_now, u, 0, kv, 0)``, a velocity servo of gain ``kv`` (N m s/rad) per joint
  (``Robot.motor_kv``), exactly what :mod:`nao_walk_env.sim.league_server` sends
  the server. Setting ``motor="pd"`` (``T1Walk-v2``) sends the paper's PD itself
  instead (:meth:`LeagueSim.command_pd`, ``(q*, dq, kp, kd, 0)``), run by the
  motors at every 5 ms step;
- perception as the server's agents have it (setting ``perception="server"``,
  the default): the controller reads the joints' angles and rates from the
  model's own ``jointpos``/``jointvel`` sensors (computed before the cycle's
  last 5 ms step, as the server's percepts are) truncated to 0.01 deg and
  0.01 deg/s as the ``HJ`` percepts; the T1 has no touch sensors, so a foot
  touches when the lowest corner of its sole, placed by forward kinematics of
  the torso's ``pos`` and ``quat`` percepts (truncated to 3 decimals) and those
  joint angles, is within :data:`TOUCH_HEIGHT` of the ground, the rule of
  :mod:`nao_walk_env.sim.league_server` (then its force is 1 N). Measured, it
  matters: a gait searched with exact state (joint angles, contact forces)
  walked 7.6 m in-process and fell through the server after 3.6-5.8 s; with
  the server's perception in-process it falls at 2.9 s (``docs/league.md``).
  ``perception="exact"``: joint state and contact forces as MuJoCo has them.
  On rough floors a foot's contact is its ground contact force in either mode
  (the server has no rough floors, and a sole's height above an unknown floor
  is no touch sensor);
- the start: the robot placed upright with every joint at zero, as the server
  places a player, then servoed to the stance pose and left to settle
  (:data:`LEAGUE_SETTLE_SECONDS`), so a trial through the server starts from
  the same state up to the percepts' rounding.

The field, goals and ball of the server's soccer world are not built here: a
trial walks on this project's floors (flat, or the rough floors of
:mod:`nao_walk_env.sim.base`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from nao_walk_env.robots import T1, Robot
from nao_walk_env.sim.mujoco_sim import SETTINGS as MUJOCO_SETTINGS
from nao_walk_env.sim.mujoco_sim import MuJoCoSim

#: Seconds of the start: from the server's placement (joints at zero) to the stance, at rest.
LEAGUE_SETTLE_SECONDS = 4.0
#: A foot touches the ground when its sole's lowest corner is this low (m): the 5 mm
#: of the soft foot contacts' sink, about, plus the percepts' 1 mm rounding.
TOUCH_HEIGHT = 0.005
#: The calibration settings of :class:`LeagueSim` (``settings=``): the MuJoCo binding's,
#: ``perception`` (``"server"``: as the server's percepts; ``"exact"``) and ``motor``
#: (``"velocity"``: the paper's PD in the agent, velocity servos; ``"pd"``: the PD in the
#: server's motors, :meth:`LeagueSim.command_pd`).
LEAGUE_SETTINGS: dict = {**MUJOCO_SETTINGS, "perception": "server", "motor": "velocity"}
#: The server's world options (rcsssmj's soccer world.xml).
AIR_DENSITY, AIR_VISCOSITY = 1.2, 2e-5
#: Default solver iterations of the server's world (MuJoCo's default).
LEAGUE_ITERATIONS = 100


def league_model_file(robot: Robot) -> Path:
    """The installed ``rcsssmj`` package's model file of ``robot`` (``model="rcsssmj:<name>"``).

    :raises ImportError: ``rcsssmj`` is not installed (with the install line).
    """
    _, name = robot.model.split(":", 1)
    try:
        root = resources.files("rcsssmj")
    except ModuleNotFoundError as e:
        raise ImportError(
            f"robot={robot.name!r} needs the league's server package: "
            "pip install 'nao-walk[league]' (rcsssmj, mujoco==3.5.0)"
        ) from e
    path = Path(str(root.joinpath("resources", "robots", name, "robot.xml")))
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the installed rcsssmj has no robot {name!r}")
    return path


class LeagueSim(MuJoCoSim):
    """A league robot (rcssservermj's model and physics) on flat or rough ground.

    The keywords of :class:`~nao_walk_env.sim.mujoco_sim.MuJoCoSim`, with
    ``robot`` (a league robot, :data:`nao_walk_env.robots.T1`); ``torque_limit``
    None keeps each joint's own range, a number caps every joint at it;
    ``motor_kv`` is one gain for every joint or None (the robot's ``motor_kv``).
    """

    setting_defaults = LEAGUE_SETTINGS

    def __init__(self, *, robot: Robot = T1, **kwargs) -> None:
        self.robot = robot
        kwargs.setdefault("solver_iterations", LEAGUE_ITERATIONS)
        kwargs.setdefault("torque_limit", None)
        perception = (kwargs.get("settings") or {}).get("perception", "server")
        if perception not in ("server", "exact"):
            raise ValueError(f"perception must be 'server' or 'exact', got {perception!r}")
        self._server_view = perception == "server"  # read by the start's settling already
        motor = (kwargs.get("settings") or {}).get("motor", "velocity")
        if motor not in ("velocity", "pd"):
            raise ValueError(f"motor must be 'velocity' or 'pd', got {motor!r}")
        self.motor = motor
        self._pd_gains_on = False  # whether the position actuators hold a PD command's gains
        self._pd_gains: tuple = (None, None)  # the gain arrays written last (kp, kd)
        self._soles = SoleKinematics(robot)
        super().__init__(**kwargs)

    def _load_spec(self, model: str) -> mujoco.MjSpec:
        """The server's world options with the package's robot attached as the server does."""
        robot_spec = mujoco.MjSpec.from_file(str(league_model_file(self.robot)))
        spec = mujoco.MjSpec()
        spec.option.density = AIR_DENSITY
        spec.option.viscosity = AIR_VISCOSITY
        frame = spec.worldbody.add_frame()
        frame.attach_body(robot_spec.body("torso"), "", "")
        self._robot_spec = robot_spec  # attach keeps references into it
        return spec

    def _index_motors(self, m: mujoco.MjModel) -> None:
        """Each joint's torque, position and velocity actuators (``<name>_tau/_pos/_vel``)."""
        by_joint: dict[int, dict[str, int]] = {}
        for a in range(m.nu):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            kind = name.rsplit("_", 1)[-1]
            by_joint.setdefault(int(m.actuator_trnid[a, 0]), {})[kind] = a
        try:
            ids = [[by_joint[j][k] for j in self._jids] for k in ("tau", "pos", "vel")]
        except KeyError as e:
            raise RuntimeError(f"the {self.robot.name} model lacks a motor actuator: {e}") from e
        self._tau_ids, self._pos_ids, self._vel_ids = (np.array(i) for i in ids)
        self._nominal_torque = m.jnt_actfrcrange[self._jids, 1].copy()
        # kp = 0, tau = 0: the position and torque actuators stay idle (the server's command)
        m.actuator_gainprm[self._pos_ids, 0] = 0.0
        m.actuator_biasprm[self._pos_ids, 1] = 0.0
        self._set_motor_kv(self.robot.motor_kv)

    def _set_motor_kv(self, kv) -> None:
        """The velocity servo's gain kd (one number or one per joint): ``kd (u - qd)``."""
        kv = np.broadcast_to(np.asarray(kv, dtype=float), (self.robot.n_joints,))
        self.m.actuator_gainprm[self._vel_ids, 0] = kv
        self.m.actuator_biasprm[self._vel_ids, 2] = -kv
        self.motor_kv = kv.copy()

    def set_torque_limit(self, torque: float | None) -> None:
        """Each joint's torque range (None: the model's own; a number: every joint capped at it)."""
        nominal = self._nominal_torque
        t = nominal if torque is None else np.minimum(nominal, float(torque))
        self.torque = np.array(t, dtype=float)
        self.m.jnt_actfrcrange[self._jids] = np.stack([-self.torque, self.torque], axis=1)

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """Joint angular velocity commands (rad/s): the velocity actuators' controls."""
        if self._pd_gains_on:  # a PD command before: back to the velocity servo
            self._idle_position_motors()
        if self._delay:
            now = np.zeros(len(velocity)) if self._queued is None else self._queued
            self._queued = np.array(velocity, dtype=float)
            velocity = now
        self.d.ctrl[self._vel_ids] = velocity

    def command_pd(self, q_target, qd_target, kp, kd) -> None:
        """The server's motor command ``(q, dq, kp, kd, 0)`` per joint (``motor="pd"``).

        As the server's ``ctrl_motor``: the position actuator's control and gain
        ``kp``, the velocity actuator's control and gain ``kd``. With
        ``command_delay=1`` a command acts the cycle after (in the first cycle
        the start's last command, the settling servo's, acts on, as through the
        server's parallel loop). The gains are written when the arrays given are
        other objects than the last command's (the trial passes the same ones each
        cycle; an array changed in place is not seen).
        """
        cmd = (np.asarray(q_target, dtype=float), np.asarray(qd_target, dtype=float),
               np.asarray(kp, dtype=float), np.asarray(kd, dtype=float))  # fmt: skip
        if self._delay:
            cmd, self._queued = self._queued, cmd
            if cmd is None:
                return
        q, qd, p, v = cmd
        m, d = self.m, self.d
        # a trial passes the same gain arrays every cycle: written once, not per cycle
        if not (self._pd_gains_on and p is self._pd_gains[0] and v is self._pd_gains[1]):
            m.actuator_gainprm[self._pos_ids, 0] = p
            m.actuator_biasprm[self._pos_ids, 1] = -p
            m.actuator_gainprm[self._vel_ids, 0] = v
            m.actuator_biasprm[self._vel_ids, 2] = -v
            self._pd_gains = (p, v)
            self._pd_gains_on = True
        d.ctrl[self._pos_ids] = q
        d.ctrl[self._vel_ids] = qd

    def _idle_position_motors(self) -> None:
        """The position actuators off, the velocity servo at ``motor_kv`` (the start's motors)."""
        self.m.actuator_gainprm[self._pos_ids, 0] = 0.0
        self.m.actuator_biasprm[self._pos_ids, 1] = 0.0
        self.d.ctrl[self._pos_ids] = 0.0
        self._set_motor_kv(self.motor_kv)
        self._pd_gains_on = False

    def restore(self) -> None:
        super().restore()
        if self._pd_gains_on:
            self._idle_position_motors()

    def joint_lists(self) -> tuple[list[float], list[float]]:
        """Joint angles (rad) and rates (rad/s): the server's percepts, or MuJoCo's state."""
        if not self._server_view:
            return super().joint_lists()
        data = self.d.sensordata
        return _percept_angles(data[self._q_sensors]), _percept_angles(data[self._qd_sensors])

    def contacts(self) -> tuple[float, float, bool]:
        """Each foot's force (N) and whether another body touches the ground.

        With the server's perception on flat ground, a foot's force is 1 N when its
        sole is within :data:`TOUCH_HEIGHT` of the ground by the percepts' kinematics.
        """
        kinematic = self._server_view and not self.n_floors and self.floor is None
        # the contact forces only where they are the feet's reading (every cycle: no waste)
        left, right, other = self._contact_forces(forces=not kinematic)
        if kinematic:
            data = self.d.sensordata
            pos = np.trunc(data[self._pos_sensor] * 1000.0) / 1000.0
            quat = np.trunc(data[self._quat_sensor] * 1000.0) / 1000.0
            q = _percept_angles(data[self._q_sensors])
            hl, hr = self._soles.sole_heights(pos, quat, q, self.ground_z)
            left, right = float(hl <= TOUCH_HEIGHT), float(hr <= TOUCH_HEIGHT)
        return left, right, other

    def _contact_forces(self, forces: bool = True) -> tuple[float, float, bool]:
        """Normal force (N) of each foot's ground contacts (0 if not ``forces``); whether
        another body touches ground."""
        m, d = self.m, self.d
        left = right = 0.0
        other = False
        if d.ncon:
            kind, foot = self._kind, self._foot_of
            force = np.zeros(6)
            for i, (g1, g2) in enumerate(d.contact.geom.tolist()):
                k1, k2 = kind[g1], kind[g2]
                if k1 + k2 == 3:
                    other = True
                elif forces and (k1 == 1 or k2 == 1):
                    side = foot.get(g2 if k1 == 1 else g1)
                    if side is not None:
                        mujoco.mj_contactForce(m, d, i, force)
                        if side == 0:
                            left += float(force[0])
                        else:
                            right += float(force[0])
        return left, right, other

    def _index(self, m: mujoco.MjModel) -> None:
        super()._index(m)

        def adr(name: str) -> int:
            return int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)])

        names = self.robot.joint_names
        self._q_sensors = np.array([adr(f"q_{n}") for n in names])
        self._qd_sensors = np.array([adr(f"dq_{n}") for n in names])
        self._pos_sensor = slice(adr("torso_pos"), adr("torso_pos") + 3)
        self._quat_sensor = slice(adr("torso_quat"), adr("torso_quat") + 4)
        feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in self.robot.feet]
        self._foot_of = {
            int(g): side
            for side, b in enumerate(feet)
            for g in np.flatnonzero((m.geom_bodyid == b) & (m.geom_contype != 0))
        }

    def motor_torques(self) -> np.ndarray:
        """The torque (N m) on each joint from its three actuators in the last physics step."""
        return np.asarray(self.d.qfrc_actuator[6 : self._vend]).copy()

    def _settle(self) -> np.ndarray:
        """Placed as the server places a player (upright, joints at zero), servoed to the stance."""
        m, d = self.m, self.d
        robot = self.robot
        d.qpos[:7] = [0.0, 0.0, self.ground_z + robot.place_height, 1, 0, 0, 0]
        d.qvel[:] = 0.0
        self.set_joint_angles(np.zeros(robot.n_joints))
        q0 = robot.stance_pose(robot.start_hip_height)
        for _ in range(int(round(LEAGUE_SETTLE_SECONDS / (self.time_step * self.substeps)))):
            q, _ = self.joint_states()
            self.command(settle_command(q0, q))
            self.advance()
        state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
        mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        return state


def _percept_angles(radians: np.ndarray) -> list[float]:
    """Angles or rates as the ``HJ`` percepts carry them: degrees truncated to 0.01, in rad."""
    return np.radians(np.trunc(np.degrees(radians) * 100.0) / 100.0).tolist()


def settle_command(q0: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The start's servo to the stance: ``clip(20 (q0 - q), -6, 6)`` rad/s (also the server's)."""
    return np.clip(20.0 * (np.asarray(q0) - np.asarray(q)), -6.0, 6.0)


class SoleKinematics:
    """The robot's own model, for its ranges and masses and the soles' heights from percepts.

    What an agent of the server can know of its feet: the lowest corner of each
    sole, placed by forward kinematics of the torso's position and orientation
    and the joint angles it perceives.
    """

    def __init__(self, robot: Robot) -> None:
        m = mujoco.MjModel.from_xml_path(str(league_model_file(robot)))
        self.m, self.d = m, mujoco.MjData(m)
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.model_joints]
        self.qadr = [int(m.jnt_qposadr[j]) for j in jids]
        self.ranges = (m.jnt_range[jids, 0].copy(), m.jnt_range[jids, 1].copy())
        self.torque = m.jnt_actfrcrange[jids, 1].copy()
        torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.masses = m.body_mass[np.flatnonzero(m.body_rootid == torso)].tolist()
        feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in robot.feet]
        box = m.geom_type == mujoco.mjtGeom.mjGEOM_BOX
        self.soles = [int(np.flatnonzero((m.geom_bodyid == b) & box)[0]) for b in feet]
        signs = np.array([[sx, sy, -1.0] for sx in (-1, 1) for sy in (-1, 1)])
        self.corners = [signs * m.geom_size[g] for g in self.soles]  # the box's four lower corners

    def sole_heights(self, pos, quat_wxyz, q, ground_z: float = 0.0) -> tuple[float, float]:
        """The lowest sole corner of each foot above the ground at ``ground_z`` (m)."""
        d = self.d
        d.qpos[:3], d.qpos[3:7] = pos, quat_wxyz
        d.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.m, d)
        out = []
        for g, corners in zip(self.soles, self.corners, strict=True):
            world = d.geom_xpos[g] + corners @ d.geom_xmat[g].reshape(3, 3).T
            out.append(float(world[:, 2].min()) - ground_z)
        return out[0], out[1]
