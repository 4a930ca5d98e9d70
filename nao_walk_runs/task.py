"""The walking task: everything the run machinery knows about ``NaoWalk-v0``.

The optimizer core (:mod:`optimizers`) knows nothing of the env: it sees a
box of ``dim`` numbers, values to maximize and optional named metrics. This
module is the one place that holds the env's side of the seam:

- env id and keyword arguments (with the env package's named presets,
  :data:`nao_walk_env.presets.PRESETS`, for ``--env-kwargs NAME``), among
  them the physics engine (``engine``: ``pybullet``, the default, or
  ``mujoco``), which a run's config records resolved (:func:`engine_of`);
  the dimension (17), the box (the normalized ``[-1, 1]^17``), the default
  start (``nao_walk_env.DEFAULT_ACTION``) and the mapping to physical
  parameters (``nao_walk_env.decode``);
- the metrics eq. (8) of the paper needs, taken from the env's reward terms:
  ``distance`` (forward distance d_i, m) and ``penalty`` (the weighted
  ``c1 |d_iy| + c2 sum |g_iy| dt`` with the env's own ``c1``/``c2``, so the
  weights have one source);
- reset-seed rules: training episode ``k`` of trial ``i`` of a run with seed
  ``s`` resets with :func:`train_seed` ``(s, i, k)``; held-out episodes use
  :func:`holdout_seed`. Training seeds are even and held-out seeds odd, so
  no held-out seed is ever a training seed, whatever the run seeds. The
  named evaluation sets of :data:`EVAL_SETS` (one ``validation`` set for
  choosing among search runs, three ``claim`` sets for a card's claims) use
  :func:`named_seed`: odd as well, and at or above :data:`NAMED_SEED_BASE`,
  which no :func:`holdout_seed` reaches, so no search's own held-out
  scoring (whatever its ``holdout_seed``) and no training ever sees them;
- how one candidate's K episodes (``seeds_per_candidate``) become one
  :class:`optimizers.TrialResult`: the mean of the rewards and of the metrics.

Per-optimizer defaults that only make sense on this task (``paper-es``'s
initial-population threshold, 0.3 m of forward distance) are given by
:meth:`WalkTask.default_options`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nao_walk_env.presets import PRESETS, preset_keywords
from optimizers.base import TrialResult

from .atomic import RunError

#: The env every worker makes (module-qualified: spawned children do not
#: inherit registrations).
ENV_ID = "nao_walk_env:NaoWalk-v0"

#: Task defaults of optimizer options (the user's ``--options`` win).
OPTION_DEFAULTS: dict[str, dict[str, Any]] = {
    # the paper: random individuals are drawn until mu of them "advance at least
    # a set distance"; 0.3 m is 3 % of what a good gait walks in 10 s
    "paper-es": {"init_threshold": 0.3},
}


def _seed(*key: int) -> int:
    ss = np.random.SeedSequence(int(key[0]), spawn_key=tuple(int(k) for k in key[1:]))
    return int(ss.generate_state(1, dtype=np.uint32)[0] >> 2)  # < 2**30


def train_seed(run_seed: int, trial: int, k: int = 0) -> int:
    """Reset seed of training episode ``k`` of trial ``trial`` of a run (always even).

    :param run_seed: the run's seed.
    :param trial: the trial (candidate) index, 0-based.
    :param k: which of the candidate's ``seeds_per_candidate`` episodes.
    """
    return 2 * _seed(run_seed, 1, trial, k)


def holdout_seed(seed: int, episode: int) -> int:
    """Reset seed of held-out episode ``episode`` (always odd: never a training seed).

    Held-out seeds depend on the evaluation seed only, so every run of a
    comparison, and ``nao-walk evaluate --seed S``, uses the same ones.

    :param seed: the evaluation (held-out) seed.
    :param episode: episode index.
    """
    return 2 * _seed(seed, 2, episode) + 1


#: The named evaluation sets, in their fixed order (the order picks each one's
#: residue, see :func:`named_seed`): ``validation`` chooses among search runs,
#: the ``claim`` sets carry a card's "met" rows. No search uses any of them.
EVAL_SETS = ("validation", "claim1", "claim2", "claim3")
#: The claim sets of :data:`EVAL_SETS`.
CLAIM_SETS = EVAL_SETS[1:]
#: Every :func:`named_seed` is at or above this; every :func:`holdout_seed` below it.
NAMED_SEED_BASE = 2**31


def named_seed(name: str, episode: int) -> int:
    """Reset seed of episode ``episode`` of the named evaluation set ``name``.

    ``NAMED_SEED_BASE + 8 h + 2 i + 1`` with ``i`` the set's index in
    :data:`EVAL_SETS` and ``h < 2**28`` a hash of ``(i, episode)``: odd (never
    a training seed), in ``[2**31, 2**32)`` (never a :func:`holdout_seed`,
    which is below ``2**31``), and ``2 i + 1`` modulo 8 (never another named
    set's), by construction rather than by chance.

    :param name: one of :data:`EVAL_SETS`.
    :param episode: episode index (>= 0).
    :raises ValueError: an unknown set name.
    """
    if name not in EVAL_SETS:
        raise ValueError(f"unknown evaluation set {name!r}; known: {', '.join(EVAL_SETS)}")
    i = EVAL_SETS.index(name)
    return NAMED_SEED_BASE + 8 * (_seed(i, 3, episode) >> 2) + 2 * i + 1


def is_count(value: Any, minimum: int = 1) -> bool:
    """Whether ``value`` is an ``int`` (not a ``bool``) of at least ``minimum``.

    The one check of every count a run is given: budget, K, workers, seeds,
    held-out episodes and period.

    :param value: the value given.
    :param minimum: the smallest value allowed.
    """
    return not isinstance(value, bool) and isinstance(value, int) and value >= minimum


def resolve_env_kwargs(spec: str | Mapping[str, Any] | None) -> dict[str, Any]:
    """Env keyword arguments from a preset name, a mapping, or a mapping with ``preset``.

    :param spec: ``None``, a preset name (:data:`PRESETS`), a JSON object text,
        or a mapping; a ``"preset"`` key names the base the other keys override.
    :raises RunError: unknown preset or not a JSON object.
    """
    if spec is None:
        return {}
    if isinstance(spec, str):
        text = spec.strip()
        if text in PRESETS:
            return preset_keywords(text)
        try:
            spec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise RunError(
                f"env kwargs {text!r} are neither a preset ({', '.join(PRESETS)}) "
                f"nor valid JSON ({exc.msg} at char {exc.pos})"
            ) from exc
    if not isinstance(spec, Mapping):
        raise RunError(f"env kwargs must be a JSON object or a preset name, got {spec!r}")
    out = dict(spec)
    name = out.pop("preset", None)
    if name is not None:
        if name not in PRESETS:
            raise RunError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
        out = {**preset_keywords(name), **out}
    return out


def check_engine_kwarg(env_kwargs: Mapping[str, Any]) -> None:
    """Validate the ``engine`` entry of env kwargs, if there is one.

    :raises RunError: an unknown engine (the message names the known ones).
    """
    if not isinstance(env_kwargs, Mapping) or "engine" not in env_kwargs:
        return
    from nao_walk_env.sim import check_engine

    try:
        check_engine(env_kwargs["engine"])
    except ValueError as exc:
        raise RunError(str(exc)) from exc


def engine_of(cfg: Mapping[str, Any]) -> str:
    """The physics engine of a run config, ``best.json`` or env kwargs mapping.

    The ``engine`` of its ``env_kwargs`` (what the envs are made with), else
    its recorded ``engine``, else the env's default (``pybullet``: every run
    folder older than the ``engine`` keyword ran on it).
    """
    from nao_walk_env.sim import DEFAULT_ENGINE

    kw = cfg.get("env_kwargs")
    if isinstance(kw, Mapping) and kw.get("engine") is not None:
        return str(kw["engine"])
    return str(cfg.get("engine") or DEFAULT_ENGINE)


def run_env_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The env kwargs a run's envs are made with: its ``env_kwargs`` and its engine.

    The recorded engine is passed explicitly, so a resumed run keeps its
    physics even if the env's default engine changes.
    """
    return {**dict(cfg.get("env_kwargs") or {}), "engine": engine_of(cfg)}


