"""A minimal RoboCup 3D SimSpark (rcssserver3d 0.7.x) Nao agent, standard library only.

What it does:

- ``start_server``: launches a locally built ``rcssserver3d`` headless, in agent
  sync mode (the server steps only when every agent has sent ``(syn)``) and
  without the real-time timer (the server runs as fast as the agents answer).
  The config is written into a private run folder (its own ``$HOME/.simspark``
  and a copy of ``rcssserver3d.rb``), so the user's ``~/.simspark`` is untouched.
- ``SimSparkAgent``: the agent protocol over TCP port 3100 (4-byte big-endian
  length prefix + S-expression): ``(scene rsg/agent/nao/nao.rsg)``, then
  ``(init (unum N)(teamname T))``, ``(beam x y rot)``, and per cycle the hinge
  effector velocities (rad/s) such as ``(lle1 0.0)`` plus ``(syn)``.
  Percepts are parsed into a ``Percept``: joint angles (degrees, ``HJ``),
  foot force resistance perceptors (``FRP``: centre ``c`` and force ``f``,
  newtons), gyro (``GYR``, deg/s), accelerometer (``ACC``), game state.
- ``MonitorClient`` (optional): the monitor port 3200, which streams the scene
  graph (a full ``RSG`` scene, then ``RDS`` diffs). It tracks the Nao's torso
  transform (the ``TRF`` node holding the ``models/naobody*.obj`` mesh), which
  gives the ground-truth torso position that the agent percepts do not carry.

Run ``python agent.py --prefix /work/simspark/prefix`` to start a server, stand
for a few seconds with a P controller on the joint angles and log each cycle
(CSV) the joint angles, foot forces and the torso position.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field

# --------------------------------------------------------------------------
# S-expressions

def parse_sexp(text: str) -> list:
    """Parse a sequence of S-expressions into nested lists of strings."""
    stack: list[list] = [[]]
    tok: list[str] = []
    for ch in text:
        if ch == "(":
            if tok:
                stack[-1].append("".join(tok))
                tok = []
            stack.append([])
        elif ch == ")":
            if tok:
                stack[-1].append("".join(tok))
                tok = []
            if len(stack) > 1:
                done = stack.pop()
                stack[-1].append(done)
        elif ch in " \t\r\n":
            if tok:
                stack[-1].append("".join(tok))
                tok = []
        else:
            tok.append(ch)
    if tok:
        stack[-1].append("".join(tok))
    return stack[0]


def _floats(items) -> tuple[float, ...]:
    return tuple(float(x) for x in items)


def _field(expr: list, key: str):
    """The first sub-list ``(key ...)`` of ``expr`` (without the key), or None."""
    for item in expr:
        if isinstance(item, list) and item and item[0] == key:
            return item[1:]
    return None


# --------------------------------------------------------------------------
# Framing

def _send(sock: socket.socket, msg: str) -> None:
    data = msg.encode("ascii")
    sock.sendall(struct.pack("!I", len(data)) + data)


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("server closed the connection")
        buf += chunk
    return bytes(buf)


def _recv(sock: socket.socket) -> str:
    (n,) = struct.unpack("!I", _recv_exact(sock, 4))
    return _recv_exact(sock, n).decode("ascii", errors="replace")


# --------------------------------------------------------------------------
# The Nao's joints

#: hinge perceptor name -> hinge effector name (nao.rsg / nao_hetero.rsg type 0)
PERCEPTOR_TO_EFFECTOR = {
    "hj1": "he1", "hj2": "he2",
    **{f"laj{i}": f"lae{i}" for i in range(1, 5)},
    **{f"raj{i}": f"rae{i}" for i in range(1, 5)},
    **{f"llj{i}": f"lle{i}" for i in range(1, 7)},
    **{f"rlj{i}": f"rle{i}" for i in range(1, 7)},
}
JOINTS = tuple(PERCEPTOR_TO_EFFECTOR)
#: the hinge max speed in the rsg files, 351.77 deg/s
MAX_JOINT_SPEED = math.pi * 351.77 / 180.0

#: a slightly crouched standing pose, degrees (legs: hip pitch +, knee -, ankle +;
#: arms hanging down: shoulder pitch -90 ... the Nao's zero pose has arms forward)
STAND_POSE_DEG = {
    "hj1": 0.0, "hj2": 0.0,
    "laj1": -90.0, "laj2": 10.0, "laj3": -90.0, "laj4": -30.0,
    "raj1": -90.0, "raj2": -10.0, "raj3": 90.0, "raj4": 30.0,
    "llj1": 0.0, "llj2": 0.0, "llj3": 20.0, "llj4": -40.0, "llj5": 20.0, "llj6": 0.0,
    "rlj1": 0.0, "rlj2": 0.0, "rlj3": 20.0, "rlj4": -40.0, "rlj5": 20.0, "rlj6": 0.0,
}


@dataclass
class Percept:
    time: float = float("nan")  # server (simulation) time, s
    game_time: float = float("nan")
    play_mode: str = ""
    joints: dict[str, float] = field(default_factory=dict)  # degrees
    frp: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = field(
        default_factory=dict)  # name -> (centre c, force f); absent = no contact
    gyr: tuple[float, float, float] | None = None  # deg/s
    acc: tuple[float, float, float] | None = None  # m/s^2
    torso_pos: tuple[float, float, float] | None = None  # from the monitor, m
    raw: str = ""

    def foot_force(self, name: str) -> float:
        """Vertical force on foot ``lf``/``rf`` (0 without contact)."""
        return self.frp[name][1][2] if name in self.frp else 0.0


def parse_percept(text: str) -> Percept:
    p = Percept(raw=text)
    for item in parse_sexp(text):
        if not isinstance(item, list) or not item:
            continue
        key = item[0]
        if key == "time":
            now = _field(item[1:], "now")
            if now:
                p.time = float(now[0])
        elif key == "GS":
            t = _field(item[1:], "t")
            pm = _field(item[1:], "pm")
            if t:
                p.game_time = float(t[0])
            if pm:
                p.play_mode = pm[0]
        elif key == "HJ":
            n = _field(item[1:], "n")
            ax = _field(item[1:], "ax")
            if n and ax:
                p.joints[n[0]] = float(ax[0])
        elif key == "FRP":
            n = _field(item[1:], "n")
            c = _field(item[1:], "c")
            f = _field(item[1:], "f")
            if n and c and f:
                p.frp[n[0]] = (_floats(c), _floats(f))
        elif key == "GYR":
            rt = _field(item[1:], "rt")
            if rt:
                p.gyr = _floats(rt)
        elif key == "ACC":
            a = _field(item[1:], "a")
            if a:
                p.acc = _floats(a)
    return p


# --------------------------------------------------------------------------
# Monitor (ground truth)

def _matmul4(a: list[float], b: list[float]) -> list[float]:
    """Product of two column-major 4x4 matrices (the SLT layout)."""
    out = [0.0] * 16
    for col in range(4):
        for row in range(4):
            out[col * 4 + row] = sum(a[k * 4 + row] * b[col * 4 + k] for k in range(4))
    return out


_IDENTITY = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]


class _Node:
    __slots__ = ("kind", "slt", "mesh", "children")

    def __init__(self) -> None:
        self.kind = ""
        self.slt: list[float] | None = None
        self.mesh = ""
        self.children: list[_Node] = []


def _build(expr: list) -> _Node:
    """A full-scene ``(nd TYPE ...)`` expression -> _Node."""
    node = _Node()
    rest = expr[1:]
    if rest and isinstance(rest[0], str):
        node.kind = rest[0]
        rest = rest[1:]
    for item in rest:
        if not isinstance(item, list) or not item:
            continue
        if item[0] == "nd":
            node.children.append(_build(item))
        elif item[0] == "SLT":
            node.slt = [float(x) for x in item[1:17]]
        elif item[0] == "load" and len(item) > 1:
            node.mesh = item[1]
    return node


def _apply_diff(node: _Node, expr: list) -> None:
    """Apply an ``RDS`` diff node (same tree shape, only changed values)."""
    rest = expr[1:]
    if rest and isinstance(rest[0], str):
        rest = rest[1:]
    i = 0
    for item in rest:
        if not isinstance(item, list) or not item:
            continue
        if item[0] == "nd":
            if i < len(node.children):
                _apply_diff(node.children[i], item)
            i += 1
        elif item[0] == "SLT":
            node.slt = [float(x) for x in item[1:17]]


class MonitorClient:
    """Follows the monitor stream (port 3200) and reports the Nao torso positions.

    Precision: an ``RDS`` diff carries a node's ``SLT`` only once one of its 16 entries
    has moved more than 0.005 from the value last sent (``SparkMonitor::DescribeTransform``,
    ``const float precision = 0.005f``). So from diffs a pose lags by up to 5 mm, and the
    rotation entries by up to 0.005. :meth:`request_full_state` asks for a full ``RSG``
    scene at the end of the next cycle, with every transform exact (6 significant digits).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 3200, timeout: float = 10.0):
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self.sock.setblocking(False)
        self._buf = bytearray()
        self.roots: list[_Node] = []
        self._torso_chains: list[list[_Node]] = []
        self.messages = 0

    def poll(self, min_messages: int = 0, timeout: float = 0.1) -> int:
        """Read and apply every complete message waiting on the socket.

        With ``min_messages`` > 0, wait (up to ``timeout`` s) until that many new
        messages have arrived. Returns the number of messages applied.
        """
        start = self.messages
        deadline = time.monotonic() + timeout
        while True:
            self._drain()
            if self.messages - start >= min_messages:
                return self.messages - start
            left = deadline - time.monotonic()
            if left <= 0:
                return self.messages - start
            select.select([self.sock], [], [], left)

    def _drain(self) -> None:
        while True:
            try:
                # no delayed ACKs: the server's monitor socket uses Nagle, and with
                # delayed ACKs its small diffs arrive in bursts tens of cycles late
                self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)
                chunk = self.sock.recv(1 << 20)
            except (BlockingIOError, InterruptedError):
                break
            if not chunk:
                break
            self._buf += chunk
        while len(self._buf) >= 4:
            (n,) = struct.unpack("!I", self._buf[:4])
            if len(self._buf) < 4 + n:
                break
            msg = self._buf[4:4 + n].decode("ascii", errors="replace")
            del self._buf[:4 + n]
            self._handle(msg)

    def _handle(self, msg: str) -> None:
        self.messages += 1
        exprs = parse_sexp(msg)
        header = None
        for i, e in enumerate(exprs):
            if isinstance(e, list) and e and e[0] in ("RSG", "RDS"):
                header = e[0]
                scene = exprs[i + 1] if i + 1 < len(exprs) else []
                break
        if header is None:
            return
        nodes = [e for e in scene if isinstance(e, list) and e and e[0] == "nd"]
        if header == "RSG":
            self.roots = [_build(e) for e in nodes]
            self._find_torsos()
        else:
            for node, e in zip(self.roots, nodes, strict=False):
                _apply_diff(node, e)

    def _find_torsos(self) -> None:
        """Cache the root-to-torso node chains (the scene's shape changes only with RSG)."""
        self._torso_chains = []

        def walk(node: _Node, chain: list[_Node]) -> None:
            chain = chain + [node]
            if any(g.mesh.startswith("models/naobody") for c in node.children
                   for g in c.children):
                self._torso_chains.append(chain)
            for child in node.children:
                walk(child, chain)

        for root in self.roots:
            walk(root, [])

    def torso_positions(self) -> list[tuple[float, float, float]]:
        """World positions of every Nao torso in the scene (order of the scene)."""
        found = []
        for chain in self._torso_chains:
            w = _IDENTITY
            for node in chain:
                if node.slt is not None:
                    w = _matmul4(w, node.slt)
            found.append((w[12], w[13], w[14]))
        return found

    def request_full_state(self) -> None:
        """``(reqfullstate)``: the next monitor message is a full scene, all transforms exact."""
        self.send("(reqfullstate)")

    def send(self, command: str) -> None:
        """A monitor (trainer) command, e.g. ``(playMode PlayOn)``."""
        self.sock.setblocking(True)
        try:
            _send(self.sock, command)
        finally:
            self.sock.setblocking(False)

    def close(self) -> None:
        self.sock.close()


