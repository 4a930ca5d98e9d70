"""A T1 trial in-process against the same trial through rcssservermj, in one run.

Alternating ``--repeats`` times: ``--env-id`` (``T1Walk-v0``; ``T1Walk-v2``: the
game loop, the PD in the server's motors) on ``engine="mujoco"`` (the
server's model and physics in this process) and on ``engine="rcssservermj"``
(the server in its own process, over TCP), each ``reset(seed)`` +
``step(gait)`` of a ``--seconds`` trial; printed: the wall time per 20 ms cycle
of each (median), the ratio server / in-process, and each against real time.

    python benchmarks/bench_league.py --repeats 3 --seconds 5
    python benchmarks/bench_league.py --repeats 3 --seconds 5 --env-id T1Walk-v2
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import nao_walk_env  # noqa: F401 (registers the envs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--env-id", default="T1Walk-v0",
                    choices=("T1Walk-v0", "T1Walk-v1", "T1Walk-v2"))  # fmt: skip
    args = ap.parse_args()
    action = np.full(17, 0.1, dtype=np.float32)
    envs = {
        e: gym.make(args.env_id, engine=e, reset_noise=0.0, trial_seconds=args.seconds)
        for e in ("mujoco", "rcssservermj")
    }
    per_cycle: dict[str, list[float]] = {e: [] for e in envs}
    for _ in range(args.repeats):
        for engine, env in envs.items():
            env.reset(seed=0)
            t = time.perf_counter()
            _, _, _, _, info = env.step(action)
            cycles = max(1, round(info["sim_time_s"] / 0.02))
            per_cycle[engine].append((time.perf_counter() - t) / cycles)
    for env in envs.values():
        env.close()
    med = {e: statistics.median(v) for e, v in per_cycle.items()}
    for e, v in med.items():
        print(f"{e}: {1000 * v:.2f} ms per cycle ({0.02 / v:.1f}x real time)")
    print(f"server / in-process: {med['rcssservermj'] / med['mujoco']:.1f}")


if __name__ == "__main__":
    main()
