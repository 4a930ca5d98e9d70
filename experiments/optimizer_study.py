"""Issue 20's optimizer study at 20 seeds: searched on MuJoCo, judged on both engines.

The searches are ordinary comparisons (``nao-walk compare``, ``NaoWalk-v1``,
``--engine mujoco``, 20 held-out episodes every 200 training episodes); this
script judges their answers and reports them. Each comparison folder is one of
:data:`FOLDERS` under ``--runs`` (commands in :data:`COMMANDS`).

- ``judge``: each complete run's ``best.json`` (the run's answer: the
  recommendation, or the start it kept) walks the run's final held-out seeds
  on each engine (``nao-walk evaluate``, in-process), into
  ``<run>/judged-<engine>.json``; a file that exists is skipped, so it resumes.
  On MuJoCo this repeats the run's own final evaluation (a check, bit for bit,
  for the optimizers); for SAC and PPO it walks the policy's first held-out
  action as a fixed gait (their one-step policies hardly depend on the reset
  observation; the report gives both figures).
- ``report``: ``README.md``, ``table.csv``, ``pairs.csv`` and figures in
  ``--out``: per study entry the median [IQR] of the final held-out figures on
  both engines, the runs that hold (>= 19/20 without a fall and >= 3 m in 10 s),
  and per family of comparisons (:data:`FAMILIES`) the two-sided Mann-Whitney
  test on the runs' mean distance, Holm-corrected within the family, with the
  bootstrap 95 % CI of the median difference (``nao_walk_runs.stats``).

    python experiments/optimizer_study.py judge --runs /work/runs --workers 2
    python experiments/optimizer_study.py report --runs /work/runs
"""

from __future__ import annotations

import argparse
import contextlib
import csv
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
    bootstrap_median_diff_ci,
    holm,
    mann_whitney,
    min_two_sided_p,
    quartiles,
)

ENGINES = ("mujoco", "pybullet")
OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "optimizer-study"
#: A run "holds": at least this success rate and mean distance (m) on held-out seeds.
HOLDS = (0.95, 3.0)

_VARIANTS = (
    '\'{"full": {}, "no-stride": {"stride_update": false}, "no-touch": '
    '{"touch_feedback": false}, "no-both": {"stride_update": false, "touch_feedback": false}}\''
)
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
    "paper-es K=4": ("study20-k4", "paper-es@full"),
    "cma (random start) K=4": ("study20-k4", "cma@full"),
    "paper-es no stride update": ("study20", "paper-es@no-stride"),
    "paper-es no touch feedback": ("study20", "paper-es@no-touch"),
    "paper-es neither": ("study20", "paper-es@no-both"),
}

