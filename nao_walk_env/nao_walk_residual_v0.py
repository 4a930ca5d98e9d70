"""``NaoWalkResidual-v0``: a policy modulates the paper's CPG every 20 ms control cycle.

The trial of ``NaoWalk-v0`` cut into its control cycles: one ``step()`` is
one 20 ms cycle of the closed-loop CPG controller of Uchitane & Hatanaka
walking a base gait (17 parameters, fixed for the episode), and the action
adds residuals to the generator's inputs and outputs of that cycle, as in
"Policies Modulating Trajectory Generators" (Iscen et al. 2018), CPG-RL
(Bellegarda & Ijspeert 2022) and Rahme et al. 2020. A zero action every cycle
is the base gait's ``NaoWalk-v0`` trial, bit for bit.

## Action space

``Box(-1, 1, (13,), float32)``, channel ``i`` times ``residual_scale *
RESIDUAL_SCALES[i]`` in physical units, applied inside the controller step of
this cycle only (nothing accumulates; all zeros change no bit):

| # | channel | scale | unit | acts on |
|---|---|---|---|---|
| 0 | ``d_omega`` | 2.0 | rad/s | the oscillators' ``omega`` (eq. 1) for this cycle's advance |
| 1 | ``d_alpha`` | 0.03 | m | the stride ``alpha`` (eq. 7, ellipse major axis), kept >= 0 |
| 2 | ``d_h`` | 0.01 | m | the foot lift ``h`` at mid-swing (eq. 6), kept >= 0 |
| 3 | ``d_gamma`` | 0.05 | rad | the torso's forward lean ``gamma`` |
| 4 | ``d_roll`` | 0.03 | rad | the sway amplitude ``roll`` |
| 5, 7 | ``d_x_left``, ``d_x_right`` | 0.02 | m | each sole target, forward |
| 6, 8 | ``d_z_left``, ``d_z_right`` | 0.01 | m | each sole target, up |
| 9, 11 | ``d_ankle_pitch_left``, ``_right`` | 0.1 | rad | ankle pitch target (lj5) |
| 10, 12 | ``d_ankle_roll_left``, ``_right`` | 0.05 | rad | ankle roll target (lj6) |

Why these: the frequency and amplitude deltas (0-4) modulate the trajectory
generator itself, as PMTG and CPG-RL do (speed up or delay a step, lengthen
or shorten it, lift the foot higher, lean, sway more or less); the per-foot
target offsets (5-8) and the ankle offsets (9-12) are what a policy needs to
react to uneven ground and pushes, placing each foot and tilting each sole
(Rahme et al. modulate foot positions). The hip height ``H`` is not a
channel: both feet's ``d_z`` give it. The PD gains and couplings stay the
base gait's. Scales are about a quarter of each quantity's range in the
default gait, so ``residual_scale=1`` can change the gait a lot and 0.1 is a
gentle correction. The stride channel does not change the stride rule's
state (eq. 7 keeps counting touchdowns). Values outside ``[-1, 1]`` are
clipped (``info["action_clipped"]``); NaN, infinite or wrong-shaped actions
raise ``ValueError``.

## Observation space

``Box(float32, (60,))`` with finite bounds (values are clipped to them):

| index | observation | unit | bounds |
|---|---|---|---|
| 0-11 | leg joint angles, ``llj1..llj6, rlj1..rlj6`` | rad | +-2 pi |
| 12-23 | leg joint rates, same order | rad/s | +-50 |
| 24-25 | torso roll, pitch | rad | +-pi |
| 26-28 | gyro (torso frame) | rad/s | +-100 |
| 29-31 | accelerometer (torso frame; last cycle's acceleration + gravity) | m/s^2 | +-200 |
| 32-33 | left, right foot normal force | N | 0, 500 |
| 34-35 | left, right foot contact (1.0 or 0.0) | 1 | 0, 1 |
| 36-41 | ``sin, cos`` of the roll, left and right oscillator phases | 1 | +-1 |
| 42 | the stride rule's current ``alpha`` (without ``d_alpha``) | m | 0, 0.2 |
| 43-59 | the base gait's 17 parameters, normalized | 1 | +-1 |

## Rewards

Per cycle, the increment of ``NaoWalk-v0``'s reward terms, so the sum over an
episode is the base trial's reward (to rounding, below 1e-12)::

    reward_t = reward_forward + reward_drift + reward_gyro + reward_fall
             = d_t - d_{t-1} - c1 (|d_y,t| - |d_y,t-1|) - c2 |roll rate| dt
               [- fall_penalty at the cycle of a fall]

each term signed in ``info`` every cycle (``reward_forward`` ...; they sum to
the reward). Each increment is the term's total so far minus the increments
already given, so the running sums never drift from the totals. At the end
of the episode ``info`` also holds ``NaoWalk-v0``'s summary of the trial
(``forward_distance_m``, ``sideways_drift_m``, ``gyro_roll_integral_rad``,
``fell``, ``fall_time_s``, ``physics_blowup``, ``sim_time_s``, touchdown
counts and order, ``mean_forward_speed_mps``, ``final_stride_m``), the
trial's reward ``trial_reward`` and its terms ``trial_reward_forward`` ...
(exactly ``NaoWalk-v0``'s reward and terms for the same trial), ``physics``
and, with ``info_wall_time``, the episode's ``wall_time_s``.

## Starting state

As ``NaoWalk-v0``: standing still, settled for 1 s at construction and
restored; every joint angle perturbed by ``uniform(-reset_noise,
reset_noise)`` rad from the reset seed; the controller at the start of a
trial (left leg at the start of support, right leg at the start of swing,
stride 0).

## Episode end

``terminated`` at a fall (torso centre below ``fall_height``, tilted beyond
``fall_tilt``, another body than the feet on the ground, or a physics
blow-up: ``info["physics_blowup"]``); ``truncated`` at the end of the trial,
after ``round(trial_seconds / control_dt)`` cycles. The registered
``max_episode_steps`` is 500 (the default 10 s trial); the env truncates
shorter trials itself; for trials longer than 10 s pass
``max_episode_steps=-1`` (or the cycle count) to ``gym.make``.

## Arguments

This env's own keywords first, then ``NaoWalk-v0``'s:

<!-- generated by python -m nao_walk_env.keyword_docs: edit nao_walk_env/config.py -->
| argument | default | unit | meaning |
|---|---|---|---|
| ``preset`` | None | | a preset name (:mod:`nao_walk_env.presets`), overridden by given keywords |
| ``residual_scale`` | 1.0 | 1 | multiplies every channel's scale (0 makes the policy powerless) |
| ``base_gait`` | "default" | | a :data:`~nao_walk_env.GAITS` name (per version) or a 17-vector |
| ``residual_after_reflex`` | False | | the action acts only after the stride reflex fired (***) |
| ``engine`` | "pybullet" | | ``"pybullet"``, ``"mujoco"`` or ``"ode"`` (SimSpark's physics) |
| ``trial_seconds`` | 10.0 | s | simulated length of a trial (of an episode) |
| ``control_dt`` | 0.02 | s | control cycle (the residual env's step; SimSpark: 20 ms) |
| ``physics_substeps`` | None | 1 | physics steps per cycle; None: the engine's (4; ``ode``: 1) |
| ``solver_iterations`` | 50 | 1 | constraint solver iterations (MuJoCo: Newton's cap) |
| ``torque_limit`` | 10.0 | N m | maximal motor torque of every joint |
| ``friction`` | None | 1 | foot-ground friction; None: the engine's (1.0; ``ode``: infinite) |
| ``engine_settings`` | None | | the engine's calibration settings (its binding's ``SETTINGS``) |
| ``foot`` | "2012" | | ``"2012"``: today's 2 cm foot; ``"2008"``: the paper's era's 3 cm |
| ``stride_update`` | True | | eq. (7) on (the paper's first ablation) |
| ``touch_feedback`` | True | | eq. (2) touch reset on (the second ablation) |
| ``stance_profile`` | "cosine" | | ``"cosine"``: eq. (3); ``"linear"``: even support speed (*) |
| ``heading_gain`` | 0.0 | rad/rad | hip yaw-pitch per rad of gyro-integrated heading (*) |
| ``ankle_gain`` | 0.0 | rad/rad | support-ankle correction per rad of torso tilt (*) |
| ``reflex_threshold`` | 0.0 | rad^2/s^2 | yaw-rate energy firing the stride reflex; 0: off (*) |
| ``reflex_stride`` | 0.03 | m | stride cap once the reflex fired (*) |
| ``reflex_tau`` | 0.6 | s | time constant of the reflex's yaw-rate energy (*) |
| ``reflex_landing_window`` | None | rad | ``(low, high)``; a landing outside fires the reflex (*) |
| ``reflex_landing_after`` | 1.0 | s | landings before this time do not fire the reflex (*) |
| ``target_lookahead`` | 0.0 | cycles | targets extrapolated this far ahead, for late commands (*) |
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
| ``fall_height`` | 0.2 | m | torso centre height below which the robot has fallen |
| ``fall_tilt`` | 0.8 | rad | torso tilt beyond which the robot has fallen |
| ``info_wall_time`` | False | | report ``wall_time_s`` (opt-in: the one non-deterministic entry) |
| ``render_mode`` | None | | ``"rgb_array"``, ``"rgb_array_list"`` (25 fps) or ``"human"`` |
| ``render_width`` | 320 | px | frame width |
| ``render_height`` | 240 | px | frame height |

Types where the default is None: ``preset``: str or None;
``physics_substeps``: int or None; ``friction``: float or None;
``engine_settings``: dict or None; ``reflex_landing_window``: (float, float)
or None; ``terrain_seed``: int or None; ``randomize_friction``: (float, float)
or None; ``randomize_torque``: (float, float) or None; ``randomize_mass``:
(float, float) or None; ``render_mode``: str or None.

(*) Controller extensions beyond the paper, off by default (then the paper's
controller, bit for bit): :mod:`nao_walk_env.stance_profile`,
:mod:`nao_walk_env.heading`, :mod:`nao_walk_env.ankle`,
:mod:`nao_walk_env.stride_reflex`, :mod:`nao_walk_env.lookahead`
(:class:`~nao_walk_env.config.ControllerConfig`). With the reflex on, the
trial's summary in ``info`` also holds ``reflex_fired``, ``reflex_time_s``
(when it fired; 0.0 if it did not) and ``reflex_peak_energy`` (the largest
yaw-rate energy of the trial, rad^2/s^2); with ``reflex_landing_window`` also
``reflex_by_landing`` (whether a landing, not the yaw-rate energy, fired it)
and ``reflex_landing_range_rad`` (the lowest and highest landing offsets that
counted without firing it, or None).

(**) Only with the per-reset rough floors (``terrain="rough"``,
``terrain_seed=None``): see "Rough terrain" in
:mod:`nao_walk_env.nao_walk_v0`.

(***) Needs ``reflex_threshold`` > 0. Until the reflex fires, every cycle is
the base gait's (the action is checked, then ignored), so wherever the reflex
does not fire (on flat ground, by design) the episode is the base gait's trial
bit for bit whatever the policy does: a policy trained this way is a
rough-floor specialist that the reflex switches on.
<!-- end of generated text -->

The rough terrain, the per-reset floors and their mix with flat ground
(``rough_fraction``) are described in :mod:`nao_walk_env.nao_walk_v0`
("Rough terrain").

## Version history

- v0: first version. 0.2: ``engine`` (default ``"pybullet"``, episodes
  unchanged); self-collision as in 0.1 (``NaoWalkResidual-v1`` has none);
  ``preset`` (:mod:`nao_walk_env.presets`); the keywords are keyword-only.
"""

