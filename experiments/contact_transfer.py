"""Does a search on a stiffer-contact MuJoCo transfer to PyBullet? The contact probe's test.

CMA-ES from the ``default`` gait (the quick start's recipe: 600 episodes, each
candidate on K = 2 reset seeds, a fall charged 1 m) searches ``NaoWalk-v1`` on
MuJoCo with a contact setting of ``contact_probe.SETTINGS`` patched in; its
recommendation (the distribution mean) then walks the 20 held-out seeds of
evaluation seed 0 on MuJoCo (the same setting) and on PyBullet. One JSON line
per (setting, run seed) in ``--out``; lines already there are skipped, so it
resumes.

    python experiments/contact_transfer.py --settings "nao.xml" "solref 0.01" --seeds 0 1 2 3 4
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np
from contact_probe import SETTINGS, episodes, patch

OUT = (
    Path(__file__).resolve().parents[1] / "docs" / "results" / "engines" / "contact-transfer.jsonl"
)
ENV = "nao_walk_env:NaoWalk-v1"
KW = {"fall_penalty": 1.0}
BUDGET, K = 600, 2


def _mujoco(setting: str) -> Any:
    import gymnasium as gym

    env = gym.make(ENV, engine="mujoco", **KW)
    patch(env.unwrapped.sim, SETTINGS[setting])
    return env


def _walk(env: Any, x: np.ndarray, seeds: Sequence[int]) -> dict[str, float]:
    fell, dist = episodes(env, x, seeds)
    return {
        "no_fall": int(len(seeds) - sum(fell)),
        "episodes": len(seeds),
        "distance_mean_m": float(np.mean(dist)),
        "distance_std_m": float(np.std(dist)),
    }


def search(job: tuple[str, int]) -> dict[str, Any]:
    """One CMA-ES run on the patched MuJoCo, its recommendation judged on both engines."""
    import gymnasium as gym

    import nao_walk_env
    import optimizers
    from nao_walk_runs.evaluation import holdout_seeds
    from nao_walk_runs.task import train_seed

    setting, seed = job
    env = _mujoco(setting)
    opt = optimizers.make(
        "cma",
        dim=17,
        seed=seed,
        budget=BUDGET // K,
        x0=np.asarray(nao_walk_env.GAITS["default-v0"], dtype=np.float64),  # the start then
    )
    trial = 0
    while not opt.done():
        xs = opt.ask()
        losses = []
        for x in xs:
            r = []
            for k in range(K):
                env.reset(seed=train_seed(seed, trial, k))
                r.append(float(env.step(np.asarray(x, dtype=np.float32))[1]))
            losses.append(-float(np.mean(r)))
            trial += 1
        opt.tell(xs, losses)
    x = opt.recommend()
    seeds = holdout_seeds(0, 20)
    res = {"setting": setting, "seed": seed, "episodes": trial * K, "x": [float(v) for v in x]}
    res["mujoco"] = _walk(env, x, seeds)
    env.close()
    pb = gym.make(ENV, engine="pybullet", **KW)
    res["pybullet"] = _walk(pb, x, seeds)
    pb.close()
    return res


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--settings", nargs="+", default=["nao.xml", "solref 0.01"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    out = Path(args.out)
    done = set()
    if out.exists():
        done = {(d["setting"], d["seed"]) for d in map(json.loads, out.read_text().splitlines())}
    jobs = [(s, k) for s in args.settings for k in args.seeds if (s, k) not in done]
    with Pool(args.workers) as pool:
        for res in pool.imap_unordered(search, jobs):
            with out.open("a", encoding="utf-8") as f:
                f.write(json.dumps(res) + "\n")
            m, b = res["mujoco"], res["pybullet"]
            print(
                f"{res['setting']} seed {res['seed']}: MuJoCo {m['no_fall']}/20 "
                f"{m['distance_mean_m']:.2f} m, PyBullet {b['no_fall']}/20 "
                f"{b['distance_mean_m']:.2f} m",
                flush=True,
            )


if __name__ == "__main__":
    main()
