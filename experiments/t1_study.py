"""Issue 29, item 4: a T1 gait from the project's optimizers, judged apart from the choice.

``T1Walk-v0`` (rcssservermj's Booster T1, in-process at the server's physics):
the paper's ES, CMA-ES and ngopt, :data:`SEEDS` each, :data:`BUDGET` training
episodes (K = 2 reset seeds per candidate, a fall charged :data:`ENV_KWARGS`'s
4 m: the Nao recipes' 2 m times the legs' ratio 2.07), every run from its
optimizer's own start (the ES, CMA-ES: the Nao's ``default-v0`` point of the
normalized box, i.e. its gait scaled to the T1's leg; ngopt: the box's centre).

- ``search``: the runs (resumable: a run folder is continued);
- ``validate``: every run's answer walks the ``validation`` set (flat, 20
  episodes); the shipped gait is chosen there (no fall first, then speed,
  :func:`nao_walk_runs.selection.choose`, which refuses claim-set evidence);
- ``claim``: the chosen gait on the claim sets ``claim1``-``claim3`` (20 each,
  60 episodes) under the card's conditions scaled to the T1
  (:data:`CONDITIONS`), in-process, and flat through the server itself
  (``engine="rcssservermj"``, no reset noise: the protocol sets no joint);
- ``stride``: the chosen gait with its ``alpha_max`` scaled by :data:`STRIDE_SCALES`,
  each on the ``validation`` set; the scale is chosen there by the same rule, and
  ``claim --gait stride`` claims on that gait (the Nao's trade-off of stride for
  speed, ``experiments/ode_gaits.py``);
- ``report``: ``docs/results/t1-study/`` (README, ``runs.jsonl``, the claims per
  episode ``claims.jsonl.gz``).

    python experiments/t1_study.py search --runs /work/runs/t1-study
    python experiments/t1_study.py validate --runs /work/runs/t1-study
    python experiments/t1_study.py claim --runs /work/runs/t1-study
    python experiments/t1_study.py stride60 --runs /work/runs/t1-study
    python experiments/t1_study.py claim --gait stride60 --runs /work/runs/t1-study
    python experiments/t1_study.py report --runs /work/runs/t1-study

``stride60`` is the second stride attempt (:data:`STRIDE60_SCALES`, 60 validation
episodes a scale, the rule of :func:`chosen_stride60`), claimed on the claim sets'
episodes :data:`FRESH`, which the first attempt's claims had not walked.
"""

from __future__ import annotations

import argparse
import gzip
import json
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from nao_walk_runs.atomic import atomic_write_bytes, atomic_write_text
from nao_walk_runs.cli import main as nao_walk
from nao_walk_runs.conditions import pooled_row, wilson_interval
from nao_walk_runs.driver import keeps_recommendation
from nao_walk_runs.evaluation import evaluate_action, set_seeds
from nao_walk_runs.selection import choose
from nao_walk_runs.task import named_seed

ENV_ID = "nao_walk_env:T1Walk-v0"
OPTIMIZERS = ("paper-es", "cma", "ngopt")
SEEDS = (0, 1, 2, 3, 4)
BUDGET = 1200
K = 2
ENV_KWARGS: dict[str, Any] = {"fall_penalty": 4.0}
OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "t1-study"
#: The Nao's pushes (0.5 N s) times the T1's mass over the Nao's (31.6 / 4.6 kg): the same
#: change of the torso's speed.
T1_PUSH = round(0.5 * 31.614 / 4.607, 2)
#: The card's conditions, scaled to the T1: name -> (env kwargs, what it is). No torque
#: draw: the Nao's 7-13 N m for every joint would cap the T1's 60 N m knees.
CONDITIONS: dict[str, tuple[dict[str, Any], str]] = {
    "flat": ({}, "flat floor, reset noise 0.01 rad"),
    "pushes": (
        {"push_impulse": T1_PUSH, "push_count": 3},
        f"3 pushes of {T1_PUSH} N s (the Nao's 0.5 N s at the T1's mass)",
    ),
    "physics": (
        {"randomize_friction": [0.6, 1.2], "randomize_mass": [0.9, 1.1]},
        "friction 0.6-1.2, masses x0.9-1.1 (no torque draw)",
    ),
    "long": ({"trial_seconds": 30.0}, "30 s on the flat floor (drift reported)"),
}
CLAIM_SETS = ("claim1", "claim2", "claim3")
EPISODES = 20
#: Scales of the chosen gait's stride (``alpha_max``) tried on the validation set.
STRIDE_SCALES = (1.0, 1.05, 1.1, 1.15, 1.2, 1.25, 1.3)
#: The goal: 59/60 claim episodes without a fall at 0.5 m/s or more, flat.
GOAL = (59, 60, 0.5)
#: The second stride attempt (``stride60``), stated before it ran: finer scales, each on
#: 60 validation episodes; chosen: the smallest scale with no fall in 60 whose speed is
#: the goal's plus :data:`SPEED_MARGIN`; claimed on episodes :data:`FRESH` of the claim
#: sets, which no gait had walked (the first attempt's claims used episodes 0-19).
STRIDE60_SCALES = (1.0, 1.025, 1.05, 1.075, 1.1, 1.125, 1.15)
STRIDE60_EPISODES = 60
SPEED_MARGIN = 0.01
FRESH = range(20, 40)


