"""Run-folder files, independent of who drives the loop (ask/tell driver, SB3, ...).

See :mod:`nao_walk_runs.driver` for the layout. :class:`RunWriter` writes and reads
the files; :func:`make_record` builds one trial-log line. Every whole-file write
is atomic (temporary file, fsync, ``os.replace``); JSON-lines files are
appended and flushed per record and tolerate a torn last line.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_env.params import as_dict, decode
from optimizers.base import TrialResult

from .atomic import (  # noqa: F401  (re-exported)
    RunError,
    atomic_write_json,
    atomic_write_text,
    read_jsonl,
    share_mode,
)

CONFIG = "config.json"
TRIALS = "trials.jsonl"
PARTIAL = "trials.partial.jsonl"
CHECKPOINT = "checkpoint.json"
BEST = "best.json"
CURVE = "curve.png"
SUMMARY = "summary.md"
EVENTS = "events.jsonl"
FORMAT = 1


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
