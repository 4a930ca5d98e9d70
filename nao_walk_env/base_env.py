"""What ``NaoWalk-v0`` and ``NaoWalkResidual-v0`` share: keywords, the simulation,
the per-reset draws (physics randomization, reset noise, pushes, the floor),
the trial loop and rendering.

The keywords are declared in :mod:`nao_walk_env.config` (type, default, unit,
meaning, check); the envs' signatures and their docstrings' Arguments tables
are generated from those declarations, and the keywords are checked here,
once, for every env.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import sys
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from nao_walk_env.config import (
    RENDER_MODES,
    ControllerConfig,
    Spec,
    controller_keys,
    env_specs,
    resolve_keywords,
    signature,
)
from nao_walk_env.controller import CPGController
from nao_walk_env.robots import NAO, Robot
from nao_walk_env.sim import make_sim
from nao_walk_env.sim.base import MODEL_STEMS
from nao_walk_env.trial import Trial


def validate_action(action: Any, names: tuple[str, ...], what: str = "parameter(s)") -> np.ndarray:
    """``action`` as a float64 vector of ``len(names)``; ``ValueError`` naming bad entries."""
    n = len(names)
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"action must be a numeric array of shape ({n},)") from e
    if a.shape != (n,):
        raise ValueError(f"action must have shape ({n},), got {a.shape}")
    with np.errstate(over="ignore"):  # huge finite values may overflow the sum
        total = a.sum()
    if not math.isfinite(total):  # one reduction on the fast path
        bad = [names[i] for i in np.flatnonzero(~np.isfinite(a))]
        if bad:  # none: the sum of huge finite values overflowed
            raise ValueError(f"action is not finite (NaN or inf) for {what} {bad}")
    return a


_LIST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def validate_action_list(
    action: Any, names: tuple[str, ...], what: str = "parameter(s)"
) -> list[float]:
    """:func:`validate_action` as a list of floats, cheap for a well-formed action.

    A float32 or float64 ndarray of the right shape with a finite sum is
    converted by one ``tolist`` (exact: every float32 is a float), without
    numpy's conversion and reductions (the residual env checks an action every
    control cycle); anything else goes through :func:`validate_action` and its
    errors.
    """
    if (
        type(action) is np.ndarray
        and action.shape == (len(names),)
        and action.dtype in _LIST_DTYPES
    ):
        a = action.tolist()
        if math.isfinite(sum(a)):
            return a
    return validate_action(action, names, what).tolist()


def _overridden(
    specs: tuple[Spec, ...], overrides: Mapping[str, Mapping[str, Any] | None]
) -> tuple[Spec, ...]:
    """``specs`` with an env's :attr:`NaoWalkBase.spec_overrides` applied."""
    unknown = set(overrides) - {s.name for s in specs}
    if unknown:
        raise TypeError(f"spec_overrides of unknown keywords {sorted(unknown)}")
    out = []
    for spec in specs:
        if spec.name not in overrides:
            out.append(spec)
        elif overrides[spec.name] is not None:
            out.append(dataclasses.replace(spec, **overrides[spec.name]))
    return tuple(out)