_OPTIMIZERS = ("paper-es", "cma (random start)", "cma (from default)", "random", "sac", "ppo")
#: Families of comparisons, each Holm-corrected on its own: name -> pairs.
FAMILIES: dict[str, list[tuple[str, str]]] = {
    "optimizers": [
        (a, b)
        for i, a in enumerate((*_OPTIMIZERS, "ngopt"))
        for b in (*_OPTIMIZERS, "ngopt")[i + 1 :]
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


# -- judging ----------------------------------------------------------------------------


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


# -- the numbers -------------------------------------------------------------------------


def _final(run: dict[str, Any]) -> dict[str, Any] | None:
    hs = [h for h in run["holdout"] if h.get("at_episodes") is not None]
    return max(hs, key=lambda h: float(h["at_episodes"])) if hs else None


def study_runs(runs_root: Path) -> dict[str, list[dict[str, Any]]]:
    """Per study entry, its complete runs: seed, final figures on each engine, curve."""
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
            row = {"seed": r["seed"], "own": _final(r), "curve": r["holdout"]}
            best = json.loads((d / "best.json").read_text())
            row["answer"], row["kept_start"] = best["normalized"], bool(best.get("kept_start"))
            for e in ENGINES:
                p = _judged_path(d, e)
                row[e] = json.loads(p.read_text()) if p.exists() else None
            rows.append(row)
        out[label] = rows
    return out


def values(rows: Sequence[dict[str, Any]], engine: str, key: str) -> list[float]:
    """The runs' judged ``key`` on ``engine`` (runs not judged there are left out)."""
    return [float(r[engine][key]) for r in rows if r.get(engine)]


def holds(rec: dict[str, Any]) -> bool:
    """Whether one evaluation holds: :data:`HOLDS`."""
    return rec["success_rate"] >= HOLDS[0] and rec["distance_mean_m"] >= HOLDS[1]


def entry_table(study: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per study entry: runs, and per engine median [IQR] and the runs that hold."""
    table = []
    for label, rows in study.items():
        row: dict[str, Any] = {"entry": label, "runs": len(rows)}
        for e in ENGINES:
            for key, short in (("success_rate", "success"), ("distance_mean_m", "distance")):
                med, q25, q75 = quartiles(values(rows, e, key))
                row[f"{e}_{short}_median"], row[f"{e}_{short}_q25"] = med, q25
                row[f"{e}_{short}_q75"] = q75
            judged = [r[e] for r in rows if r.get(e)]
            row[f"{e}_judged"] = len(judged)
            row[f"{e}_holds"] = sum(holds(j) for j in judged)
        table.append(row)
    return table


def compare_pair(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """U test and bootstrap CI of ``median(a) - median(b)`` (NaNs when a side has < 2)."""
    res = {"n1": len(a), "n2": len(b), "p": math.nan, "diff": math.nan}
    res.update(lo=math.nan, hi=math.nan, min_p=min_two_sided_p(len(a), len(b)))
    if len(a) >= 2 and len(b) >= 2:
        res["p"] = mann_whitney(a, b)[1]
        res["diff"] = quartiles(a)[0] - quartiles(b)[0]
        res["lo"], res["hi"] = bootstrap_median_diff_ci(a, b)
    return res


def family_pairs(study: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Every family's pairs on each engine's distance, Holm within (family, engine)."""
    out = []
    for fam, pairs in FAMILIES.items():
        for e in ENGINES:
            rows = []
            for a, b in pairs:
                if a not in study or b not in study:
                    continue
                va = values(study[a], e, "distance_mean_m")
                vb = values(study[b], e, "distance_mean_m")
                rows.append({"family": fam, "engine": e, "a": a, "b": b, **compare_pair(va, vb)})
            tested = [r for r in rows if math.isfinite(r["p"])]
            adj, rej = holm([r["p"] for r in tested])
            for r, p, s in zip(tested, adj, rej, strict=True):
                r["p_holm"], r["significant"] = p, s
            out += rows
    return out


# -- the report --------------------------------------------------------------------------


def _miqr(row: dict[str, Any], prefix: str, fmt: str) -> str:
    med = row[f"{prefix}_median"]
    if not math.isfinite(med):
        return "-"
    return f"{med:{fmt}} [{row[f'{prefix}_q25']:{fmt}}, {row[f'{prefix}_q75']:{fmt}}]"


def table_md(table: Sequence[dict[str, Any]]) -> list[str]:
    """The entries' table: both engines' median [IQR], and the runs that hold."""
    lines = [
        "| entry | runs | MuJoCo success | MuJoCo distance (m) | runs that hold | PyBullet "
        "success | PyBullet distance (m) | runs that hold |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        cells = [r["entry"], str(r["runs"])]
        for e in ENGINES:
            cells += [_miqr(r, f"{e}_success", ".2f"), _miqr(r, f"{e}_distance", ".2f")]
            k, n = r[f"{e}_holds"], r[f"{e}_judged"]
            ci = "" if n == 0 else " [{:.2f}, {:.2f}]".format(*wilson_interval(k, n))
            cells.append(f"{k}/{n}{ci}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def pair_line(r: dict[str, Any]) -> str:
    """One comparison in words: the difference, its CI, p, Holm, and what the CI rules out."""
    if not math.isfinite(r["p"]):
        return f"- {r['a']} vs {r['b']}: not tested (runs: {r['n1']}, {r['n2']})"
    head = (
        f"- {r['a']} - {r['b']}: {r['diff']:+.2f} m [{r['lo']:+.2f}, {r['hi']:+.2f}] "
        f"(n = {r['n1']} vs {r['n2']}, p = {r['p']:.4f}, Holm {r['p_holm']:.4f})"
    )
    if r["significant"]:
        return head + ": **significant**"
    return (
        head + f": not significant; the CI rules out {r['a']} ahead by more than "
        f"{max(r['hi'], 0):.2f} m or behind by more than {max(-r['lo'], 0):.2f} m"
    )


def own_check(study: dict[str, list[dict[str, Any]]]) -> list[str]:
    """Per entry: how often the MuJoCo judgement repeats the run's own final evaluation."""
    lines = []
    for label, rows in study.items():
        pairs = [(r["own"], r["mujoco"]) for r in rows if r.get("mujoco") and r.get("own")]
        same = sum(o["per_episode"] == j["per_episode"] for o, j in pairs)
        d_own = np.median([o["distance_mean_m"] for o, _ in pairs]) if pairs else math.nan
        d_j = np.median([j["distance_mean_m"] for _, j in pairs]) if pairs else math.nan
        kept = sum(bool(r.get("kept_start")) for r in rows)
        lines.append(
            f"- {label}: {same}/{len(pairs)} identical episode by episode "
            f"(median distance {d_own:.2f} m in the run, {d_j:.2f} m judged)"
            + (f"; {kept} of {len(rows)} runs kept their start" if kept else "")
        )
    return lines


def _figure(study: dict[str, list[dict[str, Any]]], out: Path) -> str:
    """Final held-out distance per run on both engines, one column per entry."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(study)
    fig, ax = plt.subplots(figsize=(11, 4.5))
    rng = np.random.default_rng(0)
    for k, (e, colour) in enumerate(zip(ENGINES, ("tab:blue", "tab:orange"), strict=True)):
        for i, lab in enumerate(labels):
            v = values(study[lab], e, "distance_mean_m")
            x = i + (k - 0.5) * 0.3 + rng.uniform(-0.06, 0.06, len(v))
            ax.scatter(x, v, s=9, color=colour, alpha=0.7, label=e if i == 0 else None)
            if v:
                ax.hlines(
                    np.median(v), i + (k - 0.5) * 0.3 - 0.12, i + (k - 0.5) * 0.3 + 0.12, color="k"
                )
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("held-out mean distance in 10 s (m)")
    ax.axhline(HOLDS[1], color="grey", lw=0.8, ls="--")
    ax.legend()
    ax.set_title("Each run's answer on 20 held-out seeds (searched on MuJoCo)")
    fig.tight_layout()
    fig.savefig(out / "distance.png", dpi=110)
    plt.close(fig)
    return "distance.png"


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    if not rows:
        return
    keys = list(rows[0])
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


_SUMMARY_KEYS = (
    "episodes",
    "success_rate",
    "falls",
    "distance_mean_m",
    "distance_std_m",
    "speed_mean_mps",
    "abs_drift_mean_m",
)


def _run_lines(study: dict[str, list[dict[str, Any]]]) -> list[str]:
    """One JSON line per run: its answer (``best.json``), its recommendation's final
    held-out figures, and the answer judged on each engine (no per-episode rows)."""
    out = []
    for label, rows in study.items():
        for r in rows:
            line: dict[str, Any] = {"entry": label, "seed": r["seed"], "answer": r["answer"]}
            line["kept_start"] = r["kept_start"]
            if r.get("own"):
                line["recommendation"] = r["own"].get("normalized")
                line["recommendation_final"] = {k: r["own"].get(k) for k in _SUMMARY_KEYS}
            for e in ENGINES:
                if r.get(e):
                    line[f"judged_{e}"] = {k: r[e].get(k) for k in _SUMMARY_KEYS}
            out.append(json.dumps(line))
    return out


def cmd_report(args: argparse.Namespace) -> None:
    """Write the report from the judged run folders."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = study_runs(Path(args.runs))
    table, pairs = entry_table(study), family_pairs(study)
    _write_csv(out / "table.csv", table)
    _write_csv(out / "pairs.csv", pairs)
    (out / "runs.jsonl").write_text("\n".join(_run_lines(study)) + "\n", encoding="utf-8")
    fig = _figure(study, out)
    lines = ["# Optimizer study at 20 seeds (NaoWalk-v1, searched on MuJoCo)", ""]
    lines += ["Commands (each into `--out <runs>/<name>`):", "", "```bash"]
    lines += [f"{cmd} --out runs/{name}" for name, cmd in COMMANDS.items()]
    lines += ["python experiments/optimizer_study.py judge --runs runs", "```", ""]
    lines += [
        "Final held-out evaluation of each run's answer (20 episodes), median [IQR] over runs;",
        "a run holds when its answer walks >= 19/20 without a fall and >= 3 m in 10 s (runs",
        "that hold out of the runs judged, Wilson 95 % interval):",
        "",
    ]
    lines += table_md(table) + ["", f"![distance]({fig})", ""]
    lines += ["The MuJoCo judgement against each run's own final held-out evaluation:", ""]
    lines += [*own_check(study), ""]
    for fam in FAMILIES:
        for e in ENGINES:
            lines += [f"## {fam}: distance judged on {e}", ""]
            lines += [pair_line(r) for r in pairs if r["family"] == fam and r["engine"] == e]
            lines.append("")
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out / 'README.md'}")


def main(argv: Sequence[str] | None = None) -> None:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    j = sub.add_parser("judge", help="walk every run's answer on each engine")
    j.add_argument("--runs", default="runs", help="folder holding the comparisons")
    j.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    j.add_argument("--workers", type=int, default=2)
    j.set_defaults(func=cmd_judge)
    r = sub.add_parser("report", help="README.md, CSVs and figures")
    r.add_argument("--runs", default="runs", help="folder holding the comparisons")
    r.add_argument("--out", default=str(OUT))
    r.set_defaults(func=cmd_report)
    args = p.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
