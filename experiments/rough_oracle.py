"""An oracle for the residual env: is a rough floor crossable at the base gait's speed at all?

A residual policy must cross floors it has never seen. This benchmark asks a
weaker question whose answer bounds what any policy can do: on one known
floor, from one known start, does *any* sequence of residual actions walk
the base gait through the 10 s trial without a fall? On a fixed floor and
reset seed the simulation is deterministic, so whatever a closed-loop policy
does there is one such sequence; if the oracle finds none that survives at
the base gait's speed, no policy can reach it on that floor.

Per floor (the first ``--floors`` held-out floors of ``--holdout-seed``, the
ones every residual policy of ``docs/results/rl-*`` was judged on) CMA-ES,
through the project's env-agnostic :func:`optimizers.minimize`, searches an
open-loop *schedule* of residuals: ``--knots`` values per channel, evenly
spaced over the trial and linearly interpolated between them for each 20 ms
cycle, for the channels of ``--channels`` (the other channels stay 0). The
score is the trial's reward with a fall penalty of ``--fall-penalty`` m:
forward distance less drift and roll terms, less the penalty at a fall.
The search starts at the zero schedule (the open-loop base gait), and the
oracle's result is the better of that start and the search's best.

It is a lower bound of the oracle's reach (a finite budget, a coarse
schedule): a floor it crosses is crossable; a floor it does not cross was
not crossed by the search.

With ``--transfer`` each floor's schedule is then walked on every other
floor: an open-loop schedule that crosses its own floor only is what a
policy has to replace by feedback.

    python experiments/rough_oracle.py --floors 6 --budget 300 --transfer --workers 2
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

#: Default channels: the gait generator's own inputs and the per-foot ankle offsets
#: (the ones a policy uses against falls sideways and over the toes).
CHANNELS = ("d_alpha", "d_gamma", "d_roll", "d_ankle_pitch_left", "d_ankle_roll_left",
            "d_ankle_pitch_right", "d_ankle_roll_right")  # fmt: skip


def schedule(x: np.ndarray, channels: list[int], knots: int, n_cycles: int) -> np.ndarray:
    """The ``(n_cycles, 13)`` actions of a schedule vector (knots of each channel in turn)."""
    from nao_walk_env.controller import N_RESIDUALS

    a = np.zeros((n_cycles, N_RESIDUALS), dtype=np.float64)
    t = np.linspace(0.0, n_cycles - 1, knots)
    cyc = np.arange(n_cycles, dtype=np.float64)
    for j, ch in enumerate(channels):
        a[:, ch] = np.interp(cyc, t, x[j * knots : (j + 1) * knots])
    return a.astype(np.float32)


def walk(env: Any, seed: int, actions: np.ndarray) -> dict[str, Any]:
    """One episode of ``actions`` from ``reset(seed)``: return, and the trial's summary."""
    env.reset(seed=seed)
    total = 0.0
    for a in actions:
        _, r, terminated, truncated, info = env.step(a)
        total += float(r)
        if terminated or truncated:
            break
    return {
        "reward": total,
        "fell": bool(info["fell"]),
        "distance_m": float(info["forward_distance_m"]),
        "speed_mps": float(info["mean_forward_speed_mps"]),
        "fall_time_s": info["fall_time_s"],
    }


def _make_env(job: dict[str, Any]) -> Any:
    """The residual env of a job's floors, gait and scale."""
    import gymnasium as gym

    import nao_walk_env  # noqa: F401  (registers the envs)

    return gym.make(
        "NaoWalkResidual-v0", terrain="rough", terrain_amplitude=job["amplitude"],
        residual_scale=job["residual_scale"], base_gait=job["base_gait"],
        fall_penalty=job["fall_penalty"],
    )  # fmt: skip


