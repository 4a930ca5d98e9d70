"""SimSpark (rcssserver3d 0.7) behind nao-walk's ``Simulation`` interface.

:class:`SimSparkSim` implements :class:`nao_walk_env.sim.base.Simulation` on top of
``agent.py`` (the standard-library agent and monitor client beside this file), so
that the project's own trial loop (:class:`nao_walk_env.trial.Trial`) and controller
(:class:`nao_walk_env.controller.CPGController`) run unchanged against the real
server. One :meth:`SimSparkSim.advance` is one synced server cycle: the commands go
out with ``(syn)`` and the next percept comes back (one 20 ms ``dWorldStep``).

What each reading is (all in :data:`nao_walk_env.joints.JOINT_NAMES` order, SI units):

- **joint angles**: the ``HJ`` perceptors, degrees to radians. Our URDF keeps the
  server's positive directions, and JOINT_NAMES are the perceptor names.
  SimSpark sends angles with 2 decimals (0.01 deg).
- **joint rates**: SimSpark sends none. The backward difference of the angles over
  the 20 ms cycle. ODE's step moves each body with its new velocity, so the backward
  difference is the rate after the step that ``OdeSim`` reads, up to the 0.01 deg
  rounding of the angles.
- **foot forces**: the ``FRP`` perceptors ``lf``/``rf``. Each is the summed contact
  force on the foot in the foot's frame. It is rotated to the world by the foot's
  rotation from the monitor, and its vertical (world z) component is used. On flat
  ground that is what ``OdeSim`` sums: the contact forces along the contact normal.
  No ``FRP`` means no contact, so 0 N.
- **other contact** (a body other than the feet on the ground): the agent percepts
  carry no touch sensor but the feet's. It is found from the geometry instead. The
  monitor's scene graph holds every body's pose. Each non-foot collider of
  ``nao.urdf`` (SimSpark's: torso box, head sphere, arm, thigh and shank boxes, each
  centred on its body) counts as touching when its lowest point is below the field
  plane z = 0. The pose used is the one before the last step, which is what the
  step's collision pass saw (``OdeSim`` reports the contact joints of the last
  step). The neck's small capsule is left out: it has no mesh in the monitor
  stream, and it lies inside the torso box and head sphere.
- **torso**: position and rotation from the monitor (the torso body's node). The
  quaternion is computed from the rotation matrix, turned into nao.urdf's frame
  convention (SimSpark's body frames have y forward and x to the right, a quarter turn
  about z from ours: :data:`SIMSPARK_TO_URDF`). The linear velocity is the backward
  difference of the positions over the cycle. The angular velocity is the ``GYR``
  rate (deg/s, torso frame: ``R^T w``, gyrorateperceptor.cpp) in radians, rotated to
  the world by the torso's rotation.
- **commands**: the hinge effectors (``he1``, ``lae1``, ``lle1`` ... from
  ``agent.PERCEPTOR_TO_EFFECTOR``) take velocities in rad/s. The server clamps them
  to 6.1395 rad/s and keeps each one until the next.

The monitor's precision. A monitor diff (``RDS``) carries a transform only once one of
its entries has moved more than 0.005 since it was last sent (``SparkMonitor``), so
poses from diffs lag by up to 5 mm. Before every cycle the adapter sends the trainer
command ``(reqfullstate)``, and each monitor message is then a full scene with every
transform to 6 significant digits (10 kB a cycle; about 4 ms of parsing).

Timing. The server sends the percept of the state after step n in cycle n + 1,
after it has applied the actions that cycle received. So a command sent in reply
to a percept drives the step after next. ``OdeSim`` models the same thing with
``command_delay=1``. The monitor stream runs one cycle ahead of the percepts. In
PlayOn both carry the game time: the percept's ``GS (t)`` and the monitor's
``(time t)``. Each percept is paired with the monitor message of the same time.
This was measured in ``compare.py`` (``timing_check``, on the default gait). The
rotation rate between the paired monitor poses of two cycles matches the later
cycle's gyro to 0.0003 rad/s on average, about the gyro's 0.01 deg/s resolution.
Paired one cycle off, the mean error is 1.1 rad/s, against a mean rate of 1.6 rad/s.
The trial runs in PlayOn for that reason: in BeforeKickOff the game time stays at 0.

Start of a trial (:meth:`SimSparkSim.restore`). SimSpark cannot restore a state,
so every trial starts a fresh server. The steps:

1. Sync mode, no real-time timer, and beam noise off (``agent.start_server(...,
   beam_noise=False)``; the stock 0.05 m and 10 deg make every start different).
2. Connect and do :data:`SYNC_CYCLES` idle cycles, so the server is in lock-step
   (it waits for ``(syn)`` only after an agent's 5th percept).
3. Beam to :data:`BEAM` in BeforeKickOff. The server puts the torso at
   (x, y, 0.4) (``AgentRadius``), upright and facing +x, with every body at rest
   and the joints where they were: the zero pose the robot is created in.
4. :data:`IDLE_CYCLES` cycles with no command. The robot drops 1.6 cm and comes to
   rest, and ODE's auto-disable freezes it.
5. ``(playMode PlayOn)``, then :data:`PLAYON_CYCLES` more idle cycles.
6. A P controller brings the joints to ``stance_pose(START_HIP_HEIGHT)``:
   ``clip(20 (q0 - q), -6, 6)`` for 1 s (50 cycles), as ``OdeSim._settle`` does.

The trial starts from there. Only a flat floor is possible, with no pushes, no mass
scaling, SimSpark's torque limit (10 N m) and SimSpark's friction (no Coulomb limit,
force-dependent slip). What SimSpark cannot do raises ``NotImplementedError``.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.robots import stance_pose
from nao_walk_env.sim.base import (
    DEFAULT_TORQUE_LIMIT,
    SETTLE_SECONDS,
    START_HIP_HEIGHT,
    Simulation,
    model_path,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import agent as _agent  # noqa: E402 (agent.py beside this file, standard library only)

#: Where the server is installed (``build.sh``'s prefix); ``$RCSSSERVER3D`` names
#: the server binary instead (its prefix is two folders up).
DEFAULT_PREFIX = "/work/simspark/prefix"
#: SimSpark's agent cycle and physics step (s).
CYCLE = 0.02
#: Beam target (x, y, heading in degrees). Far from the ball at the centre spot:
#: a 5 m walk ends at x = -3.
BEAM = (-8.0, 0.0, 0.0)
#: Torso height (m) the beam puts the robot at (soccer variable ``AgentRadius``).
BEAM_HEIGHT = 0.4
#: Idle cycles before the beam, so the server runs in lock-step with the agent.
SYNC_CYCLES = 8
#: Idle cycles after the beam, in BeforeKickOff: the drop to the floor and rest.
IDLE_CYCLES = 40
#: Idle cycles after switching to PlayOn, before the P controller starts.
PLAYON_CYCLES = 2
#: The P controller of the start (the gain in 1/s, the clip in rad/s), as OdeSim._settle.
SETTLE_GAIN, SETTLE_CLIP = 20.0, 6.0
#: Monitor mesh (file stem without the robot type's digit) -> link of nao.urdf.
MESH_LINKS = {
    "naobody": "torso",
    "naohead": "head",
    "lupperarm": "l_upperarm",
    "llowerarm": "l_lowerarm",
    "rupperarm": "r_upperarm",
    "rlowerarm": "r_lowerarm",
    "lthigh": "l_thigh",
    "lshank": "l_shank",
    "lfoot": "l_foot",
    "rthigh": "r_thigh",
    "rshank": "r_shank",
    "rfoot": "r_foot",
}
FOOT_FRP = (("lf", "l_foot"), ("rf", "r_foot"))
#: A vector in nao.urdf's body frames (x forward, y left) to SimSpark's (y forward, x
#: right): a quarter turn about z. A body's rotation in our frames is
#: ``R_simspark @ SIMSPARK_TO_URDF`` (the beam turns the torso to ``Rz(-90 deg)``,
#: facing +x: our identity).
SIMSPARK_TO_URDF = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
#: Snapshots of the monitor stream kept (by game time).
KEEP_SNAPSHOTS = 8


# --------------------------------------------------------------------------
# The percept -> state arithmetic (pure functions, tested without a server)


def joint_angles_rad(joints_deg: dict[str, float]) -> list[float]:
    """``HJ`` angles (degrees, by perceptor name) as radians in JOINT_NAMES order.

    :raises KeyError: a joint missing from the percept.
    """
    return [math.radians(joints_deg[name]) for name in JOINT_NAMES]


def percept_value(x: float) -> float:
    """A value as a percept carries it: a float32, written with 2 decimals (``SexpParser``
    ``ListToString``: fixed, precision 2). Joint angles in degrees, forces in newtons."""
    return float(f"{float(np.float32(x)):.2f}")


def effector_value(v: float) -> float:
    """A velocity command as the server applies it: written here with 5 decimals
    (:meth:`SimSparkSim.advance`), read by the server into a float32."""
    return float(np.float32(float(f"{v:.5f}")))


def backward_rates(q: list[float], q_prev: list[float] | None, dt: float = CYCLE) -> list[float]:
    """Joint rates (rad/s): ``(q - q_prev) / dt``; zeros without a previous reading."""
    if q_prev is None:
        return [0.0] * len(q)
    return [(a - b) / dt for a, b in zip(q, q_prev, strict=True)]


def transform_matrix(slt: list[float]) -> np.ndarray:
    """A column-major 4 x 4 ``SLT`` (16 floats, translation in 12-14) as a row-major array."""
    return np.asarray(slt, dtype=float).reshape(4, 4).T


def quat_from_rotation(r: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (body to world).

    Shepperd's method: the largest of w, x, y, z is taken from the diagonal, the
    others from the off-diagonal sums, so it is accurate for every rotation.
    """
    m = np.asarray(r, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0:
        n = -n
    return (x / n, y / n, z / n, w / n)


def gyro_world(rotation: np.ndarray, gyr_deg: tuple[float, float, float] | None) -> tuple:
    """World-frame angular velocity (rad/s) from ``GYR`` (deg/s, torso frame: ``R^T w``)."""
    if gyr_deg is None:
        return (0.0, 0.0, 0.0)
    w = np.asarray(rotation, dtype=float) @ np.radians(np.asarray(gyr_deg, dtype=float))
    return (float(w[0]), float(w[1]), float(w[2]))


def foot_vertical_force(rotation: np.ndarray | None, force_foot: tuple | None) -> float:
    """World-vertical component (N) of an ``FRP`` force given in the foot's frame.

    ``force_foot`` None (no ``FRP``: no contact) gives 0. Without the foot's rotation,
    the foot-frame z component is used, which is the same for a flat foot.
    """
    if force_foot is None:
        return 0.0
    if rotation is None:
        return float(force_foot[2])
    return float(np.asarray(rotation, dtype=float)[2] @ np.asarray(force_foot, dtype=float))


def urdf_rotation(rotation_simspark: np.ndarray) -> np.ndarray:
    """A body's rotation (3 x 3, body to world) in nao.urdf's frame convention."""
    return np.asarray(rotation_simspark, dtype=float) @ SIMSPARK_TO_URDF


def lowest_point(world: np.ndarray, collider: tuple) -> float:
    """Lowest world z (m) of a collider centred on its body: ``("box", half sizes)``
    or ``("sphere", radius)``. ``world`` is the body's 4 x 4 pose in SimSpark's frame;
    the sizes are nao.urdf's (x forward)."""
    kind, size = collider
    z = float(world[2, 3])
    if kind == "sphere":
        return z - float(size)
    rot = urdf_rotation(world[:3, :3])
    return z - float(np.abs(rot[2]) @ np.asarray(size, dtype=float))


def urdf_tables(path: str | Path) -> dict:
    """Joint limits (JOINT_NAMES order), body masses and non-foot colliders of a URDF.

    :return: ``{"low", "high", "mass", "colliders"}``; ``colliders`` maps a link to
        ``[("box", half sizes) | ("sphere", radius)]``, each centred on the link's
        centre of mass (checked: SimSpark centres every collider on its body).
    """
    root = ET.parse(path).getroot()
    limits = {}
    for el in root.findall("joint"):
        lim = el.find("limit")
        limits[el.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
    mass, colliders = [], {}
    for el in root.findall("link"):
        inertial = el.find("inertial")
        mass.append(float(inertial.find("mass").get("value")))
        com_el = inertial.find("origin")
        com = np.zeros(3) if com_el is None else np.array(
            [float(v) for v in com_el.get("xyz", "0 0 0").split()])
        for col in el.findall("collision"):
            o = col.find("origin")
            at = np.zeros(3) if o is None else np.array(
                [float(v) for v in o.get("xyz", "0 0 0").split()])
            if not np.allclose(at, com):
                raise ValueError(f"{path}: link {el.get('name')}: collider off its centre")
            geom = col.find("geometry")[0]
            if geom.tag == "box":
                half = tuple(0.5 * float(v) for v in geom.get("size").split())
                colliders.setdefault(el.get("name"), []).append(("box", half))
            elif geom.tag == "sphere":
                colliders.setdefault(el.get("name"), []).append(
                    ("sphere", float(geom.get("radius"))))
    return {
        "low": np.array([limits[n][0] for n in JOINT_NAMES]),
        "high": np.array([limits[n][1] for n in JOINT_NAMES]),
        "mass": mass,
        "colliders": colliders,
    }


def mesh_link(mesh: str) -> str | None:
    """The link of a monitor mesh path (``models/lshank0.obj`` -> ``l_shank``), or None."""
    stem = os.path.basename(mesh).split(".")[0].rstrip("0123456789")
    return MESH_LINKS.get(stem)


def free_port() -> int:
    """A TCP port nothing listens on now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("", 0))
        return int(s.getsockname()[1])


def server_prefix() -> str | None:
    """The install prefix of rcssserver3d: ``$RCSSSERVER3D``'s (a binary under
    ``PREFIX/bin``), else :data:`DEFAULT_PREFIX`; None when the binary is absent."""
    env = os.environ.get("RCSSSERVER3D")
    if env:
        return str(Path(env).resolve().parents[1]) if os.path.isfile(env) else None
    if os.path.isfile(os.path.join(DEFAULT_PREFIX, "bin", "rcssserver3d")):
        return DEFAULT_PREFIX
    return None


# --------------------------------------------------------------------------
# The monitor: every body's pose, per game time


class BodyMonitor(_agent.MonitorClient):
    """agent.py's monitor client that also keeps, per message, every body's world pose.

    ``snapshots`` maps the message's game time (in cycles: ``round(t / 0.02)``) to
    ``{link: 4 x 4 world pose}``. In BeforeKickOff the game time stays 0, so only the
    latest message is kept under 0. ``latest`` is the last message's snapshot.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 3200, timeout: float = 10.0):
        super().__init__(host, port, timeout)
        self.reset_state()

    def reset_state(self) -> None:
        """No scene and no snapshots yet (also for a client fed by hand, without a socket)."""
        self.roots, self._torso_chains, self._buf, self.messages = [], [], bytearray(), 0
        self.snapshots: dict[int, dict[str, np.ndarray]] = {}
        self.latest: dict[str, np.ndarray] | None = None
        self.latest_time: float | None = None
        self._chains: list[tuple[str, list]] = []

    def _handle(self, msg: str) -> None:
        self.messages += 1
        exprs = _agent.parse_sexp(msg)
        header, game_time, scene = None, None, []
        for i, e in enumerate(exprs):
            if not (isinstance(e, list) and e):
                continue
            if e[0] in ("RSG", "RDS"):
                header = e[0]
                scene = exprs[i + 1] if i + 1 < len(exprs) else []
                break
            for item in e:  # the environment / game state header: ((time t) ...)
                if isinstance(item, list) and len(item) == 2 and item[0] == "time":
                    game_time = float(item[1])
        if header is None:
            return
        nodes = [e for e in scene if isinstance(e, list) and e and e[0] == "nd"]
        if header == "RSG":
            self.roots = [_agent._build(e) for e in nodes]
            self._find_bodies()
        else:
            for node, e in zip(self.roots, nodes, strict=False):
                _agent._apply_diff(node, e)
        snap = self.poses()
        self.latest, self.latest_time = snap, game_time
        if game_time is not None and snap:
            self.snapshots[round(game_time / CYCLE)] = snap
            while len(self.snapshots) > KEEP_SNAPSHOTS:
                self.snapshots.pop(min(self.snapshots))

    def _find_bodies(self) -> None:
        """Root-to-body node chains of the first robot's meshed bodies (set at each RSG).

        The robot's body nodes are siblings under one node (the torso's parent). A limb's
        node holds its mesh; the torso's and the head's hold it under one more node that
        turns the mesh only, which is left out of the body's pose.
        """
        self._chains = []
        self._find_torsos()
        if not self._torso_chains:
            return
        root_chain = self._torso_chains[0][:-1]

        def link_of(node, depth: int) -> str | None:
            for c in node.children:
                if c.mesh and mesh_link(c.mesh):
                    return mesh_link(c.mesh)
                if depth > 0:
                    found = link_of(c, depth - 1)
                    if found:
                        return found
            return None

        for body in root_chain[-1].children:
            link = link_of(body, 1)
            if link is not None:
                self._chains.append((link, root_chain + [body]))

    def poses(self) -> dict[str, np.ndarray]:
        """Every meshed body's world pose (4 x 4, row-major, SimSpark's body frames) now."""
        out: dict[str, np.ndarray] = {}
        for link, chain in self._chains:
            w = np.eye(4)
            for node in chain:
                if node.slt is not None:
                    w = w @ transform_matrix(node.slt)
            out[link] = w
        return out


# --------------------------------------------------------------------------
# The binding


class SimSparkSim(Simulation):
    """The real rcssserver3d behind the ``Simulation`` interface (see the module docstring).

    :param prefix: rcssserver3d's install prefix (None: :func:`server_prefix`).
    :param rundir: folder for the server's config and logs (None: a temporary one).
    :param agent_port, monitor_port: the server's ports (None: free ones).
    :param beam: (x, y, heading deg) of the start.
    :param time_step, substeps, torque_limit, friction, terrain, self_collision, gui,
        model, settings: the other bindings' keywords. Only SimSpark's own values are
        accepted (0.02 s, 1 substep, 10 N m, friction None, flat, no self-collision,
        no viewer, ``nao``, no settings); anything else raises ``NotImplementedError``.
    :param start: start the server and bring the robot to the start pose now.
    """

    engine = "simspark"

    def __init__(
        self,
        prefix: str | None = None,
        rundir: str | None = None,
        agent_port: int | None = None,
        monitor_port: int | None = None,
        beam: tuple[float, float, float] = BEAM,
        time_step: float = CYCLE,
        substeps: int = 1,
        solver_iterations: int | None = None,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        friction: float | None = None,
        terrain: str = "flat",
        terrain_amplitude: float | None = None,
        terrain_seed: int | None = None,
        flat_resets: bool = False,
        self_collision: bool = False,
        gui: bool = False,
        model: str = "nao",
        settings: dict | None = None,
        start: bool = True,
    ) -> None:
        if abs(float(time_step) - CYCLE) > 1e-12 or int(substeps) != 1:
            raise NotImplementedError(
                "SimSpark runs one 20 ms step per agent cycle: time_step=0.02, substeps=1")
        if terrain != "flat" or flat_resets:
            raise NotImplementedError("SimSpark's field is flat: no rough floors")
        if self_collision:
            raise NotImplementedError("SimSpark collides none of a robot's own bodies")
        if gui:
            raise NotImplementedError("no viewer here: the server runs headless")
        if model != "nao":
            raise NotImplementedError("rcssserver3d 0.7 has today's 2 cm foot only (model 'nao')")
        if settings:
            raise NotImplementedError("SimSpark's physics settings are its own (no settings)")
        self.prefix = prefix or server_prefix()
        if self.prefix is None:
            raise FileNotFoundError(
                f"rcssserver3d not found: build it (experiments/simspark/build.sh) into "
                f"{DEFAULT_PREFIX} or set $RCSSSERVER3D to the binary")
        self._tmp = None
        if rundir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="simspark-")
            rundir = self._tmp.name
        self.rundir = rundir
        self._ports = (agent_port, monitor_port)
        self.beam_at = tuple(float(v) for v in beam)
        tables = urdf_tables(model_path("nao.urdf"))
        self.joint_low, self.joint_high = tables["low"], tables["high"]
        self.nominal_mass = tables["mass"]
        self._colliders = {k: v for k, v in tables["colliders"].items() if k not in (
            "l_foot", "r_foot")}
        self.time_step, self.substeps = CYCLE, 1
        self.ground_z, self.n_floors, self.floor = 0.0, 0, None
        self.torque = np.full(len(JOINT_NAMES), DEFAULT_TORQUE_LIMIT)
        self.set_torque_limit(torque_limit)
        self.set_friction(friction)
        self.proc: subprocess.Popen | None = None
        self.agent: _agent.SimSparkAgent | None = None
        self.monitor: BodyMonitor | None = None
        self._command = [0.0] * len(JOINT_NAMES)
        #: per :meth:`advance` since the last start: the commands as the server applied
        #: them, and what came back (joint angles in degrees, torso position, foot forces)
        self.log: dict[str, list] = {"command": [], "joints_deg": [], "torso": [], "feet": []}
        self._fresh = False
        self.starts = 0
        self.start_info: dict = {}
        if start:
            self._start()

    # -- the start ----------------------------------------------------------------------

    def _stop(self) -> None:
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None
        if self.agent is not None:
            self.agent.close()
            self.agent = None
        if self.proc is not None:
            _agent.stop_server(self.proc)
            self.proc = None

    def _start(self) -> None:
        """A fresh server; the robot beamed, at rest, then P-controlled to the stance pose."""
        self._stop()
        agent_port = self._ports[0] or free_port()
        monitor_port = self._ports[1] or free_port()
        rundir = os.path.join(self.rundir, f"start{self.starts}")
        self.proc = _agent.start_server(self.prefix, rundir, agent_port=agent_port,
                                        monitor_port=monitor_port, beam_noise=False)
        self.starts += 1
        self.agent = _agent.SimSparkAgent(port=agent_port, monitor_port=None)
        self._percept = self.agent.connect(beam=None)
        self.monitor = BodyMonitor("127.0.0.1", monitor_port)
        self._q_prev = None
        self._snap_prev = None
        self.log = {k: [] for k in self.log}
        for _ in range(SYNC_CYCLES):
            self._exchange("")
        self._exchange("(beam {:.4f} {:.4f} {:.4f})".format(*self.beam_at))
        after_beam = self._joint_degrees()
        for _ in range(IDLE_CYCLES):
            self._exchange("")
        self.monitor.send("(playMode PlayOn)")
        for _ in range(PLAYON_CYCLES):
            self._exchange("")
        rest_pos = self.base()[0]
        q0 = stance_pose(START_HIP_HEIGHT)
        for _ in range(int(round(SETTLE_SECONDS / CYCLE))):
            q, _ = self.joint_states()
            self.command(np.clip(SETTLE_GAIN * (q0 - q), -SETTLE_CLIP, SETTLE_CLIP))
            self.advance()
        self.start_info = {
            "server_time_s": self._percept.time,
            "game_time_s": self._percept.game_time,
            "play_mode": self._percept.play_mode,
            "max_abs_joint_after_beam_deg": max(abs(v) for v in after_beam.values()),
            "torso_at_rest": [float(v) for v in rest_pos],
            "torso_settled": [float(v) for v in self.base()[0]],
        }
        self._fresh = True

    def _joint_degrees(self) -> dict[str, float]:
        return dict(self._percept.joints)

    def _exchange(self, extra: str) -> None:
        """One cycle: ``extra`` (effectors, beam) and ``(syn)`` out, the next percept in;
        then the monitor message of the percept's state (the same game time)."""
        prev_q = joint_angles_rad(self._percept.joints) if self._percept.joints else None
        prev_snap = self._snapshot
        self.monitor.request_full_state()  # diffs lag by up to 5 mm (agent.MonitorClient)
        p = self.agent._exchange(extra)
        self._percept = p
        want = round(p.game_time / CYCLE) if math.isfinite(p.game_time) else 0
        mon = self.monitor
        if want > 0:
            if want not in mon.snapshots:
                mon.poll(min_messages=0, timeout=0.0)
            deadline = 40  # 40 x 50 ms: the stream is one cycle ahead, this rarely waits
            while want not in mon.snapshots and deadline > 0:
                mon.poll(min_messages=1, timeout=0.05)
                deadline -= 1
            if want not in mon.snapshots:
                raise RuntimeError(f"no monitor message for game time {p.game_time}")
            snap = mon.snapshots[want]
        else:
            # BeforeKickOff: game time 0 on every message, nothing to pair; the latest
            mon.poll(min_messages=1, timeout=0.05)
            snap = mon.latest
        self._q_prev = prev_q
        self._snap_prev = prev_snap
        self._snapshot = snap

    _snapshot: dict[str, np.ndarray] | None = None

    # -- per reset ----------------------------------------------------------------------

    def set_friction(self, friction: float | None) -> None:
        """Only None: SimSpark's own contact (no Coulomb limit, force-dependent slip)."""
        if friction is not None:
            raise NotImplementedError(
                "SimSpark's friction is its own (mu infinite with slip 5e-3): friction=None")
        self.friction = None

    def set_torque_limit(self, torque: float) -> None:
        """Only SimSpark's 10 N m (``setMaxMotorForce`` in hingejoint.rsg; no effector sets it)."""
        if abs(float(torque) - DEFAULT_TORQUE_LIMIT) > 1e-12:
            raise NotImplementedError(
                f"SimSpark's hinge torque limit is fixed at {DEFAULT_TORQUE_LIMIT} N m")

    def set_mass_scale(self, scale: np.ndarray | None) -> None:
        """Only None: an agent cannot change the robot's masses."""
        if scale is not None:
            raise NotImplementedError("SimSpark cannot scale the robot's masses")

    def restore(self) -> None:
        """A fresh server and start (SimSpark cannot restore a state); nothing if still fresh."""
        if not self._fresh:
            self._start()

    def set_floor(self, index: int) -> tuple[float, float]:
        raise NotImplementedError("SimSpark's field is flat: no rough floors")

    def set_flat_floor(self) -> None:
        """The field is flat already: nothing to do."""

    def set_joint_angles(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Only the angles the robot has (no reset noise): an agent cannot set joint states."""
        now, _ = self.joint_states()
        still = qd is None or not np.any(np.asarray(qd))
        if not (still and np.allclose(np.asarray(q, dtype=float), now, atol=1e-12)):
            raise NotImplementedError("SimSpark cannot set joint states: reset_noise must be 0")

    # -- per cycle ----------------------------------------------------------------------

    def joint_lists(self) -> tuple[list[float], list[float]]:
        q = joint_angles_rad(self._percept.joints)
        return q, backward_rates(q, self._q_prev)

    def contacts(self) -> tuple[float, float, bool]:
        snap = self._snapshot or {}
        forces = []
        for name, link in FOOT_FRP:
            frp = self._percept.frp.get(name)
            rot = snap[link][:3, :3] if link in snap else None
            forces.append(foot_vertical_force(rot, None if frp is None else frp[1]))
        return forces[0], forces[1], self.other_contact(self._snap_prev)

    def other_contact(self, snap: dict[str, np.ndarray] | None) -> bool:
        """Whether a non-foot collider reaches below the field plane in ``snap``."""
        if not snap:
            return False
        for link, cols in self._colliders.items():
            if link in snap:
                for col in cols:
                    if lowest_point(snap[link], col) < self.ground_z:
                        return True
        return False

    def base(self) -> tuple[tuple, tuple, tuple, tuple]:
        snap = self._snapshot
        if not snap or "torso" not in snap:
            nan = float("nan")
            return (nan, nan, nan), (0.0, 0.0, 0.0, 1.0), (0.0,) * 3, (0.0,) * 3
        w = snap["torso"]
        pos = (float(w[0, 3]), float(w[1, 3]), float(w[2, 3]))
        prev = self._snap_prev
        if prev and "torso" in prev:
            p0 = prev["torso"][:3, 3]
            lin = tuple(float((a - b) / CYCLE) for a, b in zip(pos, p0, strict=True))
        else:
            lin = (0.0, 0.0, 0.0)
        ang = gyro_world(w[:3, :3], self._percept.gyr)
        return pos, quat_from_rotation(urdf_rotation(w[:3, :3])), lin, ang

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """Joint velocities (rad/s), sent with the next :meth:`advance`."""
        v = velocity if type(velocity) is list else np.asarray(velocity, dtype=float).tolist()
        if len(v) != len(JOINT_NAMES):
            raise ValueError(f"expected {len(JOINT_NAMES)} velocities, got {len(v)}")
        self._command = [float(x) for x in v]

    def push(self, force: tuple[float, float, float]) -> None:
        raise NotImplementedError("no pushes: an agent cannot apply forces to the robot")

    def advance(self, substeps: int | None = None) -> None:
        """One synced server cycle: the effector velocities and ``(syn)`` out, a percept in."""
        if substeps not in (None, 1):
            raise NotImplementedError("SimSpark has one step per cycle: substeps must be 1")
        eff = _agent.PERCEPTOR_TO_EFFECTOR
        msg = "".join(f"({eff[n]} {v:.5f})" for n, v in zip(JOINT_NAMES, self._command,
                                                             strict=True))
        self._exchange(msg)
        self._fresh = False
        log = self.log
        log["command"].append([effector_value(v) for v in self._command])
        log["joints_deg"].append([self._percept.joints[n] for n in JOINT_NAMES])
        log["torso"].append(self.base()[0])
        log["feet"].append(self.contacts()[:2])

    # -- views and the end --------------------------------------------------------------

    def frame(self, width: int, height: int) -> np.ndarray:
        raise NotImplementedError("no renderer: the server runs headless (rcssmonitor3d draws)")

    def motor_torques(self) -> np.ndarray:
        raise NotImplementedError("SimSpark's percepts carry no joint torques")

    def self_contacts(self) -> list[tuple[str, str, float]]:
        """None ever: SimSpark disables collisions inside a robot's space."""
        return []

    def close(self) -> None:
        """Stop the agent, the monitor and the server (SIGINT); idempotent."""
        self._stop()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
