"""Issue 20, item 5: the shipped gaits re-searched on ``NaoWalk-v1``, with their spread.

Each gait of :data:`RECIPES` is searched by CMA-ES from the gait shipped before
(searched on ``NaoWalk-v0``) at five search seeds on PyBullet, the reference
engine: gaits searched on MuJoCo mostly fall on PyBullet (the optimizer study),
and the targets are judged on PyBullet. Every candidate (the five runs' answers
and the start itself) is then walked on the named evaluation sets, which no
search scores on:

- ``search``: the runs, ``runs/<gait>/seed<S>`` (``nao-walk optimize``; a
  folder that exists is resumed, a complete one skipped).
- ``cards``: each candidate's card on the gait's target conditions
  (:data:`nao_walk_runs.conditions.TARGETS`) on the ``validation`` set
  (PyBullet) and on the three claim sets (both engines), into
  ``runs/<gait>/cards/``; a card that exists is skipped, so it resumes.
- ``report``: per gait the candidate chosen on the validation set
  (:func:`choose`), the spread of the five runs on the claim sets, the chosen
  one's claim-set card with the targets' status, into ``--out`` (``README.md``,
  ``gaits.json``, each run's small files); ``gaits.json`` is what
  ``nao_walk_env.GAITS`` ships (a test checks they agree).

    python experiments/gait_search.py search --runs runs/gaits-v1 --parallel 2
    python experiments/gait_search.py cards --runs runs/gaits-v1 --workers 2
    python experiments/gait_search.py report --runs runs/gaits-v1
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import shutil
import statistics
from collections.abc import Mapping, Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "gaits-v1"
#: Report folders whose runs' records are folded, per gait, into ``<gait>/records.tar.gz``
#: beside each run's ``best.json`` (:mod:`nao_walk_runs.folded`), that and ``gaits.json``
#: written without indentation (``docs/`` under 10 MB). A study reusing this report
#: (``ode_gaits.py``) keeps its run files loose unless it adds its folder here.
FOLDED_REPORTS = (OUT,)
ENV_ID = "NaoWalk-v1"
BUDGET = 600
SEEDS = (0, 1, 2, 3, 4)
#: The engines of the claim-set cards; the validation set is walked on the first.
ENGINES = ("pybullet", "mujoco")
_ROUGH = {
    "terrain": "rough",
    "terrain_amplitude": 0.01,
    "reset_noise": 0.03,
    "randomize_friction": [0.6, 1.2],
    "randomize_torque": [7.0, 13.0],
    "randomize_mass": [0.9, 1.1],
    "fall_penalty": 2.0,
}
_EXTENSIONS = {"stance_profile": "linear", "heading_gain": 0.5, "ankle_gain": 0.5}
#: gait -> (training env kwargs, K reset seeds per candidate, CMA-ES sigma0). The
#: drift weight c1 = 3 on the rough floors: the 0.1 ``rough`` turned away in 30 s.
RECIPES: dict[str, tuple[dict[str, Any], int, float]] = {
    "default": ({"preset": "robust", "fall_penalty": 2.0, "c1": 3.0}, 2, 0.15),
    "fast": ({"reset_noise": 0.03, "fall_penalty": 2.0}, 2, 0.15),
    "rough": ({**_ROUGH, "c1": 3.0}, 4, 0.15),
    "rough-ext": ({**_ROUGH, "c1": 3.0, **_EXTENSIONS}, 4, 0.15),
}
#: gait -> the gait whose targets it is judged against (``rough-ext`` is a ``rough``).
TARGET_OF = {"default": "default", "fast": "fast", "rough": "rough", "rough-ext": "rough"}
START = "start"


def optimize_argv(gait: str, seed: int, out: Path, workers: int = 1) -> list[str]:
    """The ``nao-walk optimize`` command line of one search run."""
    kw, k, sigma0 = RECIPES[gait]
    return [
        "optimize", "--optimizer", "cma", "--options", json.dumps({"sigma0": sigma0}),
        "--x0", gait, "--env-id", ENV_ID, "--env-kwargs", json.dumps(kw),
        "--seeds-per-candidate", str(k), "--budget", str(BUDGET), "--seed", str(seed),
        "--workers", str(workers), "--out", str(out), "--no-progress",
    ]  # fmt: skip


def _complete(d: Path) -> bool:
    try:
        return bool(json.loads((d / "status.json").read_text())["complete"])
    except (OSError, ValueError, KeyError):
        return False


def _search_one(job: tuple[str, int, str]) -> str:
    from nao_walk_runs.cli import main

    gait, seed, root = job
    d = Path(root) / gait / f"seed{seed}"
    if _complete(d):
        return f"{d}: complete"
    resume = ["optimize", "--resume", str(d), "--no-progress"]
    argv = resume if d.exists() else optimize_argv(gait, seed, d)
    d.parent.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return f"{d}: {'ok' if rc == 0 else f'exit {rc}'}"


def cmd_search(args: argparse.Namespace) -> None:
    """Run (or resume) every search run, ``--parallel`` at a time, one worker each."""
    jobs = [(g, s, args.runs) for s in SEEDS for g in args.gaits]
    with Pool(args.parallel) as pool:
        for line in pool.imap_unordered(_search_one, jobs):
            print(line, flush=True)


# -- the cards --------------------------------------------------------------------------


def conditions_of(gait: str) -> list[str]:
    """The gait's target conditions, in the targets' order."""
    from nao_walk_runs.conditions import TARGETS

    return list(TARGETS[TARGET_OF[gait]])


def physical(x: Sequence[float]) -> dict[str, float]:
    """A normalized gait's physical values, as ``nao_walk_env.gaits.GAIT_PARAMS`` keeps them."""
    import numpy as np

    from nao_walk_env.params import as_dict, decode

    return as_dict(decode(np.asarray(x, dtype=float)))


