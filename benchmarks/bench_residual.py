"""Cost of a NaoWalkResidual-v0 episode against the raw PyBullet physics of the same cycles.

The episode's joint commands are recorded once (an untimed episode), then in
one run, ``--repeats`` times, four runs take turns of ``--segment`` cycles
(default 50; 500 alternates whole episodes), each in its own PyBullet client,
so that a drifting machine speed hits them alike:

1. ``env``: ``reset(seed)`` and 500 ``step(zero action)`` through ``gym.make``
   (with its TimeLimit, OrderEnforcing and PassiveEnvChecker wrappers): a
   full 10 s episode of the default base gait, one control cycle per step;
2. ``raw``: the same robot restored to the same start state, replaying the
   recorded joint commands (one ``setJointMotorControlArray`` and the
   physics substeps of ``p.stepSimulation()`` per cycle), as ``bench_env.py``
   does for NaoWalk-v0;
3. ``raw + reads``: the raw replay plus the PyBullet reads the env needs every
   cycle (``getJointStates``, ``getContactPoints``,
   ``getBasePositionAndOrientation``, ``getBaseVelocity``): the cost of any env
   that observes the robot, its ratio the floor of the env's;
4. ``minimal env``: the least Gymnasium env that observes the robot
   (:class:`MinimalEnv`, behind the wrappers ``gym.make`` adds): per step
   the action as a list, the recorded command, the physics substeps, the four
   reads and their values as a float32 observation, a reward. No controller:
   its ratio is what any Python env with these reads gets on this machine.

Prints env steps per second and the ratio raw / env (medians over repeats),
in this thread's CPU time and in wall-clock time, and the physics substeps of
each run timed alone: the same work in all three, so their difference is
what the rest of a cycle (the reads, the env's code) does to the caches. With ``--parts``, after
those runs, ``--repeats`` more env episodes time each piece of a step in
place (``perf_counter_ns`` around its calls; medians per step, robust to a
busy machine's preemptions, unlike differences of whole runs): the wrappers,
the action check, the controller, the observation, the sensor reads, the
command, the physics substeps and the trial's and ``step()``'s bookkeeping
(the step's time less all the others).

    python benchmarks/bench_residual.py --repeats 5 [--parts] [--segment 50] [--no-physics]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet as p
from bench_env import _Clock

import nao_walk_env  # noqa: F401  (registers the envs)
from nao_walk_env import nao_walk_residual_v0
from nao_walk_env.controller import CPGController


class MinimalEnv(gym.Env):
    """The least observing env: replays recorded commands on a residual env's sim.

    :param env: an unwrapped ``NaoWalkResidual-v0`` (its sim and its reset).
    :param commands: the joint commands of each cycle.
    """

    def __init__(self, env: gym.Env, commands: list[list[float]]) -> None:
        self.inner, self.commands = env, commands
        self.action_space = env.action_space
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (57,), np.float32)
        self.k = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        super().reset(seed=seed)
        self.inner.reset(seed=seed)  # restores the same start state
        self.k = 0
        return np.zeros(57, np.float32), {}

    def step(self, action: np.ndarray) -> tuple:
        action.tolist()  # the least an env does with an action
        s = self.inner.sim
        robot, cid = s.robot, s.cid
        p.setJointMotorControlArray(
            robot, s.joint_ids, p.VELOCITY_CONTROL, targetVelocities=self.commands[self.k],
            forces=s._torque_list, physicsClientId=cid,
        )  # fmt: skip
        for _ in range(s.substeps):
            p.stepSimulation(physicsClientId=cid)
        states = p.getJointStates(robot, s.joint_ids, physicsClientId=cid)
        force = 0.0
        for ground in s.grounds:
            for cp in p.getContactPoints(robot, ground, physicsClientId=cid):
                force += cp[9]
        pos, orn = p.getBasePositionAndOrientation(robot, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(robot, physicsClientId=cid)
        obs = [st[0] for st in states] + [st[1] for st in states]
        obs += (*pos, *orn, *lin, *ang)
        self.k += 1
        done = self.k == len(self.commands)
        return np.array(obs, np.float32), pos[0], False, done, {"foot_force": force}


def _record(env: gym.Env, seed: int) -> tuple[list[list[float]], dict[str, Any]]:
    """One zero-action episode: its joint commands, cycle by cycle, and its last info."""
    sim = env.unwrapped.sim
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    recorded: list[list[float]] = []
    send = sim.command
    sim.command = lambda cmd: (recorded.append(list(cmd)), send(cmd))[1]
    env.reset(seed=seed)
    while True:
        _, _, term, trunc, info = env.step(zero)
        if term or trunc:
            break
    sim.command = send
    return recorded, info


def _episode_run(env: gym.Env, seed: int, n: int, segment: int, timed_reset: bool):
    """Zero-action steps of ``env`` in segments of ``segment`` cycles (a generator)."""
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=seed)
    if not timed_reset:
        yield  # the reset is not timed: as the raw replay's
    for k in range(1, n + 1):
        env.step(zero)
        if k % segment == 0 and k < n:
            yield


def _raw_run(e: gym.Env, recorded: list, seed: int, segment: int, spent: list, reads: bool):
    """The recorded commands replayed in ``e``'s client, with or without the four reads."""
    e.reset(seed=seed)
    yield  # the reset is not timed: the replay starts from the restored state
    s = e.unwrapped.sim
    ids, torque, cid, robot = s.joint_ids, s.torque.tolist(), s.cid, s.robot
    substeps, grounds, ns = s.substeps, s.grounds, time.perf_counter_ns
    for k, cmd in enumerate(recorded, start=1):
        if reads:
            p.getJointStates(robot, ids, physicsClientId=cid)
            for ground in grounds:
                p.getContactPoints(robot, ground, physicsClientId=cid)
            p.getBasePositionAndOrientation(robot, physicsClientId=cid)
            p.getBaseVelocity(robot, physicsClientId=cid)
        p.setJointMotorControlArray(
            robot, ids, p.VELOCITY_CONTROL, targetVelocities=cmd, forces=torque,
            physicsClientId=cid,
        )  # fmt: skip
        t = ns()
        for _ in range(substeps):
            p.stepSimulation(physicsClientId=cid)
        spent.append(ns() - t)
        if k % segment == 0 and k < len(recorded):
            yield


