"""Run folders: config, trial log, checkpoint, best, curve, summary, and resume.

A run folder holds:

- ``config.json``: everything needed to repeat the run (optimizer name and
  all its options, budget, seed, env id and keyword arguments, backend and
  workers, package versions).
- ``trials.jsonl``: one line per trial, in trial order: generation, candidate
  index, reset seed, normalized and physical parameters, reward, fitness and
  the env's whole info. Lines are appended (flushed and fsynced) when the
  trial's generation is told, because fitness may depend on the whole
  generation (eq. (8) of the paper).
- ``trials.partial.jsonl``: the journal of the current generation; each trial
  is appended and flushed the moment it completes, so a kill at any point
  loses no finished trial. It is emptied once the generation is committed.
- ``checkpoint.json``: the optimizer's JSON state summary, written atomically
  (temporary file + ``os.replace``) after every generation. Resume restores
  the optimizer by replaying ``trials.jsonl`` through a fresh optimizer of the
  same seed and options (bit-for-bit checks of the candidates and fitness) and
  compares the replayed state with this checkpoint.
- ``best.json``, ``curve.png``, ``summary.md``, and ``events.jsonl`` (worker
  replacements, resumes).

:class:`~nao_walk_runs.runfolder.RunWriter` (module :mod:`nao_walk_runs.runfolder`) does
the file work and does not care who drives the loop:
an ask/tell driver (:func:`run_optimization`) uses ``journal`` + ``commit``; a
driver that knows each trial's fitness at once (e.g. an SB3 callback) calls
``log_trial``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_env.params import PARAM_NAMES
from optimizers.base import Optimizer, ReplayMismatch, TrialResult, check_candidates, replay
from optimizers.registry import Registry, default_registry

from .backends import ENV_ID, EnvRunner, Job, import_ray, make_backend, trial_seed
from .runfolder import (  # noqa: F401  (re-exported: the run-folder API lives here too)
    BEST,
    CHECKPOINT,
    CONFIG,
    CURVE,
    EVENTS,
    FORMAT,
    PARTIAL,
    SUMMARY,
    TRIALS,
    RunError,
    RunWriter,
    atomic_write_json,
    atomic_write_text,
    make_record,
    package_versions,
    read_jsonl,
)


def build_config(
    optimizer: str,
    options: Mapping[str, Any] | None,
    budget: int,
    seed: int,
    env_kwargs: Mapping[str, Any] | None,
    backend: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    """Validate the inputs of a run and return its ``config.json`` content.

    Nothing is written. The optimizer is built once (checking names, option
    types and values) and the full option set, defaults included, is stored.

    :param optimizer: registered optimizer name.
    :param options: option values (JSON mapping).
    :param budget: number of trials.
    :param seed: run seed.
    :param env_kwargs: keyword arguments of the env.
    :param backend: ``serial``, ``process`` or ``ray``.
    :param workers: number of workers.
    :param ray_address: Ray cluster address or None.
    :param registry: defaults to :func:`default_registry`.
    """
    from .backends import BACKENDS

    reg = registry or default_registry()
    if backend not in BACKENDS:
        raise RunError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if backend == "ray":
        import_ray()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise RunError(f"workers must be a positive integer, got {workers!r}")
    if env_kwargs is not None and not isinstance(env_kwargs, Mapping):
        raise RunError("env kwargs must be a JSON object")
    if options is not None and not isinstance(options, Mapping):
        raise RunError("optimizer options must be a JSON object")
    opt = reg.create(optimizer, seed=seed, budget=budget, options=dict(options or {}))
    full = dataclasses.asdict(opt.options) if dataclasses.is_dataclass(opt.options) else {}
    return {
        "format": FORMAT,
        "optimizer": optimizer,
        "options": full,
        "budget": int(budget),
        "seed": int(seed),
        "env_id": ENV_ID,
        "env_kwargs": dict(env_kwargs or {}),
        "backend": backend,
        "workers": int(workers),
        "ray_address": ray_address,
        "param_names": list(PARAM_NAMES),
        "versions": package_versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "argv": list(sys.argv),
    }


def check_env_kwargs(env_kwargs: Mapping[str, Any], env_id: str = ENV_ID) -> None:
    """Build and close the env once, so bad keyword arguments fail before any file exists.

    :param env_kwargs: keyword arguments of the env.
    :param env_id: the env id.
    :raises RunError: the env rejects them.
    """
    import gymnasium as gym

    try:
        env = gym.make(env_id, **dict(env_kwargs))
    except Exception as exc:
        raise RunError(f"bad env kwargs {json.dumps(dict(env_kwargs))}: {exc}") from exc
    env.close()


def best_record(
    config: Mapping[str, Any], opt: Optimizer, records: Mapping[int, Mapping[str, Any]]
) -> dict[str, Any] | None:
    """``best.json`` content: the optimizer's best with its trial record.

    :param config: the run config.
    :param opt: the optimizer.
    :param records: trial records by index.
    """
    if opt.best_trial is None:
        return None
    x, fit, _ = opt.best()
    rec = dict(records[opt.best_trial])
    return {
        "optimizer": config["optimizer"],
        "seed": config["seed"],
        "env_id": config["env_id"],
        "env_kwargs": config["env_kwargs"],
        "fitness": float(fit),
        **{k: rec[k] for k in ("trial", "generation", "reset_seed", "reward")},
        "normalized": [float(v) for v in x],
        "physical": rec["physical"],
        "info": rec["info"],
    }


def run_optimization(
    out_dir: Path,
    config: Mapping[str, Any] | None = None,
    resume: bool = False,
    progress: bool = True,
    backend_override: Mapping[str, Any] | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    """Run (or resume) an optimization into ``out_dir``.

    :param out_dir: the run folder.
    :param config: from :func:`build_config` (new runs only).
    :param resume: continue the run in ``out_dir`` (config read from it).
    :param progress: show a tqdm progress bar on stderr.
    :param backend_override: ``backend``/``workers``/``ray_address`` to use instead
        of the config's on resume (results do not depend on them).
    :param registry: defaults to :func:`default_registry`.
    :return: summary figures (``best`` record, trial count, wall time).
    """
    reg = registry or default_registry()
    if resume:
        writer = RunWriter(Path(out_dir))
        cfg = writer.read_config()
    else:
        if config is None:
            raise ValueError("config is required for a new run")
        cfg = dict(config)
        writer = RunWriter.create(Path(out_dir), cfg)
    run = dict(cfg)
    run.update({k: v for k, v in (backend_override or {}).items() if v is not None})
    seed = int(cfg["seed"])
    opt = reg.create(cfg["optimizer"], seed=seed, budget=int(cfg["budget"]), options=cfg["options"])
    records: dict[int, dict[str, Any]] = {}
    pool: dict[int, dict[str, Any]] = {}
    pending: np.ndarray | None = None
    if resume:
        pending = _restore(writer, opt, records, pool)
    t0 = time.time()
    pbar = _progress(progress, int(cfg["budget"]), len(records) + len(pool))
    best_dist = max(
        (
            float(r["info"].get("forward_distance_m", -math.inf))
            for r in [*records.values(), *pool.values()]
        ),
        default=-math.inf,
    )
    runner = EnvRunner(cfg["env_kwargs"], cfg["env_id"])
    backend = make_backend(
        run["backend"],
        runner,
        int(run["workers"]),
        on_event=writer.event,
        ray_address=run.get("ray_address"),
    )
    try:
        while True:
            if pending is None:
                if opt.done():
                    break
                cands = opt.ask()
            else:
                cands, pending = pending, None
            start = opt.n_asked - len(cands)
            gen = opt.generation
            origins = getattr(opt, "last_origins", None)
            origins = origins if origins is not None and len(origins) == len(cands) else None
            results: dict[int, TrialResult] = {}
            jobs = []
            for k, x in enumerate(cands):
                i = start + k
                if i in pool:
                    check_candidates(x[None], [pool[i]], i)
                    results[k] = TrialResult(float(pool[i]["reward"]), dict(pool[i]["info"]))
                else:
                    jobs.append(Job(i, x, trial_seed(seed, i)))

            def on_result(
                job: Job,
                r: TrialResult,
                start: int = start,
                gen: int = gen,
                origins: list[str] | None = origins,
            ) -> None:
                nonlocal best_dist
                k = job.index - start
                writer.journal(
                    make_record(
                        job.index,
                        gen,
                        k,
                        job.reset_seed,
                        job.action,
                        r,
                        None,
                        origins[k] if origins else None,
                    )
                )
                best_dist = max(best_dist, float(r.info.get("forward_distance_m", -math.inf)))
                if pbar is not None:
                    pbar.update(1)
                    pbar.set_postfix_str(_postfix(opt, best_dist), refresh=False)

            for job, r in zip(jobs, backend.run(jobs, on_result), strict=True):
                results[job.index - start] = r
            ordered = [results[k] for k in range(len(cands))]
            fit = opt.tell(cands, ordered)
            gen_records = [
                make_record(
                    start + k,
                    gen,
                    k,
                    trial_seed(seed, start + k),
                    cands[k],
                    ordered[k],
                    fit[k],
                    origins[k] if origins else None,
                )
                for k in range(len(cands))
            ]
            writer.commit(gen_records)
            pool.clear()
            for r in gen_records:
                records[r["trial"]] = r
            writer.write_checkpoint(_checkpoint(opt))
            b = best_record(cfg, opt, records)
            if b is not None:
                writer.write_best(b)
            if pbar is not None:
                pbar.set_postfix_str(_postfix(opt, best_dist))
    finally:
        backend.close()
        if pbar is not None:
            pbar.close()
    ordered_records = [records[i] for i in sorted(records)]
    b = best_record(cfg, opt, records)
    elapsed = time.time() - t0
    extra = {
        "trials": len(ordered_records),
        "budget": cfg["budget"],
        "ended before budget": len(ordered_records) < int(cfg["budget"]),
        "wall time of this session (s)": round(elapsed, 1),
        "sum of trial wall times (s)": round(
            sum(float(r["info"].get("wall_time_s", 0.0)) for r in ordered_records), 1
        ),
        "backend": run["backend"]
        if run["backend"] == "serial"
        else f"{run['backend']} x {run['workers']}",
        **opt.report(),
    }
    writer.write_reports(cfg, ordered_records, b, extra)
    if opt.done():
        (writer.dir / PARTIAL).unlink(missing_ok=True)  # empty once the run is complete
    return {"best": b, "trials": len(ordered_records), "wall_time_s": elapsed, "extra": extra}


def _checkpoint(opt: Optimizer) -> dict[str, Any]:
    return {"format": FORMAT, "trials_committed": opt.n_told, "state": opt.state_dict()}


def _restore(
    writer: RunWriter,
    opt: Optimizer,
    records: dict[int, dict[str, Any]],
    pool: dict[int, dict[str, Any]],
) -> np.ndarray | None:
    """Replay the committed log into ``opt``; fill ``records`` and ``pool``.

    :return: the pending (asked, not told) candidates, or None.
    """
    committed, torn = writer.load_trials()
    partial = writer.load_partial()
    ck = writer.read_checkpoint()

    def compare(o: Optimizer) -> None:
        # The checkpoint is written after a generation's tell, before the next ask.
        if ck is not None and ck.get("trials_committed") == o.n_told:
            if json.loads(json.dumps(_checkpoint(o))) != ck:
                raise ReplayMismatch(
                    f"the replayed optimizer state differs from {CHECKPOINT} "
                    "(different code or options?)"
                )

    try:
        used, pending = replay(opt, committed, on_told=compare)
    except (ReplayMismatch, KeyError, TypeError, ValueError) as exc:
        raise RunError(f"cannot resume {writer.dir}: {exc}") from exc
    for r in used:
        records[int(r["trial"])] = r
    # Records past the replayed prefix (a kill during commit) go back to the pool.
    for r in [*committed, *partial]:
        i = int(r["trial"])
        if i not in records:
            pool[i] = r
    if torn or len(used) != len(committed):
        writer.rewrite_trials(used)
    # Rewrite the journal too: a torn last line must not glue onto the next append.
    atomic_write_text(
        writer.dir / PARTIAL, "".join(json.dumps(pool[i]) + "\n" for i in sorted(pool))
    )
    writer.event(
        {
            "kind": "resumed",
            "trials_committed": len(used),
            "journaled": len(pool),
            "message": f"resumed after {len(used)} committed trials",
        }
    )
    return pending


def _progress(enabled: bool, total: int, initial: int) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="trial",
        dynamic_ncols=True,
        file=sys.stderr,
        smoothing=0.1,
    )


def _postfix(opt: Optimizer, best_dist: float) -> str:
    best = "-" if opt.best_trial is None else f"{opt.best()[1]:.3f}"
    dist = "-" if not math.isfinite(best_dist) else f"{best_dist:.2f} m"
    return f"best fitness {best}, farthest {dist}"