def shipped_form(x: Sequence[float]) -> list[float]:
    """A normalized gait as ``nao_walk_env.GAITS`` holds it: its :func:`physical` values encoded.

    GAITS encodes ``GAIT_PARAMS`` to float32, so every card walks that vector, the one a
    user gets from the gait's name.
    """
    from nao_walk_env.params import encode, from_dict

    return [float(v) for v in encode(from_dict(physical(x)))]


def candidates(runs: Path, gait: str) -> dict[str, tuple[list[float], dict[str, Any]]]:
    """The gait's candidates: ``start`` (the runs' common start) and each complete run's
    recommendation (also where the run kept its start, which it judged on 20 seeds only).

    :return: name -> (the gait as found, normalized, the controller's env kwargs); cards
        walk its :func:`shipped_form`.
    """
    from nao_walk_runs.conditions import controller_kwargs

    out: dict[str, tuple[list[float], dict[str, Any]]] = {}
    for s in SEEDS:
        d = runs / gait / f"seed{s}"
        if not _complete(d):
            continue
        cfg = json.loads((d / "config.json").read_text())
        best = json.loads((d / "best.json").read_text())
        kw = controller_kwargs(cfg["env_kwargs"])
        out.setdefault(START, ([float(v) for v in cfg["x0"]], kw))
        # the search's answer, also where the run kept its start (the start is a candidate)
        found = (best["recommendation"] if best.get("kept_start") else best)["normalized"]
        out[f"seed{s}"] = ([float(v) for v in found], kw)
    return out


def card_path(runs: Path, gait: str, cand: str, sets: str, engine: str) -> Path:
    return runs / gait / "cards" / f"{cand}-{sets}-{engine}.json"


def card_jobs(runs: Path, gaits: Sequence[str]) -> list[tuple[str, str, str, str]]:
    """``(gait, candidate, sets, engine)`` of every card not made yet."""
    jobs = []
    for g in gaits:
        for cand in candidates(runs, g):
            todo = [("validation", ENGINES[0])] + [("claim", e) for e in ENGINES]
            jobs += [
                (g, cand, s, e) for s, e in todo if not card_path(runs, g, cand, s, e).exists()
            ]
    return jobs