def one_floor(job: dict[str, Any]) -> dict[str, Any]:
    """Search the schedule of one floor (runs in a worker process)."""
    from nao_walk_env.controller import RESIDUAL_NAMES
    from optimizers import minimize

    env = _make_env(job)
    n_cycles = env.unwrapped.trial.n_cycles
    channels = [RESIDUAL_NAMES.index(c) for c in job["channels"]]
    knots, seed = job["knots"], job["reset_seed"]
    dim = len(channels) * knots
    t0 = time.perf_counter()
    base = walk(env, seed, np.zeros((n_cycles, len(RESIDUAL_NAMES)), np.float32))
    fell: list[bool] = []  # per evaluation, in order

    def loss(x: np.ndarray) -> float:
        r = walk(env, seed, schedule(x, channels, knots, n_cycles))
        fell.append(r["fell"])
        return -r["reward"]

    res = minimize(
        loss, dim, optimizer="cma", budget=job["budget"], seed=job["search_seed"],
        options={"sigma0": job["sigma0"]}, x0=np.zeros(dim),
    )  # fmt: skip
    best = walk(env, seed, schedule(res.x, channels, knots, n_cycles))
    reproduced = best["reward"] == -res.fun  # deterministic: the same episode again
    x = res.x
    if base["reward"] >= best["reward"]:
        best, x = base, np.zeros(dim)  # the search found nothing better than its start
    env.close()
    return {
        "floor": job["floor"],
        "reset_seed": seed,
        "open_loop": base,
        "oracle": best,
        "schedule": [float(v) for v in x],  # the oracle's, knots per channel in turn
        "evaluations": res.nfev,
        "reproduced": reproduced,
        # the first evaluation that walked the whole trial (0: the open loop did)
        "first_survivor_at": 0
        if not base["fell"]
        else next((i + 1 for i, f in enumerate(fell) if not f), None),  # fmt: skip
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    from nao_walk_runs.task import holdout_seed

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floors", type=int, default=6, help="held-out floors (6)")
    ap.add_argument("--first", type=int, default=0, help="index of the first held-out floor (0)")
    ap.add_argument("--holdout-seed", type=int, default=0, help="held-out seed (0)")
    ap.add_argument("--budget", type=int, default=400, help="episodes per floor (400)")
    ap.add_argument("--knots", type=int, default=11, help="schedule knots per channel (11)")
    ap.add_argument("--channels", default=",".join(CHANNELS), help="residual channels")
    ap.add_argument("--residual-scale", type=float, default=1.0)
    ap.add_argument("--base-gait", default="default")
    ap.add_argument("--amplitude", type=float, default=0.01, help="rough floor amplitude (m)")
    ap.add_argument("--fall-penalty", type=float, default=2.0, help="m")
    ap.add_argument("--sigma0", type=float, default=0.3, help="CMA-ES initial step")
    ap.add_argument("--seed", type=int, default=0, help="search seed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--transfer", action="store_true",
                    help="also walk each floor's schedule on the other floors")  # fmt: skip
    ap.add_argument("--json", help="also write the rows here")
    args = ap.parse_args()
    jobs = [
        {
            "floor": i, "reset_seed": holdout_seed(args.holdout_seed, i),
            "amplitude": args.amplitude, "residual_scale": args.residual_scale,
            "base_gait": args.base_gait, "fall_penalty": args.fall_penalty,
            "channels": args.channels.split(","), "knots": args.knots,
            "budget": args.budget, "sigma0": args.sigma0, "search_seed": args.seed + i,
        }
        for i in range(args.first, args.first + args.floors)
    ]  # fmt: skip
    print(f"oracle schedules: {len(jobs[0]['channels'])} channels x {args.knots} knots, "
          f"{args.budget} episodes per floor, base gait {args.base_gait}, residual_scale "
          f"{args.residual_scale}, {args.amplitude * 100:g} cm rough floors")  # fmt: skip
    print("| floor | open loop: fell at (s), distance (m) | oracle: fell at (s), distance (m), "
          "speed (m/s) | episodes to a survivor |")  # fmt: skip
    print("|---|---|---|---|")
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for row in ex.map(one_floor, jobs):
            rows.append(row)
            b, o = row["open_loop"], row["oracle"]
            print(
                f"| {row['floor']} | {_fell(b)}, {b['distance_m']:.2f} "
                f"| {_fell(o)}, {o['distance_m']:.2f}, {o['speed_mps']:.3f} "
                f"| {row['first_survivor_at'] if row['first_survivor_at'] is not None else '-'} |",
                flush=True,
            )
    n = len(rows)
    crossed = [r for r in rows if not r["oracle"]["fell"]]
    print(f"open loop crossed {sum(not r['open_loop']['fell'] for r in rows)}/{n} floors; "
          f"the oracle {len(crossed)}/{n}"
          + (f", at {np.mean([r['oracle']['speed_mps'] for r in crossed]):.3f} m/s mean"
             if crossed else "")
          + ("; every search's best re-walked to its score" if all(r["reproduced"] for r in rows)
             else "; NOT REPRODUCED: a re-walk differed from its search score"))  # fmt: skip
    transfer = _transfer(rows, jobs[0]) if args.transfer else None
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"args": vars(args), "rows": rows, "transfer": transfer}, fh, indent=1)


def _fell(walked: dict[str, Any]) -> str:
    """The fall time of a walk (s), or ``-`` when it walked the whole trial."""
    return "-" if walked["fall_time_s"] is None else f"{walked['fall_time_s']:.2f}"


def _transfer(rows: list[dict[str, Any]], job: dict[str, Any]) -> list[list[bool]]:
    """Walk each floor's best schedule on every floor: ``[i][j]`` = schedule i crossed floor j.

    A schedule is open loop: one that crosses its own floor but not the others
    shows what a policy must get from feedback.
    """
    from nao_walk_env.controller import RESIDUAL_NAMES

    env = _make_env(job)
    n_cycles = env.unwrapped.trial.n_cycles
    channels = [RESIDUAL_NAMES.index(c) for c in job["channels"]]
    out = []
    print("schedule of floor i (rows) walked on floor j (columns): crossed (x) or fell (.)")
    for r in rows:
        acts = schedule(np.asarray(r["schedule"]), channels, job["knots"], n_cycles)
        line = [not walk(env, q["reset_seed"], acts)["fell"] for q in rows]
        out.append(line)
        print(f"  {r['floor']}: " + " ".join("x" if v else "." for v in line), flush=True)
    env.close()
    return out


if __name__ == "__main__":
    main()
