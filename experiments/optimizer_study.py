"""Issue 20's optimizer study at 20 seeds: searched on MuJoCo, chosen on the ``validation``
set, judged on the claim set ``claim1`` on ODE (SimSpark's physics, the reference) and MuJoCo.

The searches are ordinary comparisons (``nao-walk compare``, ``NaoWalk-v1``,
``--engine mujoco``, 20 held-out episodes every 200 training episodes); this
script judges their answers and reports them. Each comparison folder is one of
:data:`FOLDERS` under ``--runs`` (commands in :data:`COMMANDS`). What is
committed per run is one line of ``runs.jsonl`` (the run folders need not stay);
every step below skips what its file already holds, so each resumes.

- ``judge``: each complete run's ``best.json`` (the run's answer: the
  recommendation, or the start it kept) walks the run's final held-out seeds
  on each engine (``nao-walk evaluate``, in-process), into
  ``<run>/judged-<engine>.json``. On MuJoCo this repeats the run's own final
  evaluation (a check, for the optimizers); for SAC and PPO it walks the
  policy's first held-out action as a fixed gait.
- ``collect``: the runs of the folders present under ``--runs`` into
  ``runs.jsonl`` (one record per run: answer, recommendation, its final held-out
  figures, the judgements on the held-out seeds; the ODE one of the runs judged
  by ``experiments/three_engines.py answers`` from ``answers.json``); the records
  of folders that are gone are kept.
- ``validate``: the keep-start rule of ``cma (from default)`` decided again on
  the ``validation`` set (20 episodes, MuJoCo, the search engine) instead of the
  run's final held-out seeds, the seeds it is judged on: the start and each
  run's recommendation walk it (``validation.jsonl``, per episode), and
  :func:`nao_walk_runs.driver.keeps_recommendation` decides on that evidence,
  checked by :func:`nao_walk_runs.selection.check_choosable` first.
- ``claim``: every run's answer (for ``cma (from default)`` the one the rule kept
  on the validation set) walks ``named_seeds("claim1", 20)`` on ODE and on MuJoCo
  with its entry's env variant kwargs (``claim1.jsonl.gz``, one line per run and
  engine, per episode: reset seed, distance, fall). No choice touched ``claim1``.
- ``report``: ``README.md``, ``table.csv``, ``pairs.csv``, ``cuts.csv`` and
  figures in ``--out`` from the committed files alone: per entry the median [IQR]
  over runs on ``claim1``, the runs that hold (>= 19/20 without a fall and >= 3 m
  in 10 s) and how that count moves with the cuts, and per family of comparisons
  (:data:`FAMILIES`) a test, Holm-corrected within (family, judge), with the
  verdict of :func:`nao_walk_runs.stats.verdict` ("differs", "equivalent within
  ±0.3 m", "not resolved").

    python experiments/optimizer_study.py judge --runs /work/runs --workers 1
    python experiments/optimizer_study.py collect --runs /work/runs
    python experiments/optimizer_study.py validate
    python experiments/optimizer_study.py claim
    python experiments/optimizer_study.py report
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import gzip
import io
import json
import math
from collections.abc import Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_runs.compare import collect_runs, read_comparison
from nao_walk_runs.conditions import wilson_interval
from nao_walk_runs.stats import (
    EQUIVALENCE_MARGIN_M,
    TOST_LEVEL,
    bootstrap_median_diff_ci,
    bootstrap_paired_median_ci,
    holm,
    mann_whitney,
    min_two_sided_p,
    quartiles,
    verdict,
    wilcoxon_paired,
)

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "optimizer-study"
#: The ODE judgements of the runs' held-out seeds (``experiments/three_engines.py answers``).
ODE_ANSWERS = ROOT / "docs" / "results" / "engines-ode" / "answers.json"
ENV_ID = "nao_walk_env:NaoWalk-v1"
#: The engines ``judge`` walks by default on the runs' held-out seeds.
ENGINES = ("mujoco", "pybullet")
#: The engines of the held-out judgements a record may carry.
HELD_OUT = ("mujoco", "pybullet", "ode")
NAMES = {"mujoco": "MuJoCo", "pybullet": "PyBullet", "ode": "ODE"}
#: The claim set, its episodes, and its engines (ODE judges; MuJoCo is the search engine).
CLAIM_SET, CLAIM_EPISODES = "claim1", 20
CLAIM_ENGINES = ("ode", "mujoco")
#: The judges of the claims: keys of a study row (``"claim1 ode"``, ``"claim1 mujoco"``).
CLAIM_JUDGES = tuple(f"{CLAIM_SET} {e}" for e in CLAIM_ENGINES)
#: The keep-start rule's evidence: the validation set, its episodes, its engine.
VALIDATION_SET, VALIDATION_EPISODES, VALIDATION_ENGINE = "validation", 20, "mujoco"
#: The entry whose runs started from a given gait and could keep it.
KEEP_ENTRY = "cma (from default)"
RUNS_FILE, VALIDATION_FILE, CLAIM_FILE = "runs.jsonl", "validation.jsonl", "claim1.jsonl.gz"
#: A run "holds": at least this success rate and mean distance (m) on its judging seeds.
HOLDS = (0.95, 3.0)
#: Other (success, distance) cuts the report counts the runs that hold at.
OTHER_CUTS = ((0.85, 2.5), (1.0, 3.0), (0.95, 4.0))
#: The sweeps of the threshold figures.
SUCCESS_SWEEP = tuple(round(0.80 + 0.01 * k, 2) for k in range(21))
DISTANCE_SWEEP = tuple(round(2.0 + 0.1 * k, 1) for k in range(31))

_VARIANTS = (
    '\'{"full": {}, "no-stride": {"stride_update": false}, "no-touch": '
    '{"touch_feedback": false}, "no-both": {"stride_update": false, "touch_feedback": false}}\''
)
#: The study's env variants (variant name -> env kwargs, no engine).
VARIANTS: dict[str, dict[str, Any]] = json.loads(_VARIANTS.strip("'"))
_COMMON = (
    "--seeds 20 --budget 600 --holdout 20 --holdout-every 200 --env-id NaoWalk-v1 --engine mujoco"
)
#: The comparisons (folder name -> command; the folder is ``--out``).
COMMANDS: dict[str, str] = {
    "study20": "nao-walk compare --optimizers paper-es@full,paper-es@no-stride,"
    "paper-es@no-touch,paper-es@no-both,cma@full,random@full,sac@full,ppo@full "
    f"{_COMMON} --variants {_VARIANTS}",
    "study20-uniform": "nao-walk compare --optimizers cma "
    f'--options \'{{"cma": {{"start": "uniform"}}}}\' {_COMMON}',
    "study20-ngopt": f"nao-walk compare --optimizers ngopt {_COMMON}",
    "study20-ngopt-uniform": "nao-walk compare --optimizers ngopt "
    f'--options \'{{"ngopt": {{"start": "uniform"}}}}\' {_COMMON}',
    "study20-k4": "nao-walk compare --optimizers paper-es,cma "
    f'--options \'{{"cma": {{"start": "uniform"}}}}\' --seeds-per-candidate 4 {_COMMON}',
}
FOLDERS = tuple(COMMANDS)

#: Study entries: label -> (comparison folder, entry in it).
ENTRIES: dict[str, tuple[str, str]] = {
    "paper-es": ("study20", "paper-es@full"),
    "cma (random start)": ("study20-uniform", "cma@full"),
    "cma (from default)": ("study20", "cma@full"),
    "random": ("study20", "random@full"),
    "sac": ("study20", "sac@full"),
    "ppo": ("study20", "ppo@full"),
    "ngopt": ("study20-ngopt", "ngopt@full"),
    "ngopt (random start)": ("study20-ngopt-uniform", "ngopt@full"),
    "paper-es K=4": ("study20-k4", "paper-es@full"),
    "cma (random start) K=4": ("study20-k4", "cma@full"),
    "paper-es no stride update": ("study20", "paper-es@no-stride"),
    "paper-es no touch feedback": ("study20", "paper-es@no-touch"),
    "paper-es neither": ("study20", "paper-es@no-both"),
}

_OPTIMIZERS = (
    "paper-es",
    "cma (random start)",
    "cma (from default)",
    "random",
    "sac",
    "ppo",
    "ngopt",
    "ngopt (random start)",
)
#: Families of comparisons, each Holm-corrected on its own (per judge): name -> pairs.
FAMILIES: dict[str, list[tuple[str, str]]] = {
    "optimizers": [(a, b) for i, a in enumerate(_OPTIMIZERS) for b in _OPTIMIZERS[i + 1 :]],
    "ngopt's start: centre against random": [("ngopt", "ngopt (random start)")],
    "the same random starts, paired by seed": [
        ("ngopt (random start)", "cma (random start)"),
        ("ngopt (random start)", "paper-es"),
        ("cma (random start)", "paper-es"),
    ],
    "K = 1 against K = 4 (equal episodes)": [
        ("paper-es K=4", "paper-es"),
        ("cma (random start) K=4", "cma (random start)"),
    ],
    "the paper's mechanisms": [
        ("paper-es", "paper-es no stride update"),
        ("paper-es", "paper-es no touch feedback"),
        ("paper-es", "paper-es neither"),
    ],
}
#: The families whose pairs are paired by seed (the same random start at each seed).
PAIRED = frozenset({"the same random starts, paired by seed"})


def variant_kwargs(label: str) -> dict[str, Any]:
    """The env kwargs (no engine) a study entry searched and is judged with."""
    return dict(VARIANTS.get(ENTRIES[label][1].split("@")[1], {}))


def judge_name(judge: str) -> str:
    """``"claim1 ode"`` -> ``"ODE, claim1"``; ``"mujoco"`` -> ``"MuJoCo, held-out seeds"``."""
    name, _, engine = judge.rpartition(" ")
    return f"{NAMES[engine]}, {name or 'held-out seeds'}"


# -- judging the run folders -------------------------------------------------------------


def _judged_path(run_dir: Path, engine: str) -> Path:
    return run_dir / f"judged-{engine}.json"


def _judge_jobs(runs_root: Path, engines: Sequence[str]) -> list[tuple[str, str, int, int]]:
    """``(run folder, engine, episodes, held-out seed)`` of every judgement not yet made."""
    jobs = []
    for name in FOLDERS:
        folder = runs_root / name
        if not (folder / "compare.json").exists():
            continue
        for r in read_comparison(folder)["runs"]:
            d = folder / r["dir"]
            if not (d / "best.json").exists() or not _complete(d):
                continue
            n, hs = int(r["config"]["holdout"]), int(r["config"]["holdout_seed"])
            jobs += [(str(d), e, n, hs) for e in engines if not _judged_path(d, e).exists()]
    return jobs


def _complete(d: Path) -> bool:
    try:
        return bool(json.loads((d / "status.json").read_text())["complete"])
    except (OSError, ValueError, KeyError):
        return False


def _judge_one(job: tuple[str, str, int, int]) -> str:
    from nao_walk_runs.cli import main

    d, engine, n, hs = job
    argv = ["evaluate", str(Path(d) / "best.json"), "--engine", engine, "--episodes", str(n)]
    argv += ["--seed", str(hs), "--backend", "serial", "--json", str(_judged_path(Path(d), engine))]
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return f"{d} {engine}: {'ok' if rc == 0 else f'exit {rc}'}"


def cmd_judge(args: argparse.Namespace) -> None:
    """Judge every complete run not judged yet, ``--workers`` at a time."""
    jobs = _judge_jobs(Path(args.runs), args.engines)
    print(f"{len(jobs)} judgements to make")
    with Pool(args.workers) as pool:
        for k, line in enumerate(pool.imap_unordered(_judge_one, jobs), 1):
            print(f"[{k}/{len(jobs)}] {line}", flush=True)


def _final(run: dict[str, Any]) -> dict[str, Any] | None:
    hs = [h for h in run["holdout"] if h.get("at_episodes") is not None]
    return max(hs, key=lambda h: float(h["at_episodes"])) if hs else None


def study_runs(runs_root: Path) -> dict[str, list[dict[str, Any]]]:
    """Per study entry of the folders present, its complete runs: seed, answer, the
    recommendation's final held-out evaluation (``own``) and the judgements."""
    out: dict[str, list[dict[str, Any]]] = {}
    cache: dict[str, list[dict[str, Any]]] = {}
    for label, (name, entry) in ENTRIES.items():
        folder = runs_root / name
        if not (folder / "compare.json").exists():
            continue
        if name not in cache:
            cache[name] = collect_runs(folder, read_comparison(folder))
        rows = []
        for r in cache[name]:
            if r["entry"] != entry or not r["complete"]:
                continue
            d = folder / "runs" / entry / f"seed{r['seed']}"
            row = {"seed": r["seed"], "own": _final(r)}
            best = json.loads((d / "best.json").read_text())
            row["answer"], row["kept_start"] = best["normalized"], bool(best.get("kept_start"))
            for e in HELD_OUT:
                p = _judged_path(d, e)
                row[e] = json.loads(p.read_text()) if p.exists() else None
            rows.append(row)
        out[label] = rows
    return out


