"""Issue 20, item 6: per-cycle policies at ten times the episodes, without the landing trigger.

The last per-cycle study trained ARS for 3,000 episodes on PyBullet
(``docs/studies/reflex-policies.md``). The stride reflex with both of its
triggers, the yaw-rate energy and the hand-set landing window
(``reflex_landing_window``, with ``reflex_landing_after``), crosses 331 of
400 held-out 1 cm rough floors (``docs/studies/landing-trigger.md``). Here
ARS and PPO train for :data:`BUDGET` episodes (ten times as many) on MuJoCo
(``NaoWalkResidual-v1``, a new 1 cm rough floor at every reset, from the
reflex study's base gait :data:`BASE_GAIT`) with no reflex at all. The landing
trigger is what the question removes. The yaw trigger goes too: its 2 cm
stride cap walks at about 0.09 m/s, below the 0.15 m/s asked. ARS keeps the
reflex study's settings (paired seeds, 8 directions, 4 kept, ``delta_std``
0.03, step 0.02, ``imu-phase``, ``residual_scale`` 0.3, fall penalty 2 m).
PPO keeps the driver's settings on the same observation (the PPO row of
``docs/results/rl-ars-variants/``), with 8 envs side by side (``n_envs`` 8,
``n_steps`` 128 each: the same 1,024 samples per update), which halves its
time per step. Each algorithm is one ordinary comparison
(:func:`commands`; one run at a time, so one core each). Its held-out
evaluations during training walk MuJoCo floors of evaluation seed
:data:`MONITOR_SEED`, apart from the judging floors. They only draw the
training curve: the policy judged is the last one, and nothing is chosen on them.

- ``commands``: the training commands for ``--seeds`` and ``--seed-base``,
  and how each resumes. ``nao-walk compare --resume`` continues a killed ARS
  or PPO run from its checkpoint, bit for bit.
- ``judge``: each complete run's final policy walks PyBullet's held-out 1 cm
  rough floors and flat resets of evaluation seeds 0-19 (20 sets of 20; the
  landing-trigger study's floors, so the test against the reflex is paired
  floor by floor) with ``nao-walk evaluate``, in-process. Every set is
  appended to ``<run>/judged-pybullet-{rough,flat}.jsonl`` and never walked
  again, so the judging resumes. Once per study, the same base gait on the
  same env version walks the same floors as references (``<runs>/reference/``):
  the reflex with both triggers on the rough floors and the open loop on the
  flat resets. The recorded ``NaoWalk-v0`` rows of the landing-trigger study
  are the other references.
- ``report``: ``README.md``, ``table.csv``, ``curves.png`` and the judged
  sets (``sets/``, gzipped, for ``nao-walk tally``) in ``--out``. Per run it gives the
  rough floors crossed in all (Wilson 95 % interval), the exact paired test
  against the reflex with both triggers (Holm over the runs), the mean
  rough-floor speed, and the flat speed paired per reset against the open loop.

    python experiments/per_cycle_10x.py commands --seeds 3
    python experiments/per_cycle_10x.py judge --runs runs --workers 2
    python experiments/per_cycle_10x.py report --runs runs
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import shlex
import sys
from collections.abc import Mapping, Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

from nao_walk_runs.atomic import atomic_write_json
from nao_walk_runs.compare import collect_runs, read_comparison
from nao_walk_runs.conditions import Target, mean_interval, pooled_row, row_status
from nao_walk_runs.errors import RunError
from nao_walk_runs.stats import holm
from nao_walk_runs.tally import (
    TallyError,
    load,
    read_sets,
    sign_test,
    speed_table,
    table,
    write_sets,
)

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "docs" / "results"
OUT = RESULTS / "per-cycle-10x"

ALGOS = ("ars", "ppo")
#: Training episodes of the last per-cycle study (``ars_reflex``).
LAST_STUDY_EPISODES = 3_000
#: Training episodes per run: ten times the last study's.
BUDGET = 10 * LAST_STUDY_EPISODES
#: MuJoCo held-out evaluations during training: every this many episodes.
HOLDOUT_EVERY = 3_000
#: The evaluation seed of those evaluations (not one of :data:`EVAL_SEEDS`).
MONITOR_SEED = 100
DEFAULT_SEEDS = 3
ENV_ID = "NaoWalkResidual-v1"
FULL_ENV_ID = f"nao_walk_env:{ENV_ID}"
#: The base gait of the reflex study's policies and held-out rows, pinned as its
#: vector (``docs/results/rl-reflex/ars_reflex/config.json``), so a re-searched
#: ``default`` (issue 20, item 5) does not change what these runs start from.
BASE_GAIT: tuple[float, ...] = (
    0.9978213310241699,
    0.6447901129722595,
    -0.8216460943222046,
    0.31947463750839233,
    -0.05598998814821243,
    0.020834922790527344,
    0.13969537615776062,
    -0.23018254339694977,
    -0.15229620039463043,
    0.2934562563896179,
    0.050734344869852066,
    -0.7701591849327087,
    -0.1469651609659195,
    -0.6194587349891663,
    0.010578252375125885,
    -0.4655736982822418,
    -0.190701425075531,
)
TRAIN_ENV_KWARGS: dict[str, Any] = {
    "base_gait": list(BASE_GAIT),
    "residual_scale": 0.3,
    "fall_penalty": 2.0,
}
VARIANT = "rough"
VARIANTS = {VARIANT: {"terrain": "rough", "terrain_amplitude": 0.01}}
OPTIONS: dict[str, dict[str, Any]] = {
    "ars": {
        "n_delta": 8,
        "n_top": 4,
        "delta_std": 0.03,
        "learning_rate": 0.02,
        "paired_seeds": True,
        "observation": "imu-phase",
    },
    # the driver's PPO with 8 envs side by side: the same 1,024 samples per update in
    # half the time per step (benchmarks/bench_ppo_envs.py)
    "ppo": {"observation": "imu-phase", "n_envs": 8, "n_steps": 128},
}
#: The env kwargs of the hand-set landing trigger (:mod:`nao_walk_env.stride_reflex`).
LANDING_TRIGGER = ("reflex_landing_window", "reflex_landing_after")
#: Comparison folders of this study under ``--runs`` start with this.
PREFIX = "per-cycle-10x-"

#: Judging: evaluation seeds 0-19, 20 held-out episodes each (the landing-trigger study's).
EVAL_SEEDS = tuple(range(20))
EPISODES = 20
ROUGH = {"terrain": "rough", "terrain_amplitude": 0.01, "rough_fraction": 1.0}
FLAT = {"terrain": "flat", "rough_fraction": 1.0}
#: The reflex with both triggers, as the landing-trigger study deployed it.
REFLEX = {
    "reflex_threshold": 1.6,
    "reflex_stride": 0.02,
    "reflex_tau": 0.6,
    "reflex_landing_window": [0.45, 1.5],
}
#: The base gait's references on this env version: name -> (terrain, env kwargs).
REFERENCES: dict[str, tuple[str, dict[str, Any]]] = {
    "reflex-v1-rough": ("rough", {**ROUGH, **REFLEX}),
    "open-loop-v1-flat": ("flat", FLAT),
    # where the policies start (a zero residual): what learning adds on the rough floors
    "open-loop-v1-rough": ("rough", ROUGH),
}
REFERENCE_GAIT = "base-gait-v1.json"
#: The landing-trigger study's recorded rows (``NaoWalk-v0``, PyBullet, seeds 0-19).
RECORDED_REFLEX_ROUGH = (RESULTS / "landing-reflex" / "landing_rough.jsonl.gz",)
RECORDED_OPEN_LOOP_FLAT = (
    RESULTS / "landing-reflex" / "open_loop_flat.jsonl.gz",
    RESULTS / "stride-reflex" / "open_loop_flat.jsonl.gz",
    RESULTS / "rl-reflex" / "ars_reflex_gated16" / "open_loop_flat.jsonl.gz",
    RESULTS / "rl-reflex" / "heldout_seeds5-9" / "open_loop_flat.jsonl.gz",
)
#: The rough-floor speed asked (m/s).
MIN_ROUGH_SPEED = 0.15
#: A set "reaches the goal" at this many crossings of 20 (the studies' 15/20).
SET_GOAL = 15

REF_REFLEX_V0 = "the reflex, both triggers (v0, recorded)"
REF_REFLEX_V1 = "the reflex, both triggers (v1)"
REF_OPEN_V0 = "open loop (v0, recorded)"
REF_OPEN_V1 = "open loop (v1)"
REF_OPEN_ROUGH_V1 = "open loop, no reflex (v1)"
#: The markers around the report's tables, which docs/studies/per-cycle-10x.md includes.
TABLES = ("<!-- tables -->", "<!-- /tables -->")


class StudyError(ValueError):
    """A run that is not this study's, or bad arguments (one line, exit code 2)."""


