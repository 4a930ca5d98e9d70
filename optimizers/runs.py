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

:class:`RunWriter` does the file work and does not care who drives the loop:
an ask/tell driver (:func:`run_optimization`) uses ``journal`` + ``commit``; a
driver that knows each trial's fitness at once (e.g. an SB3 callback) calls
``log_trial``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_env.params import PARAM_NAMES, as_dict, decode

from .backends import ENV_ID, EnvRunner, Job, import_ray, make_backend, trial_seed
from .base import Optimizer, ReplayMismatch, TrialResult, check_candidates, replay
from .registry import Registry, default_registry

CONFIG = "config.json"
TRIALS = "trials.jsonl"
PARTIAL = "trials.partial.jsonl"
CHECKPOINT = "checkpoint.json"
BEST = "best.json"
CURVE = "curve.png"
SUMMARY = "summary.md"
EVENTS = "events.jsonl"
FORMAT = 1


class RunError(RuntimeError):
    """A run folder that cannot be created or resumed (bad input, not a crash)."""


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file, fsync, ``os.replace``).

    :param path: destination.
    :param text: content.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON.

    :param path: destination.
    :param obj: JSON-serializable object.
    """
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n")


def read_jsonl(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """Read a JSON-lines file, tolerating a torn last line (a kill mid-write).

    :param path: the file (missing means empty).
    :return: ``(records, torn)``.
    :raises RunError: a corrupt line that is not the last one.
    """
    path = Path(path)
    if not path.exists():
        return [], False
    lines = path.read_text(encoding="utf-8").split("\n")
    out = []
    torn = False
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if k == len(lines) - 1:  # no newline after it: torn by a kill
                torn = True
                continue
            raise RunError(f"{path}: line {k + 1} is not valid JSON ({exc.msg})") from exc
    return out, torn


def package_versions() -> dict[str, str | None]:
    """Versions of Python and the packages a run depends on."""
    from importlib import metadata

    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in ("nao-walk", "gymnasium", "pybullet", "numpy", "cma", "ray", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


class RunWriter:
    """Writes and reads one run folder; independent of who drives the loop.

    :param out_dir: the run folder (existing).
    """

    def __init__(self, out_dir: Path) -> None:
        self.dir = Path(out_dir)
        self._trials = None
        self._partial = None

    @classmethod
    def create(cls, out_dir: Path, config: Mapping[str, Any]) -> RunWriter:
        """Create a new run folder and write ``config.json``.

        :param out_dir: must not exist, or be an empty directory.
        :param config: the run configuration.
        :raises RunError: the folder exists and is not empty.
        """
        out = Path(out_dir)
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise RunError(f"{out} exists and is not empty (use --resume {out} to continue it)")
        out.mkdir(parents=True, exist_ok=True)
        w = cls(out)
        atomic_write_json(out / CONFIG, dict(config))
        return w

    def read_config(self) -> dict[str, Any]:
        """Load ``config.json``.

        :raises RunError: missing or corrupt.
        """
        p = self.dir / CONFIG
        if not p.is_file():
            raise RunError(f"{p} not found: not a run folder")
        try:
            cfg = json.loads(p.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise RunError(f"{p} is corrupt: {exc}") from exc
        if not isinstance(cfg, dict) or cfg.get("format") != FORMAT:
            raise RunError(f"{p} is not a nao-walk run config (format {FORMAT})")
        return cfg

    def _append(self, name: str, record: Mapping[str, Any], sync: bool = False) -> None:
        with open(self.dir / name, "a", encoding="utf-8") as f:
            f.write(json.dumps(record, allow_nan=False) + "\n")
            f.flush()
            if sync:
                os.fsync(f.fileno())

    def journal(self, record: Mapping[str, Any]) -> None:
        """Append a finished trial of the current generation to the journal (flushed).

        :param record: the trial record (fitness not known yet).
        """
        self._append(PARTIAL, record)

    def commit(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Append a told generation to ``trials.jsonl`` (fsynced), then clear the journal.

        :param records: the generation's records with fitness, in trial order.
        """
        with open(self.dir / TRIALS, "a", encoding="utf-8") as f:
            for r in records:
                f.write(json.dumps(r, allow_nan=False) + "\n")
            f.flush()
            os.fsync(f.fileno())
        with open(self.dir / PARTIAL, "w", encoding="utf-8"):
            pass

    def log_trial(self, record: Mapping[str, Any]) -> None:
        """Append one complete trial (with fitness) to ``trials.jsonl`` at once.

        For drivers that know the fitness of each trial when it ends.

        :param record: the trial record.
        """
        self._append(TRIALS, record, sync=True)

    def event(self, event: Mapping[str, Any]) -> None:
        """Append an event (worker replaced, resumed, ...) to ``events.jsonl``.

        :param event: JSON-serializable mapping.
        """
        self._append(EVENTS, {"time": time.time(), **event})

    def load_trials(self) -> tuple[list[dict[str, Any]], bool]:
        """Committed trial records and whether the last line was torn."""
        return read_jsonl(self.dir / TRIALS)

    def load_partial(self) -> list[dict[str, Any]]:
        """Journaled trial records of the uncommitted generation."""
        return read_jsonl(self.dir / PARTIAL)[0]

    def rewrite_trials(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Atomically replace ``trials.jsonl`` (drops a torn or uncommitted tail).

        :param records: the records to keep.
        """
        atomic_write_text(
            self.dir / TRIALS, "".join(json.dumps(r, allow_nan=False) + "\n" for r in records)
        )

    def write_checkpoint(self, state: Mapping[str, Any]) -> None:
        """Atomically write ``checkpoint.json``.

        :param state: the optimizer's JSON state summary plus counters.
        """
        atomic_write_json(self.dir / CHECKPOINT, dict(state))

    def read_checkpoint(self) -> dict[str, Any] | None:
        """Load ``checkpoint.json`` (None when absent)."""
        p = self.dir / CHECKPOINT
        if not p.exists():
            return None
        try:
            return json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise RunError(f"{p} is corrupt: {exc}") from exc

    def write_best(self, best: Mapping[str, Any]) -> None:
        """Atomically write ``best.json``.

        :param best: the best trial record plus run identification.
        """
        atomic_write_json(self.dir / BEST, dict(best))

    def write_reports(
        self,
        config: Mapping[str, Any],
        records: list[dict[str, Any]],
        best: Mapping[str, Any] | None,
        extra: Mapping[str, Any],
    ) -> None:
        """Write ``curve.png`` and ``summary.md`` from the trial records.

        :param config: the run config.
        :param records: all trial records (with fitness), in trial order.
        :param best: the best record (``best.json`` content) or None.
        :param extra: more rows for the summary (optimizer report, timing).
        """
        from .reports import curve_png, summary_md

        curve_png(self.dir / CURVE, records, title=str(config.get("optimizer", "")))
        atomic_write_text(self.dir / SUMMARY, summary_md(config, records, best, extra))


def make_record(
    index: int,
    generation: int,
    candidate: int,
    reset_seed: int,
    action: np.ndarray,
    result: TrialResult,
    fitness: float | None,
    origin: str | None = None,
) -> dict[str, Any]:
    """One line of the trial log.

    :param index: global trial index.
    :param generation: the optimizer's generation (batch) counter.
    :param candidate: index inside the batch.
    :param reset_seed: the env reset seed.
    :param action: normalized float32 candidate.
    :param result: the trial result.
    :param fitness: fitness, or None while unknown (journal).
    :param origin: how the candidate was made, when the optimizer says.
    """
    a = np.asarray(action, dtype=np.float32)
    rec: dict[str, Any] = {
        "trial": int(index),
        "generation": int(generation),
        "candidate": int(candidate),
        "reset_seed": int(reset_seed),
        "normalized": [float(v) for v in a],
        "physical": as_dict(decode(a)),
        "reward": float(result.reward),
        "fitness": None if fitness is None else float(fitness),
    }
    if origin is not None:
        rec["origin"] = origin
    rec["info"] = dict(result.info)
    return rec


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
