"""Backends on the real env with short trials: equivalence, seeds, dead workers."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHORT, read_best, read_trials

import nao_walk_env
from nao_walk_runs.backends import (
    EnvRunner,
    Job,
    ProcessBackend,
    RayBackend,
    SerialBackend,
    TrialError,
    make_backend,
    trial_seed,
)
from nao_walk_runs.driver import build_config, run_optimization


def _jobs(n: int = 6, seed: int = 0) -> list[Job]:
    rng = np.random.default_rng(42)
    xs = [np.asarray(nao_walk_env.DEFAULT_ACTION, dtype=np.float32)]
    xs += [rng.uniform(-1, 1, 17).astype(np.float32) for _ in range(n - 1)]
    return [Job(i, x, trial_seed(seed, i)) for i, x in enumerate(xs)]


def _strip(results):
    return [(r.reward, {k: v for k, v in r.info.items() if k != "wall_time_s"}) for r in results]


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


def test_trial_seed_depends_on_run_seed_and_index_only():
    assert trial_seed(0, 5) == trial_seed(0, 5)
    assert len({trial_seed(0, i) for i in range(1000)}) == 1000
    assert trial_seed(0, 5) != trial_seed(1, 5)
    assert 0 <= trial_seed(2**40, 10**9) < 2**31


def test_unknown_backend():
    with pytest.raises(ValueError, match="unknown backend 'gpu'; known: serial, process, ray"):
        make_backend("gpu", EnvRunner(SHORT))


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
    opts = {"mu": 3, "lam": 4, "init_distance": -1.0, "init_batch": 5}
    runs = {}
    for backend, workers in (("serial", 1), ("process", 2), ("process", 1), ("ray", 2)):
        cfg = build_config("paper-es", opts, 17, 11, SHORT, backend=backend, workers=workers)
        out = tmp_path / f"{backend}{workers}"
        run_optimization(out, cfg, progress=False)
        runs[out.name] = (read_trials(out), read_best(out))
    ref_trials, ref_best = runs.pop("serial1")
    assert len(ref_trials) == 17
    for name, (trials, best) in runs.items():
        assert trials == ref_trials, name
        assert best == ref_best, name