# -- the training commands ---------------------------------------------------------------


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def folder_name(algo: str, seeds: int, seed_base: int) -> str:
    """The comparison folder of ``algo``'s runs of seeds ``seed_base .. + seeds - 1``."""
    return f"{PREFIX}{algo}-seeds{seed_base}-{seed_base + seeds - 1}"


def commands(seeds: int = DEFAULT_SEEDS, seed_base: int = 0, runs: str = "runs") -> dict[str, str]:
    """The training command of each algorithm: folder -> ``nao-walk compare`` command line.

    :param seeds: runs per algorithm (run seeds ``seed_base .. seed_base + seeds - 1``).
    :param seed_base: the first run seed.
    :param runs: the folder the comparisons go in.
    :raises StudyError: ``seeds`` < 1 or ``seed_base`` < 0.
    """
    if not _is_int(seeds) or seeds < 1:
        raise StudyError(f"--seeds must be a positive integer, got {seeds!r}")
    if not _is_int(seed_base) or seed_base < 0:
        raise StudyError(f"--seed-base must be a non-negative integer, got {seed_base!r}")
    out = {}
    for algo in ALGOS:
        folder = folder_name(algo, seeds, seed_base)
        argv = ["nao-walk", "compare", "--env-id", ENV_ID, "--engine", "mujoco"]
        argv += ["--optimizers", algo, "--variants", json.dumps(VARIANTS)]
        argv += ["--env-kwargs", json.dumps(TRAIN_ENV_KWARGS)]
        argv += ["--options", json.dumps({algo: OPTIONS[algo]})]
        argv += ["--seeds", str(seeds), "--seed-base", str(seed_base), "--budget", str(BUDGET)]
        argv += ["--holdout", str(EPISODES), "--holdout-every", str(HOLDOUT_EVERY)]
        argv += ["--holdout-seed", str(MONITOR_SEED), "--workers", "1", "--no-progress"]
        out[folder] = shlex.join([*argv, "--out", f"{runs}/{folder}"])
    return out


