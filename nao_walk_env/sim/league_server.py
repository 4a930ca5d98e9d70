"""The league's server itself as an engine: ``engine="rcssservermj"`` (``T1Walk-v0``-``v2``).

:class:`ServerSim` starts ``rcssservermj`` (the installed ``rcsssmj`` package's
command) on 127.0.0.1 at free ports, in sync mode without real time or
rendering (``--sync --no-realtime --no-render``: the server waits for the
agent's one message per 20 ms cycle). Its loop follows the setting
``command_delay`` (as the in-process binding's): 0, ``--sequential`` (a command
acts in the cycle it is sent in; ``T1Walk-v0``); 1, the server's default
parallel loop, which games are played in (a command acts one cycle after the
percept it answers; ``T1Walk-v1``, ``-v2``), and ``motor``: ``"velocity"`` (a
velocity servo, ``(name q_now u 0 kv 0)``) or ``"pd"`` (the paper's PD in the
server's motors, ``(name q* dq kp kd 0)``; ``T1Walk-v2``). It connects as player
1 of a team over TCP (4-byte big-endian length prefix, ``(init T1 <team> 1)``) and, through the
monitor port, places the robot. A trial then runs through the protocol: the
percepts (``HJ`` joint angles and rates, ``GYR``, ground-truth ``pos`` and
``quat``) are the sensors, and each cycle's commands one message of
``(<effector> <q deg> <dq deg/s> <kp> <kd> <tau>)`` per joint. It stops the
server on :meth:`close`, when the object is collected, at exit, and (on Linux)
when this process dies, killed or crashed.

What the protocol allows, and so what differs from the in-process trial
(:class:`~nao_walk_env.sim.league_sim.LeagueSim`, the same model and physics):

- the start: the server places a player upright with its joints at zero
  (``move3d``); the same servo to the stance as in-process follows, through the
  protocol. No command sets joint angles, so ``reset_noise`` must be 0;
- percepts are truncated (joint angles and rates to 0.01 deg, deg/s; position
  and quaternion to 3 decimals), and the T1 has no touch sensors: a foot is in
  contact when the lowest corner of its sole, placed by forward kinematics of
  the percepts on the robot's own model, is within
  :data:`~nao_walk_env.sim.league_sim.TOUCH_HEIGHT` of the ground (its "force"
  is then 1 N). The in-process binding perceives the same way; the trials still
  part slowly (``tests/test_league_server.py`` states the tolerance measured).
  The fall rule's "another body touches the ground" is not perceived (height
  and tilt are);
- the torso's linear velocity is the difference of two positions a cycle
  apart; its angular velocity the gyro, rotated to the world;
- no pushes, no per-reset physics (friction, torque, masses), no rough floors
  and no frames (watch with the league's monitor instead).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import weakref

import numpy as np

from nao_walk_env.robots import T1, Robot
from nao_walk_env.sim.base import Simulation
from nao_walk_env.sim.league_sim import (
    LEAGUE_SETTLE_SECONDS,
    TOUCH_HEIGHT,
    SoleKinematics,
    settle_command,
)

#: Where the robot is placed on the server's field (m): in the left half, clear of the
#: ball (centre), the goals (x = +-27.5) and the other team's spawn points.
PLACE_XY = (-12.0, -5.0)
#: Cycles a placement may take to show in the percepts.
PLACE_CYCLES = 10
#: Seconds to wait for the server to listen, and for one percept.
START_TIMEOUT, CYCLE_TIMEOUT = 60.0, 30.0
_HJ = re.compile(r"\(HJ \(n q_(\w+)\)\(ax ([-\d.e]+)\)\(vx ([-\d.e]+)\)\)")
_VEC = {
    key: re.compile(rf"\({key} \(n \w+\) \({tag} ([-\d.e]+) ([-\d.e]+) ([-\d.e]+){extra}\)\)")
    for key, tag, extra in (
        ("pos", "p", ""),
        ("quat", "q", r" ([-\d.e]+)"),
        ("GYR", "rt", ""),
    )
}
_TIME = re.compile(r"\(time \(now ([-\d.e]+)\)\)")


def server_command() -> str:
    """The ``rcssservermj`` executable (beside this Python, else on PATH)."""
    here = os.path.join(os.path.dirname(os.path.realpath(sys.executable)), "rcssservermj")
    for exe in (os.path.join(os.path.dirname(sys.executable), "rcssservermj"), here):
        if os.path.isfile(exe):
            return exe
    exe = shutil.which("rcssservermj")
    if exe is None:
        raise ImportError("engine='rcssservermj' needs the server: pip install 'nao-walk[league]'")
    return exe


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def send(sock: socket.socket, text: str) -> None:
    """One message: a 4-byte big-endian length, then the text."""
    data = text.encode()
    sock.sendall(struct.pack(">I", len(data)) + data)


def receive(sock: socket.socket) -> str:
    """One message (its length prefix read first)."""
    head = _exactly(sock, 4)
    return _exactly(sock, struct.unpack(">I", head)[0]).decode()


def _exactly(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("rcssservermj closed the connection")
        buf += chunk
    return bytes(buf)


def _connect(
    host: str, port: int, proc: subprocess.Popen | None, timeout: float = START_TIMEOUT
) -> socket.socket:
    end = time.monotonic() + timeout
    while True:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"rcssservermj exited at start (code {proc.returncode})")
        try:
            sock = socket.create_connection((host, port), timeout=CYCLE_TIMEOUT)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return sock
        except OSError:
            if time.monotonic() > end:
                raise
            time.sleep(0.1)


def _die_with_parent() -> None:
    """In the server's process: end it when this process ends, even killed (Linux's prctl)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, 15)  # PR_SET_PDEATHSIG, SIGTERM


