"""Choose the stride reflex's setting on training floors (never on held-out seeds).

    python experiments/stride_reflex.py --episodes 20 --flat-episodes 40 --workers 2 \
        --json docs/results/stride-reflex/training_grid.json.gz

The stride reflex (:mod:`nao_walk_env.stride_reflex`) caps the stride once
the torso's yaw-rate energy passes a threshold. Two questions, on the
training reset seeds of run seed 99 (:func:`nao_walk_runs.task.train_seed`:
even, so never a held-out seed):

1. Where must the threshold lie? The open-loop gait's peak yaw-rate energy
   over each trial (``info["reflex_peak_energy"]``, the reflex observing
   only) on flat and on 1 cm rough floors: a threshold above every flat peak
   never fires on flat ground, and there the trial stays the open loop's, bit
   for bit.
2. Which (threshold, stride cap) crosses the most rough training floors?
   A grid, each setting on the same ``--episodes`` rough floors.

The held-out figures of the chosen setting come from ``nao-walk evaluate``
(BENCHMARKS.md, "A stride reflex").
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROUGH = {"terrain": "rough", "terrain_amplitude": 0.01}
RUN_SEED = 99


def walk(kw: dict, seed: int) -> dict:
    """``info`` of a ``NaoWalk-v0`` trial of ``default-v0`` (keywords ``kw``, from ``seed``)."""
    import gymnasium as gym

    import nao_walk_env

    env = gym.make("NaoWalk-v0", **kw)
    env.reset(seed=seed)
    _, _, _, _, info = env.step(nao_walk_env.GAITS["default-v0"])
    env.close()
    return info


def record(seed: int, info: dict) -> dict:
    """One trial's record in the studies' JSON: its reset seed, fall, speed and reflex."""
    return {
        "reset_seed": seed,
        "fell": bool(info["fell"]),
        "fall_time_s": info["fall_time_s"],
        "speed_mps": float(info["mean_forward_speed_mps"]),
        "reflex_fired": bool(info["reflex_fired"]),
        "reflex_time_s": float(info["reflex_time_s"]),
        "peak_energy": float(info["reflex_peak_energy"]),
    }


def _trial(job: tuple[dict, int]) -> dict:
    kw, seed = job
    return record(seed, walk(kw, seed))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20, help="rough training floors per setting")
    ap.add_argument("--flat-episodes", type=int, default=40, help="flat training resets")
    ap.add_argument("--thresholds", default="1.0,1.2,1.5", help="rad^2/s^2, comma-separated")
    ap.add_argument("--strides", default="0.025,0.03,0.035", help="m, comma-separated")
    ap.add_argument("--tau", type=float, default=0.6, help="energy time constant (s)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", default=None, help="write the figures here")
    a = ap.parse_args(argv)
    from nao_walk_runs.task import train_seed

    thresholds = [float(v) for v in a.thresholds.split(",")]
    strides = [float(v) for v in a.strides.split(",")]
    observe = {"reflex_threshold": 1e9, "reflex_tau": a.tau}  # never fires: the open loop
    rough_seeds = [train_seed(RUN_SEED, i) for i in range(a.episodes)]
    flat_seeds = [train_seed(RUN_SEED, i) for i in range(a.flat_episodes)]
    jobs = [(observe, s) for s in flat_seeds] + [({**ROUGH, **observe}, s) for s in rough_seeds]
    settings = [(t, s) for t in thresholds for s in strides]
    for t, s in settings:
        kw = {**ROUGH, "reflex_threshold": t, "reflex_stride": s, "reflex_tau": a.tau}
        jobs += [(kw, seed) for seed in rough_seeds]
    with ProcessPoolExecutor(a.workers) as pool:
        results = list(pool.map(_trial, jobs, chunksize=1))
    nf = len(flat_seeds)
    flat, rough_open = results[:nf], results[nf : nf + a.episodes]
    grid = results[nf + a.episodes :]
    flat_peaks = np.array([r["peak_energy"] for r in flat])
    rough_peaks = np.array([r["peak_energy"] for r in rough_open])
    print(f"open loop, reflex observing only (tau {a.tau} s), training seeds of run {RUN_SEED}")
    print(
        f"  flat:  {nf} resets, {sum(not r['fell'] for r in flat)} no fall, peak energy "
        f"max {flat_peaks.max():.3f}, median {np.median(flat_peaks):.3f} rad^2/s^2"
    )
    print(
        f"  rough: {a.episodes} floors, {sum(not r['fell'] for r in rough_open)} no fall, "
        f"peak energy min {rough_peaks.min():.3f}, median {np.median(rough_peaks):.3f}"
    )
    print("\n| threshold | stride cap (m) | rough: no fall | speed (m/s) | fired | flat: fires |")
    print("|---|---|---|---|---|---|")
    table = []
    for k, (t, s) in enumerate(settings):
        rows = grid[k * a.episodes : (k + 1) * a.episodes]
        speed = np.array([r["speed_mps"] for r in rows])
        row = {
            "threshold": t,
            "stride": s,
            "rough_no_fall": sum(not r["fell"] for r in rows),
            "rough_speed_mean_mps": float(speed.mean()),
            "rough_speed_std_mps": float(speed.std()),
            "fired": sum(r["reflex_time_s"] > 0 for r in rows),
            "flat_fires": int((flat_peaks > t).sum()),
            "episodes": rows,
        }
        table.append(row)
        print(
            f"| {t} | {s} | {row['rough_no_fall']}/{a.episodes} | "
            f"{speed.mean():.3f} +- {speed.std():.3f} | {row['fired']}/{a.episodes} | "
            f"{row['flat_fires']}/{nf} |"
        )
    if a.json:
        out = {
            "run_seed": RUN_SEED,
            "tau": a.tau,
            "flat_open_loop": flat,
            "rough_open_loop": rough_open,
            "grid": table,
        }
        write_json(Path(a.json), out)
    return 0


def write_json(path: Path, out: dict) -> None:
    """Write ``out`` to ``path`` whole or not at all (a temporary file renamed); a ``.gz``
    path gets its gzip, deterministic (no time stamp), as the studies commit it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    text = json.dumps(out, indent=1)
    if path.suffix == ".gz":
        tmp.write_bytes(gzip.compress(text.encode("utf-8"), 9, mtime=0))
    else:
        tmp.write_text(text)
    tmp.replace(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
