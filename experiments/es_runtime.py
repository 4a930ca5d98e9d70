"""The paper's claim, from committed records: episodes the (40+40)-ES needs to a gait that holds.

A gait *holds* when it walks 20 episodes with at least 19/20 without a fall and at least
3 m in 10 s (:data:`TARGET`). From uniform random starts the ES, CMA-ES from the same
starts (``cma`` with ``start="uniform"``) and the (20,40) comma strategy (``paper-es``
with ``selection="comma"``, ``mu=20``) search ``NaoWalk-v1`` on MuJoCo, 10 seeds x
1,500 episodes each (:data:`COMMANDS`); each run's recommendation walks its 20 held-out
seeds (MuJoCo) every 100 episodes (:data:`GRID`; at the first generation end past each
multiple of 100), so episodes to target is resolved to 100 episodes.

- ``export``: one line per run into ``runs.jsonl`` (:data:`RUNS`): every held-out check
  (episodes, success rate, falls, mean distance), the first check that holds and its
  gait's vector, and the final recommendation's vector.
- ``judge``: the first-reached and the final gait of every run in ``runs.jsonl`` walk
  the fresh evaluation set ``claim1`` (:data:`FRESH`, seeds no search or selection used)
  on MuJoCo and on ODE, SimSpark's physics, the judge; per-episode records are appended
  to ``judged.jsonl`` (:data:`JUDGED`), so the judging resumes.
- ``report``: ``README.md``, ``summary.json``, ``runtime.png`` and ``holds-claim1.png``
  (the runs that hold as the success and distance cuts are swept) from those two files
  alone. Paired comparisons with the ES (same seeds, same random starts) are exact sign
  tests, Holm-adjusted over all the paired tests of the report.

    python experiments/es_runtime.py commands --runs runs/es-runtime
    python experiments/es_runtime.py export --runs runs/es-runtime
    python experiments/es_runtime.py judge
    python experiments/es_runtime.py report
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

TARGET = (0.95, 3.0)
#: (success, distance) cut pairs the report also counts the runs that hold at.
CUTS = tuple((s, d) for s in (0.90, 0.95, 1.00) for d in (2.0, 3.0, 4.0))
#: The sweeps of the threshold figure (:data:`CUTS_FIGURE`).
SUCCESS_SWEEP = tuple(round(0.80 + 0.01 * k, 2) for k in range(21))
DISTANCE_SWEEP = tuple(round(2.0 + 0.1 * k, 1) for k in range(31))
#: The fresh evaluation set the reached and final gaits are judged on, and its episodes.
FRESH, FRESH_EPISODES = "claim1", 20
#: The engines that judge on ``claim1``: the search engine, then ODE (the judge).
JUDGES = ("mujoco", "ode")
ENGINE_NAMES = {"mujoco": "MuJoCo", "ode": "ODE"}
#: The threshold figure: runs that hold per entry and judge as each cut is swept.
CUTS_FIGURE = f"holds-{FRESH}.png"
#: The scale of the re-run: runs per entry, training episodes per run, held-out grid.
SEEDS, BUDGET, GRID = 10, 1500, 100
#: The markers around the report's tables, which docs/studies/es-runtime.md includes.
TABLES = ("<!-- tables -->", "<!-- /tables -->")
OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "es-runtime"
RUNS, JUDGED, SUMMARY = OUT / "runs.jsonl", OUT / "judged.jsonl", OUT / "summary.json"
ENV_ID = "nao_walk_env:NaoWalk-v1"
_COMMON = (
    f"--seeds {SEEDS} --budget {BUDGET} --holdout 20 --holdout-every {GRID} "
    "--env-id NaoWalk-v1 --engine mujoco --workers 1"
)
#: The comparisons: folder -> command.
COMMANDS: dict[str, str] = {
    "runtime": "nao-walk compare --optimizers paper-es,cma "
    f'--options \'{{"cma": {{"start": "uniform"}}}}\' {_COMMON}',
    "runtime-comma": "nao-walk compare --optimizers paper-es "
    f'--options \'{{"paper-es": {{"selection": "comma", "mu": 20}}}}\' {_COMMON}',
}
#: The entry the others are paired with.
BASE = "paper-es"
#: Study entries: label -> (folder, entry).
ENTRIES: dict[str, tuple[str, str]] = {
    "paper-es": ("runtime", "paper-es@full"),
    "cma (same random starts)": ("runtime", "cma@full"),
    "paper-es, (20,40) comma": ("runtime-comma", "paper-es@full"),
}
#: The paired measures: key -> words.
MEASURES = {
    "first": "reached the target first (MuJoCo held-out)",
    "final_heldout": "final gait holds on MuJoCo held-out seeds",
    "final_mujoco": f"final gait holds on MuJoCo `{FRESH}`",
    "final_ode": f"final gait holds on ODE `{FRESH}`",
}
_CHECK_KEYS = ("at_episodes", "success_rate", "falls", "distance_mean_m")
_EPISODE_KEYS = ("reset_seed", "forward_distance_m", "fell", "fall_time_s", "sideways_drift_m")
ALPHA = 0.05


def reaches(rec: dict[str, Any]) -> bool:
    """Whether one evaluation holds (:data:`TARGET`).

    :param rec: a summary with ``success_rate`` and ``distance_mean_m``.
    """
    return rec["success_rate"] >= TARGET[0] and rec["distance_mean_m"] >= TARGET[1]


def holds_at(rec: dict[str, Any], cut: tuple[float, float]) -> bool:
    """Whether one evaluation holds at another ``(success, distance)`` cut than the target
    (a success rate of k/20 against a cut to 1e-9; at :data:`TARGET` as :func:`reaches`).

    :param rec: a summary with ``success_rate`` and ``distance_mean_m``.
    :param cut: the success-rate and mean-distance (m) cut-offs.
    """
    return rec["success_rate"] >= cut[0] - 1e-9 and rec["distance_mean_m"] >= cut[1]


def first_reach(checks: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The first held-out check that holds, in episode order, if any.

    :param checks: held-out checks with ``at_episodes`` (None ones, the start, left out).
    """
    done = [c for c in checks if c.get("at_episodes") is not None]
    return next((c for c in sorted(done, key=lambda c: float(c["at_episodes"])) if reaches(c)),
                None)  # fmt: skip


