"""Choose MuJoCo's motor model by measurement: velocity-actuator gain and joint armature.

PyBullet's velocity motor is a constraint (the target rate is reached within
the torque limit); MuJoCo's velocity actuator is a damper ``kv (u - qd)``
clipped to the torque limit, and needs joint armature to be stable at 5 ms.
For each (kv, armature) this walks the ``default-v0`` gait on ``NaoWalk-v1``
(MuJoCo) over reset seeds and reports the distance, the falls, how closely the
leg joints track their commanded rates (RMS of ``qd - u`` over the trial) and
the cost of a trial; PyBullet's row is the reference.

    python experiments/motor_model.py --seeds 5 --out docs/results/engines/motor_model.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import nao_walk_env
from nao_walk_env.joints import LEGS


def _attach(env: gym.Env, kv: float | None, armature: float | None) -> None:
    """Swap the env's MuJoCo binding for one with this motor model (same settings)."""
    from nao_walk_env.sim.mujoco_sim import MuJoCoSim

    base = env.unwrapped
    old = base.sim
    sim = MuJoCoSim(
        time_step=old.time_step,
        substeps=old.substeps,
        self_collision=False,
        motor_kv=kv,
        armature=armature,
    )
    old.close()
    base.sim = base.trial.sim = sim


def walk(engine: str, kv: float | None, armature: float | None, seeds: int) -> dict:
    """The default gait's trials on ``seeds`` reset seeds: distance, falls, tracking."""
    env = gym.make("NaoWalk-v1", engine=engine)
    if engine == "mujoco":
        _attach(env, kv, armature)
    sim = env.unwrapped.sim
    sent: list[list[float]] = []
    command = sim.command

    def record(u):  # the commanded rates of this cycle
        sent.append(list(u))
        command(u)

    sim.command = record
    dist, falls, rms, secs = [], 0, [], []
    for seed in range(seeds):
        env.reset(seed=seed)
        errs: list[float] = []
        sent.clear()
        advance = sim.advance

        def step_and_read(substeps=None, _advance=advance, _errs=errs):
            _advance(substeps)
            _, qd = sim.joint_states()
            u = np.asarray(sent[-1])
            _errs.append(float(np.mean((qd[LEGS] - u[LEGS]) ** 2)))

        sim.advance = step_and_read
        t = time.process_time()
        _, _, _, _, info = env.step(nao_walk_env.GAITS["default-v0"])
        secs.append(time.process_time() - t)
        sim.advance = advance
        dist.append(info["forward_distance_m"])
        falls += bool(info["fell"])
        rms.append(math.sqrt(np.mean(errs)))
    env.close()
    return {
        "engine": engine,
        "kv": kv,
        "armature": armature,
        "distance_m": [round(d, 4) for d in dist],
        "falls": falls,
        "leg_rate_error_rms": round(float(np.mean(rms)), 4),
        "cpu_s_per_trial": round(float(np.median(secs)), 4),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--kv", type=float, nargs="+", default=[3.0, 10.0, 30.0, 100.0])
    ap.add_argument("--armature", type=float, nargs="+", default=[0.003, 0.01, 0.03, 0.1])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    rows = [walk("pybullet", None, None, args.seeds)]
    for kv in args.kv:
        for arm in args.armature:
            rows.append(walk("mujoco", kv, arm, args.seeds))
    print("| engine | kv | armature | distance (m) | falls | leg rate error RMS (rad/s) | CPU s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        d = r["distance_m"]
        print(
            f"| {r['engine']} | {r['kv']} | {r['armature']} | {np.mean(d):.2f} "
            f"({min(d):.2f}-{max(d):.2f}) | {r['falls']}/{args.seeds} | "
            f"{r['leg_rate_error_rms']} | {r['cpu_s_per_trial']} |"
        )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"seeds": args.seeds, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