#: The studies: env id -> its optimizers, budget and report folder. ``T1Walk-v1`` (the
#: league's one-cycle command delay, where every ``T1Walk-v0`` gait falls) is searched
#: by CMA-ES alone, the one optimizer whose ``T1Walk-v0`` runs walked the validation set,
#: at 2,000 episodes a run (three first runs of 1,000 reached 0.06-0.27 m/s: two cores
#: buy one optimizer at the larger budget, not three at the smaller).
STUDIES: dict[str, dict[str, Any]] = {
    "T1Walk-v0": {"optimizers": OPTIMIZERS, "budget": BUDGET, "out": OUT},
    "T1Walk-v1": {"optimizers": ("cma",), "budget": 2000, "out": OUT.parent / "t1-study-v1",
                  "refine": {"seeds": (0, 1, 2), "sigma0": 0.1},
                  "steady": {"seeds": (0, 1), "sigma0": 0.1, "budget": 800,
                             "env_kwargs": {"trial_seconds": 20.0}}},
}
#: ``steady`` (a third stage, ``T1Walk-v1``): from the choice among the first two stages,
#: trained on 20 s trials (that choice fell in every 30 s claim episode); its runs join
#: the others on the (10 s) validation set; its choice is claimed on :data:`FRESH`.
#: ``refine`` (a second stage, ``T1Walk-v1``): CMA-ES again from the first stage's answer
#: chosen on validation (``sigma0`` smaller, the same budget); its runs join the first
#: stage's on the validation set, and one choice among all of them is claimed.
REFINE = "cma-refine"
#: The later stages, in order: command -> the label of its runs.
STAGES = {"refine": REFINE, "steady": "cma-steady"}
STUDY = STUDIES["T1Walk-v0"]


def run_dir(runs: Path, opt: str, seed: int) -> Path:
    return runs / f"{opt}-seed{seed}"


def optimize_argv(opt: str, seed: int, out: Path, *extra: str) -> list[str]:
    """The ``nao-walk optimize`` command line of one run (``extra``: more arguments)."""
    return [
        "optimize", "--env-id", ENV_ID.split(":")[-1], "--engine", "mujoco", "--optimizer", opt,
        "--env-kwargs", json.dumps(ENV_KWARGS), "--seeds-per-candidate", str(K),
        "--budget", str(STUDY["budget"]), "--seed", str(seed), "--holdout", "20", "--workers", "2",
        "--out", str(out), "--no-progress", *extra,
    ]  # fmt: skip


def cmd_search(args: argparse.Namespace) -> None:
    for opt in STUDY["optimizers"]:  # optimizer by optimizer: CMA-ES's runs first
        for seed in SEEDS:
            out = run_dir(args.runs, opt, seed)
            if (out / "summary.md").is_file():
                continue
            argv = ["optimize", "--resume", str(out), "--no-progress"]
            nao_walk(argv if (out / "config.json").is_file() else optimize_argv(opt, seed, out))


def cmd_refine(args: argparse.Namespace) -> None:
    """A later stage (``refine``, ``steady``): CMA-ES from the validation choice among the
    runs of the stages before it."""
    name = args.command
    cfg, label = STUDY[name], STAGES[name]
    before = [STAGES[k] for k in list(STAGES)[: list(STAGES).index(name)]]
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    pick = chosen([r for r in rows if r["optimizer"] in (*STUDY["optimizers"], *before)])
    start = args.runs / f"{name}-start.json"
    gait = {"normalized": pick["normalized"], "env_id": ENV_ID,
            "from": f"{pick['optimizer']} seed {pick['seed']}"}  # fmt: skip
    if not start.is_file():
        atomic_write_text(start, json.dumps(gait, indent=1))
    extra = ["--x0", str(start), "--options", json.dumps({"sigma0": cfg["sigma0"]})]
    if "budget" in cfg:
        extra += ["--budget", str(cfg["budget"])]
    if "env_kwargs" in cfg:
        extra += ["--env-kwargs", json.dumps({**ENV_KWARGS, **cfg["env_kwargs"]})]
    for seed in cfg["seeds"]:
        out = run_dir(args.runs, label, seed)
        if (out / "summary.md").is_file():
            continue
        resume = ["optimize", "--resume", str(out), "--no-progress"]
        argv = optimize_argv("cma", seed, out, *extra)
        nao_walk(resume if (out / "config.json").is_file() else argv)


def _best(out: Path) -> list[float]:
    """The run's answer: its final recommendation, or its start where the run's rule
    keeps that (:func:`~nao_walk_runs.driver.keeps_recommendation`, applied here to the
    run's held-out records: runs made before the rule put falls first have a
    ``best.json`` that kept a start falling in every episode over answers that did not).
    """
    lines = (out / "holdout.jsonl").read_text(encoding="utf-8").splitlines()
    recs = [json.loads(line) for line in lines]
    final = [r for r in recs if r.get("final") and r.get("of") is None][-1]
    starts = [r for r in recs if r.get("of") == "start"]
    if starts and not keeps_recommendation(final, starts[-1]):
        return starts[-1]["normalized"]
    return final["normalized"]


