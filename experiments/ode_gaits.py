"""Issue 28, items 5 and 6: `fast` re-searched on ODE; `default`'s speed against pushes.

The searches of :mod:`gait_search` (five CMA-ES runs of 600 episodes from one
start, on PyBullet) left two questions the data did not settle:

- ``fast-ode``: is 0.58 m/s without a fall reachable at all? ``fast`` is
  re-searched on ODE, the engine that judges, with :data:`gait_search.RECIPES`
  ``fast``'s training kwargs, :data:`BUDGET` episodes per run and six runs from
  three starts (``fast``, ``default`` and the long CMA-ES run's best gait, two
  seeds each), with the machinery of :mod:`gait_search`: every run's answer
  and the start is a candidate, carded on ODE on the validation set, which
  alone chooses (:func:`gait_search.choose`), and on the claim sets, which
  carry the claims.
- ``tradeoff``: ``default`` (searched with three pushes in every training
  episode, the ``robust`` preset) survives fewer pushes than ``default-v0`` on
  PyBullet (53/60 against 60/60). What does flat speed cost in pushes? Every
  gait of :func:`tradeoff_points` walks ``claim1`` flat and with pushes, on ODE
  and PyBullet (nothing is chosen on it).

    python experiments/ode_gaits.py search --runs runs/ode-gaits --gaits fast-ode --parallel 2
    python experiments/ode_gaits.py cards --runs runs/ode-gaits --gaits fast-ode --workers 2
    python experiments/ode_gaits.py report --runs runs/ode-gaits --gaits fast-ode
    python experiments/ode_gaits.py tradeoff --workers 2
"""

from __future__ import annotations

import gzip
import json
import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gait_search as gs  # noqa: E402

OUT = gs.OUT.parent / "ode-gaits"
SHIPPED = gs.OUT  # the report of the search that shipped the gaits (docs/results/gaits-v1)
BUDGET = 1200
SEEDS = (0, 1, 2, 3, 4, 5)
ENGINES = ("ode",)
_LONG = str(gs.OUT.parent / "long-cma" / "best.json")
#: gait -> seed -> start (``--x0``); a gait not listed starts every seed from its own name.
STARTS = {"fast-ode": {0: "fast", 1: "fast", 2: "default", 3: "default", 4: _LONG, 5: _LONG}}
RECIPES = {"fast-ode": ({**gs.RECIPES["fast"][0], "engine": "ode"}, 2, 0.15)}
TARGET_OF = {"fast-ode": "fast"}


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


#: Stride scales of the trade-off curve (``alpha_max`` of ``default`` times each).
STRIDE_SCALES = (0.7, 0.8, 0.9, 1.0)
TRADEOFF_ENGINES = ("ode", "pybullet")


def tradeoff_points() -> dict[str, list[float]]:
    """The gaits of the trade-off curve: ``default-v0`` (60/60 with pushes on PyBullet),
    ``default`` with its stride scaled by :data:`STRIDE_SCALES`, and the five answers of
    the search that shipped ``default`` (``docs/results/gaits-v1/default/seed*``)."""
    import numpy as np

    from nao_walk_env import GAITS
    from nao_walk_env.params import PARAM_INDEX, decode, encode

    pts = {"default-v0": [float(v) for v in GAITS["default-v0"]]}
    phys = decode(np.asarray(GAITS["default"], dtype=float))
    for k in STRIDE_SCALES:
        q = phys.copy()
        q[PARAM_INDEX["alpha_max"]] *= k
        pts[f"default, stride x{k:.1f}"] = [float(v) for v in encode(q)]
    for s in range(5):
        best = SHIPPED / "default" / f"seed{s}" / "best.json"
        b = json.loads(best.read_text())
        pts[f"search seed {s}"] = (b["recommendation"] if b.get("kept_start") else b)["normalized"]
    return pts


def cmd_tradeoff(args) -> None:
    """Walk every :func:`tradeoff_points` gait on ``claim1`` (flat and pushes) on each of
    :data:`TRADEOFF_ENGINES` into ``--out/tradeoff.json.gz`` (resumable; nothing is chosen)."""
    from nao_walk_runs.atomic import atomic_write_bytes
    from nao_walk_runs.conditions import gait_card

    path = Path(args.out) / "tradeoff.json.gz"
    path.parent.mkdir(parents=True, exist_ok=True)
    done = _read_gz(path) if path.exists() else {}
    for engine in TRADEOFF_ENGINES:
        for name, x in tradeoff_points().items():
            key = f"{name} | {engine}"
            if key in done:
                continue
            card = gait_card(x, {"engine": engine}, ["flat", "pushes"], 20, sets=["claim1"],
                             workers=args.workers, env_id=f"nao_walk_env:{gs.ENV_ID}")  # fmt: skip
            done[key] = {"gait": name, "engine": engine, "normalized": x, "card": card}
            atomic_write_bytes(path, gzip.compress(json.dumps(done).encode(), mtime=0))
            print(key, {c: (card[c]["no_fall"], round(card[c]["speed_mean_mps"], 3))
                        for c in ("flat", "pushes")}, flush=True)  # fmt: skip