#: The commands of the default seeds (:data:`DEFAULT_SEEDS` from 0).
COMMANDS = commands()


def resume_command(folder: str, runs: str = "runs") -> str:
    """How a killed comparison continues (ARS from its checkpoint; PPO from its start)."""
    return shlex.join(["nao-walk", "compare", "--resume", f"{runs}/{folder}", "--no-progress"])


def cmd_commands(args: argparse.Namespace) -> None:
    """Print the training commands and their resume commands."""
    for folder, cmd in commands(args.seeds, args.seed_base, args.runs).items():
        print(cmd)
        print(f"# resume after a kill: {resume_command(folder, args.runs)}")


# -- the study's runs --------------------------------------------------------------------


def check_run_config(cfg: Mapping[str, Any], where: str) -> None:
    """Refuse a run that is not this study's: another env, engine, base gait, or a landing trigger.

    :param cfg: the run's ``config.json`` content.
    :param where: how an error names the run.
    :raises StudyError: the run differs from this study's design.
    """
    kw = cfg.get("env_kwargs") or {}
    if cfg.get("env_id") != FULL_ENV_ID:
        raise StudyError(f"{where}: trains on {cfg.get('env_id')}, not {FULL_ENV_ID}")
    if kw.get("engine") != "mujoco":
        raise StudyError(f"{where}: trains on {kw.get('engine', 'pybullet')}, not mujoco")
    window = kw.get(LANDING_TRIGGER[0])
    if window is not None:  # reflex_landing_after alone fires nothing
        raise StudyError(
            f"{where}: trains with the landing trigger ({LANDING_TRIGGER[0]} {window})"
        )
    if [float(v) for v in kw.get("base_gait", ())] != list(BASE_GAIT):
        raise StudyError(f"{where}: another base gait than the reflex study's (BASE_GAIT)")


def _without_out(argv: Sequence[str]) -> list[str]:
    """A ``nao-walk`` command line without its program path and its ``--out`` folder."""
    argv = list(argv[1:])
    if "--out" in argv:
        k = argv.index("--out")
        del argv[k : k + 2]
    return argv


def _command(cfg: Mapping[str, Any], name: str) -> str:
    """The comparison's command for the report: :func:`commands`' line (into ``runs/``) when
    the recorded one is that line into another folder, else the recorded one."""
    canonical = commands(int(cfg["seeds"]), int(cfg["seed_base"]), "runs")
    recorded = _without_out(cfg.get("argv") or ["nao-walk"])
    for folder, line in canonical.items():
        if folder == name or _without_out(shlex.split(line)) == recorded:
            return line
    return shlex.join(["nao-walk", *recorded, "--out", f"runs/{name}"])


