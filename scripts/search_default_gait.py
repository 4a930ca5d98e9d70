"""Search for the shipped default gait with pycma (how ``DEFAULT_GAIT`` was found).

CMA-ES over the normalized 17-parameter action, starting from a hand-set
stepping gait, each candidate scored on ``--seeds`` reset seeds by

    mean over seeds of (forward - w |drift| - 0.1 gyro integral - P * fell)

so that falling, drifting and wobbling lose. At the end the best candidate
and CMA's mean are validated on ``--validate`` fresh reset seeds; the one
with fewer falls (then longer mean distance) is printed as ``DEFAULT_GAIT``.
``DEFAULT_GAIT`` was found in two stages (BENCHMARKS.md, "The default gait")::

    python scripts/search_default_gait.py --generations 40 --popsize 16 --seeds 2 \
        --x0 start --out stage1.json
    python scripts/search_default_gait.py --generations 30 --popsize 16 --seeds 4 \
        --x0 stage1.json --sigma0 0.1 --drift-weight 2 --fall-penalty 5 --out stage2.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp

import cma
import numpy as np

_ENV = None


def _init_worker(env_kwargs: dict) -> None:
    global _ENV
    import gymnasium as gym

    _ENV = gym.make("nao_walk_env:NaoWalk-v0", **env_kwargs).unwrapped


#: The hand-set stepping gait stage 1 starts from.
START_GAIT = {
    "omega": 9.42, "K12": -2.0, "K23": -2.0, "H": 0.23, "h": 0.03, "gamma": 0.05,
    "p_gain1": 30.0, "d_gain1": 0.05, "p_gain2": 30.0, "d_gain2": 0.05,
    "p_gain3": 30.0, "d_gain3": 0.05, "p_gain4": 30.0, "d_gain4": 0.05,
    "roll": 0.10, "stride": 0.01, "alpha_max": 0.06,
}  # fmt: skip


def _score(job: tuple[np.ndarray, int, float, float]) -> tuple[float, dict]:
    action, seed, drift_w, fall_p = job
    _ENV.reset(seed=seed)
    _, _, _, _, info = _ENV.step(np.asarray(action, dtype=np.float32))
    s = (
        info["forward_distance_m"]
        - drift_w * abs(info["sideways_drift_m"])
        - 0.1 * info["gyro_roll_integral_rad"]
        - fall_p * info["fell"]
    )
    return s, info


def _validate(pool, x: np.ndarray, n: int) -> tuple[int, float]:
    out = pool.map(_score, [(x, 10_000_000 + s, 0.0, 0.0) for s in range(n)])
    falls = sum(o[1]["fell"] for o in out)
    return falls, float(np.mean([o[1]["forward_distance_m"] for o in out]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--popsize", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--sigma0", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--drift-weight", type=float, default=1.0)
    ap.add_argument("--fall-penalty", type=float, default=3.0)
    ap.add_argument("--validate", type=int, default=10)
    ap.add_argument("--x0", default="start", help="'start' or a JSON file of a gait")
    ap.add_argument("--out", default=None, help="write the chosen gait to this JSON file")
    args = ap.parse_args()

    import nao_walk_env

    if args.x0 == "start":
        gait0 = START_GAIT
    else:
        with open(args.x0) as f:
            gait0 = json.load(f)
    x0 = np.clip(nao_walk_env.encode(nao_walk_env.from_dict(gait0)), -1, 1).astype(np.float64)
    es = cma.CMAEvolutionStrategy(
        x0,
        args.sigma0,
        {
            "bounds": [-1, 1],
            "popsize": args.popsize,
            "randn": np.random.RandomState(args.seed).randn,
            "verb_log": 0,
            "verbose": -9,
        },
    )
    ctx = mp.get_context("spawn")
    best = (-np.inf, None, None)
    with ctx.Pool(args.workers, initializer=_init_worker, initargs=({},)) as pool:
        for g in range(args.generations):
            xs = es.ask()
            jobs = [
                (x, 1000 * g + s, args.drift_weight, args.fall_penalty)
                for x in xs
                for s in range(args.seeds)
            ]
            out = pool.map(_score, jobs)
            scores = np.array([o[0] for o in out]).reshape(len(xs), args.seeds).mean(axis=1)
            es.tell(xs, (-scores).tolist())
            i = int(np.argmax(scores))
            if scores[i] > best[0]:
                best = (scores[i], xs[i], out[i * args.seeds][1])
            info = best[2]
            print(
                f"gen {g:3d} best {scores[i]:.3f} median {np.median(scores):.3f} "
                f"| overall {best[0]:.3f}: {info['forward_distance_m']:.2f} m, "
                f"drift {info['sideways_drift_m']:.2f}, fell {info['fell']}",
                flush=True,
            )
        candidates = {"best": np.asarray(best[1]), "mean": np.asarray(es.mean)}
        checked = {k: _validate(pool, x, args.validate) for k, x in candidates.items()}
    for k, (falls, dist) in checked.items():
        print(f"validation of {k}: {falls}/{args.validate} falls, mean {dist:.2f} m")
    pick = min(checked, key=lambda k: (checked[k][0], -checked[k][1]))
    phys = nao_walk_env.decode(np.clip(candidates[pick], -1, 1))
    gait = {n: round(float(v), 4) for n, v in zip(nao_walk_env.PARAM_NAMES, phys, strict=True)}
    print(f"DEFAULT_GAIT ({pick}) = {json.dumps(gait, indent=4)}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(gait, f, indent=2)


if __name__ == "__main__":
    main()