def _holdout(out: Path) -> dict[str, Any]:
    """The held-out evaluation of the run's recommendation (its own held-out seeds).

    ``holdout.jsonl`` holds the search's answer and then its start on the same seeds;
    the recommendation (``best.json``) is whichever the run kept.
    """
    best = _best(out)
    lines = (out / "holdout.jsonl").read_text(encoding="utf-8").splitlines()
    recs = [json.loads(line) for line in lines]
    return [r for r in recs if r.get("normalized") == best][-1]


def walk(
    x: Sequence[float], kwargs: Mapping[str, Any], label: str | int, n: int,
    episodes: Sequence[int] | None = None,
) -> dict:
    """One gait on one evaluation set: its record (summary and per-episode rows).

    ``episodes``: which episodes of the named set ``label`` (default: its first ``n``).
    """
    if episodes is None:
        seeds = set_seeds(label, n)
    else:
        seeds = [named_seed(str(label), j) for j in episodes]
    rec = evaluate_action(x, dict(kwargs), seeds, env_id=ENV_ID, workers=2)
    return {"set": label, **rec}


def _runs(args: argparse.Namespace) -> list[tuple[str, int]]:
    """(optimizer, seed) of the study's runs: the first stage's, then any refine runs."""
    runs = [(opt, seed) for opt in STUDY["optimizers"] for seed in SEEDS]
    for name, label in STAGES.items():
        seeds = STUDY.get(name, {}).get("seeds", ())
        if seeds and all((run_dir(args.runs, label, s) / "summary.md").is_file() for s in seeds):
            runs += [(label, s) for s in seeds]
    return runs


def cmd_validate(args: argparse.Namespace) -> None:
    rows = []
    for opt, seed in _runs(args):
        out = run_dir(args.runs, opt, seed)
        x = _best(out)
        val = walk(x, {}, "validation", EPISODES)
        rows.append({"optimizer": opt, "seed": seed, "normalized": x,
                     "holdout": _strip(_holdout(out)), "validation": val})  # fmt: skip
        print(opt, seed, val["success_rate"], val["speed_mean_mps"], flush=True)
    atomic_write_text(args.runs / "validation.json", json.dumps(rows))


def _strip(rec: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rec.items() if k != "per_episode"}


