"""Three engines side by side: PyBullet, MuJoCo and ODE (SimSpark's physics), ``NaoWalk-v1``.

Issue 27 item 6. Subcommands (results under ``--out``, default
``docs/results/engines-ode/``; resume data under ``--work``, default
``runs/three-engines/``; every part skips work already done, so each resumes):

- ``gaits``: the 312 gaits of the two-engine study (``docs/results/engines/gaits.json``,
  walked there on PyBullet and MuJoCo with default kwargs) walked on ODE at the
  same two reset seeds each; the PyBullet and MuJoCo figures are the stored ones
  (``gaits.json``: ODE's trials only, joined by gait id);
- ``answers``: the optimizer study's 240 answers (``docs/results/optimizer-study/
  runs.jsonl``, searched on MuJoCo) judged on ODE as the study judged them on the
  other engines: the run's held-out seeds (``holdout_seeds(0, 20)``), the entry's
  env variant kwargs (``stride_update``/``touch_feedback``) (``answers.json``);
- ``transfer``: CMA-ES from uniform random starts (the study's ``study20-uniform``
  command, ``--engine`` and ``--seeds`` changed) searched on each engine, each
  answer judged on the same 20 held-out seeds of all three (``transfer.json``); the
  MuJoCo row reuses the study's 20 ``cma (random start)`` answers (the same command);
- ``report``: ``README.md``, ``agreement.png`` and ``holds-transfer.png`` (the transfer
  matrix's runs that hold as the success and distance cuts are swept) here.

    python experiments/three_engines.py gaits
    python experiments/three_engines.py answers
    python experiments/three_engines.py transfer
    python experiments/three_engines.py report
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import engine_agreement as ea  # noqa: E402
import optimizer_study as study  # noqa: E402

from nao_walk_runs.conditions import wilson_interval  # noqa: E402
from nao_walk_runs.stats import quartiles  # noqa: E402

ENV_ID = ea.ENV_ID
ENGINES = ("pybullet", "mujoco", "ode")
PAIRS = (("pybullet", "mujoco"), ("pybullet", "ode"), ("mujoco", "ode"))
NAMES = {"pybullet": "PyBullet", "mujoco": "MuJoCo", "ode": "ODE"}
ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "engines-ode"
WORK = Path("runs/three-engines")  # resume data and run folders, outside git
STORED_GAITS = ROOT / "docs" / "results" / "engines" / "gaits.json"
STUDY = ROOT / "docs" / "results" / "optimizer-study"
OPERATING_M = 3.0  # the operating range: gaits walking > 3 m (mean of 2) on any engine
HOLDOUT_SEED, HOLDOUT = 0, 20  # the study's held-out seeds: holdout_seeds(0, 20)
#: The study's env variants (variant name -> env kwargs), from its command line.
VARIANTS: dict[str, dict[str, Any]] = json.loads(study._VARIANTS.strip("'"))
STUDY_CMA = "cma (random start)"  # the study's entry the MuJoCo row of the transfer reuses
SUMMARY = study._SUMMARY_KEYS


def r4(v: float) -> float:
    return ea.r4(v)


def variant_kwargs(label: str) -> dict[str, Any]:
    """The env kwargs (no engine) a study entry searched and was judged with."""
    return dict(VARIANTS.get(study.ENTRIES[label][1].split("@")[1], {}))


# -- part 1: gaits ------------------------------------------------------------------------


def exact_gaits(pool: Any, work: Path, stored: list[dict]) -> tuple[list[dict], int]:
    """The stored gaits at full precision (the stored x are rounded to 1e-6).

    The gait set is rebuilt as the two-engine study built it (its CMA path re-run on
    MuJoCo, cached in ``work``); a rebuilt gait replaces a stored one when id, source
    and seeds agree and x rounds to it, else the stored (rounded) x is walked.
    Returns the gaits and how many were rebuilt.
    """
    d = json.loads(STORED_GAITS.read_text())["design"]
    n_path = sum(g["source"].startswith("cma") for g in stored)
    gens = int(d["cma"].split(" generations")[0].rsplit(" ", 1)[1])
    built = ea.gait_set(pool, work, int(d["uniform"]), n_path, gens)
    by_id = {g["id"]: g for g in built}
    out, exact = [], 0
    for g in stored:
        b = by_id.get(g["id"])
        same = b is not None and (b["source"], b["seeds"]) == (g["source"], g["seeds"])
        same = same and float(np.abs(np.subtract(b["x"], g["x"])).max()) <= 5.1e-7
        exact += same
        x = b["x"] if same else g["x"]
        out.append({"id": g["id"], "source": g["source"], "seeds": g["seeds"], "x": x})
    return out, exact


def walk_ode(pool: Any, work: Path, gaits: list[dict]) -> list[dict]:
    """Every gait on ODE at its two seeds, in resumable chunks of ``ea.CHUNK`` gaits."""
    out = []
    for c in range(0, len(gaits), ea.CHUNK):
        path = work / "gaits" / f"chunk-{c // ea.CHUNK:03d}.json"
        part = gaits[c : c + ea.CHUNK]
        if path.exists() and [g["id"] for g in ea.read_json(path)] == [g["id"] for g in part]:
            out += ea.read_json(path)
            continue
        res = iter(ea.run_tasks(pool, [("ode", "{}", g["x"], s) for g in part for s in g["seeds"]]))
        done = [{"id": g["id"], "ode": [next(res) for _ in g["seeds"]]} for g in part]
        ea.write_json(path, done)
        out += done
        print(f"gaits {c + len(part)}/{len(gaits)}", flush=True)
    return out


def reproduce(pool: Any, stored: list[dict], gaits: list[dict], every: int) -> dict[str, Any]:
    """Every ``every``-th stored gait's first trial walked again on PyBullet and MuJoCo."""
    pick = list(range(0, len(stored), every))
    tasks = [(e, "{}", gaits[i]["x"], stored[i]["seeds"][0]) for i in pick for e in ENGINES[:2]]
    res = iter(ea.run_tasks(pool, tasks))
    same = {e: 0 for e in ENGINES[:2]}
    for i in pick:
        for e in ENGINES[:2]:
            same[e] += next(res) == stored[i][e][0]
    return {"gaits": pick, "identical": same}


