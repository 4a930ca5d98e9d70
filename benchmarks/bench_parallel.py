"""Trials per second of the evaluation backends, as ratios measured in one run.

Runs the same batch of full trials (``DEFAULT_ACTION``, default 10 s, one
reset seed per trial from the run seed) on the process backend with 1 and 2
workers and on a local Ray with 2 actors. Workers are started and their envs
built before the clock starts (``warmup``), so the figures are steady-state
throughput. Goals: 2 process workers >= 1.8 x one; Ray's overhead over the
2-worker process pool < 10 %.

    python benchmarks/bench_parallel.py [--trials 24] [--trial-seconds 10]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import nao_walk_env
from optimizers.backends import EnvRunner, Job, ProcessBackend, RayBackend, trial_seed


def _measure(backend, jobs: list[Job]) -> tuple[float, list]:
    backend.warmup()
    backend.run(jobs[: backend.workers])  # one trial per worker untimed
    t0 = time.perf_counter()
    res = backend.run(jobs)
    dt = time.perf_counter() - t0
    return len(jobs) / dt, res


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print trials per second and ratios.

    :param argv: command-line arguments.
    """
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=24, help="trials per configuration")
    ap.add_argument("--trial-seconds", type=float, default=10.0, help="simulated s per trial")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)
    env_kwargs = {"trial_seconds": args.trial_seconds}
    action = np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float32)
    jobs = [Job(i, action, trial_seed(0, i)) for i in range(args.trials)]
    load = os.getloadavg()[0]
    print(
        f"load average before the run: {load:.2f} on {os.cpu_count()} cores "
        "(figures are only meaningful on an otherwise idle machine)",
        flush=True,
    )
    figures: dict[str, float] = {}
    results = {}
    for name, make in (
        ("process x1", lambda: ProcessBackend(EnvRunner(env_kwargs), workers=1)),
        ("process x2", lambda: ProcessBackend(EnvRunner(env_kwargs), workers=2)),
        ("ray x2", lambda: RayBackend(EnvRunner(env_kwargs), workers=2)),
    ):
        with make() as be:
            tps, res = _measure(be, jobs)
        figures[name] = tps
        results[name] = [(r.reward, r.info["forward_distance_m"]) for r in res]
        fell = sum(bool(r.info["fell"]) for r in res)
        print(
            f"{name:<11} {tps:6.3f} trials/s  ({args.trials} trials of "
            f"{args.trial_seconds:g} s, {fell} fell)",
            flush=True,
        )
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
                    "same_results": same,
                    **vars(args),
                },
                f,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
