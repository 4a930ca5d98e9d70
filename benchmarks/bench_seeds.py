"""Cost per candidate of K reset seeds per candidate, K = 4 against K = 1, through the run loop.

A constant optimizer asks ``--candidates`` copies of ``DEFAULT_ACTION`` (a gait
that never falls, so every episode is a full trial and the comparison is not
muddied by early falls); the real run loop (:func:`nao_walk_runs.driver.run_optimization`,
serial backend, no held-out evaluation) scores them with K = 1 and K = 4 in
interleaved rounds. The CPU time inside the episodes (``reset`` + ``step``) is
measured apart from the rest of the run (the machinery: optimizer, journal,
aggregation, records, checkpoints, reports, the env's construction), so the
cost per candidate is ``K x episode + machinery(K)`` with one episode cost
for both K (this VM's speed drifts by tens of percent between runs; the
decomposition keeps that drift out of the ratio).
Goal: K = 4 costs at most 4.05 x K = 1 per candidate, i.e. the machinery
around the K episodes (journal, aggregation, records) adds little to the
physics. Times are this process's CPU time (the serial backend runs the
episodes in this process), so other load on the machine barely moves them.

    python benchmarks/bench_seeds.py [--candidates 4] [--rounds 3] [--trial-seconds 10]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nao_walk_runs.backends import EnvRunner
from nao_walk_runs.driver import prepare_config, run_optimization
from optimizers.base import BaseOptions, Optimizer
from optimizers.registry import Registry, default_registry


@dataclass(frozen=True)
class _Opts(BaseOptions):
    pass


class ConstantOptimizer(Optimizer):
    """Asks the start point ``x0`` again and again (a benchmark fixture)."""

    Options = _Opts

    def _ask(self, max_n: int) -> np.ndarray:
        return np.repeat(self.to_unit(self.x0)[None, :], min(2, max_n), axis=0)

    def _tell(self, candidates, results, losses) -> None:
        del candidates, results, losses


_IN_ENV = [0.0]  # CPU seconds spent inside episodes (reset + step) in this process


def _timed_call(self: EnvRunner, job: object) -> dict:
    t0 = time.process_time()
    try:
        return _CALL(self, job)
    finally:
        _IN_ENV[0] += time.process_time() - t0


_CALL = EnvRunner.__call__
EnvRunner.__call__ = _timed_call  # the serial backend calls it in this process


def _once(reg: Registry, k: int, n: int, trial_seconds: float, tmp: Path) -> tuple[float, float]:
    cfg = prepare_config(
        "constant",
        {},
        n * k,
        0,
        {"trial_seconds": trial_seconds},
        seeds_per_candidate=k,
        holdout=0,
        backend="serial",
        workers=1,
        registry=reg,
    )
    out = Path(tempfile.mkdtemp(dir=tmp))
    os.rmdir(out)
    _IN_ENV[0] = 0.0
    t0 = time.process_time()  # this process's CPU time: the serial backend runs here
    run_optimization(out, cfg, progress=False, registry=reg)
    total = time.process_time() - t0
    return total, _IN_ENV[0]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print seconds per candidate and the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--candidates", type=int, default=4, help="n: runs of n and 2n candidates")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    ap.add_argument("--trial-seconds", type=float, default=10.0, help="simulated s per episode")
    args = ap.parse_args(argv)
    reg = default_registry()
    reg.register("constant", ConstantOptimizer)
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    ep, m1, m4 = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        _once(reg, 1, 2, 0.2, Path(tmp))  # imports off the clock
        for r in range(args.rounds):
            n, ts = args.candidates, args.trial_seconds
            for k, m in ((1, m1), (4, m4)):
                total, env = _once(reg, k, n, ts, Path(tmp))
                ep.append(env / (n * k))
                m.append((total - env) / n)
            print(
                f"round {r + 1}: episode {ep[-1]:.3f} s; machinery per candidate: "
                f"K=1 {1000 * m1[-1]:.1f} ms, K=4 {1000 * m4[-1]:.1f} ms",
                flush=True,
            )
    e, a1, a4 = (float(np.median(v)) for v in (ep, m1, m4))
    ratio = (4 * e + a4) / (e + a1)
    print(
        f"median episode {e:.3f} CPU s; machinery per candidate K=1 {1000 * a1:.1f} ms, "
        f"K=4 {1000 * a4:.1f} ms"
    )
    print(
        f"K=4 / K=1 cost per candidate = (4 x episode + machinery K=4) / (episode + "
        f"machinery K=1) = {ratio:.4f} (goal <= 4.05)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