def summarize(episodes: Sequence[tuple[float, Mapping[str, Any]]]) -> dict[str, Any]:
    """Success rate, distance, speed and drift over episodes ``(reward, info)``.

    :param episodes: the episodes' rewards and infos.
    """
    dist = np.array([float(i["forward_distance_m"]) for _, i in episodes])
    speed = np.array([float(i["mean_forward_speed_mps"]) for _, i in episodes])
    drift = np.array([abs(float(i["sideways_drift_m"])) for _, i in episodes])
    fell = np.array([bool(i["fell"]) for _, i in episodes])
    reward = np.array([float(r) for r, _ in episodes])
    return {
        "episodes": len(episodes),
        "success_rate": float(np.mean(~fell)),
        "falls": int(fell.sum()),
        "reward_mean": float(reward.mean()),
        "distance_mean_m": float(dist.mean()),
        "distance_std_m": float(dist.std()),
        "distance_median_m": float(np.median(dist)),
        "speed_mean_mps": float(speed.mean()),
        "speed_std_mps": float(speed.std()),
        "abs_drift_mean_m": float(drift.mean()),
    }


#: info entries kept per episode in held-out and evaluation reports.
EPISODE_KEYS = (
    "forward_distance_m",
    "mean_forward_speed_mps",
    "sideways_drift_m",
    "fell",
    "fall_time_s",
)


