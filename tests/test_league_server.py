"""A T1 trial through rcssservermj itself (``engine="rcssservermj"``), against the in-process one.

Tolerance, and why not bit for bit: the in-process trial perceives as the
server's agent does (truncated joint percepts, feet by the kinematics of the
truncated pose), but its start is its own saved state while the server's is
placed anew each reset and settled through the truncated percepts (joint
rates are not zeroed), and the percepts the controller reads are rounded
differently (degrees in text). Measured (``T1Walk-v0``, action 0.1 everywhere,
reset seed 0): the settled start agrees to 0.001 rad per joint; the torso's path
to 3.6 mm after 0.1 s, 2.2 mm after 0.5 s, 7 mm after 1 s, then 3 cm and 10 cm
after 2 s in two runs (the server's start differs a little at every reset, and
the walk amplifies it); the feet's contact flags agree on 99 % of the cycles of
the first second.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import types
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env  # noqa: F401 (registers the envs)
from nao_walk_env.params import decode

pytest.importorskip("rcsssmj", reason="the league extra: pip install 'nao-walk[league]'")

ACTION = np.full(17, 0.1, dtype=np.float32)


RESULTS = Path(__file__).resolve().parents[1] / "docs/results"
#: The shipped gaits: ``T1Walk-v0``'s (the sequential loop), ``T1Walk-v1``'s and
#: ``T1Walk-v2``'s (the game loop; v2: the PD in the server's motors).
SHIPPED = {
    "T1Walk-v0": RESULTS / "t1-study/chosen-stride60.json",
    "T1Walk-v1": RESULTS / "t1-study-v1/chosen.json",
    "T1Walk-v2": RESULTS / "t1-study-v2/chosen.json",
}


def _gait(env_id: str) -> np.ndarray:
    import json

    return np.array(json.loads(SHIPPED[env_id].read_text())["normalized"], dtype=np.float32)


def _gait_kwargs(env_id: str) -> dict:
    """The shipped gait's env keywords but the engine (e.g. its ``target_lookahead``)."""
    import json

    kw = json.loads(SHIPPED[env_id].read_text()).get("env_kwargs") or {}
    return {k: v for k, v in kw.items() if k != "engine"}


def _path(
    engine: str, seconds: float = 1.0, env_id: str = "T1Walk-v0", action=ACTION, **kw
) -> tuple[np.ndarray, np.ndarray, list, object]:
    """The start's joint angles, the torso's path and the feet's contacts each cycle; the env."""
    env = gym.make(env_id, engine=engine, reset_noise=0.0, trial_seconds=seconds, **kw)
    env.reset(seed=0)
    u = env.unwrapped
    q0, _ = u.sim.joint_states()
    u._start_trial(decode(action, *u.param_bounds))
    path, feet = [], []
    while not u.trial.done:
        _, _, left, right, _ = u.trial.sensors()
        feet.append((left > 0, right > 0))
        u.trial.cycle()
        path.append(u.trial.pos)
    assert not u.trial.fell
    return q0, np.array(path), feet, env


@pytest.mark.slow
def test_a_trial_through_the_server_follows_the_in_process_trial():
    """v0: the server's sequential loop, no delay (action 0.1 everywhere, 1 s)."""
    q_in, path_in, feet_in, env_in = _path("mujoco")
    env_in.close()
    q_srv, path_srv, feet_srv, env = _path("rcssservermj")
    proc = env.unwrapped.sim._proc
    assert proc.poll() is None
    assert "--sequential" in proc.args
    # a whole trial through the public API too: the reward's terms sum to it
    env.reset(seed=1)
    _, r, term, _, info = env.step(ACTION)
    assert term and r == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
    env.close()
    assert proc.wait(timeout=30) is not None  # stopped on close
    assert np.abs(q_srv - q_in).max() < 0.005
    assert np.abs(path_srv[4] - path_in[4]).max() < 0.01  # 0.1 s
    assert np.abs(path_srv[49] - path_in[49]).max() < 0.04  # 1 s
    agree = np.mean([a == b for a, b in zip(feet_in[:50], feet_srv[:50], strict=True)])
    assert agree >= 0.9