def study_runs(runs_root: Path) -> list[dict[str, Any]]:
    """Every run of this study's comparisons under ``runs_root``, checked.

    :return: per run ``label``, ``algo``, ``seed``, ``dir``, ``config``, ``complete``,
        ``holdout`` (its MuJoCo held-out evaluations), ``episodes`` and ``command`` (its
        comparison's: :func:`commands`' line, or the recorded one for another folder name).
    :raises StudyError: a run that is not this study's, or two runs of one algorithm and seed.
    """
    out, seen = [], set()
    for cmp in sorted(Path(runs_root).glob(f"{PREFIX}*/compare.json")):
        folder = cmp.parent
        cfg = read_comparison(folder)
        command = _command(cfg, folder.name)
        for r, data in zip(cfg["runs"], collect_runs(folder, cfg), strict=True):
            check_run_config(r["config"], f"{folder.name}/{r['dir']}")
            key = (r["optimizer"], int(r["seed"]))
            if r["optimizer"] not in ALGOS:
                raise StudyError(f"{folder.name}: {r['optimizer']} is not one of {ALGOS}")
            if key in seen:
                raise StudyError(f"{folder.name}: a second {key[0]} run of seed {key[1]}")
            seen.add(key)
            out.append(
                {
                    "label": f"{key[0].upper()} seed {key[1]}",
                    "algo": key[0],
                    "seed": key[1],
                    "dir": folder / r["dir"],
                    "config": r["config"],
                    "complete": data["complete"],
                    "holdout": data["holdout"],
                    "episodes": data["episodes"],
                    "command": command,
                }
            )
    return sorted(out, key=lambda r: (ALGOS.index(r["algo"]), r["seed"]))


def judged_path(run_dir: Path, terrain: str) -> Path:
    """The file of a run's judged sets on ``terrain`` (``rough`` or ``flat``)."""
    return Path(run_dir) / f"judged-pybullet-{terrain}.jsonl"


def missing_seeds(path: Path) -> list[int]:
    """The evaluation seeds of :data:`EVAL_SEEDS` not yet in the set file ``path``."""
    path = Path(path)
    have = {s["seed"] for s in read_sets(path)} if path.exists() and path.stat().st_size else set()
    return [s for s in EVAL_SEEDS if s not in have]


def is_judged(path: Path) -> bool:
    """Whether ``path`` holds every set of :data:`EVAL_SEEDS`."""
    return Path(path).exists() and not missing_seeds(path)


# -- judging -----------------------------------------------------------------------------

#: One judging job: (what is judged, its set file, env kwargs as JSON, seeds to walk).
Job = tuple[str, str, str, list[int]]


def write_reference_gait(runs_root: Path) -> Path:
    """The base gait on ``NaoWalk-v1`` as a gait file ``nao-walk evaluate`` takes (made once).

    A zero action of ``NaoWalkResidual-v1`` walks this gait's trial: these are
    the references on the policies' own env version.
    """
    path = Path(runs_root) / "reference" / REFERENCE_GAIT
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        gait = {"normalized": list(BASE_GAIT), "env_id": "nao_walk_env:NaoWalk-v1"}
        atomic_write_json(path, {**gait, "env_kwargs": {}})
    return path


def judge_jobs(runs_root: Path, only: str | None = None) -> list[Job]:
    """The sets not walked yet: the references, then every complete run's rough and flat sets.

    :param only: a comparison folder's name: its runs' sets only, so that two judges can
        walk two comparisons side by side (each job is one file: no two judges share one).
    """
    runs_root = Path(runs_root)
    gait = write_reference_gait(runs_root)
    jobs: list[Job] = []
    for name, (_, kw) in REFERENCES.items():
        path = gait.parent / f"{name}.jsonl"
        if only is None and (missing := missing_seeds(path)):
            jobs.append((str(gait), str(path), json.dumps(kw), missing))
    for run in study_runs(runs_root):
        if not run["complete"] or not (run["dir"] / "policy.json").is_file():
            continue
        if only is not None and run["dir"].parent.parent.parent.name != only:
            continue
        for terrain, kw in (("rough", ROUGH), ("flat", FLAT)):
            path = judged_path(run["dir"], terrain)
            if missing := missing_seeds(path):
                jobs.append((str(run["dir"]), str(path), json.dumps(kw), missing))
    return jobs


def judge_one(job: Job) -> str:
    """Walk one job's sets on PyBullet, one ``nao-walk evaluate`` each (serial, in-process)."""
    from nao_walk_runs.cli import main

    target, path, kw, seeds = job
    for s in seeds:
        argv = ["evaluate", target, "--engine", "pybullet", "--episodes", str(EPISODES)]
        argv += ["--seed", str(s), "--env-kwargs", kw, "--backend", "serial", "--workers", "1"]
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            rc = main([*argv, "--jsonl", path])
        if rc != 0:
            return f"{path}: seed {s} failed (exit {rc}): {err.getvalue().strip()}"
    return f"{path}: {len(seeds)} sets walked"


