"""paper-es crossover variants on cheap numpy functions (no env, no PyBullet).

Runs ``paper-es`` (defaults otherwise: mu = lam = 40, sigma 0.2, init_threshold
None) through :func:`optimizers.minimize` on shifted sphere, Rastrigin and
Rosenbrock (17-D, bounds (-1, 1), value = -f) for several seeds and the
configurations

- ``crossover_parents`` 2 vs 0 (the centroid of all mu parents) x
  ``mutate_after_crossover`` True vs False, at ``crossover_rate`` 0.05;
- ``crossover_rate`` 0 (no crossover at all);

and prints, per function and configuration, the median [IQR] of the final
best f and two-sided Mann-Whitney U p-values against the former default
(2 parents, mutated) and against the paper's reading (the centroid of all mu
parents, not mutated).

    python experiments/crossover.py --seeds 20 --budget 2000
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.stats import mannwhitneyu

from optimizers import minimize

DIM = 17
#: The optimum of every function, away from the box centre.
SHIFT = 0.5 * np.sin(1.0 + 2.0 * np.arange(DIM))


def sphere(x: np.ndarray) -> float:
    return float(np.sum((x - SHIFT) ** 2))


def rastrigin(x: np.ndarray) -> float:
    z = 2.56 * (x - SHIFT)
    return float(10.0 * len(z) + np.sum(z**2 - 10.0 * np.cos(2.0 * np.pi * z)))


def rosenbrock(x: np.ndarray) -> float:
    z = 2.0 * (x - SHIFT) + 1.0  # optimum z = 1 at x = SHIFT
    return float(np.sum(100.0 * (z[1:] - z[:-1] ** 2) ** 2 + (1.0 - z[:-1]) ** 2))


FUNCTIONS = {"sphere": sphere, "rastrigin": rastrigin, "rosenbrock": rosenbrock}

BASELINE = "k=2, mutated"
PAPER = "all mu, not mutated"
CONFIGS = {
    BASELINE: {"crossover_parents": 2, "mutate_after_crossover": True},
    "k=2, not mutated": {"crossover_parents": 2, "mutate_after_crossover": False},
    "all mu, mutated": {"crossover_parents": 0, "mutate_after_crossover": True},
    "all mu, not mutated": {"crossover_parents": 0, "mutate_after_crossover": False},
    "no crossover (rate 0)": {"crossover_rate": 0.0},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=int, default=2000)
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(f"paper-es, dim {DIM}, budget {args.budget}, seeds 0..{args.seeds - 1}")
    print(f"| function | configuration | median best f [IQR] | p vs {BASELINE} | p vs {PAPER} |")
    print("|---|---|---|---|---|")
    for fname, fun in FUNCTIONS.items():
        finals: dict[str, np.ndarray] = {}
        for cname, opts in CONFIGS.items():
            finals[cname] = np.array(
                [
                    minimize(
                        fun, DIM, optimizer="paper-es", budget=args.budget, seed=s, options=opts
                    ).fun
                    for s in range(args.seeds)
                ]
            )
        for cname, v in finals.items():
            q1, med, q3 = np.percentile(v, [25, 50, 75])
            p = [
                "-"
                if cname == ref
                else f"{mannwhitneyu(v, finals[ref], alternative='two-sided').pvalue:.3g}"
                for ref in (BASELINE, PAPER)
            ]
            print(f"| {fname} | {cname} | {med:.4g} [{q1:.4g}, {q3:.4g}] | {p[0]} | {p[1]} |")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
