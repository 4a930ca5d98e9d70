"""Stride against survival: what a rough floor costs the paper's controller.

Takes one gait (a name of ``nao_walk_env.GAITS`` or a ``best.json`` / run
folder) and replaces its stride ``alpha_max`` by each value of a grid, all
other parameters kept. Each variant walks the same held-out reset seeds on
the flat floor (speed) and on the 1 cm rough floor, a new floor per seed
(success rate), through ``nao_walk_runs.conditions``. The table is the
trade-off a single open-loop gait of this controller has to make between
flat-floor speed and rough-floor survival.

    python experiments/rough_tradeoff.py default --episodes 20 --seed 123
"""

from __future__ import annotations

import argparse
import gzip
import json

import numpy as np

from nao_walk_env.params import PARAM_INDEX, decode, encode
from nao_walk_runs.cli.common import load_gait
from nao_walk_runs.conditions import controller_kwargs, gait_card

GRID = (0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.10, 0.12)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("gait", help="a gait name (GAITS) or best.json / run folder")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grid", default=",".join(str(a) for a in GRID), help="alpha_max values (m)")
    ap.add_argument("--json", help="also write the rows here (gzipped if it ends in .gz)")
    args = ap.parse_args()
    best = load_gait(args.gait)
    kw = controller_kwargs(best.get("env_kwargs"))
    # the env the gait was searched on (a name's: NaoWalk-v1, or -v0 for the -v0 gaits)
    env_id = best.get("env_id") or "nao_walk_env:NaoWalk-v0"
    phys = decode(np.asarray(best["normalized"], dtype=np.float32))
    i = PARAM_INDEX["alpha_max"]
    print(f"gait {args.gait} (alpha_max {phys[i]:.4f} m) on {env_id}, {args.episodes} seeds")
    print("| alpha_max (m) | flat: no fall | flat speed (m/s) | rough 1 cm: no fall "
          "| rough distance (m) |")  # fmt: skip
    print("|---|---|---|---|---|")
    rows = []
    for a in [float(v) for v in args.grid.split(",")]:
        p = phys.copy()
        p[i] = a
        card = gait_card(encode(p), kw, ["flat", "rough1"], args.episodes, args.seed,
                         workers=args.workers, env_id=env_id)  # fmt: skip
        f, r = card["flat"], card["rough1"]
        n = args.episodes
        rows.append({"alpha_max": a, "flat": f, "rough1": r})
        print(
            f"| {a:.3f} | {n - f['falls']}/{n} | {f['speed_mean_mps']:.3f} "
            f"| {n - r['falls']}/{n} | {r['distance_mean_m']:.2f} +- {r['distance_std_m']:.2f} |",
            flush=True,
        )
    if args.json:  # a .gz path gets its deterministic gzip (no time stamp), as committed
        text = json.dumps({"gait": args.gait, "env_id": env_id, "episodes": args.episodes,
                           "seed": args.seed, "rows": rows}, indent=1)  # fmt: skip
        data = text.encode("utf-8")
        with open(args.json, "wb") as fh:
            fh.write(gzip.compress(data, 9, mtime=0) if args.json.endswith(".gz") else data)


if __name__ == "__main__":
    main()