def digest(x: Sequence[float]) -> str:
    """A short digest of a gait's vector (which gait a judged record walked).

    :param x: the normalized 17 parameters.
    """
    return hashlib.sha1(json.dumps([float(v) for v in x]).encode()).hexdigest()[:12]


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The JSON lines of ``path`` (none if it does not exist).

    :param path: the file.
    """
    if not path.exists():
        return []
    return [json.loads(s) for s in path.read_text(encoding="utf-8").splitlines() if s.strip()]


# -- export ------------------------------------------------------------------------------


def _gait(check: dict[str, Any] | None) -> dict[str, Any] | None:
    if check is None:
        return None
    return {"at_episodes": int(check["at_episodes"]), "x": [float(v) for v in check["normalized"]]}


def run_record(label: str, run: dict[str, Any], cfg: dict[str, Any]) -> dict[str, Any]:
    """One run's line: its held-out checks, the first that holds and the final gait.

    :param label: the study entry.
    :param run: the run (``nao_walk_runs.compare.collect_runs``).
    :param cfg: the run's config (``compare.json``).
    """
    from nao_walk_runs.stats import holdouts

    hs = holdouts(run)
    checks = [{"covers": h.get("covers"), **{k: h[k] for k in _CHECK_KEYS}} for h in hs]
    for c, h in zip(checks, hs, strict=True):
        c["final"] = bool(h.get("final"))
    reached = next((h for h in hs if reaches(h)), None)
    final = [h for h in hs if h.get("final")] if run["complete"] else []
    return {
        "entry": label,
        "optimizer": cfg["optimizer"],
        "options": cfg.get("options") or {},
        "seed": int(run["seed"]),
        "budget": int(cfg["budget"]),
        "episodes": int(run["episodes"]),
        "complete": bool(run["complete"]),
        "search_engine": run["engine"],
        "holdout_seed": int(cfg["holdout_seed"]),
        "holdout_episodes": int(cfg["holdout"]),
        "holdout_every": int(cfg["holdout_every"]),
        "checks": checks,
        "reached": _gait(reached),
        "final": _gait(final[-1] if final else None),
    }


def export_records(runs_root: Path) -> list[dict[str, Any]]:
    """Every started run of every entry, in entry then seed order.

    :param runs_root: the folder holding the comparisons (:data:`COMMANDS`).
    """
    from nao_walk_runs.compare import collect_runs, read_comparison

    out = []
    for label, (name, entry) in ENTRIES.items():
        folder = runs_root / name
        if not (folder / "compare.json").exists():
            continue
        cfg = read_comparison(folder)
        conf = {(r["entry"], r["seed"]): r["config"] for r in cfg["runs"]}
        runs = [r for r in collect_runs(folder, cfg) if r["entry"] == entry and r["holdout"]]
        for r in sorted(runs, key=lambda r: int(r["seed"])):
            out.append(run_record(label, r, conf[(r["entry"], r["seed"])]))
    return out


def cmd_export(args: argparse.Namespace) -> None:
    """Write ``runs.jsonl`` from the comparison folders."""
    from nao_walk_runs.atomic import atomic_write_text

    recs = export_records(Path(args.runs))
    path = Path(args.out)
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in recs))
    done = sum(r["complete"] for r in recs)
    print(f"wrote {path}: {len(recs)} runs, {done} complete ({path.stat().st_size:,} bytes)")


# -- judging -----------------------------------------------------------------------------


def _key(line: dict[str, Any]) -> tuple[str, int, str, str, str]:
    return (line["entry"], int(line["seed"]), line["gait"], line["engine"], line["digest"])


def judge_jobs(records: Sequence[dict[str, Any]], judged: Sequence[dict[str, Any]]) -> list:
    """``(record, gait, engine)`` of every judgement not yet made (or made of another gait).

    :param records: the lines of ``runs.jsonl``.
    :param judged: the lines of ``judged.jsonl``.
    """
    done = {_key(j) for j in judged}
    jobs = []
    for r in records:
        for gait in ("reached", "final"):
            if r.get(gait) is None:
                continue
            d = digest(r[gait]["x"])
            jobs += [
                (r, gait, e) for e in JUDGES if (r["entry"], r["seed"], gait, e, d) not in done
            ]
    return jobs


def episode_columns(per_episode: Sequence[dict[str, Any]]) -> dict[str, list[Any]]:
    """Per-episode results as columns (distances to 0.1 mm).

    :param per_episode: ``evaluate_action``'s ``per_episode`` rows.
    """
    cols: dict[str, list[Any]] = {k: [] for k in _EPISODE_KEYS}
    for ep in per_episode:
        for k in _EPISODE_KEYS:
            v = ep.get(k)
            cols[k].append(round(float(v), 5) if isinstance(v, float) else v)
    return cols


def summary_of(line: dict[str, Any]) -> dict[str, Any]:
    """Success rate, falls and mean distance of a judged record's episodes.

    :param line: a line of ``judged.jsonl``.
    """
    fell = [bool(f) for f in line["fell"]]
    dist = [float(d) for d in line["forward_distance_m"]]
    return {
        "episodes": len(fell),
        "success_rate": 1.0 - sum(fell) / len(fell),
        "falls": sum(fell),
        "distance_mean_m": float(np.mean(dist)),
    }


def cmd_judge(args: argparse.Namespace) -> None:
    """Judge every gait of ``runs.jsonl`` not judged yet, appending to ``judged.jsonl``."""
    from nao_walk_runs.evaluation import evaluate_action, named_seeds

    runs_path, path = Path(args.records), Path(args.judged)
    judged = read_jsonl(path)
    jobs = judge_jobs(read_jsonl(runs_path), judged)
    seeds = named_seeds(FRESH, FRESH_EPISODES)
    cache = {(j["engine"], j["digest"]): j for j in judged}
    print(f"{len(jobs)} judgements to make", flush=True)
    for k, (r, gait, engine) in enumerate(jobs, 1):
        x = r[gait]["x"]
        d = digest(x)
        cols = {c: cache[(engine, d)][c] for c in _EPISODE_KEYS} if (engine, d) in cache else None
        if cols is None:
            res = evaluate_action(x, {"engine": engine}, seeds, env_id=ENV_ID,
                                  backend_name="serial", workers=1)  # fmt: skip
            cols = episode_columns(res["per_episode"])
        line = {"entry": r["entry"], "seed": r["seed"], "gait": gait,
                "at_episodes": r[gait]["at_episodes"], "engine": engine, "set": FRESH,
                "digest": d, **cols}  # fmt: skip
        cache[(engine, d)] = line
        with path.open("a", encoding="utf-8") as f:
            f.write(json.dumps(line) + "\n")
        s = summary_of(line)
        print(f"[{k}/{len(jobs)}] {r['entry']} seed {r['seed']} {gait} at "
              f"{line['at_episodes']} on {engine}: {s['success_rate']:.2f}, "
              f"{s['distance_mean_m']:.2f} m", flush=True)  # fmt: skip


# -- the numbers -------------------------------------------------------------------------


def judged_index(records: Sequence[dict[str, Any]], judged: Iterable[dict[str, Any]]) -> dict:
    """``(entry, seed, gait, engine) -> summary`` of the judged records that walked the
    record's gait (the last such line wins).

    :param records: the lines of ``runs.jsonl``.
    :param judged: the lines of ``judged.jsonl``.
    """
    want = {(r["entry"], r["seed"], g, digest(r[g]["x"])) for r in records for g in
            ("reached", "final") if r.get(g)}  # fmt: skip
    out = {}
    for j in judged:
        if (j["entry"], j["seed"], j["gait"], j["digest"]) in want:
            out[(j["entry"], j["seed"], j["gait"], j["engine"])] = summary_of(j)
    return out


def study_rows(records: Sequence[dict[str, Any]], judged: Iterable[dict[str, Any]]) -> dict:
    """Per entry, its complete runs: seed, episodes to target (inf: never), the final
    held-out check, and the judged summaries ``{(gait, engine): summary or None}``.

    :param records: the lines of ``runs.jsonl``.
    :param judged: the lines of ``judged.jsonl``.
    """
    index = judged_index(records, judged)
    out: dict[str, list[dict[str, Any]]] = {label: [] for label in ENTRIES}
    for r in records:
        if not r["complete"] or r["entry"] not in out:
            continue
        reached = first_reach(r["checks"])
        row = {
            "seed": r["seed"],
            "reach": math.inf if reached is None else float(reached["at_episodes"]),
            "final_check": [c for c in r["checks"] if c["final"]][-1],
            "judged": {
                (g, e): index.get((r["entry"], r["seed"], g, e))
                for g in ("reached", "final")
                for e in JUDGES
            },  # fmt: skip
        }
        out[r["entry"]].append(row)
    return out


def _holds(rows: Sequence[dict[str, Any]], gait: str, engine: str) -> list[int]:
    """``[holding, judged]`` of the runs' ``gait`` on ``engine``."""
    got = [row["judged"][(gait, engine)] for row in rows]
    got = [g for g in got if g is not None]
    return [sum(reaches(g) for g in got), len(got)]


