"""The paper's claim, measured: episodes the (40+40)-ES needs to reach a gait that holds.

A gait *holds* when it walks the 20 held-out seeds with at least 19/20 without
a fall and at least 3 m in 10 s (``TARGET``). From uniform random starts, the
ES and CMA-ES from the same starts (``cma`` with ``start="uniform"``) search
``NaoWalk-v1`` on MuJoCo for 10,000 episodes at 20 seeds, their recommendation
walked on the held-out seeds every 250 episodes; beside them the remedies for
the elite's luck, each an option of ``paper-es`` (re-scoring surviving parents,
a comma strategy) or of the task (K = 4 reset seeds per candidate). Each is an
ordinary comparison (:data:`COMMANDS`, one folder each under ``--runs``).

- ``check``: for each run, the first held-out evaluation that holds on MuJoCo;
  that recommendation walks the same held-out seeds on PyBullet
  (``<run>/reach-pybullet.json``), and the evaluation set ``claim1`` (:data:`FRESH`,
  seeds that no search or selection used: the held-out seeds chose the
  evaluation) on both engines (``<run>/reach-fresh.json``). A complete run's
  final recommendation walks ``claim1`` on both engines too
  (``<run>/final-fresh.json``: does the gait still hold after 10,000 episodes?).
  Each file is made once, so the check resumes.
- ``report``: the runtime ECDF (the fraction of runs that reached the target
  by each episode count; runs that never do count in the denominator), the
  median [IQR] held-out success rate and distance against episodes, and how
  many of the reached and of the final gaits hold on fresh seeds of each
  engine (Wilson 95 % intervals over the runs), into ``--out``.

    python experiments/es_runtime.py check --runs runs
    python experiments/es_runtime.py report --runs runs
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_runs.atomic import atomic_write_json
from nao_walk_runs.compare import collect_runs, read_comparison
from nao_walk_runs.stats import curve_quantiles, ecdf, ecdf_at, holdouts

TARGET = (0.95, 3.0)
#: The fresh evaluation set the reached and final gaits are judged on (20 episodes).
FRESH = "claim1"
ENGINES = ("mujoco", "pybullet")
#: The markers around the report's tables, which docs/studies/es-runtime.md includes.
TABLES = ("<!-- tables -->", "<!-- /tables -->")
OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "es-runtime"
_HELDOUT = "--holdout 20 --holdout-every 250 --env-id NaoWalk-v1 --engine mujoco"
_COMMON = f"--seeds 20 --budget 10000 {_HELDOUT}"
#: The remedies run to 3,000 episodes (where the one run of the issue had fallen from
#: 18/20 to 5/20) at 10 seeds, the plain ES's seeds 0-9: paired with its runs at 3,000.
_REMEDY = f"--seeds 10 --budget 3000 {_HELDOUT}"
#: The comparisons: folder -> command.
COMMANDS: dict[str, str] = {
    "runtime": "nao-walk compare --optimizers paper-es,cma "
    f'--options \'{{"cma": {{"start": "uniform"}}}}\' {_COMMON}',
    "runtime-rescore": "nao-walk compare --optimizers paper-es "
    f'--options \'{{"paper-es": {{"rescore_parents": true}}}}\' {_REMEDY}',
    "runtime-comma": "nao-walk compare --optimizers paper-es "
    f'--options \'{{"paper-es": {{"selection": "comma", "mu": 20}}}}\' {_REMEDY}',
    "runtime-k4": f"nao-walk compare --optimizers paper-es --seeds-per-candidate 4 {_REMEDY}",
}
#: The entry the others are paired with.
BASE = "paper-es"
#: Study entries: label -> (folder, entry).
ENTRIES: dict[str, tuple[str, str]] = {
    "paper-es": ("runtime", "paper-es@full"),
    "cma (same random starts)": ("runtime", "cma@full"),
    "paper-es, parents re-scored": ("runtime-rescore", "paper-es@full"),
    "paper-es, (20,40) comma": ("runtime-comma", "paper-es@full"),
    "paper-es, K = 4": ("runtime-k4", "paper-es@full"),
}


def reaches(rec: dict[str, Any]) -> bool:
    """Whether one held-out evaluation holds (:data:`TARGET`)."""
    return rec["success_rate"] >= TARGET[0] and rec["distance_mean_m"] >= TARGET[1]


def first_reach(run: dict[str, Any]) -> dict[str, Any] | None:
    """The run's first held-out evaluation that holds, if any."""
    return next((h for h in holdouts(run) if reaches(h)), None)


