"""NaoWalkResidual-v0: one control cycle per step, residuals on the CPG."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

import nao_walk_env
from nao_walk_env.controller import N_RESIDUALS

TERMS = ("reward_forward", "reward_drift", "reward_gyro", "reward_fall")
#: A gait that falls after about 1 s (golden case "rand0" of test_env.py).
FALLING_GAIT = np.random.default_rng(2024).uniform(-1, 1, 17).astype(np.float32)
ZERO = np.zeros(N_RESIDUALS, dtype=np.float32)
SUMMARY = (
    "forward_distance_m",
    "sideways_drift_m",
    "gyro_roll_integral_rad",
    "fell",
    "fall_time_s",
    "physics_blowup",
    "sim_time_s",
    "touchdowns_left",
    "touchdowns_right",
    "touchdown_order",
    "other_contacts_left",
    "other_contacts_right",
    "mean_forward_speed_mps",
    "final_stride_m",
)


def _episode(env, seed, policy=lambda obs, t: ZERO):
    """Run one episode; returns (rewards, infos, last step's flags)."""
    obs, _ = env.reset(seed=seed)
    rewards, infos = [], []
    t = 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, t))
        assert obs in env.observation_space
        rewards.append(r)
        infos.append(info)
        t += 1
        if term or trunc:
            return rewards, infos, (term, trunc)


def _one_step(gait, seed, **kw):
    e = gym.make("NaoWalk-v0", **kw)
    e.reset(seed=seed)
    _, r, *_, info = e.step(gait)
    e.close()
    return r, info


def _check_zero_action_is_the_base_trial(kw, seed, gait=nao_walk_env.DEFAULT_ACTION, **extra):
    r1, info1 = _one_step(np.asarray(gait), seed, **kw)
    e = gym.make("NaoWalkResidual-v0", base_gait=gait, **kw, **extra)
    rewards, infos, (term, trunc) = _episode(e, seed)
    e.close()
    last = infos[-1]
    # the same trial, bit for bit
    for k in SUMMARY:
        assert last[k] == info1[k], k
    assert last["trial_reward"] == r1
    for k in TERMS:
        assert last["trial_" + k] == info1[k]
    assert term is info1["fell"] and trunc is not info1["fell"]
    assert len(rewards) == round(info1["sim_time_s"] / 0.02)
    # the per-cycle rewards telescope to the trial's reward; their float sum
    # is taken in another order than the four totals, so it may differ in the
    # last bits (seen: up to 1.2e-16)
    assert math.fsum(rewards) == pytest.approx(r1, abs=1e-12)
    assert sum(rewards) == pytest.approx(r1, abs=1e-12)
    for k in TERMS:
        assert math.fsum(i[k] for i in infos) == pytest.approx(info1[k], abs=1e-12)
    # each cycle's signed terms sum to its reward exactly
    for r, i in zip(rewards, infos, strict=True):
        assert r == sum(i[k] for k in TERMS)
    return rewards, infos, info1


def test_spaces_and_start_observation():
    e = gym.make("NaoWalkResidual-v0", trial_seconds=0.1)
    assert e.action_space == gym.spaces.Box(-1, 1, (13,), np.float32)
    assert e.observation_space.shape == (60,)
    assert np.all(np.isfinite(e.observation_space.low))
    assert np.all(np.isfinite(e.observation_space.high))
    assert e.spec.max_episode_steps == 500
    obs, info = e.reset(seed=0)
    assert obs in e.observation_space and obs.dtype == np.float32
    assert np.array_equal(obs[34:36], [1.0, 1.0])  # both soles down
    # phases (0, 0, pi) as sin/cos
    assert np.allclose(obs[36:42], [0, 1, 0, 1, 0, -1], atol=1e-6)
    assert obs[42] == 0.0  # stride before the first touchdown
    assert np.array_equal(obs[43:], np.float32(nao_walk_env.GAITS["default-v0"]))  # -v0's default
    assert "physics" in info
    e.close()
    assert "default" in nao_walk_env.GAITS
    assert np.array_equal(nao_walk_env.GAITS["default"], nao_walk_env.DEFAULT_ACTION)
    assert len(nao_walk_env.RESIDUAL_NAMES) == len(nao_walk_env.RESIDUAL_SCALES) == 13


def test_zero_action_reproduces_the_one_step_env():
    _check_zero_action_is_the_base_trial({"trial_seconds": 1.0}, seed=3)


def test_zero_action_reproduces_it_on_rough_ground_with_pushes():
    kw = {"trial_seconds": 1.6, "terrain": "rough", "push_impulse": 1.5, "push_count": 1}
    _check_zero_action_is_the_base_trial(kw, seed=4, residual_scale=0.5)