def holds_at_cuts(
    rows: Sequence[dict[str, Any]], gait: str, engine: str, cuts: Sequence[tuple] = CUTS
) -> list[list[int]]:
    """``[holding, judged]`` of the runs' ``gait`` on ``engine`` at each cut.

    :param rows: an entry's :func:`study_rows`.
    :param gait: ``"reached"`` or ``"final"``.
    :param engine: the judging engine.
    :param cuts: ``(success, distance)`` cut pairs.
    """
    got = [row["judged"][(gait, engine)] for row in rows]
    got = [g for g in got if g is not None]
    return [[sum(holds_at(g, c) for g in got), len(got)] for c in cuts]


def _quartiles(values: Sequence[float]) -> list[float] | None:
    return [float(v) for v in np.percentile(values, [50, 25, 75])] if values else None


def entry_numbers(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One entry's headline numbers over its complete runs.

    :param rows: the entry's :func:`study_rows`.
    """
    at = [row["reach"] for row in rows if math.isfinite(row["reach"])]
    finals = [row["final_check"] for row in rows]
    out: dict[str, Any] = {
        "runs": len(rows),
        "reached": len(at),
        "episodes_to_target": _quartiles(at),
        "final_heldout_holds": sum(reaches(c) for c in finals),
        "final_heldout_success_median": _median([c["success_rate"] for c in finals]),
    }
    for g in ("reached", "final"):
        for e in JUDGES:
            out[f"{g}_{e}"] = _holds(rows, g, e)
            dist = [row["judged"][(g, e)]["distance_mean_m"] for row in rows
                    if row["judged"][(g, e)] is not None]  # fmt: skip
            out[f"{g}_{e}_distance_median"] = _median(dist)
    out["holds_at_cuts"] = {f"{g}_{e}": holds_at_cuts(rows, g, e) for g in ("reached", "final")
                            for e in JUDGES}  # fmt: skip
    return out


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(values)) if len(values) else None


def _discordant(pairs: Sequence[tuple[Any, Any]]) -> list[int]:
    """``[only the entry, only the base]`` among pairs of booleans (None pairs left out)."""
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    return [sum(a and not b for a, b in pairs), sum(b and not a for a, b in pairs)]


def _judged_holds(row: dict[str, Any], engine: str) -> bool | None:
    got = row["judged"][("final", engine)]
    return None if got is None else reaches(got)


def pair_counts(base: Sequence[dict[str, Any]], other: Sequence[dict[str, Any]]) -> dict:
    """The paired counts of one entry against the base on the seeds both completed:
    ``measure -> [entry ahead, base ahead]`` (ties and unjudged seeds dropped; a run that
    never reached counts as later than one that did), and the seeds.

    :param base: the base entry's :func:`study_rows`.
    :param other: the entry's.
    """
    ref, got = {r["seed"]: r for r in base}, {r["seed"]: r for r in other}
    seeds = sorted(set(ref) & set(got))
    pairs = [(got[s], ref[s]) for s in seeds]
    out: dict[str, Any] = {"seeds": len(seeds)}
    out["first"] = [sum(a["reach"] < b["reach"] for a, b in pairs),
                    sum(a["reach"] > b["reach"] for a, b in pairs)]  # fmt: skip
    out["final_heldout"] = _discordant(
        [(reaches(a["final_check"]), reaches(b["final_check"])) for a, b in pairs]
    )
    for e in JUDGES:
        out[f"final_{e}"] = _discordant([(_judged_holds(a, e), _judged_holds(b, e))
                                         for a, b in pairs])  # fmt: skip
    return out


def pair_tests(study: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Every entry against :data:`BASE` on every measure: exact sign test, Holm over all.

    :param study: :func:`study_rows`.
    """
    from nao_walk_runs.stats import holm
    from nao_walk_runs.tally import sign_test

    tests = []
    for label, rows in study.items():
        if label == BASE or not rows or not study.get(BASE):
            continue
        counts = pair_counts(study[BASE], rows)
        for m in MEASURES:
            b, c = counts[m]
            tests.append({"entry": label, "measure": m, "seeds": counts["seeds"],
                          "entry_ahead": b, "base_ahead": c, "p": sign_test(b, c)})  # fmt: skip
    adjusted = holm([t["p"] for t in tests])[0] if tests else []
    for t, p in zip(tests, adjusted, strict=True):
        t["p_holm"] = float(p)
        t["differs"] = bool(p < ALPHA)
    return tests


def build_summary(records: Sequence[dict[str, Any]], judged: Iterable[dict[str, Any]]) -> dict:
    """The report's numbers (``summary.json``) from the committed records alone.

    :param records: the lines of ``runs.jsonl``.
    :param judged: the lines of ``judged.jsonl``.
    """
    study = study_rows(records, judged)
    return {
        "scale": {
            "seeds": SEEDS,
            "budget": BUDGET,
            "grid_episodes": GRID,
            "holdout_episodes": 20,
            "search_engine": "mujoco",
            "env_id": ENV_ID,
            "fresh_set": FRESH,
            "fresh_episodes": FRESH_EPISODES,
            "judges": list(JUDGES),
            "target": list(TARGET),
            "cuts": [list(c) for c in CUTS],
        },  # fmt: skip
        "runs": {
            "planned": SEEDS * len(ENTRIES),
            "started": len(records),
            "complete": sum(bool(r["complete"]) for r in records),
        },  # fmt: skip
        "entries": {label: entry_numbers(rows) for label, rows in study.items()},
        "pairs": pair_tests(study),
    }


# -- the report --------------------------------------------------------------------------


def frac(k: int, n: int) -> str:
    """``k/n [lo, hi]``: a fraction of runs with its Wilson 95 % interval (``-`` if n = 0).

    :param k: runs that count.
    :param n: runs.
    """
    from nao_walk_runs.conditions import wilson_interval

    if n == 0:
        return "-"
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} [{lo:.2f}, {hi:.2f}]"