@dataclass(frozen=True)
class WalkTask:
    """The walking task: env, box, start, metrics, seeds and aggregation.

    :param env_kwargs: keyword arguments of the env (already resolved, see
        :func:`resolve_env_kwargs`).
    :param env_id: the env id.
    :param seeds_per_candidate: K, the reset seeds each candidate is scored on.
    :param start: the search's start point (normalized 17-vector); None: the
        shipped default gait.
    """

    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env_id: str = ENV_ID
    seeds_per_candidate: int = 1
    start: Sequence[float] | None = None

    def __post_init__(self) -> None:
        check_engine_kwarg(self.env_kwargs)
        k = self.seeds_per_candidate
        if not is_count(k):
            raise RunError(f"seeds per candidate must be a positive integer, got {k!r}")
        if self.start is not None:
            x = np.asarray(self.start, dtype=np.float64)
            if x.shape != (self.dim,) or not np.all(np.isfinite(x)) or np.abs(x).max() > 1.0:
                raise RunError(
                    f"start point must be {self.dim} finite numbers in [-1, 1], got {self.start!r}"
                )

    # -- the box -----------------------------------------------------------------
    @property
    def dim(self) -> int:
        """17: the paper's individual."""
        from nao_walk_env.params import N_PARAMS

        return N_PARAMS

    @property
    def bounds(self) -> tuple[float, float]:
        """The normalized box; :meth:`physical` maps it to the physical bounds."""
        return (-1.0, 1.0)

    @property
    def x0(self) -> np.ndarray:
        """The start: ``start``, else the shipped default gait (normalized)."""
        if self.start is not None:
            return np.array(self.start, dtype=np.float64)
        from nao_walk_env.gaits import env_version, resolve_gait

        # the default gait shipped for the task's env version (v0: default-v0)
        return resolve_gait("default", env_version(self.env_id))

    def action(self, x: Sequence[float]) -> np.ndarray:
        """The env action of a candidate (float32, as the env's action space)."""
        return np.asarray(x, dtype=np.float32)

    def physical(self, x: Sequence[float]) -> dict[str, float]:
        """Physical parameter values (name -> value) of a candidate."""
        from nao_walk_env import env_robot
        from nao_walk_env.params import as_dict, decode

        return as_dict(decode(self.action(x), *env_robot(self.env_id).param_bounds))

    def param_names(self) -> list[str]:
        """Names of the 17 parameters in order."""
        from nao_walk_env.params import PARAM_NAMES

        return list(PARAM_NAMES)

    def default_options(self, optimizer: str) -> dict[str, Any]:
        """Task-specific defaults of an optimizer's options (see :data:`OPTION_DEFAULTS`)."""
        return dict(OPTION_DEFAULTS.get(optimizer, {}))

    # -- seeds ---------------------------------------------------------------------
    def train_seeds(self, run_seed: int, trial: int) -> list[int]:
        """The K reset seeds of trial ``trial`` of a run."""
        return [train_seed(run_seed, trial, k) for k in range(self.seeds_per_candidate)]

    # -- results --------------------------------------------------------------------
    @staticmethod
    def metrics(reward: float, info: Mapping[str, Any]) -> dict[str, float]:
        """Eq. (8)'s figures of one episode from the env's signed reward terms."""
        del reward
        return {
            "distance": float(info["forward_distance_m"]),
            "penalty": -(float(info["reward_drift"]) + float(info["reward_gyro"])),
        }

    def result(self, episodes: Sequence[tuple[float, Mapping[str, Any]]]) -> TrialResult:
        """One candidate's result from its K episodes: loss -(mean reward), mean metrics.

        ``info`` holds the means of the episode figures and the fall count, for reports.
        """
        if not episodes:
            raise ValueError("a candidate needs at least one episode")
        ms = [self.metrics(r, i) for r, i in episodes]
        value = float(np.mean([float(r) for r, _ in episodes]))
        metrics = {k: float(np.mean([m[k] for m in ms])) for k in ms[0]}
        s = summarize(episodes)
        info = {
            "episodes": s["episodes"],
            "falls": s["falls"],
            "fell": s["falls"] > 0,
            "forward_distance_m": s["distance_mean_m"],
            "mean_forward_speed_mps": s["speed_mean_mps"],
            "abs_drift_mean_m": s["abs_drift_mean_m"],
        }
        if not all(math.isfinite(v) for v in (value, *metrics.values())):
            info["non_finite"] = True
        return TrialResult.from_reward(value, metrics=metrics, info=info)  # loss = -reward

    @property
    def engine(self) -> str:
        """The physics engine: ``env_kwargs["engine"]``, else the env's default."""
        return engine_of({"env_kwargs": self.env_kwargs})

    def config(self) -> dict[str, Any]:
        """The task's part of a run's ``config.json`` (``engine`` resolved, for readers)."""
        return {
            "env_id": self.env_id,
            "env_kwargs": dict(self.env_kwargs),
            "engine": self.engine,
            "seeds_per_candidate": self.seeds_per_candidate,
            "dim": self.dim,
            "bounds": list(self.bounds),
            "x0": [float(v) for v in self.x0],
            "param_names": self.param_names(),
        }

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> WalkTask:
        """The task of a run folder's config."""
        return cls(
            env_kwargs=dict(cfg.get("env_kwargs") or {}),
            env_id=str(cfg.get("env_id", ENV_ID)),
            seeds_per_candidate=int(cfg.get("seeds_per_candidate", 1)),
            start=cfg.get("x0"),
        )