def merged(stored: list[dict], ode: list[dict]) -> list[dict]:
    """The stored per-gait records with the ODE trials joined (by id)."""
    by_id = {r["id"]: r["ode"] for r in ode}
    return [dict(g, ode=by_id[g["id"]]) for g in stored if g["id"] in by_id]


def cmd_gaits(args: argparse.Namespace) -> None:
    t0 = time.time()
    src = json.loads(STORED_GAITS.read_text())
    if src["env_id"] != ENV_ID or src["env_kwargs"]:
        raise SystemExit(f"{STORED_GAITS}: made on {src['env_id']} {src['env_kwargs']}")
    stored = src["per_gait"]
    with Pool(args.workers) as pool:
        gaits, exact = exact_gaits(pool, args.work, stored)
        ode = walk_ode(pool, args.work, gaits)
        check = reproduce(pool, stored, gaits, args.check_every) if args.check_every else None
    recs = merged(stored, ode)
    res = {
        "env_id": ENV_ID,
        "env_kwargs": {},
        "stored": str(STORED_GAITS.relative_to(ROOT)),
        "design": src["design"] | {"ode": "the same gaits and reset seeds, engine='ode'"},
        "full_precision_gaits": f"{exact}/{len(stored)}",
        "reproduced_stored_trials": check,
        "stats": gait_stats(recs, args.resamples),
        "wall_s_this_session": round(time.time() - t0, 1),
        "per_gait": ode,
    }
    ea.write_json(args.out / "gaits.json", res)
    print(json.dumps(res["stats"]["operating_range"]), flush=True)


def mean_dists(recs: list[dict], engine: str) -> np.ndarray:
    return np.array([ea.mean_dist(r, engine) for r in recs])


def operating(recs: list[dict], threshold: float = OPERATING_M) -> list[dict]:
    """The gaits walking more than ``threshold`` m (mean of 2 trials) on any engine."""
    return [r for r in recs if any(ea.mean_dist(r, e) > threshold for e in ENGINES)]


def confusion(recs: list[dict], a: str, b: str) -> dict[str, Any]:
    """Per trial (same gait, same seed): fell on ``a`` x fell on ``b``, agreement, Wilson."""
    t = {"neither": 0, f"{a}_only": 0, f"{b}_only": 0, "both": 0}
    for r in recs:
        for x, y in zip(r[a], r[b], strict=True):
            t[{(0, 0): "neither", (1, 0): f"{a}_only", (0, 1): f"{b}_only"}.get(
                (int(x["fell"]), int(y["fell"])), "both"
            )] += 1  # fmt: skip
    n = sum(t.values())
    agree = t["neither"] + t["both"]
    out: dict[str, Any] = dict(t, trials=n, agree=agree)
    out["agreement"] = r4(agree / n) if n else float("nan")
    out["wilson95"] = [r4(v) for v in wilson_interval(agree, n)] if n else None
    return out


def gait_stats(recs: list[dict], resamples: int) -> dict[str, Any]:
    """Per engine pair: Spearman (bootstrap CI) over the operating range and all gaits,
    fell agreement and confusion, the distance difference; falls per engine."""
    op = operating(recs)
    never = [r for r in recs if not any(t["fell"] for e in ENGINES for t in r[e])]
    out: dict[str, Any] = {"gaits": len(recs), "operating_gaits": len(op)}
    for name, sub in (("operating_range", op), ("all", recs), ("no_fall", never)):
        out[name] = {
            f"{a}-{b}": ea.spearman_ci(mean_dists(sub, a), mean_dists(sub, b), resamples)
            for a, b in PAIRS
        } if len(sub) >= 3 else None  # fmt: skip
    out["fell"] = {f"{a}-{b}": confusion(recs, a, b) for a, b in PAIRS}
    out["fell_operating_range"] = {f"{a}-{b}": confusion(op, a, b) for a, b in PAIRS}
    out["distance_diff"] = {}
    for a, b in PAIRS:
        d = mean_dists(recs, b) - mean_dists(recs, a)
        q1, med, q3 = np.percentile(d, [25, 50, 75]) if len(d) else (np.nan,) * 3
        out["distance_diff"][f"{b}-{a}"] = {"median_m": r4(med), "iqr_m": [r4(q1), r4(q3)]}
    out["trials_fell"] = {e: sum(t["fell"] for r in recs for t in r[e]) for e in ENGINES}
    out["trials"] = 2 * len(recs)
    return out


# -- judging an answer ----------------------------------------------------------------------