from __future__ import annotations

import math
import time
from operator import mul
from typing import Any

import numpy as np
from gymnasium import spaces

from nao_walk_env import cycle_kernel
from nao_walk_env.base_env import NaoWalkBase, validate_action_list
from nao_walk_env.config import RESIDUAL_SPECS
from nao_walk_env.controller import N_RESIDUALS, RESIDUAL_NAMES, RESIDUAL_SCALES
from nao_walk_env.gaits import resolve_gait
from nao_walk_env.joints import LEGS
from nao_walk_env.params import N_PARAMS, PARAM_HIGH, decode
from nao_walk_env.sim.base import roll_pitch

_N_LEG = 12
_OBS_DIM = 2 * _N_LEG + 2 + 3 + 3 + 2 + 2 + 6 + 1 + N_PARAMS  # 60
_N_VARYING = _OBS_DIM - N_PARAMS  # the entries before the base gait's parameters
#: Observation bounds (+-): leg joint angle (rad) and rate (rad/s), gyro (rad/s),
#: accelerometer (m/s^2); foot normal force (N, from 0).
_ANGLE, _RATE, _GYRO, _ACCEL, _FORCE = 2.0 * math.pi, 50.0, 100.0, 200.0, 500.0


__all__ = ["RESIDUAL_ENV_KWARGS", "RESIDUAL_NAMES", "RESIDUAL_SCALES", "NaoWalkResidualEnv"]

