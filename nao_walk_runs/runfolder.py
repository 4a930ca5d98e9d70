"""The run-folder writer: one folder per run, whoever drives the loop (ask/tell driver, SB3).

A run folder holds:

- ``config.json``: everything needed to repeat the run (optimizer and all its
  options, budget in episodes, seeds per candidate, run seed, the task: env id
  and keyword arguments, the physics engine (``engine``, resolved: also when
  the env's default ran), box and start; held-out settings; backend and
  workers; package versions, ``mujoco`` among them (None: not installed);
  the command line).
- ``trials.jsonl``: one line per trial (candidate), in trial order: generation,
  candidate index, normalized and physical parameters, the value, metrics and
  fitness the optimizer saw, and each of its K episodes (reset seed, reward,
  the env's whole info). Appended (fsynced) when the trial's generation is
  told, because fitness may depend on the whole generation (eq. (8)).
- ``trials.partial.jsonl``: the journal of the current generation's episodes;
  each is appended and flushed the moment it ends, so a kill at any point
  loses no finished episode. Emptied once the generation is committed.
- ``checkpoint.json``: the optimizer's JSON state summary after every
  generation (atomic). Resume replays ``trials.jsonl`` through a fresh
  optimizer (bit-for-bit checks) and compares the state with it.
- ``holdout.jsonl``: the held-out evaluations of the optimizer's
  recommendation (every ``holdout_every`` episodes and at the end), reported
  apart from the budget; at the end, when the search starts from ``x0``, one
  more line ``"of": "start"``: the start on the same seeds (``at_episodes``
  null: no point of the search's curve).
- ``best.json``: the run's result: the latest recommendation with its
  held-out figures, and (for reference only) the best single trial. At the
  end of a run with a start, the start instead when the recommendation is not
  at least as good (more episodes without a fall, or as many and no lower speed)
  (``"kept_start": true``, the recommendation under ``recommendation``;
  otherwise ``"kept_start": false``, the start under ``start``).
- ``status.json``: complete or not, episodes spent, wall time over sessions.
- ``curve.png``, ``summary.md``, ``events.jsonl`` (worker replacements,
  resumes) and ``.lock`` (:mod:`nao_walk_runs.lock`).

:class:`RunFolder` does the file work; :func:`build_config`,
:func:`trial_record` and :func:`best_record` build what goes in.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .atomic import (  # noqa: F401  (re-exported)
    RunError,
    atomic_write_json,
    atomic_write_text,
    read_jsonl,
    share_mode,
)
from .lock import LOCK, FolderLock
from .task import engine_of

CONFIG = "config.json"
TRIALS = "trials.jsonl"
PARTIAL = "trials.partial.jsonl"
CHECKPOINT = "checkpoint.json"
HOLDOUT = "holdout.jsonl"
BEST = "best.json"
STATUS = "status.json"
CURVE = "curve.png"
SUMMARY = "summary.md"
EVENTS = "events.jsonl"
#: Run-folder format (2: K episodes per trial, held-out evaluation, float64 candidates).
FORMAT = 2


def package_versions(extra: Sequence[str] = ()) -> dict[str, str | None]:
    """Versions of Python and the packages a run depends on.

    :param extra: more distribution names (e.g. ``stable-baselines3``).
    """
    from importlib import metadata

    out: dict[str, str | None] = {"python": platform.python_version()}
    names = (
        "nao-walk",
        "gymnasium",
        "pybullet",
        "mujoco",
        "numpy",
        "cma",
        "ray",
        "matplotlib",
        *extra,
    )
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def build_config(
    optimizer: str,
    options: Mapping[str, Any],
    budget: int,
    seed: int,
    task_config: Mapping[str, Any],
    *,
    holdout: int = 20,
    holdout_every: int | None = None,
    holdout_seed: int = 0,
    backend: str = "serial",
    workers: int = 1,
    ray_address: str | None = None,
    extra_versions: Sequence[str] = (),
    **extra: Any,
) -> dict[str, Any]:
    """The ``config.json`` content of a run (shared by every driver).

    :param optimizer: optimizer name (``sb3-sac`` etc. for SB3 drivers).
    :param options: the full option set, defaults included.
    :param budget: training episodes.
    :param seed: run seed.
    :param task_config: :meth:`nao_walk_runs.task.WalkTask.config`.
    :param holdout: held-out episodes per evaluation (0: none).
    :param holdout_every: evaluate every this many training episodes (None: at the end only).
    :param holdout_seed: seed of the held-out reset seeds.
    :param backend: evaluation backend name.
    :param workers: workers of the backend.
    :param ray_address: Ray cluster address, if any.
    :param extra_versions: more distributions whose versions matter.
    :param extra: more entries (driver-specific).
    """
    return {
        "format": FORMAT,
        "optimizer": optimizer,
        "options": dict(options),
        "budget": int(budget),
        "seed": int(seed),
        **dict(task_config),
        "holdout": int(holdout),
        "holdout_every": None if holdout_every is None else int(holdout_every),
        "holdout_seed": int(holdout_seed),
        "backend": backend,
        "workers": int(workers),
        "ray_address": ray_address,
        **extra,
        "versions": package_versions(extra_versions),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "argv": list(sys.argv),
    }


def holdout_due(config: Mapping[str, Any], episodes: int) -> list[int]:
    """The held-out checkpoints (in training episodes) reached by ``episodes``.

    :param config: the run config.
    :param episodes: training episodes spent.
    """
    every = config.get("holdout_every")
    if not config.get("holdout") or not every:
        return []
    return list(range(int(every), int(episodes) + 1, int(every)))


def trial_record(
    index: int,
    generation: int,
    candidate: int,
    x: Sequence[float],
    physical: Mapping[str, float],
    episodes: Sequence[Mapping[str, Any]],
    value: float,
    metrics: Mapping[str, float],
    fitness: float | None,
    origin: str | None = None,
) -> dict[str, Any]:
    """One line of ``trials.jsonl``.

    :param index: global trial index.
    :param generation: the optimizer's generation (batch) counter.
    :param candidate: index inside the batch.
    :param x: the candidate (normalized, float64).
    :param physical: its physical parameter values.
    :param episodes: its episodes (``k``, ``reset_seed``, ``reward``, ``info``).
    :param value: the value told to the optimizer (mean reward).
    :param metrics: the metrics told to the optimizer.
    :param fitness: the fitness the optimizer assigned.
    :param origin: how the candidate was made, when the optimizer says.
    """
    rec: dict[str, Any] = {
        "trial": int(index),
        "generation": int(generation),
        "candidate": int(candidate),
        "normalized": [float(v) for v in x],
        "physical": dict(physical),
        "value": float(value),
        "metrics": {k: float(v) for k, v in metrics.items()},
        "fitness": None if fitness is None else float(fitness),
    }
    if origin is not None:
        rec["origin"] = origin
    rec["episodes"] = [dict(e) for e in episodes]
    return rec


def best_record(
    config: Mapping[str, Any],
    x: Sequence[float],
    physical: Mapping[str, float],
    holdout: Mapping[str, Any] | None,
    best_trial: Mapping[str, Any] | None,
    **extra: Any,
) -> dict[str, Any]:
    """``best.json``: the recommendation and its held-out figures (the run's result).

    ``nao-walk replay/evaluate best.json`` use ``normalized``. The best single
    trial is kept under ``best_trial`` for reference: a lucky draw, not a result.

    :param config: the run config.
    :param x: the recommended candidate.
    :param physical: its physical values.
    :param holdout: its latest held-out evaluation (None before any).
    :param best_trial: the trial record with the best fitness, or None.
    :param extra: more entries (e.g. ``policy`` for SB3 drivers; ``kept_start`` with
        ``recommendation``/``start`` and ``what`` at the end of a run with a start).
    """
    bt = None
    if best_trial is not None:
        bt = {
            k: best_trial.get(k)
            for k in ("trial", "generation", "fitness", "value", "metrics", "normalized")
        }
        bt["reset_seeds"] = [e["reset_seed"] for e in best_trial.get("episodes", [])]
        bt["episodes"] = [
            {"reset_seed": e["reset_seed"], "reward": e["reward"], "fell": e["info"].get("fell")}
            for e in best_trial.get("episodes", [])
        ]
    return {
        "optimizer": config["optimizer"],
        "seed": config["seed"],
        "env_id": config["env_id"],
        "env_kwargs": config["env_kwargs"],
        "engine": engine_of(config),
        "seeds_per_candidate": config.get("seeds_per_candidate", 1),
        "what": "the optimizer's recommendation, judged on held-out reset seeds",
        "normalized": [float(v) for v in x],
        "physical": dict(physical),
        "holdout": None if holdout is None else dict(holdout),
        "best_trial": bt,
        **extra,
    }


class RunFolder:
    """Writes and reads one run folder, holding its lock while open for writing.

    :param out_dir: the run folder (existing).
    :param lock: take the folder's lock (every writer does; readers pass False).
    :raises nao_walk_runs.lock.FolderLocked: another process writes the folder.
    """

    def __init__(self, out_dir: Path, lock: bool = True) -> None:
        self.dir = Path(out_dir)
        self._lock = FolderLock(self.dir) if lock else None

    @classmethod
    def create(cls, out_dir: Path, config: Mapping[str, Any]) -> RunFolder:
        """Create a new run folder, lock it and write ``config.json``.

        :param out_dir: must not exist, or be an empty directory.
        :param config: the run configuration.
        :raises RunError: the folder exists and is not empty.
        """
        out = Path(out_dir)
        # a lone lock file (a writer killed before config.json, an SB3 restart) is no content
        if out.exists() and (not out.is_dir() or any(p.name != LOCK for p in out.iterdir())):
            raise RunError(f"{out} exists and is not empty (use --resume {out} to continue it)")
        out.mkdir(parents=True, exist_ok=True)
        w = cls(out)
        atomic_write_json(out / CONFIG, dict(config))
        return w

    @classmethod
    def open(cls, out_dir: Path) -> RunFolder:
        """Open an existing run folder for writing (resume).

        :raises RunError: not a run folder; :class:`~nao_walk_runs.lock.FolderLocked`.
        """
        read_config(out_dir)  # a clear error before the lock file is created
        return cls(out_dir)

    def close(self) -> None:
        """Release the lock."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def read_config(self) -> dict[str, Any]:
        """Load ``config.json`` (see :func:`read_config`)."""
        return read_config(self.dir)

    def _append(self, name: str, record: Mapping[str, Any], sync: bool = False) -> None:
        with open(self.dir / name, "a", encoding="utf-8") as f:
            f.write(json.dumps(record, allow_nan=False) + "\n")
            f.flush()
            if sync:
                os.fsync(f.fileno())

    def journal(self, record: Mapping[str, Any]) -> None:
        """Append a finished episode of the current generation to the journal (flushed)."""
        self._append(PARTIAL, record)

    def commit(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Append a told generation to ``trials.jsonl`` (fsynced), then clear the journal."""
        with open(self.dir / TRIALS, "a", encoding="utf-8") as f:
            for r in records:
                f.write(json.dumps(r, allow_nan=False) + "\n")
            f.flush()
            os.fsync(f.fileno())
        with open(self.dir / PARTIAL, "w", encoding="utf-8"):
            pass

    def log_trial(self, record: Mapping[str, Any]) -> None:
        """Append one complete trial (with fitness) to ``trials.jsonl`` at once (SB3 drivers)."""
        self._append(TRIALS, record, sync=True)

    def log_holdout(self, record: Mapping[str, Any]) -> None:
        """Append one held-out evaluation to ``holdout.jsonl`` (fsynced)."""
        self._append(HOLDOUT, record, sync=True)

    def event(self, event: Mapping[str, Any]) -> None:
        """Append an event (worker replaced, resumed, ...) to ``events.jsonl``."""
        self._append(EVENTS, {"time": time.time(), **event})

    def load_trials(self) -> tuple[list[dict[str, Any]], bool]:
        """Committed trial records and whether the last line was torn."""
        return read_jsonl(self.dir / TRIALS)

    def load_partial(self) -> list[dict[str, Any]]:
        """Journaled episodes of the uncommitted generation."""
        return read_jsonl(self.dir / PARTIAL)[0]

    def load_holdout(self) -> list[dict[str, Any]]:
        """Held-out evaluations so far."""
        return read_jsonl(self.dir / HOLDOUT)[0]

    def rewrite(self, name: str, records: Iterable[Mapping[str, Any]]) -> None:
        """Atomically replace a JSON-lines file (drops a torn or uncommitted tail)."""
        atomic_write_text(
            self.dir / name, "".join(json.dumps(r, allow_nan=False) + "\n" for r in records)
        )

    def write_checkpoint(self, state: Mapping[str, Any]) -> None:
        """Atomically write ``checkpoint.json``."""
        atomic_write_json(self.dir / CHECKPOINT, dict(state))

    def read_checkpoint(self) -> dict[str, Any] | None:
        """Load ``checkpoint.json`` (None when absent)."""
        return _read_json(self.dir / CHECKPOINT)

    def write_best(self, best: Mapping[str, Any]) -> None:
        """Atomically write ``best.json``."""
        atomic_write_json(self.dir / BEST, dict(best))

    def read_status(self) -> dict[str, Any]:
        """``status.json`` (an empty status when absent)."""
        return read_status(self.dir)

    def write_status(self, status: Mapping[str, Any]) -> None:
        """Atomically write ``status.json``."""
        atomic_write_json(self.dir / STATUS, dict(status))

    def write_summary(
        self,
        config: Mapping[str, Any],
        records: list[dict[str, Any]],
        holdout: list[dict[str, Any]],
        best: Mapping[str, Any] | None,
        extra: Mapping[str, Any],
    ) -> None:
        """Write ``curve.png`` and ``summary.md``."""
        from .run_summary import curve_png, summary_md

        curve_png(self.dir / CURVE, records, holdout, title=str(config.get("optimizer", "")))
        atomic_write_text(self.dir / SUMMARY, summary_md(config, records, holdout, best, extra))


def _read_json(p: Path) -> dict[str, Any] | None:
    if not p.exists():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunError(f"{p} is corrupt: {exc}") from exc
    if not isinstance(data, dict):
        raise RunError(f"{p} is corrupt: not a JSON object")
    return data


def read_config(folder: Path) -> dict[str, Any]:
    """Load a run folder's ``config.json``.

    :raises RunError: missing, corrupt, or of another format.
    """
    p = Path(folder) / CONFIG
    if not p.is_file():
        raise RunError(f"{p} not found: not a run folder")
    cfg = _read_json(p)
    if cfg is None or cfg.get("format") != FORMAT:
        raise RunError(f"{p} is not a nao-walk run config (format {FORMAT})")
    return cfg


def read_status(folder: Path) -> dict[str, Any]:
    """A run folder's ``status.json`` (``{"complete": False, ...}`` when absent)."""
    st = _read_json(Path(folder) / STATUS)
    return st if st is not None else {"complete": False, "episodes": 0, "wall_time_s": 0.0}


#: Files of a finished run kept by :func:`export_run` besides the gzipped trial log
#: (a trained policy's weights and their description too, when the run has them).
EXPORT_FILES = (CONFIG, STATUS, HOLDOUT, BEST, SUMMARY, CURVE, "policy.pt", "policy.json")


def export_run(src: Path, dest: Path) -> list[str]:
    """Copy a finished run's config, report and held-out log to ``dest``, with
    its trial log as ``trials.jsonl.gz`` (a tenth of the size: every candidate
    of the search stays inspectable).

    :return: the files written, relative to ``dest``.
    :raises RunError: not a run folder, not complete, or ``dest`` is ``src``.
    """
    import gzip

    from .atomic import atomic_write_bytes

    src, dest = Path(src), Path(dest)
    read_config(src)
    if not read_status(src).get("complete"):
        raise RunError(f"{src}: the run is not complete; finish it with --resume first")
    if dest.resolve() == src.resolve():
        raise RunError("export destination is the run folder itself")
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for name in EXPORT_FILES:
        if (src / name).is_file():
            atomic_write_bytes(dest / name, (src / name).read_bytes())
            written.append(name)
    data = gzip.compress((src / TRIALS).read_bytes(), mtime=0)  # mtime 0: same bytes each time
    atomic_write_bytes(dest / (TRIALS + ".gz"), data)
    return [*written, TRIALS + ".gz"]