def _read_gz(path: Path) -> dict:
    return json.loads(gzip.decompress(path.read_bytes()))


def tradeoff_lines(out: Path) -> list[str]:
    """The trade-off section of the report, from ``tradeoff.json.gz`` alone."""
    path = Path(out) / "tradeoff.json.gz"
    if not path.exists():
        return []
    done = _read_gz(path)
    lines = ["## `default`: flat speed against pushes (claim1, 20 episodes per condition)", "",
             "Nothing is chosen on these: every gait of `tradeoff_points` is shown. Pushes: "
             "three of 0.5 N s per trial (the card's `pushes`).", "",
             "| gait | " + " | ".join(f"{e}: flat | {e}: with pushes" for e in TRADEOFF_ENGINES)
             + " |", "|---" * (1 + 2 * len(TRADEOFF_ENGINES)) + "|"]  # fmt: skip
    for name in tradeoff_points():
        cells = []
        for e in TRADEOFF_ENGINES:
            rec = done.get(f"{name} | {e}")
            for c in ("flat", "pushes"):
                row = rec["card"][c] if rec else None
                cells.append(f"{row['no_fall']}/{row['episodes']} at "
                             f"{row['speed_mean_mps']:.3f} m/s" if row else "-")  # fmt: skip
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def cmd_report(argv: Sequence[str]) -> None:
    """:func:`gait_search.cmd_report` for ``fast-ode``, then the trade-off section."""
    gs.main(["report", *argv])
    out = Path(OUT)
    readme = out / "README.md"
    text = readme.read_text().replace(
        "# The shipped gaits re-searched on NaoWalk-v1 (issue 20, item 5)",
        "# `fast` re-searched on ODE; `default`'s flat speed against pushes (issue 28)")
    for old, new in (
        ("Five CMA-ES runs per gait on PyBullet from the gait shipped before",
         "Six CMA-ES runs on ODE from three starts (`experiments/ode_gaits.py`)"),
        ("python experiments/gait_search.py", "python experiments/ode_gaits.py"),
        ("--runs runs/gaits-v1", "--runs runs/ode-gaits --gaits fast-ode"),
        ("from the gait shipped before (`start`).",
         "from three starts, two seeds each: `fast` (seeds 0-1; the candidate `start`), "
         "`default` (2-3) and the long CMA-ES run's best gait (4-5)."),
        ("every candidate of the five runs", "every candidate of the six runs"),
        ("; `rough-ext` is judged as `rough`", ""),
    ):  # fmt: skip
        text = text.replace(old, new)
    readme.write_text(text + "\n" + "\n".join(tradeoff_lines(out)))
    runs = argv[argv.index("--runs") + 1] if "--runs" in argv else "runs/ode-gaits"
    _export_cards(Path(runs))


def _export_cards(runs: Path) -> None:
    """Every candidate's cards (validation and claim sets, per episode) into one
    ``<out>/fast-ode/cards.json.gz``, so the runs' spread recomputes."""
    import gzip

    cards = {p.name: json.loads(p.read_text())
             for p in sorted((runs / "fast-ode" / "cards").glob("*.json"))}  # fmt: skip
    dest = OUT / "fast-ode" / "cards.json.gz"
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_bytes(gzip.compress(json.dumps(cards, sort_keys=True).encode(), mtime=0))


def configure() -> None:
    """Point :mod:`gait_search`'s machinery at this study (its recipes, seeds, engines)."""
    gs.RECIPES = RECIPES
    gs.TARGET_OF = TARGET_OF
    gs.SEEDS = SEEDS
    gs.BUDGET = BUDGET
    gs.ENGINES = ENGINES
    gs.OUT = OUT
    gs.optimize_argv = optimize_argv


def main(argv: Sequence[str] | None = None) -> None:
    configure()
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["tradeoff"]:
        import argparse

        ap = argparse.ArgumentParser(prog="ode_gaits.py tradeoff")
        ap.add_argument("--out", default=str(OUT))
        ap.add_argument("--workers", type=int, default=1)
        cmd_tradeoff(ap.parse_args(args[1:]))
        return
    if args[:1] == ["report"]:
        cmd_report(args[1:])
        return
    gs.main(args)


if __name__ == "__main__":
    main()
