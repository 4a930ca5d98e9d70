"""Issue 28, item 1: the rough-floor policies re-measured on fresh claim floors.

The landing-trained ARS policies (``docs/results/landing-trained/``, training
seeds 1-3, all of them) were compared and one of them quoted on the 400 floors
of evaluation seeds 0-19, the floors that had also chosen the fine-tuned seed
before them. Here every entry walks floors no choice has touched: the first
:data:`ROUGH_EPISODES` episodes of each claim set (``claim1``-``claim3``,
:func:`nao_walk_runs.task.named_seed`), 1 cm rough, and the first
:data:`FLAT_EPISODES` of each on flat ground (the flat speed every line names).
Nothing is chosen here: every entry and every training seed is reported.

Entries (:data:`ENTRIES`): the three landing-trained policies, the policy they
were fine-tuned from (``ars_reflex`` gated, deployed with both triggers), the
stride reflex alone (both triggers) and the open loop, all on the base gait
``default-v0`` (the 0.1 ``default``, ``NaoWalkResidual-v0``/``NaoWalk-v0``).
Each is judged on PyBullet (the engine the policies trained on) and on ODE,
SimSpark's physics (``NaoWalkResidual-v1``/``NaoWalk-v1``: ODE has no
self-colliding ``-v0``), into ``--out/<entry>_<floor>_<engine>.jsonl``, one
evaluation set (``nao-walk tally``'s format) per claim set; a set that is
there is skipped, so the study resumes.

    python experiments/claim_floors.py run --workers 2
    python experiments/claim_floors.py report
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results" / "claim-floors"
RL = REPO / "docs" / "results"
CLAIMS = ("claim1", "claim2", "claim3")
#: 3 x 134 = 402 rough floors, 3 x 20 = 60 flat resets.
ROUGH_EPISODES = 134
FLAT_EPISODES = 20
ENGINES = ("pybullet", "ode")
_X = {"reflex_threshold": 1.6, "reflex_stride": 0.02, "reflex_tau": 0.6}
_L = {"reflex_landing_window": [0.45, 1.5]}
_G = {"residual_after_reflex": True, **_X}
FLOORS = {
    "rough": {"terrain": "rough", "terrain_amplitude": 0.01, "rough_fraction": 1.0},
    "flat": {"terrain": "flat", "rough_fraction": 1.0},
}
#: entry -> (label, policy run folder or gait name, env kwargs over the run's own).
ENTRIES: dict[str, tuple[str, str, dict[str, Any]]] = {
    "lt1": ("landing-trained ARS, seed 1", "landing-trained/landing_ft_seed1", _L),
    "lt2": ("landing-trained ARS, seed 2", "landing-trained/landing_ft_seed2", _L),
    "lt3": ("landing-trained ARS, seed 3", "landing-trained/landing_ft_seed3", _L),
    "gated": ("`ars_reflex` gated, both triggers (their start)", "rl-reflex/ars_reflex",
              {**_G, **_L}),
    "reflex": ("the stride reflex alone, both triggers", "default-v0", {**_X, **_L}),
    "open": ("the open loop", "default-v0", {}),
}  # fmt: skip


def set_path(out: Path, entry: str, floor: str, engine: str) -> Path:
    return out / f"{entry}_{floor}_{engine}.jsonl"


def _episodes(floor: str) -> int:
    return ROUGH_EPISODES if floor == "rough" else FLAT_EPISODES


def evaluate_set(entry: str, floor: str, engine: str, claim: str) -> dict[str, Any]:
    """One entry's set: the first episodes of ``claim`` on ``floor``, judged on ``engine``."""
    import numpy as np

    from nao_walk_runs.evaluation import evaluate_action, evaluation_record, named_seeds
    from nao_walk_runs.policies import load_policy, make_env, observation, run_episodes

    _, what, extra = ENTRIES[entry]
    kw = {**FLOORS[floor], **extra, "engine": engine}
    seeds = named_seeds(claim, _episodes(floor))
    version = "v1" if engine == "ode" else "v0"  # ODE has no self-colliding -v0
    folder = RL / what
    if folder.is_dir():
        meta, act = load_policy(folder)
        kw = {**meta["env_kwargs"], **kw}
        env = make_env(f"nao_walk_env:NaoWalkResidual-{version}", kw, observation(meta))
        rec = evaluation_record(seeds, run_episodes(act, env, seeds))
        env.close()
    else:
        from nao_walk_env import GAITS

        x = np.asarray(GAITS[what], dtype=np.float64)
        rec = evaluate_action(x, kw, seeds, env_id=f"nao_walk_env:NaoWalk-{version}",
                              backend_name="serial", workers=1)  # fmt: skip
    return {"seed": claim, "entry": entry, "what": what, "engine": engine, "env_kwargs": kw, **rec}


def _job(job: tuple[str, str, str, str, str]) -> str:
    from nao_walk_runs.tally import append_set

    out, entry, floor, engine, claim = job
    rec = evaluate_set(entry, floor, engine, claim)
    append_set(set_path(Path(out), entry, floor, engine), rec)
    return f"{entry} {floor} {engine} {claim}: {rec['episodes'] - rec['falls']}/{rec['episodes']}"


def jobs(out: Path) -> list[tuple[str, str, str, str, str]]:
    """Every set not yet in its file (cheap engine first, rough floors first)."""
    from nao_walk_runs.tally import read_sets

    todo = []
    for engine in ("ode", "pybullet"):
        for floor in FLOORS:
            for entry in ENTRIES:
                p = set_path(out, entry, floor, engine)
                have = {s["seed"] for s in read_sets(p)} if p.exists() else set()
                todo += [(str(out), entry, floor, engine, c) for c in CLAIMS if c not in have]
    return todo


def cmd_run(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    todo = jobs(out)
    print(f"{len(todo)} sets to walk", flush=True)
    with Pool(args.workers, maxtasksperchild=1) as pool:
        for line in pool.imap_unordered(_job, todo):
            print(line, flush=True)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="walk every set not yet walked")
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--out", default=str(OUT))
    rep = sub.add_parser("report", help="write README.md from the sets")
    rep.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    if args.cmd == "run":
        cmd_run(args)
    else:
        write_report(Path(args.out))


def write_report(out: Path) -> None:
    raise SystemExit("report: not written yet")


if __name__ == "__main__":
    main()
