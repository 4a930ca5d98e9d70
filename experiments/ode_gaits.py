"""Issue 28, items 5 and 6: `fast` and `default` re-searched on ODE, SimSpark's physics.

The searches of :mod:`gait_search` (five CMA-ES runs of 600 episodes from one
start, on PyBullet) left two questions the data did not settle: is 0.58 m/s
without a fall reachable at all (`fast`), and can `default` walk as fast as it
does and survive three pushes as `default-v0` did (`default`)? Both are
re-searched here on ODE, the engine that judges, with the machinery of
:mod:`gait_search` (run folders, cards on the validation set, which chooses,
and on the claim sets, which carry the claims), and with more budget and starts:

- ``fast-ode``: :data:`gait_search.RECIPES` ``fast``'s training kwargs on ODE,
  :data:`BUDGET` episodes per run, six runs from three starts (``fast``,
  ``default`` and the long CMA-ES run's best gait, two seeds each).
- ``default-ode``: ``default``'s (the ``robust`` preset: randomized physics
  and three pushes of 0.5 N s in every training episode, so pushes are in the
  scoring), six runs from ``default``; chosen on a validation score that
  counts the pushes condition (:func:`gait_search.validation_score`: every
  target of ``default``'s card, pushes among them).

Cards walk on ODE, the validation set and the claim sets.
Every run's answer and its start is a candidate; :func:`gait_search.choose`
picks on the validation set only. The trade-off between flat speed and pushes
survived is every candidate's claim-set card (nothing is chosen on it).

    python experiments/ode_gaits.py search --runs runs/ode-gaits --parallel 2
    python experiments/ode_gaits.py cards --runs runs/ode-gaits --workers 2
    python experiments/ode_gaits.py report --runs runs/ode-gaits
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gait_search as gs  # noqa: E402

OUT = gs.OUT.parent / "ode-gaits"
BUDGET = 1200
SEEDS = (0, 1, 2, 3, 4, 5)
ENGINES = ("ode",)
_LONG = str(gs.OUT.parent / "long-cma" / "best.json")
#: gait -> seed -> start (``--x0``); a gait not listed starts every seed from its own name.
STARTS = {"fast-ode": {0: "fast", 1: "fast", 2: "default", 3: "default", 4: _LONG, 5: _LONG}}
RECIPES = {
    "fast-ode": ({**gs.RECIPES["fast"][0], "engine": "ode"}, 2, 0.15),
    "default-ode": ({**gs.RECIPES["default"][0], "engine": "ode"}, 2, 0.15),
}
TARGET_OF = {"fast-ode": "fast", "default-ode": "default"}


def optimize_argv(gait: str, seed: int, out: Path, workers: int = 1) -> list[str]:
    """The ``nao-walk optimize`` command line of one ODE search run."""
    kw, k, sigma0 = RECIPES[gait]
    x0 = STARTS.get(gait, {}).get(seed, gait.removesuffix("-ode"))
    return [
        "optimize", "--optimizer", "cma", "--options", json.dumps({"sigma0": sigma0}),
        "--x0", x0, "--env-id", gs.ENV_ID, "--env-kwargs", json.dumps(kw),
        "--seeds-per-candidate", str(k), "--budget", str(BUDGET), "--seed", str(seed),
        "--workers", str(workers), "--backend", "serial", "--out", str(out), "--no-progress",
    ]  # fmt: skip  (serial: a pool's daemonic worker cannot spawn; the same results)


#: Fixed candidates beside the runs' answers: ``default-v0`` (the 0.1 gait that survived
#: the pushes, 60/60 on PyBullet) walks the same cards, as a candidate like the others.
EXTRA = {"default-ode": ("default-v0",)}
_candidates = gs.candidates


def candidates(runs: Path, gait: str) -> dict[str, tuple[list[float], dict]]:
    """:func:`gait_search.candidates` plus the :data:`EXTRA` gaits (on ``NaoWalk-v1``)."""
    from nao_walk_env import GAITS

    out = _candidates(runs, gait)
    for name in EXTRA.get(gait, ()):
        out[name] = ([float(v) for v in GAITS[name]], {})
    return out


def tradeoff_points(runs: Path) -> dict[str, list[float]]:
    """Every held-out checkpoint of the ``default-ode`` runs (the search's recommendation
    every 200 episodes), ``default`` and ``default-v0``: the points of the trade-off curve."""
    from nao_walk_env import GAITS

    pts = {"default": [float(v) for v in GAITS["default"]],
           "default-v0": [float(v) for v in GAITS["default-v0"]]}  # fmt: skip
    for s in SEEDS:
        path = runs / "default-ode" / f"seed{s}" / "holdout.jsonl"
        if not path.exists():
            continue
        for line in path.read_text().splitlines():
            h = json.loads(line)
            if h.get("of") != "start" and h.get("after_episodes"):
                pts[f"seed{s}@{h['after_episodes']}"] = h["normalized"]
    return pts


def cmd_tradeoff(args) -> None:
    """Walk every :func:`tradeoff_points` gait on ``claim1`` (flat and pushes, ODE) into
    ``--runs/default-ode/tradeoff.json`` (resumable): what flat speed costs in pushes."""
    from nao_walk_runs.atomic import atomic_write_json
    from nao_walk_runs.conditions import gait_card

    runs = Path(args.runs)
    path = runs / "default-ode" / "tradeoff.json"
    done = json.loads(path.read_text()) if path.exists() else {}
    for name, x in tradeoff_points(runs).items():
        if name in done:
            continue
        card = gait_card(x, {"engine": "ode"}, ["flat", "pushes"], 20, sets=["claim1"],
                         workers=args.workers, env_id=f"nao_walk_env:{gs.ENV_ID}")  # fmt: skip
        done[name] = {"normalized": x, "card": card}
        atomic_write_json(path, done)
        print(name, {c: (card[c]["no_fall"], round(card[c]["speed_mean_mps"], 3))
                     for c in ("flat", "pushes")}, flush=True)  # fmt: skip


def configure() -> None:
    """Point :mod:`gait_search`'s machinery at this study (its recipes, seeds, engines)."""
    gs.RECIPES = RECIPES
    gs.TARGET_OF = TARGET_OF
    gs.SEEDS = SEEDS
    gs.BUDGET = BUDGET
    gs.ENGINES = ENGINES
    gs.OUT = OUT
    gs.optimize_argv = optimize_argv
    gs.candidates = candidates


def main(argv: Sequence[str] | None = None) -> None:
    configure()
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["tradeoff"]:
        import argparse

        ap = argparse.ArgumentParser(prog="ode_gaits.py tradeoff")
        ap.add_argument("--runs", default="runs/ode-gaits")
        ap.add_argument("--workers", type=int, default=1)
        cmd_tradeoff(ap.parse_args(args[1:]))
        return
    gs.main(args)


if __name__ == "__main__":
    main()
