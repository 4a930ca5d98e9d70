"""The SimSpark Nao in PyBullet: load once, reset by restoring a saved state, batched I/O.

:class:`PyBulletSim` owns one PyBullet client (``DIRECT`` unless ``gui``).
Per 20 ms control cycle the trial calls :meth:`~PyBulletSim.joint_lists` (one
batched ``getJointStates``), :meth:`~PyBulletSim.contacts` (``getContactPoints``),
:meth:`~PyBulletSim.base` (base pose and velocity) and :meth:`~PyBulletSim.command`
(one ``setJointMotorControlArray``), then :meth:`~PyBulletSim.advance` (the physics substeps).

PyBullet behaviours handled here (``docs/reference/pybullet_notes.md``):

- ``restoreState`` is repeatable only with ``deterministicOverlappingPairs=1``;
- every revolute joint loads with a braking velocity motor: the commands
  replace it each cycle with the torque limit as the motor's maximum force;
- URDF velocity limits are not applied by the engine: the controller clips;
- inertia comes from the URDF (``URDF_USE_INERTIA_FROM_FILE``), since most
  small bodies have no collision shape;
- lateral friction is the product of both bodies' coefficients: the ground
  is given 1.0 and every link ``friction``, so ``friction`` is the effective one;
- self-collision (``self_collision=True``, the v0 envs) excludes every
  ancestor pair (``URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS``); SimSpark
  collides none of a robot's own bodies (``docs/reference/self_collision.md``).
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pybullet_data

from nao_walk_env import cycle_kernel
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.robots import stance_pose
from nao_walk_env.sim.base import (
    DEFAULT_TORQUE_LIMIT,
    FOOT_LINKS,
    GRAVITY,
    SETTLE_SECONDS,
    START_HIP_HEIGHT,
    TERRAIN_CELL,
    TERRAIN_FIELD_CELLS,
    TERRAIN_FIXED_CELLS,
    TERRAIN_PAD_HALF,
    TORSO_ABOVE_HIP,
    Simulation,
    field_heights,
    fixed_heights,
    floor_offset,
    merge_settings,
    model_path,
    n_field_floors,
)

#: Where a ground that is not walked on is parked (m): far from any robot.
_AWAY = [1000.0, 1000.0, -10.0]
#: Where the flat resets' plane is parked (m): an infinite plane, below everything.
_BELOW = [0.0, 0.0, -10.0]
#: Calibration settings (``settings=``; off by default, the engine as tuned before):
#: contact stiffness (N/m) and damping (N s/m) on every robot link and ground, which
#: Bullet turns into ERP/CFM with ODE's formulas (2e5 and 6e3 give SimSpark's soft ERP
#: 0.4 and CFM 1e-4 at 20 ms); the constraint solver (``"si"``, Bullet's sequential
#: impulses, or ``"dantzig"``, ODE's LCP); the command delay in cycles (SimSpark: 1).
SETTINGS: dict = {
    "contact_stiffness": None,
    "contact_damping": None,
    "solver": "si",
    "command_delay": 0,
}


class PyBulletSim(Simulation):
    """PyBullet world with the Nao on flat or rough ground.

    :param time_step: physics time step (s).
    :param substeps: physics steps per control cycle.
    :param solver_iterations: constraint solver iterations per step.
    :param torque_limit: maximal motor torque of every joint (N m).
    :param friction: effective lateral friction foot-ground.
    :param terrain: ``"flat"`` or ``"rough"`` (heightfield).
    :param terrain_amplitude: height range of the rough heightfield (m).
    :param terrain_seed: seed of the heightfield: an int gives one fixed
        256 x 256 field from ``default_rng(seed)``; None a precomputed field of
        :data:`TERRAIN_FIELD_CELLS` cells with a flat start pad, shifted to one of
        :attr:`n_floors` floors by :meth:`set_floor` (cheap, at every reset).
    :param flat_resets: with the per-reset field, also build a flat floor level with
        its start pad, for resets on flat ground (:meth:`set_flat_floor`).
    :param self_collision: collide the robot's own bodies (but ancestor pairs);
        SimSpark does not (``docs/reference/self_collision.md``).
    :param gui: open the PyBullet GUI instead of ``DIRECT``.
    :param model: the model file's stem (:data:`~nao_walk_env.sim.base.MODEL_STEMS`).
    :param settings: calibration settings, keys of :data:`SETTINGS` (None: none).
    """

    engine = "pybullet"

    def __init__(
        self,
        time_step: float = 0.005,
        substeps: int = 4,
        solver_iterations: int = 50,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        friction: float = 1.0,
        terrain: str = "flat",
        terrain_amplitude: float = 0.02,
        terrain_seed: int | None = 0,
        flat_resets: bool = False,
        self_collision: bool = True,
        gui: bool = False,
        model: str = "nao",
        settings: dict | None = None,
    ) -> None:
        self.settings = merge_settings(SETTINGS, settings, "pybullet")
        if self.settings["solver"] not in ("si", "dantzig") or self.settings[
            "command_delay"
        ] not in (0, 1):
            raise ValueError(
                "pybullet settings: solver is 'si' or 'dantzig', command_delay 0 or 1, got "
                f"{self.settings['solver']!r} and {self.settings['command_delay']!r}"
            )
        self._delay = int(self.settings["command_delay"])
        self._queued: list[float] | None = None
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        kernel = cycle_kernel.KERNEL  # the per-cycle loops compiled, if built
        self._joint_split = None if kernel is None else kernel.joint_split
        self._contact_forces = None if kernel is None else kernel.contact_forces
        self.cid = p.connect(p.GUI if gui else p.DIRECT)
        if self.cid < 0:
            raise RuntimeError("could not connect to PyBullet")
        c = self.cid
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step,
            numSolverIterations=int(solver_iterations),
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        if self.settings["solver"] == "dantzig":
            p.setPhysicsEngineParameter(
                constraintSolverType=p.CONSTRAINT_SOLVER_LCP_DANTZIG, physicsClientId=c
            )
        p.setGravity(0, 0, -GRAVITY, physicsClientId=c)
        self.ground_z = 0.0
        self.n_floors = 0  # per-reset floors (terrain_seed=None): how many offsets
        self.floor = None  # the current one's index
        self.grounds: tuple[int, ...] = ()
        self._flat_floor: int | None = None
        self.ground = self._make_ground(terrain, terrain_amplitude, terrain_seed)
        if flat_resets:
            if not self.n_floors:
                raise ValueError("flat_resets needs the per-reset rough field (terrain_seed=None)")
            self._make_flat_floor()
        if not self.grounds:
            self.grounds = (self.ground,)
        flags = p.URDF_USE_INERTIA_FROM_FILE
        if self_collision:
            flags |= p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS
        self.self_collision = bool(self_collision)
        self.model = model
        path = str(model_path(f"{model}.urdf"))
        self.robot = p.loadURDF(path, [0, 0, 0.5], flags=flags, physicsClientId=c)
        self._index_joints()
        self.set_torque_limit(torque_limit)
        self.nominal_mass = []
        self.nominal_inertia = []
        for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c)):
            dyn = p.getDynamicsInfo(self.robot, link, physicsClientId=c)
            self.nominal_mass.append(dyn[0])
            self.nominal_inertia.append(dyn[2])
        self.set_friction(friction)
        self._set_contact()
        # replace the braking default motors; the env commands every cycle
        self.command(np.zeros(len(JOINT_NAMES)))
        self.start_state = self._settle()

    # -- construction -----------------------------------------------------------------

    def _make_ground(self, terrain: str, amplitude: float, seed: int) -> int:
        c = self.cid
        if terrain == "flat":
            p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
            return p.loadURDF("plane.urdf", physicsClientId=c)
        if terrain == "rough" and seed is not None:
            # i.i.d. heights on a 5 cm grid; a 0.16 m foot spans about 3 cells
            n, cell = TERRAIN_FIXED_CELLS, TERRAIN_CELL
            heights = fixed_heights(seed, amplitude)
            shape = p.createCollisionShape(
                p.GEOM_HEIGHTFIELD,
                meshScale=[cell, cell, 1.0],
                heightfieldData=heights.ravel().tolist(),
                numHeightfieldRows=n,
                numHeightfieldColumns=n,
                physicsClientId=c,
            )
            ground = p.createMultiBody(0, shape, physicsClientId=c)
            # PyBullet centres the heightfield on its mid height
            p.resetBasePositionAndOrientation(
                ground, [0, 0, 0.5 * amplitude], [0, 0, 0, 1], physicsClientId=c
            )
            p.changeVisualShape(ground, -1, rgbaColor=[0.55, 0.6, 0.5, 1], physicsClientId=c)
            self.ground_z = float(amplitude)
            return ground
        if terrain == "rough":
            return self._make_field(amplitude)
        raise ValueError(f"unknown terrain {terrain!r}: expected 'flat' or 'rough'")

    def _make_field(self, amplitude: float) -> int:
        """The shifted field of per-reset floors and its flat start pad."""
        c, cell = self.cid, TERRAIN_CELL
        nx, ny = TERRAIN_FIELD_CELLS
        heights = field_heights(amplitude)  # indexed [y, x]: Bullet's row-major layout
        shape = p.createCollisionShape(
            p.GEOM_HEIGHTFIELD,
            meshScale=[cell, cell, 1.0],
            heightfieldData=heights.ravel().tolist(),
            numHeightfieldRows=nx,
            numHeightfieldColumns=ny,
            physicsClientId=c,
        )
        ground = p.createMultiBody(0, shape, physicsClientId=c)
        p.changeVisualShape(ground, -1, rgbaColor=[0.55, 0.6, 0.5, 1], physicsClientId=c)
        # PyBullet centres the field on the mid of its height range: place it so
        # that the world heights are the data's
        self._field_z = 0.5 * float(heights.min() + heights.max())
        self.n_floors = n_field_floors()
        self.ground_z = float(amplitude)
        # the pad: a flat box whose top is the field's highest possible point
        pad_shape = p.createCollisionShape(
            p.GEOM_BOX, halfExtents=[TERRAIN_PAD_HALF, TERRAIN_PAD_HALF, 0.05], physicsClientId=c
        )
        pad = p.createMultiBody(
            0, pad_shape, basePosition=[0, 0, self.ground_z - 0.05], physicsClientId=c
        )
        p.changeVisualShape(pad, -1, rgbaColor=[0.5, 0.55, 0.45, 1], physicsClientId=c)
        self.grounds = (ground, pad)
        self._field = ground
        self.set_floor(0)
        return ground

    def _make_flat_floor(self) -> None:
        """The flat env's plane, parked below everything until :meth:`set_flat_floor`."""
        c = self.cid
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        self._flat_floor = p.loadURDF("plane.urdf", _BELOW, physicsClientId=c)
        self.grounds = (*self.grounds, self._flat_floor)

    def set_flat_floor(self) -> None:
        """Walk this reset on flat ground (after :meth:`restore`).

        The rough field and its start pad are moved out of reach and the flat
        env's plane raised to the pad's height, where the settled robot stands;
        :meth:`restore` brings the saved places back (the plane parked below),
        so the next :meth:`set_floor` is rough again.
        """
        if self._flat_floor is None:
            raise RuntimeError("set_flat_floor needs NaoSim(flat_resets=True)")
        c = self.cid
        for body in self.grounds[:2]:  # the field and the pad
            p.resetBasePositionAndOrientation(body, _AWAY, [0, 0, 0, 1], physicsClientId=c)
        p.resetBasePositionAndOrientation(
            self._flat_floor, [0, 0, self.ground_z], [0, 0, 0, 1], physicsClientId=c
        )
        self.floor = None

    def set_floor(self, index: int) -> tuple[float, float]:
        """Shift the per-reset field to floor ``index`` (after :meth:`restore`); its offset (m).

        Floor ``index`` in ``[0, n_floors)`` puts the field's centre at a whole
        number of cells from the start; about 2 us.
        """
        if not self.n_floors:
            raise RuntimeError("set_floor needs terrain='rough' with terrain_seed=None")
        index = int(index) % self.n_floors
        dx, dy = floor_offset(index)
        p.resetBasePositionAndOrientation(
            self._field, [dx, dy, self._field_z], [0, 0, 0, 1], physicsClientId=self.cid
        )
        self.floor = index
        return dx, dy

    def _index_joints(self) -> None:
        c = self.cid
        by_name = {}
        link_by_name = {}
        lows, highs = [], []
        for j in range(p.getNumJoints(self.robot, physicsClientId=c)):
            info = p.getJointInfo(self.robot, j, physicsClientId=c)
            by_name[info[1].decode()] = (j, info[8], info[9])
            link_by_name[info[12].decode()] = j
        missing = [n for n in JOINT_NAMES if n not in by_name]
        if missing:
            raise RuntimeError(f"nao.urdf lacks joints {missing}")
        self.joint_ids = [by_name[n][0] for n in JOINT_NAMES]
        for n in JOINT_NAMES:
            lows.append(by_name[n][1])
            highs.append(by_name[n][2])
        self.joint_low = np.array(lows)
        self.joint_high = np.array(highs)
        self.link_ids = link_by_name
        self.foot_ids = tuple(link_by_name[n] for n in FOOT_LINKS)

    def set_friction(self, friction: float) -> None:
        """Effective foot-ground lateral friction (ground 1.0 times each link's)."""
        c = self.cid
        for ground in self.grounds:
            p.changeDynamics(ground, -1, lateralFriction=1.0, physicsClientId=c)
        for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c)):
            p.changeDynamics(self.robot, link, lateralFriction=float(friction), physicsClientId=c)

    def _set_contact(self) -> None:
        """The calibration's contact stiffness and damping on every link and ground."""
        k, d = self.settings["contact_stiffness"], self.settings["contact_damping"]
        if k is None and d is None:
            return
        if k is None or d is None:
            raise ValueError("contact_stiffness and contact_damping go together")
        c = self.cid
        bodies = [(g, -1) for g in self.grounds]
        bodies += [
            (self.robot, link) for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c))
        ]
        for body, link in bodies:
            p.changeDynamics(
                body, link, contactStiffness=float(k), contactDamping=float(d), physicsClientId=c
            )

    def set_mass_scale(self, scale: np.ndarray | None) -> None:
        """Scale every body's mass and inertia by ``scale[link + 1]`` (None: nominal)."""
        c = self.cid
        for k, link in enumerate(range(-1, len(self.nominal_mass) - 1)):
            f = 1.0 if scale is None else float(scale[k])
            inertia = [f * v for v in self.nominal_inertia[k]]
            p.changeDynamics(
                self.robot,
                link,
                mass=f * self.nominal_mass[k],
                localInertiaDiagonal=inertia,
                physicsClientId=c,
            )

    def _settle(self) -> int:
        """Stand the robot on the ground in the start pose, let it come to rest, save."""
        c = self.cid
        q0 = stance_pose(START_HIP_HEIGHT)
        self.set_joint_angles(q0)
        # base so that the soles are 1 mm above the ground (torso centre 0.115 m above the hips)
        z = self.ground_z + START_HIP_HEIGHT + TORSO_ABOVE_HIP + 0.001
        p.resetBasePositionAndOrientation(self.robot, [0, 0, z], [0, 0, 0, 1], physicsClientId=c)
        p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for _ in range(int(round(SETTLE_SECONDS / (self.time_step * self.substeps)))):
            q, qd = self.joint_states()
            self.command(np.clip(20.0 * (q0 - q), -6.0, 6.0))
            self.advance()
        return p.saveState(physicsClientId=c)

    # -- per trial --------------------------------------------------------------------

    def restore(self) -> None:
        """Back to the settled start state (12 us; motors are re-commanded by the caller).

        It also puts a per-reset field back to floor 0: call :meth:`set_floor` after.
        """
        p.restoreState(self.start_state, physicsClientId=self.cid)
        self._queued = None
        if self.n_floors:
            self.floor = 0

    def set_joint_angles(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Set all 22 joint angles (rad) and rates (rad/s) at once."""
        qd = np.zeros(len(q)) if qd is None else qd
        p.resetJointStatesMultiDof(
            self.robot,
            self.joint_ids,
            targetValues=[[float(v)] for v in q],
            targetVelocities=[[float(v)] for v in qd],
            physicsClientId=self.cid,
        )

    def set_torque_limit(self, torque: float) -> None:
        """Maximal motor torque of every joint (N m)."""
        self.torque = np.full(len(JOINT_NAMES), float(torque))
        self._torque_list = self.torque.tolist()

    # -- per cycle --------------------------------------------------------------------

    def joint_lists(self) -> tuple[list[float], list[float]]:
        """:meth:`joint_states` as lists: the per-cycle read (the controller works on floats)."""
        states = p.getJointStates(self.robot, self.joint_ids, physicsClientId=self.cid)
        if self._joint_split is not None:  # compiled: the same float objects
            return self._joint_split(states)
        return [s[0] for s in states], [s[1] for s in states]

    def contacts(self) -> tuple[float, float, bool]:
        """Normal force (N) on the left and right foot; whether any other link touches ground."""
        fl = fr = 0.0
        other = False
        lf, rf = self.foot_ids
        add = self._contact_forces
        for ground in self.grounds:
            points = p.getContactPoints(self.robot, ground, physicsClientId=self.cid)
            if add is not None:  # compiled: the same sums in the same order
                fl, fr, other = add(points, lf, rf, fl, fr, other)
                continue
            for cp in points:
                link = cp[3]
                if link == lf:
                    fl += cp[9]
                elif link == rf:
                    fr += cp[9]
                else:
                    other = True
        return fl, fr, other

    def base(self) -> tuple[tuple, tuple, tuple, tuple]:
        """Torso position (m), orientation quaternion (x, y, z, w), linear and angular velocity."""
        c = self.cid
        pos, orn = p.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.robot, physicsClientId=c)
        return pos, orn, lin, ang

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """Send all joint angular velocity commands (rad/s), one batched call.

        With ``command_delay=1`` the command sent now is the last cycle's (zero after
        a restore), as SimSpark applies a command one cycle after it was sent.
        """
        velocity = velocity if type(velocity) is list else velocity.tolist()
        if self._delay:
            velocity, self._queued = self._queued or [0.0] * len(velocity), velocity
        p.setJointMotorControlArray(
            self.robot,
            self.joint_ids,
            p.VELOCITY_CONTROL,
            targetVelocities=velocity,
            forces=self._torque_list,
            physicsClientId=self.cid,
        )

    def push(self, force: tuple[float, float, float]) -> None:
        """Apply ``force`` (N, world frame) at the torso centre for the next physics step."""
        pos, _ = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)
        p.applyExternalForce(self.robot, -1, force, pos, p.WORLD_FRAME, physicsClientId=self.cid)

    def advance(self, substeps: int | None = None) -> None:
        """Run the physics substeps of one control cycle."""
        c = self.cid
        for _ in range(self.substeps if substeps is None else substeps):
            p.stepSimulation(physicsClientId=c)

    def frame(self, width: int, height: int) -> np.ndarray:
        """One RGB frame of the robot seen from its right front (TinyRenderer).

        About 57 ms at 320 x 240 on this project's 2-core VM; changes no physics state.
        """
        pos, _ = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[pos[0], pos[1], 0.25],
            distance=1.0,
            yaw=30.0,  # three-quarter view from the robot's right side
            pitch=-12.0,
            roll=0.0,
            upAxisIndex=2,
            physicsClientId=self.cid,
        )
        proj = p.computeProjectionMatrixFOV(
            fov=50.0, aspect=width / height, nearVal=0.05, farVal=20.0, physicsClientId=self.cid
        )
        _, _, rgba, _, _ = p.getCameraImage(
            width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=self.cid
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        return img[:, :, :3].copy()

    def motor_torques(self) -> np.ndarray:
        """The torque (N m) each joint motor applied in the last physics step."""
        states = p.getJointStates(self.robot, self.joint_ids, physicsClientId=self.cid)
        return np.array([s[3] for s in states])

    def self_contacts(self) -> list[tuple[str, str, float]]:
        """Contacts between two of the robot's own links now: ``(link, link, normal force N)``."""
        names = {v: k for k, v in self.link_ids.items()}
        names[-1] = "torso"
        points = p.getContactPoints(self.robot, self.robot, physicsClientId=self.cid)
        return [(names[cp[3]], names[cp[4]], float(cp[9])) for cp in points]

    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        if self.cid >= 0:
            try:
                p.disconnect(physicsClientId=self.cid)
            except p.error:
                pass
            self.cid = -1
