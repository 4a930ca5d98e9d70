"""A saved residual policy on training floors, in several deployments (never held-out seeds).

    python experiments/policy_floors.py docs/results/rl-reflex/ars_reflex --floors 60 \
        --workers 2 --variant own '{}' --variant gated '{"residual_after_reflex": true}' \
        --variant gated16 '{"residual_after_reflex": true, "reflex_threshold": 1.6,
                            "reflex_stride": 0.02}' \
        --json docs/results/rl-reflex/ars_reflex_gated16/training_floors.json.gz

A trained policy can be deployed otherwise than it was trained: with the
stride reflex at another setting, or acting only once the reflex fired
(``residual_after_reflex``). Such a choice must be made on training floors,
as the reflex's own setting was (``experiments/stride_reflex.py``): this walks the
policy (``nao_walk_runs.policies.load_policy``, the CPU-independent
inference) on the rough training floors of run seed 99
(:func:`nao_walk_runs.task.train_seed`: even, never a held-out seed), the
same floors as ``experiments/stride_reflex.py``'s grid, once per ``--variant``
(its env kwargs over the policy's own). ``--terrain flat`` walks flat
training resets instead. The held-out figures of the chosen deployment then
come from ``nao-walk evaluate RUN --env-kwargs ...``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

RUN_SEED = 99


def _episode(job: tuple[str, dict, str, int]) -> dict:
    from nao_walk_runs.policies import load_policy, make_env, observation, run_episodes

    folder, over, terrain, seed = job
    meta, act = load_policy(folder)
    kw = {**meta["env_kwargs"], **over, "terrain": terrain, "rough_fraction": 1.0}
    if terrain == "rough":
        kw.setdefault("terrain_amplitude", 0.01)
    env = make_env(meta["env_id"], kw, observation(meta))
    ((reward, info),) = run_episodes(act, env, [seed])
    env.close()
    return {
        "reset_seed": seed,
        "fell": bool(info["fell"]),
        "fall_time_s": info["fall_time_s"],
        "distance_m": float(info["forward_distance_m"]),
        "speed_mps": float(info["mean_forward_speed_mps"]),
        "reflex_time_s": info.get("reflex_time_s"),
        "reward": reward,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", help="a run folder with policy.json and policy.pt")
    ap.add_argument("--floors", type=int, default=60, help="training resets per variant")
    ap.add_argument("--terrain", choices=("rough", "flat"), default="rough")
    ap.add_argument(
        "--variant",
        nargs=2,
        action="append",
        metavar=("NAME", "JSON"),
        help="a deployment: a name and env kwargs over the policy's own (repeatable)",
    )
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", default=None, help="write the figures here")
    a = ap.parse_args(argv)
    variants = a.variant or [["own", "{}"]]
    try:
        overs = [(name, json.loads(text)) for name, text in variants]
    except json.JSONDecodeError as exc:
        print(f"error: --variant: bad JSON: {exc}", file=sys.stderr)
        return 2
    if not all(isinstance(o, dict) for _, o in overs):
        print("error: --variant: the env kwargs must be a JSON object", file=sys.stderr)
        return 2
    from nao_walk_runs.task import train_seed

    seeds = [train_seed(RUN_SEED, i) for i in range(a.floors)]
    out = {"policy": a.policy, "run_seed": RUN_SEED, "terrain": a.terrain, "variants": []}
    print(f"{a.policy}: {a.floors} {a.terrain} training resets of run seed {RUN_SEED}")
    print("| variant | env kwargs | no fall | distance (m) | reflex fired |")
    print("|---|---|---|---|---|")
    with ProcessPoolExecutor(a.workers) as pool:
        for name, over in overs:
            jobs = [(a.policy, over, a.terrain, s) for s in seeds]
            rows = list(pool.map(_episode, jobs, chunksize=1))
            dist = np.array([r["distance_m"] for r in rows])
            crossed = sum(not r["fell"] for r in rows)
            fired = sum(bool(r["reflex_time_s"]) for r in rows)
            out["variants"].append(
                {"name": name, "env_kwargs": over, "no_fall": crossed, "fired": fired,
                 "episodes": rows}
            )  # fmt: skip
            print(
                f"| {name} | `{json.dumps(over)}` | {crossed}/{a.floors} | "
                f"{dist.mean():.3f} +- {dist.std():.3f} | {fired}/{a.floors} |",
                flush=True,
            )
    if a.json:
        from pathlib import Path

        from nao_walk_runs.atomic import atomic_write_bytes, atomic_write_json

        if a.json.endswith(".gz"):  # as committed: deterministic gzip (no time stamp)
            text = json.dumps(out, indent=2, allow_nan=False) + "\n"
            atomic_write_bytes(Path(a.json), gzip.compress(text.encode("utf-8"), 9, mtime=0))
        else:
            atomic_write_json(Path(a.json), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