# -- the committed files -------------------------------------------------------------------

_SUMMARY_KEYS = (
    "episodes",
    "success_rate",
    "falls",
    "distance_mean_m",
    "distance_std_m",
    "speed_mean_mps",
    "abs_drift_mean_m",
)


def read_lines(path: Path) -> list[dict[str, Any]]:
    """The JSON lines of a plain or gzipped file (none when it is missing; a torn last
    line of a plain file, a kill mid-write, is left out)."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    text = (gzip.decompress(raw) if path.suffix == ".gz" else raw).decode("utf-8")
    lines = text.split("\n")
    out = []
    for k, line in enumerate(lines):
        try:
            out.append(json.loads(line)) if line.strip() else None
        except json.JSONDecodeError:
            if k < len(lines) - 1:
                raise
    return out


def write_lines(path: Path, lines: Sequence[dict[str, Any]]) -> None:
    """JSON lines, gzipped (reproducibly: no time stamp) when ``path`` ends in ``.gz``."""
    from nao_walk_runs.atomic import atomic_write_bytes

    data = "".join(json.dumps(x) + "\n" for x in lines).encode("utf-8")
    atomic_write_bytes(path, gzip.compress(data, mtime=0) if path.suffix == ".gz" else data)


def _record(label: str, r: dict[str, Any]) -> dict[str, Any]:
    """One ``runs.jsonl`` line of a run of :func:`study_runs` (no per-episode rows)."""
    line: dict[str, Any] = {"entry": label, "seed": r["seed"], "answer": r["answer"]}
    line["kept_start"] = r["kept_start"]
    if r.get("own"):
        line["recommendation"] = r["own"].get("normalized")
        line["recommendation_final"] = {k: r["own"].get(k) for k in _SUMMARY_KEYS}
    for e in HELD_OUT:
        if r.get(e):
            line[f"judged_{e}"] = {k: r[e].get(k) for k in _SUMMARY_KEYS}
    return line


def _ode_held_out(records: list[dict[str, Any]]) -> None:
    """Add the ODE judgement of the held-out seeds from ``answers.json`` where missing."""
    if not ODE_ANSWERS.exists():
        return
    ans = json.loads(ODE_ANSWERS.read_text(encoding="utf-8"))["entries"]
    got = {(lab, a["seed"]): a["judged_ode"] for lab, e in ans.items() for a in e["runs"]}
    for r in records:
        j = got.get((r["entry"], r["seed"]))
        if "judged_ode" not in r and j is not None:
            r["judged_ode"] = {k: j[k] for k in _SUMMARY_KEYS}


def cmd_collect(args: argparse.Namespace) -> None:
    """Merge the runs of the folders present into ``runs.jsonl`` (folders win)."""
    out = Path(args.out)
    records = {(r["entry"], r["seed"]): r for r in read_lines(out / RUNS_FILE)}
    for label, rows in study_runs(Path(args.runs)).items():
        for r in rows:
            records[(label, r["seed"])] = _record(label, r)
    order = list(ENTRIES)
    lines = sorted(records.values(), key=lambda r: (order.index(r["entry"]), r["seed"]))
    _ode_held_out(lines)
    write_lines(out / RUNS_FILE, lines)
    print(f"{out / RUNS_FILE}: {len(lines)} runs")


# -- walking on the named sets -------------------------------------------------------------


def walk(x: Sequence[float], kwargs: dict[str, Any], engine: str, name: str, n: int) -> list:
    """One gait on the first ``n`` episodes of the named set ``name``: per episode the
    reset seed, distance, fall and mean speed."""
    from nao_walk_runs.evaluation import evaluate_action, named_seeds

    res = evaluate_action(
        x,
        {**kwargs, "engine": engine},
        named_seeds(name, n),
        env_id=ENV_ID,
        backend_name="serial",
        workers=1,
    )
    return [
        {
            "reset_seed": int(e["reset_seed"]),
            "distance_m": float(e["forward_distance_m"]),
            "fell": bool(e["fell"]),
            "speed_mps": float(e["mean_forward_speed_mps"]),
        }
        for e in res["per_episode"]
    ]


def summary(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The figures of stored episodes, as :func:`nao_walk_runs.task.summarize` makes them."""
    fell = np.array([bool(e["fell"]) for e in episodes])
    dist = np.array([float(e["distance_m"]) for e in episodes])
    out = {"episodes": len(episodes), "falls": int(fell.sum())}
    out |= {"success_rate": float(np.mean(~fell)), "distance_mean_m": float(dist.mean())}
    if all("speed_mps" in e for e in episodes):
        out["speed_mean_mps"] = float(np.mean([float(e["speed_mps"]) for e in episodes]))
    return out