def at_cap(run: dict[str, Any], cap: int) -> dict[str, Any]:
    """The run's last held-out evaluation at or before ``cap`` episodes (its gait then)."""
    return [h for h in holdouts(run) if h["at_episodes"] <= cap][-1]


def _runs(runs_root: Path) -> dict[str, list[tuple[Path, dict[str, Any], dict[str, Any]]]]:
    """Per entry: (run folder, run dict, run config) of every run that has started."""
    out: dict[str, list[tuple[Path, dict[str, Any], dict[str, Any]]]] = {}
    for label, (name, entry) in ENTRIES.items():
        folder = runs_root / name
        if not (folder / "compare.json").exists():
            continue
        cfg = read_comparison(folder)
        conf = {r["dir"]: r["config"] for r in cfg["runs"]}
        dirs = {(r["entry"], r["seed"]): r["dir"] for r in cfg["runs"]}
        rows = []
        for r in collect_runs(folder, cfg):
            if r["entry"] == entry and holdouts(r):
                d = dirs[(r["entry"], r["seed"])]
                rows.append((folder / d, r, conf[d]))
        out[label] = rows
    return out


def _walk(rec: dict[str, Any], cfg: dict[str, Any], engine: str, seeds: list[int], workers: int):
    """The held-out record's recommendation on ``seeds``, on ``engine``, with the run's env."""
    from nao_walk_runs.evaluation import evaluate_action
    from nao_walk_runs.task import run_env_kwargs

    kw = {**run_env_kwargs(cfg), "engine": engine}
    return evaluate_action(rec["normalized"], kw, seeds, env_id=cfg["env_id"], workers=workers)


def _fresh(rec: dict[str, Any], cfg: dict[str, Any], workers: int) -> dict[str, Any]:
    from nao_walk_runs.evaluation import named_seeds

    seeds = named_seeds(FRESH, int(cfg["holdout"]))
    walked = {e: _walk(rec, cfg, e, seeds, workers) for e in ENGINES}
    return {"at_episodes": rec["at_episodes"], "set": FRESH, **walked}


def _say(label: str, run: dict[str, Any], what: str, res: dict[str, Any]) -> None:
    s = ", ".join(f"{e} {res[e]['success_rate']:.2f} {res[e]['distance_mean_m']:.2f} m"
                  for e in ENGINES if e in res)  # fmt: skip
    print(f"{label} seed {run['seed']}: {what} at {res['at_episodes']}: {s}", flush=True)


def cmd_check(args: argparse.Namespace) -> None:
    """Walk each run's first holding and final recommendations (once per run and file)."""
    from nao_walk_runs.evaluation import holdout_seeds

    entries = _runs(Path(args.runs))
    # the remedies' budgets per seed: the ES's gait of that seed at those episodes is walked too
    caps: dict[int, set[int]] = {}
    for label, rows in entries.items():
        for _, run, c in rows if label != BASE else ():
            caps.setdefault(int(run["seed"]), set()).add(int(c["budget"]))
    for label, rows in entries.items():
        for d, run, cfg in rows:
            rec = first_reach(run)
            if rec is not None and not (d / "reach-pybullet.json").exists():
                seeds = holdout_seeds(int(cfg["holdout_seed"]), int(cfg["holdout"]))
                res = {"at_episodes": rec["at_episodes"],
                       "pybullet": _walk(rec, cfg, "pybullet", seeds, args.workers)}  # fmt: skip
                atomic_write_json(d / "reach-pybullet.json", res)
                _say(label, run, "reached, held-out seeds", res)
            if rec is not None and not (d / "reach-fresh.json").exists():
                atomic_write_json(d / "reach-fresh.json", res := _fresh(rec, cfg, args.workers))
                _say(label, run, f"reached, {FRESH}", res)
            last = holdouts(run)[-1]
            if run["complete"] and not (d / "final-fresh.json").exists():
                atomic_write_json(d / "final-fresh.json", res := _fresh(last, cfg, args.workers))
                _say(label, run, f"final, {FRESH}", res)
            mine = caps.get(int(run["seed"]), set()) if label == BASE and run["complete"] else ()
            for cap in sorted(c for c in mine if c < int(cfg["budget"])):
                if not (d / f"at-{cap}-fresh.json").exists():
                    res = _fresh(at_cap(run, cap), cfg, args.workers)
                    atomic_write_json(d / f"at-{cap}-fresh.json", res)
                    _say(label, run, f"at {cap}, {FRESH}", res)


