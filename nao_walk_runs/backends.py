"""Evaluation backends: run batches of trials serially, in a process pool or on Ray.

A *job* is one episode: a unique index, the action and the reset seed. The
reset seed is chosen by the task (:mod:`nao_walk_runs.task`) from the run
seed, the trial index and the episode's place among the candidate's seeds,
never by a worker, so the same seed gives the same episodes whatever the
backend and the number of workers (given an env whose
``reset(seed)`` + ``step(action)`` is deterministic, as NaoWalk-v0 is).

- ``serial``: one env in this process.
- ``process`` (default): persistent worker processes started with the
  ``spawn`` method, each building and keeping one env (one PyBullet ``DIRECT``
  client) on its first job. A worker that dies (killed, crashed) is replaced
  and its trial retried, up to ``max_retries`` times per trial; each
  replacement is reported through ``on_event`` and :mod:`logging`.
- ``ray`` (extra ``[ray]``): one Ray actor per worker, each holding an env;
  ``address`` joins an existing cluster, otherwise a local Ray is started
  (or the already initialized session is used). Dead actors are replaced the
  same way.

An exception raised by the env inside a trial is not a dead worker: it is
deterministic, so it is raised here as :class:`TrialError`, not retried.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Episode:
    """What one episode (one trial of the env) returned: its reward and info (JSON types)."""

    reward: float
    info: dict[str, Any]


#: The env id every worker makes (spawned children do not inherit registrations).
ENV_ID = "nao_walk_env:NaoWalk-v0"
#: Backend names accepted by :func:`make_backend`.
BACKENDS = ("serial", "process", "ray")

OnResult = Callable[["Job", Episode], None]
OnEvent = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class Job:
    """One trial to run: global index, normalized float32 action, reset seed."""

    index: int
    action: np.ndarray
    reset_seed: int


class TrialError(RuntimeError):
    """A trial raised inside the env (deterministic: not retried)."""


class WorkerLost(RuntimeError):
    """A trial's worker died more than ``max_retries`` times."""


class EnvRunner:
    """Runs one trial in a lazily made env; picklable (the env is not pickled).

    :param env_kwargs: keyword arguments of ``gymnasium.make``.
    :param env_id: the env id (module-qualified so spawned workers find it).
    """

    def __init__(self, env_kwargs: dict[str, Any] | None = None, env_id: str = ENV_ID) -> None:
        self.env_kwargs = dict(env_kwargs or {})
        self.env_id = env_id
        self._env: Any = None

    def __getstate__(self) -> dict[str, Any]:
        return {"env_kwargs": self.env_kwargs, "env_id": self.env_id, "_env": None}

    def warmup(self) -> None:
        """Make the env now (so the first trial is not charged for it)."""
        if self._env is None:
            import gymnasium as gym

            self._env = gym.make(self.env_id, **self.env_kwargs)

    def __call__(self, job: Job) -> dict[str, Any]:
        """Run one trial: ``reset(seed)`` then one ``step(action)``.

        :param job: the trial.
        :return: ``{"reward": float, "info": dict}``.
        """
        self.warmup()
        self._env.reset(seed=int(job.reset_seed))
        _, reward, _, _, info = self._env.step(np.asarray(job.action, dtype=np.float32))
        return {"reward": float(reward), "info": dict(info)}

    def close(self) -> None:
        """Close the env if one was made."""
        if self._env is not None:
            self._env.close()
            self._env = None


class Backend:
    """Common interface: ``run(jobs, on_result) -> results`` in job order; ``close()``."""

    name = "base"

    def __init__(
        self,
        runner: Callable[[Job], dict[str, Any]],
        workers: int = 1,
        on_event: OnEvent | None = None,
        max_retries: int = 3,
    ) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.runner = runner
        self.workers = workers
        self.on_event = on_event
        self.max_retries = max_retries
        self.events: list[dict[str, Any]] = []

    def _event(self, **event: Any) -> None:
        self.events.append(event)
        log.warning("%s", event.get("message", event))
        if self.on_event is not None:
            self.on_event(event)

    def warmup(self) -> None:
        """Start the workers and make their envs."""

    def run(self, jobs: Sequence[Job], on_result: OnResult | None = None) -> list[Episode]:
        """Run ``jobs``; call ``on_result`` as each completes; return results in job order.

        :param jobs: the trials.
        :param on_result: called once per trial as it completes (any order).
        """
        raise NotImplementedError

    def close(self) -> None:
        """Stop the workers."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialBackend(Backend):
    """Every trial in this process, one env."""

    name = "serial"

    def warmup(self) -> None:
        getattr(self.runner, "warmup", lambda: None)()

    def run(self, jobs: Sequence[Job], on_result: OnResult | None = None) -> list[Episode]:
        out = []
        for job in jobs:
            try:
                res = self.runner(job)
            except Exception as exc:
                raise TrialError(f"trial {job.index} failed: {exc}") from exc
            r = Episode(float(res["reward"]), dict(res["info"]))
            if on_result is not None:
                on_result(job, r)
            out.append(r)
        return out

    def close(self) -> None:
        getattr(self.runner, "close", lambda: None)()


def _worker_main(conn: Any, runner: Callable[[Job], dict[str, Any]]) -> None:
    """Loop of a process worker: receive a job, run it, send the result."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                break  # parent gone (even after SIGKILL): exit
            if msg[0] == "stop":
                break
            if msg[0] == "warmup":
                getattr(runner, "warmup", lambda: None)()
                conn.send(("ready", -1, os.getpid()))
                continue
            job = msg[1]
            try:
                conn.send(("ok", job.index, runner(job)))
            except Exception:
                conn.send(("error", job.index, traceback.format_exc()))
    finally:
        getattr(runner, "close", lambda: None)()


