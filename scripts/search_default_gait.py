"""Search for the shipped default gait with pycma (how ``DEFAULT_GAIT`` was found).

CMA-ES over the normalized 17-parameter action, starting from a hand-set
stepping gait, each candidate scored on ``--seeds`` reset seeds by

    mean over seeds of (forward - |drift| - 0.1 gyro integral - 3 * fell)

so that falling, drifting and wobbling lose. Prints the best gait as a
``DEFAULT_GAIT`` dict. Example (about 10 min on 2 cores)::

    python scripts/search_default_gait.py --generations 40 --popsize 16 --seeds 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import cma
import numpy as np

_ENV = None


def _init_worker(env_kwargs: dict) -> None:
    global _ENV
    import gymnasium as gym

    _ENV = gym.make("nao_walk_env:NaoWalk-v0", **env_kwargs).unwrapped


def _score(job: tuple[np.ndarray, int]) -> tuple[float, dict]:
    action, seed = job
    _ENV.reset(seed=seed)
    _, _, _, _, info = _ENV.step(np.asarray(action, dtype=np.float32))
    s = (
        info["forward_distance_m"]
        - abs(info["sideways_drift_m"])
        - 0.1 * info["gyro_roll_integral_rad"]
        - 3.0 * info["fell"]
    )
    return s, info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--popsize", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--sigma0", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    import nao_walk_env

    x0 = np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float64)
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
            jobs = [(x, 1000 * g + s) for x in xs for s in range(args.seeds)]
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
    phys = nao_walk_env.decode(np.clip(best[1], -1, 1))
    print("DEFAULT_GAIT = {")
    for n, v in zip(nao_walk_env.PARAM_NAMES, phys, strict=True):
        print(f'    "{n}": {v:.4f},')
    print("}")


if __name__ == "__main__":
    main()
