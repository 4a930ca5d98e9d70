"""Cost of a NaoWalk-v0 trial against the raw PyBullet physics of the same motion.

In one run, alternating, ``--repeats`` times:

1. ``env``: ``reset(seed)`` + ``step(DEFAULT_ACTION)``, a full 10 s trial;
2. ``raw``: the same robot restored to the same start state, replaying the
   trial's recorded joint commands: per 20 ms cycle one
   ``setJointMotorControlArray`` and the same physics substeps of
   ``p.stepSimulation()``; the time inside ``stepSimulation`` alone is the
   physics floor.

Prints trials per second, simulated seconds per wall second and the ratios
env / raw-replay and env / stepSimulation-only (medians over repeats), in
this thread's CPU time (``time.thread_time``: another busy process on the
machine does not skew the ratios) and in wall-clock time.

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


class _Clock:
    """Accumulates wall and CPU time of the timed sections."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0

    def __enter__(self) -> _Clock:
        self._w, self._c = time.perf_counter(), time.thread_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall += time.perf_counter() - self._w
        self.cpu += time.thread_time() - self._c


def run(repeats: int, seed: int, env_kwargs: dict, action=None) -> dict[str, float]:
    """Time ``repeats`` env trials and raw replays; medians in seconds.

    :param action: the gait (normalized 17-vector); default ``DEFAULT_ACTION``.
    """
    action = nao_walk_env.DEFAULT_ACTION if action is None else action
    env = gym.make("NaoWalk-v0", **env_kwargs).unwrapped
    sim = env.sim
    recorded: list[list[float]] = []
    send = sim.command

    def recording_command(u: list[float]) -> None:
        recorded.append(list(u))  # the trial sends a list of floats
        send(u)

    rows = []
    for _ in range(repeats):
        recorded.clear()
        sim.command = recording_command
        env.reset(seed=seed)
        with _Clock() as t_env:
            _, _, _, _, info = env.step(action)
        sim.command = send

        # raw replay of the same commands from the same start state
        env.reset(seed=seed)
        ids, torque, cid, robot = sim.joint_ids, sim.torque.tolist(), sim.cid, sim.robot
        substeps = sim.substeps
        t_step = _Clock()
        with _Clock() as t_raw:
            for u in recorded:
                p.setJointMotorControlArray(
                    robot, ids, p.VELOCITY_CONTROL, targetVelocities=u, forces=torque,
                    physicsClientId=cid,
                )  # fmt: skip
                with t_step:
                    for _ in range(substeps):
                        p.stepSimulation(physicsClientId=cid)
        rows.append((t_env, t_raw, t_step))
    env.close()
    out: dict[str, float] = {"cycles": len(recorded), "sim_s": info["sim_time_s"]}
    for kind in ("cpu", "wall"):
        te, tr, ts = (statistics.median(getattr(r[i], kind) for r in rows) for i in range(3))
        out.update({f"env_{kind}": te, f"raw_{kind}": tr, f"step_{kind}": ts})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description="NaoWalk-v0 trial cost vs raw PyBullet")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trial-seconds", type=float, default=10.0)
    ap.add_argument("--gait", default="default", help="a gait name (GAITS) or a best.json")
    args = ap.parse_args()
    from nao_walk_runs.cli import _load_best

    x = np.asarray(_load_best(args.gait)["normalized"], dtype=np.float32)
    r = run(args.repeats, args.seed, {"trial_seconds": args.trial_seconds}, x)
    n = r["cycles"]
    print(f"trial of {args.gait}: {r['sim_s']:.2f} s simulated, {n} control cycles, "
          f"median of {args.repeats} repeats")  # fmt: skip
    print(f"{'':22s}{'cpu ms':>10s}{'wall ms':>10s}")
    rows = (("env trial", "env"), ("raw replay", "raw"), ("stepSimulation only", "step"))
    for label, key in rows:
        print(f"{label:22s}{r[key + '_cpu'] * 1e3:10.1f}{r[key + '_wall'] * 1e3:10.1f}")
    for kind in ("cpu", "wall"):
        env_t, raw_t, step_t = r[f"env_{kind}"], r[f"raw_{kind}"], r[f"step_{kind}"]
        print(f"[{kind}] env / raw replay {env_t / raw_t:.3f}, "
              f"env / stepSimulation {env_t / step_t:.3f}, "
              f"controller+I/O {(env_t - step_t) / n * 1e6:.0f} us/cycle")  # fmt: skip
    print(f"trials per second {1.0 / r['env_wall']:.2f} (wall), "
          f"{r['sim_s'] / r['env_wall']:.1f} simulated s per wall s")  # fmt: skip


if __name__ == "__main__":
    main()
