"""What ``NaoWalk-v0`` and ``NaoWalkResidual-v0`` share: keyword validation, the
simulation, the per-reset draws (physics randomization, reset noise, pushes,
the floor), the trial loop and rendering.

The keywords and their units are documented in the envs' module docstrings
(one Arguments table each); they are validated here, once, for both.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import gymnasium as gym
import numpy as np

from nao_walk_env.controller import CPGController
from nao_walk_env.sim import DEFAULT_ENGINE, check_engine, make_sim
from nao_walk_env.sim.base import DEFAULT_TORQUE_LIMIT
from nao_walk_env.stance_profile import STANCE_PROFILES
from nao_walk_env.stride_reflex import check_landing_window
from nao_walk_env.trial import Trial


def _check_range(name: str, value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be None or (low, high), got {value!r}") from e
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f"{name} must be (low, high) with 0 < low <= high, got {value!r}")
    return lo, hi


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


class NaoWalkBase(gym.Env):
    """Base of the Nao walking envs; subclasses define the spaces, ``reset`` and ``step``."""

    metadata = {"render_modes": ["human", "rgb_array", "rgb_array_list"], "render_fps": 25}
    #: Whether the robot's own bodies collide (v0: yes, but ancestor pairs;
    #: v1: no, as in SimSpark, ``docs/reference/self_collision.md``).
    self_collision = True

    def __init__(
        self,
        engine: str = DEFAULT_ENGINE,
        trial_seconds: float = 10.0,
        control_dt: float = 0.02,
        physics_substeps: int = 4,
        solver_iterations: int = 50,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        friction: float = 1.0,
        stride_update: bool = True,
        touch_feedback: bool = True,
        stance_profile: str = "cosine",
        heading_gain: float = 0.0,
        ankle_gain: float = 0.0,
        reflex_threshold: float = 0.0,
        reflex_stride: float = 0.03,
        reflex_tau: float = 0.6,
        reflex_landing_window: tuple[float, float] | None = None,
        reflex_landing_after: float = 1.0,
        reset_noise: float = 0.01,
        terrain: str = "flat",
        terrain_amplitude: float = 0.02,
        terrain_seed: int | None = None,
        rough_fraction: float = 1.0,
        push_impulse: float = 0.0,
        push_count: int = 0,
        randomize_friction: tuple[float, float] | None = None,
        randomize_torque: tuple[float, float] | None = None,
        randomize_mass: tuple[float, float] | None = None,
        c1: float = 1.0,
        c2: float = 0.1,
        fall_penalty: float = 0.0,
        fall_height: float = 0.20,
        fall_tilt: float = 0.8,
        info_wall_time: bool = False,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
    ) -> None:
        self.engine = check_engine(engine)
        positive = {
            "trial_seconds": trial_seconds,
            "control_dt": control_dt,
            "torque_limit": torque_limit,
            "friction": friction,
            "render_width": render_width,
            "render_height": render_height,
            "reflex_tau": reflex_tau,
        }
        for name, v in positive.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        nonneg = {
            "reset_noise": reset_noise,
            "terrain_amplitude": terrain_amplitude,
            "push_impulse": push_impulse,
            "push_count": push_count,
            "c1": c1,
            "c2": c2,
            "fall_penalty": fall_penalty,
            "fall_height": fall_height,
            "fall_tilt": fall_tilt,
            "heading_gain": heading_gain,
            "ankle_gain": ankle_gain,
            "reflex_threshold": reflex_threshold,
            "reflex_stride": reflex_stride,
            "reflex_landing_after": reflex_landing_after,
        }
        for name, v in nonneg.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {v!r}")
        if not (isinstance(physics_substeps, int) and physics_substeps >= 1):
            raise ValueError(f"physics_substeps must be an int >= 1, got {physics_substeps!r}")
        if not (isinstance(solver_iterations, int) and solver_iterations >= 1):
            raise ValueError(f"solver_iterations must be an int >= 1, got {solver_iterations!r}")
        if stance_profile not in STANCE_PROFILES:
            raise ValueError(
                f"unknown stance_profile {stance_profile!r}: expected one of {STANCE_PROFILES}"
            )
        if terrain not in ("flat", "rough"):
            raise ValueError(f"unknown terrain {terrain!r}: expected 'flat' or 'rough'")
        if terrain_seed is not None and (
            isinstance(terrain_seed, bool) or not isinstance(terrain_seed, (int, np.integer))
        ):
            raise ValueError(f"terrain_seed must be None or an int, got {terrain_seed!r}")
        if not (
            isinstance(rough_fraction, (int, float))
            and not isinstance(rough_fraction, bool)
            and 0.0 <= rough_fraction <= 1.0
        ):
            raise ValueError(f"rough_fraction must be a number in [0, 1], got {rough_fraction!r}")
        if rough_fraction < 1.0 and (terrain != "rough" or terrain_seed is not None):
            raise ValueError(
                "rough_fraction < 1 mixes flat resets into the per-reset rough floors: "
                "it needs terrain='rough' and terrain_seed=None"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}: expected one of "
                f"{self.metadata['render_modes']}"
            )
        if (
            render_mode == "human"
            and sys.platform.startswith("linux")
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        ):
            # PyBullet's GUI would kill the whole process without a display
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set)")
        self.sim = None  # close() works from here on
        self.trial_seconds = float(trial_seconds)
        self.control_dt = float(control_dt)
        self.n_cycles = max(1, int(round(self.trial_seconds / self.control_dt)))
        self.torque_limit = float(torque_limit)
        self.friction = float(friction)
        self.stride_update = bool(stride_update)
        self.touch_feedback = bool(touch_feedback)
        # controller extensions beyond the paper (off by default)
        self.stance_profile = stance_profile
        self.heading_gain, self.ankle_gain = float(heading_gain), float(ankle_gain)
        self.reflex_threshold = float(reflex_threshold)
        self.reflex_stride, self.reflex_tau = float(reflex_stride), float(reflex_tau)
        # checked here too: the controller is built only at reset
        self.reflex_landing_window = check_landing_window(
            reflex_landing_window, self.reflex_threshold
        )
        self.reflex_landing_after = float(reflex_landing_after)
        self.reset_noise = float(reset_noise)
        self.terrain = terrain
        self.terrain_seed = None if terrain_seed is None else int(terrain_seed)
        self.rough_fraction = float(rough_fraction)
        self.push_impulse = float(push_impulse)
        self.push_count = int(push_count)
        self.randomize_friction = _check_range("randomize_friction", randomize_friction)
        self.randomize_torque = _check_range("randomize_torque", randomize_torque)
        self.randomize_mass = _check_range("randomize_mass", randomize_mass)
        self.c1, self.c2 = float(c1), float(c2)
        self.fall_penalty = float(fall_penalty)
        self.fall_height, self.fall_tilt = float(fall_height), float(fall_tilt)
        self.info_wall_time = bool(info_wall_time)
        self.render_mode = render_mode
        self.render_width, self.render_height = int(render_width), int(render_height)

        self.sim = make_sim(
            self.engine,
            time_step=self.control_dt / physics_substeps,
            substeps=physics_substeps,
            solver_iterations=solver_iterations,
            torque_limit=self.torque_limit,
            friction=self.friction,
            terrain=terrain,
            terrain_amplitude=float(terrain_amplitude),
            terrain_seed=self.terrain_seed,
            flat_resets=self.rough_fraction < 1.0,
            self_collision=self.self_collision,
            gui=render_mode == "human",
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
            touch_feedback=self.touch_feedback,
            stride_update=self.stride_update,
            stance_profile=self.stance_profile,
            heading_gain=self.heading_gain,
            ankle_gain=self.ankle_gain,
            reflex_threshold=self.reflex_threshold,
            reflex_stride=self.reflex_stride,
            reflex_tau=self.reflex_tau,
            reflex_landing_window=self.reflex_landing_window,
            reflex_landing_after=self.reflex_landing_after,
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