def _stop(proc: subprocess.Popen, socks: list, folder: str) -> None:
    """Stop the server (SIGINT, then kill) and remove its scratch folder (idempotent)."""
    for s in socks:
        try:
            s.close()
        except OSError:
            pass
    if proc.poll() is None:
        proc.send_signal(2)  # SIGINT: the server shuts down cleanly
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    shutil.rmtree(folder, ignore_errors=True)


def parse_percept(text: str, robot: Robot) -> dict:
    """Time, joint angles and rates (rad, rad/s, the robot's order), pos, quat (w x y z), gyro."""
    joints = {name: (float(a), float(v)) for name, a, v in _HJ.findall(text)}
    try:
        q = [math.radians(joints[n][0]) for n in robot.joint_names]
        qd = [math.radians(joints[n][1]) for n in robot.joint_names]
        vec = {k: [float(x) for x in r.search(text).groups()] for k, r in _VEC.items()}
        now = float(_TIME.search(text).group(1))
    except (KeyError, AttributeError) as e:
        raise RuntimeError(f"a percept without {e}: {text[:200]!r}") from e
    return {"time": now, "q": q, "qd": qd, **vec}


class LeagueAgent:
    """One player on a running server: the TCP connection, its percepts and commands.

    :param robot: the league robot it plays.
    :param host, port: the server's agent port.
    :param team: the team name; :param unum: the player's number.
    :param proc: the server's process, if this program started it.
    :param connect_timeout: how long to retry connecting (s).
    """

    def __init__(
        self, robot: Robot, host: str, port: int, team: str, unum: int = 1,
        proc: subprocess.Popen | None = None, connect_timeout: float = START_TIMEOUT,
    ) -> None:  # fmt: skip
        self.robot = robot
        self._proc = proc
        self._kv = np.asarray(robot.motor_kv, dtype=float)
        self._effectors = robot.effectors
        self.sock = _connect(host, port, proc, connect_timeout)
        send(self.sock, f"(init {robot.name.upper()} {team} {int(unum)})")
        self.percept = parse_percept(receive(self.sock), robot)
        self.message = "(syn)"

    def exchange(self, message: str | None = None) -> dict:
        """Send this cycle's message (the last :meth:`command`'s by default); the next percept."""
        try:
            send(self.sock, self.message if message is None else message)
            self.percept = parse_percept(receive(self.sock), self.robot)
        except (OSError, ConnectionError) as e:
            code = None if self._proc is None else self._proc.poll()
            raise RuntimeError(f"rcssservermj stopped (exit code {code}): {e}") from e
        return self.percept

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """This cycle's velocity commands as the server's PD: ``(name 0 u 0 kv 0)`` per joint."""
        u = np.degrees(np.asarray(velocity, dtype=float))
        self.message = "".join(
            f"({e} 0 {v!r} 0 {k!r} 0)"
            for e, v, k in zip(self._effectors, u.tolist(), self._kv.tolist(), strict=True)
        )

    def command_pd(self, q_target, qd_target, kp, kd) -> None:
        """This cycle's PD commands as the server takes them: ``(name q dq kp kd 0)`` per joint."""
        q = np.degrees(np.asarray(q_target, dtype=float)).tolist()
        qd = np.degrees(np.asarray(qd_target, dtype=float)).tolist()
        p, v = np.asarray(kp, dtype=float).tolist(), np.asarray(kd, dtype=float).tolist()
        self.message = "".join(
            f"({e} {a!r} {b!r} {c!r} {k!r} 0)"
            for e, a, b, c, k in zip(self._effectors, q, qd, p, v, strict=True)
        )

    def settle(self, seconds: float = LEAGUE_SETTLE_SECONDS, dt: float = 0.02) -> None:
        """Servo from wherever the joints are to the stance (the in-process start's servo)."""
        q0 = self.robot.stance_pose(self.robot.start_hip_height)
        for _ in range(int(round(seconds / dt))):
            self.command(settle_command(q0, np.array(self.percept["q"])))
            self.exchange()

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


