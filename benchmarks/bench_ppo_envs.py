"""PPO's time per env step on the per-cycle env with one env and with ``n_envs`` side by side.

Trains the driver's PPO (``baselines.sb3_residual.ALGOS["ppo"]``, MLP 64x64,
batch 128, 5 epochs) on ``NaoWalkResidual-v1`` on MuJoCo's 1 cm rough floors
(``imu-phase`` observation, as issue 20's per-cycle study does) on one torch
thread, once with one env and ``n_steps`` 1024, once with ``--envs`` envs in a
``DummyVecEnv`` and ``n_steps`` 1024 / envs: the same samples per update. Each
measurement interleaves the two settings ``--repeats`` times and keeps the
median; the ratio is measured in this one run. One policy call serves all the
envs of a step, which is where the time goes with one env.

    python benchmarks/bench_ppo_envs.py [--steps 8192] [--envs 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def _ms_per_step(n_envs: int, steps: int) -> float:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from baselines.sb3_residual import ALGOS
    from nao_walk_runs.policies import make_env

    torch.set_num_threads(1)  # as the driver runs
    kw = {"engine": "mujoco", "terrain": "rough", "terrain_amplitude": 0.01}
    kw.update({"residual_scale": 0.3, "fall_penalty": 2.0})
    venv = make_vec_env(
        lambda: make_env("nao_walk_env:NaoWalkResidual-v1", kw, "imu-phase"), n_envs=n_envs
    )
    opts = dict(ALGOS["ppo"], n_steps=1024 // n_envs)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", verbose=0, **opts)
    t = time.perf_counter()
    model.learn(steps)
    dt = time.perf_counter() - t
    venv.close()
    return 1000.0 * dt / model.num_timesteps


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=8192, help="env steps per measurement")
    ap.add_argument("--envs", type=int, default=8, help="envs side by side")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    if args.envs < 2 or 1024 % args.envs:
        ap.error("--envs must be at least 2 and divide 1024")
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    one, many = [], []
    for _ in range(args.repeats):
        one.append(_ms_per_step(1, args.steps))
        many.append(_ms_per_step(args.envs, args.steps))
    a, b = statistics.median(one), statistics.median(many)
    print(f"1 env: {a:.3f} ms per env step; {args.envs} envs: {b:.3f} ms per env step")
    print(f"ratio 1 env / {args.envs} envs: x{a / b:.2f} (median of {args.repeats})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