def _interleave(runs: dict[str, Iterator[None]]) -> dict[str, _Clock]:
    """Advance the runs a segment each in turn until all are done; each run's clock."""
    clocks = {key: _Clock() for key in runs}
    while runs:
        for key, segments in list(runs.items()):
            with clocks[key]:
                done = next(segments, StopIteration) is StopIteration
            if done:
                del runs[key]
    return clocks


def run(
    repeats: int, seed: int, env_kwargs: dict, parts: bool = False, segment: int = 50
) -> dict[str, Any]:
    """Time ``repeats`` rounds of the three runs, interleaved by ``segment`` cycles.

    :return: medians in seconds per run (``env_cpu``, ``raw_wall`` ...), the
        step count and, with ``parts``, :func:`time_parts`'s figures.
    """
    env = gym.make("NaoWalkResidual-v0", **env_kwargs)
    sim = env.unwrapped.sim
    recorded, info = _record(env, seed)
    n = len(recorded)
    # the replays run in PyBullet clients of their own, so that the runs can interleave
    replay_envs = [gym.make("NaoWalkResidual-v0", **env_kwargs) for _ in range(3)]
    # the wrappers gym.make puts around an env, around the minimal one
    minimal = gym.wrappers.TimeLimit(
        gym.wrappers.OrderEnforcing(
            gym.wrappers.PassiveEnvChecker(MinimalEnv(replay_envs[2].unwrapped, recorded))
        ),
        max_episode_steps=n,
    )
    # the physics substeps of each run, timed alone: the same work in all three, so
    # a difference is what the rest of the run's cycle does to the caches
    physics: dict[str, list[int]] = {"env": [], "raw": [], "reads": []}
    ns, advance = time.perf_counter_ns, sim.advance

    def timed_advance(substeps: int | None = None) -> None:
        t = ns()
        advance(substeps)
        physics["env"].append(ns() - t)

    times: dict[str, list[_Clock]] = {"env": [], "raw": [], "reads": [], "minimal": []}
    sim.advance = timed_advance
    for _ in range(repeats):
        runs = {
            "env": _episode_run(env, seed, n, segment, timed_reset=True),
            "raw": _raw_run(replay_envs[0], recorded, seed, segment, physics["raw"], False),
            "reads": _raw_run(replay_envs[1], recorded, seed, segment, physics["reads"], True),
            "minimal": _episode_run(minimal, seed, n, segment, timed_reset=False),
        }
        for key in ("raw", "reads", "minimal"):
            next(runs[key])  # their untimed resets
        for key, clock in _interleave(runs).items():
            times[key].append(clock)
    del sim.advance  # the class's method again
    out: dict[str, Any] = {"steps": n, "sim_s": info["sim_time_s"]}
    for key, ts in physics.items():
        out[f"{key}_physics_us"] = (statistics.median(ts) / 1e3, statistics.mean(ts) / 1e3)
    for key, ts in times.items():
        for kind in ("cpu", "wall"):
            out[f"{key}_{kind}"] = statistics.median(getattr(t, kind) for t in ts)
    if parts:
        out["parts"] = time_parts(env, seed, repeats)
    for e in [env, *replay_envs]:
        e.close()
    return out