#: Per game-loop version: (its motors, the torso's tolerance at 2 s (m), the least forward
#: metres at 2 s, the least share of cycles whose feet's flags agree). Measured
#: (docs/league.md), v1 (velocity servos): the start within 0.5 mm, the torso within
#: 8.5 mm at 0.1 s, 1.0 cm at 1 s, 3.6 cm at 2 s, the feet 98 %; v2 (the PD in the
#: motors), four runs: 0.9 mm, 2.6 mm, 1.1-1.4 cm, 6.0-8.6 cm (the server ahead: its runs
#: differ among themselves by 2.5 cm), the feet 85-92 %.
GAME_LOOP = {"T1Walk-v1": ("velocity", 0.08, 0.3, 0.9), "T1Walk-v2": ("pd", 0.12, 0.4, 0.8)}


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(GAME_LOOP))
def test_the_game_loop_through_the_server_follows_the_in_process_trial(env_id):
    """The server's parallel loop, commands one cycle late; the shipped gait, 2 s."""
    motor, at_2s, walked, feet = GAME_LOOP[env_id]
    gait, kw = _gait(env_id), _gait_kwargs(env_id)
    q_in, path_in, feet_in, env = _path("mujoco", 2.0, env_id, gait, **kw)
    env.close()
    q_srv, path_srv, feet_srv, env = _path("rcssservermj", 2.0, env_id, gait, **kw)
    sim = env.unwrapped.sim
    assert "--sequential" not in sim._proc.args and sim.motor == motor
    env.close()
    assert np.abs(q_srv - q_in).max() < 0.005
    assert np.abs(path_srv[0] - path_in[0]).max() < 0.005
    assert np.abs(path_srv[4] - path_in[4]).max() < 0.015  # 0.1 s
    assert np.abs(path_srv[49] - path_in[49]).max() < 0.04  # 1 s
    assert np.abs(path_srv[99] - path_in[99]).max() < at_2s  # 2 s
    assert path_srv[99][0] > walked and path_in[99][0] > walked  # both walk
    agree = np.mean([a == b for a, b in zip(feet_in, feet_srv, strict=True)])
    assert agree >= feet


CHILD = """
import os, signal, sys
import gymnasium as gym
import nao_walk_env
env = gym.make("T1Walk-v0", engine="rcssservermj", reset_noise=0.0, trial_seconds=0.1)
print(env.unwrapped.sim._proc.pid, flush=True)
if sys.argv[1] == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
raise RuntimeError("a crash")
"""


def _gone(pid: int, seconds: float = 30.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
@pytest.mark.parametrize("how", ["exception", "kill"])
def test_the_server_stops_when_its_process_crashes_or_is_killed(how):
    out = subprocess.run(
        [sys.executable, "-c", CHILD, how], capture_output=True, text=True, timeout=120
    )
    assert out.returncode != 0
    pid = int(out.stdout.split()[0])
    assert _gone(pid), f"rcssservermj {pid} still runs after its agent's process {how}"


def test_joint_angles_cannot_be_set_through_the_protocol():
    from nao_walk_env.sim.league_server import ServerSim

    sim = ServerSim.__new__(ServerSim)
    sim.agent = types.SimpleNamespace(percept={"q": [0.0] * 23})
    with pytest.raises(ValueError, match="cannot set joint angles"):
        sim.set_joint_angles(np.full(23, 0.1))


def test_what_the_protocol_cannot_do_is_refused_at_make():
    with pytest.raises(ValueError, match="terrain='flat'"):
        gym.make("T1Walk-v0", engine="rcssservermj", terrain="rough")


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["T1Walk-v0", "T1Walk-v1", "T1Walk-v2"])
def test_nao_walk_play_walks_the_shipped_gait_on_a_running_server(tmp_path, env_id):
    """Each shipped gait on a server in its loop: v0's sequential, v1's and v2's the default."""
    import json

    from nao_walk_env.sim.league_server import _free_port, server_command

    port = _free_port()
    loop = ["--sequential"] if env_id == "T1Walk-v0" else []
    server = subprocess.Popen(
        [server_command(), "--host", "127.0.0.1", "--aport", str(port), "--mport",
         str(_free_port()), "--sync", "--no-realtime", "--no-render", *loop],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        out = subprocess.run(
            [sys.executable, "-m", "nao_walk_runs.cli", "play", str(SHIPPED[env_id]), "--port",
             str(port), "--seconds", "4", "--unum", "3", "--team", "Testers"],
            capture_output=True, text=True, timeout=180,
        )  # fmt: skip
    finally:
        server.send_signal(2)
        server.wait(timeout=30)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["seconds"] == 4.0 and result["start_m"][0] < 0  # beamed into its own half
    # it walks 4 s without a fall, forward (each study's speed includes its start)
    assert not result["fell"] and result["end_m"][0] > result["start_m"][0] + MIN_PLAY_M[env_id]
    assert sum(result["touchdowns"]) >= 1


#: Forward metres in 4 s on the server (the gaits walk 0.52 and 0.37 m/s in their studies,
#: start included; measured here 1.3-1.6 and 1.26 m).
MIN_PLAY_M = {"T1Walk-v0": 1.2, "T1Walk-v1": 0.8, "T1Walk-v2": 1.2}


def test_nao_walk_play_without_a_server_says_so(tmp_path):
    import json

    from nao_walk_env.sim.league_server import _free_port

    gait = tmp_path / "best.json"
    gait.write_text(json.dumps({"normalized": [0.0] * 17, "env_id": "T1Walk-v0"}), "utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "nao_walk_runs.cli", "play", str(gait), "--port",
         str(_free_port())],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert out.returncode == 2 and "no rcssservermj at" in out.stderr
