"""The run loop: an ask/tell optimizer against the walking task, into a run folder.

Each asked candidate is one *trial*, scored on ``K = seeds_per_candidate``
episodes (reset seeds :func:`~nao_walk_runs.task.train_seed` ``(run seed,
trial, k)``); its value is the mean reward and its metrics the mean eq. (8)
figures (:class:`~nao_walk_runs.task.WalkTask`). The budget counts episodes,
so the optimizer gets ``budget // K`` candidates and runs at different K
cost the same. Every ``holdout_every`` episodes and at the end, the
optimizer's recommendation (:meth:`optimizers.Optimizer.recommend`) is
evaluated on ``holdout`` held-out seeds: those figures are the run's result.

At the end, a run that starts from a point (its ``x0``; see :func:`has_start`)
also walks the start on the same held-out seeds, and keeps the start as its
result unless the recommendation is at least as good: episodes without a fall
first, then mean speed (:func:`keeps_recommendation`): a search never ships a worse gait than it
started from.

Resume replays ``trials.jsonl`` through a fresh optimizer, reuses every
journaled episode and every logged held-out evaluation, and continues: a run
killed at any point loses no finished episode, and ends identical to an
uninterrupted one, on any backend and worker count. See
:mod:`nao_walk_runs.runfolder` for the files.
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

from optimizers.base import Optimizer, ReplayMismatch, TrialResult, check_candidates, replay
from optimizers.registry import Registry, default_registry

from .backends import EnvRunner, Job, make_backend
from .checks import check_backend, check_holdout
from .evaluation import evaluate_action, holdout_seeds
from .runfolder import (
    CHECKPOINT,
    PARTIAL,
    RunError,
    RunFolder,
    best_record,
    build_config,
    holdout_due,
    trial_record,
)
from .selection import check_choosable
from .task import ENV_ID, WalkTask, is_count, run_env_kwargs, train_seed

#: Built-in optimizers whose search starts from the run's ``x0`` (the others, ``paper-es``
#: and ``random``, draw random starts and ignore it). A plugin says so itself with a
#: ``starts_from_x0`` attribute.
STARTS_FROM_X0 = frozenset({"cma"})


def has_start(cfg: Mapping[str, Any], opt: Optimizer) -> bool:
    """Whether the run's search starts from its ``x0`` (then the start is judged at the end).

    :param cfg: the run config.
    :param opt: its optimizer.
    """
    flag = getattr(opt, "starts_from_x0", None)
    if flag is not None:
        return bool(flag)
    return str(cfg["optimizer"]) in STARTS_FROM_X0


def keeps_recommendation(rec: Mapping[str, Any], start: Mapping[str, Any]) -> bool:
    """The rule: the recommendation is kept iff it is at least as good as the start on the
    same held-out seeds, episodes without a fall first, then mean forward speed (the
    order every choice of the project uses, :mod:`nao_walk_runs.selection`): more
    episodes without a fall win; as many, and no lower speed, win. A tie keeps the
    recommendation; a non-finite speed of the recommendation loses a tie on falls.

    Speeds are compared only at equal falls: the mean speed of an episode that fell is
    its speed until the fall, which a start that falls every time can win (the T1 under
    the league's command delay: 0/20 at 0.39 m/s until the falls, against 18/20 at 0.24).

    :param rec: the recommendation's final held-out evaluation.
    :param start: the start's, on the same seeds.
    """
    ok_r = int(rec["episodes"]) - int(rec["falls"])
    ok_s = int(start["episodes"]) - int(start["falls"])
    if ok_r != ok_s:
        return ok_r > ok_s
    return bool(float(rec["speed_mean_mps"]) >= float(start["speed_mean_mps"]))


def min_candidates(opt: Optimizer) -> int:
    """Candidates an optimizer needs for one full generation (ES: mu + lam; CMA: popsize)."""
    o = opt.options
    if hasattr(o, "mu") and hasattr(o, "lam"):
        return int(o.mu) + int(o.lam)
    pop = getattr(o, "popsize", 0) or 0
    if pop <= 0 and hasattr(o, "popsize"):
        pop = 4 + int(3 * math.log(opt.dim))  # pycma's default
    return max(1, int(pop))


def make_optimizer(cfg: Mapping[str, Any], registry: Registry | None = None) -> Optimizer:
    """The optimizer of a run config (fresh, deterministic from the config)."""
    reg = registry or default_registry()
    k = int(cfg.get("seeds_per_candidate", 1))
    return reg.create(
        cfg["optimizer"],
        dim=int(cfg["dim"]),
        seed=int(cfg["seed"]),
        budget=int(cfg["budget"]) // k,
        options=cfg["options"],
        bounds=tuple(cfg["bounds"]),
        x0=np.asarray(cfg["x0"], dtype=np.float64),
    )


def prepare_config(
    optimizer: str,
    options: Mapping[str, Any] | None,
    budget: int,
    seed: int,
    env_kwargs: Mapping[str, Any] | None,
    *,
    seeds_per_candidate: int = 1,
    holdout: int = 20,
    holdout_every: int | None = None,
    holdout_seed: int = 0,
    backend: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
    env_id: str = ENV_ID,
    registry: Registry | None = None,
    x0: Any = None,
) -> dict[str, Any]:
    """Validate the inputs of a run and return its ``config.json`` content (nothing written).

    The optimizer is built once (checking names, option types and values, the
    budget against one generation), and the full option set, task defaults
    (:meth:`WalkTask.default_options`) and option defaults included, is stored.

    :raises RunError: bad backend, workers, budget or held-out settings.
    :raises optimizers.OptionsError: bad options.
    :raises optimizers.RegistryError: unknown optimizer.
    """
    reg = registry or default_registry()
    check_backend(backend, workers)
    if env_kwargs is not None and not isinstance(env_kwargs, Mapping):
        raise RunError("env kwargs must be a JSON object")
    if options is not None and not isinstance(options, Mapping):
        raise RunError("optimizer options must be a JSON object")
    check_holdout(holdout, holdout_every)
    task = WalkTask(dict(env_kwargs or {}), env_id, seeds_per_candidate, x0)
    if not is_count(budget):
        raise RunError(f"budget must be a positive integer, got {budget!r}")
    k = task.seeds_per_candidate
    if budget < k:
        raise RunError(f"budget {budget} episodes is less than {k} seeds per candidate")
    cls = reg.get(optimizer)
    opts = dict(options or {})
    fields = {f.name for f in dataclasses.fields(cls.Options)} if hasattr(cls, "Options") else set()
    for name, value in task.default_options(optimizer).items():
        if name in fields:
            opts.setdefault(name, value)
    opt = reg.create(
        optimizer,
        dim=task.dim,
        seed=seed,
        budget=budget // k,
        options=opts,
        bounds=task.bounds,
        x0=task.x0,
    )
    need = min_candidates(opt)
    if budget // k < need:
        raise RunError(
            f"budget {budget} episodes at {k} seed(s) per candidate gives {budget // k} "
            f"candidates, fewer than one generation of {optimizer} ({need}); raise --budget"
        )
    full = dataclasses.asdict(opt.options) if dataclasses.is_dataclass(opt.options) else {}
    return build_config(
        optimizer,
        full,
        budget,
        seed,
        task.config(),
        holdout=holdout,
        holdout_every=holdout_every,
        holdout_seed=holdout_seed,
        backend=backend,
        workers=workers,
        ray_address=ray_address,
    )


class _Run:
    """State of one run session (the loop's bookkeeping)."""

    def __init__(self, folder: RunFolder, cfg: dict[str, Any], opt: Optimizer) -> None:
        self.folder, self.cfg, self.opt = folder, cfg, opt
        self.task = WalkTask.from_config(cfg)
        self.k = self.task.seeds_per_candidate
        self.seed = int(cfg["seed"])
        self.records: dict[int, dict[str, Any]] = {}
        self.pool: dict[tuple[int, int], dict[str, Any]] = {}
        self.holdout: list[dict[str, Any]] = []
        self.start_hold: dict[str, Any] | None = None  # the start's held-out walk (``of: start``)
        self.best_trial: dict[str, Any] | None = None

    @property
    def episodes(self) -> int:
        return len(self.records) * self.k

    def note_best(self, rec: dict[str, Any]) -> None:
        if self.best_trial is None or rec["fitness"] > self.best_trial["fitness"]:
            self.best_trial = rec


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
    :param config: from :func:`prepare_config` (new runs only).
    :param resume: continue the run in ``out_dir`` (config read from it).
    :param progress: show a tqdm progress bar on stderr.
    :param backend_override: ``backend``/``workers``/``ray_address`` to use instead
        of the config's on resume (results do not depend on them).
    :param registry: defaults to :func:`default_registry`.
    :return: ``best`` (``best.json``), ``trials``, ``episodes``, ``wall_time_s``, ``extra``.
    :raises RunError: the folder cannot be created, resumed, or is held by another process.
    """
    if resume:
        folder = RunFolder.open(Path(out_dir))
        cfg = folder.read_config()
    else:
        if config is None:
            raise ValueError("config is required for a new run")
        cfg = dict(config)
        folder = RunFolder.create(Path(out_dir), cfg)
    try:
        return _run(folder, cfg, resume, progress, backend_override, registry)
    finally:
        folder.close()


def _run(
    folder: RunFolder,
    cfg: dict[str, Any],
    resume: bool,
    progress: bool,
    backend_override: Mapping[str, Any] | None,
    registry: Registry | None,
) -> dict[str, Any]:
    run = dict(cfg)
    run.update({k: v for k, v in (backend_override or {}).items() if v is not None})
    try:
        opt = make_optimizer(cfg, registry)
    except Exception as exc:
        raise RunError(f"cannot rebuild the optimizer of {folder.dir}: {exc}") from exc
    st = _Run(folder, cfg, opt)
    pending: np.ndarray | None = None
    wall_before = float(folder.read_status().get("wall_time_s", 0.0)) if resume else 0.0
    if resume:
        pending = _restore(st)
    t0 = time.time()
    pbar = _progress(progress, int(cfg["budget"]), st.episodes + len(st.pool))
    # the recorded engine explicitly: a resumed run keeps its physics
    runner = EnvRunner(run_env_kwargs(cfg), cfg["env_id"])
    backend = make_backend(
        run["backend"],
        runner,
        int(run["workers"]),
        on_event=folder.event,
        ray_address=run.get("ray_address"),
    )

    def status(complete: bool) -> None:
        folder.write_status(
            {
                "complete": complete,
                "trials": len(st.records),
                "episodes": st.episodes,
                "budget": int(cfg["budget"]),
                "holdout_evaluations": len(st.holdout),
                "wall_time_s": round(wall_before + time.time() - t0, 3),
            }
        )

    try:
        _holdouts(st, backend, final=False, pbar=pbar)
        while True:
            if pending is None:
                if opt.done():
                    break
                cands = opt.ask()
            else:
                cands, pending = pending, None
            _generation(st, backend, cands, pbar)
            _holdouts(st, backend, final=False, pbar=pbar)
            _write_best(st)
            status(False)
        _holdouts(st, backend, final=True, pbar=pbar)
        _start_holdout(st, backend)
        _write_best(st)
    finally:
        backend.close()
        if pbar is not None:
            pbar.close()
    elapsed = time.time() - t0
    ordered = [st.records[i] for i in sorted(st.records)]
    extra = _summary_lines(st, run, elapsed, wall_before)
    best = _write_best(st)
    folder.write_summary(cfg, ordered, st.holdout, best, extra)
    (folder.dir / PARTIAL).unlink(missing_ok=True)  # empty once the run is complete
    status(True)
    return {
        "best": best,
        "trials": len(ordered),
        "episodes": st.episodes,
        "wall_time_s": elapsed,
        "extra": extra,
    }


def _summary_lines(
    st: _Run, run: Mapping[str, Any], elapsed: float, wall_before: float
) -> dict[str, Any]:
    """The lines a finished run adds to its ``summary.md`` (and returns as ``extra``).

    :param st: the run's state.
    :param run: its config with this session's backend settings.
    :param elapsed: this session's wall time (s).
    :param wall_before: the wall time of the sessions before it (s).
    """
    budget = int(st.cfg["budget"])
    return {
        "trials": len(st.records),
        "episodes": st.episodes,
        "budget (episodes)": st.cfg["budget"],
        "seeds per candidate": st.k,
        "ended before budget": st.episodes + st.k <= budget,
        "wall time of this session (s)": round(elapsed, 1),
        "wall time in total (s)": round(wall_before + elapsed, 1),
        "backend": run["backend"]
        if run["backend"] == "serial"
        else f"{run['backend']} x {run['workers']}",
        **st.opt.report(),
    }


def _generation(st: _Run, backend: Any, cands: np.ndarray, pbar: Any) -> None:
    """Evaluate one asked batch (reusing journaled episodes), tell, commit."""
    opt, k, task = st.opt, st.k, st.task
    start = opt.n_asked - len(cands)
    gen = opt.generation
    origins = getattr(opt, "last_origins", None)
    origins = origins if origins is not None and len(origins) == len(cands) else None
    episodes: dict[tuple[int, int], dict[str, Any]] = {}
    jobs = []
    for c, x in enumerate(cands):
        i = start + c
        for j in range(k):
            if (i, j) in st.pool:
                episodes[(i, j)] = st.pool[(i, j)]
            else:
                jobs.append(Job(i * k + j, task.action(x), train_seed(st.seed, i, j)))

    def on_result(job: Job, r: Any) -> None:
        i, j = divmod(job.index, k)
        e = {
            "trial": i,
            "k": j,
            "reset_seed": job.reset_seed,
            "normalized": [float(v) for v in cands[i - start]],
            "reward": float(r.reward),
            "info": dict(r.info),
        }
        st.folder.journal(e)
        episodes[(i, j)] = e
        if pbar is not None:
            pbar.update(1)

    backend.run(jobs, on_result)
    results, gen_eps = [], []
    for c in range(len(cands)):
        eps = [episodes[(start + c, j)] for j in range(k)]
        gen_eps.append(eps)
        results.append(task.result([(e["reward"], e["info"]) for e in eps]))
    ranked = opt.tell(cands, results)  # losses; the run folder keeps rewards and fitness
    recs = [
        trial_record(
            start + c,
            gen,
            c,
            cands[c],
            task.physical(cands[c]),
            [{kk: e[kk] for kk in ("k", "reset_seed", "reward", "info")} for e in gen_eps[c]],
            -results[c].loss,
            results[c].metrics,
            -ranked[c],
            origins[c] if origins else None,
        )
        for c in range(len(cands))
    ]
    st.folder.commit(recs)
    st.pool.clear()
    for r in recs:
        st.records[r["trial"]] = r
        st.note_best(r)
    st.folder.write_checkpoint(_checkpoint(opt))
    if pbar is not None:
        pbar.set_postfix_str(_postfix(st), refresh=True)


def _holdouts(st: _Run, backend: Any, final: bool, pbar: Any) -> None:
    """Run the held-out evaluations that are due and not yet logged."""
    cfg = st.cfg
    n = int(cfg.get("holdout", 0) or 0)
    if n <= 0 or not st.records:
        return
    done = {h["due"] for h in st.holdout}
    due = [d for d in holdout_due(cfg, st.episodes) if d not in done]
    if final and "final" not in done:
        due.append("final")
    if not due:
        return
    x = st.opt.recommend()
    last = st.holdout[-1] if st.holdout else None
    if (
        last is not None
        and last["at_episodes"] == st.episodes
        and np.array_equal(np.asarray(last["normalized"]), x)
    ):
        res = {k: v for k, v in last.items() if k not in ("due", "covers", "final")}
    else:
        res = evaluate_action(
            x, cfg["env_kwargs"], holdout_seeds(int(cfg["holdout_seed"]), n), backend
        )
        res = {
            "at_episodes": st.episodes,
            "at_trials": len(st.records),
            "generation": st.opt.generation,
            "normalized": [float(v) for v in x],
            "physical": st.task.physical(x),
            "holdout_seed": int(cfg["holdout_seed"]),
            **res,
        }
    rec = {"due": due[-1], "covers": due, "final": due[-1] == "final", **res}
    st.folder.log_holdout(rec)
    st.holdout.append(rec)
    if pbar is not None:
        pbar.set_postfix_str(_postfix(st), refresh=True)


def _start_holdout(st: _Run, backend: Any) -> None:
    """Walk the run's start on the final evaluation's seeds (once; logged as ``of: start``).

    Its record has ``at_episodes`` None (it is no point of the search's curve, and
    readers of ``holdout.jsonl`` that follow the search skip it) and the training
    episodes spent under ``after_episodes``.
    """
    cfg = st.cfg
    n = int(cfg.get("holdout", 0) or 0)
    if n <= 0 or not st.holdout or st.start_hold is not None or not has_start(cfg, st.opt):
        return
    final = st.holdout[-1]
    x = st.task.x0
    if np.array_equal(np.asarray(final["normalized"]), x):  # the same gait: the same walk
        res = {k: final[k] for k in final if k not in _HOLD_CONTEXT}
    else:
        seeds = holdout_seeds(int(cfg["holdout_seed"]), n)
        res = evaluate_action(x, cfg["env_kwargs"], seeds, backend)
    rec = {
        "of": "start",
        "due": "start",
        "covers": [],
        "final": False,
        "at_episodes": None,
        "after_episodes": st.episodes,
        "at_trials": len(st.records),
        "normalized": [float(v) for v in x],
        "physical": st.task.physical(x),
        "holdout_seed": int(cfg["holdout_seed"]),
        **res,
    }
    st.folder.log_holdout(rec)
    st.start_hold = rec


#: Entries of a held-out record that say where it was taken, not what it measured.
_HOLD_CONTEXT = (
    "of", "due", "covers", "final", "at_episodes", "after_episodes", "at_trials",
    "generation", "normalized", "physical", "holdout_seed",
)  # fmt: skip


def _figures(h: Mapping[str, Any]) -> dict[str, Any]:
    """A held-out record as ``best.json`` holds it (without its parameters)."""
    return {k: v for k, v in h.items() if k not in ("normalized", "physical")}


def _write_best(st: _Run) -> dict[str, Any] | None:
    """Write ``best.json``: the recommendation, or at the end the start if the search
    did not beat it (:func:`keeps_recommendation`)."""
    if not st.records:
        return None
    extra: dict[str, Any] = {}
    if st.holdout:
        h = st.holdout[-1]
        x, phys, hold = h["normalized"], h["physical"], _figures(h)
        s = st.start_hold
        if h["final"] and s is not None:
            rec = {"normalized": x, "physical": phys, "holdout": hold}
            start = {"normalized": s["normalized"], "physical": s["physical"]}
            start["holdout"] = _figures(s)
            eps = (*h.get("per_episode", ()), *s.get("per_episode", ()))
            seeds = [e["reset_seed"] for e in eps]
            check_choosable(reset_seeds=seeds, what="keeping the start over the recommendation")
            if keeps_recommendation(h, s):
                extra = {"kept_start": False, "start": start}
            else:
                x, phys, hold = start["normalized"], start["physical"], start["holdout"]
                extra = {
                    "what": "the run's start: the search's recommendation did not beat it "
                    "on held-out reset seeds (kept_start)",
                    "kept_start": True,
                    "recommendation": rec,
                }
    else:
        x = st.opt.recommend()
        phys, hold = st.task.physical(x), None
    b = best_record(st.cfg, x, phys, hold, st.best_trial, **extra)
    st.folder.write_best(b)
    return b


def _checkpoint(opt: Optimizer) -> dict[str, Any]:
    # format 3: the optimizers' state in losses (nao-walk 0.2); 2 held 0.1's best_fitness
    return {"format": 3, "trials_committed": opt.n_told, "state": opt.state_dict()}


def _told(record: Mapping[str, Any]) -> tuple[TrialResult, float | None]:
    """A trial record as replay tells it: the loss -value and the logged ranked loss."""
    fitness = record.get("fitness")
    result = TrialResult.from_reward(record["value"], record.get("metrics"), record.get("info"))
    return result, None if fitness is None else -float(fitness)


def _restore(st: _Run) -> np.ndarray | None:
    """Replay the committed log into the optimizer; fill records, pool and holdout.

    :return: the pending (asked, not told) candidates, or None.
    """
    folder, opt = st.folder, st.opt
    committed, torn = folder.load_trials()
    partial = folder.load_partial()
    ck = folder.read_checkpoint()

    def compare(o: Optimizer) -> None:
        # The checkpoint is written after a generation's tell, before the next ask.
        if ck is not None and ck.get("format") == 3 and ck.get("trials_committed") == o.n_told:
            if json.loads(json.dumps(_checkpoint(o))) != ck:
                raise ReplayMismatch(
                    f"the replayed optimizer state differs from {CHECKPOINT} "
                    "(different code or options?)"
                )

    try:
        used, pending = replay(opt, committed, on_told=compare, x_key="normalized", read=_told)
    except (ReplayMismatch, KeyError, TypeError, ValueError) as exc:
        raise RunError(f"cannot resume {folder.dir}: {exc}") from exc
    for r in used:
        st.records[int(r["trial"])] = r
        st.note_best(r)
    # Episodes past the replayed prefix (a kill during commit) go back to the pool.
    for r in committed:
        if int(r["trial"]) not in st.records:
            for e in r.get("episodes", []):
                st.pool[(int(r["trial"]), int(e["k"]))] = {
                    "trial": int(r["trial"]),
                    "normalized": r["normalized"],
                    **e,
                }
    for e in partial:
        # a kill between commit and clearing the journal leaves episodes of told trials
        if int(e["trial"]) not in st.records:
            st.pool[(int(e["trial"]), int(e["k"]))] = e
    if pending is not None:
        # journaled episodes must belong to the candidates asked again
        start = opt.n_asked - len(pending)
        for (i, _), e in st.pool.items():
            c = i - start
            if 0 <= c < len(pending):
                check_candidates(pending[c][None], [e], i, x_key="normalized")
    if torn or len(used) != len(committed):
        folder.rewrite("trials.jsonl", used)
    # Rewrite the journal too: a torn last line must not glue onto the next append.
    folder.rewrite(PARTIAL, [st.pool[key] for key in sorted(st.pool)])
    # Held-out evaluations logged for the replayed prefix are kept; later ones dropped.
    hold = [h for h in folder.load_holdout() if int(h["at_trials"]) <= len(st.records)]
    st.holdout = [h for h in hold if h.get("of") != "start"]
    starts = [h for h in hold if h.get("of") == "start"]
    st.start_hold = starts[-1] if starts else None
    folder.rewrite("holdout.jsonl", hold)
    folder.event(
        {
            "kind": "resumed",
            "trials_committed": len(used),
            "journaled_episodes": len(st.pool),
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
        unit="episode",
        dynamic_ncols=True,
        file=sys.stderr,
        smoothing=0.1,
    )


def _postfix(st: _Run) -> str:
    if st.holdout:
        h = st.holdout[-1]
        return (
            f"held-out {h['episodes'] - h['falls']}/{h['episodes']} no fall, "
            f"{h['distance_mean_m']:.2f} m"
        )
    if st.best_trial is not None:
        return f"best trial fitness {st.best_trial['fitness']:.3f} (training)"
    return ""
