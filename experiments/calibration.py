"""Calibrate the fast engines to the reference (ODE as SimSpark runs it): choose, then judge.

Issue 27 item 7. The 312 agreement gaits of ``docs/results/engines/gaits.json``
(``NaoWalk-v1``, two reset seeds each) are split by id: even ids are the
**choice set**, odd ids the **judging set**. Every candidate setting of a fast
engine (env keywords: ``engine_settings``, ``friction``, ``physics_substeps``)
walks the choice set; against ``engine="ode"`` on the same trials it is scored
on the operating range (gaits whose mean distance is over 3 m on ODE or on the
default fast engines: one set of gaits for every candidate, issue 27's "walking
> 3 m on any engine"): "fell" agreement per trial and the Spearman correlation of
the mean distance. Goals: agreement >= 0.95 and Spearman >= 0.9; a candidate's score is
the worse of the two as a fraction of its goal. The best candidate per engine
(and the default, for reference) is then walked on the judging set, which no
choice touched, and only those figures are the claim.

    python experiments/calibration.py sweep --workers 1      # resumable, about 30 min
    python experiments/calibration.py search --workers 1   # CMA-ES on the chosen MuJoCo
    python experiments/calibration.py report

Results: ``docs/results/calibration/`` (``sweep.json``, ``search.json``, ``README.md``,
and ``trials.json.gz``, every trial behind them); the per-candidate trial files in
``runs/calibration/`` are the resume data.
"""

from __future__ import annotations

import argparse
import json
import sys
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import engine_agreement as ea  # noqa: E402  (the two-engine study's walker and statistics)

from nao_walk_runs.conditions import wilson_interval  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GAITS = ROOT / "docs" / "results" / "engines" / "gaits.json"
OUT = ROOT / "docs" / "results" / "calibration"
WORK = Path("runs/calibration")
RANGE_M = 3.0
GOALS = {"fell_agreement": 0.95, "spearman": 0.9}
_SIMSPARK_CONTACT = {"contact_stiffness": 2e5, "contact_damping": 6e3}
_STIFF = {"solref": [0.01, 1.0], "solimp": [0.99, 0.999, 0.001]}

#: name -> (engine, env keywords). ``*-default`` is each engine as shipped.
CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "pybullet-default": ("pybullet", {}),
    "pybullet-delay": ("pybullet", {"engine_settings": {"command_delay": 1}}),
    "pybullet-contact": ("pybullet", {"engine_settings": _SIMSPARK_CONTACT}),
    "pybullet-friction5": ("pybullet", {"friction": 5.0}),
    "pybullet-contact-friction5": (
        "pybullet",
        {"engine_settings": _SIMSPARK_CONTACT, "friction": 5.0},
    ),
    "pybullet-contact-friction5-delay": (
        "pybullet",
        {"engine_settings": {**_SIMSPARK_CONTACT, "command_delay": 1}, "friction": 5.0},
    ),
    "pybullet-simspark-dantzig": (
        "pybullet",
        {
            "engine_settings": {**_SIMSPARK_CONTACT, "command_delay": 1, "solver": "dantzig"},
            "friction": 5.0,
        },
    ),
    "pybullet-simspark-20ms": (
        "pybullet",
        {
            "engine_settings": {**_SIMSPARK_CONTACT, "command_delay": 1, "solver": "dantzig"},
            "friction": 5.0,
            "physics_substeps": 1,
        },
    ),
    "mujoco-default": ("mujoco", {}),
    "mujoco-delay": ("mujoco", {"engine_settings": {"command_delay": 1}}),
    "mujoco-stiff": ("mujoco", {"engine_settings": _STIFF}),
    "mujoco-friction3": ("mujoco", {"friction": 3.0}),
    "mujoco-stiff-friction3": ("mujoco", {"engine_settings": _STIFF, "friction": 3.0}),
    "mujoco-stiff-delay": ("mujoco", {"engine_settings": {**_STIFF, "command_delay": 1}}),
    "mujoco-stiff-friction3-delay": (
        "mujoco",
        {"engine_settings": {**_STIFF, "command_delay": 1}, "friction": 3.0},
    ),
    "mujoco-friction3-delay": (
        "mujoco",
        {"engine_settings": {"command_delay": 1}, "friction": 3.0},
    ),
}
REFERENCE = ("ode", {})


