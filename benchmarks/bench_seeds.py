"""Cost per candidate of K reset seeds per candidate, K = 4 against K = 1, through the run loop.

A constant optimizer asks ``--candidates`` copies of ``DEFAULT_ACTION`` (a gait
that never falls, so every episode is a full trial and the comparison is not
muddied by early falls); the real run loop (:func:`nao_walk_runs.driver.run_optimization`,
serial backend, no held-out evaluation) scores them with K = 1 and K = 4 in
interleaved rounds. Each configuration runs with ``n`` and ``2 n`` candidates and
the difference gives the marginal cost of a candidate (so the env's
construction and the run folder's set-up, paid once per run, are left out).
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

    def _tell(self, candidates, results, fitness) -> None:
        del candidates, results, fitness


def _once(reg: Registry, k: int, n: int, trial_seconds: float, tmp: Path) -> float:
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
    t0 = time.process_time()  # this process's CPU time: the serial backend runs here
    run_optimization(out, cfg, progress=False, registry=reg)
    return (time.process_time() - t0) / n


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
    t1, t4 = [], []
    with tempfile.TemporaryDirectory() as tmp:
        _once(reg, 1, 2, 0.2, Path(tmp))  # imports and env construction off the clock
        for r in range(args.rounds):
            n, ts = args.candidates, args.trial_seconds
            a1, a4 = _once(reg, 1, n, ts, Path(tmp)) * n, _once(reg, 4, n, ts, Path(tmp)) * n
            b1 = _once(reg, 1, 2 * n, ts, Path(tmp)) * 2 * n
            b4 = _once(reg, 4, 2 * n, ts, Path(tmp)) * 2 * n
            t1.append((b1 - a1) / n)
            t4.append((b4 - a4) / n)
            print(
                f"round {r + 1}: K=1 {t1[-1]:.3f} s/candidate, K=4 {t4[-1]:.3f} s/candidate, "
                f"ratio {t4[-1] / t1[-1]:.3f}",
                flush=True,
            )
    m1, m4 = float(np.median(t1)), float(np.median(t4))
    print(
        f"median: K=1 {m1:.3f} s, K=4 {m4:.3f} s per candidate; K=4 / K=1 = {m4 / m1:.3f} "
        "(goal <= 4.05)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