@pytest.mark.parametrize("seed", [3, 0])  # seed 3 a rough reset, seed 0 a flat one
def test_zero_action_reproduces_it_on_a_mix_of_flat_and_rough_floors(seed):
    kw = {"trial_seconds": 1.0, "terrain": "rough", "rough_fraction": 0.5}
    _, _, info1 = _check_zero_action_is_the_base_trial(kw, seed=seed)
    assert info1["physics"]["terrain_rough"] is (seed == 3)


@pytest.mark.slow
def test_zero_action_reproduces_the_full_default_trial():
    rewards, _, info1 = _check_zero_action_is_the_base_trial({}, seed=0)
    assert len(rewards) == 500 and info1["fell"] is False


def test_rewards_sum_to_the_trial_reward_with_penalties_and_a_fall():
    kw = {"trial_seconds": 3.0, "c1": 0.7, "c2": 0.35, "fall_penalty": 2.5}
    rewards, infos, info1 = _check_zero_action_is_the_base_trial(kw, 2, gait=FALLING_GAIT)
    assert info1["fell"] is True
    assert infos[-1]["reward_fall"] == -2.5
    assert all(i["reward_fall"] == 0.0 for i in infos[:-1])
    assert "forward_distance_m" not in infos[0]  # the summary comes at the end


def test_residuals_change_the_walk_and_their_sums_still_hold():
    kw = {"trial_seconds": 0.8, "fall_penalty": 1.0}
    e = gym.make("NaoWalkResidual-v0", **kw)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (40, N_RESIDUALS)).astype(np.float32)
    rewards, infos, _ = _episode(e, 1, lambda obs, t: acts[t])
    base, base_infos, _ = _episode(e, 1)
    # residual_scale 0: any action is the base gait
    z = gym.make("NaoWalkResidual-v0", residual_scale=0.0, **kw)
    zero_scaled, _, _ = _episode(z, 1, lambda obs, t: acts[t])
    e.close()
    z.close()
    assert rewards != base
    assert zero_scaled == base
    last = infos[-1]
    assert math.fsum(rewards) == pytest.approx(last["trial_reward"], abs=1e-12)
    for r, i in zip(rewards, infos, strict=True):
        assert r == sum(i[k] for k in TERMS)


def test_truncated_at_the_trials_own_cycle_count():
    e = gym.make("NaoWalkResidual-v0", trial_seconds=0.3)
    rewards, infos, (term, trunc) = _episode(e, 0)
    assert len(rewards) == 15 and trunc is True and term is False
    assert infos[-1]["sim_time_s"] == pytest.approx(0.3)
    with pytest.raises(RuntimeError, match="reset"):
        e.step(ZERO)
    e.close()


def test_same_seed_same_actions_bit_identical_across_envs():
    kw = {"trial_seconds": 0.4, "terrain": "rough", "randomize_friction": (0.6, 1.0)}
    rng = np.random.default_rng(5)
    acts = rng.uniform(-1, 1, (20, N_RESIDUALS)).astype(np.float32)
    out = []
    for _ in range(2):
        e = gym.make("NaoWalkResidual-v0", **kw)
        e.reset(seed=9)  # a different episode first must not leak
        out.append(_episode(e, 7, lambda obs, t: acts[t]))
        e.close()
    assert out[0][0] == out[1][0] and out[0][1] == out[1][1]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"base_gait": "nope"},
        {"base_gait": np.zeros(16)},
        {"base_gait": np.full(17, 2.0)},
        {"base_gait": np.full(17, np.nan)},
        {"base_gait": None},
        {"residual_scale": -1.0},
        {"residual_scale": float("nan")},
        {"terrain": "lava"},
        {"trial_seconds": 0.0},
        {"randomize_mass": (0.0, 1.0)},
    ],
)
def test_bad_keywords_raise_value_error(kwargs):
    with pytest.raises(ValueError):
        gym.make("NaoWalkResidual-v0", **kwargs)


def test_bad_actions_raise_value_error_and_clipping_is_reported():
    e = gym.make("NaoWalkResidual-v0", trial_seconds=0.2)
    e.reset(seed=0)
    bad = ZERO.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match="d_h"):
        e.step(bad)
    for shape in [(12,), (14,), (1, 13), ()]:
        with pytest.raises(ValueError, match="shape"):
            e.step(np.zeros(shape, dtype=np.float32))
    big = ZERO.copy()
    big[0] = 3.0
    assert e.step(big)[4]["action_clipped"] is True
    assert e.step(ZERO)[4]["action_clipped"] is False
    e.close()


