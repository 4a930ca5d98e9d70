"""Cost of a walking trial against the raw physics of the same motion, on each engine.

In one run, alternating engines and repeats (``--repeats`` times each):

1. ``env``: ``reset(seed)`` + ``step(gait)`` of ``NaoWalk-v1`` (``--version v0``:
   with 0.1's self-collision), a full 10 s trial;
2. ``raw``: the same robot restored to the same start state, replaying the
   trial's recorded joint commands through the binding (one ``command`` and
   one ``advance`` per 20 ms cycle); the time inside ``advance`` alone (the
   engine's physics steps) is the floor;
3. ``residual``: one ``NaoWalkResidual`` episode of zero actions (500 steps),
   in env steps per second.

Prints per engine the trial cost, env / raw and env / physics (medians over
repeats, in this thread's CPU time, so another busy process does not skew the
ratios, and in wall time), and between the engines the ratio of whole trials
per second and of raw physics.

    python benchmarks/bench_env.py --engine all --repeats 5

``--engine all``: the three engines (``both``: PyBullet and MuJoCo); the
ratios between engines are each engine's against PyBullet's, per core (CPU time).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import gymnasium as gym
import numpy as np

import nao_walk_env
from nao_walk_env.sim import ENGINES


class _Clock:
    """Accumulates wall and CPU time of the timed sections."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0

    def __enter__(self) -> _Clock:
        self._w, self._c = time.perf_counter(), time.thread_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall += time.perf_counter() - self._w
        self.cpu += time.thread_time() - self._c


class EngineBench:
    """One engine's envs, kept across repeats so construction is not timed."""

    def __init__(self, engine: str, env_kwargs: dict, action: np.ndarray, version: str) -> None:
        self.engine, self.action = engine, action
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # v0 is out of date
            self.env = gym.make(f"NaoWalk-{version}", engine=engine, **env_kwargs).unwrapped
            res = gym.make(f"NaoWalkResidual-{version}", engine=engine, **env_kwargs)
        self.residual = res.unwrapped
        self.rows: list[tuple[_Clock, _Clock, _Clock, _Clock, int]] = []

    def repeat(self, seed: int) -> None:
        """One env trial, its raw replay and one residual episode."""
        env, sim = self.env, self.env.sim
        recorded: list[list[float]] = []
        send = sim.command
        sim.command = lambda u: (recorded.append(list(u)), send(u))[1]
        env.reset(seed=seed)
        with _Clock() as t_env:
            _, _, _, _, self.info = env.step(self.action)
        sim.command = send
        env.reset(seed=seed)
        t_step, advance = _Clock(), sim.advance
        with _Clock() as t_raw:
            for u in recorded:
                send(u)
                with t_step:
                    advance()
        res = self.residual
        zero = np.zeros(res.action_space.shape, dtype=np.float32)
        res.reset(seed=seed)
        steps, done = 0, False
        with _Clock() as t_res:
            while not done:
                _, _, term, trunc, _ = res.step(zero)
                steps += 1
                done = term or trunc
        self.rows.append((t_env, t_raw, t_step, t_res, steps))
        self.cycles = len(recorded)

    def medians(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for kind in ("cpu", "wall"):
            for i, name in enumerate(("env", "raw", "step", "res")):
                out[f"{name}_{kind}"] = statistics.median(getattr(r[i], kind) for r in self.rows)
        out["res_steps"] = self.rows[-1][4]
        return out

    def close(self) -> None:
        self.env.close()
        self.residual.close()


def _print_engine(b: EngineBench, r: dict[str, float]) -> None:
    n = b.cycles
    print(f"\n{b.engine}: {b.info['sim_time_s']:.1f} s simulated, {n} cycles")
    print(f"{'':24s}{'cpu ms':>10s}{'wall ms':>10s}")
    for label, key in (("env trial", "env"), ("raw replay", "raw"), ("physics only", "step")):
        print(f"{label:24s}{r[key + '_cpu'] * 1e3:10.1f}{r[key + '_wall'] * 1e3:10.1f}")
    for kind in ("cpu", "wall"):
        e, raw, step = r[f"env_{kind}"], r[f"raw_{kind}"], r[f"step_{kind}"]
        print(
            f"[{kind}] env / raw replay {e / raw:.3f}, env / physics {e / step:.3f}, "
            f"controller + I/O {(e - step) / n * 1e6:.0f} us/cycle"
        )
    print(
        f"trials per second {1.0 / r['env_wall']:.2f} (wall); residual env "
        f"{r['res_steps'] / r['res_cpu']:.0f} steps/s (cpu), "
        f"{r['res_steps'] / r['res_wall']:.0f} (wall)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description="walking trial cost vs raw physics, per engine")
    ap.add_argument("--engine", choices=[*ENGINES, "both", "all"], default="all")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trial-seconds", type=float, default=10.0)
    ap.add_argument("--gait", default="default", help="a gait name of nao_walk_env.GAITS")
    ap.add_argument("--version", choices=["v0", "v1"], default="v1", help="v0: self-collision")
    args = ap.parse_args()
    engines = {"both": ["pybullet", "mujoco"], "all": list(ENGINES)}.get(args.engine, [args.engine])
    if args.version == "v0":  # ODE is SimSpark's physics: no self-collision, no v0
        engines = [e for e in engines if e != "ode"]
    action = np.asarray(nao_walk_env.GAITS[args.gait], dtype=np.float32)
    kw = {"trial_seconds": args.trial_seconds}
    benches = [EngineBench(e, kw, action, args.version) for e in engines]
    for k in range(args.repeats):  # interleaved: drifts of the machine hit every engine alike
        for b in benches:
            b.repeat(args.seed + k)
    results = [b.medians() for b in benches]
    print(
        f"gait {args.gait}, NaoWalk-{args.version}, medians of {args.repeats} interleaved repeats"
    )
    for b, r in zip(benches, results, strict=True):
        _print_engine(b, r)
    by = dict(zip(engines, results, strict=True))
    pb = by.get("pybullet")
    for engine, r in by.items():
        if pb is None or engine == "pybullet":
            continue
        print(f"\npybullet / {engine}, cpu (how many times faster {engine} is):")
        print(f"  whole trials per second x{pb['env_cpu'] / r['env_cpu']:.2f}")
        print(f"  raw physics x{pb['step_cpu'] / r['step_cpu']:.2f}")
        print(f"  residual env steps per second x{pb['res_cpu'] / r['res_cpu']:.2f}")
    for b in benches:
        b.close()


if __name__ == "__main__":
    main()
