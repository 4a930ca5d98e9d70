"""The SimSpark Nao in MuJoCo: the same robot, floors and calls as the PyBullet binding.

:class:`MuJoCoSim` compiles the shipped ``nao.xml`` (written with ``nao.urdf``
from the same tables by ``urdf/generate_nao_urdf.py``) with its ground added
by ``MjSpec``, settles the robot once and restores that state at every reset
(``mj_setState``: bit-identical trials for the same seed).

Where MuJoCo differs from PyBullet and what is done about it
(``docs/reference/motor_model.md`` has the measurements):

- motors: MuJoCo's velocity actuator is a damper ``kv (u - qd)`` clipped to the
  torque limit, not a constraint; joint armature keeps it stable at 5 ms
  (both in ``nao.xml``);
- friction: MuJoCo takes the larger of two geoms' coefficients (PyBullet the
  product): every robot and ground geom gets ``friction``, so it is the
  effective one foot-ground;
- a free joint's angular velocity is in the body frame: :meth:`MuJoCoSim.base`
  returns it in the world frame, as PyBullet does, and the quaternion as
  (x, y, z, w);
- the torque limit caps the actuators (``actuator_forcerange``); masses are
  changed with ``body_mass``/``body_inertia`` and ``mj_setConst``;
- foot forces are the sole touch sensors of ``nao.xml``;
- a diverging simulation (MuJoCo's bad-qacc warning, after which it resets the
  data) is reported as a NaN torso position, so the trial's blow-up rule fires;
- self-collision: contype/conaffinity bits (the robot's geoms collide with the
  ground, and with each other only if ``self_collision``), with the URDF's
  ancestor exclusions written in ``nao.xml``.

Headless frames use MuJoCo's offscreen renderer; without a display it needs
EGL or OSMesa (``MUJOCO_GL=egl`` or ``osmesa``, set here to ``egl`` unless
given, before ``mujoco`` is first imported).
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules and not (os.environ.get("DISPLAY") or sys.platform == "darwin"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless: the renderer must not want a window

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from nao_walk_env.robots import NAO, Robot  # noqa: E402
from nao_walk_env.sim.base import (  # noqa: E402
    DEFAULT_TORQUE_LIMIT,
    GRAVITY,
    SETTLE_SECONDS,
    TERRAIN_CELL,
    TERRAIN_PAD_HALF,
    Simulation,
    field_heights,
    fixed_heights,
    floor_offset,
    merge_settings,
    model_path,
    n_field_floors,
)

#: contype/conaffinity bits: robot geoms are of type ROBOT, grounds of type GROUND.
_ROBOT, _GROUND = 1, 2
#: Where a ground that is not walked on is parked (m).
_AWAY = (1000.0, 1000.0, -10.0)
_BELOW = (0.0, 0.0, -10.0)
#: Depth (m) of a height field's solid base below its lowest point.
_HFIELD_BASE = 0.05
#: Calibration settings (``settings=``; off by default, the engine as tuned before):
#: every geom's contact ``solref`` (time constant s, damping ratio) and ``solimp``
#: (dmin, dmax, width m), the velocity actuators' ``motor_kv`` (N m s/rad) and the
#: command delay in cycles (SimSpark: 1).
SETTINGS: dict = {"solref": None, "solimp": None, "motor_kv": None, "command_delay": 0}
#: Offscreen frame buffer (px): the largest frame :meth:`MuJoCoSim.frame` renders.
_OFFSCREEN = (1280, 1024)


class MuJoCoSim(Simulation):
    """MuJoCo world with the Nao on flat or rough ground (the keywords of ``PyBulletSim``).

    :param time_step: physics time step (s).
    :param substeps: physics steps per control cycle.
    :param solver_iterations: the Newton solver's iteration cap (it converges in 1-4 here).
    :param torque_limit: maximal motor torque of every joint (N m).
    :param friction: effective lateral friction foot-ground.
    :param terrain: ``"flat"`` or ``"rough"`` (height field).
    :param terrain_amplitude: height range of the rough floors (m).
    :param terrain_seed: an int: one fixed floor; None: the shifted per-reset field.
    :param flat_resets: with the per-reset field, also a flat floor for flat resets.
    :param self_collision: collide the robot's own bodies (but ancestor pairs).
    :param gui: open MuJoCo's passive viewer (needs a display).
    :param motor_kv: the velocity actuators' gain (N m s/rad); None: ``nao.xml``'s.
    :param armature: the hinge joints' armature (kg m^2); None: ``nao.xml``'s.
        (Both for measuring the motor model, ``experiments/motor_model.py``.)
    :param model: the model file's stem (:data:`~nao_walk_env.sim.base.MODEL_STEMS`).
    :param settings: calibration settings, keys of :data:`SETTINGS` (None: none).
    """

    engine = "mujoco"
    #: The robot this binding builds (a subclass builds another).
    robot: Robot = NAO
    #: The calibration settings this binding takes (``settings=``), with their defaults.
    setting_defaults: dict = SETTINGS

    def __init__(
        self,
        time_step: float = 0.005,
        substeps: int = 4,
        solver_iterations: int = 50,
        torque_limit: float | None = DEFAULT_TORQUE_LIMIT,
        friction: float = 1.0,
        terrain: str = "flat",
        terrain_amplitude: float = 0.02,
        terrain_seed: int | None = 0,
        flat_resets: bool = False,
        self_collision: bool = True,
        gui: bool = False,
        motor_kv: float | None = None,
        armature: float | None = None,
        model: str = "nao",
        settings: dict | None = None,
    ) -> None:
        self.settings = merge_settings(self.setting_defaults, settings, "mujoco")
        if self.settings["command_delay"] not in (0, 1):
            raise ValueError(
                f"mujoco settings: command_delay 0 or 1, got {self.settings['command_delay']!r}"
            )
        self._delay = int(self.settings["command_delay"])
        self._queued: np.ndarray | None = None
        if self.settings["motor_kv"] is not None:
            motor_kv = float(self.settings["motor_kv"])
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        self.self_collision = bool(self_collision)
        self.ground_z = 0.0
        self.n_floors = 0
        self.floor: int | None = None
        self._renderer = None
        self._renderer_size = (0, 0)
        self._viewer = None
        self._push: tuple[float, float, float] | None = None
        self._diverged = False
        self.model = model
        spec = self._load_spec(model)
        spec.option.timestep = self.time_step
        spec.option.iterations = int(solver_iterations)
        spec.option.gravity = [0.0, 0.0, -GRAVITY]
        spec.visual.global_.offwidth, spec.visual.global_.offheight = _OFFSCREEN
        self._grounds: list[str] = []
        self._add_world(spec, terrain, float(terrain_amplitude), terrain_seed, flat_resets)
        self.m = m = spec.compile()
        self._index(m)
        if motor_kv is not None:
            self._set_motor_kv(motor_kv)
        if armature is not None:
            m.dof_armature[6:] = armature
        if self.settings["solref"] is not None:
            m.geom_solref[:] = self.settings["solref"]
        if self.settings["solimp"] is not None:
            m.geom_solimp[:, :3] = self.settings["solimp"]
        self.d = mujoco.MjData(m)
        self.set_torque_limit(torque_limit)
        self.set_friction(friction)
        # the robot's bodies, torso first, in the URDF's link order (not the grounds' bodies)
        self._bodies = np.flatnonzero(m.body_rootid == self._torso)
        self.nominal_mass = m.body_mass[self._bodies].tolist()
        self._nominal_inertia = m.body_inertia[self._bodies].copy()
        self._mass_scaled = False
        self._place_grounds()
        self.command(np.zeros(self.robot.n_joints))
        self.start_state = self._settle()
        if gui:
            from mujoco import viewer

            self._viewer = viewer.launch_passive(m, self.d)

    # -- construction -----------------------------------------------------------------

    def _load_spec(self, model: str) -> mujoco.MjSpec:
        """The robot's model as an ``MjSpec`` (the shipped ``<model>.xml``)."""
        return mujoco.MjSpec.from_file(str(model_path(f"{model}.xml")))

    def _set_motor_kv(self, kv: float) -> None:
        """The velocity actuators' gain: force = kv ctrl - kv qd."""
        self.m.actuator_gainprm[:, 0] = kv
        self.m.actuator_biasprm[:, 2] = -kv

    def _add_world(
        self, spec: mujoco.MjSpec, terrain: str, amplitude: float, seed: int | None, flat: bool
    ) -> None:
        """The grounds, a light and the textures.

        Each ground is one geom on a mocap body of the same name (``ground*``):
        MuJoCo does not move a world body's geoms after compiling, and a mocap
        body's place is part of the saved state, as PyBullet's ground bodies are.
        """
        wb = spec.worldbody
        spec.add_texture(
            name="grid",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.55, 0.6, 0.5],
            rgb2=[0.45, 0.5, 0.4],
            width=256,
            height=256,
        )
        spec.add_texture(
            name="sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.75, 0.85, 0.95],
            rgb2=[0.95, 0.95, 1.0],
            width=64,
            height=64,
        )
        spec.add_material(name="floor", textures=["", "grid"], texrepeat=[20, 20], texuniform=True)
        wb.add_light(
            pos=[0, 0, 4],
            dir=[0, 0, -1],
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            diffuse=[0.8, 0.8, 0.8],
        )
        self._placement: dict[str, tuple[float, float, float]] = {}
        if terrain == "flat":
            self._add_plane(spec, "ground", (0.0, 0.0, 0.0))
            return
        if terrain != "rough":
            raise ValueError(f"unknown terrain {terrain!r}: expected 'flat' or 'rough'")
        if seed is not None:
            heights = fixed_heights(seed, amplitude)
            # placed as PyBullet's: the field centred on its mid height, lifted by amplitude / 2
            z0 = 0.5 * amplitude - 0.5 * float(heights.min() + heights.max())
            self._add_hfield(spec, "ground", heights, (0.0, 0.0, z0))
            self.ground_z = amplitude
            return
        heights = field_heights(amplitude)
        self._add_hfield(spec, "ground", heights, (0.0, 0.0, 0.0))
        self.n_floors = n_field_floors()
        self.ground_z = amplitude
        self._ground_body(spec, "ground_pad", (0.0, 0.0, amplitude - 0.05)).add_geom(
            name="ground_pad",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[TERRAIN_PAD_HALF, TERRAIN_PAD_HALF, 0.05],
            rgba=[0.5, 0.55, 0.45, 1.0],
            contype=_GROUND,
            conaffinity=_ROBOT,
        )
        if flat:
            self._add_plane(spec, "ground_flat", _BELOW)

    def _ground_body(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float]
    ) -> mujoco.MjsBody:
        self._grounds.append(name)
        self._placement[name] = pos
        return spec.worldbody.add_body(name=name, mocap=True, pos=list(pos))

    def _add_plane(self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float]) -> None:
        self._ground_body(spec, name, pos).add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],
            material="floor",
            contype=_GROUND,
            conaffinity=_ROBOT,
        )

    def _add_hfield(
        self, spec: mujoco.MjSpec, name: str, heights: np.ndarray, pos: tuple[float, float, float]
    ) -> None:
        """A height field of ``heights`` (m, ``[y, x]``) on the terrain grid, centred at pos."""
        ny, nx = heights.shape
        lo, hi = float(heights.min()), float(heights.max())
        spec.add_hfield(
            name=name,
            nrow=ny,  # MuJoCo's rows run along y, columns along x: Bullet's layout
            ncol=nx,
            size=[
                0.5 * (nx - 1) * TERRAIN_CELL,
                0.5 * (ny - 1) * TERRAIN_CELL,
                hi - lo,
                _HFIELD_BASE,
            ],
            userdata=heights.ravel().tolist(),  # normalized to [0, 1] by the compiler
        )
        at = (pos[0], pos[1], pos[2] + lo)  # the surface is geom z + data * (hi - lo)
        self._ground_body(spec, name, at).add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname=name,
            rgba=[0.55, 0.6, 0.5, 1.0],
            contype=_GROUND,
            conaffinity=_ROBOT,
        )
        self._field_z = at[2]

    def _index(self, m: mujoco.MjModel) -> None:
        """Joint, actuator, sensor and geom indices; collision bits of the robot's geoms."""
        self._index_joints(m)
        self._index_motors(m)
        feet_links = self.robot.feet
        # the sole touch sensors (nao.xml has them; a model without: None, see contacts())
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{f}_touch") for f in feet_links]
        self._touch = None
        if min(ids) >= 0:
            left, right = (int(m.sensor_adr[s]) for s in ids)
            self._touch = slice(left, left + 2) if right == left + 1 else [left, right]
        ground_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in self._grounds]
        self._mocap = {
            g: int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, g)])
            for g in self._grounds
        }
        feet = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f) for f in feet_links}
        self._is_robot = m.body_rootid[m.geom_bodyid] == self._torso  # per geom
        robot = self._is_robot & (m.geom_contype != 0)
        self._robot_geoms = np.flatnonzero(robot)
        m.geom_contype[self._robot_geoms] = _ROBOT
        m.geom_conaffinity[self._robot_geoms] = _GROUND | (_ROBOT if self.self_collision else 0)
        # per geom: 1 a ground, 2 a robot body other than the feet (a fall if on the ground)
        kind = np.zeros(m.ngeom, dtype=np.int8)
        kind[ground_ids] = 1
        kind[[g for g in self._robot_geoms if int(m.geom_bodyid[g]) not in feet]] = 2
        self._kind = kind.tolist()  # read per contact in Python: a list is faster
        self._friction_geoms = np.concatenate([self._robot_geoms, ground_ids])

    def _index_joints(self, m: mujoco.MjModel) -> None:
        """The hinges' addresses (checked to be one slice after the free joint) and ranges."""
        names = self.robot.model_joints
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        if min(jids) < 0:
            raise RuntimeError(f"the {self.robot.name} model lacks joints of {names}")
        qadr = [int(m.jnt_qposadr[j]) for j in jids]
        dadr = [int(m.jnt_dofadr[j]) for j in jids]
        n = len(names)
        # the hinges follow the free joint in the robot's order: slices, not fancy indexing
        if qadr != list(range(7, 7 + n)) or dadr != list(range(6, 6 + n)):
            raise RuntimeError(f"the {self.robot.name} model's hinges are not in its joint order")
        self._jids = jids
        self._qend, self._vend = 7 + n, 6 + n
        self.joint_low = m.jnt_range[jids, 0].copy()
        self.joint_high = m.jnt_range[jids, 1].copy()
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")

    def _index_motors(self, m: mujoco.MjModel) -> None:
        """Check the Nao's motors: one velocity actuator per joint, named as it, in order."""
        names = self.robot.model_joints
        acts = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in names]
        if acts != list(range(len(names))):
            raise RuntimeError("nao.xml's actuators are not one per joint in JOINT_NAMES order")

    def _place_grounds(self) -> None:
        """Every ground at its first place (the per-reset field at floor 0), before settling."""
        for name, mid in self._mocap.items():
            self.d.mocap_pos[mid] = self._placement[name]
        if self.n_floors:
            self.set_floor(0)

    def _settle(self) -> np.ndarray:
        """Stand the robot on the ground in the start pose, let it come to rest, save."""
        m, d = self.m, self.d
        robot = self.robot
        q0 = robot.stance_pose(robot.start_hip_height)
        d.qpos[:7] = [
            0.0,
            0.0,
            self.ground_z + robot.start_hip_height + robot.torso_above_hip + 0.001,
            1,
            0,
            0,
            0,
        ]
        d.qvel[:] = 0.0
        self.set_joint_angles(q0)
        for _ in range(int(round(SETTLE_SECONDS / (self.time_step * self.substeps)))):
            q, _ = self.joint_states()
            self.command(np.clip(20.0 * (q0 - q), -6.0, 6.0))
            self.advance()
        state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
        mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        return state

    # -- per reset --------------------------------------------------------------------

    def set_friction(self, friction: float) -> None:
        """Effective foot-ground friction: every robot and ground geom's (MuJoCo takes the max)."""
        self.m.geom_friction[self._friction_geoms, 0] = float(friction)

    def set_torque_limit(self, torque: float) -> None:
        """Maximal motor torque of every joint (N m): the actuators' force range."""
        self.torque = np.full(self.robot.n_joints, float(torque))
        self.m.actuator_forcerange[:] = (-float(torque), float(torque))

    def set_mass_scale(self, scale: np.ndarray | None) -> None:
        """Scale each body's mass and inertia by ``scale[body]`` (None: nominal); then restore."""
        if scale is None and not self._mass_scaled:
            return  # mj_setConst is not free: only when something changes
        m = self.m
        f = np.ones(len(self.nominal_mass)) if scale is None else np.asarray(scale, dtype=float)
        m.body_mass[self._bodies] = f * np.asarray(self.nominal_mass)
        m.body_inertia[self._bodies] = f[:, None] * self._nominal_inertia
        mujoco.mj_setConst(m, self.d)  # overwrites the data's state: restore() follows
        self._mass_scaled = scale is not None

    def restore(self) -> None:
        """Back to the settled start state; grounds at their saved places (the field at floor 0)."""
        m, d = self.m, self.d
        # the saved state holds the grounds' places too (mocap bodies)
        mujoco.mj_setState(m, d, self.start_state, mujoco.mjtState.mjSTATE_INTEGRATION)
        self._queued = None
        if self.n_floors:
            self.floor = 0
        self._push = None
        self._diverged = False
        mujoco.mj_forward(m, d)

    def set_floor(self, index: int) -> tuple[float, float]:
        """Shift the per-reset field to floor ``index`` (after :meth:`restore`); its offset (m)."""
        if not self.n_floors:
            raise RuntimeError("set_floor needs terrain='rough' with terrain_seed=None")
        index = int(index) % self.n_floors
        dx, dy = floor_offset(index)
        self.d.mocap_pos[self._mocap["ground"]] = (dx, dy, self._field_z)
        mujoco.mj_forward(self.m, self.d)
        self.floor = index
        return dx, dy

    def set_flat_floor(self) -> None:
        """Walk this reset on flat ground: field and pad away, the plane at the pad's height."""
        if "ground_flat" not in self._mocap:
            raise RuntimeError("set_flat_floor needs MuJoCoSim(flat_resets=True)")
        pos, at = self.d.mocap_pos, self._mocap
        pos[at["ground"]] = _AWAY
        pos[at["ground_pad"]] = _AWAY
        pos[at["ground_flat"]] = (0.0, 0.0, self.ground_z)
        self.floor = None
        mujoco.mj_forward(self.m, self.d)

    def set_joint_angles(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Set all 22 joint angles (rad) and rates (rad/s) at once."""
        n = self.robot.n_joints
        d = self.d
        d.qpos[7 : 7 + n] = q
        d.qvel[6 : 6 + n] = 0.0 if qd is None else qd
        mujoco.mj_forward(self.m, d)

    # -- per cycle --------------------------------------------------------------------

    def joint_lists(self) -> tuple[list[float], list[float]]:
        """Joint angles (rad) and rates (rad/s) as lists, JOINT_NAMES order."""
        d = self.d
        return d.qpos[7 : self._qend].tolist(), d.qvel[6 : self._vend].tolist()

    def contacts(self) -> tuple[float, float, bool]:
        """Foot normal forces (N, the sole touch sensors); whether another body touches ground."""
        d = self.d
        left, right = d.sensordata[self._touch].tolist()
        if d.ncon:
            kind = self._kind  # ground 1, a robot body but the feet 2: a pair summing to 3
            for g1, g2 in d.contact.geom.tolist():
                if kind[g1] + kind[g2] == 3:
                    return left, right, True
        return left, right, False

    def base(self) -> tuple[tuple, tuple, tuple, tuple]:
        """Torso position (m), quaternion (x, y, z, w), linear and angular velocity (world)."""
        qp, qv = self.d.qpos, self.d.qvel
        if self._diverged:
            nan = float("nan")
            return (nan, nan, nan), (0.0, 0.0, 0.0, 1.0), (nan, nan, nan), (nan, nan, nan)
        w, x, y, z = qp[3:7].tolist()
        wx, wy, wz = qv[3:6].tolist()  # body frame: rotate to the world
        ang = (
            (1 - 2 * (y * y + z * z)) * wx + 2 * (x * y - w * z) * wy + 2 * (x * z + w * y) * wz,
            2 * (x * y + w * z) * wx + (1 - 2 * (x * x + z * z)) * wy + 2 * (y * z - w * x) * wz,
            2 * (x * z - w * y) * wx + 2 * (y * z + w * x) * wy + (1 - 2 * (x * x + y * y)) * wz,
        )
        return tuple(qp[0:3].tolist()), (x, y, z, w), tuple(qv[0:3].tolist()), ang

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """Send all joint angular velocity commands (rad/s): the actuators' controls.

        With ``command_delay=1`` the controls set now are the last cycle's command
        (zero after a restore), as SimSpark applies a command one cycle after it was sent.
        """
        if self._delay:
            now = np.zeros(len(velocity)) if self._queued is None else self._queued
            self._queued = np.array(velocity, dtype=float)
            velocity = now
        self.d.ctrl[:] = velocity

    def push(self, force: tuple[float, float, float]) -> None:
        """Apply ``force`` (N, world frame) at the torso centre during the next physics step."""
        self._push = (float(force[0]), float(force[1]), float(force[2]))

    def advance(self, substeps: int | None = None) -> None:
        """Run the physics substeps of one control cycle."""
        m, d = self.m, self.d
        n = self.substeps if substeps is None else substeps
        t0 = d.time
        if self._push is not None and n > 0:
            d.xfrc_applied[self._torso, :3] = self._push
            mujoco.mj_step(m, d)
            d.xfrc_applied[self._torso, :3] = 0.0
            self._push = None
            n -= 1
        if n > 0:
            mujoco.mj_step(m, d, n)
        if d.time < t0:  # MuJoCo reset the data after a blow-up (its time with it)
            self._diverged = True

    # -- views and the end --------------------------------------------------------------

    def frame(self, width: int, height: int) -> np.ndarray:
        """One RGB frame of the robot seen from its right front (MuJoCo's offscreen renderer)."""
        if width > _OFFSCREEN[0] or height > _OFFSCREEN[1]:
            raise ValueError(f"MuJoCo frames are at most {_OFFSCREEN[0]} x {_OFFSCREEN[1]} px")
        if self._renderer is None or self._renderer_size != (width, height):
            self._renderer = _renderer(self.m, width, height)
            self._renderer_size = (width, height)
            self._camera = mujoco.MjvCamera()
            cam = self._camera
            # PyBullet's view: from the robot's right front, looking down 12 degrees
            cam.distance, cam.azimuth, cam.elevation = 1.0, 120.0, -12.0
        pos = self.d.qpos[0:3]
        self._camera.lookat[:] = (pos[0], pos[1], 0.25)
        self._renderer.update_scene(self.d, self._camera)
        return self._renderer.render().copy()

    def sync_view(self) -> None:
        """Update the passive viewer (``gui=True``)."""
        if self._viewer is not None:
            self._viewer.sync()

    def motor_torques(self) -> np.ndarray:
        """The torque (N m) each joint motor applied in the last physics step."""
        return self.d.actuator_force.copy()

    def self_contacts(self) -> list[tuple[str, str, float]]:
        """Contacts between two of the robot's own bodies now: ``(body, body, normal force N)``."""
        m, d = self.m, self.d
        out = []
        force = np.zeros(6)
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if self._is_robot[g1] and self._is_robot[g2]:
                mujoco.mj_contactForce(m, d, i, force)
                b1 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g1]))
                b2 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g2]))
                out.append((b1, b2, float(force[0])))
        return out

    def close(self) -> None:
        """Free the renderer and viewer (idempotent); the model and data go with the object."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def _renderer(m: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """An offscreen renderer; one clear error when no OpenGL backend can be had."""
    try:
        return mujoco.Renderer(m, height=height, width=width)
    except Exception as e:  # the GL libraries' errors vary by backend
        gl = os.environ.get("MUJOCO_GL", "(unset)")
        raise RuntimeError(
            f"MuJoCo cannot render offscreen with MUJOCO_GL={gl}: {e}. Set MUJOCO_GL=egl "
            "(or osmesa) before mujoco is first imported, and install EGL or OSMesa "
            "(Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri, or libosmesa6)"
        ) from e