def time_parts(env: gym.Env, seed: int, episodes: int) -> dict[str, float]:
    """Median wall time (us) of each piece of a step, timed in place over ``episodes`` episodes.

    ``perf_counter_ns`` around every call of the pieces (its cost, about
    0.1 us a call, is included in the outer pieces).
    """
    u = env.unwrapped
    sim, trial = u.sim, u.trial
    samples: dict[str, list[int]] = {}
    clock = time.perf_counter_ns

    def timed(name: str, f: Callable[..., Any]) -> Callable[..., Any]:
        calls = samples.setdefault(name, [])

        def call(*args: Any, **kwargs: Any) -> Any:
            t = clock()
            result = f(*args, **kwargs)
            calls.append(clock() - t)
            return result

        return call

    instance = [(sim, n) for n in ("joint_lists", "contacts", "base", "command", "advance")]
    instance += [(trial, "cycle"), (u, "_observation"), (u, "step")]
    shared = [(CPGController, "step_list"), (nao_walk_residual_v0, "check_action")]
    saved = [getattr(obj, name) for obj, name in shared]
    action_c = u._action_c  # the compiled action check, if built (else check_action runs)
    try:
        for obj, name in instance + shared:
            setattr(obj, name, timed(name, getattr(obj, name)))
        if action_c is not None:
            u._action_c = timed("check_action", action_c)
        samples["wrapped"] = _step_times(env, seed, episodes)
    finally:
        for obj, name in instance:
            delattr(obj, name)  # the class's method again
        for (obj, name), f in zip(shared, saved, strict=True):
            setattr(obj, name, f)
        u._action_c = action_c
    m = {k: statistics.median(v) / 1e3 for k, v in samples.items()}
    reads = m["joint_lists"] + m["contacts"] + m["base"]
    return {
        "gymnasium wrappers": m["wrapped"] - m["step"],
        "action check": m["check_action"],
        "controller": m["step_list"],
        # the observation reads the next cycle's joints and contacts
        "observation (besides its reads)": m["_observation"] - m["joint_lists"] - m["contacts"],
        "trial and step() bookkeeping": m["step"]
        - m["check_action"]
        - m["_observation"]
        - m["advance"]
        - m["step_list"]
        - m["command"]
        - m["base"],
        "sensor reads (joints, contacts, base)": reads,
        "command (also in the raw replay)": m["command"],
        "all but the physics": m["wrapped"] - m["advance"],
        "physics substeps": m["advance"],
    }