def cmd_judge(args: argparse.Namespace) -> None:
    """Walk every set not walked yet, ``--workers`` jobs at a time (one file per job)."""
    jobs = judge_jobs(Path(args.runs), args.only)
    print(f"{len(jobs)} set files to complete ({sum(len(j[3]) for j in jobs)} sets of {EPISODES})")
    if args.workers == 1:
        lines = map(judge_one, jobs)
        for k, line in enumerate(lines, 1):
            print(f"[{k}/{len(jobs)}] {line}", flush=True)
        return
    with Pool(args.workers) as pool:
        for k, line in enumerate(pool.imap_unordered(judge_one, jobs), 1):
            print(f"[{k}/{len(jobs)}] {line}", flush=True)


# -- the numbers -------------------------------------------------------------------------


def paired_rows(
    policies: Mapping[str, Sequence[Path | str]], against: str
) -> dict[str, dict[str, Any]]:
    """Each policy's pooled figures, and paired per episode against policy ``against``.

    The same evaluation seed gives every policy the same reset seeds, so the
    same floors; :func:`nao_walk_runs.tally.load` refuses files where they differ.

    :param policies: ``{name: set files}``, ``against`` among them.
    :param against: the reference.
    :return: ``{name: row}``: :func:`nao_walk_runs.conditions.pooled_row`'s figures
        (``no_fall``, ``no_fall_ci95``, ``speed_mean_mps``, ``speed_ci95``, per-set
        ``sets``), ``sets_at_goal``, ``speed_crossed_mps``, and against the
        reference: ``gained``, ``lost``, ``p`` (exact two-sided sign test), the
        mean paired speed difference ``speed_diff_mps`` with its 95 % interval
        ``speed_diff_ci95`` and ``same_trials`` (the same forward distance).
    :raises StudyError: ``against`` is not among ``policies``.
    """
    if against not in policies:
        raise StudyError(f"the reference {against!r} is not among the policies")
    seeds, records = load({k: [str(f) for f in v] for k, v in policies.items()})
    ref = records[against]
    out = {}
    for name, sets in records.items():
        row = pooled_row({f"seed {s}": list(d.values()) for s, d in zip(seeds, sets, strict=True)})
        row.pop("per_episode")
        crossed = [e["mean_forward_speed_mps"] for d in sets for e in d.values() if not e["fell"]]
        row["sets_at_goal"] = sum(s["no_fall"] >= SET_GOAL for s in row["sets"].values())
        row["speed_crossed_mps"] = sum(crossed) / len(crossed) if crossed else math.nan
        pairs = [(e, r[k]) for d, r in zip(sets, ref, strict=True) for k, e in d.items()]
        row["gained"] = sum(not e["fell"] and r["fell"] for e, r in pairs)
        row["lost"] = sum(e["fell"] and not r["fell"] for e, r in pairs)
        row["p"] = sign_test(row["gained"], row["lost"])
        diffs = [e["mean_forward_speed_mps"] - r["mean_forward_speed_mps"] for e, r in pairs]
        row["speed_diff_mps"] = sum(diffs) / len(diffs)
        row["speed_diff_ci95"] = mean_interval(diffs)
        row["same_trials"] = sum(
            e["forward_distance_m"] == r["forward_distance_m"] for e, r in pairs
        )
        out[name] = row
    return out


def with_holm(rows: dict[str, dict[str, Any]], names: Sequence[str]) -> None:
    """Add ``p_holm`` and ``significant`` to ``rows[name]`` for ``names`` (one family)."""
    adj, rej = holm([rows[n]["p"] for n in names])
    for n, p, s in zip(names, adj, rej, strict=True):
        rows[n]["p_holm"], rows[n]["significant"] = p, s


def goal_target(reflex_row: Mapping[str, Any]) -> Target:
    """The question's target: the reflex's rate of floors crossed, at :data:`MIN_ROUGH_SPEED`."""
    k, n = reflex_row["no_fall"], reflex_row["episodes"]
    return Target(no_fall=(k, n), min_speed_mps=MIN_ROUGH_SPEED)


def judged_runs(runs: Sequence[Mapping[str, Any]], terrain: str) -> dict[str, list[Path]]:
    """``{label: [set file]}`` of the runs judged on every set of ``terrain``."""
    return {
        r["label"]: [judged_path(r["dir"], terrain)]
        for r in runs
        if is_judged(judged_path(r["dir"], terrain))
    }


