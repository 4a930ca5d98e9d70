"""``NaoWalk-v0``: one walking trial of the paper's CPG controller per episode.

The RoboCup 3D (SimSpark) Nao in PyBullet walks by the closed-loop CPG of
Uchitane & Hatanaka (three coupled phase oscillators with touch reset,
elliptical foot trajectories, inverse kinematics, PD joint velocity control,
the stride update rule). The action is the paper's 17-parameter individual,
normalized; ``step()`` runs the whole trial and returns how well it walked.

## Action space

``Box(-1, 1, (17,), float32)``: the parameters of :data:`PARAM_NAMES` mapped
affinely from their physical bounds (:mod:`nao_walk_env.params`, ``decode``).
Values outside ``[-1, 1]`` are clipped (``info["action_clipped"]``); NaN,
infinite or wrong-shaped actions raise ``ValueError``.

## Observation space

``Box(float32, (32,))``, the robot's proprioceptive state: the 22 joint
angles (rad, order :data:`JOINT_NAMES`), torso roll and pitch (rad), gyro
(3, torso frame, rad/s), accelerometer (3, torso frame, m/s^2: the torso's
acceleration over the last control cycle plus gravity; at rest after a
reset, the gravity reaction), left and right foot normal force (N). After ``reset()``
it shows the start state with its reset noise; after ``step()`` the state at
the end of the trial.

## Rewards

The paper's later-stage fitness (eq. 8, second line) of one trial, with
signed terms in ``info``::

    reward = reward_forward + reward_drift + reward_gyro + reward_fall
           = d - c1 |d_y| - c2 * integral |roll rate| dt  [- fall_penalty if fell]

``d`` is the torso's forward (world x) displacement (m), ``d_y`` its
sideways displacement (m). The generation-dependent switch of eq. (8) is
the optimizer's business.

## Starting state

Standing still (hip 0.25 m above the ground, soles flat), settled for 1 s at
construction and restored by ``restoreState``; then every joint angle is
perturbed by ``uniform(-reset_noise, reset_noise)`` rad from the reset seed.

## Episode end

One step per episode: ``terminated`` is always True. The trial stops early
when the robot falls: torso centre lower than ``fall_height`` above the
ground, torso tilted more than ``fall_tilt`` from vertical, any body other
than the feet touching the ground, or a physics blow-up (non-finite or
> 50 m/s state), which also sets ``info["physics_blowup"]``.

## Arguments

| argument | default | unit | meaning |
|---|---|---|---|
| ``trial_seconds`` | 10.0 | s | simulated length of a trial |
| ``control_dt`` | 0.02 | s | agent cycle (SimSpark: 20 ms) |
| ``physics_substeps`` | 4 | 1 | physics steps per cycle (time step ``control_dt / substeps``) |
| ``solver_iterations`` | 50 | 1 | PyBullet constraint solver iterations |
| ``torque_limit`` | 10.0 | N m | maximal motor torque of every joint |
| ``friction`` | 1.0 | 1 | effective foot-ground lateral friction |
| ``stride_update`` | True | | eq. (7) on (the paper's first ablation) |
| ``touch_feedback`` | True | | eq. (2) touch reset on (the second ablation) |
| ``reset_noise`` | 0.01 | rad | joint angle noise at reset (uniform half-width) |
| ``terrain`` | "flat" | | ``"flat"`` or ``"rough"`` (heightfield) |
| ``terrain_amplitude`` | 0.02 | m | height range of the rough terrain |
| ``terrain_seed`` | 0 | | seed of the rough terrain |
| ``push_impulse`` | 0.0 | N s | size of each push (horizontal, random direction) |
| ``push_count`` | 0 | 1 | pushes per trial, at uniform random times after 1 s |
| ``randomize_friction`` | None | 1 | ``(low, high)`` friction drawn per reset |
| ``randomize_torque`` | None | N m | ``(low, high)`` torque limit drawn per reset |
| ``randomize_mass`` | None | 1 | ``(low, high)`` scale of each body's mass per reset |
| ``c1`` | 1.0 | 1 | weight of the sideways drift |
| ``c2`` | 0.1 | m/rad | weight of the roll-rate integral |
| ``fall_penalty`` | 0.0 | m | subtracted from the reward of a fall (not in the paper) |
| ``fall_height`` | 0.20 | m | torso centre height below which the robot has fallen |
| ``fall_tilt`` | 0.8 | rad | torso tilt beyond which the robot has fallen |
| ``info_wall_time`` | True | | report ``wall_time_s`` (the one non-deterministic entry) |
| ``render_mode`` | None | | ``"rgb_array"``, ``"rgb_array_list"`` or ``"human"`` |
| ``render_width``, ``render_height`` | 320, 240 | px | frame size |

## Version history

- v0: first version.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet as p
from gymnasium import spaces

from nao_walk_env.controller import JOINT_NAMES, CPGController
from nao_walk_env.fitness import reward_terms
from nao_walk_env.params import N_PARAMS, PARAM_NAMES, decode
from nao_walk_env.robot import DEFAULT_TORQUE_LIMIT, GRAVITY, NaoSim, torso_axes

_OBS_DIM = len(JOINT_NAMES) + 2 + 3 + 3 + 2
_BLOWUP_SPEED = 50.0  # m/s or rad/s: no walking robot gets near


def _check_range(name: str, value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    lo, hi = (float(v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f"{name} must be (low, high) with 0 < low <= high, got {value!r}")
    return lo, hi


class NaoWalkEnv(gym.Env):
    """One walking trial per episode; see the module docstring for the arguments."""

    metadata = {"render_modes": ["human", "rgb_array", "rgb_array_list"], "render_fps": 25}

    def __init__(
        self,
        trial_seconds: float = 10.0,
        control_dt: float = 0.02,
        physics_substeps: int = 4,
        solver_iterations: int = 50,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        friction: float = 1.0,
        stride_update: bool = True,
        touch_feedback: bool = True,
        reset_noise: float = 0.01,
        terrain: str = "flat",
        terrain_amplitude: float = 0.02,
        terrain_seed: int = 0,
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
        info_wall_time: bool = True,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
    ) -> None:
        positive = {
            "trial_seconds": trial_seconds,
            "control_dt": control_dt,
            "torque_limit": torque_limit,
            "friction": friction,
            "render_width": render_width,
            "render_height": render_height,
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
        }
        for name, v in nonneg.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {v!r}")
        if not (isinstance(physics_substeps, int) and physics_substeps >= 1):
            raise ValueError(f"physics_substeps must be an int >= 1, got {physics_substeps!r}")
        if not (isinstance(solver_iterations, int) and solver_iterations >= 1):
            raise ValueError(f"solver_iterations must be an int >= 1, got {solver_iterations!r}")
        if terrain not in ("flat", "rough"):
            raise ValueError(f"unknown terrain {terrain!r}: expected 'flat' or 'rough'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}: expected one of "
                f"{self.metadata['render_modes']}"
            )
        if render_mode == "human" and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            # PyBullet's GUI would kill the whole process without a display
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set)")
        self.trial_seconds = float(trial_seconds)
        self.control_dt = float(control_dt)
        self.n_cycles = max(1, int(round(self.trial_seconds / self.control_dt)))
        self.torque_limit = float(torque_limit)
        self.friction = float(friction)
        self.stride_update = bool(stride_update)
        self.touch_feedback = bool(touch_feedback)
        self.reset_noise = float(reset_noise)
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

        self.sim = NaoSim(
            time_step=self.control_dt / physics_substeps,
            substeps=physics_substeps,
            solver_iterations=solver_iterations,
            torque_limit=self.torque_limit,
            friction=self.friction,
            terrain=terrain,
            terrain_amplitude=float(terrain_amplitude),
            terrain_seed=int(terrain_seed),
            gui=render_mode == "human",
        )
        self.action_space = spaces.Box(-1.0, 1.0, (N_PARAMS,), np.float32)
        ang = 2.0 * math.pi
        low = np.concatenate(
            [np.full(len(JOINT_NAMES), -ang), [-math.pi] * 2, [-100.0] * 3, [-200.0] * 3, [0.0] * 2]
        )
        high = np.concatenate(
            [np.full(len(JOINT_NAMES), ang), [math.pi] * 2, [100.0] * 3, [200.0] * 3, [500.0] * 2]
        )
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32))
        self._pushes: list[tuple[int, tuple[float, float, float]]] = []
        self._ready = False
        self._frames: list[np.ndarray] = []
        self._physics: dict[str, float] = {}

    # -- Gymnasium API -----------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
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
        self._physics = {"friction": friction, "torque_limit": torque}
        if mass is not None:
            self._physics["mass_scale_min"] = float(mass.min())
            self._physics["mass_scale_max"] = float(mass.max())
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
        self._ready = True
        self._frames = []
        self._accel_world = [0.0, 0.0, GRAVITY]  # at rest in the restored settled state
        return self._observation(), {"physics": dict(self._physics)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._ready:
            raise RuntimeError("NaoWalk-v0 runs one trial per episode: call reset() before step()")
        a = self._validate(action)
        clipped = bool(np.any(np.abs(a) > 1.0))
        a = np.clip(a, -1.0, 1.0)
        params = decode(a)
        self._ready = False
        wall0 = time.perf_counter()
        stats = self._run_trial(params)
        terms = reward_terms(
            stats["forward_distance_m"],
            stats["sideways_drift_m"],
            stats["gyro_roll_integral_rad"],
            self.c1,
            self.c2,
            stats["fell"],
            self.fall_penalty,
        )
        reward = float(sum(terms.values()))
        info: dict[str, Any] = {**terms, **stats, "action_clipped": clipped}
        info["physics"] = dict(self._physics)
        if self.info_wall_time:
            info["wall_time_s"] = time.perf_counter() - wall0
        return self._observation(), reward, True, False, info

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

    # -- the trial ---------------------------------------------------------------------

    def _validate(self, action: Any) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"action must be a numeric array of shape ({N_PARAMS},)") from e
        if a.shape != (N_PARAMS,):
            raise ValueError(f"action must have shape ({N_PARAMS},), got {a.shape}")
        bad = [PARAM_NAMES[i] for i in np.flatnonzero(~np.isfinite(a))]
        if bad:
            raise ValueError(f"action is not finite (NaN or inf) for parameter(s) {bad}")
        return a

    def _run_trial(self, params: np.ndarray) -> dict[str, Any]:
        sim = self.sim
        dt = self.control_dt
        ctrl = CPGController(
            params,
            dt,
            sim.joint_low,
            sim.joint_high,
            touch_feedback=self.touch_feedback,
            stride_update=self.stride_update,
        )
        pos0, _, lin_now, _ = sim.base()
        lin_prev = lin_now
        x0, y0 = pos0[0], pos0[1]
        ground_z = sim.ground_z
        pushes = list(self._pushes)
        frame_every = max(1, int(round(1.0 / (self.metadata["render_fps"] * dt))))
        capture = self.render_mode == "rgb_array_list"
        human = self.render_mode == "human"
        gyro_int = 0.0
        fell = blowup = False
        fall_time = None
        pos = pos0
        cycles = 0
        if capture:
            self._frames.append(self._frame())
        for k in range(self.n_cycles):
            q, qd = sim.joint_states()
            fl, fr, other = sim.contacts()
            u = ctrl.step(q, qd, (fl > 0.0, fr > 0.0))
            sim.command(u)
            if pushes and pushes[0][0] == k:
                sim.push(pushes.pop(0)[1])  # acts during the first substep only
            sim.advance()
            cycles = k + 1
            pos, orn, lin, ang = sim.base()
            lin_prev, lin_now = lin_now, lin
            ax, az = torso_axes(orn)
            roll_rate = ang[0] * ax[0] + ang[1] * ax[1] + ang[2] * ax[2]
            if not (
                math.isfinite(pos[2])
                and math.isfinite(roll_rate)
                and abs(lin[0]) + abs(lin[1]) + abs(lin[2]) < _BLOWUP_SPEED
                and abs(roll_rate) < _BLOWUP_SPEED
            ):
                fell = blowup = True
                fall_time = cycles * dt
                pos = self._last_finite_pos
                break
            self._last_finite_pos = pos
            gyro_int += abs(roll_rate) * dt
            if pos[2] - ground_z < self.fall_height or az[2] < math.cos(self.fall_tilt) or other:
                fell = True
                fall_time = cycles * dt
                break
            if capture and cycles % frame_every == 0:
                self._frames.append(self._frame())
            if human:
                time.sleep(dt)
        # accelerometer at the end: the torso's acceleration over the last cycle plus gravity
        self._accel_world = [(b - a) / dt for a, b in zip(lin_prev, lin_now, strict=True)]
        self._accel_world[2] += GRAVITY
        sim_time = cycles * dt
        forward = float(pos[0] - x0)
        return {
            "forward_distance_m": forward,
            "sideways_drift_m": float(pos[1] - y0),
            "gyro_roll_integral_rad": float(gyro_int),
            "fell": fell,
            "fall_time_s": fall_time,
            "physics_blowup": blowup,
            "sim_time_s": float(sim_time),
            "touchdowns_left": int(ctrl.touchdowns[0]),
            "touchdowns_right": int(ctrl.touchdowns[1]),
            "touchdown_order": "".join(ctrl.touchdown_order),
            "other_contacts_left": int(ctrl.other_contacts[0]),
            "other_contacts_right": int(ctrl.other_contacts[1]),
            "mean_forward_speed_mps": forward / sim_time,
            "final_stride_m": float(ctrl.stride.alpha),
        }

    # -- observation and rendering -----------------------------------------------------

    def _observation(self) -> np.ndarray:
        sim = self.sim
        q, _ = sim.joint_states()
        fl, fr, _ = sim.contacts()
        pos, orn, _, ang = sim.base()
        self._last_finite_pos = pos
        roll, pitch, _ = p.getEulerFromQuaternion(orn)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        gyro = rot.T @ np.asarray(ang)
        accel = rot.T @ np.asarray(self._accel_world)
        obs = np.concatenate([q, [roll, pitch], gyro, accel, [fl, fr]])
        obs = np.nan_to_num(obs, nan=0.0)
        return np.clip(obs, self.observation_space.low, self.observation_space.high).astype(
            np.float32
        )

    def _frame(self) -> np.ndarray:
        sim = self.sim
        pos, _, _, _ = sim.base()
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[pos[0], pos[1], 0.25],
            distance=1.0,
            yaw=30.0,  # three-quarter view from the robot's right side
            pitch=-12.0,
            roll=0.0,
            upAxisIndex=2,
            physicsClientId=sim.cid,
        )
        proj = p.computeProjectionMatrixFOV(
            fov=50.0,
            aspect=self.render_width / self.render_height,
            nearVal=0.05,
            farVal=20.0,
            physicsClientId=sim.cid,
        )
        _, _, rgba, _, _ = p.getCameraImage(
            self.render_width,
            self.render_height,
            view,
            proj,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=sim.cid,
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(self.render_height, self.render_width, 4)
        return img[:, :, :3].copy()