@dataclass
class _Proc:
    process: Any
    conn: Any


class ProcessBackend(Backend):
    """Persistent spawn workers, one env each; dead workers replaced, trials retried."""

    name = "process"

    def __init__(
        self,
        runner: Callable[[Job], dict[str, Any]],
        workers: int = 2,
        on_event: OnEvent | None = None,
        max_retries: int = 3,
    ) -> None:
        super().__init__(runner, workers, on_event, max_retries)
        self._ctx = mp.get_context("spawn")
        self._procs: list[_Proc | None] = [None] * workers

    def _spawn(self) -> _Proc:
        parent, child = self._ctx.Pipe()
        p = self._ctx.Process(target=_worker_main, args=(child, self.runner), daemon=True)
        p.start()
        child.close()
        return _Proc(p, parent)

    def _proc(self, slot: int) -> _Proc:
        pr = self._procs[slot]
        if pr is None:
            pr = self._procs[slot] = self._spawn()
        return pr

    def worker_pids(self) -> list[int | None]:
        """PIDs of the live workers (None for slots not started yet)."""
        return [None if p is None else p.process.pid for p in self._procs]

    def warmup(self) -> None:
        procs = [self._proc(i) for i in range(self.workers)]
        for pr in procs:
            pr.conn.send(("warmup",))
        for pr in procs:
            pr.conn.recv()

    def _replace(self, slot: int, job: Job, attempts: dict[int, int], why: str) -> None:
        pr = self._procs[slot]
        code = None
        if pr is not None:
            pr.process.join(timeout=1.0)
            code = pr.process.exitcode
            pr.conn.close()
        self._procs[slot] = None
        attempts[job.index] = attempts.get(job.index, 0) + 1
        self._event(
            kind="worker_died",
            trial=job.index,
            attempt=attempts[job.index],
            exitcode=code,
            message=f"worker {slot} died ({why}, exit code {code}) during trial {job.index}; "
            f"replaced, retrying the trial (retry {attempts[job.index]})",
        )
        if attempts[job.index] > self.max_retries:
            raise WorkerLost(f"trial {job.index}: worker died {attempts[job.index]} times")

    def run(self, jobs: Sequence[Job], on_result: OnResult | None = None) -> list[Episode]:
        queue = deque(jobs)
        results: dict[int, Episode] = {}
        busy: dict[int, Job] = {}
        attempts: dict[int, int] = {}
        while queue or busy:
            for slot in range(self.workers):
                if slot in busy or not queue:
                    continue
                job = queue.popleft()
                pr = self._proc(slot)
                busy[slot] = job
                try:
                    pr.conn.send(("run", job))
                except (BrokenPipeError, OSError):
                    busy.pop(slot)
                    self._replace(slot, job, attempts, "pipe closed")
                    queue.appendleft(job)
            conns = {self._procs[s].conn: s for s in busy}  # type: ignore[union-attr]
            sentinels = {self._procs[s].process.sentinel: s for s in busy}  # type: ignore[union-attr]
            ready = wait(list(conns) + list(sentinels))
            handled: set[int] = set()
            for obj in ready:
                slot = conns.get(obj, sentinels.get(obj))  # type: ignore[arg-type]
                if slot is None or slot in handled:
                    continue
                handled.add(slot)
                pr = self._procs[slot]
                job = busy[slot]
                msg = None
                try:
                    if pr.conn.poll():  # type: ignore[union-attr]
                        msg = pr.conn.recv()  # type: ignore[union-attr]
                except (EOFError, OSError):
                    msg = None
                if msg is None:
                    busy.pop(slot)
                    self._replace(slot, job, attempts, "no result")
                    queue.appendleft(job)
                    continue
                busy.pop(slot)
                kind, index, payload = msg
                if kind == "error":
                    raise TrialError(f"trial {index} failed in a worker:\n{payload}")
                r = Episode(float(payload["reward"]), dict(payload["info"]))
                results[index] = r
                if on_result is not None:
                    on_result(job, r)
        return [results[j.index] for j in jobs]

    def close(self) -> None:
        for pr in self._procs:
            if pr is None:
                continue
            try:
                pr.conn.send(("stop",))
            except (BrokenPipeError, OSError):
                pass
        for pr in self._procs:
            if pr is None:
                continue
            pr.process.join(timeout=5.0)
            if pr.process.is_alive():
                pr.process.kill()
                pr.process.join()
            pr.conn.close()
        self._procs = [None] * self.workers