def gait_split() -> dict[str, list[dict]]:
    """The agreement gaits: ``choose`` (even ids) and ``judge`` (odd ids)."""
    gaits = ea.read_json(GAITS)["per_gait"]
    return {
        "choose": [g for g in gaits if g["id"] % 2 == 0],
        "judge": [g for g in gaits if g["id"] % 2 == 1],
    }


def trials(pool: Any, name: str, engine: str, kw: dict, gaits: list[dict], part: str) -> dict:
    """Every trial of ``gaits`` on one setting, by gait id (cached in ``WORK``)."""
    path = WORK / f"{part}-{name}.json"
    if path.exists():
        return {int(k): v for k, v in ea.read_json(path).items()}
    kw_json = json.dumps(kw, sort_keys=True)
    tasks = [(engine, kw_json, g["x"], s) for g in gaits for s in g["seeds"]]
    rows = ea.run_tasks(pool, tasks)
    out: dict[int, list] = {}
    for g in gaits:
        out[g["id"]] = [rows.pop(0) for _ in g["seeds"]]
    ea.write_json(path, {str(k): v for k, v in out.items()})
    return out


def mean_distance(trials_: list[dict]) -> float:
    return float(np.mean([t["distance"] for t in trials_]))


def operating_range(*engines: dict[int, list]) -> list[int]:
    """The gaits whose mean distance is over :data:`RANGE_M` on any of these engines."""
    return [i for i in sorted(engines[0]) if max(mean_distance(e[i]) for e in engines) > RANGE_M]


def agreement(
    ref: dict[int, list],
    cand: dict[int, list],
    walking: list[int] | None = None,
    resamples: int = 1000,
) -> dict:
    """Candidate against the reference on the operating range and on all gaits.

    :param walking: the operating range's gait ids (None: over 3 m on either of the two).
    """
    ids = sorted(ref)
    dist = {i: (mean_distance(ref[i]), mean_distance(cand[i])) for i in ids}
    if walking is None:
        walking = operating_range(ref, cand)
    out: dict[str, Any] = {"gaits": len(ids), "operating_range_gaits": len(walking)}
    for label, sel in (("range", walking), ("all", ids)):
        a = np.array([dist[i][0] for i in sel])
        b = np.array([dist[i][1] for i in sel])
        same = [
            tr["fell"] == tc["fell"] for i in sel for tr, tc in zip(ref[i], cand[i], strict=True)
        ]
        k, n = int(sum(same)), len(same)
        out[label] = {
            "fell_agreement": ea.r4(k / n) if n else None,
            "fell_agreement_ci95": [ea.r4(v) for v in wilson_interval(k, n)] if n else None,
            "trials": n,
            "distance_bias_m": ea.r4(float(np.mean(b - a))) if len(sel) else None,
            **(ea.spearman_ci(a, b, resamples) if len(sel) >= 3 else {}),
        }
    r = out["range"]
    if r.get("spearman_rho") is not None and r["fell_agreement"] is not None:
        out["score"] = ea.r4(
            min(
                r["fell_agreement"] / GOALS["fell_agreement"], r["spearman_rho"] / GOALS["spearman"]
            )
        )
    return out


def _reference(pool: Any, gaits: list[dict], part: str) -> tuple[dict, list[int]]:
    """ODE's trials of a gait set and its operating range (over 3 m on any of the three
    engines as shipped: ODE, PyBullet and MuJoCo at their defaults)."""
    ref = trials(pool, "ode", *REFERENCE, gaits, part)
    defaults = [trials(pool, f"{e}-default", e, {}, gaits, part) for e in ("pybullet", "mujoco")]
    return ref, operating_range(ref, *defaults)