def _key(line: dict[str, Any]) -> tuple:
    return line["entry"], line["seed"], line["what"], line["engine"]


def walk_all(
    tasks: Sequence[dict[str, Any]], have: Sequence[dict[str, Any]], path: Path, name: str,
    n: int, engines: Sequence[str],
) -> int:  # fmt: skip
    """Walk each task (``entry``, ``seed``, ``what``, ``x``) on each engine, unless
    ``have`` holds it with the same ``x``; append each walk to the plain file ``path``."""
    done = {_key(h): h["x"] for h in have}
    todo = [(e, t) for e in engines for t in tasks if done.get(_key({**t, "engine": e})) != t["x"]]
    for k, (engine, t) in enumerate(todo, 1):
        kw = variant_kwargs(t["entry"])
        line = {**t, "engine": engine, "set": name, "env_id": ENV_ID, "env_kwargs": kw}
        line["episodes"] = walk(t["x"], kw, engine, name, n)
        torn = path.exists() and path.stat().st_size and not path.read_bytes().endswith(b"\n")
        with path.open("a", encoding="utf-8") as f:
            f.write("\n" * bool(torn) + json.dumps(line) + "\n")
        s = summary(line["episodes"])
        print(
            f"[{k}/{len(todo)}] {t['entry']} seed {t['seed']} {t['what']} on {engine}: "
            f"{s['success_rate']:.2f}, {s['distance_mean_m']:.2f} m",
            flush=True,
        )
    return len(todo)


def start_vector(records: Sequence[dict[str, Any]]) -> list[float]:
    """The start of :data:`KEEP_ENTRY`: the answer of each of its runs that kept it (all equal)."""
    kept = [r["answer"] for r in records if r["entry"] == KEEP_ENTRY and r["kept_start"]]
    if not kept or any(k != kept[0] for k in kept):
        raise SystemExit(f"{KEEP_ENTRY}: the runs that kept their start do not agree on it")
    return kept[0]