def judge_one(task: tuple[list[float], str, str]) -> dict[str, Any]:
    """(answer, env kwargs as JSON without the engine, engine) -> the study's judged summary
    on ``holdout_seeds(0, 20)``, with the per-episode distance and fall."""
    from nao_walk_runs.evaluation import evaluate_action, holdout_seeds

    x, kw_json, engine = task
    kw = {**json.loads(kw_json), "engine": engine}
    res = evaluate_action(
        x, kw, holdout_seeds(HOLDOUT_SEED, HOLDOUT), env_id=ENV_ID, backend_name="serial"
    )
    out = {k: res[k] for k in SUMMARY}
    out["episode_distance_m"] = [r4(e["forward_distance_m"]) for e in res["per_episode"]]
    out["episode_fell"] = [bool(e["fell"]) for e in res["per_episode"]]
    return out


def slug(label: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in label).strip("-")


# -- part 2: the study's answers -----------------------------------------------------------


def study_rows() -> list[dict[str, Any]]:
    lines = (STUDY / "runs.jsonl").read_text(encoding="utf-8").splitlines()
    return [json.loads(x) for x in lines if x.strip()]


def cmd_answers(args: argparse.Namespace) -> None:
    """Each study answer on ODE, one resumable file per entry; a check on MuJoCo first."""
    t0 = time.time()
    rows = study_rows()
    labels = list(dict.fromkeys(r["entry"] for r in rows))
    with Pool(args.workers) as pool:
        check = protocol_check(pool, args.work, rows, labels)
        out: dict[str, Any] = {}
        for label in labels:
            path = args.work / "answers" / f"{slug(label)}.json"
            mine = [r for r in rows if r["entry"] == label]
            if not (path.exists() and len(ea.read_json(path)) == len(mine)):
                kw = json.dumps(variant_kwargs(label), sort_keys=True)
                res = list(pool.imap(judge_one, [(r["answer"], kw, "ode") for r in mine]))
                done = [
                    {"seed": r["seed"], "judged_ode": j} for r, j in zip(mine, res, strict=True)
                ]
                ea.write_json(path, done)
                print(f"answers {label}: {sum(study.holds(j) for j in res)}/{len(res)} hold on ODE")
            out[label] = {"env_kwargs": variant_kwargs(label), "runs": ea.read_json(path)}
    res = {
        "env_id": ENV_ID,
        "held_out_seeds": f"holdout_seeds({HOLDOUT_SEED}, {HOLDOUT})",
        "holds": f"success >= {study.HOLDS[0]} and distance >= {study.HOLDS[1]} m",
        "protocol_check": check,
        "entries": out,
        "wall_s_this_session": round(time.time() - t0, 1),
    }
    ea.write_json(args.out / "answers.json", res)


def protocol_check(pool: Any, work: Path, rows: list[dict], labels: list[str]) -> dict:
    """Each entry's first answer judged again on MuJoCo: equal to the stored judgement?"""
    path = work / "answers" / "protocol-check.json"
    if not path.exists():
        first = [next(r for r in rows if r["entry"] == lab) for lab in labels]
        tasks = [(r["answer"], json.dumps(variant_kwargs(r["entry"])), "mujoco") for r in first]
        res = list(pool.imap(judge_one, tasks))
        same = [
            all(j[k] == r["judged_mujoco"][k] for k in SUMMARY)
            for r, j in zip(first, res, strict=True)
        ]
        ea.write_json(path, {"entries": labels, "identical_on_mujoco": same})
    return ea.read_json(path)


def answer_table(study_rows_: list[dict], answers: dict[str, Any]) -> list[dict[str, Any]]:
    """Per study entry: ODE median [IQR] of success and distance, runs that hold on each."""
    table = []
    for label, ent in answers["entries"].items():
        ode = [r["judged_ode"] for r in ent["runs"]]
        mine = [r for r in study_rows_ if r["entry"] == label]
        row: dict[str, Any] = {"entry": label, "runs": len(ode), "env_kwargs": ent["env_kwargs"]}
        for key, short in (("success_rate", "success"), ("distance_mean_m", "distance")):
            row[f"ode_{short}"] = quartiles([float(j[key]) for j in ode])
        for e, judged in (
            ("ode", ode),
            ("mujoco", [r["judged_mujoco"] for r in mine]),
            ("pybullet", [r["judged_pybullet"] for r in mine]),
        ):
            k = sum(study.holds(j) for j in judged)
            row[f"{e}_holds"] = [k, len(judged), *[r4(v) for v in wilson_interval(k, len(judged))]]
        table.append(row)
    return table


def frac(h: Sequence[float]) -> str:
    """``k/n [lo, hi]`` of a ``[k, n, lo, hi]``."""
    return f"{h[0]}/{h[1]} [{h[2]:.2f}, {h[3]:.2f}]" if h[1] else "-"


def miqr(q: Sequence[float]) -> str:
    return f"{q[0]:.2f} [{q[1]:.2f}, {q[2]:.2f}]"