class NaoWalkBase(gym.Env):
    """Base of the Nao walking envs; subclasses define the spaces, ``reset`` and ``step``.

    The keywords are :attr:`keyword_specs` (:mod:`nao_walk_env.config`): checked
    and normalized once, kept as :attr:`keywords`, the controller's as
    :attr:`controller_config`, the others also as attributes of the same name.

    :param preset: None or a name of :data:`nao_walk_env.presets.PRESETS`,
        whose keywords the given ones override.
    :param kwargs: the keywords of :attr:`keyword_specs` (the module
        docstrings' Arguments tables).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 25}
    #: Whether the robot's own bodies collide (v0: yes, but ancestor pairs;
    #: v1: no, as in SimSpark, ``docs/reference/self_collision.md``).
    self_collision = True
    #: The env's version: a gait name means the gait shipped for it
    #: (:func:`nao_walk_env.gaits.gait_name`; v0: the ``-v0`` gaits).
    version = 0
    #: The configuration the controller keywords build (a subclass adds keywords).
    controller_config_class: ClassVar[type[ControllerConfig]] = ControllerConfig
    #: The robot walked (:mod:`nao_walk_env.robots`).
    robot: ClassVar[Robot] = NAO
    #: The env's own keywords before :func:`~nao_walk_env.config.env_specs`.
    own_specs: ClassVar[tuple[Spec, ...]] = ()
    #: Keywords whose declaration this env changes: name -> the :class:`Spec` fields
    #: replaced (a robot's defaults), or None: the env has no such keyword.
    spec_overrides: ClassVar[Mapping[str, Mapping[str, Any] | None]] = MappingProxyType({})
    #: The engine settings this env version fixes under ``engine_settings`` (which
    #: overrides them): e.g. ``T1Walk-v1``'s ``command_delay`` 1, the league's loop.
    engine_defaults: ClassVar[Mapping[str, Any]] = MappingProxyType({})
    #: Every keyword of the env (without ``preset``), in the Arguments table's order.
    keyword_specs: ClassVar[tuple[Spec, ...]] = env_specs(controller_config_class)
    __signature__: ClassVar[inspect.Signature] = signature(keyword_specs)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        specs = cls.own_specs + env_specs(cls.controller_config_class)
        cls.keyword_specs = _overridden(specs, cls.spec_overrides)
        cls.__signature__ = signature(cls.keyword_specs)

    def __init__(self, preset: str | None = None, **kwargs: Any) -> None:
        self.sim = None  # close() works from here on
        kw = resolve_keywords(self.keyword_specs, preset, kwargs, type(self).__name__)
        #: the preset the keywords started from (None: the defaults)
        self.preset = preset
        #: every keyword, resolved (given, else the preset's, else the default) and checked
        self.keywords: Mapping[str, Any] = MappingProxyType(kw)
        keys = controller_keys(self.controller_config_class)
        #: the controller's keywords, as :class:`~nao_walk_env.controller.CPGController` takes them
        self.controller_config = self.controller_config_class.from_keywords(
            {k: kw[k] for k in keys}
        )
        for name, value in kw.items():
            if name not in keys:
                setattr(self, name, value)
        if (
            self.render_mode == "human"
            and sys.platform.startswith("linux")
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        ):
            # PyBullet's GUI would kill the whole process without a display
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set)")
        self.n_cycles = max(1, int(round(self.trial_seconds / self.control_dt)))
        self._configure()
        self.sim = make_sim(
            self.engine,
            robot=self.robot,
            time_step=self.control_dt / self.physics_substeps,
            substeps=self.physics_substeps,
            solver_iterations=self.solver_iterations,
            torque_limit=self.torque_limit,
            friction=self.friction,
            terrain=self.terrain,
            terrain_amplitude=self.terrain_amplitude,
            terrain_seed=self.terrain_seed,
            flat_resets=self.rough_fraction < 1.0,
            self_collision=self.self_collision,
            gui=self.render_mode == "human",
            # the Nao's model file by its foot era; another robot's model is its own
            model=MODEL_STEMS[self.foot] if "foot" in kw else self.robot.model,
            settings=self._engine_settings(),
        )
        self.trial = Trial(
            self.sim,
            self.control_dt,
            self.n_cycles,
            self.fall_height,
            self.fall_tilt,
            self.c1,
            self.c2,
            self.fall_penalty,
        )
        self._frame_every = max(
            1, int(round(1.0 / (self.metadata["render_fps"] * self.control_dt)))
        )
        self._pushes: list[tuple[int, tuple[float, float, float]]] = []
        self._frames: list[np.ndarray] = []
        self._physics: dict[str, Any] = {}
        self._build_spaces()

    def _engine_settings(self) -> dict[str, Any] | None:
        """The binding's settings: :attr:`engine_defaults`, then ``engine_settings`` over them."""
        if not self.engine_defaults:
            return self.engine_settings
        return {**self.engine_defaults, **(self.engine_settings or {})}

    def _configure(self) -> None:
        """Set up the env's own keywords (:attr:`own_specs`) before the simulation (subclasses)."""

    def _build_spaces(self) -> None:
        """Set ``action_space`` and ``observation_space`` (subclasses)."""
        raise NotImplementedError

    # -- per reset ---------------------------------------------------------------------

    def _reset_sim(self, seed: int | None) -> dict[str, Any]:
        """Seed, draw this reset's physics, noise, pushes and floor; restore the start state.

        :return: the ``physics`` drawn (also kept for ``info``).
        """
        super().reset(seed=seed)
        rng = self.np_random
        sim = self.sim
        friction, torque, mass = self.friction, self.torque_limit, None
        if self.randomize_friction is not None:
            friction = float(rng.uniform(*self.randomize_friction))
        if self.randomize_torque is not None:
            torque = float(rng.uniform(*self.randomize_torque))
        if self.randomize_mass is not None:
            mass = rng.uniform(*self.randomize_mass, size=len(sim.nominal_mass))
        # set absolutely every reset, so one trial's draw never leaks into the next
        sim.set_friction(friction)
        sim.set_torque_limit(torque)
        sim.set_mass_scale(mass)
        physics: dict[str, Any] = {"friction": friction, "torque_limit": torque}
        if mass is not None:
            physics["mass_scale_min"] = float(mass.min())
            physics["mass_scale_max"] = float(mass.max())
        sim.restore()
        q, _ = sim.joint_states()
        if self.reset_noise > 0:
            q = q + rng.uniform(-self.reset_noise, self.reset_noise, size=q.shape)
        sim.set_joint_angles(q)
        self._pushes = []
        if self.push_count and self.push_impulse > 0:
            cycles = rng.integers(int(1.0 / self.control_dt), self.n_cycles, size=self.push_count)
            angles = rng.uniform(0.0, 2.0 * math.pi, size=self.push_count)
            # an impulse J over one physics step: F = J / time_step
            f = self.push_impulse / sim.time_step
            self._pushes = sorted(
                (int(c), (f * math.cos(a), f * math.sin(a), 0.0))
                for c, a in zip(cycles, angles, strict=True)
            )
        if self.terrain == "rough":
            if sim.n_floors:
                # drawn last, so the other draws match a fixed floor's
                floor = int(rng.integers(sim.n_floors))
                physics["terrain_seed"] = None
                # a mixed env's rough resets walk the floors of the all-rough env's seeds
                rough = self.rough_fraction >= 1.0 or bool(rng.uniform() < self.rough_fraction)
                if rough:
                    dx, dy = sim.set_floor(floor)
                    physics["terrain_floor"] = floor
                    physics["terrain_offset_m"] = (float(dx), float(dy))
                else:
                    sim.set_flat_floor()
                    physics["terrain_floor"] = None
                if self.rough_fraction < 1.0:
                    physics["terrain_rough"] = rough
            else:
                physics["terrain_seed"] = self.terrain_seed
        self._physics = physics
        self._frames = []
        return dict(physics)

    def _start_trial(self, params: np.ndarray) -> None:
        """A fresh controller of the physical gait ``params`` and a new trial."""
        sim = self.sim
        ctrl = CPGController(
            params,
            self.control_dt,
            sim.joint_low,
            sim.joint_high,
            self.controller_config,
            robot=self.robot,
        )
        self.trial.reset(ctrl, self._pushes)

    def _after_cycle(self) -> None:
        """Rendering after a cycle: a frame every 1/render_fps s (not at a fall); GUI pacing."""
        trial = self.trial
        if (
            self.render_mode == "rgb_array_list"
            and not trial.fell
            and trial.cycles % self._frame_every == 0
        ):
            self._frames.append(self._frame())
        elif self.render_mode == "human":
            import time

            self.sim.sync_view()
            time.sleep(self.control_dt)

    # -- rendering ---------------------------------------------------------------------

    def _frame(self) -> np.ndarray:
        return self.sim.frame(self.render_width, self.render_height)

    def render(self) -> np.ndarray | list[np.ndarray] | None:
        if self.render_mode == "rgb_array":
            return self._frame()
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        return None

    def close(self) -> None:
        if getattr(self, "sim", None) is not None:
            self.sim.close()
            self.sim = None
