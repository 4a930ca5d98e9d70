"""Backends on the real env with short trials: equivalence, seeds, dead workers, Ray
(actors and a comparison scheduled as Ray tasks)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import (
    SHORT,
    assert_same_log,
    read_best,
    read_holdout,
    read_trials,
    strip_nondeterministic,
)

import nao_walk_env
from nao_walk_runs.backends import (
    EnvRunner,
    Job,
    ProcessBackend,
    RayBackend,
    SerialBackend,
    TrialError,
    make_backend,
)
from nao_walk_runs.compare import prepare_comparison, run_comparison
from nao_walk_runs.driver import prepare_config, run_optimization
from nao_walk_runs.task import train_seed


def _jobs(n: int = 6, seed: int = 0) -> list[Job]:
    rng = np.random.default_rng(42)
    xs = [np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float32)]
    xs += [rng.uniform(-1, 1, 17).astype(np.float32) for _ in range(n - 1)]
    return [Job(i, x, train_seed(seed, i)) for i, x in enumerate(xs)]


def _strip(results):
    return [(r.reward, strip_nondeterministic(r.info)) for r in results]


class CrashOnce:
    """A runner that kills its own worker process at trial ``index`` the first time."""

    def __init__(self, marker: str, index: int) -> None:
        self.inner = EnvRunner(SHORT)
        self.marker = marker
        self.index = index

    def warmup(self) -> None:
        self.inner.warmup()

    def __call__(self, job: Job) -> dict:
        if job.index == self.index and not os.path.exists(self.marker):
            Path(self.marker).touch()
            os._exit(3)
        return self.inner(job)

    def close(self) -> None:
        self.inner.close()


def test_unknown_backend():
    with pytest.raises(ValueError, match="unknown backend 'gpu'; known: serial, process, ray"):
        make_backend("gpu", EnvRunner(SHORT))


def test_reset_seed_is_the_jobs_not_the_workers():
    """Same job, same episode; another reset seed, another episode."""
    x = np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float32)
    with SerialBackend(EnvRunner(SHORT)) as s:
        a, b, c = s.run([Job(0, x, 10), Job(1, x, 12), Job(2, x, 10)])
    assert _strip([a]) == _strip([c]) and a.reward != b.reward


def test_serial_and_process_pool_give_the_same_trials():
    jobs = _jobs(6)
    with SerialBackend(EnvRunner(SHORT)) as s:
        ref = s.run(jobs)
    seen = []
    with ProcessBackend(EnvRunner(SHORT), workers=2) as p:
        got = p.run(jobs, on_result=lambda j, r: seen.append(j.index))
        again = p.run(list(reversed(jobs)))  # persistent workers, other order, same results
    assert _strip(got) == _strip(ref)
    assert _strip(list(reversed(again))) == _strip(ref)
    assert sorted(seen) == list(range(6))


@pytest.mark.slow
def test_dead_worker_is_replaced_and_trial_retried(tmp_path):
    jobs = _jobs(6)
    with SerialBackend(EnvRunner(SHORT)) as s:
        ref = s.run(jobs)
    events = []
    with ProcessBackend(
        CrashOnce(str(tmp_path / "crashed"), 2), workers=2, on_event=events.append
    ) as p:
        got = p.run(jobs)
    assert _strip(got) == _strip(ref)
    assert [e["trial"] for e in events] == [2] and events[0]["kind"] == "worker_died"
    assert events[0]["exitcode"] == 3


@pytest.mark.slow
def test_externally_killed_worker_is_replaced():
    jobs = _jobs(8)
    with SerialBackend(EnvRunner(SHORT)) as s:
        ref = s.run(jobs)
    events = []
    with ProcessBackend(EnvRunner(SHORT), workers=2, on_event=events.append) as p:
        p.warmup()
        victim = p.worker_pids()[1]
        killed = []

        def kill_once(job, r):
            if not killed:
                os.kill(victim, 9)
                killed.append(job.index)

        got = p.run(jobs, on_result=kill_once)
        assert victim not in p.worker_pids()
    assert _strip(got) == _strip(ref)
    assert len(events) == 1 and events[0]["kind"] == "worker_died"


def test_env_error_is_raised_not_retried():
    bad = [Job(0, np.full(17, np.nan, dtype=np.float32), 0)]
    with ProcessBackend(EnvRunner(SHORT), workers=1) as p, pytest.raises(TrialError, match="NaN"):
        p.run(bad)
    with SerialBackend(EnvRunner(SHORT)) as s, pytest.raises(TrialError):
        s.run(bad)


@pytest.mark.slow
def test_worker_replacement_is_logged_in_the_run_folder(tmp_path, monkeypatch):
    """A worker killed during a run: replaced, the run's results unchanged, an event logged."""
    import nao_walk_runs.driver as driver

    cfg = prepare_config("random", {"batch_size": 4}, 8, 1, SHORT, backend="process",
                         workers=2, holdout=0)  # fmt: skip
    ref = tmp_path / "ref"
    run_optimization(ref, {**cfg, "backend": "serial", "workers": 1}, progress=False)
    marker = tmp_path / "crashed"
    monkeypatch.setattr(driver, "EnvRunner", lambda kw, env_id: CrashOnce(str(marker), 5))
    out = tmp_path / "run"
    run_optimization(out, cfg, progress=False)
    assert marker.exists()
    assert_same_log(out / "trials.jsonl", ref / "trials.jsonl")
    events = (out / "events.jsonl").read_text()
    assert '"kind": "worker_died"' in events and '"trial": 5' in events


