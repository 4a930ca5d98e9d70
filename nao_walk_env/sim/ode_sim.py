"""The SimSpark Nao in ODE, configured as rcssserver3d configures it: the paper's physics.

:class:`OdeSim` builds the robot from the shipped ``nao.urdf`` (written by
``urdf/generate_nao_urdf.py`` from the same tables as ``nao.xml``) in an ODE
world held by the C extension ``nao_walk_env._ode`` (built at install against
Debian's ``libode-dev``). The collide-and-contact loop and the step run in C.

SimSpark's settings (:data:`SIMSPARK`; each value with the source file it was
read from in ``docs/reference/simspark_physics.md``):

- one ``dWorldStep`` (ODE's direct LCP solver, never QuickStep) of 20 ms per
  agent cycle; gravity 9.81; world CFM 1e-5, ERP ODE's default 0.2; contact
  surface layer 1 mm; auto-disable on;
- contacts: at most 4 per geom pair; soft ERP 0.4, soft CFM 1e-4 (the Nao's and
  the field's values mixed as SimSpark mixes them); **no Coulomb limit**
  (mu = infinity) but force-dependent slip 5e-3 (m/s)/N in both directions;
  no self-collision (inner collision disabled);
- every hinge a velocity servo (``dParamVel``) with ``dParamFMax`` 10 N m,
  the command clamped to 6.1395447 rad/s (the ankles' to 6.1395) and held for
  the whole cycle, joint CFM 1e-8, stops with ERP 0.8, CFM 1e-8, bounce 1,
  fudge factor 1e-5; a non-zero command wakes the joint's child body;
- the colliders of the URDF plus the neck's capsule (SimSpark's neck collides);
- **a command acts one cycle late** (``command_delay=1``): SimSpark applies the
  actions received before it sends the percepts and steps, so a command sent in
  reply to the state after step k drives step k + 2;
- drag on every body: F = -0.01 v and T = -0.01 w.

The interface's ``friction``: None (the default on this engine) is SimSpark's
contact, no Coulomb limit; a number sets a finite Coulomb coefficient on top of
the slip (so ``randomize_friction`` still draws something physical). Frames are
drawn by PyBullet's TinyRenderer from the ODE state (a mirror robot posed each
frame): ``engine="ode"`` renders without a GPU or an OpenGL context.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.robots import stance_pose
from nao_walk_env.sim.base import (
    DEFAULT_TORQUE_LIMIT,
    FOOT_LINKS,
    GRAVITY,
    SETTLE_SECONDS,
    START_HIP_HEIGHT,
    TERRAIN_CELL,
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

try:
    from nao_walk_env import _ode
except ImportError as e:  # the binding names the install line (nao_walk_env.sim.binding)
    raise ImportError(
        "engine='ode' needs ODE and nao-walk's _ode extension built against it: "
        "apt-get install libode-dev, then reinstall nao-walk (pip install -e . or pip install .)",
        name="ode",
    ) from e

#: rcssserver3d's ODE settings (docs/reference/simspark_physics.md names each source).
#: (The step, 0.02 s, one ``dWorldStep`` per 20 ms cycle, is ``time_step`` x ``substeps``:
#: the env's ``control_dt`` and ``physics_substeps``, 1 on this engine.)
SIMSPARK: dict[str, float | int] = {
    "erp": 0.2,  # world ERP: never set, ODE's default
    "cfm": 1e-5,  # world CFM
    "surface_layer": 0.001,  # m
    "max_contacts": 4,  # per geom pair
    "soft_erp": 0.4,  # the Nao's 0.6 and the field's 0.2, averaged
    "soft_cfm": 1e-4,  # the Nao's (the field's flag is misspelled)
    "slip": 5e-3,  # (m/s)/N, force-dependent slip in both directions
    "bounce": 0.0,
    "fmax": 10.0,  # N m, every hinge
    "vmax": 6.1395447,  # rad/s, the effector clamp (pi 351.77 / 180)
    "vmax_ankle": 6.1395,  # rad/s, the 4 ankle joints' (naorobottypes.rb, type 0)
    "joint_cfm": 1e-8,
    "stop_erp": 0.8,
    "stop_cfm": 1e-8,
    "stop_bounce": 1.0,
    "fudge_factor": 1e-5,
    "drag": 0.01,  # N s/m and N m s/rad, every body
    "command_delay": 1,  # cycles
    "auto_disable": 1,
}
#: The ankle joints, whose clamp SimSpark writes as 6.1395 (the others' 6.1395447).
ANKLE_JOINTS = ("llj5", "llj6", "rlj5", "rlj6")
#: SimSpark's colliders the URDF leaves out: the neck's capsule (radius, length, m),
#: along its link's z axis at the link's centre (``naoneckhead.rsg``).
NECK_CAPSULE = (0.015, 0.08)
#: Depth (m) of a heightfield's solid base below its lowest point.
_HFIELD_BASE = 0.05
_AWAY = (1000.0, 1000.0, -10.0)


@dataclass
class _Link:
    name: str
    mass: float
    inertia: tuple[float, ...]  # ixx, iyy, izz, ixy, ixz, iyz
    com: np.ndarray  # inertial origin in the link frame (m)
    colliders: list[tuple[str, tuple[float, ...], np.ndarray]] = field(default_factory=list)


@dataclass
class _Joint:
    name: str
    parent: str
    child: str
    origin: np.ndarray  # child frame in the parent frame at q = 0 (m; every rpy is 0)
    axis: np.ndarray
    low: float
    high: float


def _vec(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in (text or "0 0 0").split()])


def parse_urdf(path: str) -> tuple[list[_Link], list[_Joint]]:
    """Links (torso first, then each joint's child in joint order) and joints of a URDF.

    Only what this model uses: box and sphere colliders, revolute joints, frames
    without rotation (the generator writes every ``rpy`` as 0; checked here).
    """
    root = ET.parse(path).getroot()
    links: dict[str, _Link] = {}
    for el in root.findall("link"):
        inertial = el.find("inertial")
        origin = inertial.find("origin")
        if origin is not None and _vec(origin.get("rpy")).any():
            raise ValueError(f"{path}: link {el.get('name')}: a rotated inertial frame")
        i = inertial.find("inertia").attrib
        link = _Link(
            el.get("name"),
            float(inertial.find("mass").get("value")),
            tuple(float(i[k]) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")),
            _vec(None if origin is None else origin.get("xyz")),
        )
        for col in el.findall("collision"):
            o = col.find("origin")
            if o is not None and _vec(o.get("rpy")).any():
                raise ValueError(f"{path}: link {link.name}: a rotated collider")
            at = _vec(None if o is None else o.get("xyz"))
            geom = col.find("geometry")[0]
            if geom.tag == "box":
                link.colliders.append(("box", tuple(_vec(geom.get("size"))), at))
            elif geom.tag == "sphere":
                link.colliders.append(("sphere", (float(geom.get("radius")),), at))
            else:
                raise ValueError(f"{path}: link {link.name}: collider {geom.tag} not supported")
        links[link.name] = link
    joints = []
    for el in root.findall("joint"):
        if el.get("type") != "revolute":
            raise ValueError(f"{path}: joint {el.get('name')} is not revolute")
        o, lim = el.find("origin"), el.find("limit")
        if _vec(o.get("rpy")).any():
            raise ValueError(f"{path}: joint {el.get('name')}: a rotated frame")
        joints.append(
            _Joint(
                el.get("name"),
                el.find("parent").get("link"),
                el.find("child").get("link"),
                _vec(o.get("xyz")),
                _vec(el.find("axis").get("xyz")),
                float(lim.get("lower")),
                float(lim.get("upper")),
            )
        )
    order = [joints[0].parent] + [j.child for j in joints]
    return [links[n] for n in order], joints


def _qmul(a: tuple, b: tuple) -> tuple:
    """Quaternion product a b, (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _rotate(q: tuple, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class OdeSim(Simulation):
    """ODE world with the Nao on flat or rough ground, configured as SimSpark's.

    :param time_step: physics time step (s); SimSpark: 0.02, one step per cycle.
    :param substeps: physics steps per control cycle; SimSpark: 1.
    :param solver_iterations: not used (``dWorldStep`` is a direct solver); kept
        so every binding takes the same keywords.
    :param torque_limit: every hinge's ``dParamFMax`` (N m); SimSpark: 10.
    :param friction: None: SimSpark's contact (no Coulomb limit); a number: that
        Coulomb coefficient (with the slip).
    :param terrain: ``"flat"`` or ``"rough"`` (an ODE heightfield of the same heights).
    :param terrain_amplitude: height range of the rough floors (m).
    :param terrain_seed: an int: one fixed floor; None: the shifted per-reset field.
    :param flat_resets: with the per-reset field, also a flat floor for flat resets.
    :param self_collision: must be False: SimSpark collides none of a robot's bodies.
    :param gui: not available on this engine (ValueError if True).
    :param command_delay: cycles between a command and the step it drives (SimSpark: 1).
    :param settings: overrides of :data:`SIMSPARK` (for calibration studies).
    :param model: the model file's stem (:data:`~nao_walk_env.sim.base.MODEL_STEMS`:
        ``nao``, or ``nao_2008``, the paper's era's 3 cm foot).
    """

    engine = "ode"

    def __init__(
        self,
        time_step: float = 0.02,
        substeps: int = 1,
        solver_iterations: int = 50,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        friction: float | None = None,
        terrain: str = "flat",
        terrain_amplitude: float = 0.02,
        terrain_seed: int | None = 0,
        flat_resets: bool = False,
        self_collision: bool = False,
        gui: bool = False,
        command_delay: int | None = None,
        settings: dict | None = None,
        model: str = "nao",
    ) -> None:
        if gui:
            raise ValueError("engine='ode' has no viewer: use render_mode='rgb_array'")
        if self_collision:
            raise ValueError(
                "engine='ode' is SimSpark's physics, which collides none of a robot's own "
                "bodies: use NaoWalk-v1 (self_collision=False)"
            )
        s = merge_settings(SIMSPARK, settings, "ode")
        if command_delay is not None:
            s["command_delay"] = int(command_delay)
        self.settings = s
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        self.self_collision = False
        self.model = model
        self.w = _ode.World(
            step=self.time_step,
            gravity=-GRAVITY,
            erp=float(s["erp"]),
            cfm=float(s["cfm"]),
            surface_layer=float(s["surface_layer"]),
            drag_linear=float(s["drag"]),
            drag_angular=float(s["drag"]),
            max_contacts=int(s["max_contacts"]),
            command_delay=int(s["command_delay"]),
            auto_disable=bool(s["auto_disable"]),
        )
        self._terrain = (terrain, float(terrain_amplitude), terrain_seed, bool(flat_resets))
        self._mirror = None
        self._flat = False
        self._build_robot(str(model_path(f"{model}.urdf")))
        self._build_grounds(*self._terrain)
        self.set_torque_limit(torque_limit)
        self.set_friction(friction)
        self.command(np.zeros(len(JOINT_NAMES)))
        self.start_state = self._settle()

    # -- construction -----------------------------------------------------------------

    def _build_robot(self, path: str) -> None:
        """Bodies at their centres of mass in the zero pose (every frame unrotated), hinges."""
        links, joints = parse_urdf(path)
        if [j.name for j in joints] != list(JOINT_NAMES):
            raise RuntimeError(f"{path}: joints not in JOINT_NAMES order")
        frame = {links[0].name: np.zeros(3)}  # link frame origins at q = 0 (world)
        for j in joints:
            frame[j.child] = frame[j.parent] + j.origin
        self._links = links
        self._index = {link.name: k for k, link in enumerate(links)}
        self._com = [link.com for link in links]
        self.nominal_mass = [link.mass for link in links]
        self._nominal_inertia = [link.inertia for link in links]
        for k, link in enumerate(links):
            at = frame[link.name] + link.com
            b = self.w.add_body(at.tolist(), link.mass, link.inertia)
            assert b == k
            foot = FOOT_LINKS.index(link.name) + 1 if link.name in FOOT_LINKS else 0
            for kind, size, where in link.colliders:
                offset = (where - link.com).tolist()  # ODE bodies sit at their centres of mass
                if kind == "box":
                    self.w.add_box(k, list(size), offset, foot)
                else:
                    self.w.add_sphere(k, size[0], offset)
            if link.name == "neck":
                self.w.add_capsule(k, *NECK_CAPSULE, (-link.com).tolist())
        s = self.settings
        for j in joints:
            self.w.add_hinge(
                self._index[j.child],
                self._index[j.parent],
                frame[j.child].tolist(),
                j.axis.tolist(),
                j.low,
                j.high,
                float(s["fmax"]),
                float(s["joint_cfm"]),
                float(s["stop_erp"]),
                float(s["stop_cfm"]),
                float(s["stop_bounce"]),
                float(s["fudge_factor"]),
                float(s["vmax_ankle"] if j.name in ANKLE_JOINTS else s["vmax"]),
            )
        self._joints = [
            (self._index[j.parent], self._index[j.child], j.origin, j.axis) for j in joints
        ]
        self.joint_low = np.array([j.low for j in joints])
        self.joint_high = np.array([j.high for j in joints])

    def _build_grounds(self, terrain: str, amplitude: float, seed: int | None, flat: bool) -> None:
        """The grounds as ODE geoms without bodies, placed as the other bindings place theirs."""
        self.ground_z = 0.0
        self.n_floors = 0
        self.floor: int | None = None
        self._grounds: dict[str, tuple[int, tuple[float, float, float]]] = {}
        if terrain == "flat":
            self._grounds["ground"] = (self.w.add_plane(0.0), (0.0, 0.0, 0.0))
        elif terrain != "rough":
            raise ValueError(f"unknown terrain {terrain!r}: expected 'flat' or 'rough'")
        elif seed is not None:
            heights = fixed_heights(seed, amplitude)
            # placed as PyBullet's: centred on its mid height, lifted by amplitude / 2
            z0 = 0.5 * amplitude - 0.5 * float(heights.min() + heights.max())
            self._grounds["ground"] = (self._heightfield(heights), (0.0, 0.0, z0))
            self.ground_z = amplitude
        else:
            self._grounds["ground"] = (self._heightfield(field_heights(amplitude)), (0.0, 0.0, 0.0))
            half = TERRAIN_PAD_HALF
            pad = self.w.add_box(-1, [2 * half, 2 * half, 0.1], [0.0, 0.0, amplitude - 0.05])
            self._grounds["ground_pad"] = (pad, (0.0, 0.0, amplitude - 0.05))
            self.n_floors = n_field_floors()
            self.ground_z = amplitude
            if flat:
                self._grounds["ground_flat"] = (self.w.add_plane(-10.0), (0.0, 0.0, -10.0))
        if flat and not self.n_floors:
            raise ValueError("flat_resets needs the per-reset rough field (terrain_seed=None)")
        self._place_grounds()

    def _heightfield(self, heights: np.ndarray) -> int:
        ny, nx = heights.shape
        data = np.ascontiguousarray(heights, dtype=np.float64).tobytes()
        return self.w.add_heightfield(data, nx, ny, TERRAIN_CELL, _HFIELD_BASE)

    def _place_grounds(self) -> None:
        """Every ground at its first place: the field at floor 0, the flat plane parked below."""
        for geom, (x, y, z) in self._grounds.values():
            self.w.place_ground(geom, x, y, z, True)
        if "ground_flat" in self._grounds:
            self.w.place_ground(self._grounds["ground_flat"][0], 0.0, 0.0, -10.0, False)
        self._flat = False
        if self.n_floors:
            self.set_floor(0)

    def _settle(self) -> bytes:
        """Stand the robot on the ground in the start pose, let it come to rest, save."""
        q0 = stance_pose(START_HIP_HEIGHT)
        z = self.ground_z + START_HIP_HEIGHT + TORSO_ABOVE_HIP + 0.001
        self.w.set_body(0, [0.0, 0.0, z], [0.0, 0.0, 0.0, 1.0], [0.0] * 3, [0.0] * 3)
        self.set_joint_angles(q0)
        for _ in range(int(round(SETTLE_SECONDS / (self.time_step * self.substeps)))):
            q, _ = self.joint_states()
            self.command(np.clip(20.0 * (q0 - q), -6.0, 6.0))
            self.advance()
        return self.w.get_state()

    # -- per reset --------------------------------------------------------------------

    def set_friction(self, friction: float | None) -> None:
        """None: SimSpark's contact (no Coulomb limit, slip); a number: that Coulomb coefficient."""
        s = self.settings
        mu = math.inf if friction is None else float(friction)
        self.friction = friction
        self.w.set_surface(
            mu, float(s["soft_erp"]), float(s["soft_cfm"]), float(s["slip"]), float(s["bounce"])
        )

    def set_torque_limit(self, torque: float) -> None:
        """Every hinge's ``dParamFMax`` (N m)."""
        self.torque = np.full(len(JOINT_NAMES), float(torque))
        self.w.set_fmax(float(torque))

    def set_mass_scale(self, scale: np.ndarray | None) -> None:
        """Scale each body's mass and inertia by ``scale[body]`` (None: nominal)."""
        pairs = zip(self.nominal_mass, self._nominal_inertia, strict=True)
        for k, (m, inertia) in enumerate(pairs):
            f = 1.0 if scale is None else float(scale[k])
            self.w.set_mass(k, f * m, [f * v for v in inertia])

    def restore(self) -> None:
        """Back to the settled start state; the grounds at their places (the field at floor 0)."""
        self.w.set_state(self.start_state)
        self._place_grounds()

    def set_floor(self, index: int) -> tuple[float, float]:
        """Shift the per-reset field to floor ``index`` (after :meth:`restore`); its offset (m)."""
        if not self.n_floors:
            raise RuntimeError("set_floor needs terrain='rough' with terrain_seed=None")
        index = int(index) % self.n_floors
        dx, dy = floor_offset(index)
        self.w.place_ground(self._grounds["ground"][0], dx, dy, 0.0, True)
        self.floor = index
        return dx, dy

    def set_flat_floor(self) -> None:
        """Walk this reset on flat ground: field and pad away, the plane at the pad's height."""
        if "ground_flat" not in self._grounds:
            raise RuntimeError("set_flat_floor needs OdeSim(flat_resets=True)")
        for name in ("ground", "ground_pad"):
            self.w.place_ground(self._grounds[name][0], *_AWAY, False)
        self.w.place_ground(self._grounds["ground_flat"][0], 0.0, 0.0, self.ground_z, True)
        self.floor = None
        self._flat = True

    def set_joint_angles(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Set all 22 joint angles (rad) and rates (rad/s); the torso keeps its pose and motion.

        Forward kinematics down the tree: ODE has no joint coordinates to set.
        """
        n = len(self._links)
        qd = np.zeros(len(q)) if qd is None else np.asarray(qd, dtype=float)
        pos, orn, lin, ang = self.w.base()  # torso: its frame is its centre of mass
        frames = [None] * n  # (origin, quaternion, linear velocity of the origin, angular)
        frames[0] = (np.array(pos), orn, np.array(lin), np.array(ang))
        for k, (parent, child, origin, axis) in enumerate(self._joints):
            p0, r0, v0, w0 = frames[parent]
            half = 0.5 * float(q[k])
            s = math.sin(half)
            rot = _qmul(r0, (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(half)))
            p1 = p0 + _rotate(r0, origin)
            w1 = w0 + _rotate(r0, axis) * float(qd[k])
            v1 = v0 + np.cross(w0, p1 - p0)
            frames[child] = (p1, rot, v1, w1)
            com = p1 + _rotate(rot, self._com[child])
            vcom = v1 + np.cross(w1, com - p1)
            self.w.set_body(child, com.tolist(), list(rot), vcom.tolist(), w1.tolist())

    # -- per cycle --------------------------------------------------------------------

    def joint_lists(self) -> tuple[list[float], list[float]]:
        """Joint angles (rad) and rates (rad/s) as lists, JOINT_NAMES order."""
        return self.w.joint_lists()

    def contacts(self) -> tuple[float, float, bool]:
        """Foot normal forces (N) of the last step's contacts; whether another body touched."""
        return self.w.contacts()

    def base(self) -> tuple[tuple, tuple, tuple, tuple]:
        """Torso position (m), quaternion (x, y, z, w), linear and angular velocity (world).

        A diverged state (ODE gives no warning) is non-finite and ends the trial.
        """
        return self.w.base()

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """Joint velocity targets (rad/s); with ``command_delay=1`` they drive the next cycle."""
        self.w.command(velocity if type(velocity) is list else velocity.tolist())

    def push(self, force: tuple[float, float, float]) -> None:
        """Apply ``force`` (N, world frame) at the torso centre during the next physics step."""
        self.w.set_push(float(force[0]), float(force[1]), float(force[2]))

    def advance(self, substeps: int | None = None) -> None:
        """Run the physics steps of one control cycle."""
        self.w.step(self.substeps if substeps is None else substeps)

    # -- views and the end --------------------------------------------------------------

    def frame(self, width: int, height: int) -> np.ndarray:
        """One RGB frame: the ODE state drawn by a PyBullet mirror's TinyRenderer."""
        mirror = self._mirror_sim()
        import pybullet as p

        pos, orn, _, _ = self.w.base()
        if self.n_floors:
            mirror.restore()
            if self._flat:
                mirror.set_flat_floor()
            else:
                mirror.set_floor(self.floor or 0)
        p.resetBasePositionAndOrientation(mirror.robot, pos, orn, physicsClientId=mirror.cid)
        q, _ = self.joint_states()
        mirror.set_joint_angles(q)
        return mirror.frame(width, height)

    def _mirror_sim(self):
        if self._mirror is None:
            from nao_walk_env.sim.pybullet_sim import PyBulletSim

            terrain, amplitude, seed, flat = self._terrain
            self._mirror = PyBulletSim(
                terrain=terrain,
                terrain_amplitude=amplitude,
                terrain_seed=seed,
                flat_resets=flat,
                self_collision=False,
                model=self.model,
            )
        return self._mirror

    def motor_torques(self) -> np.ndarray:
        """The torque (N m) about each hinge's axis in the last step (servo and stops)."""
        return np.array(self.w.motor_torques())

    def self_contacts(self) -> list[tuple[str, str, float]]:
        """None ever: SimSpark's robot bodies do not collide with each other."""
        return []

    def physics_settings(self) -> dict:
        """The settings as ODE holds them, read back from the world (the settings tests)."""
        return self.w.settings()

    def close(self) -> None:
        """Free the render mirror (idempotent); the ODE world goes with the object."""
        if self._mirror is not None:
            self._mirror.close()
            self._mirror = None