def rough_rows(runs_root: Path, runs: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Rough floors: every judged run against the recorded reflex, and against the v1 reflex."""
    policies: dict[str, list[Path]] = {REF_REFLEX_V0: list(RECORDED_REFLEX_ROUGH)}
    v1 = Path(runs_root) / "reference" / "reflex-v1-rough.jsonl"
    if is_judged(v1):
        policies[REF_REFLEX_V1] = [v1]
    if is_judged(open_loop := Path(runs_root) / "reference" / "open-loop-v1-rough.jsonl"):
        policies[REF_OPEN_ROUGH_V1] = [open_loop]
    mine = judged_runs(runs, "rough")
    rows = paired_rows({**policies, **mine}, REF_REFLEX_V0)
    if mine:
        with_holm(rows, list(mine))
    if REF_REFLEX_V1 in policies and mine:
        v1_rows = paired_rows({**mine, REF_REFLEX_V1: [v1]}, REF_REFLEX_V1)
        with_holm(v1_rows, list(mine))
        for name in mine:
            rows[name]["v1"] = {k: v1_rows[name][k] for k in ("gained", "lost", "p", "p_holm")}
    target = goal_target(rows[REF_REFLEX_V0])
    for name in mine:
        rows[name]["status"] = row_status(rows[name], target)
    return rows


def flat_rows(runs_root: Path, runs: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Flat resets: every judged run paired against the v1 open loop (when walked) and
    against the recorded v0 one (``v0``: its mean difference and interval)."""
    policies: dict[str, list[Path]] = {REF_OPEN_V0: list(RECORDED_OPEN_LOOP_FLAT)}
    v1 = Path(runs_root) / "reference" / "open-loop-v1-flat.jsonl"
    if is_judged(v1):
        policies[REF_OPEN_V1] = [v1]
    policies.update(judged_runs(runs, "flat"))
    v0_rows = paired_rows(policies, REF_OPEN_V0)
    rows = paired_rows(policies, REF_OPEN_V1) if REF_OPEN_V1 in policies else v0_rows
    for name, row in rows.items():
        row["v0"] = {k: v0_rows[name][k] for k in ("speed_diff_mps", "speed_diff_ci95")}
    return rows


# -- the report --------------------------------------------------------------------------


def _p(p: float) -> str:
    return f"{p:.2f}" if p >= 0.01 else f"{p:.1g}"


def _ci(ci: Sequence[float] | None, fmt: str, scale: float = 1.0) -> str:
    return "-" if ci is None else f"[{ci[0] * scale:{fmt}}, {ci[1] * scale:{fmt}}]"


def rough_line(name: str, row: Mapping[str, Any]) -> str:
    """One row of the rough-floor table."""
    k, n = row["no_fall"], row["episodes"]
    cells = [name, f"{row['sets_at_goal']} / {len(row['sets'])}"]
    cells.append(f"{k}/{n} ({100 * k / n:.0f} %, {_ci(row['no_fall_ci95'], '.0f', 100)} %)")
    if name == REF_REFLEX_V0:
        cells.append("")
    else:
        holm_p = f" (Holm {_p(row['p_holm'])})" if "p_holm" in row else ""
        cells.append(f"+{row['gained']} / -{row['lost']}, p = {_p(row['p'])}{holm_p}")
    v1 = row.get("v1")
    cells.append(
        ""
        if v1 is None
        else f"+{v1['gained']} / -{v1['lost']}, p = {_p(v1['p'])} (Holm {_p(v1['p_holm'])})"
    )
    cells.append(f"{row['speed_mean_mps']:.3f} {_ci(row['speed_ci95'], '.3f')}")
    cells.append(f"{row['speed_crossed_mps']:.3f}")
    st = row.get("status")
    cells.append("" if st is None else f"floors {st['no_fall']}, speed {st['speed']}")
    return "| " + " | ".join(cells) + " |"


def flat_line(name: str, row: Mapping[str, Any], against: str) -> str:
    """One row of the flat table (paired against ``against``, and the recorded v0 loop)."""
    cells = [name, str(row["episodes"]), str(row["no_fall"])]
    cells.append(f"{row['speed_mean_mps']:.3f} {_ci(row['speed_ci95'], '.3f')}")
    if name == against:
        cells += ["", ""]
    else:
        d, ref = row["speed_diff_mps"], row["speed_mean_mps"] - row["speed_diff_mps"]
        pct = 100 * d / ref if ref else math.nan
        cells.append(f"{d:+.4f} {_ci(row['speed_diff_ci95'], '+.4f')} ({pct:+.1f} %)")
        cells.append(f"{row['same_trials']} of {row['episodes']}")
    if against != REF_OPEN_V0:
        v0 = row["v0"]
        cells.append(
            ""
            if name == REF_OPEN_V0
            else f"{v0['speed_diff_mps']:+.4f} {_ci(v0['speed_diff_ci95'], '+.4f')}"
        )
    return "| " + " | ".join(cells) + " |"


ROUGH_HEAD = [
    f"| rough 1 cm, evaluation seeds 0-19 (PyBullet) | sets >= {SET_GOAL}/20 | floors crossed "
    f"(Wilson 95 %) | paired against {REF_REFLEX_V0} | paired against {REF_REFLEX_V1} "
    f"| speed, mean [95 %], m/s | speed on the floors crossed | the reflex's floors, "
    f">= {MIN_ROUGH_SPEED} m/s |",
    "|---|---|---|---|---|---|---|---|",
]


def flat_head(against: str) -> list[str]:
    """The flat table's header, paired against ``against`` (and the recorded v0 open loop)."""
    head = (
        "| flat, evaluation seeds 0-19 (PyBullet) | resets | crossed | speed, mean [95 %], m/s "
        f"| paired against {against}: mean difference [95 %], m/s | the same trial, bit for bit |"
    )
    if against == REF_OPEN_V0:
        return [head, "|---|---|---|---|---|---|"]
    return [head + f" paired against {REF_OPEN_V0} |", "|---|---|---|---|---|---|---|"]


def copy_sets(out: Path, runs_root: Path, runs: Sequence[Mapping[str, Any]]) -> dict[str, Path]:
    """Copy every complete set file, gzipped, into ``out/sets`` (the tables' inputs).

    :return: name -> its copy.
    """
    sets = out / "sets"
    sets.mkdir(parents=True, exist_ok=True)
    files = {n: Path(runs_root) / "reference" / f"{n}.jsonl" for n in REFERENCES}
    for r in runs:
        for terrain in ("rough", "flat"):
            files[f"{r['algo']}-seed{r['seed']}-{terrain}"] = judged_path(r["dir"], terrain)
    copied = {}
    for name, src in files.items():
        if is_judged(src):
            write_sets(sets / f"{name}.jsonl.gz", read_sets(src))
            copied[name] = sets / f"{name}.jsonl.gz"
    return copied


def run_table(runs: Sequence[Mapping[str, Any]], rough: Mapping, flat: Mapping) -> list[dict]:
    """One CSV row per run: its training and its judged figures (blank where not judged)."""
    out = []
    for r in runs:
        row: dict[str, Any] = {"run": r["label"], "algo": r["algo"], "seed": r["seed"]}
        row.update(budget=r["config"]["budget"], episodes=r["episodes"], complete=r["complete"])
        g, f = rough.get(r["label"]), flat.get(r["label"])
        row["rough_crossed"] = "" if g is None else g["no_fall"]
        row["rough_of"] = "" if g is None else g["episodes"]
        for key in ("gained", "lost", "p", "p_holm", "speed_mean_mps", "speed_crossed_mps"):
            row[f"rough_{key}"] = "" if g is None else g.get(key, "")
        row["flat_crossed"] = "" if f is None else f["no_fall"]
        row["flat_speed_mean_mps"] = "" if f is None else f["speed_mean_mps"]
        row["flat_speed_diff_mps"] = "" if f is None else f["speed_diff_mps"]
        out.append(row)
    return out


def _curves(runs: Sequence[Mapping[str, Any]], out: Path) -> str | None:
    """The MuJoCo held-out evaluations during training (seed :data:`MONITOR_SEED`), per run."""
    if not any(r["holdout"] for r in runs):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    colours = {"ars": "tab:blue", "ppo": "tab:orange"}
    for r in runs:
        hs = [h for h in r["holdout"] if h.get("at_episodes") is not None]
        if not hs:  # a run not yet at its first evaluation has no line (nor legend entry)
            continue
        x = [h["at_episodes"] for h in hs]
        for ax, key in zip(axes, ("success_rate", "speed_mean_mps"), strict=True):
            ax.plot(x, [h[key] for h in hs], color=colours[r["algo"]], alpha=0.7, label=r["label"])
    axes[0].set(xlabel="training episodes", ylabel="held-out floors crossed (fraction)")
    axes[1].set(xlabel="training episodes", ylabel="held-out mean speed (m/s)")
    axes[0].set_title(f"MuJoCo rough 1 cm, 20 floors of seed {MONITOR_SEED}")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=110)
    plt.close(fig)
    return "curves.png"