@pytest.mark.slow
def test_ray_actors_give_the_same_trials_and_replace_dead_actors(ray_session, tmp_path):
    import ray.cloudpickle as cp

    cp.register_pickle_by_value(sys.modules[__name__])  # test module not importable by actors
    jobs = _jobs(6)
    with SerialBackend(EnvRunner(SHORT)) as s:
        ref = s.run(jobs)
    with RayBackend(EnvRunner(SHORT), workers=2) as rb:
        assert _strip(rb.run(jobs)) == _strip(ref)
    events = []
    with RayBackend(
        CrashOnce(str(tmp_path / "crashed"), 3), workers=2, on_event=events.append
    ) as rb:
        assert _strip(rb.run(jobs)) == _strip(ref)
    assert [e["trial"] for e in events] == [3]
    assert ray_session.is_initialized()  # the shared session survives the backends


@pytest.mark.slow
def test_same_seed_same_run_whatever_backend(tmp_path, ray_session):
    opts = {"mu": 3, "lam": 4, "init_threshold": None, "init_batch": 5}
    runs = {}
    # (serial = process x 1 = process x 2 at K = 2: tests/test_runs.py)
    for backend, workers in (("serial", 1), ("process", 2), ("ray", 2)):
        cfg = prepare_config("paper-es", opts, 26, 11, SHORT, seeds_per_candidate=2,
                             holdout=3, holdout_every=10, backend=backend,
                             workers=workers)  # fmt: skip
        out = tmp_path / f"{backend}{workers}"
        run_optimization(out, cfg, progress=False)
        runs[out.name] = out
    ref = runs.pop("serial1")
    assert len(read_trials(ref)) == 13 and len(read_holdout(ref)) == 3
    for name, out in runs.items():
        assert_same_log(out / "trials.jsonl", ref / "trials.jsonl")
        assert_same_log(out / "holdout.jsonl", ref / "holdout.jsonl")
        assert read_best(out) == read_best(ref), name
    assert ray_session.is_initialized()


@pytest.mark.slow
def test_comparison_on_ray_equals_serial(tmp_path, ray_session):
    """Whole runs as Ray tasks (the shared session): the same run folders as one by one."""
    common = dict(
        seeds=1,
        budget=8,
        options={"random": {"batch_size": 4}, "cma": {"popsize": 4}},
        env_kwargs=SHORT,
        holdout=2,
        holdout_every=4,
        workers=2,
    )
    folders = {}
    for backend in ("ray", "serial"):
        cfg = prepare_comparison("random,cma", backend=backend, **common)
        folders[backend] = tmp_path / backend
        res = run_comparison(folders[backend], cfg, progress=False)
        assert res["utilization"]["backend"] == backend
        assert res["utilization"]["runs_this_session"] == 2
    assert (folders["ray"] / "report.md").exists()
    for run in ("random@full/seed0", "cma@full/seed0"):
        a, b = folders["ray"] / "runs" / run, folders["serial"] / "runs" / run
        assert_same_log(a / "trials.jsonl", b / "trials.jsonl")
        assert_same_log(a / "holdout.jsonl", b / "holdout.jsonl")
    assert ray_session.is_initialized()  # the comparison did not shut the session down