def time_without_physics(env: gym.Env, seed: int, episodes: int) -> tuple[float, float]:
    """Median wall time (us) of a step with the physics substeps switched off, and with them.

    The same calls on the same (then motionless) robot: the difference
    between the first and the step's cost less its physics in place is what
    the physics does to the rest of the cycle through the caches.
    """
    sim = env.unwrapped.sim
    sim.advance = lambda substeps=None: None
    try:
        off = _step_times(env, seed, episodes)
    finally:
        del sim.advance  # the class's method again
    on = _step_times(env, seed, episodes)
    return statistics.median(off) / 1e3, statistics.median(on) / 1e3


def _step_times(env: gym.Env, seed: int, episodes: int) -> list[int]:
    """Wall time (ns) of every zero-action step of ``episodes`` episodes from ``seed``."""
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    clock = time.perf_counter_ns
    times = []
    for _ in range(episodes):
        env.reset(seed=seed)
        while True:
            t = clock()
            _, _, term, trunc, _ = env.step(zero)
            times.append(clock() - t)
            if term or trunc:
                break
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description="NaoWalkResidual-v0 episode cost vs raw PyBullet")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trial-seconds", type=float, default=10.0)
    ap.add_argument("--parts", action="store_true", help="also take the per-cycle cost apart")
    ap.add_argument(
        "--segment", type=int, default=50, help="cycles per turn of the interleaved runs"
    )
    ap.add_argument(
        "--no-physics", action="store_true", help="also time steps with the physics switched off"
    )
    args = ap.parse_args()
    kw = {"trial_seconds": args.trial_seconds}
    r = run(args.repeats, args.seed, kw, args.parts, max(1, args.segment))
    n = r["steps"]
    print(f"zero-action episode of the default gait: {r['sim_s']:.2f} s simulated, {n} steps, "
          f"median of {args.repeats} repeats, interleaved by {args.segment} cycles")  # fmt: skip
    print(f"{'':22s}{'cpu ms':>10s}{'wall ms':>10s}")
    labels = (("env episode", "env"), ("raw replay", "raw"), ("raw + reads", "reads"),
              ("minimal env", "minimal"))  # fmt: skip
    for label, key in labels:
        print(f"{label:22s}{r[key + '_cpu'] * 1e3:10.1f}{r[key + '_wall'] * 1e3:10.1f}")
    for kind in ("cpu", "wall"):
        env_t, raw_t, reads_t = r[f"env_{kind}"], r[f"raw_{kind}"], r[f"reads_{kind}"]
        print(f"[{kind}] raw / env {raw_t / env_t:.3f}, "
              f"env overhead {(env_t - raw_t) / n * 1e6:.0f} us/step; "
              f"floor raw / (raw + reads) {raw_t / reads_t:.3f}; "
              f"raw / minimal env {raw_t / r[f'minimal_{kind}']:.3f}")  # fmt: skip
    print("physics substeps per step, timed alone (us, median / mean): " + ", ".join(
        f"{label} {r[key + '_physics_us'][0]:.1f} / {r[key + '_physics_us'][1]:.1f}"
        for label, key in (("env", "env"), ("raw", "raw"), ("raw + reads", "reads"))
    ))  # fmt: skip
    print(f"env steps per second {n / r['env_wall']:.0f} (wall), "
          f"{r['sim_s'] / r['env_wall']:.1f} simulated s per wall s")  # fmt: skip
    if args.no_physics:
        env = gym.make("NaoWalkResidual-v0", **kw)
        off, on = time_without_physics(env, args.seed, args.repeats)
        env.close()
        print(f"a step with the physics switched off {off:.1f} us, with it {on:.1f} us (medians)")
    if args.parts:
        print("per step, timed in place (median wall us; the parts' medians need not add up):")
        parts = r["parts"]
        for label, us in parts.items():
            print(f"  {label:40s}{us:8.1f}")
        # the raw replay does the physics and the command; the env all of it
        physics, command = parts["physics substeps"], parts["command (also in the raw replay)"]
        ratio = (physics + command) / (physics + parts["all but the physics"])
        print(f"raw / env from the parts: {ratio:.3f}")


if __name__ == "__main__":
    main()