def cmd_sweep(args: argparse.Namespace) -> None:
    """Walk the choice set on every candidate, choose per engine, judge on the other set."""
    split = gait_split()
    result: dict[str, Any] = {"candidates": {}, "chosen": {}, "judged": {}, "goals": GOALS}
    with Pool(args.workers) as pool:
        ref, walking = _reference(pool, split["choose"], "choose")
        for name, (engine, kw) in CANDIDATES.items():
            if args.only and engine not in args.only:
                continue
            got = trials(pool, name, engine, kw, split["choose"], "choose")
            scored = agreement(ref, got, walking)
            result["candidates"][name] = {"engine": engine, "env_kwargs": kw} | scored
            print(name, result["candidates"][name].get("score"), flush=True)
        ref_j, walking_j = _reference(pool, split["judge"], "judge")
        for engine in sorted({e for e, _ in CANDIDATES.values()}):
            scored = {n: c for n, c in result["candidates"].items() if c["engine"] == engine}
            if not scored:
                continue
            best = max(scored, key=lambda n: scored[n].get("score", -1.0))
            result["chosen"][engine] = best
            for name in dict.fromkeys([f"{engine}-default", best]):
                kw = CANDIDATES[name][1]
                got = trials(pool, name, engine, kw, split["judge"], "judge")
                scored_j = agreement(ref_j, got, walking_j)
                result["judged"][name] = {"engine": engine, "env_kwargs": kw} | scored_j
    ea.write_json(args.out / "sweep.json", result)
    archive_trials(args.out / "trials.json.gz")


def archive_trials(path: Path) -> None:
    """Every trial behind ``sweep.json`` (per setting and gait set), gzipped beside it."""
    import gzip

    data = {p.stem: ea.read_json(p) for p in sorted(WORK.glob("*.json"))}
    with gzip.open(path, "wt", encoding="utf-8") as f:
        json.dump(data, f, sort_keys=True)


def cmd_search(args: argparse.Namespace) -> None:
    """CMA-ES from random starts on the chosen MuJoCo setting, each answer judged on ODE.

    The three-engine study's transfer protocol (``experiments/three_engines.py``: the
    optimizer study's ``study20-uniform`` command, 600 episodes, judged on
    ``holdout_seeds(0, 20)``) with the chosen env keywords laid in.
    """
    import three_engines as three

    from nao_walk_runs.cli import main as cli
    from nao_walk_runs.compare import collect_runs, read_comparison

    chosen = ea.read_json(args.out / "sweep.json")["chosen"]["mujoco"]
    kw = CANDIDATES[chosen][1]
    folder = WORK / f"search-{chosen}"
    if not (folder / "compare.json").exists():
        argv = three.search_argv("mujoco", args.seeds, folder, args.workers)
        rc = cli(argv + ["--env-kwargs", json.dumps(kw, sort_keys=True)])
    else:
        rc = cli(["compare", "--resume", str(folder), "--workers", str(args.workers),
                  "--no-progress"])  # fmt: skip
    if rc != 0:
        raise SystemExit(f"search: exit {rc}")
    runs = []
    for r in collect_runs(folder, read_comparison(folder)):
        best = ea.read_json(folder / "runs" / r["entry"] / f"seed{r['seed']}" / "best.json")
        judged = three.judge_one((best["normalized"], "{}", "ode"))
        runs.append({"run_seed": r["seed"], "answer": best["normalized"], "judged_ode": judged})
        print(f"seed {r['seed']}: ode {judged['success_rate']:.2f}", flush=True)
    ea.write_json(args.out / "search.json", {"setting": chosen, "env_kwargs": kw, "runs": runs})


def search_rows(out: Path) -> list[str]:
    """The calibrated search's answers on ODE beside searching on ODE and on MuJoCo."""
    from nao_walk_runs.conditions import wilson_interval as wil

    s = ea.read_json(out / "search.json")
    rows = {f"MuJoCo `{s['setting']}`": [r["judged_ode"] for r in s["runs"]]}
    tpath = ROOT / "docs" / "results" / "engines-ode" / "transfer.json"
    if tpath.exists():
        for r in ea.read_json(tpath)["runs"]:
            rows.setdefault(f"{r['search_engine']} (default)", []).append(r["judged"]["ode"])
    lines = [
        "| searched on | runs | runs that hold on ODE [95 %] | median distance on ODE (m) |",
        "|---|---|---|---|",
    ]
    figures: dict[str, tuple[float, float]] = {}
    for name, judged in rows.items():
        k = sum(j["success_rate"] >= 0.95 and j["distance_mean_m"] >= 3.0 for j in judged)
        lo, hi = wil(k, len(judged))
        med = float(np.median([j["distance_mean_m"] for j in judged]))
        lines.append(
            f"| {name} | {len(judged)} | {k}/{len(judged)} [{lo:.2f}, {hi:.2f}] | {med:.2f} |"
        )
        figures[name] = (k / len(judged), med)
    own = figures.get("ode (default)")
    if own is not None:
        rate, med = figures[next(iter(figures))]
        gap, dist = 100 * (own[0] - rate), own[1] - med
        met = gap <= 10 and abs(dist) <= 0.3
        lines += ["", f"Against searching on ODE itself: {gap:.0f} points fewer runs that hold, "
                  f"median distance {dist:.2f} m shorter: the goal is "
                  f"{'met' if met else 'missed'}."]  # fmt: skip
    return lines


