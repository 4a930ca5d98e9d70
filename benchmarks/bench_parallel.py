"""Trials per second of the evaluation backends, as ratios measured in one run.

Runs the same batch of full trials (``DEFAULT_ACTION``, default 10 s, one
reset seed per trial from the run seed) on the process backend with 1 and 2
workers and on a local Ray with 2 actors. Workers are started and their envs
built before the clock starts (``warmup``), so the figures are steady-state
throughput. Goals: 2 process workers >= 1.8 x one; Ray's overhead over the
2-worker process pool < 10 %.

    python benchmarks/bench_parallel.py [--trials 8] [--rounds 3] [--trial-seconds 10]

The three backends are kept alive side by side and measured in interleaved
rounds (x1, x2, Ray, x1, x2, Ray, ...), because this VM's speed drifts by tens
of percent from minute to minute.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import nao_walk_env
from nao_walk_runs.backends import EnvRunner, Job, ProcessBackend, RayBackend
from nao_walk_runs.task import train_seed


def _timed(backend, jobs: list[Job]) -> tuple[float, list]:
    t0 = time.perf_counter()
    res = backend.run(jobs)
    return time.perf_counter() - t0, res


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print trials per second and ratios.

    :param argv: command-line arguments.
    """
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=8, help="trials per configuration and round")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    ap.add_argument("--trial-seconds", type=float, default=10.0, help="simulated s per trial")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)
    # wall_time_s (opt-in) measures how busy the workers are
    env_kwargs = {"trial_seconds": args.trial_seconds, "info_wall_time": True}
    action = np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float32)
    jobs = [Job(i, action, train_seed(0, i)) for i in range(args.trials)]
    load = os.getloadavg()[0]
    print(
        f"load average before the run: {load:.2f} on {os.cpu_count()} cores "
        "(figures are only meaningful on an otherwise idle machine)",
        flush=True,
    )
    backends = {
        "process x1": ProcessBackend(EnvRunner(env_kwargs), workers=1),
        "process x2": ProcessBackend(EnvRunner(env_kwargs), workers=2),
        "ray x2": RayBackend(EnvRunner(env_kwargs), workers=2),
    }
    elapsed = dict.fromkeys(backends, 0.0)
    busy = dict.fromkeys(backends, 0.0)  # sum of the trials' own wall time (info)
    results: dict[str, list] = {}
    fell = 0
    try:
        for be in backends.values():  # start workers, build envs, two trials each untimed
            be.warmup()
            be.run(jobs[: 2 * be.workers])
        # Interleaved rounds: a slow drift of the machine's speed hits every backend alike.
        for _ in range(args.rounds):
            for name, be in backends.items():
                dt, res = _timed(be, jobs)
                elapsed[name] += dt
                busy[name] += sum(float(r.info["wall_time_s"]) for r in res)
                results[name] = [(r.reward, r.info["forward_distance_m"]) for r in res]
                fell = sum(bool(r.info["fell"]) for r in res)
    finally:
        for be in backends.values():
            be.close()
    n = args.trials * args.rounds
    figures = {name: n / t for name, t in elapsed.items()}
    util = {name: busy[name] / (elapsed[name] * backends[name].workers) for name in backends}
    for name, tps in figures.items():
        print(
            f"{name:<11} {tps:6.3f} trials/s  ({n} trials of {args.trial_seconds:g} s; "
            f"{busy[name] / n:.3f} s per trial inside the env, workers busy {util[name]:.1%})"
        )
    print(f"trials that fell: {fell} of {args.trials} per batch")
    same = results["process x1"] == results["process x2"] == results["ray x2"]
    scaling = figures["process x2"] / figures["process x1"]
    overhead = 1.0 - figures["ray x2"] / figures["process x2"]
    print(f"2 workers / 1 worker (process): {scaling:.2f}x  (goal >= 1.8x)")
    print(f"Ray overhead vs process pool, 2 workers: {overhead:+.1%}  (goal < 10%)")
    print(f"same results on every backend: {same}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(
                {
                    "trials_per_s": figures,
                    "scaling_2_over_1": scaling,
                    "ray_overhead": overhead,
                    "worker_utilization": util,
                    "same_results": same,
                    "load_before": load,
                    **vars(args),
                },
                f,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