def validation_tasks(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The start (once) and each run's recommendation of :data:`KEEP_ENTRY`."""
    tasks = [{"entry": KEEP_ENTRY, "seed": None, "what": "start", "x": start_vector(records)}]
    for r in records:
        if r["entry"] == KEEP_ENTRY:
            tasks.append({"entry": KEEP_ENTRY, "seed": r["seed"], "what": "recommendation"})
            tasks[-1]["x"] = r["recommendation"]
    return tasks


def cmd_validate(args: argparse.Namespace) -> None:
    """Walk the keep-start rule's evidence on the validation set (resumes)."""
    out = Path(args.out)
    path = out / VALIDATION_FILE
    tasks = validation_tasks(read_lines(out / RUNS_FILE))
    n = walk_all(tasks, read_lines(path), path, VALIDATION_SET, VALIDATION_EPISODES,
                 (VALIDATION_ENGINE,))  # fmt: skip
    kept = sum(not d["keeps"] for d in keep_start_decisions(read_lines(path)).values())
    print(f"{n} walked; {kept} runs keep their start on the validation set")


def keep_start_decisions(lines: Sequence[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Per run of :data:`KEEP_ENTRY`: the keep-start rule on the validation evidence.

    :return: seed -> ``keeps`` (the recommendation kept), ``answer``, and the two
        walks' figures (``recommendation``, ``start``).
    :raises SelectionError: the evidence is from a claim set.
    """
    from nao_walk_runs.driver import keeps_recommendation
    from nao_walk_runs.selection import check_choosable

    by = {(v["what"], v["seed"]): v for v in lines if v["entry"] == KEEP_ENTRY}
    start = by[("start", None)]
    out = {}
    for (what, seed), v in sorted(by.items(), key=lambda kv: str(kv[0])):
        if what != "recommendation":
            continue
        seeds = [e["reset_seed"] for e in v["episodes"] + start["episodes"]]
        check_choosable([v["set"], start["set"]], seeds, f"{KEEP_ENTRY} seed {seed}: keep-start")
        if [e["reset_seed"] for e in v["episodes"]] != [e["reset_seed"] for e in start["episodes"]]:
            raise SystemExit(f"{KEEP_ENTRY} seed {seed}: not walked on the start's seeds")
        rec, st = summary(v["episodes"]), summary(start["episodes"])
        keeps = keeps_recommendation(rec, st)
        out[seed] = {"keeps": keeps, "answer": v["x"] if keeps else start["x"]}
        out[seed] |= {"recommendation": rec, "start": st}
    return dict(sorted(out.items()))


def claim_tasks(
    records: Sequence[dict[str, Any]], decisions: dict[int, dict[str, Any]]
) -> list[dict[str, Any]]:
    """Every run's answer to walk on the claim set: the run's own, except for
    :data:`KEEP_ENTRY`, whose answer is the one the rule kept on the validation set."""
    tasks = []
    for r in records:
        t = {"entry": r["entry"], "seed": r["seed"], "what": "answer", "x": r["answer"]}
        t["answer_of"] = "start" if r["kept_start"] else "recommendation"
        if r["entry"] == KEEP_ENTRY:
            d = decisions[r["seed"]]
            t["x"] = d["answer"]
            t["answer_of"] = ("recommendation" if d["keeps"] else "start") + ", on validation"
        tasks.append(t)
    return tasks


def claim_lines(out: Path) -> list[dict[str, Any]]:
    """The claim walks: the packed file, then the plain one being appended to (later wins)."""
    lines = read_lines(out / CLAIM_FILE) + read_lines(out / CLAIM_FILE.removesuffix(".gz"))
    return list({_key(x): x for x in lines}.values())


def cmd_claim(args: argparse.Namespace) -> None:
    """Walk every answer on the claim set on each claim engine (resumes), then pack."""
    out = Path(args.out)
    records = read_lines(out / RUNS_FILE)
    decisions = keep_start_decisions(read_lines(out / VALIDATION_FILE))
    tasks = claim_tasks(records, decisions)
    plain = out / CLAIM_FILE.removesuffix(".gz")
    n = walk_all(tasks, claim_lines(out), plain, CLAIM_SET, CLAIM_EPISODES, args.engines)
    order, engines = list(ENTRIES), list(CLAIM_ENGINES)
    for x in (lines := claim_lines(out)):
        x["episodes"] = [{k: v for k, v in e.items() if k != "speed_mps"} for e in x["episodes"]]
    lines = sorted(
        lines,
        key=lambda x: (order.index(x["entry"]), x["seed"], engines.index(x["engine"])),
    )
    write_lines(out / CLAIM_FILE, lines)
    plain.unlink(missing_ok=True)
    print(f"{n} walked; {out / CLAIM_FILE}: {len(lines)} lines")


# -- the numbers -------------------------------------------------------------------------


def load_study(out: Path) -> tuple[dict[str, list[dict[str, Any]]], dict[int, dict[str, Any]]]:
    """Per study entry its runs (seed, answer, ``own``, one judgement per held-out engine
    and per claim judge; None where not walked), and the keep-start decisions."""
    records = read_lines(out / RUNS_FILE)
    decisions = keep_start_decisions(read_lines(out / VALIDATION_FILE))
    want = {(t["entry"], t["seed"]): t for t in claim_tasks(records, decisions)}
    claims = {(c["entry"], c["seed"], c["engine"]): c for c in claim_lines(out)}
    study: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        row = {"seed": r["seed"], "answer": r["answer"], "kept_start": r["kept_start"]}
        row["own"] = r.get("recommendation_final")
        row["answer_of"] = want[(r["entry"], r["seed"])]["answer_of"]
        row |= {e: r.get(f"judged_{e}") for e in HELD_OUT}
        for e, judge in zip(CLAIM_ENGINES, CLAIM_JUDGES, strict=True):
            c = claims.get((r["entry"], r["seed"], e))
            ok = c is not None and c["x"] == want[(r["entry"], r["seed"])]["x"]
            row[judge] = summary(c["episodes"]) if ok else None
        study.setdefault(r["entry"], []).append(row)
    return {lab: study[lab] for lab in ENTRIES if lab in study}, decisions


def values(rows: Sequence[dict[str, Any]], judge: str, key: str) -> list[float]:
    """The runs' ``key`` by ``judge`` (runs not judged there are left out)."""
    return [float(r[judge][key]) for r in rows if r.get(judge)]


def holds(rec: dict[str, Any], cut: tuple[float, float] = HOLDS) -> bool:
    """Whether one evaluation holds: success rate and mean distance at least ``cut``."""
    return rec["success_rate"] >= cut[0] - 1e-9 and rec["distance_mean_m"] >= cut[1]


def count_holds(rows: Sequence[dict[str, Any]], judge: str, cut: tuple = HOLDS) -> tuple:
    """``(runs that hold, runs judged)`` by ``judge`` at ``cut``."""
    judged = [r[judge] for r in rows if r.get(judge)]
    return sum(holds(j, cut) for j in judged), len(judged)


def entry_table(
    study: dict[str, list[dict[str, Any]]], judges: Sequence[str] = ENGINES
) -> list[dict[str, Any]]:
    """One row per study entry: runs, and per judge median [IQR] and the runs that hold."""
    table = []
    for label, rows in study.items():
        row: dict[str, Any] = {"entry": label, "runs": len(rows)}
        for e in judges:
            for key, short in (("success_rate", "success"), ("distance_mean_m", "distance")):
                med, q25, q75 = quartiles(values(rows, e, key))
                row[f"{e}_{short}_median"], row[f"{e}_{short}_q25"] = med, q25
                row[f"{e}_{short}_q75"] = q75
            row[f"{e}_holds"], row[f"{e}_judged"] = count_holds(rows, e)
        table.append(row)
    return table


def _paired_values(ra: Sequence[dict], rb: Sequence[dict], judge: str) -> tuple[list, list]:
    """The two entries' distances by ``judge`` at the seeds both have, in seed order."""
    a = {r["seed"]: r[judge]["distance_mean_m"] for r in ra if r.get(judge)}
    b = {r["seed"]: r[judge]["distance_mean_m"] for r in rb if r.get(judge)}
    both = sorted(set(a) & set(b))
    return [float(a[s]) for s in both], [float(b[s]) for s in both]


def compare_pair(a: Sequence[float], b: Sequence[float], paired: bool = False) -> dict:
    """The difference of ``a`` and ``b``: the test's p, the median difference, its
    bootstrap 95 % CI and its 90 % (TOST) interval (NaNs when a side has < 2).

    Unpaired: Mann-Whitney U, ``median(a) - median(b)``; paired: Wilcoxon
    signed-rank, the median of ``a[i] - b[i]``.
    """
    res: dict[str, Any] = {"n1": len(a), "n2": len(b), "paired": paired, "p": math.nan}
    res |= {"diff": math.nan, "lo": math.nan, "hi": math.nan, "lo90": math.nan, "hi90": math.nan}
    res["min_p"] = 2.0 ** (1 - len(a)) if paired else min_two_sided_p(len(a), len(b))
    if len(a) < 2 or len(b) < 2:
        return res
    if paired:
        res["p"] = wilcoxon_paired(a, b)
        res["diff"] = float(np.median(np.subtract(a, b)))
        ci = bootstrap_paired_median_ci
    else:
        res["p"] = mann_whitney(a, b)[1]
        res["diff"] = quartiles(a)[0] - quartiles(b)[0]
        ci = bootstrap_median_diff_ci
    res["lo"], res["hi"] = ci(a, b)
    res["lo90"], res["hi90"] = ci(a, b, level=TOST_LEVEL)
    return res


def family_pairs(
    study: dict[str, list[dict[str, Any]]], judges: Sequence[str] = ENGINES
) -> list[dict[str, Any]]:
    """Every family's pairs on each judge's distance, Holm within (family, judge), with
    the verdict of each (:func:`nao_walk_runs.stats.verdict`)."""
    out = []
    for fam, pairs in FAMILIES.items():
        paired = fam in PAIRED
        for e in judges:
            rows = []
            for a, b in pairs:
                if a not in study or b not in study:
                    continue
                if paired:
                    va, vb = _paired_values(study[a], study[b], e)
                else:
                    va = values(study[a], e, "distance_mean_m")
                    vb = values(study[b], e, "distance_mean_m")
                res = compare_pair(va, vb, paired)
                rows.append({"family": fam, "engine": e, "a": a, "b": b, **res})
            tested = [r for r in rows if math.isfinite(r["p"])]
            adj, rej = holm([r["p"] for r in tested])
            for r in rows:
                r["p_holm"], r["significant"] = math.nan, False
            for r, p, s in zip(tested, adj, rej, strict=True):
                r["p_holm"], r["significant"] = p, s
            for r in rows:
                r["verdict"] = verdict(r["p_holm"], r["lo90"], r["hi90"])
                r["verdict"] = r["verdict"] if math.isfinite(r["p"]) else "not tested"
            out += rows
    return out


# -- the report --------------------------------------------------------------------------


def _miqr(row: dict[str, Any], prefix: str, fmt: str) -> str:
    med = row[f"{prefix}_median"]
    if not math.isfinite(med):
        return "-"
    return f"{med:{fmt}} [{row[f'{prefix}_q25']:{fmt}}, {row[f'{prefix}_q75']:{fmt}}]"


def _frac(k: int, n: int) -> str:
    return f"{k}/{n}" + ("" if n == 0 else " [{:.2f}, {:.2f}]".format(*wilson_interval(k, n)))


def table_md(table: Sequence[dict[str, Any]], judges: Sequence[str] = ENGINES) -> list[str]:
    """The entries' table: per judge median [IQR] of success and distance, runs that hold."""
    head = ["entry", "runs"]
    for j in judges:
        n = NAMES[j.rpartition(" ")[2]]
        head += [f"{n} success", f"{n} distance (m)", f"runs that hold on {n}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table:
        cells = [r["entry"], str(r["runs"])]
        for e in judges:
            cells += [_miqr(r, f"{e}_success", ".2f"), _miqr(r, f"{e}_distance", ".2f")]
            cells.append(_frac(r[f"{e}_holds"], r[f"{e}_judged"]))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def cuts_md(study: dict[str, list[dict[str, Any]]], judges: Sequence[str]) -> list[str]:
    """Runs that hold per entry at the study's cut and at :data:`OTHER_CUTS`, per judge."""
    cuts = (HOLDS, *OTHER_CUTS)
    head = ["entry"] + [
        f"{NAMES[j.rpartition(' ')[2]]} {s:.2f} / {d:g} m" for j in judges for s, d in cuts
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for lab, rows in study.items():
        cells = [lab] + ["{}/{}".format(*count_holds(rows, j, c)) for j in judges for c in cuts]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def cut_rows(study: dict[str, list[dict[str, Any]]], judges: Sequence[str]) -> list[dict]:
    """``cuts.csv``: the runs that hold per (entry, judge) at the study's and the other cuts."""
    out = []
    for lab, rows in study.items():
        for j in judges:
            for s, d in (HOLDS, *OTHER_CUTS):
                k, n = count_holds(rows, j, (s, d))
                out.append({"entry": lab, "judge": j, "success_cut": s, "distance_cut_m": d})
                out[-1] |= {"holds": k, "judged": n}
    return out


def pairs_md(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One family's comparisons on one judge as a table, with each verdict."""
    if not rows:
        return []
    what = "median of paired differences" if rows[0]["paired"] else "difference of medians"
    lines = [
        f"| a - b | n | {what} (m) [95 % CI] | 90 % CI (TOST) | p | Holm p | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not math.isfinite(r["p"]):
            lines.append(f"| {r['a']} - {r['b']} | {r['n1']}, {r['n2']} | - | - | - | - | "
                         "not tested |")  # fmt: skip
            continue
        lines.append(
            f"| {r['a']} - {r['b']} | {r['n1']}"
            + ("" if r["paired"] else f" vs {r['n2']}")
            + f" | {r['diff']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] | [{r['lo90']:+.2f}, "
            f"{r['hi90']:+.2f}] | {r['p']:.4f} | {r['p_holm']:.4f} | {r['verdict']} |"
        )
    return lines


def order_line(study: dict[str, list[dict[str, Any]]], pairs: Sequence[dict], judge: str) -> str:
    """The optimizers in order of median distance by ``judge``, each neighbour's verdict."""
    med = {
        a: quartiles(values(study[a], judge, "distance_mean_m"))[0]
        for a in _OPTIMIZERS
        if a in study
    }
    order = sorted((a for a in med if math.isfinite(med[a])), key=lambda a: -med[a])
    got = {
        (p["a"], p["b"]): p for p in pairs if (p["family"], p["engine"]) == ("optimizers", judge)
    }
    got |= {(b, a): p for (a, b), p in list(got.items())}
    sign = {"differs": ">", "not resolved": "?", "not tested": "?"}
    parts = [f"{order[0]} {med[order[0]]:.2f} m"] if order else []
    for a, b in zip(order, order[1:], strict=False):
        v = got[(a, b)]["verdict"] if (a, b) in got else "not tested"
        parts.append(f"{sign.get(v, '≈')} {b} {med[b]:.2f} m")
    return f"- {judge_name(judge)}: " + " ".join(parts)


def verdict_counts(pairs: Sequence[dict], family: str, judge: str) -> str:
    """How many of a family's comparisons on ``judge`` carry each verdict."""
    vs = [p["verdict"] for p in pairs if p["family"] == family and p["engine"] == judge]
    counts = {v: vs.count(v) for v in dict.fromkeys(vs)}
    return ", ".join(f"{n} {v}" for v, n in counts.items()) or "none tested"


def own_check(study: dict[str, list[dict[str, Any]]]) -> list[str]:
    """Per entry: how often the MuJoCo judgement of the held-out seeds repeats the run's
    own final evaluation of its recommendation (the summary figures, all equal)."""
    lines = []
    for label, rows in study.items():
        pairs = [(r["own"], r["mujoco"]) for r in rows if r.get("mujoco") and r.get("own")]
        same = sum(all(o.get(k) == j.get(k) for k in _SUMMARY_KEYS) for o, j in pairs)
        kept = sum(bool(r.get("kept_start")) for r in rows)
        lines.append(
            f"- {label}: {same}/{len(pairs)} runs with the same figures"
            + (
                f"; {kept} of {len(rows)} runs kept their start by their held-out seeds"
                * bool(kept)
            )
        )
    return lines


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def distance_figure(study: dict[str, list[dict[str, Any]]], out: Path) -> str:
    """Each run's mean distance on ``claim1`` by each claim judge, one column per entry."""
    plt = _plt()
    labels = list(study)
    fig, ax = plt.subplots(figsize=(11, 4.2))
    rng = np.random.default_rng(0)
    for k, (j, colour) in enumerate(zip(CLAIM_JUDGES, ("tab:red", "tab:blue"), strict=True)):
        for i, lab in enumerate(labels):
            v = values(study[lab], j, "distance_mean_m")
            c = i + (k - 0.5) * 0.3
            x = c + rng.uniform(-0.06, 0.06, len(v))
            ax.scatter(x, v, s=8, color=colour, alpha=0.7, label=judge_name(j) if i == 0 else None)
            if v:
                ax.hlines(np.median(v), c - 0.12, c + 0.12, color="k")
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("mean distance in 10 s (m)")
    ax.axhline(HOLDS[1], color="grey", lw=0.8, ls="--")
    ax.legend(fontsize=8)
    ax.set_title(
        f"Each run's answer on {CLAIM_SET} ({CLAIM_EPISODES} episodes), searched on MuJoCo"
    )
    fig.tight_layout()
    fig.savefig(out / "distance.png", dpi=80)
    plt.close(fig)
    return "distance.png"


def _line_style(plt: Any, label: str) -> dict[str, Any]:
    """An optimizer's colour, solid; a K = 4 entry its optimizer's colour, dashed; the
    mechanisms' ablations dash-dotted (a count at a cut holds up to it: steps)."""
    cmap = plt.get_cmap("tab10")
    style: dict[str, Any] = {"lw": 1.1, "drawstyle": "steps-pre", "ls": "-"}
    if label in _OPTIMIZERS:
        return style | {"color": cmap(_OPTIMIZERS.index(label))}
    if label.endswith(" K=4"):
        return style | {"color": cmap(_OPTIMIZERS.index(label[:-4])), "ls": "--"}
    ablations = [e for e in ENTRIES if e.startswith("paper-es n")]
    return style | {"color": ("tab:olive", "tab:cyan", "k")[ablations.index(label) % 3], "ls": "-."}


def sweep_figure(
    study: dict[str, list[dict[str, Any]]], judges: Sequence[str], out: Path, name: str
) -> str:
    """Runs that hold per entry as the success cut and the distance cut are swept."""
    plt = _plt()
    fig, axes = plt.subplots(len(judges), 2, figsize=(9, 1.7 * len(judges) + 0.9), squeeze=False)
    for i, j in enumerate(judges):
        for lab, rows in study.items():
            style = _line_style(plt, lab)
            ys = [count_holds(rows, j, (s, HOLDS[1]))[0] for s in SUCCESS_SWEEP]
            axes[i, 0].plot(SUCCESS_SWEEP, ys, label=lab if i == 0 else None, **style)
            ys = [count_holds(rows, j, (HOLDS[0], d))[0] for d in DISTANCE_SWEEP]
            axes[i, 1].plot(DISTANCE_SWEEP, ys, **style)
        for ax, x in ((axes[i, 0], HOLDS[0]), (axes[i, 1], HOLDS[1])):
            ax.axvline(x, color="grey", lw=0.8, ls=":")
            ax.set_ylim(-0.5, 20.5)
        axes[i, 0].set_ylabel(f"runs that hold\n{judge_name(j)}", fontsize=8)
    axes[-1, 0].set_xlabel(f"success cut (distance cut {HOLDS[1]:g} m)")
    axes[-1, 1].set_xlabel(f"distance cut, m (success cut {HOLDS[0]:.2f})")
    fig.legend(loc="center right", fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.08, right=0.78, top=0.97, bottom=0.1, hspace=0.35)
    fig.savefig(out / name, dpi=75)
    plt.close(fig)
    return name


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    if not rows:
        return
    keys = list(rows[0])
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _row(table: Sequence[dict[str, Any]], label: str) -> dict[str, Any]:
    return next(r for r in table if r["entry"] == label)


def _fig_line(r: dict[str, Any], judge: str) -> str:
    """``1.40 m, 0/20 hold`` of an entry's table row by ``judge``."""
    k, n = r[f"{judge}_holds"], r[f"{judge}_judged"]
    return f"{r[f'{judge}_distance_median']:.2f} m, {k}/{n} hold"


def _pair(pairs: Sequence[dict], family: str, judge: str, a: str, b: str) -> dict[str, Any]:
    return next(
        p for p in pairs if (p["family"], p["engine"], p["a"], p["b"]) == (family, judge, a, b)
    )


def claims_section(study: dict, table: list[dict], pairs: list[dict]) -> list[str]:
    """The headline: every entry judged on ``claim1``, the order, the threshold figure."""
    n = sum(len(r) for r in study.values())
    hold = {j: sum(r[f"{j}_holds"] for r in table) for j in CLAIM_JUDGES}
    lines = [
        f"## Judged on `{CLAIM_SET}`: ODE (the reference) and MuJoCo (the search engine)",
        "",
        f'Each run\'s answer walked the claim set `{CLAIM_SET}` (`named_seeds("{CLAIM_SET}", '
        f'{CLAIM_EPISODES})`, which no search, choice or rule saw) on ODE (`engine="ode"`, '
        "SimSpark's physics, the engine that judges) and on MuJoCo, with its entry's env "
        "variant kwargs; median [IQR] over runs; a run holds when its answer walks >= 19/20 "
        "without a fall and >= 3 m in 10 s (runs that hold, Wilson 95 % interval). "
        f"Per episode in `{CLAIM_FILE}`. Of the {n} runs, "
        f"{hold[CLAIM_JUDGES[0]]} hold on ODE and {hold[CLAIM_JUDGES[1]]} on MuJoCo.",
        "",
        *table_md(table, CLAIM_JUDGES),
        "",
        f"![each run's answer on {CLAIM_SET}](distance.png)",
        "",
        "The optimizers in order of median distance, with each neighbour pair's verdict "
        "(family `optimizers`, Mann-Whitney U, Holm over its "
        f"{len(FAMILIES['optimizers'])} pairs): `>` differs (Holm p < 0.05), `≈` equivalent "
        f"within ±{EQUIVALENCE_MARGIN_M:g} m (the 90 % bootstrap interval of the difference "
        "of medians inside the margin, TOST), `?` not resolved:",
        "",
        *[order_line(study, pairs, j) for j in CLAIM_JUDGES],
        *[
            f"- all {len(FAMILIES['optimizers'])} optimizer pairs, {judge_name(j)}: "
            f"{verdict_counts(pairs, 'optimizers', j)}"
            for j in CLAIM_JUDGES
        ],  # fmt: skip
        "",
        "How the runs that hold move with the cuts (`cuts.csv`), and at three other cut "
        "pairs (success / distance):",
        "",
        f"![runs that hold against the cuts, {CLAIM_SET}](holds-{CLAIM_SET}.png)",
        "",
        *cuts_md(study, CLAIM_JUDGES),
        "",
    ]
    return lines


def ngopt_section(table: list[dict], pairs: list[dict]) -> list[str]:
    """ngopt from the box centre against ngopt from the same random starts as the others."""
    if not {"ngopt", "ngopt (random start)"} <= {r["entry"] for r in table}:
        return []
    c, u = _row(table, "ngopt"), _row(table, "ngopt (random start)")
    fam, paired = "ngopt's start: centre against random", "the same random starts, paired by seed"
    lines = [
        "## ngopt from the box centre and from a random start",
        "",
        '`ngopt` (its default, `start: "centre"`) starts every run from the box centre; '
        '`ngopt (random start)` (`start: "uniform"`) from the same random gait as '
        "`cma (random start)` and the ES's first draw at the same seed, so the three are "
        "compared seed by seed too (Wilcoxon signed-rank on the paired differences, the "
        "paired bootstrap of their median, Holm over the three pairs).",
        "",
    ]
    for j in CLAIM_JUDGES:
        p = _pair(pairs, fam, j, "ngopt", "ngopt (random start)")
        lines.append(
            f"- {judge_name(j)}: centre {_fig_line(c, j)}, random start {_fig_line(u, j)}; "
            f"centre - random start {p['diff']:+.2f} m [{p['lo']:+.2f}, {p['hi']:+.2f}], "
            f"90 % [{p['lo90']:+.2f}, {p['hi90']:+.2f}], p = {p['p']:.4f}: **{p['verdict']}**"
        )
    lines.append("")
    for j in CLAIM_JUDGES:
        lines += [f"Paired by seed, {judge_name(j)}:", ""]
        lines += pairs_md([p for p in pairs if p["family"] == paired and p["engine"] == j])
        lines.append("")
    return lines


def keep_section(study: dict, table: list[dict], decisions: dict[int, dict]) -> list[str]:
    """The keep-start rule of :data:`KEEP_ENTRY` decided on the validation set."""
    rows = {r["seed"]: r for r in study[KEEP_ENTRY]}
    old = [s for s, r in rows.items() if r["kept_start"]]
    new = [s for s, d in decisions.items() if not d["keeps"]]
    st = next(iter(decisions.values()))["start"]
    k = _row(table, KEEP_ENTRY) | _row(entry_table(study, ("mujoco",)), KEEP_ENTRY)
    lines = [
        f"## The keep-start rule of `{KEEP_ENTRY}`, on the validation set",
        "",
        f"`{KEEP_ENTRY}` starts from the gait shipped then and keeps it when its "
        "recommendation is not at least as good (`nao_walk_runs.driver.keeps_recommendation`: "
        "more episodes without a fall, or as many and no lower mean speed). The runs decided on "
        "their "
        "final held-out seeds, the seeds they were then judged on; here the rule decides "
        f'again on `{VALIDATION_SET}` (`named_seeds("{VALIDATION_SET}", {VALIDATION_EPISODES})`'
        f", {NAMES[VALIDATION_ENGINE]}, the search engine; evidence checked by "
        f"`selection.check_choosable`; per episode in `{VALIDATION_FILE}`). "
        f"The start walks it {st['episodes'] - st['falls']}/{st['episodes']} without a fall, "
        f"{st['distance_mean_m']:.2f} m, {st['speed_mean_mps']:.3f} m/s. The rule keeps the "
        f"start in {len(new)} of {len(rows)} runs (seeds {', '.join(map(str, new)) or 'none'}); "
        f"on the held-out seeds it kept it in {len(old)} (seeds {', '.join(map(str, old))}). "
        f"Judged on `{CLAIM_SET}`: ODE {_fig_line(k, CLAIM_JUDGES[0])}, MuJoCo "
        f"{_fig_line(k, CLAIM_JUDGES[1])} (on the held-out seeds it chose on: MuJoCo "
        f"{_fig_line(k, 'mujoco')}).",
        "",
        "| seed | recommendation on validation: no fall, speed (m/s) | kept on validation | "
        "kept on the held-out seeds |",
        "|---|---|---|---|",
    ]
    for s, d in decisions.items():
        rec = d["recommendation"]
        lines.append(
            f"| {s} | {rec['episodes'] - rec['falls']}/{rec['episodes']}, "
            f"{rec['speed_mean_mps']:.3f} | {'start' if not d['keeps'] else 'recommendation'} | "
            f"{'start' if rows[s]['kept_start'] else 'recommendation'} |"
        )
    return lines + [""]


def pairs_section(pairs: list[dict]) -> list[str]:
    """Every family's table per claim judge."""
    lines = [
        "## Pairwise verdicts",
        "",
        "Per family and judge: Mann-Whitney U on the runs' mean distance (paired family: "
        "Wilcoxon signed-rank), Holm-corrected within (family, judge); the bootstrap 95 % CI "
        "of the difference; the verdict: **differs** (Holm p < 0.05), **equivalent within "
        f"±{EQUIVALENCE_MARGIN_M:g} m** (the 90 % bootstrap interval inside the margin: TOST "
        "at 0.05), or **not resolved** (neither; the 90 % interval is how large a difference "
        "the data leave possible). All rows: `pairs.csv`.",
        "",
    ]
    for fam in FAMILIES:
        for j in CLAIM_JUDGES:
            lines += [f"### {fam}: {judge_name(j)}", ""]
            lines += pairs_md([p for p in pairs if p["family"] == fam and p["engine"] == j])
            lines.append("")
    return lines


def held_out_section(study: dict, out: Path) -> list[str]:
    """The runs' own final held-out seeds on the three engines (the earlier judgement)."""
    table = entry_table(study, HELD_OUT)
    return [
        "## On the runs' own held-out seeds",
        "",
        "The earlier judgement: each run's answer (for `cma (from default)` the one its "
        "run kept by these seeds) on the run's final held-out seeds (`holdout_seeds(0, 20)`), "
        "on MuJoCo and PyBullet (`judge`) and on ODE (`experiments/three_engines.py "
        "answers`, `answers.json`; the new entry by `judge --engines ode`). The seeds are "
        "the searches' own evaluation seeds, and `cma (from default)` chose its start on "
        "them: its MuJoCo count holds by construction.",
        "",
        *table_md(table, HELD_OUT),
        "",
        f"![runs that hold against the cuts, held-out seeds]({sweep_figure(study, HELD_OUT, out, 'holds-held-out.png')})",  # noqa: E501
        "",
        *cuts_md(study, HELD_OUT),
        "",
        "The MuJoCo judgement of the held-out seeds against each run's own final held-out "
        "evaluation of its recommendation:",
        "",
        *own_check(study),
        "",
    ]


def cmd_report(args: argparse.Namespace) -> None:
    """Write the report from the committed files."""
    out = Path(args.out)
    study, decisions = load_study(out)
    table, pairs = entry_table(study, CLAIM_JUDGES), family_pairs(study, CLAIM_JUDGES)
    _write_csv(out / "table.csv", table + entry_table(study, HELD_OUT))
    _write_csv(out / "pairs.csv", pairs)
    _write_csv(out / "cuts.csv", cut_rows(study, (*CLAIM_JUDGES, *HELD_OUT)))
    distance_figure(study, out)
    sweep_figure(study, CLAIM_JUDGES, out, f"holds-{CLAIM_SET}.png")
    lines = [
        "# Optimizer study at 20 seeds (NaoWalk-v1): searched on MuJoCo, judged on ODE",
        "",
        "Generated by `python experiments/optimizer_study.py report` from the files here "
        f"(`{RUNS_FILE}`: every run's answer and its held-out judgements; `{VALIDATION_FILE}`; "
        f"`{CLAIM_FILE}`). Commands (each comparison into `--out <runs>/<name>`):",
        "",
        "```bash",
        *[f"{cmd} --out runs/{name}" for name, cmd in COMMANDS.items()],
        "python experiments/optimizer_study.py judge --runs runs --workers 1",
        "python experiments/optimizer_study.py collect --runs runs",
        "python experiments/optimizer_study.py validate",
        "python experiments/optimizer_study.py claim",
        "python experiments/optimizer_study.py report",
        "```",
        "",
        *claims_section(study, table, pairs),
        *ngopt_section(table, pairs),
        *keep_section(study, table, decisions),
        *pairs_section(pairs),
        *held_out_section(study, out),
    ]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out / 'README.md'}")


def main(argv: Sequence[str] | None = None) -> None:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    j = sub.add_parser("judge", help="walk every run's answer on its held-out seeds")
    j.add_argument("--runs", default="runs", help="folder holding the comparisons")
    j.add_argument("--engines", nargs="+", default=list(ENGINES), choices=HELD_OUT)
    j.add_argument("--workers", type=int, default=1)
    j.set_defaults(func=cmd_judge)
    c = sub.add_parser("collect", help="the runs of the folders present into runs.jsonl")
    c.add_argument("--runs", default="runs", help="folder holding the comparisons")
    c.set_defaults(func=cmd_collect)
    sub.add_parser("validate", help="the keep-start rule on the validation set").set_defaults(
        func=cmd_validate
    )
    k = sub.add_parser("claim", help="every answer on claim1 on ODE and MuJoCo")
    k.add_argument("--engines", nargs="+", default=list(CLAIM_ENGINES), choices=CLAIM_ENGINES)
    k.set_defaults(func=cmd_claim)
    r = sub.add_parser("report", help="README.md, CSVs and figures from the committed files")
    r.set_defaults(func=cmd_report)
    for s in (c, k, r, sub.choices["validate"]):
        s.add_argument("--out", default=str(OUT), help="the study's results folder")
    args = p.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