def chosen(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The run whose answer walks the validation set best: no fall first, then speed."""
    scores = {i: (r["validation"]["success_rate"], r["validation"]["speed_mean_mps"])
              for i, r in enumerate(rows)}  # fmt: skip
    seeds = [e["reset_seed"] for r in rows for e in r["validation"]["per_episode"]]
    i = choose(scores, labels=["validation"], reset_seeds=seeds, what="the T1 gait")
    return rows[i]


def scaled_stride(x: Sequence[float], scale: float) -> list[float]:
    """The normalized gait ``x`` with its ``alpha_max`` times ``scale`` (T1 bounds)."""
    from nao_walk_env.params import PARAM_INDEX, decode, encode
    from nao_walk_env.robots import T1

    lo, hi = T1.param_bounds
    p = decode(x, lo, hi).copy()
    p[PARAM_INDEX["alpha_max"]] *= scale
    return [float(v) for v in encode(p, lo, hi)]


def chosen_stride60(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The second attempt's scale: no fall in 60, then the smallest reaching goal + margin.

    With no scale reaching it, the fastest without a fall.
    """
    target = GOAL[2] + SPEED_MARGIN

    def key(v: Mapping[str, Any]) -> tuple:
        ok, speed = v["success_rate"] == 1.0, v["speed_mean_mps"]
        return (ok, ok and speed >= target, -v["scale"] if speed >= target else speed)

    scores = {i: {**r["validation"], "scale": r["stride_scale"]} for i, r in enumerate(rows)}
    seeds = [e["reset_seed"] for r in rows for e in r["validation"]["per_episode"]]
    return rows[choose(scores, key, labels=["validation"], reset_seeds=seeds,
                       what="the stride scale")]  # fmt: skip


def cmd_stride(args: argparse.Namespace) -> None:
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    pick = chosen(rows)
    second = args.command == "stride60"
    scales, n = (STRIDE60_SCALES, STRIDE60_EPISODES) if second else (STRIDE_SCALES, EPISODES)
    path = args.runs / ("stride60.json" if second else "stride.json")
    out = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else []
    for scale in scales[len(out):]:  # resumable: one scale a line
        x = scaled_stride(pick["normalized"], scale)
        val = walk(x, {}, "validation", n)
        out.append({"optimizer": pick["optimizer"], "seed": pick["seed"], "stride_scale": scale,
                    "normalized": x, "validation": val})  # fmt: skip
        print(scale, val["success_rate"], val["speed_mean_mps"], flush=True)
        atomic_write_text(path, json.dumps(out))


def chosen_long(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """A steady gait: the most 30 s validation episodes without a fall, then 10 s speed."""
    scores = {i: (r["long"]["success_rate"], r["validation"]["speed_mean_mps"])
              for i, r in enumerate(rows)}  # fmt: skip
    seeds = [e["reset_seed"] for r in rows for k in ("long", "validation")
             for e in r[k]["per_episode"]]  # fmt: skip
    return rows[choose(scores, labels=["validation"], reset_seeds=seeds, what="a steady gait")]


#: ``claim --gait G``: (the rows it is chosen from, the rule, the claim episodes, file tag).
GAITS = {
    "run": ("validation.json", chosen, range(EPISODES), ""),
    "stride": ("stride.json", chosen, range(EPISODES), "-stride"),
    "stride60": ("stride60.json", chosen_stride60, FRESH, "-stride60"),
    # T1Walk-v1's third stage: the choice among every stage's runs, on fresh claim episodes
    "steady": ("validation.json", chosen, FRESH, "-steady"),
    # ... or the steadiest of the later stages' answers on 30 s validation trials
    "steady-long": ("steady-long.json", chosen_long, FRESH, "-steady"),
}


def cmd_claim(args: argparse.Namespace) -> None:
    name, rule, episodes, tag = GAITS[args.gait]
    rows = json.loads((args.runs / name).read_text(encoding="utf-8"))
    pick = rule(rows)
    x = pick["normalized"]
    claims: list[dict[str, Any]] = []
    for cond, (kw, _) in CONDITIONS.items():
        for s in CLAIM_SETS:
            rec = walk(x, kw, s, EPISODES, episodes)
            claims.append({"condition": cond, "engine": "mujoco", **rec})
    server = {"engine": "rcssservermj", "reset_noise": 0.0}
    for s in CLAIM_SETS[: args.server_sets]:
        claims.append({"condition": "flat-no-noise", "engine": "rcssservermj",
                       **walk(x, server, s, EPISODES, episodes)})  # fmt: skip
        claims.append({"condition": "flat-no-noise", "engine": "mujoco",
                       **walk(x, {"reset_noise": 0.0}, s, EPISODES, episodes)})  # fmt: skip
    data = "".join(json.dumps(c) + "\n" for c in claims).encode("utf-8")
    atomic_write_bytes(args.runs / f"claims{tag}.jsonl.gz", gzip.compress(data, 9, mtime=0))
    gait = {"optimizer": pick["optimizer"], "seed": pick["seed"], "normalized": x,
            "stride_scale": pick.get("stride_scale", 1.0), "env_id": ENV_ID,
            "env_kwargs": {"engine": "mujoco"}}  # fmt: skip
    atomic_write_text(args.runs / f"chosen{tag}.json", json.dumps(gait, indent=1))


def _group(claims: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """(condition, engine) -> the row pooled over its claim sets."""
    by: dict[tuple[str, str], dict[str, list]] = {}
    for c in claims:
        by.setdefault((c["condition"], c["engine"]), {})[c["set"]] = c["per_episode"]
    return {key: pooled_row(per) for key, per in by.items()}


def run_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The runs' table: held-out (their own seeds) and validation, per optimizer and seed."""
    out = ["| optimizer | seed | held-out: no fall | held-out: m/s | validation: no fall | "
           "validation: m/s |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        h, v = r["holdout"], r["validation"]
        out.append(
            f"| {r['optimizer']} | {r['seed']} | {round(20 * h['success_rate'])}/20 | "
            f"{h['speed_mean_mps']:.3f} | {round(EPISODES * v['success_rate'])}/{EPISODES} | "
            f"{v['speed_mean_mps']:.3f} |"
        )
    return out


def per_optimizer_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Per optimizer: runs whose answer walks all 20 validation episodes, median no-fall count."""
    out = ["| optimizer | runs | runs 20/20 on validation | median no-fall (of 20) | "
           "median speed (m/s) |", "|---|---|---|---|---|"]  # fmt: skip
    for opt in STUDY["optimizers"]:
        mine = [r["validation"] for r in rows if r["optimizer"] == opt]
        ok = [round(EPISODES * v["success_rate"]) for v in mine]
        out.append(
            f"| {opt} | {len(mine)} | {sum(k == EPISODES for k in ok)} | "
            f"{statistics.median(ok):g} | "
            f"{statistics.median(v['speed_mean_mps'] for v in mine):.3f} |"
        )
    return out


def claim_lines(claims: Sequence[Mapping[str, Any]]) -> list[str]:
    """The chosen gait's claim rows: no falls (Wilson 95 %), speed, drift, per engine."""
    out = ["| condition | judged on | no fall | 95 % | m/s | 95 % | mean abs drift (m) |",
           "|---|---|---|---|---|---|---|"]  # fmt: skip
    for (cond, engine), row in _group(claims).items():
        k, n = row["no_fall"], row["episodes"]
        lo, hi = wilson_interval(k, n)
        v_lo, v_hi = row["speed_ci95"]
        what = CONDITIONS.get(cond, ({}, "flat, no reset noise (the protocol sets no joint)"))[1]
        out.append(
            f"| {cond}: {what} | {engine} | {k}/{n} | {lo:.2f}-{hi:.2f} | "
            f"{row['speed_mean_mps']:.3f} | {v_lo:.3f}-{v_hi:.3f} | "
            f"{row['abs_drift_mean_m']:.2f} |"
        )
    return out


NAO_CARD = OUT.parent / "claim-cards" / "pybullet-default.json.gz"


def nao_lines() -> list[str]:
    """The Nao's shipped ``default`` on the same claim sets (its committed card, PyBullet)."""
    card = json.loads(gzip.decompress(NAO_CARD.read_bytes()))["gaits"]["default"]["card"]
    out = ["| condition (the Nao's) | judged on | no fall | m/s | mean abs drift (m) |",
           "|---|---|---|---|---|"]  # fmt: skip
    for cond in ("flat", "pushes", "physics", "long"):
        r = card[cond]
        out.append(f"| {cond} | pybullet | {r['no_fall']}/{r['episodes']} | "
                   f"{r['speed_mean_mps']:.3f} | {r['abs_drift_mean_m']:.2f} |")  # fmt: skip
    return out


def _physical(x: Sequence[float]) -> dict[str, float]:
    from nao_walk_env.params import as_dict, decode
    from nao_walk_env.robots import T1

    return {k: round(v, 4) for k, v in as_dict(decode(x, *T1.param_bounds)).items()}


def verdict(claims: Sequence[Mapping[str, Any]]) -> str:
    """Whether the chosen gait meets :data:`GOAL` on the flat claim sets, in-process."""
    row = _group(claims)[("flat", "mujoco")]
    k, n = row["no_fall"], row["episodes"]
    speed, (v_lo, v_hi) = row["speed_mean_mps"], row["speed_ci95"]
    lo, hi = wilson_interval(k, n)
    need_k, need_n, need_v = GOAL
    # the count as the issue states it, and the speed's 95 % interval above the target
    met = k * need_n >= need_k * n and v_lo >= need_v
    rate = (
        "" if lo >= need_k / need_n else
        f"; the no-fall rate's 95 % interval ({lo:.2f}-{hi:.2f}) does not by itself clear "
        f"{need_k}/{need_n}: {n} episodes cannot show so high a rate"
    )  # fmt: skip
    return (
        f"Goal ({need_k}/{need_n} flat claim episodes without a fall at >= {need_v} m/s): "
        f"{'met' if met else 'not met'}, {k}/{n} at {speed:.3f} m/s (95 % {v_lo:.3f}-"
        f"{v_hi:.3f}; in-process){rate}."
    )


def _claims(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in gzip.decompress(path.read_bytes()).decode().splitlines()]


def stride_lines(rows: Sequence[Mapping[str, Any]], n: int = EPISODES) -> list[str]:
    """The stride scales of the chosen gait on the validation set (``n`` episodes each)."""
    out = ["| stride scale | validation: no fall | validation: m/s |", "|---|---|---|"]
    for r in rows:
        v = r["validation"]
        out.append(f"| x{r['stride_scale']:g} | {round(n * v['success_rate'])}/{n} "
                   f"| {v['speed_mean_mps']:.3f} |")  # fmt: skip
    return out


def _publish_stride(args: argparse.Namespace, name: str) -> tuple[list, dict, list]:
    """A stride attempt's scales, chosen gait and claims (``name``: ``stride``, ``stride60``),
    copied to the report folder: ``<name>.jsonl``, ``chosen-<name>.json``, its claims."""
    rows = json.loads((args.runs / f"{name}.json").read_text(encoding="utf-8"))
    pick = json.loads((args.runs / f"chosen-{name}.json").read_text(encoding="utf-8"))
    blob = (args.runs / f"claims-{name}.jsonl.gz").read_bytes()
    atomic_write_bytes(args.out / f"claims-{name}.jsonl.gz", blob)
    atomic_write_text(args.out / f"{name}.jsonl", "".join(
        json.dumps({**r, "validation": _strip(r["validation"])}) + "\n" for r in rows))
    atomic_write_text(args.out / f"chosen-{name}.json", json.dumps(pick, indent=1) + "\n")
    return rows, pick, _claims(args.runs / f"claims-{name}.jsonl.gz")


def stride_section(args: argparse.Namespace) -> list[str]:
    """The stride-scaled gait: its scale chosen on validation, its claims."""
    rows, pick, claims = _publish_stride(args, "stride")
    return [
        f"## A faster variant: the stride x{pick['stride_scale']:g}, chosen on validation", "",
        "The chosen gait's stride (`alpha_max`) scaled, each scale on the `validation` set "
        "(`experiments/t1_study.py stride`); the scale chosen by the same rule (no fall, "
        "then speed), then claimed on `claim1`-`claim3`:", "", *stride_lines(rows), "",
        *claim_lines(claims), "", verdict(claims), "",
        "Its gait: `chosen-stride.json`; its claim episodes: `claims-stride.jsonl.gz`. Twenty "
        "validation episodes did not tell 20/20 (Wilson 95 % from 0.84) from the 53/60 the "
        "claim sets show: a choice this close to the edge needs a larger validation set.", "",
    ]  # fmt: skip


def stride60_section(args: argparse.Namespace) -> list[str]:
    """The second stride attempt: 60 validation episodes a scale, claims on fresh episodes."""
    rows, pick, claims = _publish_stride(args, "stride60")
    target = GOAL[2] + SPEED_MARGIN
    return [
        f"## The second stride attempt: x{pick['stride_scale']:g}, chosen on 60 validation "
        "episodes", "",
        "Its rule was written before it ran (`experiments/t1_study.py stride60`): scales "
        f"{', '.join(f'x{v:g}' for v in STRIDE60_SCALES)} of the chosen gait's stride, each "
        f"on {STRIDE60_EPISODES} `validation` episodes; chosen: the smallest scale with no "
        f"fall whose speed is at least {target:g} m/s (the goal plus {SPEED_MARGIN:g} m/s). "
        f"It is claimed on episodes {FRESH.start}-{FRESH.stop - 1} of `claim1`-`claim3`, "
        "which no gait had walked: the first attempt's claims (above) used episodes "
        f"0-{EPISODES - 1}, and this attempt was made because that one fell short, so its "
        "claims had to be on seeds it never saw. The margin and the finer scales were set "
        "knowing the first attempt's 20-episode validation table; nothing of the claim sets "
        "went into them beyond that the x1.2 fell short.", "",
        *stride_lines(rows, STRIDE60_EPISODES), "", *claim_lines(claims), "", verdict(claims),
        "", "Its gait: `chosen-stride60.json`; the scales' validation summaries: "
        "`stride60.jsonl`; its claim episodes: `claims-stride60.jsonl.gz`. Play it on a "
        "running server: `nao-walk play docs/results/t1-study/chosen-stride60.json --port "
        "60000 --team MyTeam --unum 3`.", "",
    ]  # fmt: skip


def cmd_transfer(args: argparse.Namespace) -> None:
    """``T1Walk-v0``'s gaits (its runs' answers, its shipped gait) on this study's env."""
    v0 = STUDIES["T1Walk-v0"]["out"]
    rows = [json.loads(line) for line in (v0 / "runs.jsonl").read_text("utf-8").splitlines()]
    shipped = json.loads((v0 / "chosen-stride60.json").read_text(encoding="utf-8"))
    gaits = [(f"{r['optimizer']} seed {r['seed']}", r["normalized"]) for r in rows]
    gaits.append((f"shipped (stride x{shipped['stride_scale']:g})", shipped["normalized"]))
    out = []
    for name, x in gaits:
        val = walk(x, {}, "validation", EPISODES)
        out.append({"gait": name, "normalized": x, "validation": _strip(val)})
        print(name, val["success_rate"], val["speed_mean_mps"], flush=True)
    atomic_write_text(args.runs / "transfer.json", json.dumps(out))


def transfer_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """``T1Walk-v0``'s gaits on the validation set of this study's env."""
    out = ["| `T1Walk-v0` gait | validation: no fall | m/s until the end or the fall |",
           "|---|---|---|"]  # fmt: skip
    for r in rows:
        v = r["validation"]
        out.append(f"| {r['gait']} | {round(EPISODES * v['success_rate'])}/{EPISODES} | "
                   f"{v['speed_mean_mps']:.3f} |")  # fmt: skip
    return out


def refine_lines(args: argparse.Namespace) -> list[str]:
    """The second stage's paragraph, if it ran."""
    path = args.runs / "refine-start.json"
    if not path.is_file():
        return []
    cfg, start = STUDY["refine"], json.loads(path.read_text(encoding="utf-8"))
    atomic_write_text(args.out / "refine-start.json", json.dumps(start, indent=1) + "\n")
    return [
        f"A second stage (`refine`, rows `{REFINE}`): CMA-ES from the first stage's answer "
        f"chosen on validation ({start['from']}, `refine-start.json`), sigma0 "
        f"{cfg['sigma0']}, {len(cfg['seeds'])} seeds x {STUDY['budget']:,} episodes; its "
        "runs join the first stage's on the validation set, and one choice among them all "
        "is claimed.", "",
    ]


def cmd_steady_long(args: argparse.Namespace) -> None:
    """The refine and steady runs' answers on 30 s trials of the validation set (no choice)."""
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    out = []
    for r in rows:
        if r["optimizer"] in STAGES.values():
            val = walk(r["normalized"], CONDITIONS["long"][0], "validation", EPISODES)
            out.append({"optimizer": r["optimizer"], "seed": r["seed"], "normalized":
                        r["normalized"], "long": val, "validation": r["validation"]})
            print(r["optimizer"], r["seed"], val["success_rate"], flush=True)
    atomic_write_text(args.runs / "steady-long.json", json.dumps(out))


def _long_lines(args: argparse.Namespace) -> list[str]:
    path = args.runs / "steady-long.json"
    if not path.is_file():
        return []
    rows = json.loads(path.read_text(encoding="utf-8"))
    slim = [{**r, "long": _strip(r["long"]), "validation": _strip(r["validation"])} for r in rows]
    atomic_write_text(args.out / "steady-long.json", json.dumps(slim, indent=1) + "\n")
    out = ["On 30 s trials of the validation set (reported, not chosen on; "
           "`steady-long.json`):", "", "| run | 30 s: no fall | m/s |", "|---|---|---|"]
    for r in rows:
        v = r["long"]
        k = round(EPISODES * v["success_rate"])
        out.append(f"| {r['optimizer']} seed {r['seed']} | {k}/{EPISODES} | "
                   f"{v['speed_mean_mps']:.3f} |")  # fmt: skip
    return [*out, ""]


def steady_lines(args: argparse.Namespace, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The third stage's paragraph and, if its choice was claimed, its claims."""
    path = args.runs / "steady-start.json"
    if not path.is_file():
        return []
    cfg, start = STUDY["steady"], json.loads(path.read_text(encoding="utf-8"))
    atomic_write_text(args.out / "steady-start.json", json.dumps(start, indent=1) + "\n")
    pick = chosen(rows)
    out = [
        f"## A third stage: trained on {cfg['env_kwargs']['trial_seconds']:g} s trials", "",
        f"The gait above fell in every 30 s claim episode. `steady` (rows `{STAGES['steady']}`):"
        f" CMA-ES from it ({start['from']}, `steady-start.json`), sigma0 {cfg['sigma0']}, "
        f"{len(cfg['seeds'])} seeds x {cfg['budget']:,} episodes of "
        f"{cfg['env_kwargs']['trial_seconds']:g} s; its runs join the table above on the "
        f"(10 s) validation set. The choice among all of them: {pick['optimizer']} seed "
        f"{pick['seed']}.", "",
    ]  # fmt: skip
    out += _long_lines(args)
    claims_path = args.runs / "claims-steady.jsonl.gz"
    if not claims_path.is_file():
        return [*out, "That choice is the gait claimed above: no new claim.", ""]
    claims = _claims(claims_path)
    steady = json.loads((args.runs / "chosen-steady.json").read_text(encoding="utf-8"))
    atomic_write_bytes(args.out / "claims-steady.jsonl.gz", claims_path.read_bytes())
    atomic_write_text(args.out / "chosen-steady.json", json.dumps(steady, indent=1) + "\n")
    return [
        *out, "That choice is the gait claimed above. A steady gait instead, chosen on the "
        "validation set's 30 s trials (most without a fall, then the 10 s speed; a rule "
        "set after the 30 s claims above had failed): "
        f"{steady['optimizer']} seed {steady['seed']}. Claimed on episodes "
        f"{FRESH.start}-{FRESH.stop - 1} of `claim1`-`claim3`, which no gait had walked "
        "(`claims-steady.jsonl.gz`, `chosen-steady.json`):", "",
        *claim_lines(claims), "", verdict(claims), "",
    ]  # fmt: skip


def cmd_report_v1(args: argparse.Namespace) -> None:
    """The ``T1Walk-v1`` study's page: the v0 gaits' transfer, the runs, the claims."""
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    transfer = json.loads((args.runs / "transfer.json").read_text(encoding="utf-8"))
    blob = (args.runs / "claims.jsonl.gz").read_bytes()
    claims = [json.loads(line) for line in gzip.decompress(blob).decode().splitlines()]
    pick = json.loads((args.runs / "chosen.json").read_text(encoding="utf-8"))
    args.out.mkdir(parents=True, exist_ok=True)
    runs = "".join(json.dumps({k: r[k] for k in ("optimizer", "seed", "normalized", "holdout")}
                              | {"validation": _strip(r["validation"])}) + "\n" for r in rows)
    atomic_write_text(args.out / "runs.jsonl", runs)
    atomic_write_text(args.out / "transfer.json", json.dumps(transfer, indent=1) + "\n")
    atomic_write_bytes(args.out / "claims.jsonl.gz", blob)
    atomic_write_text(args.out / "chosen.json", json.dumps(pick, indent=1) + "\n")
    lines = [
        "# The T1 with the league's timing: `T1Walk-v1` (issue 29)", "",
        "rcssservermj plays games in its parallel loop: a command acts one 20 ms cycle "
        "after the percept it answers (`--sequential`, which `T1Walk-v0` and its server "
        "trials use, has no such delay). `T1Walk-v1` delays every command by one cycle "
        "in-process (`command_delay` 1) and runs the parallel loop through the server. "
        "Judging engine in every row.", "",
        "## `T1Walk-v0`'s gaits under the delay (MuJoCo in-process)", "",
        *transfer_lines(transfer), "",
        f"## The search: CMA-ES, {len(SEEDS)} seeds x {STUDY['budget']:,} episodes", "",
        f"K = {K}, a fall charged {ENV_KWARGS['fall_penalty']} m, from `T1Walk-v0`'s start "
        "(the Nao's `default-v0` scaled), which falls in every episode here. A run's answer "
        "is its final recommendation unless the keep-start rule (falls first, then speed) "
        "keeps the start. Chosen on the `validation` set (no fall "
        f"first, then speed); claimed on `claim1`-`claim3` ({EPISODES} each).", "",
        *refine_lines(args), *run_lines(rows), "",
        f"## The chosen gait: {pick['optimizer']} seed {pick['seed']}", "",
        "```json", json.dumps(_physical(pick["normalized"])), "```", "",
        *claim_lines(claims), "", verdict(claims), "", *steady_lines(args, rows),
        "Data: `transfer.json`, `runs.jsonl`, `claims.jsonl.gz` (per episode), `chosen.json`. "
        "Commands: `python experiments/t1_study.py search|transfer|validate|refine|validate|"
        "claim|steady|validate|steady-long|claim --gait steady-long|report "
        "--env-id T1Walk-v1 --runs RUNS`. Play the gait on a server in its default loop "
        "(`rcssservermj --sync --no-realtime`, or real time as in a game): `nao-walk play "
        "docs/results/t1-study-v1/chosen.json --port 60000 --team MyTeam --unum 3`.", "",
    ]  # fmt: skip
    atomic_write_text(args.out / "README.md", "\n".join(lines))


def cmd_report(args: argparse.Namespace) -> None:
    if args.env_id == "T1Walk-v1":
        return cmd_report_v1(args)
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    blob = (args.runs / "claims.jsonl.gz").read_bytes()
    claims = [json.loads(line) for line in gzip.decompress(blob).decode("utf-8").splitlines()]
    pick = json.loads((args.runs / "chosen.json").read_text(encoding="utf-8"))
    args.out.mkdir(parents=True, exist_ok=True)
    runs = "".join(json.dumps({k: r[k] for k in ("optimizer", "seed", "normalized", "holdout")}
                              | {"validation": _strip(r["validation"])}) + "\n" for r in rows)
    atomic_write_text(args.out / "runs.jsonl", runs)
    atomic_write_bytes(args.out / "claims.jsonl.gz", blob)
    atomic_write_text(args.out / "chosen.json", json.dumps(pick, indent=1) + "\n")
    lines = [
        "# A T1 gait from the project's optimizers (issue 29)", "",
        "`T1Walk-v0` (rcssservermj's Booster T1, in-process at the server's physics; "
        "`experiments/t1_study.py`): the paper's ES, CMA-ES and ngopt, "
        f"{len(SEEDS)} seeds each, {BUDGET} training episodes (K = {K}), a fall charged "
        f"{ENV_KWARGS['fall_penalty']} m. A run's answer: its final recommendation unless "
        "the keep-start rule (falls first, then speed) keeps its start. Chosen on the "
        f"`validation` set (flat, {EPISODES} "
        "episodes: no fall first, then speed); claimed on `claim1`-`claim3` "
        f"({EPISODES} each), which no choice touched. Judging engine in every row.", "",
        "**The shipped gait** is the second stride attempt's (below, `chosen-stride60.json`): "
        + verdict(_claims(args.runs / "claims-stride60.jsonl.gz")), "",
        "## The runs (judged on mujoco, in-process)", "", *run_lines(rows), "",
        *per_optimizer_lines(rows), "",
        f"## The chosen gait: {pick['optimizer']} seed {pick['seed']}", "",
        "```json", json.dumps(_physical(pick["normalized"])), "```", "",
        *claim_lines(claims), "", verdict(claims), "", *stride_section(args),
        *stride60_section(args),
        "Beside them, the Nao's shipped `default` on the same claim sets (pushes of 0.5 N s, "
        "physics with torque 7-13 N m; `docs/results/claim-cards/`):", "", *nao_lines(), "",
        "Data: `runs.jsonl` (every run's answer, held-out and validation summaries), "
        "`claims.jsonl.gz` (the chosen run's claim episodes), `chosen.json` (its gait). "
        "The commands that made them: `python experiments/t1_study.py search|validate|stride|"
        "stride60|claim [--gait stride|stride60]|report --runs RUNS`; the one that plays the "
        "shipped gait (the second stride attempt's) on a running server as player 3 of a "
        "team: `nao-walk play docs/results/t1-study/chosen-stride60.json --port 60000 "
        "--team MyTeam --unum 3`.", "",
    ]  # fmt: skip
    atomic_write_text(args.out / "README.md", "\n".join(lines))


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("command",
                    choices=("search", "transfer", "refine", "steady", "steady-long",
                             "validate", "stride",
                             "stride60",
                             "claim", "report"))
    ap.add_argument("--gait", choices=tuple(GAITS), default="run",
                    help="claim: the chosen run's answer, or a stride-scaled gait")
    ap.add_argument("--env-id", choices=tuple(STUDIES), default="T1Walk-v0")
    ap.add_argument("--runs", type=Path, default=Path("runs/t1-study"))
    ap.add_argument("--out", type=Path, default=None, help="default: the study's report folder")
    ap.add_argument("--server-sets", type=int, default=3, help="claim sets walked via the server")
    args = ap.parse_args(argv)
    global ENV_ID, STUDY
    ENV_ID, STUDY = f"nao_walk_env:{args.env_id}", STUDIES[args.env_id]
    args.out = args.out or STUDY["out"]
    {"search": cmd_search, "transfer": cmd_transfer, "refine": cmd_refine, "steady": cmd_refine,
     "steady-long": cmd_steady_long,
     "validate": cmd_validate,
     "stride": cmd_stride, "stride60": cmd_stride, "claim": cmd_claim,
     "report": cmd_report}[args.command](args)  # fmt: skip


if __name__ == "__main__":
    main()