class ServerSim(Simulation):
    """A league robot walked through a running ``rcssservermj`` (see the module docstring).

    :param robot: the league robot (:data:`nao_walk_env.robots.T1`).
    :param time_step: the server's physics step (s); it must be its 0.005.
    :param substeps: steps per cycle; it must be the server's 4.
    :param team: the team name the agent plays for.

    The other bindings' keywords (``torque_limit``, ``friction``, ``terrain``, ...) are
    accepted at the in-process defaults only.
    """

    engine = "rcssservermj"

    def __init__(
        self,
        robot: Robot = T1,
        time_step: float = 0.005,
        substeps: int = 4,
        team: str = "NaoWalk",
        terrain: str = "flat",
        torque_limit: float | None = None,
        friction: float = 1.0,
        self_collision: bool = True,
        gui: bool = False,
        settings: dict | None = None,
        **ignored,
    ) -> None:
        settings = dict(settings or {})
        delay = settings.pop("command_delay", 0)
        motor = settings.pop("motor", "velocity")
        if (time_step, substeps) != (0.005, 4) or terrain != "flat" or gui or settings:
            raise ValueError(
                "engine='rcssservermj' runs the server's physics on its field: 5 ms x 4 "
                "substeps, terrain='flat', no GUI (watch with the league's monitor), no "
                "settings but command_delay and motor"
            )
        if motor not in ("velocity", "pd"):
            raise ValueError(f"engine='rcssservermj': motor 'velocity' or 'pd', got {motor!r}")
        self.motor = motor
        self.motor_kv = np.asarray(robot.motor_kv, dtype=float)
        if delay not in (0, 1) or isinstance(delay, bool):
            raise ValueError(
                f"engine='rcssservermj': command_delay 0 (--sequential) or 1 (the server's "
                f"parallel loop), got {delay!r}"
            )
        self.command_delay = int(delay)
        self.robot, self.team = robot, team
        self.time_step, self.substeps = time_step, substeps
        self.ground_z, self.n_floors, self.floor = 0.0, 0, None
        self._kinematics = SoleKinematics(robot)
        self.joint_low, self.joint_high = self._kinematics.ranges
        self.torque = self._kinematics.torque.copy()
        self.nominal_mass = self._kinematics.masses
        self._check_physics(torque_limit, friction, self_collision)
        self._start()
        self._pos_prev = self._position()

    # -- the server ---------------------------------------------------------------------

    def _start(self) -> None:
        self._folder = tempfile.mkdtemp(prefix="rcssservermj-")  # its console.log goes here
        self.agent_port, self.monitor_port = _free_port(), _free_port()
        cmd = [server_command(), "--host", "127.0.0.1", "--aport", str(self.agent_port),
               "--mport", str(self.monitor_port), "--sync", "--no-realtime",
               "--no-render"] + ([] if self.command_delay else ["--sequential"])  # fmt: skip
        log = open(os.path.join(self._folder, "server.log"), "w")  # noqa: SIM115 (the process's)
        self._proc = subprocess.Popen(
            cmd, cwd=self._folder, stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent
        )
        self._socks: list[socket.socket] = []
        self._finalizer = weakref.finalize(self, _stop, self._proc, self._socks, self._folder)
        try:
            self._monitor = _connect("127.0.0.1", self.monitor_port, self._proc)
            self._socks.append(self._monitor)
            receive(self._monitor)  # the server steps: an agent may join now
            threading.Thread(target=self._drain, daemon=True).start()
            self.agent = LeagueAgent(
                self.robot, "127.0.0.1", self.agent_port, self.team, 1, self._proc
            )
            self._socks.append(self.agent.sock)
        except Exception:
            self.close()
            raise

    def _drain(self) -> None:
        """Read the monitor's state messages (the server sends them blocking)."""
        try:
            while True:
                receive(self._monitor)
        except (OSError, ConnectionError):
            return

    @property
    def _percept(self) -> dict:
        return self.agent.percept

    # -- per reset ---------------------------------------------------------------------

    def _check_physics(self, torque, friction, self_collision) -> None:
        if torque is not None or friction != 1.0 or not self_collision:
            raise ValueError(
                "engine='rcssservermj' has the server's physics: torque_limit None, "
                "friction 1.0, self-collision on"
            )

    def set_friction(self, friction: float) -> None:
        self._check_physics(None, friction, True)

    def set_torque_limit(self, torque: float | None) -> None:
        self._check_physics(torque, 1.0, True)

    def set_mass_scale(self, scale: np.ndarray | None) -> None:
        if scale is not None:
            raise ValueError("engine='rcssservermj' cannot change the robot's masses")

    def restore(self) -> None:
        """Place the robot (upright, joints at zero) and servo it to the stance, as in-process."""
        x, y = PLACE_XY
        z = self.robot.place_height
        # the server holds a joint's last command until another comes: the last trial's
        # would drive the placed robot's joints, so every joint is stopped first
        self.agent.command(np.zeros(self.robot.n_joints))
        self.agent.exchange()
        send(self._monitor, f"(agent (unum 1)(team {self.team}) (move3d {x} {y} {z} 1 0 0 0))")
        # the monitor's message reaches the loop a cycle early or late: step until the
        # percepts show the placement (the upright torso near its place), then settle
        for _ in range(PLACE_CYCLES):
            p = self.agent.exchange()["pos"]
            if abs(p[0] - x) < 0.01 and abs(p[1] - y) < 0.01 and p[2] > z - 0.01:
                break
        else:
            raise RuntimeError(f"rcssservermj did not place the robot in {PLACE_CYCLES} cycles")
        self.agent.settle(LEAGUE_SETTLE_SECONDS, self.time_step * self.substeps)
        self._pos_prev = self._position()

    def set_floor(self, index: int) -> tuple[float, float]:
        raise RuntimeError("engine='rcssservermj' walks the server's flat field only")

    def set_flat_floor(self) -> None:
        raise RuntimeError("engine='rcssservermj' walks the server's flat field only")

    def set_joint_angles(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Only the angles the robot has: the protocol sets no joint (``reset_noise=0``)."""
        if not np.array_equal(np.asarray(q), np.asarray(self._percept["q"])) or (
            qd is not None and np.any(qd)
        ):
            raise ValueError("engine='rcssservermj' cannot set joint angles: use reset_noise=0")

    # -- per cycle ---------------------------------------------------------------------

    def joint_lists(self) -> tuple[list[float], list[float]]:
        return list(self._percept["q"]), list(self._percept["qd"])

    def contacts(self) -> tuple[float, float, bool]:
        """1 N per foot whose sole is within :data:`TOUCH_HEIGHT` of the ground (kinematics)."""
        p = self._percept
        left, right = self._kinematics.sole_heights(self._position(), p["quat"], p["q"])
        return float(left <= TOUCH_HEIGHT), float(right <= TOUCH_HEIGHT), False

    def _position(self) -> tuple[float, float, float]:
        """The torso's position relative to the placement (the trial's frame)."""
        x, y, z = self._percept["pos"]
        return (x - PLACE_XY[0], y - PLACE_XY[1], z)

    def base(self) -> tuple[tuple, tuple, tuple, tuple]:
        pos = self._position()
        w, x, y, z = self._percept["quat"]
        dt = self.time_step * self.substeps
        lin = tuple((a - b) / dt for a, b in zip(pos, self._pos_prev, strict=True))
        rot = _matrix(w, x, y, z)
        ang = tuple((rot @ np.radians(self._percept["GYR"])).tolist())
        return pos, (x, y, z, w), lin, ang

    def command(self, velocity: np.ndarray | list[float]) -> None:
        """This cycle's velocity commands (:meth:`LeagueAgent.command`)."""
        self.agent.command(velocity)

    def command_pd(self, q_target, qd_target, kp, kd) -> None:
        """This cycle's PD commands (:meth:`LeagueAgent.command_pd`; ``motor="pd"``)."""
        self.agent.command_pd(q_target, qd_target, kp, kd)

    def push(self, force: tuple[float, float, float]) -> None:
        raise RuntimeError("engine='rcssservermj' cannot push the robot (no such command)")

    def advance(self, substeps: int | None = None) -> None:
        """One agent cycle of the server (its 4 substeps)."""
        if substeps not in (None, self.substeps):
            raise ValueError("engine='rcssservermj' advances whole agent cycles only")
        self._pos_prev = self._position()
        self.agent.exchange()

    # -- views and the end --------------------------------------------------------------

    def frame(self, width: int, height: int) -> np.ndarray:
        raise RuntimeError("engine='rcssservermj' renders no frames: watch with its monitor")

    def motor_torques(self) -> np.ndarray:
        raise RuntimeError("engine='rcssservermj' does not report the motors' torques")

    def self_contacts(self) -> list[tuple[str, str, float]]:
        raise RuntimeError("engine='rcssservermj' does not report contacts")

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if getattr(self, "_finalizer", None) is not None:
            self._finalizer()


def _matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix (body to world) of a unit quaternion (w, x, y, z)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
