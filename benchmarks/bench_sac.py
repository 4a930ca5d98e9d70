"""SAC gradient updates per second on this machine, with the residual study's settings.

Builds the SAC of ``baselines.sb3_residual.ALGOS["sac"]`` (MLP 128x128, batch
256) on ``NaoWalkResidual-v0``'s spaces (60 observations, 13 actions), fills
its replay buffer with random transitions (no physics, so only the learner is
timed), and times ``model.train(gradient_steps=N)`` on one torch thread (as the
driver runs it) and on all cores. Prints updates per second and, for scale,
the env steps per second of the residual env's zero-action episode.

    python benchmarks/bench_sac.py [--updates 2000]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the figures."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC

    from baselines.sb3_residual import ALGOS
    from nao_walk_runs.policies import make_env

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--updates", type=int, default=2000, help="gradient steps per measurement")
    args = ap.parse_args(argv)
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    env = make_env("nao_walk_env:NaoWalkResidual-v0", {})
    opts = {k: v for k, v in ALGOS["sac"].items() if k != "policy_kwargs"}
    opts["learning_starts"] = 0
    model = SAC(
        "MlpPolicy",
        env,
        seed=0,
        device="cpu",
        verbose=0,
        policy_kwargs=dict(ALGOS["sac"]["policy_kwargs"]),
        **opts,
    )
    rng = np.random.default_rng(0)
    buf = model.replay_buffer
    obs_dim = env.observation_space.shape[0]
    act_dim = env.action_space.shape[0]
    for _ in range(20_000):
        buf.add(
            rng.normal(size=(1, obs_dim)).astype(np.float32),
            rng.normal(size=(1, obs_dim)).astype(np.float32),
            rng.uniform(-1, 1, size=(1, act_dim)).astype(np.float32),
            rng.normal(size=(1,)).astype(np.float32),
            np.zeros(1, dtype=np.float32),
            [{}],
        )
    model._setup_learn(total_timesteps=1)  # noqa: SLF001  (logger, as learn() would)
    for threads in (1, os.cpu_count() or 1):
        torch.set_num_threads(threads)
        model.train(gradient_steps=50, batch_size=256)  # warm-up
        t0 = time.perf_counter()
        model.train(gradient_steps=args.updates, batch_size=256)
        dt = time.perf_counter() - t0
        print(
            f"torch threads {threads}: {args.updates / dt:.0f} SAC updates/s "
            f"({1000 * dt / args.updates:.2f} ms per update, batch 256)"
        )
    env.close()
    raw = gym.make("NaoWalkResidual-v0")
    raw.reset(seed=0)
    zero = np.zeros(raw.action_space.shape, dtype=np.float32)
    t0, n = time.perf_counter(), 0
    done = False
    while not done:
        _, _, term, trunc, _ = raw.step(zero)
        n += 1
        done = term or trunc
    dt = time.perf_counter() - t0
    print(f"residual env, zero action: {n / dt:.0f} env steps/s ({n} steps)")
    raw.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