def _q(q: list[float] | None) -> str:
    return "-" if q is None else f"{q[0]:.0f} [{q[1]:.0f}, {q[2]:.0f}]"


def _m(v: float | None, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def verdict(t: dict[str, Any]) -> str:
    """The words of one paired test: ``differs`` only where Holm p < 0.05.

    :param t: a :func:`pair_tests` row.
    """
    counts = f"{t['entry_ahead']} / {t['base_ahead']}, Holm p = {t['p_holm']:.3g}"
    if not t["differs"]:
        return f"not resolved ({counts})"
    who = "entry" if t["entry_ahead"] > t["base_ahead"] else "ES"
    return f"**differs** ({counts}; {who} ahead)"


def tables_md(s: dict[str, Any]) -> list[str]:
    """The report's three tables from :func:`build_summary`.

    :param s: the summary.
    """
    lines = [
        f"Reaching the target on MuJoCo's 20 held-out seeds (checks every {GRID} episodes: "
        f"episodes to target resolved to {GRID} episodes, and a run that holds at the first "
        f"check may have reached the target sooner); complete runs of {SEEDS} x "
        f"{BUDGET:,} episodes.",
        "",
        "| entry | runs | reached (MuJoCo held-out) | median [IQR] episodes to target, of the "
        "runs that reached | final gait holds (MuJoCo held-out) | median final held-out "
        "success |",
        "|---|---|---|---|---|---|",
    ]
    for label, e in s["entries"].items():
        lines.append(
            f"| {label} | {e['runs']} | {frac(e['reached'], e['runs'])} "
            f"| {_q(e['episodes_to_target'])} | {frac(e['final_heldout_holds'], e['runs'])} "
            f"| {_m(e['final_heldout_success_median'])} |"
        )
    lines += [
        "",
        f"Gaits that hold on the fresh set `{FRESH}` ({FRESH_EPISODES} episodes no search or "
        "selection used): the first-reached gait (of the runs that reached) and the final "
        "recommendation after 1,500 episodes, judged on MuJoCo (the search engine) and on "
        "ODE (SimSpark's physics, the judge). Wilson 95 %; median distance in m.",
        "",
        "| entry | reached gait: MuJoCo | reached gait: ODE | final gait: MuJoCo "
        "| final gait: ODE | final gait distance: MuJoCo / ODE |",
        "|---|---|---|---|---|---|",
    ]
    for label, e in s["entries"].items():
        cells = [frac(*e[f"{g}_{j}"]) for g in ("reached", "final") for j in JUDGES]
        dist = " / ".join(_m(e[f"final_{j}_distance_median"]) for j in JUDGES)
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {dist} |")
    lines += ["", *cuts_md(s), "", *pairs_md(s["pairs"])]
    return lines


def cuts_md(s: dict[str, Any]) -> list[str]:
    """The runs that hold on ``claim1`` at other cut pairs than the target's.

    :param s: the summary (:func:`build_summary`).
    """
    cuts = [tuple(c) for c in s["scale"]["cuts"]]
    head = ["entry", "gait", "judged on"] + [
        f"{a:.2f} / {d:g} m" + (" (the target)" if (a, d) == TARGET else "") for a, d in cuts
    ]
    lines = [
        f"Threshold sensitivity on `{FRESH}`: the runs whose gait holds as the success cut "
        "(no-fall rate at least) and the distance cut (mean distance in 10 s at least) move, "
        f"from the same judged episodes; the figure after the tables (`{CUTS_FIGURE}`) sweeps "
        "each cut with the other at the target's.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for label, e in s["entries"].items():
        for g in ("reached", "final"):
            for j in JUDGES:
                cells = ["{}/{}".format(*c) for c in e["holds_at_cuts"][f"{g}_{j}"]]
                lines.append(f"| {label} | {g} | {ENGINE_NAMES[j]} | " + " | ".join(cells) + " |")
    return lines


def pairs_md(pairs: Sequence[dict[str, Any]]) -> list[str]:
    """The paired table.

    :param pairs: :func:`pair_tests`.
    """
    if not pairs:
        return []
    lines = [
        f"Paired with `{BASE}` seed by seed (the same random starts; seeds both completed): "
        "counts are seeds where only the entry / only the ES is ahead (for *reached first*: "
        "reached earlier, a run that never reached being later; ties dropped). Exact sign "
        f"tests, Holm-adjusted over all {len(pairs)} tests; *differs* only where Holm "
        "p < 0.05.",
        "",
        "| entry | measure | seeds | entry / ES | p | p (Holm) | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in pairs:
        lines.append(
            f"| {t['entry']} | {MEASURES[t['measure']]} | {t['seeds']} "
            f"| {t['entry_ahead']} / {t['base_ahead']} | {t['p']:.3g} | {t['p_holm']:.3g} "
            f"| {verdict(t)} |"
        )
    return lines


def _entry_sentence(label: str, e: dict[str, Any]) -> str:
    """One entry's headline sentence."""
    med = e["episodes_to_target"]
    at = (
        ""
        if med is None
        else f", at a median of {med[0]:.0f} episodes (IQR {med[1]:.0f}-{med[2]:.0f})"
    )
    r_mj, r_ode = e["reached_mujoco"], e["reached_ode"]
    f_mj, f_ode = e["final_mujoco"], e["final_ode"]
    line = (
        f"- **{label}**: {e['reached']} of {e['runs']} runs reached the target on MuJoCo's "
        f"held-out seeds{at}."
    )
    if r_ode[1]:
        line += (
            f" On `{FRESH}` those gaits hold in {r_mj[0]} of {r_mj[1]} runs on MuJoCo and "
            f"{r_ode[0]} of {r_ode[1]} on ODE."
        )
    if f_ode[1]:
        line += (
            f" The final gaits (1,500 episodes) hold in {f_mj[0]} of {f_mj[1]} on MuJoCo "
            f"`{FRESH}` and {f_ode[0]} of {f_ode[1]} on ODE."
        )
    return line


def findings_md(s: dict[str, Any]) -> list[str]:
    """The headline sentences, each number from :func:`build_summary`.

    :param s: the summary.
    """
    out = [_entry_sentence(label, e) for label, e in s["entries"].items() if e["runs"]]
    for label in ENTRIES:
        tests = [t for t in s["pairs"] if t["entry"] == label]
        if tests:
            parts = [f"{MEASURES[t['measure']]}: {verdict(t)}" for t in tests]
            out.append(
                f"- **{label} against the ES** ({tests[0]['seeds']} paired seeds; entry / ES, "
                "Holm over all paired tests): " + "; ".join(parts) + "."
            )
    return out


def render(s: dict[str, Any], figure: str = "runtime.png", cuts: str = CUTS_FIGURE) -> str:
    """``README.md`` from :func:`build_summary`.

    :param s: the summary.
    :param figure: the runtime figure's file name.
    :param cuts: the threshold figure's file name.
    """
    runs = s["runs"]
    lines = [
        "# Episodes to a gait that holds: the (40+40)-ES, CMA-ES and the (20,40) comma "
        f"strategy, {SEEDS} seeds x {BUDGET:,} episodes",
        "",
        "The 20 x 10,000-episode figures and the three remedies' figures of 2026-12 are "
        "withdrawn: their per-run data was not kept, so they could not be recomputed (git "
        "history has the old page).",
        "",
        f"**Scale**: {SEEDS} seeds per entry x {BUDGET:,} training episodes, searched on "
        f"MuJoCo (`NaoWalk-v1`) from uniform random starts; held-out checks (20 seeds, MuJoCo) "
        f"every {GRID} episodes, so episodes to target is resolved to {GRID} episodes. "
        f"**Runs complete: {runs['complete']} of {runs['planned']}** ({runs['started']} "
        f"started). A gait holds at >= 19/20 without a fall and >= 3 m in 10 s.",
        "",
        "```bash",
        *[f"{c} --out runs/es-runtime/{n}" for n, c in COMMANDS.items()],
        "python experiments/es_runtime.py export --runs runs/es-runtime  # runs.jsonl",
        "python experiments/es_runtime.py judge    # judged.jsonl: claim1 on MuJoCo and ODE",
        "python experiments/es_runtime.py report   # README.md, summary.json, figures",
        "```",
        "",
        "Records: `runs.jsonl` (one line per run: every held-out check, the first that holds "
        "and its gait's vector, the final gait's vector), `judged.jsonl` (every judged "
        f"episode on `{FRESH}`), `summary.json` (the numbers below; "
        "`tests/test_es_runtime_records.py` recomputes them from the two records).",
        "",
        TABLES[0],
        "",
        *findings_md(s),
        "",
        *tables_md(s),
        "",
        TABLES[1],
        "",
        f"![runs that hold on {FRESH} against the success and distance cuts]({cuts})",
        "",
        f"![runtime]({figure})",
        "",
    ]
    return "\n".join(lines)


def _plot(records: Sequence[dict[str, Any]], path: Path) -> None:
    """The runtime ECDF and the median held-out success rate against episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    for label in ENTRIES:
        runs = [r for r in records if r["entry"] == label and r["complete"]]
        if not runs:
            continue
        at = sorted(float(c["at_episodes"]) for c in map(first_reach, (r["checks"] for r in
                    runs)) if c is not None)  # fmt: skip
        ys = np.arange(1, len(at) + 1) / len(runs)
        axes[0].step([0, *at, BUDGET], [0, *ys, ys[-1] if at else 0], where="post", label=label)
        dues = range(GRID, BUDGET + 1, GRID)
        rate = [[next(c["success_rate"] for c in r["checks"] if due in (c["covers"] or []))
                 for r in runs] for due in dues]  # fmt: skip
        axes[1].plot(list(dues), np.median(rate, axis=1), marker=".", label=label)
    axes[0].set(xlabel="training episodes", ylabel="fraction of runs reached", ylim=(0, 1.02),
                title=f"target on MuJoCo held-out (grid {GRID})")  # fmt: skip
    axes[1].set(xlabel="training episodes", ylabel="median held-out success", ylim=(0, 1.02),
                title="MuJoCo held-out, 20 seeds")  # fmt: skip
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _sweep(rows: Sequence[dict[str, Any]], gait: str, engine: str) -> tuple[list, list]:
    """The runs that hold as the success cut, then the distance cut, is swept."""
    by_success = holds_at_cuts(rows, gait, engine, [(a, TARGET[1]) for a in SUCCESS_SWEEP])
    by_distance = holds_at_cuts(rows, gait, engine, [(TARGET[0], d) for d in DISTANCE_SWEEP])
    return [k for k, _ in by_success], [k for k, _ in by_distance]


def sweep_figure(study: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Runs that hold on ``claim1`` per entry, gait and judge as each cut is swept (the
    other at the target's): one row per judge, entries by colour, the reached gait solid
    and the final gait dashed, each line shifted by at most 0.2 runs so that equal counts
    stay apart.

    :param study: :func:`study_rows`.
    :param path: the PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(JUDGES), 2, figsize=(9, 1.7 * len(JUDGES) + 0.9),
                             squeeze=False)  # fmt: skip
    for i, j in enumerate(JUDGES):
        for k, (label, rows) in enumerate(study.items()):
            for m, (g, ls) in enumerate((("reached", "-"), ("final", "--"))):
                style = {"color": plt.get_cmap("tab10")(k), "ls": ls, "lw": 1.1,
                         "drawstyle": "steps-pre"}  # fmt: skip
                shift = 0.07 * (2 * k + m - 2.5)
                ys, yd = (np.asarray(y) + shift for y in _sweep(rows, g, j))
                axes[i, 0].plot(SUCCESS_SWEEP, ys, label=f"{label}, {g}" if i == 0 else None,
                                **style)  # fmt: skip
                axes[i, 1].plot(DISTANCE_SWEEP, yd, **style)
        for ax, x in ((axes[i, 0], TARGET[0]), (axes[i, 1], TARGET[1])):
            ax.axvline(x, color="grey", lw=0.8, ls=":")
            ax.set(ylim=(-0.5, SEEDS + 0.5), yticks=range(0, SEEDS + 1, 2))
        axes[i, 0].set_ylabel(f"runs that hold\n{ENGINE_NAMES[j]}, {FRESH}", fontsize=8)
    axes[-1, 0].set_xlabel(f"success cut (distance cut {TARGET[1]:g} m)")
    axes[-1, 1].set_xlabel(f"distance cut, m (success cut {TARGET[0]:.2f})")
    fig.legend(loc="center right", fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.09, right=0.74, top=0.97, bottom=0.13, hspace=0.3)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def cmd_report(args: argparse.Namespace) -> None:
    """``summary.json``, ``README.md`` and the figure from ``runs.jsonl`` and ``judged.jsonl``."""
    from nao_walk_runs.atomic import atomic_write_text

    out = Path(args.out)
    records, judged = read_jsonl(out / RUNS.name), read_jsonl(out / JUDGED.name)
    s = build_summary(records, judged)
    atomic_write_text(out / SUMMARY.name, json.dumps(s, indent=1) + "\n")
    atomic_write_text(out / "README.md", render(s))
    if not args.no_figure:
        _plot(records, out / "runtime.png")
        sweep_figure(study_rows(records, judged), out / CUTS_FIGURE)
    print(f"wrote {out / 'README.md'}, {out / SUMMARY.name}")


def cmd_commands(args: argparse.Namespace) -> None:
    """Print each comparison's command line, into ``--runs``."""
    for name, cmd in COMMANDS.items():
        print(f"{cmd} --out {args.runs}/{name}")


def main(argv: Sequence[str] | None = None) -> None:
    """The command line.

    :param argv: the arguments (default: ``sys.argv``).
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("commands", help="the comparisons' command lines")
    m.add_argument("--runs", default="runs/es-runtime")
    m.set_defaults(func=cmd_commands)
    x = sub.add_parser("export", help="runs.jsonl from the comparison folders")
    x.add_argument("--runs", default="runs/es-runtime")
    x.add_argument("--out", default=str(RUNS))
    x.set_defaults(func=cmd_export)
    j = sub.add_parser("judge", help=f"the reached and final gaits on {FRESH}, MuJoCo and ODE")
    j.add_argument("--records", default=str(RUNS))
    j.add_argument("--judged", default=str(JUDGED))
    j.set_defaults(func=cmd_judge)
    r = sub.add_parser("report", help="README.md, summary.json and the figures")
    r.add_argument("--out", default=str(OUT))
    r.add_argument("--no-figure", action="store_true")
    r.set_defaults(func=cmd_report)
    args = p.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