def _row(name: str, c: dict) -> str:
    r, a = c["range"], c["all"]
    ci = r.get("spearman_ci95") or ["-", "-"]
    fa = r["fell_agreement_ci95"] or ["-", "-"]
    return (
        f"| {name} | {c['operating_range_gaits']} | {r['fell_agreement']} [{fa[0]}, {fa[1]}] "
        f"| {r.get('spearman_rho')} [{ci[0]}, {ci[1]}] | {r['distance_bias_m']} "
        f"| {a['fell_agreement']} | {a.get('spearman_rho')} | {c.get('score')} |"
    )


def cmd_report(args: argparse.Namespace) -> None:
    """``README.md`` of the sweep: candidates on the choice set, the chosen on the judging set."""
    s = ea.read_json(args.out / "sweep.json")
    head = (
        "| setting | gaits in range | fell agreement, range [95 %] | Spearman, range [95 %] "
        "| distance bias (m, range) | fell agreement, all | Spearman, all | score |\n"
        "|---|---|---|---|---|---|---|---|"
    )
    lines = [
        "# Calibrating PyBullet and MuJoCo to ODE as SimSpark runs it (issue 27 item 7)",
        "",
        __doc__.split("\n\n", 1)[1].split("    python")[0].strip(),
        "",
        "Judging engine: `ode` (the reference) for every number. Commands:",
        "",
        "    python experiments/calibration.py sweep --workers 1",
        "    python experiments/calibration.py report",
        "",
        "## The judging set (odd ids): the claim",
        "",
        head,
        *[_row(n, c) for n, c in s["judged"].items()],
        "",
        "Chosen on the choice set: "
        + ", ".join(f"{e}: `{n}`" for e, n in s["chosen"].items())
        + ". Goals on the operating range: fell agreement >= 0.95, Spearman >= 0.9.",
        "",
        "## Every candidate on the choice set (even ids)",
        "",
        head,
        *[_row(n, c) for n, c in s["candidates"].items()],
        "",
        "Settings (env keywords):",
        "",
        *[
            f"- `{n}`: `{json.dumps(c['env_kwargs'], sort_keys=True)}`"
            for n, c in s["candidates"].items()
        ],
    ]
    if (args.out / "search.json").exists():
        lines += [
            "",
            "## Search on the calibrated MuJoCo, judge on ODE",
            "",
            "CMA-ES from random starts, 600 episodes, each answer judged on 20 held-out seeds of",
            "ODE (a run holds: >= 19/20 without a fall and >= 3 m). Goal: within 10 points of",
            "the runs that hold when searching on ODE itself, median distance within 0.3 m.",
            "",
            *search_rows(args.out),
        ]
    (args.out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sw = sub.add_parser("sweep", help="walk, choose, judge")
    sw.add_argument("--workers", type=int, default=1)
    sw.add_argument("--only", nargs="*", default=None, help="engines to sweep (default: both)")
    se = sub.add_parser("search", help="CMA-ES on the chosen MuJoCo setting, judged on ODE")
    se.add_argument("--workers", type=int, default=1)
    se.add_argument("--seeds", type=int, default=10)
    rp = sub.add_parser("report", help="README.md from sweep.json")
    for p in (sw, se, rp):
        p.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    {"sweep": cmd_sweep, "search": cmd_search, "report": cmd_report}[args.cmd](args)


if __name__ == "__main__":
    main()
