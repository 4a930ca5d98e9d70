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
| ``engine`` | "pybullet" | | ``"pybullet"`` or ``"mujoco"`` (the extra ``nao-walk[mujoco]``) |
| ``trial_seconds`` | 10.0 | s | simulated length of a trial |
| ``control_dt`` | 0.02 | s | agent cycle (SimSpark: 20 ms) |
| ``physics_substeps`` | 4 | 1 | physics steps per cycle (time step ``control_dt / substeps``) |
| ``solver_iterations`` | 50 | 1 | constraint solver iterations (MuJoCo: Newton's cap) |
| ``torque_limit`` | 10.0 | N m | maximal motor torque of every joint |
| ``friction`` | 1.0 | 1 | effective foot-ground lateral friction |
| ``stride_update`` | True | | eq. (7) on (the paper's first ablation) |
| ``touch_feedback`` | True | | eq. (2) touch reset on (the second ablation) |
| ``stance_profile`` | "cosine" | | ``"cosine"``: eq. (3); ``"linear"``: uniform support speed (*) |
| ``heading_gain`` | 0.0 | rad/rad | hip yaw-pitch per rad of gyro-integrated heading (*) |
| ``ankle_gain`` | 0.0 | rad/rad | support-ankle correction per rad of torso tilt (*) |
| ``reflex_threshold`` | 0.0 | rad^2/s^2 | yaw-rate energy firing the stride reflex; 0: off (*) |
| ``reflex_stride`` | 0.03 | m | stride cap once the reflex fired (*) |
| ``reflex_tau`` | 0.6 | s | time constant of the reflex's yaw-rate energy (*) |
| ``reflex_landing_window`` | None | rad | ``(low, high)``; a landing outside fires the reflex (*) |
| ``reflex_landing_after`` | 1.0 | s | landings before this time do not fire the reflex (*) |
| ``reset_noise`` | 0.01 | rad | joint angle noise at reset (uniform half-width) |
| ``terrain`` | "flat" | | ``"flat"`` or ``"rough"`` (heightfield) |
| ``terrain_amplitude`` | 0.02 | m | height range of the rough terrain (0.05 m cells) |
| ``terrain_seed`` | None | | None: a new rough floor per reset; an int: one fixed floor |
| ``rough_fraction`` | 1.0 | 1 | share of resets on a rough floor, the others flat (**) |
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
| ``info_wall_time`` | False | | report ``wall_time_s`` (opt-in: the one non-deterministic entry) |
| ``render_mode`` | None | | ``"rgb_array"``, ``"rgb_array_list"`` or ``"human"`` |
| ``render_width``, ``render_height`` | 320, 240 | px | frame size |

(*) Controller extensions beyond the paper, off by default (then the paper's
controller, bit for bit): :mod:`nao_walk_env.stance_profile`,
:mod:`nao_walk_env.heading`, :mod:`nao_walk_env.ankle`,
:mod:`nao_walk_env.stride_reflex`; measured in BENCHMARKS.md, "Controller
extensions (beyond the paper)" and "A stride reflex". With the reflex on,
the trial's summary in ``info`` also holds ``reflex_fired``,
``reflex_time_s`` (when it fired; 0.0 if it did not) and
``reflex_peak_energy`` (the largest yaw-rate energy of the trial, rad^2/s^2);
with ``reflex_landing_window`` also ``reflex_by_landing`` (whether a landing,
not the yaw-rate energy, fired it) and ``reflex_landing_range_rad`` (the lowest
and highest landing offsets that counted without firing it, or None).

(**) Only with the per-reset rough floors (``terrain="rough"``,
``terrain_seed=None``): see "Rough terrain".

## Rough terrain

``terrain="rough"`` is a heightfield of i.i.d. uniform heights in
``[0, terrain_amplitude]`` on a 0.05 m grid (a 0.16 m sole spans about 3
cells). With an int ``terrain_seed`` it is one fixed 12.8 m x 12.8 m field
(``default_rng(terrain_seed)``) that the robot settled on at construction.
With ``terrain_seed=None`` (default) every reset draws a new floor from the
reset seed: one precomputed 20 m x 10 m field is shifted under the robot by a
whole number of cells (15,721 floors, each covering x from -2.5 to 7.5 m and
y from -3 to 3 m around the start; a reset costs about 0.2 ms), and the robot starts
on a flat 0.3 m x 0.3 m pad at the floor's top height. The same seed gives the
same floor and a bit-identical trial. ``info["physics"]`` reports
``terrain_seed`` (the int, or None) and, for per-reset floors,
``terrain_floor`` (index) and ``terrain_offset_m``.

``rough_fraction`` below 1 mixes flat ground into the per-reset floors (for
policies trained on both, as in domain randomization): each reset walks the
rough floor of the all-rough env's same seed with probability
``rough_fraction`` (drawn from the reset seed after the floor; the trial is
then bit for bit the all-rough env's) and otherwise the flat env's plane,
raised to the pad's height, with the field and pad moved away. A flat reset
is flat ground like ``terrain="flat"``'s, not its bit-identical trial (the
robot settled on the pad, 1 ``terrain_amplitude`` higher). ``info["physics"]``
then also reports ``terrain_rough`` (bool); ``terrain_floor`` is None on a
flat reset.

## Version history

- v0: first version. Later, without changing the trial of a given action,
  seed and keywords: ``info_wall_time`` defaults to False; ``terrain_seed``
  defaults to None (a new rough floor per reset; an int keeps the old fixed
  floor).
- 0.2: ``engine`` (default ``"pybullet"``, the trial unchanged); the robot's
  own bodies still collide (but ancestor pairs), as in 0.1: the lower arms
  press on the thighs at the stance pose. ``NaoWalk-v1`` does not.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from gymnasium import spaces

from nao_walk_env.base_env import NaoWalkBase, validate_action
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.params import N_PARAMS, PARAM_NAMES, decode
from nao_walk_env.sim.base import GRAVITY, quat_matrix, roll_pitch

_OBS_DIM = len(JOINT_NAMES) + 2 + 3 + 3 + 2


class NaoWalkEnv(NaoWalkBase):
    """One walking trial per episode; see the module docstring for the arguments."""

    _ready = False

    def _build_spaces(self) -> None:
        self.action_space = spaces.Box(-1.0, 1.0, (N_PARAMS,), np.float32)
        ang = 2.0 * math.pi
        low = np.concatenate(
            [np.full(len(JOINT_NAMES), -ang), [-math.pi] * 2, [-100.0] * 3, [-200.0] * 3, [0.0] * 2]
        )
        high = np.concatenate(
            [np.full(len(JOINT_NAMES), ang), [math.pi] * 2, [100.0] * 3, [200.0] * 3, [500.0] * 2]
        )
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32))

    # -- Gymnasium API -----------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        physics = self._reset_sim(seed)
        self._ready = True
        self._accel_world = [0.0, 0.0, GRAVITY]  # at rest after the restore
        return self._observation(), {"physics": physics}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._ready:
            raise RuntimeError("NaoWalk-v0 runs one trial per episode: call reset() before step()")
        a = validate_action(action, PARAM_NAMES)
        clipped = bool(np.any(np.abs(a) > 1.0))
        a = np.clip(a, -1.0, 1.0)
        params = decode(a)
        self._ready = False
        wall0 = time.perf_counter()
        trial = self.trial
        self._start_trial(params)
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._frame())
        while not trial.done:
            trial.cycle()
            if self.render_mode is not None:
                self._after_cycle()
        self._accel_world = trial.accel_world
        terms = trial.terms()
        reward = float(sum(terms.values()))
        info: dict[str, Any] = {**terms, **trial.stats(), "action_clipped": clipped}
        info["physics"] = dict(self._physics)
        if self.info_wall_time:
            info["wall_time_s"] = time.perf_counter() - wall0
        return self._observation(), reward, True, False, info

    # -- observation -------------------------------------------------------------------

    def _observation(self) -> np.ndarray:
        sim = self.sim
        q, _ = sim.joint_states()
        fl, fr, _ = sim.contacts()
        _, orn, _, ang = sim.base()
        roll, pitch = roll_pitch(orn)
        rot = quat_matrix(orn)
        gyro = rot.T @ np.asarray(ang)
        accel = rot.T @ np.asarray(self._accel_world)
        obs = np.concatenate([q, [roll, pitch], gyro, accel, [fl, fr]])
        obs = np.nan_to_num(obs, nan=0.0)
        return np.clip(obs, self.observation_space.low, self.observation_space.high).astype(
            np.float32
        )