def make_card(runs: Path, job: tuple[str, str, str, str], workers: int) -> None:
    """Walk one card (:func:`nao_walk_runs.conditions.gait_card`) and write it atomically."""
    from nao_walk_runs.atomic import atomic_write_json
    from nao_walk_runs.conditions import TARGETS, gait_card
    from nao_walk_runs.task import CLAIM_SETS

    gait, cand, sets, engine = job
    found, kw = candidates(runs, gait)[cand]
    x = shipped_form(found)
    card = gait_card(
        x, {**kw, "engine": engine}, conditions_of(gait), 20,
        sets=list(CLAIM_SETS) if sets == "claim" else ["validation"],
        targets=TARGETS[TARGET_OF[gait]], workers=workers, env_id=f"nao_walk_env:{ENV_ID}",
    )  # fmt: skip
    path = card_path(runs, gait, cand, sets, engine)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, {"gait": gait, "candidate": cand, "sets": sets, "engine": engine,
                             "normalized": x, "env_kwargs": kw, "card": card})  # fmt: skip


def cmd_cards(args: argparse.Namespace) -> None:
    """Make every card not made yet, one at a time, ``--workers`` per card."""
    runs = Path(args.runs)
    jobs = card_jobs(runs, args.gaits)
    print(f"{len(jobs)} cards to make", flush=True)
    for k, job in enumerate(jobs, 1):
        make_card(runs, job, args.workers)
        print(f"[{k}/{len(jobs)}] {' '.join(job)}", flush=True)


# -- choosing and reporting -------------------------------------------------------------


def passes(row: Mapping[str, Any], target: Any) -> bool:
    """Whether a card row reaches its target at the point estimate (a validation rule)."""
    if target.no_fall is not None and row["no_fall"] * target.no_fall[1] < (
        target.no_fall[0] * row["episodes"]
    ):
        return False
    if target.min_speed_mps is not None and row["speed_mean_mps"] < target.min_speed_mps:
        return False
    drift = row.get("abs_drift_ci95")
    if target.max_drift_m is not None and drift and sum(drift) / 2 >= target.max_drift_m:
        return False
    return True


def validation_score(gait: str, card: Mapping[str, Any]) -> tuple[int, int, float]:
    """A candidate's validation score: targets reached, episodes without a fall, first speed.

    :param gait: the gait (its targets: :data:`TARGET_OF`).
    :param card: its validation card (condition -> row).
    """
    from nao_walk_runs.conditions import TARGETS

    targets = TARGETS[TARGET_OF[gait]]
    reached = sum(passes(card[c], t) for c, t in targets.items())
    no_fall = sum(int(card[c]["no_fall"]) for c in targets)
    return reached, no_fall, float(card[next(iter(targets))]["speed_mean_mps"])


def choose(gait: str, cards: Mapping[str, Mapping[str, Any]]) -> str:
    """The candidate with the best :func:`validation_score` (the start wins ties).

    :param cards: candidate -> its validation card.
    """
    from nao_walk_runs.selection import card_evidence
    from nao_walk_runs.selection import choose as choose_on

    order = sorted(cards, key=lambda c: (c != START, c))
    labels, seeds = [], []
    for c in order:
        lab, sd = card_evidence(cards[c])
        labels, seeds = labels + lab, seeds + sd
    what = f"choosing the {gait} gait"
    return choose_on({c: cards[c] for c in order}, lambda card: validation_score(gait, card),
                     labels=labels, reset_seeds=seeds, what=what)  # fmt: skip


def _load_cards(runs: Path, gait: str, sets: str, engine: str) -> dict[str, dict[str, Any]]:
    out = {}
    for cand in candidates(runs, gait):
        p = card_path(runs, gait, cand, sets, engine)
        if p.exists():
            out[cand] = json.loads(p.read_text())["card"]
    return out


def _cell(row: Mapping[str, Any], cond: str) -> str:
    cell = f"{row['no_fall']}/{row['episodes']}, {row['speed_mean_mps']:.3f} m/s"
    if cond == "long":
        cell += f", drift {sum(row['abs_drift_ci95']) / 2:.2f} m"
    return cell


