"""The paper's era's foot (3 cm, before rcssserver3d 0.6.6) against today's (2 cm), measured.

Issue 27 item 4: the ``foot="2008"`` model option beside ``"2012"``, and what
it does to the shipped gaits: each gait walked on ``NaoWalk-v1`` (default env
keywords but ``foot``) on every engine, at the first 20 reset seeds of the claim
set ``claim1`` (no search or selection uses it), both feet. Writes
``docs/results/paper-foot/feet.json.gz`` and ``README.md``.

    python experiments/paper_foot.py                  # all engines, about 4 min
    python experiments/paper_foot.py --engines ode --seeds 5
"""

from __future__ import annotations

import argparse
import gzip
import json
import statistics
from pathlib import Path

import gymnasium as gym

import nao_walk_env
from nao_walk_env.gaits import GAIT_ENV_KWARGS, GAIT_NAMES, GAITS
from nao_walk_env.sim import ENGINES
from nao_walk_runs.atomic import atomic_write_bytes
from nao_walk_runs.conditions import wilson_interval as wilson
from nao_walk_runs.evaluation import named_seeds

OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "paper-foot"
#: The held-out evaluation set the feet are walked on (nao_walk_runs.task.EVAL_SETS).
SEED_SET = "claim1"
FEET = ("2012", "2008")


def walk(engine: str, foot: str, seeds: int) -> dict[str, dict]:
    """Each shipped gait's trials on one engine with one foot: falls, distances, speeds.

    Each gait with its own controller keywords (``rough-ext``'s extensions).
    """
    out = {}
    for gait in GAIT_NAMES:
        kw = GAIT_ENV_KWARGS.get(gait, {})
        env = gym.make("NaoWalk-v1", engine=engine, foot=foot, **kw)
        rows = []
        for seed in named_seeds(SEED_SET, seeds):
            env.reset(seed=seed)
            *_, info = env.step(GAITS[gait])
            rows.append((bool(info["fell"]), float(info["forward_distance_m"])))
        dist = [d for _, d in rows]
        out[gait] = {
            "seeds": named_seeds(SEED_SET, seeds),
            "episode_fell": [f for f, _ in rows],
            "episode_distance_m": [round(d, 6) for d in dist],
            "episodes": len(rows),
            "falls": sum(f for f, _ in rows),
            "distance_median_m": statistics.median(dist),
            "distance_mean_m": statistics.fmean(dist),
        }
        env.close()
    return out


def report(results: dict) -> str:
    """The Markdown table: per engine and gait, both feet side by side."""
    lines = [
        "# The paper's era's foot against today's (issue 27 item 4)",
        "",
        "`NaoWalk-v1`, default env keywords but `foot` and each gait's own controller keywords;",
        "each shipped gait walked at the",
        f"first {results['seeds']} reset seeds of the claim set `{SEED_SET}` (no gait was "
        "chosen on them), on each engine. `2012`: today's foot box, 0.08 x 0.16 x 0.02 m at",
        "-0.04 m below the ankle; `2008`: the paper's era's, 0.03 m high at -0.035 m (rcssserver3d",
        "before 0.6.6; the sole 0.05 m below the ankle in both). Falls with Wilson 95 % intervals.",
        "",
        "    python experiments/paper_foot.py",
        "",
        "| engine | gait | falls, 2012 foot | falls, 2008 foot | distance 2012 (m, median) "
        "| distance 2008 (m, median) | difference (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for engine, by_foot in results["engines"].items():
        for gait in GAIT_NAMES:
            a, b = by_foot["2012"][gait], by_foot["2008"][gait]
            cells = []
            for r in (a, b):
                lo, hi = wilson(r["falls"], r["episodes"])
                cells.append(f"{r['falls']}/{r['episodes']} [{lo:.2f}, {hi:.2f}]")
            diff = b["distance_median_m"] - a["distance_median_m"]
            lines.append(
                f"| {engine} | {gait} | {cells[0]} | {cells[1]} | {a['distance_median_m']:.2f} "
                f"| {b['distance_median_m']:.2f} | {diff:+.2f} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engines", nargs="+", default=list(ENGINES), choices=list(ENGINES))
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    assert nao_walk_env  # registers the envs
    path = args.out / "feet.json.gz"  # gzipped, deterministic (docs/ under 10 MB)
    results = {"seeds": args.seeds, "seed_set": SEED_SET, "engines": {}}
    if path.exists():  # resume: the engines already walked at this many seeds are kept
        old = json.loads(gzip.decompress(path.read_bytes()))
        if old["seeds"] == args.seeds and old.get("seed_set") == SEED_SET:
            results = old
    args.out.mkdir(parents=True, exist_ok=True)
    for engine in args.engines:
        if engine not in results["engines"]:
            results["engines"][engine] = {foot: walk(engine, foot, args.seeds) for foot in FEET}
            text = json.dumps(results, indent=2, allow_nan=False) + "\n"
            atomic_write_bytes(path, gzip.compress(text.encode("utf-8"), 9, mtime=0))
        print(engine, "done", flush=True)
    (args.out / "README.md").write_text(report(results), encoding="utf-8")


if __name__ == "__main__":
    main()