#: The keywords of this env beyond ``NaoWalk-v0``'s (dropped where the same
#: conditions are walked by the one-step env, e.g. ``nao-walk replay --beside``).
RESIDUAL_ENV_KWARGS = frozenset(s.name for s in RESIDUAL_SPECS)


class NaoWalkResidualEnv(NaoWalkBase):
    """One control cycle per step, residuals on the CPG; see the module docstring.

    Its own keywords (:data:`~nao_walk_env.config.RESIDUAL_SPECS`):
    ``residual_scale`` multiplies :data:`RESIDUAL_SCALES`; ``base_gait`` is a
    name of :data:`nao_walk_env.GAITS` or a normalized 17-vector;
    ``residual_after_reflex``: the action acts only once the stride reflex has
    fired (from the next cycle on), before that the base gait's cycle. The
    others are ``NaoWalk-v0``'s (:class:`~nao_walk_env.base_env.NaoWalkBase`).
    """

    own_specs = RESIDUAL_SPECS

    def _configure(self) -> None:
        self.base_gait = resolve_gait(self.keywords["base_gait"], self.version)
        self._params = decode(self.base_gait)
        self._scales = (self.residual_scale * RESIDUAL_SCALES).tolist()

    def _build_spaces(self) -> None:
        self.action_space = spaces.Box(-1.0, 1.0, (N_RESIDUALS,), np.float32)
        low = np.concatenate(
            [
                np.full(_N_LEG, -_ANGLE),
                np.full(_N_LEG, -_RATE),
                [-math.pi] * 2,
                [-_GYRO] * 3,
                [-_ACCEL] * 3,
                [0.0] * 2,
                [0.0] * 2,
                [-1.0] * 6,
                [0.0],
                np.full(N_PARAMS, -1.0),
            ]
        )
        high = np.concatenate(
            [
                np.full(_N_LEG, _ANGLE),
                np.full(_N_LEG, _RATE),
                [math.pi] * 2,
                [_GYRO] * 3,
                [_ACCEL] * 3,
                [_FORCE] * 2,
                [1.0] * 2,
                [1.0] * 6,
                [float(PARAM_HIGH[-1])],
                np.full(N_PARAMS, 1.0),
            ]
        )
        assert low.shape == (_OBS_DIM,)
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32))
        # per cycle the observation is built from floats (cheaper than numpy on a
        # cache that the physics substeps have just cooled): bounds as lists
        self._low, self._high = low[:_N_VARYING].tolist(), high[:_N_VARYING].tolist()
        self._alpha_high = self._high[-1]
        self._gait_list = self.base_gait.tolist()  # constant and inside its bounds
        kernel = cycle_kernel.KERNEL
        self._observation_c = None if kernel is None else kernel.observation
        if kernel is not None:  # its constants unboxed once (the same bits)
            packed = cycle_kernel.packed
            self._low_c, self._high_c = packed(self._low), packed(self._high)
            self._gait_c = packed(self._gait_list)
        self._action_c = None if kernel is None else kernel.residual_action
        self._running = False

    # -- Gymnasium API -----------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        physics = self._reset_sim(seed)
        self._wall0 = time.perf_counter()
        self._start_trial(self._params)
        self._running = True
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._frame())
        return self._observation(), {"physics": physics}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._running:
            raise RuntimeError(
                "NaoWalkResidual-v0: the episode is over (or never started): call reset()"
            )
        # compiled (the same bits) for a finite float ndarray; else the checks and errors here
        checked = None if self._action_c is None else self._action_c(action, self._scales)
        residual, clipped = checked or check_action(action, self._scales)
        trial = self.trial
        if self.residual_after_reflex and not trial.ctrl.reflex.fired:
            # gated: the base gait until the reflex has fired (None: the same bits as zeros)
            info: dict[str, Any] = trial.cycle(None)
        else:
            info = trial.cycle(residual)
        reward = float(sum(info.values()))
        info["action_clipped"] = clipped
        if self.render_mode is not None:
            self._after_cycle()
        terminated = trial.fell
        truncated = trial.done and not trial.fell
        if trial.done:
            self._running = False
            terms = trial.terms()
            info.update(trial.stats())
            info["trial_reward"] = float(sum(terms.values()))
            for name, v in terms.items():
                info["trial_" + name] = v
            info["physics"] = dict(self._physics)
            if self.info_wall_time:
                info["wall_time_s"] = time.perf_counter() - self._wall0
        return self._observation(), reward, terminated, truncated, info

    # -- observation -------------------------------------------------------------------

    def _observation(self) -> np.ndarray:
        trial = self.trial
        q, qd, fl, fr, _ = trial.sensors()
        if self._observation_c is not None:  # compiled: the same bits as _observation_py
            ctrl = trial.ctrl
            base = trial.base
            return np.frombuffer(
                self._observation_c(
                    q,
                    qd,
                    fl,
                    fr,
                    base[1],
                    base[3],
                    trial.axes,
                    trial.accel_world,
                    ctrl.stride.alpha,
                    ctrl.cpg.phi,
                    self._low_c,
                    self._high_c,
                    self._gait_c,
                ),
                dtype=np.float32,
            )
        return self._observation_py(q, qd, fl, fr)

    def _observation_py(self, q: list[float], qd: list[float], fl: float, fr: float) -> np.ndarray:
        """:meth:`_observation` without the compiled kernel: the same bits."""
        trial = self.trial
        _, orn, _, (wx, wy, wz) = trial.base
        x, y, z, w = orn
        roll, pitch = roll_pitch(orn)  # Bullet's Euler arithmetic, the same bits
        # world to torso frame, v_torso = R^T v: dot products with the torso's axes
        # (x and z as the trial computed them from the quaternion, y likewise)
        (xx, xy, xz), (zx, zy, zz) = trial.axes
        yx, yy, yz = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
        gx = wx * xx + wy * xy + wz * xz
        gy = wx * yx + wy * yy + wz * yz
        gz = wx * zx + wy * zy + wz * zz
        a0, a1, a2 = trial.accel_world
        ax = a0 * xx + a1 * xy + a2 * xz
        ay = a0 * yx + a1 * yy + a2 * yz
        az = a0 * zx + a1 * zy + a2 * zz
        alpha = trial.ctrl.stride.alpha
        phi0, phi1, phi2 = trial.ctrl.cpg.phi
        sin, cos = math.sin, math.cos
        q_legs, qd_legs = q[LEGS], qd[LEGS]
        o = q_legs + qd_legs
        o += (
            roll,
            pitch,
            gx,
            gy,
            gz,
            ax,
            ay,
            az,
            fl,
            fr,
            1.0 if fl > 0.0 else 0.0,
            1.0 if fr > 0.0 else 0.0,
            sin(phi0),
            cos(phi0),
            sin(phi1),
            cos(phi1),
            sin(phi2),
            cos(phi2),
            alpha,
        )
        # clipping to the bounds changes nothing almost always: check the entries
        # that can leave them (roll, pitch, sin, cos and the contact flags cannot)
        if not (
            math.isfinite(sum(o))
            and -_ANGLE <= min(q_legs)
            and max(q_legs) <= _ANGLE
            and -_RATE <= min(qd_legs)
            and max(qd_legs) <= _RATE
            and -_GYRO <= gx <= _GYRO
            and -_GYRO <= gy <= _GYRO
            and -_GYRO <= gz <= _GYRO
            and -_ACCEL <= ax <= _ACCEL
            and -_ACCEL <= ay <= _ACCEL
            and -_ACCEL <= az <= _ACCEL
            and 0.0 <= fl <= _FORCE
            and 0.0 <= fr <= _FORCE
            and 0.0 <= alpha <= self._alpha_high
        ):
            # NaN (a physics blow-up) to 0, then clipped (max/min pick as
            # np.maximum/np.minimum do: the same bits)
            o = [
                0.0 if v != v else min(max(v, lo), hi)
                for v, lo, hi in zip(o, self._low, self._high, strict=True)
            ]
        o += self._gait_list
        # fromiter: the same float32 rounding as np.array(o, dtype=np.float32),
        # without its shape and type discovery
        return np.fromiter(o, dtype=np.float32, count=_OBS_DIM)


def check_action(action: Any, scales: list[float]) -> tuple[list[float], bool]:
    """The action as the controller's residual: checked, clipped to [-1, 1] and scaled.

    :param action: the step's action (``ValueError`` if NaN, infinite or misshaped).
    :param scales: each channel's scale (``residual_scale * RESIDUAL_SCALES``).
    :return: the residuals in physical units, and whether any entry was clipped.
    """
    a = validate_action_list(action, RESIDUAL_NAMES, "channel(s)")
    clipped = max(a) > 1.0 or min(a) < -1.0
    if clipped:
        a = [min(max(v, -1.0), 1.0) for v in a]
    return list(map(mul, a, scales)), clipped
