"""``nao-walk compare``: optimizers x variants x seeds, each an ordinary run folder.

A comparison folder holds:

- ``compare.json``: the comparison's config (entries, seeds, budget, held-out
  settings, every run's config) — everything needed to repeat it;
- ``runs/<optimizer>@<variant>/seed<S>/``: one ordinary run folder per
  (entry, seed), written by the driver that takes the entry's name on the
  comparison's env (:mod:`nao_walk_runs.drivers`: the ask/tell driver for
  optimizer plugins, the SB3 drivers for RL algorithms), with the same
  budget (episodes), the same training-seed rule and the same held-out seeds;
- ``report.md``, ``table.csv`` and PNGs (:mod:`nao_walk_runs.compare_report`),
  rewritten whenever a run ends;
- ``events.jsonl`` (runs started and finished, with their wall and CPU time),
  ``utilization.json`` (the last session's worker utilization) and ``.lock``.

Scheduling: whole runs are the unit of work. ``workers`` runs go at once, each
in its own process (``process`` backend: spawned workers; ``ray``: one Ray
task of one CPU per run, on a local instance or ``--ray-address``), each run
evaluating its episodes serially, so every core stays busy until fewer runs
than workers remain. A run's results do not depend on where it ran.

Resume (``--resume DIR``, also after ``kill -9``): complete runs are kept;
an unfinished run continues from its folder if its driver resumes it
(:attr:`Driver.resumes <nao_walk_runs.drivers.Driver.resumes>`: ask/tell runs
lose no finished episode; an ARS run on the residual env walks again at most
the episodes of one unfinished update, identically), else it starts again
from scratch (SB3's own checkpoints are pickles, which this project does not
write), which reproduces the same trials.

Entries: ``--optimizers a,b,c`` runs each optimizer under every variant;
``name@variant`` restricts one optimizer to one variant. Variants are named
env-keyword overrides (``--variants '{"full": {}, "no-stride": {"stride_update": false}}'``);
the physics engine is one (``{"mujoco": {"engine": "mujoco"}}``): ``compare.json``
records each variant's engine (``engines``) and the report names each entry's.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .atomic import atomic_write_json
from .checks import check_backend, check_env_kwargs
from .drivers import Driver, DriverRegistry, default_registry, short_env_id
from .errors import RunError
from .lock import FolderLock
from .runfolder import CURVE, EXPORT_FILES, HOLDOUT, read_jsonl, read_status
from .task import engine_of, is_count

CONFIG = "compare.json"
EVENTS = "events.jsonl"
UTILIZATION = "utilization.json"
FORMAT = 1


def parse_entries(optimizers: str | Sequence[str], variants: Mapping[str, Any]) -> list[dict]:
    """Entries ``{"optimizer", "variant", "name"}`` from ``--optimizers`` and the variants.

    :raises RunError: empty list, unknown variant, duplicates.
    """
    names = optimizers.split(",") if isinstance(optimizers, str) else list(optimizers)
    names = [n.strip() for n in names if n.strip()]
    if not names:
        raise RunError("--optimizers is empty")
    out: list[dict] = []
    for n in names:
        opt, _, var = n.partition("@")
        vs = [var] if var else list(variants)
        for v in vs:
            if v not in variants:
                raise RunError(f"entry {n!r}: unknown variant {v!r}; known: {', '.join(variants)}")
            e = {"optimizer": opt, "variant": v, "name": f"{opt}@{v}"}
            if e in out:
                raise RunError(f"entry {e['name']} given twice")
            out.append(e)
    return out


def check_variants(variants: Any) -> dict[str, dict[str, Any]]:
    """Validate ``--variants``: a JSON object of named JSON objects (env kwargs overrides).

    :raises RunError: not of that shape, or a bad name.
    """
    if variants is None:
        return {"full": {}}
    if not isinstance(variants, Mapping) or not variants:
        raise RunError("--variants must be a non-empty JSON object of name: {env kwargs}")
    for name, kw in variants.items():
        if not isinstance(name, str) or not name or any(c in name for c in "/@, "):
            raise RunError(f"bad variant name {name!r} (no '/', '@', ',' or spaces)")
        if not isinstance(kw, Mapping):
            raise RunError(f"variant {name!r} must be a JSON object of env kwargs, got {kw!r}")
    return {k: dict(v) for k, v in variants.items()}


def variant_engines(
    env_kwargs: Mapping[str, Any], variants: Mapping[str, Mapping[str, Any]]
) -> dict[str, str]:
    """The physics engine of each variant (its ``engine``, else the base's, else the default)."""
    return {v: engine_of({"env_kwargs": {**env_kwargs, **kw}}) for v, kw in variants.items()}


def prepare_comparison(
    optimizers: str | Sequence[str],
    *,
    seeds: int,
    budget: int,
    variants: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
    seeds_per_candidate: int = 1,
    holdout: int = 20,
    holdout_every: int | None = None,
    holdout_seed: int = 0,
    backend: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
    seed_base: int = 0,
    check_env: bool = True,
    env_id: str = "NaoWalk-v0",
    registry: DriverRegistry | None = None,
) -> dict[str, Any]:
    """Validate a comparison and return its ``compare.json`` content (nothing written).

    Every run's config is built here, by the driver that takes its entry's name
    on ``env_id``, so any bad name, option, variant or budget fails before a file
    exists.

    :param optimizers: comma-separated entries (``name`` or ``name@variant``).
    :param seeds: runs per entry (run seeds ``seed_base .. seed_base + seeds - 1``).
    :param budget: training episodes per run.
    :param variants: named env-kwargs overrides (default ``{"full": {}}``).
    :param env_kwargs: base env kwargs of every variant.
    :param options: per-optimizer options, ``{"paper-es": {...}, "sac": {...}}``.
    :param seeds_per_candidate: K.
    :param holdout: held-out episodes per evaluation.
    :param holdout_every: held-out evaluation period (episodes).
    :param holdout_seed: held-out seed, shared by every run.
    :param backend: ``process`` or ``ray`` (``serial``: one run at a time).
    :param workers: runs at once.
    :param ray_address: Ray cluster address.
    :param seed_base: first run seed.
    :param check_env: build the env once per variant to check its kwargs.
    :param env_id: an env some driver trains on: ``NaoWalk-v0`` (optimizers and SB3
        algorithms) or ``NaoWalkResidual-v0`` (per-cycle policies).
    :param registry: the drivers (default :func:`nao_walk_runs.drivers.default_registry`).
    :raises RunError: any bad input.
    """
    reg = registry or default_registry()
    if not is_count(seeds):
        raise RunError(f"--seeds must be a positive integer, got {seeds!r}")
    check_backend(backend, workers)
    variants, entries, options = _check_entries(optimizers, variants, options)
    base_env, full_id = dict(env_kwargs or {}), _env_id(reg, env_id)
    if check_env:
        _check_variant_envs(base_env, variants, full_id)
    cfg = {
        "format": FORMAT,
        "entries": entries,
        "variants": variants,
        "engines": variant_engines(base_env, variants),
        "env_id": full_id,
        "env_kwargs": base_env,
        "options": options,
        "seeds": seeds,
        "seed_base": seed_base,
        "budget": budget,
        "seeds_per_candidate": seeds_per_candidate,
        "holdout": holdout,
        "holdout_every": holdout_every,
        "holdout_seed": holdout_seed,
        "backend": backend,
        "workers": workers,
        "ray_address": ray_address,
        "argv": list(sys.argv),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    cfg["runs"] = _plan_runs(reg, cfg)
    return cfg


def _check_entries(
    optimizers: str | Sequence[str], variants: Any, options: Any
) -> tuple[dict[str, dict[str, Any]], list[dict], dict[str, Any]]:
    """The variants, the entries and the per-optimizer options of a comparison, checked.

    :raises RunError: bad variants, entries, or options.
    """
    variants = check_variants(variants)
    entries = parse_entries(optimizers, variants)
    return variants, entries, _check_options(options, entries)


def _check_options(options: Any, entries: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``--options``: a JSON object keyed by names of the comparison's entries.

    :raises RunError: not an object, or a name no entry has.
    """
    if options is not None and not isinstance(options, Mapping):
        raise RunError("--options must be a JSON object keyed by optimizer name")
    options = dict(options or {})
    unknown = sorted(set(options) - {e["optimizer"] for e in entries})
    if unknown:
        raise RunError(f"--options names optimizer(s) not in the comparison: {', '.join(unknown)}")
    return options


def _env_id(registry: DriverRegistry, env_id: str) -> str:
    """The full id of ``--env-id`` (short or full), an env some driver trains on.

    :raises RunError: no driver trains on it.
    """
    known = registry.env_ids()
    short = short_env_id(env_id)
    if short not in known:
        raise RunError(f"unknown env {env_id!r}; known: {', '.join(known)}")
    return known[short]


def _check_variant_envs(
    base_env: Mapping[str, Any], variants: Mapping[str, Mapping[str, Any]], env_id: str
) -> None:
    """Build each variant's env once: bad kwargs fail before any file exists.

    :raises RunError: a variant's env kwargs (the message names it).
    """
    for v, kw in variants.items():
        try:
            check_env_kwargs({**base_env, **kw}, env_id)
        except RunError as exc:
            raise RunError(f"variant {v!r}: {exc}") from exc


def _plan_runs(registry: DriverRegistry, cfg: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every run of a comparison (entry x seed) with its validated config.

    :param registry: the drivers.
    :param cfg: the comparison's config (:func:`prepare_comparison`'s, without ``runs``).
    :raises RunError: an entry no driver takes, bad options of an entry, or a config
        its driver rejects (the message names the entry).
    """
    keys = ("seeds_per_candidate", "holdout", "holdout_every", "holdout_seed")
    common = {k: cfg[k] for k in keys}
    common["env_id"] = cfg["env_id"]
    seeds = range(int(cfg["seed_base"]), int(cfg["seed_base"]) + int(cfg["seeds"]))
    runs = []
    for e in cfg["entries"]:
        ekw = {**cfg["env_kwargs"], **cfg["variants"][e["variant"]]}
        opts = cfg["options"].get(e["optimizer"], {})
        if not isinstance(opts, Mapping):
            raise RunError(f"--options for {e['optimizer']} must be a JSON object")
        try:
            driver = registry.for_entry(e["optimizer"], cfg["env_id"])
        except RunError as exc:
            raise RunError(f"entry {e['name']}: {exc}") from exc
        for s in seeds:
            runs.append(
                {
                    "entry": e["name"],
                    "optimizer": e["optimizer"],
                    "variant": e["variant"],
                    "seed": s,
                    "kind": driver.kind,
                    "dir": f"runs/{e['name']}/seed{s}",
                    "config": _run_config(driver, e, s, ekw, opts, cfg["budget"], common),
                }
            )
    return runs


def _run_config(
    driver: Driver,
    e: Mapping[str, Any],
    s: int,
    ekw: dict[str, Any],
    opts: Mapping[str, Any],
    budget: int,
    common: Mapping[str, Any],
) -> dict[str, Any]:
    """The config of one run, as its driver validates it.

    :raises RunError: the driver rejects the entry's settings (message names the entry).
    """
    try:
        return driver.prepare(e["optimizer"], budget, s, ekw, dict(opts), **common)
    except (ValueError, LookupError, ImportError, RunError) as exc:
        raise RunError(f"entry {e['name']}: {exc}") from exc


def run_one(
    out_dir: str, run: Mapping[str, Any], registry: DriverRegistry | None = None
) -> dict[str, Any]:
    """Run, resume or skip one run of a comparison (in a worker process or Ray task).

    A complete run is skipped; an unfinished one continues from its folder if its
    driver resumes such runs, else its folder is cleared and it starts again.

    :param out_dir: the comparison folder.
    :param run: one entry of ``compare.json``'s ``runs``.
    :param registry: the drivers (default :func:`nao_walk_runs.drivers.default_registry`).
    :return: ``dir``, ``skipped``, ``wall_s`` and ``cpu_s`` of this call.
    """
    t0, c0 = time.time(), time.process_time()
    d = Path(out_dir) / run["dir"]
    started = (d / "config.json").exists()
    if started and read_status(d).get("complete"):
        return {"dir": run["dir"], "skipped": True, "wall_s": 0.0, "cpu_s": 0.0}
    driver = (registry or default_registry()).get(run["kind"])
    resume = started and driver.resumes(run["config"])
    if not resume and d.exists() and any(p.name != ".lock" for p in d.iterdir()):
        with FolderLock(d):  # a run that does not resume starts again: lock, then clear
            for p in d.iterdir():
                if p.name != ".lock":
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
    driver.run(d, run["config"], progress=False, resume=resume)
    return {
        "dir": run["dir"],
        "skipped": False,
        "wall_s": time.time() - t0,
        "cpu_s": time.process_time() - c0,
    }


def _die_with_parent() -> None:
    """Worker initializer: on Linux, get SIGKILL when the comparison process dies."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PDEATHSIG
        except OSError:
            pass


def run_comparison(
    out_dir: Path,
    config: Mapping[str, Any] | None = None,
    resume: bool = False,
    progress: bool = True,
    backend_override: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run (or resume) a comparison into ``out_dir`` and write its report.

    :param out_dir: the comparison folder.
    :param config: from :func:`prepare_comparison` (new comparisons only).
    :param resume: continue the comparison in ``out_dir``.
    :param progress: show a progress bar of finished runs.
    :param backend_override: ``backend``/``workers``/``ray_address`` for this session.
    :return: the report's figures and the session's utilization.
    :raises RunError: folder not empty / not a comparison / held by another process.
    """
    out = Path(out_dir)
    if resume:
        cfg = read_comparison(out)
        lock = FolderLock(out)
    else:
        if config is None:
            raise ValueError("config is required for a new comparison")
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise RunError(f"{out} exists and is not empty (use --resume {out} to continue it)")
        out.mkdir(parents=True, exist_ok=True)
        lock = FolderLock(out)
        cfg = dict(config)
        atomic_write_json(out / CONFIG, cfg)
    try:
        return _schedule(out, cfg, progress, dict(backend_override or {}))
    finally:
        lock.release()


def read_comparison(out: Path) -> dict[str, Any]:
    """Load ``compare.json``.

    :raises RunError: missing or corrupt.
    """
    p = Path(out) / CONFIG
    if not p.is_file():
        raise RunError(f"{p} not found: not a comparison folder")
    try:
        cfg = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunError(f"{p} is corrupt: {exc}") from exc
    if not isinstance(cfg, dict) or cfg.get("format") != FORMAT or "runs" not in cfg:
        raise RunError(f"{p} is not a nao-walk comparison config (format {FORMAT})")
    return cfg


def _event(out: Path, event: Mapping[str, Any]) -> None:
    with open(out / EVENTS, "a", encoding="utf-8") as f:
        f.write(json.dumps({"time": time.time(), **event}) + "\n")
        f.flush()


def _schedule(
    out: Path, cfg: Mapping[str, Any], progress: bool, override: Mapping[str, Any]
) -> dict[str, Any]:
    backend = override.get("backend") or cfg["backend"]
    workers = int(override.get("workers") or cfg["workers"])
    address = override.get("ray_address") or cfg.get("ray_address")
    runs = list(cfg["runs"])
    # seed-major order: an interrupted comparison has every entry on its first seeds
    order = {e["name"]: i for i, e in enumerate(cfg["entries"])}
    todo = sorted(
        (r for r in runs if not _complete(out / r["dir"])),
        key=lambda r: (r["seed"], order.get(r["entry"], 0)),
    )
    _event(
        out,
        {
            "kind": "session",
            "runs": len(runs),
            "todo": len(todo),
            "backend": backend,
            "workers": workers,
            "pid": os.getpid(),
        },
    )
    pbar = None
    if progress:
        from tqdm import tqdm

        pbar = tqdm(
            total=len(runs),
            initial=len(runs) - len(todo),
            unit="run",
            file=sys.stderr,
            dynamic_ncols=True,
        )
    t0 = time.time()
    busy = cpu = 0.0

    def finished(res: Mapping[str, Any]) -> None:
        nonlocal busy, cpu
        busy += float(res["wall_s"])
        cpu += float(res["cpu_s"])
        _event(out, {"kind": "run_finished", **res})
        write_comparison_report(out, cfg)
        if pbar is not None:
            pbar.update(1)

    try:
        if backend == "ray":
            _run_ray(out, todo, workers, address, finished)
        elif backend == "serial" or workers == 1:
            for r in todo:
                finished(run_one(str(out), r))
        else:
            _run_processes(out, todo, workers, finished)
    finally:
        if pbar is not None:
            pbar.close()
    wall = time.time() - t0
    util = {
        "backend": backend,
        "workers": workers,
        "runs_this_session": len(todo),
        "wall_s": round(wall, 2),
        "busy_s": round(busy, 2),
        "cpu_s": round(cpu, 2),
        "utilization_busy": round(busy / (workers * wall), 4) if wall > 0 else None,
        "utilization_cpu": round(cpu / (workers * wall), 4) if wall > 0 else None,
    }
    atomic_write_json(out / UTILIZATION, util)
    rep = write_comparison_report(out, cfg)
    return {"report": rep, "utilization": util}


def _run_processes(out: Path, todo: list[dict], workers: int, finished: Any) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_die_with_parent) as pool:
        futures = {pool.submit(run_one, str(out), r) for r in todo}
        while futures:
            done, futures = wait(futures, return_when=FIRST_COMPLETED)
            for f in done:
                finished(f.result())


def _run_ray(out: Path, todo: list[dict], workers: int, address: str | None, finished: Any) -> None:
    from .backends import import_ray

    ray = import_ray()
    owns = not ray.is_initialized()
    if owns:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(
                address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False
            )
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(run_one)
        refs = [task.remote(str(out.resolve()), r) for r in todo]
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            finished(ray.get(done[0]))
    finally:
        if owns:
            ray.shutdown()


def _complete(d: Path) -> bool:
    return (d / "config.json").exists() and bool(read_status(d).get("complete"))


def collect_runs(out: Path, cfg: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per-run data for :func:`nao_walk_runs.compare_report.write_report`."""
    rows = []
    for r in cfg["runs"]:
        d = Path(out) / r["dir"]
        st = read_status(d) if (d / "config.json").exists() else {}
        hold = read_jsonl(d / HOLDOUT)[0] if d.exists() else []
        rows.append(
            {
                "entry": r["entry"],
                "optimizer": r["optimizer"],
                "variant": r["variant"],
                "engine": engine_of(r.get("config") or {}),
                "seed": r["seed"],
                "complete": bool(st.get("complete")),
                "wall_time_s": float(st.get("wall_time_s", 0.0)),
                "episodes": int(st.get("episodes", 0)),
                "holdout": hold,
            }
        )
    return rows


def write_comparison_report(out: Path, cfg: Mapping[str, Any]) -> dict[str, Any]:
    """(Re)write ``report.md``, ``table.csv`` and the PNGs from the run folders."""
    from .compare_report import write_report

    argv = list(cfg.get("argv") or [])
    cmd = " ".join(["nao-walk", *argv[1:]]) if argv else None
    return write_report(
        Path(out),
        collect_runs(out, cfg),
        title=f"Comparison: {', '.join(e['name'] for e in cfg['entries'])}",
        budget=int(cfg["budget"]),
        command=cmd,
    )


#: Files of a run folder kept by :func:`export_comparison` (small: no trial log).
EXPORT_RUN_FILES = tuple(n for n in EXPORT_FILES if n != CURVE)


def export_comparison(out: Path, dest: Path) -> list[str]:
    """Rewrite the report of a comparison and copy its compact form to ``dest``.

    ``dest`` gets ``compare.json``, the report (``report.md``, ``table.csv``,
    PNGs, ``utilization.json``) and, per run, :data:`EXPORT_RUN_FILES` (no
    trial logs: tens of KB per run instead of MB; trained policies' weights
    are kept, so ``nao-walk evaluate/replay`` work on the export). Unfinished runs are copied
    whole, so ``nao-walk compare --resume DEST`` continues the comparison from
    the exported folder.

    :return: the files written, relative to ``dest``.
    :raises RunError: ``out`` is not a comparison folder, or ``dest`` is ``out``.
    """
    out, dest = Path(out), Path(dest)
    cfg = read_comparison(out)
    if dest.resolve() == out.resolve():
        raise RunError("export destination is the comparison folder itself")
    write_comparison_report(out, cfg)
    written: list[str] = []
    dest.mkdir(parents=True, exist_ok=True)
    for p in sorted(out.iterdir()):
        if p.is_file() and p.name != ".lock" and p.name != EVENTS:
            shutil.copy2(p, dest / p.name)
            written.append(p.name)
    for r in cfg["runs"]:
        src, dst = out / r["dir"], dest / r["dir"]
        if not src.exists():
            continue
        dst.mkdir(parents=True, exist_ok=True)
        if _complete(src):
            names = [n for n in EXPORT_RUN_FILES if (src / n).exists()]
        else:
            names = [q.name for q in src.iterdir() if q.is_file() and q.name != ".lock"]
        for n in names:
            shutil.copy2(src / n, dst / n)
            written.append(f"{r['dir']}/{n}")
    return written