def import_ray() -> Any:
    """Import Ray, or fail with the install hint.

    :raises ImportError: when Ray is not installed.
    """
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the venv
        raise ImportError("the ray backend needs Ray: pip install 'nao-walk[ray]'") from exc
    return ray


class _RayWorker:
    """Body of a Ray actor: holds one runner (and so one env)."""

    def __init__(self, runner: Callable[[Job], dict[str, Any]]) -> None:
        self.runner = runner

    def warmup(self) -> None:
        getattr(self.runner, "warmup", lambda: None)()

    def run(self, job: Job) -> dict[str, Any]:
        return self.runner(job)


class RayBackend(Backend):
    """One Ray actor per worker; joins ``address`` or starts/uses a local Ray."""

    name = "ray"

    def __init__(
        self,
        runner: Callable[[Job], dict[str, Any]],
        workers: int = 2,
        on_event: OnEvent | None = None,
        max_retries: int = 3,
        address: str | None = None,
    ) -> None:
        super().__init__(runner, workers, on_event, max_retries)
        ray = self._ray = import_ray()
        self._owns = False
        if not ray.is_initialized():
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:
                # "local": a new local instance, even if another cluster was started here
                ray.init(
                    address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False
                )
            self._owns = True
        self._cls = ray.remote(num_cpus=1, max_restarts=0)(_RayWorker)
        self._actors: list[Any] = [None] * workers

    def _actor(self, slot: int) -> Any:
        if self._actors[slot] is None:
            self._actors[slot] = self._cls.remote(self.runner)
        return self._actors[slot]

    def warmup(self) -> None:
        self._ray.get([self._actor(i).warmup.remote() for i in range(self.workers)])

    def run(self, jobs: Sequence[Job], on_result: OnResult | None = None) -> list[Episode]:
        ray = self._ray
        from ray.exceptions import RayActorError, RayTaskError

        queue = deque(jobs)
        results: dict[int, Episode] = {}
        busy: dict[Any, tuple[int, Job]] = {}
        attempts: dict[int, int] = {}
        free = list(range(self.workers))
        while queue or busy:
            while free and queue:
                slot = free.pop(0)
                job = queue.popleft()
                busy[self._actor(slot).run.remote(job)] = (slot, job)
            done, _ = ray.wait(list(busy), num_returns=1)
            ref = done[0]
            slot, job = busy.pop(ref)
            try:
                payload = ray.get(ref)
            except RayTaskError as exc:
                raise TrialError(f"trial {job.index} failed in a Ray actor: {exc}") from exc
            except RayActorError as exc:
                self._actors[slot] = None
                attempts[job.index] = attempts.get(job.index, 0) + 1
                self._event(
                    kind="worker_died",
                    trial=job.index,
                    attempt=attempts[job.index],
                    message=f"Ray actor {slot} died during trial {job.index}; replaced, "
                    f"retrying the trial (retry {attempts[job.index]})",
                )
                if attempts[job.index] > self.max_retries:
                    raise WorkerLost(f"trial {job.index}: actor died too often") from exc
                queue.appendleft(job)
                free.append(slot)
                continue
            free.append(slot)
            r = Episode(float(payload["reward"]), dict(payload["info"]))
            results[job.index] = r
            if on_result is not None:
                on_result(job, r)
        return [results[j.index] for j in jobs]

    def close(self) -> None:
        for a in self._actors:
            if a is not None:
                self._ray.kill(a)
        self._actors = [None] * self.workers
        if self._owns:
            self._ray.shutdown()


def make_backend(
    name: str,
    runner: Callable[[Job], dict[str, Any]],
    workers: int = 2,
    on_event: OnEvent | None = None,
    ray_address: str | None = None,
) -> Backend:
    """Build backend ``name`` (one of :data:`BACKENDS`).

    :param name: ``serial``, ``process`` or ``ray``.
    :param runner: picklable callable running one :class:`Job`.
    :param workers: worker processes or actors (ignored by ``serial``).
    :param on_event: called with a dict for each worker replacement.
    :param ray_address: Ray cluster address (``ray`` only).
    :raises ValueError: unknown backend name.
    """
    if name == "serial":
        return SerialBackend(runner, 1, on_event)
    if name == "process":
        return ProcessBackend(runner, workers, on_event)
    if name == "ray":
        return RayBackend(runner, workers, on_event, address=ray_address)
    raise ValueError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")