# --------------------------------------------------------------------------
# Agent

class SimSparkAgent:
    """One Nao over the agent port: ``connect()``, then ``step(velocities)`` per cycle."""

    def __init__(self, host: str = "127.0.0.1", port: int = 3100, *, team: str = "NaoWalk",
                 unum: int = 1, scene: str = "rsg/agent/nao/nao.rsg", sync: bool = True,
                 monitor_port: int | None = 3200, timeout: float = 10.0):
        self.host, self.port, self.team, self.unum = host, port, team, unum
        self.scene, self.sync, self.timeout = scene, sync, timeout
        self.monitor_port = monitor_port
        self.sock: socket.socket | None = None
        self.monitor: MonitorClient | None = None
        self.last: Percept | None = None

    def _exchange(self, msg: str = "") -> Percept:
        assert self.sock is not None
        if self.sync:
            msg += "(syn)"
        if msg:
            _send(self.sock, msg)
        p = parse_percept(_recv(self.sock))
        if self.monitor is not None:
            # the sync config sets $monitorStep = the agent step: one message per cycle
            self.monitor.poll(min_messages=1, timeout=0.05)
            torsos = self.monitor.torso_positions()
            if torsos:
                p.torso_pos = torsos[0]  # a single agent in these experiments
        self.last = p
        return p

    def connect(self, beam: tuple[float, float, float] | None = (-1.0, 0.0, 0.0),
                settle_cycles: int = 0) -> Percept:
        """Create the robot, register it, optionally beam it; returns the latest percept."""
        self.sock = socket.create_connection((self.host, self.port), timeout=self.timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if self.monitor_port:
            self.monitor = MonitorClient(self.host, self.monitor_port, self.timeout)
        _send(self.sock, f"(scene {self.scene})")
        p = self._exchange()
        p = self._exchange(f"(init (unum {self.unum})(teamname {self.team}))")
        if beam is not None:
            p = self._exchange("(beam {:.3f} {:.3f} {:.3f})".format(*beam))
        for _ in range(settle_cycles):
            p = self._exchange()
        return p

    def beam(self, x: float, y: float, rot: float = 0.0) -> Percept:
        return self._exchange(f"(beam {x:.3f} {y:.3f} {rot:.3f})")

    def step(self, velocities: dict[str, float] | None = None, extra: str = "") -> Percept:
        """Send effector velocities (rad/s, keyed by effector or perceptor name); next percept."""
        parts = []
        for name, v in (velocities or {}).items():
            eff = PERCEPTOR_TO_EFFECTOR.get(name, name)
            parts.append(f"({eff} {v:.5f})")
        return self._exchange("".join(parts) + extra)

    def close(self) -> None:
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None
        if self.sock is not None:
            self.sock.close()
            self.sock = None


def p_control(percept: Percept, targets_deg: dict[str, float], kp: float = 8.0) -> dict[str, float]:
    """Joint-angle P controller: velocity (rad/s) = kp * (target - angle), clipped to the max."""
    out = {}
    for name, target in targets_deg.items():
        if name in percept.joints:
            err = math.radians(target - percept.joints[name])
            out[name] = max(-MAX_JOINT_SPEED, min(MAX_JOINT_SPEED, kp * err))
    return out


# --------------------------------------------------------------------------
# Server launcher

def write_sync_config(prefix: str, rundir: str, *, realtime: bool = False,
                      beam_noise: bool = True) -> tuple[str, dict[str, str]]:
    """Write a sync-mode config under ``rundir``; returns (main script path, server env).

    - ``$HOME/.simspark/spark.rb``: the installed spark.rb with ``$agentSyncMode = true``
      and the single-threaded server and agent control (the multi-threaded default
      crashes with Ruby 3 when a monitor connects: Ruby is called from a non-Ruby thread);
    - ``rcssserver3d.rb``: the installed main script without ``sparkSetupInput()`` (no
      SDL input headless) and, unless ``realtime``, with ``$enableRealTimeMode = false``;
      without ``beam_noise``, the soccer variables ``BeamNoiseXY`` and ``BeamNoiseAngle``
      (0.05 m and 10 degrees in ``naosoccersim.rb``, uniform noise on every beam) set to 0
      after ``naosoccersim.rb`` has run, so a beam puts the robot exactly where it asks.
    """
    share = os.path.join(prefix, "share")
    home = os.path.join(rundir, "home")
    dot = os.path.join(home, ".simspark")
    os.makedirs(dot, exist_ok=True)
    with open(os.path.join(share, "simspark", "spark.rb")) as f:
        spark = f.read()
    for old, new in (("$agentSyncMode = false", "$agentSyncMode = true"),
                     ("$threadedAgentControl = true", "$threadedAgentControl = false"),
                     ("$serverMultiThreadedMode = true", "$serverMultiThreadedMode = false"),
                     ("$monitorStep = 0.04", "$monitorStep = 0.02")):
        if old not in spark:
            raise RuntimeError(f"spark.rb: {old!r} not found")
        spark = spark.replace(old, new)
    with open(os.path.join(dot, "spark.rb"), "w") as f:
        f.write(spark)
    shutil.copy(os.path.join(share, "simspark", "kerosin.rb"), os.path.join(dot, "kerosin.rb"))
    with open(os.path.join(share, "rcssserver3d", "rcssserver3d.rb")) as f:
        main = f.read()
    main = main.replace("\nsparkSetupInput()", "\n# sparkSetupInput()  # headless")
    if not realtime:
        main = main.replace("$enableRealTimeMode = true", "$enableRealTimeMode = false")
    if not beam_noise:
        anchor = '\nrun "naosoccersim.rb"\n'
        if anchor not in main:
            raise RuntimeError(f"rcssserver3d.rb: {anchor.strip()!r} not found")
        main = main.replace(anchor, anchor + (
            "# no beam noise: a beam puts the robot exactly where it asks (nao-walk)\n"
            "addSoccerVar('BeamNoiseXY', 0.0)\n"
            "addSoccerVar('BeamNoiseAngle', 0.0)\n"))
    script = os.path.join(rundir, "rcssserver3d_sync.rb")
    with open(script, "w") as f:
        f.write(main)
    # build.sh sets an RPATH; LD_LIBRARY_PATH also covers a build without it
    libdirs = [os.path.join(prefix, "lib", "simspark"), os.path.join(prefix, "lib", "rcssserver3d")]
    if os.environ.get("LD_LIBRARY_PATH"):
        libdirs.append(os.environ["LD_LIBRARY_PATH"])
    env = dict(os.environ, HOME=home, LD_LIBRARY_PATH=":".join(libdirs))
    return script, env


def start_server(prefix: str, rundir: str, *, realtime: bool = False, agent_port: int = 3100,
                 monitor_port: int = 3200, wait: float = 30.0,
                 beam_noise: bool = True) -> subprocess.Popen:
    """Start ``rcssserver3d`` in sync mode and wait until the agent port accepts connections.

    Note: with no agent connected and no real-time timer the server free-runs (simulation
    time races ahead in BeforeKickOff); that is harmless, the game clock stays at 0.
    """
    os.makedirs(rundir, exist_ok=True)
    script, env = write_sync_config(prefix, rundir, realtime=realtime, beam_noise=beam_noise)
    log = open(os.path.join(rundir, "server.log"), "w")
    proc = subprocess.Popen(
        [os.path.join(prefix, "bin", "rcssserver3d"), "--script-path", script,
         "--agent-port", str(agent_port), "--server-port", str(monitor_port)],
        cwd=rundir, env=env, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.time() + wait
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(
                f"rcssserver3d exited with {proc.returncode}, see {rundir}/server.log")
        try:
            socket.create_connection(("127.0.0.1", agent_port), timeout=1).close()
            # that probe connection counts as a (scene-less) client; give it a moment
            time.sleep(0.5)
            return proc
        except OSError:
            time.sleep(0.2)
    stop_server(proc)
    raise RuntimeError("rcssserver3d did not open its agent port")


def stop_server(proc: subprocess.Popen) -> None:
    """SIGINT first (the server's own handler), then SIGKILL: Ruby traps SIGTERM."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


# --------------------------------------------------------------------------
# Demo: stand with a P controller and log every cycle

def stand_demo(agent: SimSparkAgent, seconds: float, csv_path: str, kp: float = 8.0,
               pose: dict[str, float] | None = None, play_on: bool = False) -> dict:
    pose = pose or STAND_POSE_DEG
    p = agent.connect(beam=(-1.0, 0.0, 0.0))
    if play_on and agent.monitor is not None:
        agent.monitor.send("(playMode PlayOn)")  # the game clock runs from here on
    cycles = int(round(seconds / 0.02))
    rows = []
    t0 = time.time()
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["cycle", "time", "play_mode", "torso_x", "torso_y", "torso_z",
                    "lf_fz", "rf_fz", "gyr_x", "gyr_y", "gyr_z"] + list(JOINTS))
        for k in range(cycles):
            p = agent.step(p_control(p, pose, kp))
            tp = p.torso_pos or (float("nan"),) * 3
            g = p.gyr or (float("nan"),) * 3
            row = [k, p.time, p.play_mode, *tp, p.foot_force("lf"), p.foot_force("rf"), *g] + [
                p.joints.get(j, float("nan")) for j in JOINTS]
            w.writerow(row)
            rows.append(row)
    wall = time.time() - t0
    last = rows[-50:]  # the last second
    err = max(abs(p.joints[j] - pose[j]) for j in pose if j in p.joints)
    zs = [r[5] for r in rows if not math.isnan(r[5])]
    return {
        "play_mode_last": rows[-1][2], "game_time_last": p.game_time,
        "cycles": cycles, "sim_seconds": rows[-1][1] - rows[0][1] + 0.02, "wall_seconds": wall,
        "cycles_per_wall_second": cycles / wall,
        "final_max_joint_error_deg": err,
        "torso_z_first": zs[0] if zs else None, "torso_z_last": zs[-1] if zs else None,
        "torso_z_min": min(zs) if zs else None,
        "mean_foot_force_last_second": (sum(r[6] for r in last) / len(last),
                                        sum(r[7] for r in last) / len(last)),
        "standing": bool(zs) and min(zs[-50:]) > 0.25,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--prefix", default="/work/simspark/prefix",
                    help="install prefix of spark + rcssserver3d")
    ap.add_argument("--rundir", default="/work/simspark/run/demo")
    ap.add_argument("--no-server", action="store_true", help="connect to a running server")
    ap.add_argument("--agent-port", type=int, default=3100)
    ap.add_argument("--monitor-port", type=int, default=3200)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--kp", type=float, default=8.0)
    ap.add_argument("--play-on", action="store_true",
                    help="switch the play mode to PlayOn through the monitor port")
    ap.add_argument("--csv", default=None, help="per-cycle log (default RUNDIR/stand.csv)")
    ap.add_argument("--serve-only", action="store_true",
                    help="only start the sync-mode server and wait (Ctrl-C stops it)")
    args = ap.parse_args(argv)
    if args.serve_only:
        proc = start_server(args.prefix, args.rundir, agent_port=args.agent_port,
                            monitor_port=args.monitor_port)
        print(f"rcssserver3d pid {proc.pid}, sync mode, agents :{args.agent_port}, "
              f"monitor :{args.monitor_port}, log {args.rundir}/server.log")
        def _quit(signum, frame):
            raise KeyboardInterrupt

        signal.signal(signal.SIGTERM, _quit)
        signal.signal(signal.SIGINT, _quit)
        try:
            proc.wait()
        except KeyboardInterrupt:
            pass
        finally:
            stop_server(proc)
        return 0
    csv_path = args.csv or os.path.join(args.rundir, "stand.csv")
    os.makedirs(args.rundir, exist_ok=True)
    proc = None if args.no_server else start_server(
        args.prefix, args.rundir, agent_port=args.agent_port, monitor_port=args.monitor_port)
    agent = SimSparkAgent(port=args.agent_port, monitor_port=args.monitor_port)
    try:
        summary = stand_demo(agent, args.seconds, csv_path, kp=args.kp, play_on=args.play_on)
    finally:
        agent.close()
        if proc is not None:
            stop_server(proc)
    for k, v in summary.items():
        print(f"{k}: {v}")
    print(f"log: {csv_path}")
    return 0 if summary["standing"] else 1


if __name__ == "__main__":
    sys.exit(main())