def _checks(rows: Sequence[tuple[Path, Any, Any]], name: str) -> list[dict[str, Any]]:
    return [json.loads((d / name).read_text()) for d, _, _ in rows if (d / name).exists()]


def _holding(checks: Sequence[dict[str, Any]], engine: str) -> tuple[int, int]:
    """(gaits that hold on ``engine``, gaits checked)."""
    return sum(reaches(c[engine]) for c in checks), len(checks)


def entry_summary(rows: Sequence[tuple[Path, dict[str, Any], dict[str, Any]]]) -> dict[str, Any]:
    """Runs, episodes run, runs reached (median episodes), and the checks on fresh seeds."""
    reached = [first_reach(r) for _, r, _ in rows]
    at = [float(h["at_episodes"]) for h in reached if h is not None]
    checks = _checks(rows, "reach-pybullet.json")
    fresh, final = _checks(rows, "reach-fresh.json"), _checks(rows, "final-fresh.json")
    return {
        **{f"reach_fresh_{e}": _holding(fresh, e) for e in ENGINES},
        **{f"final_fresh_{e}": _holding(final, e) for e in ENGINES},
        "runs": len(rows),
        "episodes_min": min((r["episodes"] for _, r, _ in rows), default=0),
        "reached": len(at),
        "median_episodes": float(np.median(at)) if at else math.nan,
        "checked": len(checks),
        "holds_on_pybullet": sum(reaches(c["pybullet"]) for c in checks),
        "ecdf_2000": ecdf_at([r for _, r, _ in rows], [TARGET], 2000),
        "ecdf_end": ecdf_at([r for _, r, _ in rows], [TARGET], math.inf),
    }


def _plots(entries: dict[str, list[Any]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for label, rows in entries.items():
        runs = [r for _, r, _ in rows]
        xs, ys = ecdf(runs, [TARGET])
        if xs.size:
            end = max(xs[-1], max(r["episodes"] for r in runs))  # the ECDF flat to the runs' end
            axes[0].step(np.r_[0, xs, end], np.r_[0, ys, ys[-1]], where="post", label=label)
        for ax, key in zip(axes[1:], ("success_rate", "distance_mean_m"), strict=True):
            e, med, lo, hi, _ = curve_quantiles(runs, key)
            if e.size:
                ax.plot(e, med, label=label)
                ax.fill_between(e, lo, hi, alpha=0.15)
    axes[0].set(
        xlabel="training episodes",
        ylabel="fraction of runs holding",
        title=">= 19/20 without a fall and >= 3 m (MuJoCo held-out)",
        ylim=(0, 1),
    )
    axes[1].set(xlabel="training episodes", ylabel="held-out success rate", title="median, IQR")
    axes[2].set(xlabel="training episodes", ylabel="held-out distance (m)", title="median, IQR")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "runtime.png", dpi=110)
    plt.close(fig)


def frac(k: int, n: int) -> str:
    """``k/n [lo, hi]``: a fraction of runs with its Wilson 95 % interval (``-`` if n = 0)."""
    from nao_walk_runs.conditions import wilson_interval

    if n == 0:
        return "-"
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} [{lo:.2f}, {hi:.2f}]"


