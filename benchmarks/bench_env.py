"""Cost of a NaoWalk-v0 trial against the raw PyBullet physics of the same motion.

In one run, alternating, ``--repeats`` times:

1. ``env``: ``reset(seed)`` + ``step(DEFAULT_ACTION)``, a full 10 s trial;
2. ``raw``: the same robot restored to the same start state, replaying the
   trial's recorded joint commands: per 20 ms cycle one
   ``setJointMotorControlArray`` and the same physics substeps of
   ``p.stepSimulation()``; the time inside ``stepSimulation`` alone is the
   physics floor.

Prints trials per second, simulated seconds per wall second and the ratios
env / raw-replay and env / stepSimulation-only (medians over repeats).

    python benchmarks/bench_env.py --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import pybullet as p

import nao_walk_env


def run(repeats: int, seed: int, env_kwargs: dict) -> dict[str, float]:
    env = gym.make("NaoWalk-v0", **env_kwargs).unwrapped
    sim = env.sim
    recorded: list[list[float]] = []
    send = sim.command

    def recording_command(u: np.ndarray) -> None:
        recorded.append(u.tolist())
        send(u)

    t_env, t_raw, t_step, sim_s = [], [], [], []
    for _ in range(repeats):
        recorded.clear()
        sim.command = recording_command
        env.reset(seed=seed)
        t0 = time.perf_counter()
        _, _, _, _, info = env.step(nao_walk_env.DEFAULT_ACTION)
        t_env.append(time.perf_counter() - t0)
        sim.command = send
        sim_s.append(info["sim_time_s"])

        # raw replay of the same commands from the same start state
        env.reset(seed=seed)
        ids, torque, cid, robot = sim.joint_ids, sim.torque.tolist(), sim.cid, sim.robot
        substeps = sim.substeps
        stepping = 0.0
        t0 = time.perf_counter()
        for u in recorded:
            p.setJointMotorControlArray(
                robot, ids, p.VELOCITY_CONTROL, targetVelocities=u, forces=torque,
                physicsClientId=cid,
            )  # fmt: skip
            s0 = time.perf_counter()
            for _ in range(substeps):
                p.stepSimulation(physicsClientId=cid)
            stepping += time.perf_counter() - s0
        t_raw.append(time.perf_counter() - t0)
        t_step.append(stepping)
    env.close()
    te, tr, ts = (statistics.median(v) for v in (t_env, t_raw, t_step))
    return {
        "cycles": len(recorded),
        "sim_s": sim_s[-1],
        "env_s": te,
        "raw_s": tr,
        "step_s": ts,
        "trials_per_s": 1.0 / te,
        "sim_per_wall": sim_s[-1] / te,
        "env_over_raw": te / tr,
        "env_over_step": te / ts,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description="NaoWalk-v0 trial cost vs raw PyBullet")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trial-seconds", type=float, default=10.0)
    args = ap.parse_args()
    r = run(args.repeats, args.seed, {"trial_seconds": args.trial_seconds})
    print(f"trial: {r['sim_s']:.2f} s simulated, {r['cycles']} control cycles, "
          f"median of {args.repeats}")  # fmt: skip
    print(f"env trial            {r['env_s'] * 1e3:8.1f} ms  ({r['trials_per_s']:.2f} trials/s, "
          f"{r['sim_per_wall']:.1f} sim s per wall s)")  # fmt: skip
    print(f"raw replay           {r['raw_s'] * 1e3:8.1f} ms")
    print(f"stepSimulation only  {r['step_s'] * 1e3:8.1f} ms")
    print(f"env / raw replay     {r['env_over_raw']:.3f}")
    print(f"env / stepSimulation {r['env_over_step']:.3f}")
    print(f"controller + I/O per cycle: {(r['env_s'] - r['step_s']) / r['cycles'] * 1e6:.1f} us")


if __name__ == "__main__":
    main()