def test_the_action_check_accepts_what_it_did_and_rejects_the_rest():
    e = gym.make("NaoWalkResidual-v0", trial_seconds=0.1)
    results = []
    for action in (ZERO, ZERO.astype(np.float64), ZERO.tolist(), np.zeros(13, dtype=int)):
        e.reset(seed=0)
        results.append([e.step(action)[1] for _ in range(3)])
    assert results[0] == results[1] == results[2] == results[3]
    e.reset(seed=0)
    for bad in (np.full(13, np.inf, dtype=np.float32), ["a"] * 13, None):
        with pytest.raises(ValueError):
            e.step(bad)
    huge = np.full(13, 1e308)  # its sum overflows, yet every entry is finite
    assert e.step(huge)[4]["action_clipped"] is True
    e.close()


def _pybullet_observation(env):
    """The observation by PyBullet's rotation calls and numpy (the code before it ran on floats)."""
    u = env.unwrapped
    trial = u.trial
    q, qd, fl, fr, _ = trial.sensors()
    _, orn, _, ang = trial.base
    rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    phases = [f(v) for v in trial.ctrl.cpg.phi for f in (math.sin, math.cos)]
    o = np.concatenate(
        [
            np.asarray(q)[10:22],
            np.asarray(qd)[10:22],
            p.getEulerFromQuaternion(orn)[:2],
            (np.array([ang, trial.accel_world]) @ rot).ravel(),  # world to torso frame
            [fl, fr, float(fl > 0.0), float(fr > 0.0)],
            phases,
            [trial.ctrl.stride.alpha],
            u.base_gait,
        ]
    )
    o = np.nan_to_num(o, nan=0.0)
    space = env.observation_space
    return np.clip(o, space.low.astype(np.float64), space.high.astype(np.float64)).astype(
        np.float32
    )


@pytest.mark.parametrize(
    "kw",
    [
        {"trial_seconds": 2.0, "terrain": "rough", "push_impulse": 2.0, "push_count": 2},
        # a physics blow-up: joint rates, gyro and accelerometer beyond their bounds
        {
            "trial_seconds": 5.0,
            "control_dt": 0.1,
            "physics_substeps": 1,
            "solver_iterations": 1,
            "torque_limit": 1e3,
            "base_gait": np.ones(17),
        },
    ],
)
def test_observation_matches_the_pybullet_formulas(kw):
    # roll and pitch are p.getEulerFromQuaternion's formula (the same bits); the
    # torso-frame gyro and accelerometer are dot products, where numpy's matrix
    # product may round differently in float64: equal in float32 to 1 ulp
    e = gym.make("NaoWalkResidual-v0", **kw)
    rng = np.random.default_rng(3)
    obs, _ = e.reset(seed=1)
    observations, references = [obs], [_pybullet_observation(e)]
    while True:
        obs, _, term, trunc, _ = e.step(rng.uniform(-1, 1, N_RESIDUALS).astype(np.float32))
        observations.append(obs)
        references.append(_pybullet_observation(e))
        if term or trunc:
            break
    e.close()
    obs, ref = np.array(observations), np.array(references)
    assert obs.dtype == np.float32
    np.testing.assert_array_max_ulp(obs, ref, maxulp=1)
    assert np.mean(obs == ref) > 0.999
    if "base_gait" in kw:  # the clipping path ran
        at_bounds = (obs == e.observation_space.high) | (obs == e.observation_space.low)
        assert at_bounds[:, 12:32].any()


def test_gymnasium_and_sb3_check_env_at_default_kwargs_without_warnings():
    from gymnasium.utils.env_checker import check_env
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    sb3_check = pytest.importorskip("stable_baselines3.common.env_checker").check_env
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        e = gym.make("NaoWalkResidual-v0")
        check_env(e.unwrapped, skip_render_check=True)  # "human" needs a display
        sb3_check(e.unwrapped, warn=True)
        e.close()
        for mode in ("rgb_array", "rgb_array_list"):
            r = gym.make("NaoWalkResidual-v0", render_mode=mode, render_width=32, render_height=24)
            r.reset(seed=0)
            env_render_passive_checker(r.unwrapped)
            r.close()
    ours = [
        str(w.message)
        for w in caught
        if any(s in w.filename for s in ("gymnasium", "stable_baselines3", "nao_walk"))
        and "is out of date" not in str(w.message)  # v0 is superseded by v1
    ]
    assert not ours


def test_render_modes():
    e = gym.make(
        "NaoWalkResidual-v0",
        trial_seconds=0.4,
        render_mode="rgb_array",
        render_width=64,
        render_height=48,
    )
    e.reset(seed=0)
    frame = e.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    e.close()
    e = gym.make(
        "NaoWalkResidual-v0",
        trial_seconds=0.4,
        render_mode="rgb_array_list",
        render_width=64,
        render_height=48,
    )
    _episode(e, 0)
    # first frame plus one per 1/render_fps s of the trial, as NaoWalk-v0
    assert len(e.render()) == 1 + int(0.4 * e.metadata["render_fps"])
    e.close()