def spread_lines(gait: str, claims: Mapping[str, Mapping[str, Any]], engine: str,
                 chosen: str) -> list[str]:  # fmt: skip
    """The candidates' claim-set figures as a table, with the spread of the searched runs."""
    conds = conditions_of(gait)
    head = f"| candidate ({engine}) | " + " | ".join(conds) + " |"
    lines = [head, "|---" * (len(conds) + 1) + "|"]
    for cand, card in claims.items():
        mark = " (chosen)" if cand == chosen else ""
        lines.append(f"| {cand}{mark} | " + " | ".join(_cell(card[c], c) for c in conds) + " |")
    runs = [c for c in claims if c != START]
    if runs:
        cells = []
        for c in conds:
            nf = [claims[r][c]["no_fall"] for r in runs]
            sp = [claims[r][c]["speed_mean_mps"] for r in runs]
            nf_cell = f"{statistics.median(nf):g} [{min(nf)}, {max(nf)}]/60"
            sp_cell = f"{statistics.median(sp):.3f} [{min(sp):.3f}, {max(sp):.3f}] m/s"
            cells.append(f"{nf_cell}, {sp_cell}")
        lines.append(f"| median [min, max] of the {len(runs)} runs | " + " | ".join(cells) + " |")
    return lines


#: Speed bins (m/s) of :func:`frontier`.
SPEED_BINS = (0.0, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.58, 0.62, 1.0)


def frontier(runs: Path, gait: str) -> list[dict[str, Any]]:
    """What the searches met: every candidate of the five runs by its mean speed, and how
    many of its K training episodes fell (the training distribution, not held out).

    A target's speed bin whose candidates all fall is out of this controller's reach on
    that floor as far as the searches looked.

    :return: per non-empty speed bin: ``low``, ``high``, ``candidates``, ``episodes``,
        ``no_fall`` (episodes without a fall) and ``all_stood`` (candidates with none).
    """
    rows = [dict(low=lo, high=hi, candidates=0, episodes=0, no_fall=0, all_stood=0)
            for lo, hi in zip(SPEED_BINS, SPEED_BINS[1:], strict=False)]  # fmt: skip
    for s in SEEDS:
        path = runs / gait / f"seed{s}" / "trials.jsonl"
        if not path.exists():
            continue
        for line in path.read_text().splitlines():
            eps = json.loads(line)["episodes"]
            speed = statistics.fmean(e["info"]["mean_forward_speed_mps"] for e in eps)
            stood = sum(not e["info"]["fell"] for e in eps)
            row = next((r for r in rows if r["low"] <= speed < r["high"]), None)
            if row is None:
                continue
            row["candidates"] += 1
            row["episodes"] += len(eps)
            row["no_fall"] += stood
            row["all_stood"] += stood == len(eps)
    return [r for r in rows if r["candidates"]]


