"""Choose the stride reflex's landing window on training floors (never on held-out seeds).

    python experiments/landing_reflex.py --episodes 60 --flat-episodes 200 --workers 2 \
        --windows 0.30:1.5,0.35:1.5,0.40:1.4,0.45:1.5,0.50:1.5 \
        --json docs/results/landing-reflex/training_grid.json.gz

The stride reflex (:mod:`nao_walk_env.stride_reflex`) at the setting of
BENCHMARKS.md, "A stride reflex" (yaw-rate energy 1.6 rad^2/s^2, cap 2 cm,
tau 0.6 s), with its second trigger, ``reflex_landing_window``: a landing
after ``--after`` seconds whose phase offset lies outside the window fires it.
On the training reset seeds of run seed ``--run-seed``
(:func:`nao_walk_runs.task.train_seed`: even, so never a held-out seed;
rough floors ``train_seed(run, i)``, flat resets ``train_seed(run, 1000 + i)``):

1. Rough 1 cm floors crossed without a fall, for the yaw trigger alone and
   for each window, on the same ``--episodes`` floors.
2. Flat resets on which each window would fire, counted from one flat walk per
   reset with the window observing only (``(-pi, pi)``, which no offset
   leaves): a flat walk is the yaw-only reflex's until the first firing, so a
   window fires on a reset exactly when the yaw trigger fires there or the
   walk's ``reflex_landing_range_rad`` leaves the window.

The held-out figures of the chosen window come from ``nao-walk evaluate``
(BENCHMARKS.md, "A stride reflex").
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from stride_reflex import ROUGH, record, walk, write_json


def _trial(job: tuple[dict, int]) -> dict:
    kw, seed = job
    info = walk(kw, seed)
    return {
        **record(seed, info),
        "by_landing": info.get("reflex_by_landing"),
        "landing_range_rad": info.get("reflex_landing_range_rad"),
    }


def _windows(text: str) -> list[tuple[float, float]]:
    out = []
    for item in text.split(","):
        low, high = (float(v) for v in item.split(":"))
        out.append((low, high))
    return out


def flat_fires(flat: list[dict], window: tuple[float, float]) -> int:
    """Flat resets on which ``window`` fires the reflex (see the module docstring).

    :param flat: the observing walks' records (``_trial``).
    :param window: ``(low, high)`` (rad).
    """
    n = 0
    for r in flat:
        rng = r["landing_range_rad"]
        n += r["reflex_fired"] or (rng is not None and (rng[0] < window[0] or rng[1] > window[1]))
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=60, help="rough training floors")
    ap.add_argument("--flat-episodes", type=int, default=200, help="flat training resets")
    ap.add_argument("--windows", default="0.35:1.5,0.45:1.5", help="low:high (rad), comma list")
    ap.add_argument("--threshold", type=float, default=1.6, help="yaw-rate energy (rad^2/s^2)")
    ap.add_argument("--stride", type=float, default=0.02, help="stride cap (m)")
    ap.add_argument("--tau", type=float, default=0.6, help="energy time constant (s)")
    ap.add_argument("--after", type=float, default=1.0, help="reflex_landing_after (s)")
    ap.add_argument("--run-seed", type=int, default=777)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", default=None, help="write the figures here")
    a = ap.parse_args(argv)
    from nao_walk_runs.task import train_seed

    windows = _windows(a.windows)
    reflex = {
        "reflex_threshold": a.threshold,
        "reflex_stride": a.stride,
        "reflex_tau": a.tau,
        "reflex_landing_after": a.after,
    }
    rough_seeds = [train_seed(a.run_seed, i) for i in range(a.episodes)]
    flat_seeds = [train_seed(a.run_seed, 1000 + i) for i in range(a.flat_episodes)]
    observe = {**reflex, "reflex_landing_window": (-math.pi, math.pi)}
    jobs = [(observe, s) for s in flat_seeds]
    for w in [None, *windows]:
        kw = {**ROUGH, **reflex, "reflex_landing_window": w}
        jobs += [(kw, s) for s in rough_seeds]
    with ProcessPoolExecutor(a.workers) as pool:
        results = list(pool.map(_trial, jobs, chunksize=1))
    nf, ne = len(flat_seeds), a.episodes
    flat = results[:nf]
    print(
        f"stride reflex {a.threshold} rad^2/s^2 / {a.stride} m / tau {a.tau} s, landings after "
        f"{a.after} s; training seeds of run {a.run_seed}: {ne} rough 1 cm floors, {nf} flat"
    )
    print("\n| landing window (rad) | rough: no fall | fired by a landing | flat: fires |")
    print("|---|---|---|---|")
    table = []
    for k, w in enumerate([None, *windows]):
        rows = results[nf + k * ne : nf + (k + 1) * ne]
        fires = sum(r["reflex_fired"] for r in flat) if w is None else flat_fires(flat, w)
        row = {
            "window": None if w is None else list(w),
            "rough_no_fall": sum(not r["fell"] for r in rows),
            "by_landing": sum(bool(r["by_landing"]) for r in rows),
            "flat_fires": fires,
            "episodes": rows,
        }
        table.append(row)
        label = "none (yaw only)" if w is None else f"[{w[0]}, {w[1]}]"
        rough, by = row["rough_no_fall"], row["by_landing"]
        print(f"| {label} | {rough}/{ne} | {by}/{ne} | {fires}/{nf} |")
    if a.json:
        out = {"run_seed": a.run_seed, "reflex": reflex, "flat": flat, "grid": table}
        write_json(Path(a.json), out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
