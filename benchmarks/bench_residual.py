"""Cost of a NaoWalkResidual-v0 episode against the raw PyBullet physics of the same cycles.

In one run, alternating, ``--repeats`` times:

1. ``env``: ``reset(seed)`` and 500 ``step(zero action)`` through ``gym.make``
   (with its TimeLimit, OrderEnforcing and PassiveEnvChecker wrappers): a
   full 10 s episode of the default base gait, one control cycle per step;
2. ``raw``: the same robot restored to the same start state, replaying the
   episode's recorded joint commands (one ``setJointMotorControlArray`` and
   the physics substeps of ``p.stepSimulation()`` per cycle), as
   ``bench_env.py`` does for NaoWalk-v0.

Prints env steps per second and the ratio raw / env (medians over repeats),
in this thread's CPU time and in wall-clock time.

    python benchmarks/bench_residual.py --repeats 5
"""

from __future__ import annotations

import argparse
import statistics

import gymnasium as gym
import numpy as np
import pybullet as p
from bench_env import _Clock

import nao_walk_env  # noqa: F401  (registers the envs)


def run(repeats: int, seed: int, env_kwargs: dict) -> dict[str, float]:
    """Time ``repeats`` episodes and raw replays; medians in seconds."""
    env = gym.make("NaoWalkResidual-v0", **env_kwargs)
    sim = env.unwrapped.sim
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    recorded: list[list[float]] = []
    send = sim.command

    def recording_command(u: np.ndarray) -> None:
        recorded.append(u.tolist())
        send(u)

    rows = []
    for _ in range(repeats):
        recorded.clear()
        sim.command = recording_command
        steps = 0
        with _Clock() as t_env:
            env.reset(seed=seed)
            while True:
                _, _, term, trunc, info = env.step(zero)
                steps += 1
                if term or trunc:
                    break
        sim.command = send

        env.reset(seed=seed)
        ids, torque, cid, robot = sim.joint_ids, sim.torque.tolist(), sim.cid, sim.robot
        substeps = sim.substeps
        with _Clock() as t_raw:
            for u in recorded:
                p.setJointMotorControlArray(
                    robot, ids, p.VELOCITY_CONTROL, targetVelocities=u, forces=torque,
                    physicsClientId=cid,
                )  # fmt: skip
                for _ in range(substeps):
                    p.stepSimulation(physicsClientId=cid)
        rows.append((t_env, t_raw))
    env.close()
    out: dict[str, float] = {"steps": steps, "sim_s": info["sim_time_s"]}
    for kind in ("cpu", "wall"):
        out[f"env_{kind}"] = statistics.median(getattr(r[0], kind) for r in rows)
        out[f"raw_{kind}"] = statistics.median(getattr(r[1], kind) for r in rows)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description="NaoWalkResidual-v0 episode cost vs raw PyBullet")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trial-seconds", type=float, default=10.0)
    args = ap.parse_args()
    r = run(args.repeats, args.seed, {"trial_seconds": args.trial_seconds})
    n = r["steps"]
    print(f"zero-action episode of the default gait: {r['sim_s']:.2f} s simulated, {n} steps, "
          f"median of {args.repeats} repeats")  # fmt: skip
    print(f"{'':22s}{'cpu ms':>10s}{'wall ms':>10s}")
    for label, key in (("env episode", "env"), ("raw replay", "raw")):
        print(f"{label:22s}{r[key + '_cpu'] * 1e3:10.1f}{r[key + '_wall'] * 1e3:10.1f}")
    for kind in ("cpu", "wall"):
        env_t, raw_t = r[f"env_{kind}"], r[f"raw_{kind}"]
        print(f"[{kind}] raw / env {raw_t / env_t:.3f}, "
              f"env overhead {(env_t - raw_t) / n * 1e6:.0f} us/step")  # fmt: skip
    print(f"env steps per second {n / r['env_wall']:.0f} (wall), "
          f"{r['sim_s'] / r['env_wall']:.1f} simulated s per wall s")  # fmt: skip


if __name__ == "__main__":
    main()