def _table(entries: dict[str, list[Any]]) -> list[str]:
    """The report's tables: reaching the target, then the reached and final gaits on fresh seeds."""
    lines = [
        "| entry | runs | episodes run (min) | reached (MuJoCo held-out) "
        "| median [IQR] episodes to reach | reached by 2,000 |",
        "|---|---|---|---|---|---|",
    ]
    for label, rows in entries.items():
        s = entry_summary(rows)
        at = [float(h["at_episodes"]) for h in map(first_reach, (r for _, r, _ in rows)) if h]
        med = "-"
        if at:
            q = np.percentile(at, [50, 25, 75])
            med = f"{q[0]:.0f} [{q[1]:.0f}, {q[2]:.0f}]"
        lines.append(
            f"| {label} | {s['runs']} | {s['episodes_min']} | {frac(s['reached'], s['runs'])} "
            f"| {med} | {s['ecdf_2000']:.2f} |"
        )
    lines += [
        "",
        f"Gaits that hold (>= 19/20 without a fall, >= 3 m): the first-reached gait on "
        f"PyBullet's same held-out seeds, and on the fresh set `{FRESH}` on each engine; the "
        f"final recommendation (complete runs) on `{FRESH}`. Fractions of the runs checked, "
        "Wilson 95 %.",
        "",
        "| entry | reached: PyBullet, same seeds | reached: MuJoCo, fresh | reached: PyBullet, "
        "fresh | final: MuJoCo, fresh | final: PyBullet, fresh |",
        "|---|---|---|---|---|---|",
    ]
    for label, rows in entries.items():
        s = entry_summary(rows)
        cells = [frac(s["holds_on_pybullet"], s["checked"])]
        cells += [frac(*s[f"{w}_fresh_{e}"]) for w in ("reach", "final") for e in ENGINES]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _budget(rows: Sequence[tuple[Path, dict[str, Any], dict[str, Any]]]) -> int:
    return min((int(c["budget"]) for _, _, c in rows), default=0)


def _per_seed(rows: Sequence[tuple[Path, dict[str, Any], dict[str, Any]]], cap: int) -> dict:
    """Complete runs, judged at ``cap`` episodes: seed -> (episodes to reach, or inf if not
    by ``cap``; held-out success rate at ``cap``; its gait holds on MuJoCo's held-out seeds;
    and on fresh PyBullet seeds, or None if not walked)."""
    out = {}
    for d, run, cfg in rows:
        if not run["complete"]:
            continue
        h, rec = first_reach(run), at_cap(run, cap)
        f = d / ("final-fresh.json" if cap >= int(cfg["budget"]) else f"at-{cap}-fresh.json")
        fresh = reaches(json.loads(f.read_text())["pybullet"]) if f.exists() else None
        reach = math.inf if h is None or h["at_episodes"] > cap else float(h["at_episodes"])
        out[int(run["seed"])] = (reach, rec["success_rate"], reaches(rec), fresh)
    return out


def _discordant(pairs: Sequence[tuple[Any, Any]]) -> tuple[int, int]:
    """(only the entry, only the base) among pairs of booleans, None pairs left out."""
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    return sum(a and not b for a, b in pairs), sum(b and not a for a, b in pairs)


def _pair(ref: dict, other: dict) -> list:
    """One entry's row: seeds, reached first (entry, base), median held-out success at the
    cap (entry, base), held-out holds (only entry, only base), fresh PyBullet holds (same)."""
    seeds = sorted(set(ref) & set(other))
    first = (
        sum(other[k][0] < ref[k][0] for k in seeds),
        sum(other[k][0] > ref[k][0] for k in seeds),
    )
    med = tuple(float(np.median([x[k][1] for k in seeds])) for x in (other, ref))
    held = _discordant([(other[k][2], ref[k][2]) for k in seeds])
    fresh = _discordant([(other[k][3], ref[k][3]) for k in seeds])
    return [len(seeds), first, med, held, fresh]