def _write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    if rows:
        with path.open("w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


def _command_lines(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The training commands of the comparisons found (else the default ones), then judging."""
    found = list(dict.fromkeys(r["command"] for r in runs)) or list(COMMANDS.values())
    return [
        *found,
        "python experiments/per_cycle_10x.py judge --runs runs --workers 2",
        "python experiments/per_cycle_10x.py report --runs runs",
    ]


def report_lines(runs_root: Path, out: Path, runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The README's lines (the tables from the judged sets; files written into ``out``)."""
    rough, flat = rough_rows(runs_root, runs), flat_rows(runs_root, runs)
    _write_csv(out / "table.csv", run_table(runs, rough, flat))
    copied = copy_sets(out, runs_root, runs)
    done = sum(r["label"] in rough and r["label"] in flat for r in runs)
    lines = ["# Per-cycle policies at ten times the episodes, without the landing trigger", ""]
    if not runs:
        lines += ["**Not trained yet**: the references only.", ""]
    elif done < len(runs):
        lines += [f"**In progress**: {done} of {len(runs)} runs judged on both floors.", ""]
    lines += ["```bash", *_command_lines(runs), "```", ""]
    lines += [
        "The references (the base gait on `NaoWalk-v1`, PyBullet) are walked once per study "
        "into `<runs>/reference/`; their copies here serve another runs folder as well: "
        "`mkdir -p runs/reference && for n in "
        + " ".join(REFERENCES)
        + "; do gunzip -c docs/results/per-cycle-10x/sets/$n.jsonl.gz > runs/reference/$n.jsonl;"
        " done`.",
        "",
    ]
    # the study page includes what is between the markers: one source for its tables
    lines += [TABLES[0], "", *ROUGH_HEAD, *(rough_line(n, r) for n, r in rough.items()), ""]
    lines += [
        f"Paired: floors the policy crosses and the reflex does not, and the reverse, on the "
        f"same floors (exact two-sided sign test; Holm over the {len(judged_runs(runs, 'rough'))}"
        " runs). The last column: the Wilson interval against the reflex's rate, the mean "
        f"speed's interval against {MIN_ROUGH_SPEED} m/s (met, missed or not shown).",
        "",
    ]
    against = REF_OPEN_V1 if REF_OPEN_V1 in flat else REF_OPEN_V0
    lines += [*flat_head(against), *(flat_line(n, r, against) for n, r in flat.items()), ""]
    lines += [TABLES[1], ""]
    if fig := _curves(runs, out):
        lines += [f"![training curves]({fig})", ""]
    lines += ["Per set (`nao-walk tally` on the copies in `sets/`):", ""]
    recorded = {REF_REFLEX_V0: [str(p) for p in RECORDED_REFLEX_ROUGH]}
    rough_sets = {n: [str(p)] for n, p in copied.items() if n.endswith("-rough")}
    lines += [table({**recorded, **rough_sets}, REF_REFLEX_V0), ""]
    recorded = {REF_OPEN_V0: [str(p) for p in RECORDED_OPEN_LOOP_FLAT]}
    flat_sets = {n: [str(p)] for n, p in copied.items() if n.endswith("-flat")}
    ref = "open-loop-v1-flat" if "open-loop-v1-flat" in flat_sets else REF_OPEN_V0
    lines += [speed_table({**recorded, **flat_sets}, ref), ""]
    return lines


def cmd_report(args: argparse.Namespace) -> None:
    """Write the report from the judged run folders."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs_root = Path(args.runs)
    lines = report_lines(runs_root, out, study_runs(runs_root))
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out / 'README.md'}")


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; bad input is one line on stderr and exit code 2."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("commands", help="print the training commands and how they resume")
    c.add_argument("--seeds", type=int, default=DEFAULT_SEEDS, help="runs per algorithm")
    c.add_argument("--seed-base", type=int, default=0, help="first run seed")
    c.add_argument("--runs", default="runs", help="folder the comparisons go in")
    c.set_defaults(func=cmd_commands)
    j = sub.add_parser("judge", help="walk every complete run's policy on PyBullet's floors")
    j.add_argument("--runs", default="runs", help="folder holding the comparisons")
    j.add_argument("--workers", type=int, default=1, help="set files judged at once")
    j.add_argument("--only", help="judge only this comparison folder's runs (a name under --runs)")
    j.set_defaults(func=cmd_judge)
    r = sub.add_parser("report", help="README.md, table.csv, curves.png and sets/")
    r.add_argument("--runs", default="runs", help="folder holding the comparisons")
    r.add_argument("--out", default=str(OUT))
    r.set_defaults(func=cmd_report)
    args = p.parse_args(argv)
    if getattr(args, "workers", 1) < 1:
        p.error("--workers must be >= 1")
    try:
        args.func(args)
    except (StudyError, TallyError, RunError) as exc:
        print(f"per_cycle_10x: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
