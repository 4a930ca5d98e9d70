"""Issue 29: a T1 gait for the league's game loop, with the PD in the server's motors.

``T1Walk-v2`` (:mod:`nao_walk_env.t1_walk_v2`): commands one cycle late, as in
rcssservermj's parallel loop (``T1Walk-v1``), with the paper's PD sent as the
server's motor command ``(q*, dq, kp, kd, 0)`` instead of a velocity. Its
stages, each rule stated here before it ran:

- ``lookahead``: the shipped ``T1Walk-v0`` gait (``docs/results/t1-study/
  chosen-stride60.json``, its stride x1.075) with ``target_lookahead`` in
  :data:`LOOKAHEADS`, each on :data:`N_VAL` validation episodes; chosen: no
  fall first, then speed (:func:`nao_walk_runs.selection.choose`);
- ``search``: CMA-ES from that gait at that lookahead, ``sigma0`` 0.1,
  :data:`SEEDS` x :data:`BUDGET` episodes (K = 2, a fall charged 4 m);
- ``robust``: CMA-ES from the validation choice among the transfer and the
  search's answers, with falls made dear (:data:`ROBUST`: K = 4 episodes a
  candidate, a fall charged 10 m, ``sigma0`` 0.05): the search's objective pays
  4 m for a fall in K = 2, less than 0.1 m/s more buys over 10 s, and its
  answers fell in 2-3 of 20 held-out episodes;
- ``compare``: the issue's comparison on this env, every run from its
  optimizer's own start as in ``T1Walk-v0``'s study: the paper's ES, CMA-ES and
  ngopt, :data:`COMPARE_SEEDS` each, :data:`COMPARE_BUDGET` episodes, at that
  lookahead;
- ``validate``: the transferred gait and every run's answer (both stages) on
  the same :data:`N_VAL` validation episodes;
- ``claim``: the choice among them (the same rule) on episodes :data:`CLAIM_EPISODES`
  of ``claim1``-``claim3``, which no gait of any T1 study had walked, under the
  T1 card's conditions in-process and flat through the server's parallel loop;
- ``claim-more``: the claimed gait, unchanged, on :data:`MORE_EPISODES` more flat
  episodes of each claim set (in-process): 60 episodes cannot show a no-fall
  rate of 59/60 (60/60's Wilson interval starts at 0.94); the rate is shown when
  the Wilson 95 % interval of all the flat in-process claim episodes starts
  above 59/60 (0 falls in 300 do: 0.987);
- ``report``: ``docs/results/t1-study-v2/``.

    python experiments/t1_study_v2.py lookahead --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py search --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py validate --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py robust --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py compare --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py validate --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py claim --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py claim-more --runs /work/runs/t1-study-v2
    python experiments/t1_study_v2.py report --runs /work/runs/t1-study-v2
"""

from __future__ import annotations

import argparse
import gzip
import json
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import t1_study as v0

from nao_walk_runs.atomic import atomic_write_bytes, atomic_write_text
from nao_walk_runs.cli import main as nao_walk
from nao_walk_runs.conditions import wilson_interval
from nao_walk_runs.selection import choose