def paired_rows(entries: dict[str, list[Any]], base: str = BASE) -> list[str]:
    """Each entry against ``base`` on the seeds both completed (the same random starts),
    at the shorter of their budgets (the remedies stop at 3,000 episodes; the ES is taken
    at the same count).

    Exact sign tests over the seeds (Holm over the entries, each test its own family):
    which run reached the target first (a run that never reached by then counts as later
    than any that did; equal episodes are ties, dropped), whose gait then holds on MuJoCo's
    held-out seeds, and on fresh PyBullet seeds (discordant seeds only).
    """
    from nao_walk_runs.stats import holm
    from nao_walk_runs.tally import sign_test

    rows = []
    for label, got in entries.items():
        if label == base or not got:
            continue
        cap = min(_budget(got), _budget(entries.get(base, [])))
        row = _pair(_per_seed(entries.get(base, []), cap), _per_seed(got, cap))
        if row[0]:  # some seed both completed
            rows.append([label, cap, *row])
    if not rows:
        return []
    adj = [holm([sign_test(*r[k]) for r in rows])[0] for k in (3, 5, 6)]
    lines = [
        f"Paired with `{base}` seed by seed (the same random starts; complete runs), at the "
        "shorter budget of the two: exact sign tests, Holm-adjusted p over the entries.",
        "",
        "| entry | seeds | at episodes | reached first: entry / ES | p (Holm) "
        "| median held-out success: entry / ES | gait holds on MuJoCo held-out: only entry "
        "/ only ES | p (Holm) | gait holds on fresh PyBullet: only entry / only ES | p (Holm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, (label, cap, n, first, med, held, fresh) in enumerate(rows):
        cells = [label, str(n), f"{cap:,}", "{} / {}".format(*first), f"{adj[0][k]:.3g}",
                 "{:.2f} / {:.2f}".format(*med), "{} / {}".format(*held), f"{adj[1][k]:.3g}",
                 "{} / {}".format(*fresh), f"{adj[2][k]:.3g}"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return ["", *lines]


def cmd_report(args: argparse.Namespace) -> None:
    """README.md and runtime.png from the comparison folders."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    entries = _runs(Path(args.runs))
    _plots(entries, out)
    lines = ["# Episodes to a gait that holds: the (40+40)-ES, CMA-ES and the remedies", ""]
    done = sum(bool(r["complete"]) for rows in entries.values() for _, r, _ in rows)
    started = sum(len(rows) for rows in entries.values())
    planned = sum(
        int(c.split("--seeds ")[1].split()[0])
        * len(c.split("--optimizers ")[1].split()[0].split(","))
        for c in COMMANDS.values()
    )
    if done < planned:
        lines += [
            f"**In progress**: {done} of {planned} runs complete, {started} started; the runs "
            "continue (`nao-walk compare --resume`). Page: "
            "[Episodes to a gait that holds](../../studies/es-runtime.md).",
            "",
        ]
    lines += ["```bash", *[f"{c} --out runs/{n}" for n, c in COMMANDS.items()]]
    lines += ["python experiments/es_runtime.py check --runs runs", "```", ""]
    # the study page includes what is between the markers: one source for its tables
    lines += [TABLES[0], "", *_table(entries), *paired_rows(entries), "", TABLES[1]]
    lines += ["", "![runtime](runtime.png)", ""]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out / 'README.md'}")


def cmd_commands(args: argparse.Namespace) -> None:
    """Print each comparison's command line, into ``--runs``."""
    for name, cmd in COMMANDS.items():
        print(f"{cmd} --out {args.runs}/{name}")


def main(argv: Sequence[str] | None = None) -> None:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("commands", help="the comparisons' command lines")
    m.add_argument("--runs", default="runs")
    m.set_defaults(func=cmd_commands)
    c = sub.add_parser("check", help="the first holding gait of each run, on PyBullet")
    c.add_argument("--runs", default="runs")
    c.add_argument("--workers", type=int, default=2)
    c.set_defaults(func=cmd_check)
    r = sub.add_parser("report", help="README.md and runtime.png")
    r.add_argument("--runs", default="runs")
    r.add_argument("--out", default=str(OUT))
    r.set_defaults(func=cmd_report)
    args = p.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