def frontier_lines(gait: str, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """:func:`frontier` as a markdown table."""
    kw, k, _ = RECIPES[gait]
    lines = [f"What the searches met on their training distribution (K = {k} episodes per "
             "candidate, every candidate of the five runs):", "",
             "| mean speed (m/s) | candidates | episodes without a fall | candidates that "
             "never fell |", "|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['low']:.2f}-{r['high']:.2f} | {r['candidates']} "
                     f"| {r['no_fall']}/{r['episodes']} | {r['all_stood']} |")  # fmt: skip
    return [*lines, ""]


def _folded(out: Path) -> bool:
    """Whether ``out`` is a report folder of :data:`FOLDED_REPORTS`."""
    return any(Path(out).resolve() == f for f in FOLDED_REPORTS)


def _export(runs: Path, gait: str, out: Path) -> None:
    """Each run's small files (its config, answer, held-out log, summary) into ``out``; in a
    folder of :data:`FOLDED_REPORTS`, all but ``best.json`` (unindented) then folded into
    ``out/<gait>/records.tar.gz``."""
    for s in SEEDS:
        d = runs / gait / f"seed{s}"
        if not _complete(d):
            continue
        dest = out / gait / f"seed{s}"
        dest.mkdir(parents=True, exist_ok=True)
        for f in ("config.json", "best.json", "status.json", "holdout.jsonl", "summary.md"):
            if (d / f).exists():
                shutil.copyfile(d / f, dest / f)
    if (out / gait).is_dir() and _folded(out):
        from nao_walk_runs.folded import fold

        fold(out / gait)
        for best in sorted((out / gait).glob("seed*/best.json")):
            best.write_text(json.dumps(json.loads(best.read_text())) + "\n")


def _strip(card: Mapping[str, Any]) -> dict[str, Any]:
    """A card without its per-episode rows (kept in the run folders)."""
    return {c: {k: v for k, v in row.items() if k != "per_episode"} for c, row in card.items()}


def gait_section(runs: Path, gait: str) -> tuple[list[str], dict[str, Any] | None]:
    """One gait's report section and its ``gaits.json`` entry (None before any card)."""

    from nao_walk_runs.conditions import card_rows

    val = _load_cards(runs, gait, "validation", ENGINES[0])
    if not val:
        return [f"## {gait}", "", "No validation card yet.", ""], None
    chosen = choose(gait, val)
    lines = [f"## {gait}", "", f"Searched with `{json.dumps(RECIPES[gait][0])}`, K = "
             f"{RECIPES[gait][1]}, sigma0 {RECIPES[gait][2]}, {BUDGET} episodes, from the "
             f"gait shipped before (`{START}`).", "",
             f"Validation set ({ENGINES[0]}; targets reached at the point estimate, episodes "
             "without a fall, speed of the first condition): " + "; ".join(
                 f"{c} {validation_score(gait, v)[0]}, {validation_score(gait, v)[1]}, "
                 f"{validation_score(gait, v)[2]:.3f} m/s" for c, v in val.items())
             + f". Chosen: **{chosen}**.", ""]  # fmt: skip
    entry: dict[str, Any] = {"chosen": chosen, "claims": {}, "frontier": frontier(runs, gait)}
    found, kw = candidates(runs, gait)[chosen]
    entry["normalized"], entry["env_kwargs"] = shipped_form(found), kw
    entry["params"] = physical(found)
    for engine in ENGINES:
        claims = _load_cards(runs, gait, "claim", engine)
        if not claims:
            continue
        lines += [f"Claim sets (3 x 20 episodes), {engine}:", "",
                  *spread_lines(gait, claims, engine, chosen), ""]  # fmt: skip
        if chosen in claims:
            lines += [f"The chosen gait's claim-set card, {engine}:", "",
                      *card_rows(claims[chosen]), ""]  # fmt: skip
            entry["claims"][engine] = _strip(claims[chosen])
    return lines + frontier_lines(gait, entry["frontier"]), entry


def cmd_report(args: argparse.Namespace) -> None:
    """Write the report, ``gaits.json`` and the runs' small files into ``--out``."""
    from nao_walk_runs.atomic import atomic_write_json, atomic_write_text

    runs, out = Path(args.runs), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# The shipped gaits re-searched on NaoWalk-v1 (issue 20, item 5)", "",
             "Five CMA-ES runs per gait on PyBullet from the gait shipped before, each "
             "answer (and the start) carded on the validation set, which chooses, and on "
             "the three claim sets, which carry the claims (targets: "
             "`nao_walk_runs.conditions.TARGETS`; `rough-ext` is judged as `rough`).", "",
             "```bash", *(f"python experiments/gait_search.py {c} --runs runs/gaits-v1"
                         for c in ("search", "cards", "report")), "```", ""]  # fmt: skip
    shipped: dict[str, Any] = {}
    for gait in args.gaits:
        sec, entry = gait_section(runs, gait)
        lines += sec
        if entry is not None:
            shipped[gait] = entry
        _export(runs, gait, out)
    atomic_write_text(out / "README.md", "\n".join(lines))
    if _folded(out):
        atomic_write_text(out / "gaits.json", json.dumps(shipped, allow_nan=False) + "\n")
    else:
        atomic_write_json(out / "gaits.json", shipped)
    print(f"wrote {out / 'README.md'} and {out / 'gaits.json'}")


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, fn in (("search", cmd_search), ("cards", cmd_cards), ("report", cmd_report)):
        p = sub.add_parser(name)
        p.set_defaults(fn=fn)
        p.add_argument("--runs", default="runs/gaits-v1", help="the runs' root folder")
        p.add_argument("--gaits", type=lambda s: s.split(","), default=list(RECIPES))
    sub.choices["search"].add_argument("--parallel", type=int, default=2, help="runs at once")
    sub.choices["cards"].add_argument("--workers", type=int, default=2, help="workers per card")
    sub.choices["report"].add_argument("--out", default=str(OUT), help="the report folder")
    args = ap.parse_args(argv)
    args.fn(args)


if __name__ == "__main__":
    main()