ENV_ID = "nao_walk_env:T1Walk-v2"
OUT = v0.OUT.parent / "t1-study-v2"
SHIPPED_V0 = v0.OUT / "chosen-stride60.json"
#: Cycles of ``target_lookahead`` tried with the transferred gait.
LOOKAHEADS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Validation episodes per gait (the stride60 attempt's 60).
N_VAL = 60
SEEDS = (0, 1, 2)
BUDGET = 2000
SIGMA0 = 0.1
#: The robust stage: its seeds and its search's settings.
ROBUST_SEEDS = (0, 1)
ROBUST: dict[str, Any] = {"seeds_per_candidate": 4, "fall_penalty": 10.0, "sigma0": 0.05,
                          "budget": 2000}  # fmt: skip
#: The comparison from scratch: ``T1Walk-v0``'s optimizers, seeds and budget.
COMPARE_OPTIMIZERS = v0.OPTIMIZERS
COMPARE_SEEDS = v0.SEEDS
COMPARE_BUDGET = v0.BUDGET
#: Episodes of each claim set: 0-19 and 20-39 were walked by the earlier T1 claims.
CLAIM_EPISODES = range(40, 60)
#: ``claim-more``'s episodes of each claim set: 80 each, 240 in all, none walked before.
MORE_EPISODES = range(60, 140)


def _use_v2() -> None:
    """Point the shared helpers of :mod:`t1_study` (``walk``, the search's argv) at v2."""
    v0.ENV_ID = ENV_ID
    v0.STUDY = {"optimizers": ("cma",), "budget": BUDGET, "out": OUT}


def transferred() -> list[float]:
    """The shipped ``T1Walk-v0`` gait, its stride scaled as shipped (normalized)."""
    g = json.loads(SHIPPED_V0.read_text(encoding="utf-8"))
    return v0.scaled_stride(g["normalized"], g["stride_scale"])


def _pick(rows: Sequence[Mapping[str, Any]], what: str) -> Mapping[str, Any]:
    """No fall first, then speed, on the validation records of ``rows``."""
    scores = {i: (r["validation"]["success_rate"], r["validation"]["speed_mean_mps"])
              for i, r in enumerate(rows)}  # fmt: skip
    seeds = [e["reset_seed"] for r in rows for e in r["validation"]["per_episode"]]
    return rows[choose(scores, labels=["validation"], reset_seeds=seeds, what=what)]


def cmd_lookahead(args: argparse.Namespace) -> None:
    x = transferred()
    rows = []
    for la in LOOKAHEADS:
        val = v0.walk(x, {"target_lookahead": la}, "validation", N_VAL)
        rows.append({"target_lookahead": la, "validation": val})
        print(la, val["success_rate"], val["speed_mean_mps"], flush=True)
    atomic_write_text(args.runs / "lookahead.json", json.dumps(rows))


def lookahead(args: argparse.Namespace) -> float:
    rows = json.loads((args.runs / "lookahead.json").read_text(encoding="utf-8"))
    return float(_pick(rows, "the lookahead")["target_lookahead"])


def env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {**v0.ENV_KWARGS, "target_lookahead": lookahead(args)}


def cmd_search(args: argparse.Namespace) -> None:
    start = args.runs / "search-start.json"
    if not start.is_file():
        gait = {"normalized": transferred(), "env_id": ENV_ID, "from": str(SHIPPED_V0.name)}
        atomic_write_text(start, json.dumps(gait, indent=1))
    for seed in SEEDS:
        out = v0.run_dir(args.runs, "cma", seed)
        if (out / "summary.md").is_file():
            continue
        extra = ["--x0", str(start), "--options", json.dumps({"sigma0": SIGMA0}),
                 "--env-kwargs", json.dumps(env_kwargs(args))]  # fmt: skip
        resume = ["optimize", "--resume", str(out), "--no-progress"]
        nao_walk(resume if (out / "config.json").is_file() else v0.optimize_argv("cma", seed, out,
                                                                                 *extra))


def cmd_robust(args: argparse.Namespace) -> None:
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    pick = _pick([r for r in rows if r["optimizer"] in ("transfer", "cma-from-v0")],
                 "the robust stage's start")  # fmt: skip
    start = args.runs / "robust-start.json"
    if not start.is_file():
        gait = {"normalized": pick["normalized"], "env_id": ENV_ID,
                "from": f"{pick['optimizer']} seed {pick['seed']}"}  # fmt: skip
        atomic_write_text(start, json.dumps(gait, indent=1))
    kw = {**env_kwargs(args), "fall_penalty": ROBUST["fall_penalty"]}
    for seed in ROBUST_SEEDS:
        out = v0.run_dir(args.runs / "robust", "cma", seed)
        if (out / "summary.md").is_file():
            continue
        extra = ["--x0", str(start), "--options", json.dumps({"sigma0": ROBUST["sigma0"]}),
                 "--env-kwargs", json.dumps(kw), "--budget", str(ROBUST["budget"]),
                 "--seeds-per-candidate", str(ROBUST["seeds_per_candidate"])]  # fmt: skip
        resume = ["optimize", "--resume", str(out), "--no-progress"]
        nao_walk(resume if (out / "config.json").is_file() else v0.optimize_argv("cma", seed, out,
                                                                                 *extra))


def cmd_compare(args: argparse.Namespace) -> None:
    for opt in COMPARE_OPTIMIZERS:
        for seed in COMPARE_SEEDS:
            out = v0.run_dir(args.runs / "compare", opt, seed)
            if (out / "summary.md").is_file():
                continue
            extra = ["--budget", str(COMPARE_BUDGET), "--env-kwargs", json.dumps(env_kwargs(args))]
            resume = ["optimize", "--resume", str(out), "--no-progress"]
            nao_walk(resume if (out / "config.json").is_file() else v0.optimize_argv(opt, seed, out,
                                                                                     *extra))


def _answers(args: argparse.Namespace) -> list[tuple[str, int, Path | None]]:
    """(label, seed, run folder) of every answer: the transfer, then each stage's runs
    (a stage counts once all its runs are done)."""
    out: list[tuple[str, int, Path | None]] = [("transfer", 0, None)]
    stages = [
        [("cma-from-v0", s, v0.run_dir(args.runs, "cma", s)) for s in SEEDS],
        [("cma-robust", s, v0.run_dir(args.runs / "robust", "cma", s)) for s in ROBUST_SEEDS],
        [(opt, s, v0.run_dir(args.runs / "compare", opt, s))
         for opt in COMPARE_OPTIMIZERS for s in COMPARE_SEEDS],
    ]  # fmt: skip
    for runs in stages:
        if all((run / "summary.md").is_file() for _, _, run in runs):
            out += runs
    return out


def cmd_validate(args: argparse.Namespace) -> None:
    kw = {"target_lookahead": lookahead(args)}
    rows = []
    for opt, seed, run in _answers(args):
        x = transferred() if run is None else v0._best(run)
        val = v0.walk(x, kw, "validation", N_VAL)
        hold = None if run is None else v0._strip(v0._holdout(run))
        rows.append({"optimizer": opt, "seed": seed, "normalized": x, "holdout": hold,
                     "validation": val})  # fmt: skip
        print(opt, seed, val["success_rate"], val["speed_mean_mps"], flush=True)
    atomic_write_text(args.runs / "validation.json", json.dumps(rows))


def cmd_claim(args: argparse.Namespace) -> None:
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    pick = _pick(rows, "the T1Walk-v2 gait")
    x, la = pick["normalized"], lookahead(args)
    claims: list[dict[str, Any]] = []
    for cond, (kw, _) in v0.CONDITIONS.items():
        for s in v0.CLAIM_SETS:
            rec = v0.walk(x, {**kw, "target_lookahead": la}, s, v0.EPISODES, CLAIM_EPISODES)
            claims.append({"condition": cond, "engine": "mujoco", **rec})
    for s in v0.CLAIM_SETS[: args.server_sets]:
        for engine in ("rcssservermj", "mujoco"):
            kw = {"engine": engine, "reset_noise": 0.0, "target_lookahead": la}
            claims.append({"condition": "flat-no-noise", "engine": engine,
                           **v0.walk(x, kw, s, v0.EPISODES, CLAIM_EPISODES)})  # fmt: skip
    data = "".join(json.dumps(c) + "\n" for c in claims).encode("utf-8")
    atomic_write_bytes(args.runs / "claims.jsonl.gz", gzip.compress(data, 9, mtime=0))
    gait = {"optimizer": pick["optimizer"], "seed": pick["seed"], "normalized": x,
            "env_id": ENV_ID, "env_kwargs": {"engine": "mujoco", "target_lookahead": la}}
    atomic_write_text(args.runs / "chosen.json", json.dumps(gait, indent=1))


def cmd_claim_more(args: argparse.Namespace) -> None:
    pick = json.loads((args.runs / "chosen.json").read_text(encoding="utf-8"))
    kw = {"target_lookahead": pick["env_kwargs"]["target_lookahead"]}
    claims = [{"condition": "flat", "engine": "mujoco",
               **v0.walk(pick["normalized"], kw, s, len(MORE_EPISODES), MORE_EPISODES)}
              for s in v0.CLAIM_SETS]  # fmt: skip
    data = "".join(json.dumps(c) + "\n" for c in claims).encode("utf-8")
    atomic_write_bytes(args.runs / "claims-more.jsonl.gz", gzip.compress(data, 9, mtime=0))


def rate_line(claims: Sequence[Mapping[str, Any]], more: Sequence[Mapping[str, Any]]) -> str:
    """The goal's no-fall rate on every flat in-process claim episode of the gait."""
    eps = [e for c in (*claims, *more) if (c["condition"], c["engine"]) == ("flat", "mujoco")
           for e in c["per_episode"]]  # fmt: skip
    k, n = sum(not e["fell"] for e in eps), len(eps)
    n_more = sum(len(c["per_episode"]) for c in more)
    lo, hi = wilson_interval(k, n)
    need_k, need_n, _ = v0.GOAL
    speeds = [e["mean_forward_speed_mps"] for e in eps]
    return (
        f"All {n} flat claim episodes (mujoco; the {n - n_more} above and {n_more} more, "
        f"episodes {MORE_EPISODES.start}-{MORE_EPISODES.stop - 1} of each set, "
        f"`claims-more.jsonl.gz`): {k}/{n} without a fall, Wilson 95 % {lo:.3f}-{hi:.3f}, at "
        f"{statistics.fmean(speeds):.3f} m/s (sd {statistics.stdev(speeds):.3f}). The no-fall "
        f"rate's interval {'clears' if lo >= need_k / need_n else 'does not clear'} "
        f"{need_k}/{need_n} ({need_k / need_n:.3f})."
    )


def lookahead_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    out = ["| `target_lookahead` (cycles) | validation: no fall | m/s |", "|---|---|---|"]
    for r in rows:
        v = r["validation"]
        out.append(f"| {r['target_lookahead']:g} | {round(N_VAL * v['success_rate'])}/{N_VAL} | "
                   f"{v['speed_mean_mps']:.3f} |")  # fmt: skip
    return out


def run_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    out = ["| gait | seed | held-out: no fall | held-out: m/s | validation: no fall | "
           "validation: m/s |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        h, v = r["holdout"], r["validation"]
        held = ("-", "-") if h is None else (f"{round(20 * h['success_rate'])}/20",
                                             f"{h['speed_mean_mps']:.3f}")
        out.append(f"| {r['optimizer']} | {r['seed']} | {held[0]} | {held[1]} | "
                   f"{round(N_VAL * v['success_rate'])}/{N_VAL} | {v['speed_mean_mps']:.3f} |")
    return out


def per_optimizer_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The comparison per optimizer: its runs, those without a fall on validation, medians."""
    out = [f"| optimizer | runs | runs {N_VAL}/{N_VAL} on validation | median no-fall (of "
           f"{N_VAL}) | median m/s |", "|---|---|---|---|---|"]  # fmt: skip
    for opt in COMPARE_OPTIMIZERS:
        mine = [r["validation"] for r in rows if r["optimizer"] == opt]
        if not mine:
            continue
        ok = [round(N_VAL * v["success_rate"]) for v in mine]
        speeds = sorted(v["speed_mean_mps"] for v in mine)
        out.append(f"| {opt} | {len(mine)} | {sum(k == N_VAL for k in ok)} | "
                   f"{sorted(ok)[len(ok) // 2]} | {speeds[len(speeds) // 2]:.3f} |")  # fmt: skip
    return out


def _publish(args: argparse.Namespace) -> tuple[list, list, list, dict]:
    """Copy the study's data to the report folder; (lookahead rows, runs, claims, chosen)."""
    la_rows = json.loads((args.runs / "lookahead.json").read_text(encoding="utf-8"))
    rows = json.loads((args.runs / "validation.json").read_text(encoding="utf-8"))
    blob = (args.runs / "claims.jsonl.gz").read_bytes()
    claims = [json.loads(line) for line in gzip.decompress(blob).decode().splitlines()]
    pick = json.loads((args.runs / "chosen.json").read_text(encoding="utf-8"))
    args.out.mkdir(parents=True, exist_ok=True)
    strip = [{"target_lookahead": r["target_lookahead"], "validation": v0._strip(r["validation"])}
             for r in la_rows]  # fmt: skip
    atomic_write_text(args.out / "lookahead.json", json.dumps(strip, indent=1) + "\n")
    runs = "".join(json.dumps({k: r[k] for k in ("optimizer", "seed", "normalized", "holdout")}
                              | {"validation": v0._strip(r["validation"])}) + "\n" for r in rows)
    atomic_write_text(args.out / "runs.jsonl", runs)
    atomic_write_bytes(args.out / "claims.jsonl.gz", blob)
    atomic_write_text(args.out / "chosen.json", json.dumps(pick, indent=1) + "\n")
    more_blob = (args.runs / "claims-more.jsonl.gz").read_bytes()
    atomic_write_bytes(args.out / "claims-more.jsonl.gz", more_blob)
    more = [json.loads(line) for line in gzip.decompress(more_blob).decode().splitlines()]
    return la_rows, rows, claims, pick, more


def cmd_report(args: argparse.Namespace) -> None:
    la_rows, rows, claims, pick, more = _publish(args)
    la = pick["env_kwargs"]["target_lookahead"]
    staged = [r for r in rows if r["optimizer"] not in COMPARE_OPTIMIZERS]
    compared = [r for r in rows if r["optimizer"] in COMPARE_OPTIMIZERS]
    lines = [
        "# The T1 in the league's game loop, the PD in the server's motors: `T1Walk-v2` "
        "(issue 29)", "",
        "In rcssservermj's parallel loop (games) a command acts one 20 ms cycle late. "
        "`T1Walk-v1` sends the paper's PD output, a velocity, to a velocity servo: the "
        "position loop closes in the agent, a cycle late, and every `T1Walk-v0` gait falls. "
        "`T1Walk-v2` sends the PD itself as the server's motor command `(q*, dq, kp, kd, 0)` "
        "(`kp = kv p`, `kd = kv (1 + d)`: the same torque law), so the loop closes at every "
        "5 ms step in the server and the delay only shifts the targets. Every rule below was "
        "stated in `experiments/t1_study_v2.py` before its stage ran. Judging engine in "
        "every row.", "",
        f"## The shipped `T1Walk-v0` gait here, by `target_lookahead` ({N_VAL} validation "
        "episodes each; mujoco)", "",
        *lookahead_lines(la_rows), "",
        f"Chosen (no fall first, then speed): {la:g} cycle(s); every search below runs at it.", "",
        "## The runs (validation: mujoco, the same "
        f"{N_VAL} episodes for every answer; held-out: each run's own 20 seeds)", "",
        f"- `cma-from-v0`: CMA-ES from the transferred gait, sigma0 {SIGMA0}, {len(SEEDS)} seeds "
        f"x {BUDGET:,} episodes, K = {v0.K}, a fall charged {v0.ENV_KWARGS['fall_penalty']} m. "
        "Its objective pays less for a fall than 0.1 m/s more earns in 10 s: its answers are "
        "faster and fall;",
        f"- `cma-robust`: CMA-ES from the validation choice among the transfer and "
        f"`cma-from-v0`, sigma0 {ROBUST['sigma0']}, {len(ROBUST_SEEDS)} seeds x "
        f"{ROBUST['budget']:,} episodes, K = {ROBUST['seeds_per_candidate']}, a fall charged "
        f"{ROBUST['fall_penalty']} m;",
        f"- the comparison from scratch (the issue's): {', '.join(COMPARE_OPTIMIZERS)}, "
        f"{len(COMPARE_SEEDS)} seeds each, {COMPARE_BUDGET:,} episodes, each from its "
        "optimizer's own start, as in `T1Walk-v0`'s study.", "",
        *run_lines(staged), "", *(run_lines(compared) if compared else []), "",
        *per_optimizer_lines(compared), "",
        f"## The chosen gait: {pick['optimizer']} seed {pick['seed']}", "",
        f"The choice among all {len(rows)} answers on validation (no fall first, then speed). "
        f"Claimed on episodes {CLAIM_EPISODES.start}-{CLAIM_EPISODES.stop - 1} of "
        "`claim1`-`claim3`, which no gait of any T1 study had walked.", "",
        "```json", json.dumps(v0._physical(pick["normalized"])), "```", "",
        *v0.claim_lines(claims), "", v0.verdict(claims), "",
        "The rate itself (`claim-more`, run after the 60 above, its rule stated before it "
        "ran): the same gait, unchanged, on 80 more flat episodes of each claim set. "
        + rate_line(claims, more), "",
        "Beside it, the Nao's shipped `default` on the same claim sets (pushes of 0.5 N s, "
        "physics with torque 7-13 N m; `docs/results/claim-cards/`):", "", *v0.nao_lines(), "",
        "Data: `lookahead.json`, `runs.jsonl`, `claims.jsonl.gz` and `claims-more.jsonl.gz` "
        "(per episode), `chosen.json`. Commands: `python experiments/t1_study_v2.py "
        "lookahead|search|validate|robust|compare|validate|claim|claim-more|report --runs RUNS`. "
        "Play it on a server in its default loop "
        "(as in a game): `nao-walk play docs/results/t1-study-v2/chosen.json --port 60000 "
        "--team MyTeam --unum 3`.", "",
    ]  # fmt: skip
    atomic_write_text(args.out / "README.md", "\n".join(lines))


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("command",
                    choices=("lookahead", "search", "validate", "robust", "compare", "claim",
                             "claim-more", "report"))
    ap.add_argument("--runs", type=Path, default=Path("runs/t1-study-v2"))
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--server-sets", type=int, default=3, help="claim sets walked via the server")
    args = ap.parse_args(argv)
    args.runs.mkdir(parents=True, exist_ok=True)
    _use_v2()
    {"lookahead": cmd_lookahead, "search": cmd_search, "robust": cmd_robust,
     "compare": cmd_compare,
     "validate": cmd_validate,
     "claim": cmd_claim, "claim-more": cmd_claim_more,
     "report": cmd_report}[args.command](args)  # fmt: skip


if __name__ == "__main__":
    main()