def answers_md(table: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| entry | runs | ODE success | ODE distance (m) | runs that hold on ODE | "
        "hold on MuJoCo | hold on PyBullet |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in table:
        cells = [r["entry"], str(r["runs"]), miqr(r["ode_success"]), miqr(r["ode_distance"])]
        cells += [frac(r[f"{e}_holds"]) for e in ("ode", "mujoco", "pybullet")]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


# -- part 3: transfer ------------------------------------------------------------------------


def search_argv(engine: str, seeds: int, folder: Path, workers: int) -> list[str]:
    """The study's ``study20-uniform`` command with ``--engine``, ``--seeds``, ``--out``."""
    argv = shlex.split(study.COMMANDS["study20-uniform"])[1:]
    argv[argv.index("--engine") + 1] = engine
    argv[argv.index("--seeds") + 1] = str(seeds)
    return argv + ["--workers", str(workers), "--no-progress", "--out", str(folder)]


def search(engine: str, seeds: int, folder: Path, workers: int) -> list[dict[str, Any]]:
    """Run (or resume, or just read) the search on ``engine``; its complete runs' answers."""
    from nao_walk_runs.cli import main
    from nao_walk_runs.compare import collect_runs, read_comparison

    if not (folder / "compare.json").exists():
        rc = main(search_argv(engine, seeds, folder, workers))
    elif not all(r["complete"] for r in collect_runs(folder, read_comparison(folder))):
        rc = main(["compare", "--resume", str(folder), "--workers", str(workers), "--no-progress"])
    else:
        rc = 0
    if rc != 0:
        raise SystemExit(f"search on {engine}: exit {rc}")
    cfg = read_comparison(folder)
    out = []
    for r in collect_runs(folder, cfg):
        d = folder / "runs" / r["entry"] / f"seed{r['seed']}"
        best = ea.read_json(d / "best.json")
        out.append({
            "search_engine": engine, "run_seed": r["seed"], "run_folder": str(d),
            "answer": best["normalized"], "kept_start": bool(best.get("kept_start")),
            "run_final": study._final(r),
        })  # fmt: skip
    return out


def study_answers(out: Path) -> list[dict[str, Any]]:
    """The study's ``cma (random start)`` answers (searched on MuJoCo), with their stored
    MuJoCo and PyBullet judgements and, once ``answers`` ran, the ODE one."""
    ode = {}
    if (out / "answers.json").exists():
        runs = ea.read_json(out / "answers.json")["entries"][STUDY_CMA]["runs"]
        ode = {r["seed"]: r["judged_ode"] for r in runs}
    rows = [r for r in study_rows() if r["entry"] == STUDY_CMA]
    return [
        {"search_engine": "mujoco", "run_seed": r["seed"], "answer": r["answer"],
         "kept_start": r["kept_start"], "source": f"optimizer study, {STUDY_CMA}",
         "judged": {k: v for k, v in (("mujoco", r["judged_mujoco"]),
                    ("pybullet", r["judged_pybullet"]), ("ode", ode.get(r["seed"]))) if v}}
        for r in rows
    ]  # fmt: skip


def judge_all(pool: Any, work: Path, answers: list[dict]) -> list[dict[str, Any]]:
    """Every answer on every engine it lacks, one resumable file per answer."""
    done = []
    for a in answers:
        path = work / "transfer" / f"{a['search_engine']}-seed{a['run_seed']}.json"
        if path.exists():
            done.append(ea.read_json(path))
            continue
        judged = dict(a.get("judged") or {})
        todo = [e for e in ENGINES if e not in judged]
        res = pool.imap(judge_one, [(a["answer"], "{}", e) for e in todo])
        judged |= dict(zip(todo, res, strict=True))
        rec = {k: v for k, v in a.items() if k != "judged"} | {"judged": judged}
        final = a.get("run_final")
        if final:
            own = judged[a["search_engine"]]
            rec["own_equals_run_final"] = all(own[k] == final.get(k) for k in SUMMARY)
            rec["run_final"] = {k: final.get(k) for k in SUMMARY}
        ea.write_json(path, rec)
        print(f"transfer {path.stem}: " + ", ".join(
            f"{e} {judged[e]['success_rate']:.2f} {judged[e]['distance_mean_m']:.2f} m"
            for e in ENGINES), flush=True)  # fmt: skip
        done.append(rec)
    return done


def cmd_transfer(args: argparse.Namespace) -> None:
    t0 = time.time()
    answers: list[dict] = []
    for e in args.engines:
        if e == "mujoco" and args.mujoco_from_study:
            answers += study_answers(args.out)
        else:
            answers += search(e, args.seeds, args.work / f"search-{e}", args.workers)
    with Pool(args.workers) as pool:
        runs = judge_all(pool, args.work, answers)
    old = args.out / "transfer.json"
    keep = [r for r in (ea.read_json(old)["runs"] if old.exists() else []) if not any(
        (r["search_engine"], r["run_seed"]) == (x["search_engine"], x["run_seed"]) for x in runs
    )]  # fmt: skip
    runs = sorted(keep + runs, key=lambda r: (ENGINES.index(r["search_engine"]), r["run_seed"]))
    res = {
        "env_id": ENV_ID,
        "command": study.COMMANDS["study20-uniform"] + " (--engine and --seeds per row)",
        "held_out_seeds": f"holdout_seeds({HOLDOUT_SEED}, {HOLDOUT}) on every engine",
        "matrix": transfer_matrix(runs),
        "runs": runs,
        "wall_s_this_session": round(time.time() - t0, 1),
    }
    ea.write_json(old, res)


def transfer_matrix(runs: list[dict]) -> dict[str, dict[str, Any]]:
    """Search engine x judge engine: runs that hold (Wilson), median distance and success."""
    out: dict[str, dict[str, Any]] = {}
    for s in ENGINES:
        rs = [r for r in runs if r["search_engine"] == s]
        if not rs:
            continue
        out[s] = {}
        for j in ENGINES:
            judged = [r["judged"][j] for r in rs if j in r["judged"]]
            k = sum(study.holds(x) for x in judged)
            out[s][j] = {
                "runs": len(judged),
                "holds": [k, len(judged), *[r4(v) for v in wilson_interval(k, len(judged))]]
                if judged else [0, 0, 0.0, 0.0],
                "distance_median_m": r4(np.median([x["distance_mean_m"] for x in judged]))
                if judged else None,
                "success_median": r4(np.median([x["success_rate"] for x in judged]))
                if judged else None,
            }  # fmt: skip
    return out


def matrix_md(m: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "| searched on \\ judged on | " + " | ".join(NAMES[j] for j in ENGINES) + " |",
        "|---|" + "---|" * len(ENGINES),
    ]
    for s, row in m.items():
        cells = []
        for j in ENGINES:
            c = row[j]
            d = "-" if c["distance_median_m"] is None else f"{c['distance_median_m']:.2f} m"
            cells.append(f"{frac(c['holds'])}; {d}")
        lines.append(f"| **{NAMES[s]}** ({row[s]['runs']} runs) | " + " | ".join(cells) + " |")
    return lines


def runs_md(runs: list[dict]) -> list[str]:
    """Per search: its answer's no-fall count and mean distance on each judging engine."""
    lines = [
        "Per run (no fall of 20, mean distance; * holds):",
        "",
        "| searched on | run seed | " + " | ".join(NAMES[j] for j in ENGINES) + " |",
        "|---|---|" + "---|" * len(ENGINES),
    ]
    for r in runs:
        cells = []
        for j in ENGINES:
            x = r["judged"].get(j)
            ok = "" if x is None else round(x["success_rate"] * x["episodes"])
            cells.append("-" if x is None else f"{ok}, {x['distance_mean_m']:.2f} m"
                         + (" *" if study.holds(x) else ""))  # fmt: skip
        lines.append(
            f"| {NAMES[r['search_engine']]} | {r['run_seed']} | " + " | ".join(cells) + " |"
        )
    return lines + [""]


# -- part 4: report ----------------------------------------------------------------------


def figure(recs: list[dict], path: Path) -> None:
    """Per engine pair, the per-gait mean distance, coloured by where the gait fell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = ("tab:green", "tab:blue", "tab:orange", "tab:red")
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8), dpi=80)
    for ax, (a, b) in zip(axes, PAIRS, strict=True):
        fa = [any(t["fell"] for t in r[a]) for r in recs]
        fb = [any(t["fell"] for t in r[b]) for r in recs]
        x, y = mean_dists(recs, a), mean_dists(recs, b)
        kinds = ("no fall", f"fell on {NAMES[a]} only", f"fell on {NAMES[b]} only", "both fell")
        for k, (kind, col) in enumerate(zip(kinds, colours, strict=True)):
            m = np.array([2 * q + p == k for p, q in zip(fa, fb, strict=True)])
            if m.any():
                ax.scatter(x[m], y[m], s=9, c=col, alpha=0.7, edgecolors="none",
                           label=f"{kind} ({int(m.sum())})")  # fmt: skip
        lo, hi = min(x.min(), y.min()), max(x.max(), y.max())
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.7)
        ax.axvline(OPERATING_M, color="grey", lw=0.5, ls=":")
        ax.axhline(OPERATING_M, color="grey", lw=0.5, ls=":")
        ax.set_xlabel(f"{NAMES[a]} distance (m)")
        ax.set_ylabel(f"{NAMES[b]} distance (m)")
        ax.legend(fontsize=6, loc="upper left")
        ax.grid(alpha=0.3)
    fig.suptitle(f"NaoWalk-v1: {len(recs)} gaits, mean of 2 trials at the same seeds", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _rho(s: dict | None) -> str:
    if not s:
        return "n/a"
    ci = s.get("spearman_ci95")
    return f"{s['spearman_rho']:.3f}" + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")


def gaits_md(g: dict) -> list[str]:
    """Spearman per pair (operating range, all, no fall), fell agreement, confusion tables."""
    s = g["stats"]
    lines = [
        "| engine pair | Spearman rho, operating range [95 % CI] | Spearman rho, all gaits "
        "[95 % CI] | Spearman rho, never fell [95 % CI] | Pearson r, all |",
        "|---|---|---|---|---|",
    ]
    for a, b in PAIRS:
        k = f"{a}-{b}"
        cells = [_rho((s[n] or {}).get(k)) for n in ("operating_range", "all", "no_fall")]
        lines.append(f"| {NAMES[a]} - {NAMES[b]} | " + " | ".join(cells)
                     + f" | {s['all'][k]['pearson_r']:.3f} |")  # fmt: skip
    n_op = s["operating_range"][f"{PAIRS[0][0]}-{PAIRS[0][1]}"]["n"] if s["operating_range"] else 0
    n_nf = s["no_fall"][f"{PAIRS[0][0]}-{PAIRS[0][1]}"]["n"] if s["no_fall"] else 0
    lines += [
        "",
        f"Gaits: operating range {n_op} of {s['gaits']} (> {OPERATING_M:g} m on at least one "
        f"engine), never fell on any engine {n_nf}. CI: BCa bootstrap, paired, 2000 resamples, "
        "seeded (numpy default_rng(0)).",
        "",
        "Falls per trial (same gait, same reset seed), agreement with its Wilson 95 % interval:",
        "",
        "| engine pair | trials | fell on neither | first only | second only | both | "
        "agreement [Wilson 95 %] | agreement, operating range |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for a, b in PAIRS:
        c, o = s["fell"][f"{a}-{b}"], s["fell_operating_range"][f"{a}-{b}"]
        lines.append(
            f"| {NAMES[a]} - {NAMES[b]} | {c['trials']} | {c['neither']} | {c[f'{a}_only']} "
            f"({NAMES[a]}) | {c[f'{b}_only']} ({NAMES[b]}) | {c['both']} | "
            f"{c['agreement']:.1%} [{c['wilson95'][0]:.1%}, {c['wilson95'][1]:.1%}] | "
            f"{o['agreement']:.1%} [{o['wilson95'][0]:.1%}, {o['wilson95'][1]:.1%}] (n = "
            f"{o['trials']}) |"
        )
    lines += ["", *confusion_md(s), "", "![three engines](agreement.png)", ""]
    return lines


def confusion_md(s: dict) -> list[str]:
    lines = ["The confusion tables (trials):", ""]
    for a, b in PAIRS:
        c = s["fell"][f"{a}-{b}"]
        lines += [
            f"| | {NAMES[b]} no fall | {NAMES[b]} fell |",
            "|---|---|---|",
            f"| **{NAMES[a]} no fall** | {c['neither']} | {c[f'{b}_only']} |",
            f"| **{NAMES[a]} fell** | {c[f'{a}_only']} | {c['both']} |",
            "",
        ]
    d = s["distance_diff"]
    tf = s["trials_fell"]
    lines.append(
        "Trials that fell, of " + str(s["trials"]) + ": "
        + ", ".join(f"{NAMES[e]} {tf[e]}" for e in ENGINES)
        + ". Per-gait distance difference, median [IQR]: "
        + "; ".join(f"{NAMES[k.split('-')[0]]} - {NAMES[k.split('-')[1]]} {v['median_m']:+.3f} m "
                    f"[{v['iqr_m'][0]:+.3f}, {v['iqr_m'][1]:+.3f}]" for k, v in d.items())
        + "."
    )  # fmt: skip
    return lines


COMMANDS = """\
# one worker each, on 2 cores shared with other jobs (wall times measured here)
python experiments/three_engines.py --workers 1 gaits       # the 312 gaits on ODE: 3 min
python experiments/three_engines.py --workers 1 answers     # the 240 answers on ODE: 13 min
# the searches: the study's study20-uniform command with --engine ode|pybullet and
# --seeds 10 (run folders runs/three-engines/search-<engine>), each answer judged on all three;
# the MuJoCo row: the study's 20 answers and judgements (no walking but ODE's, from answers)
python experiments/three_engines.py --workers 1 transfer --engines ode mujoco   # 25 min
python experiments/three_engines.py --workers 1 transfer --engines pybullet     # 60 min
python experiments/three_engines.py report
# the PyBullet searches ran as this plain command, then transfer read the finished folder:
nao-walk compare --optimizers cma --options '{"cma": {"start": "uniform"}}' --seeds 10 \\
  --budget 600 --holdout 20 --holdout-every 200 --env-id NaoWalk-v1 --engine pybullet \\
  --workers 1 --no-progress --out runs/three-engines/search-pybullet
# resumes: rerun the same command (chunks and judgements under runs/three-engines/)
"""


def headline(g: dict | None, a: list[dict] | None, t: dict | None) -> list[str]:
    """The summary at the top: every number names its engines."""
    out = ["## Headline", ""]
    if g:
        s = g["stats"]
        for a_, b in PAIRS:
            k = f"{a_}-{b}"
            op, al, c = s["operating_range"][k], s["all"][k], s["fell"][k]
            out.append(
                f"- {NAMES[a_]} vs {NAMES[b]}: Spearman rho of distance {_rho(op)} over the "
                f"operating range ({op['n']} gaits), {_rho(al)} over all {al['n']}; falls agree "
                f"on {c['agreement']:.1%} [{c['wilson95'][0]:.1%}, {c['wilson95'][1]:.1%}] of "
                f"{c['trials']} trials ({NAMES[a_]} only {c[f'{a_}_only']}, {NAMES[b]} only "
                f"{c[f'{b}_only']})."
            )
    if g:
        tf = g["stats"]["trials_fell"]
        out.append(
            f"- Falls: of the {g['stats']['trials']} trials, PyBullet fell in {tf['pybullet']}, "
            f"MuJoCo in {tf['mujoco']}, ODE in {tf['ode']}."
        )
    if a:
        hold = [r for r in a if r["ode_holds"][0]]
        out.append(
            f"- The optimizer study's {sum(r['runs'] for r in a)} answers (searched on MuJoCo) "
            f"judged on ODE: {sum(r['ode_holds'][0] for r in a)} hold on ODE, against "
            f"{sum(r['mujoco_holds'][0] for r in a)} on MuJoCo and "
            f"{sum(r['pybullet_holds'][0] for r in a)} on PyBullet; entries with a run that holds "
            f"on ODE: {', '.join(r['entry'] for r in hold) or 'none'}."
        )
    for s, row in ((t or {}).get("matrix") or {}).items():
        cells = "; ".join(f"on {NAMES[j]} {frac(row[j]['holds'])}" for j in ENGINES)
        out.append(f"- CMA-ES (random start) searched on {NAMES[s]}: runs that hold {cells}.")
    return out + [""]


LIMITS = [
    "## Limits",
    "",
    "- ODE here is `nao_walk_env/sim/ode_sim.py`, ODE as rcssserver3d configures it (one "
    "20 ms `dWorldStep` per cycle, infinite mu with slip, commands one cycle late); the robot "
    "model is nao-walk's, not SimSpark's RSG files.",
    "- Gaits part: the PyBullet and MuJoCo trials are the stored ones of the two-engine study "
    "(a sample of them re-walked now: `reproduced_stored_trials` in `gaits.json`). The 108 "
    "CMA-path gaits were searched on MuJoCo and are correlated; the operating range (> 3 m on "
    "any engine) is 49 gaits, most of them from that path.",
    "- Another engineer committed env changes (opt-in engine settings, a foot model option, "
    "defaults unchanged bit for bit) while this ran; the protocol checks above ran alongside.",
    "- Transfer: the MuJoCo row is the study's 20 searches, the other rows 10 each; one search "
    "protocol (CMA-ES from a uniform random start, K = 1, 600 episodes).",
    "",
]


def load(path: Path) -> Any:
    return ea.read_json(path) if path.exists() else None


def gaits_section(g: dict) -> list[str]:
    rep = g.get("reproduced_stored_trials")
    rep_txt = (
        f" Re-walked stored trials identical: PyBullet {rep['identical']['pybullet']}/"
        f"{len(rep['gaits'])}, MuJoCo {rep['identical']['mujoco']}/{len(rep['gaits'])}."
        if rep else ""
    )  # fmt: skip
    return [
        "## 1. The 312 gaits on three engines (`gaits.json`)",
        "",
        f"The gaits of [the two-engine study](../engines/README.md) ({g['design']['uniform']} "
        "uniform draws, the 4 shipped gaits, candidates of a CMA-ES path searched on MuJoCo) "
        "walked on ODE at the same two reset seeds each (`NaoWalk-v1`, default kwargs); the "
        "PyBullet and MuJoCo figures are the stored ones. A gait's distance: the mean of its 2 "
        f"trials. Walked at full precision: {g['full_precision_gaits']} gaits (the set rebuilt "
        "as that study built it, its CMA path re-run on MuJoCo; a gait not rebuilt would walk "
        f"at the stored x, rounded to 1e-6).{rep_txt}",
        "",
        *gaits_md(g),
    ]


def cmd_report(args: argparse.Namespace) -> None:
    from nao_walk_runs.atomic import atomic_write_text

    g, ans, t = (load(args.out / n) for n in ("gaits.json", "answers.json", "transfer.json"))
    table = answer_table(study_rows(), ans) if ans else None
    lines = [
        "# PyBullet, MuJoCo and ODE on the Nao (`NaoWalk-v1`, default env kwargs)",
        "",
        "Asked (issue 27, item 6): do the three engines rank gaits alike and fall on the same "
        "trials; do the optimizer study's answers, searched on MuJoCo, hold on ODE; and how "
        "does a gait searched on one engine fare on the others (the 3 x 3 transfer matrix).",
        "",
        "Commands (from the repository root; every part resumes, skipping finished work):",
        "",
        "```bash",
        COMMANDS.rstrip(),
        "```",
        "",
    ]
    missing = [n for n, v in (("gaits", g), ("answers", ans), ("transfer", t)) if not v]
    if missing:
        lines += [f"**Missing (not run yet): {', '.join(missing)}.**", ""]
    lines += headline(g, table, t)
    if g:
        lines += gaits_section(g)
        figure(merged(ea.read_json(STORED_GAITS)["per_gait"], g["per_gait"]),
               args.out / "agreement.png")  # fmt: skip
    if table:
        lines += answers_section(ans, table)
    if t:
        lines += transfer_section(t)
        cuts_figure(t["runs"], args.out / CUTS_FIGURE)
    lines += LIMITS
    atomic_write_text(args.out / "README.md", "\n".join(lines).rstrip() + "\n")
    print(f"wrote {args.out / 'README.md'}")


def check_txt(ans: dict) -> str:
    same = ans["protocol_check"]["identical_on_mujoco"]
    return f"{sum(same)}/{len(same)}"


def answers_section(ans: dict, table: list[dict]) -> list[str]:
    return [
        "## 2. The optimizer study's answers on ODE (`answers.json`)",
        "",
        "The 240 answers of [the optimizer study](../optimizer-study/README.md) (12 entries x 20 "
        "seeds, searched on MuJoCo) walked on ODE as the study judged them on MuJoCo and "
        "PyBullet: the runs' held-out seeds `holdout_seeds(0, 20)`, 20 episodes, the entry's env "
        "variant kwargs (`stride_update` / `touch_feedback` off for the ablations). A run holds "
        f"when its answer walks >= 19/20 without a fall and >= 3 m. Protocol check: "
        f"{check_txt(ans)} entries' first answer, re-judged on MuJoCo the same way, repeat the "
        "stored MuJoCo judgement exactly. Median [IQR] over runs; runs that hold with Wilson "
        "95 % intervals (MuJoCo and PyBullet: the study's stored judgements).",
        "",
        *answers_md(table),
        "",
    ]


#: (success, distance) cut pairs of the threshold sensitivity; the study's rule is (0.95, 3).
CUTS = ((0.90, 2.0), (0.95, 2.0), (0.95, 3.0), (1.00, 3.0), (0.95, 4.0), (1.00, 4.0))


def cuts_md(runs: list[dict]) -> list[str]:
    """Runs that hold under other cut-offs than the rule's: the matrix's sensitivity."""
    head = "| searched on -> judged on | " + " | ".join(
        f">= {a:.2f}, >= {d:g} m" + (" (the rule)" if (a, d) == study.HOLDS else "")
        for a, d in CUTS) + " |"  # fmt: skip
    lines = ["Threshold sensitivity: runs that hold as the success and distance cut-offs move "
             "(the same judgements).", "", head, "|---" * (len(CUTS) + 1) + "|"]  # fmt: skip
    for s in ENGINES:
        for j in ENGINES:
            judged = [r["judged"][j] for r in runs if r["search_engine"] == s and j in r["judged"]]
            if judged:
                cells = [f"{sum(study.holds(x, c) for x in judged)}/{len(judged)}" for c in CUTS]
                lines.append(f"| {NAMES[s]} -> {NAMES[j]} | " + " | ".join(cells) + " |")
    return [*lines, ""]


#: The transfer matrix's threshold figure.
CUTS_FIGURE = "holds-transfer.png"


def cuts_figure(runs: list[dict], path: Path) -> None:
    """The share of runs that hold per search -> judge engine pair as the success cut and
    the distance cut are swept (the other at the rule's): one row per judging engine, the
    search engine by colour.

    :param runs: ``transfer.json``'s runs, each with its ``judged`` summaries.
    :param path: the PNG to write.
    """
    plt = study._plt()
    fig, axes = plt.subplots(len(ENGINES), 2, figsize=(9, 1.7 * len(ENGINES) + 0.9),
                             squeeze=False)  # fmt: skip
    sweeps = (
        [(a, study.HOLDS[1]) for a in study.SUCCESS_SWEEP],
        [(study.HOLDS[0], d) for d in study.DISTANCE_SWEEP],
    )
    for i, j in enumerate(ENGINES):
        for k, s in enumerate(ENGINES):
            judged = [r["judged"][j] for r in runs if r["search_engine"] == s and j in r["judged"]]
            if not judged:
                continue
            style = {"color": plt.get_cmap("tab10")(k), "lw": 1.1, "drawstyle": "steps-pre"}
            label = f"searched on {NAMES[s]} ({len(judged)} runs)" if i == 0 else None
            for ax, xs, cuts in zip(axes[i], (study.SUCCESS_SWEEP, study.DISTANCE_SWEEP), sweeps,
                                    strict=True):  # fmt: skip
                share = [np.mean([study.holds(x, c) for x in judged]) for c in cuts]
                ax.plot(xs, np.asarray(share) + 0.01 * (k - 1), label=label, **style)
                label = None
        for ax, x in zip(axes[i], study.HOLDS, strict=True):
            ax.axvline(x, color="grey", lw=0.8, ls=":")
            ax.set_ylim(-0.05, 1.05)
        axes[i, 0].set_ylabel(f"share that holds\njudged on {NAMES[j]}", fontsize=8)
    axes[-1, 0].set_xlabel(f"success cut (distance cut {study.HOLDS[1]:g} m)")
    axes[-1, 1].set_xlabel(f"distance cut, m (success cut {study.HOLDS[0]:.2f})")
    fig.legend(loc="center right", fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.09, right=0.78, top=0.97, bottom=0.1, hspace=0.35)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def transfer_section(t: dict) -> list[str]:
    m = t["matrix"]
    lines = [
        "## 3. Transfer: searched on one engine, judged on each (`transfer.json`)",
        "",
        f"CMA-ES from a uniform random start, 600 episodes, K = 1 (`{t['command']}`); each "
        "run's answer (`best.json`) judged on the same 20 held-out seeds "
        f"({t['held_out_seeds']}). Cell: runs that hold (>= 19/20 without a fall and >= 3 m) "
        "with the Wilson 95 % interval; median over runs of the answer's mean distance.",
        "",
        *matrix_md(m),
        "",
        *cuts_md(t["runs"]),
        "The share of runs that hold as each cut is swept, the other at the rule's "
        "(each line shifted by at most 0.01 so that equal shares stay apart):",
        "",
        f"![runs that hold against the success and distance cuts, per search and judge engine]"
        f"({CUTS_FIGURE})",
        "",
    ]
    lines += runs_md(t["runs"])
    own = [r["own_equals_run_final"] for r in t["runs"] if "own_equals_run_final" in r]
    if own:
        lines += [
            f"The judgement on the search engine repeats the run's own final held-out evaluation "
            f"in {sum(own)}/{len(own)} runs of the new searches.",
            "",
        ]
    absent = [e for e in ENGINES if e not in m]
    if absent:
        lines += [f"**Not finished: searched on {', '.join(NAMES[e] for e in absent)}.**", ""]
    return lines


# -- command line -------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help=f"result folder ({OUT})")
    ap.add_argument("--work", type=Path, default=WORK, help=f"resume data ({WORK})")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (1)")
    sub = ap.add_subparsers(dest="command", required=True)
    gp = sub.add_parser("gaits", help="the 312 stored gaits on ODE")
    gp.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
    gp.add_argument("--check-every", type=int, default=26, help="re-walk every k-th stored gait")
    sub.add_parser("answers", help="the optimizer study's answers judged on ODE")
    tp = sub.add_parser("transfer", help="CMA-ES on each engine, judged on all three")
    tp.add_argument("--engines", nargs="+", default=["ode", "mujoco", "pybullet"], choices=ENGINES)
    tp.add_argument("--seeds", type=int, default=10, help="searches per engine (10)")
    tp.add_argument("--no-mujoco-from-study", dest="mujoco_from_study", action="store_false",
                    help="search on MuJoCo too instead of reusing the study's answers")  # fmt: skip
    sub.add_parser("report", help="README.md, agreement.png and holds-transfer.png")
    return ap


def main(argv: Sequence[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if args.workers < 1:
        raise SystemExit("--workers must be >= 1")
    commands: dict[str, Callable[[argparse.Namespace], None]] = {
        "gaits": cmd_gaits,
        "answers": cmd_answers,
        "transfer": cmd_transfer,
        "report": cmd_report,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    commands[args.command](args)


if __name__ == "__main__":
    main()
