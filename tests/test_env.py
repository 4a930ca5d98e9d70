"""NaoWalk-v0 through the public Gymnasium API."""

from __future__ import annotations

import itertools
import math
import warnings

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from conftest import gait_v0_action

import nao_walk_env
from nao_walk_env.ik import ANKLE_TO_SOLE, leg_ik
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.robots import stance_pose

SHORT = {"trial_seconds": 0.4}
INFO_KEYS = {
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
    "mean_forward_speed_mps",
    "final_stride_m",
    "reward_forward",
    "reward_drift",
    "reward_gyro",
    "reward_fall",
    "action_clipped",
    "physics",
}


@pytest.fixture(scope="module")
def env():
    e = gym.make("NaoWalk-v0", **SHORT)
    yield e
    e.close()


def test_make_by_both_ids():
    for env_id in ("NaoWalk-v0", "nao_walk_env:NaoWalk-v0"):
        e = gym.make(env_id, trial_seconds=0.1)
        assert e.action_space == gym.spaces.Box(-1, 1, (17,), np.float32)
        e.close()


def _our_warnings(caught) -> list[str]:
    """Warnings of Gymnasium, SB3 or ours, but Gymnasium's note that v0 is superseded by v1."""
    return [
        str(w.message)
        for w in caught
        if any(s in w.filename for s in ("gymnasium", "stable_baselines3", "nao_walk"))
        and "is out of date" not in str(w.message)
    ]


@pytest.mark.slow
def test_gymnasium_check_env_at_default_kwargs_without_warnings():
    from gymnasium.utils.env_checker import check_env
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    e = gym.make("NaoWalk-v0")  # default kwargs: full 10 s trials, no wall_time_s
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # the render check would open the "human" GUI, which needs a display;
        # the headless modes are checked below with the passive render checker
        check_env(e.unwrapped, skip_render_check=True)
        for mode in ("rgb_array", "rgb_array_list"):
            r = gym.make(
                "NaoWalk-v0", trial_seconds=0.2, render_mode=mode, render_width=32, render_height=24
            )
            r.reset(seed=0)
            env_render_passive_checker(r.unwrapped)
            r.close()
    e.close()
    assert not _our_warnings(caught)


@pytest.mark.slow
def test_sb3_check_env_at_default_kwargs():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    e = gym.make("NaoWalk-v0").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e, warn=True)
    e.close()
    assert not _our_warnings(caught)


def test_wall_time_is_opt_in():
    e = gym.make("NaoWalk-v0", trial_seconds=0.1)
    e.reset(seed=0)
    assert "wall_time_s" not in e.step(nao_walk_env.DEFAULT_ACTION)[4]
    e.close()
    e = gym.make("NaoWalk-v0", trial_seconds=0.1, info_wall_time=True)
    e.reset(seed=0)
    assert e.step(nao_walk_env.DEFAULT_ACTION)[4]["wall_time_s"] > 0
    e.close()


def test_one_step_episode_info_and_reward_terms(env):
    obs, info0 = env.reset(seed=3)
    assert obs in env.observation_space
    obs, reward, terminated, truncated, info = env.step(nao_walk_env.DEFAULT_ACTION)
    assert terminated is True and truncated is False
    assert isinstance(reward, float) and math.isfinite(reward)
    assert INFO_KEYS <= set(info)
    terms = [v for k, v in info.items() if k.startswith("reward_")]
    assert len(terms) == 4
    assert reward == sum(terms)
    assert info["reward_forward"] == info["forward_distance_m"]
    assert info["reward_drift"] <= 0 and info["reward_gyro"] <= 0
    assert info["sim_time_s"] == pytest.approx(0.4)
    assert obs in env.observation_space
    with pytest.raises(RuntimeError, match="reset"):
        env.step(nao_walk_env.DEFAULT_ACTION)


def _strip(info: dict) -> dict:
    return {k: v for k, v in info.items() if k != "wall_time_s"}


def test_same_seed_same_action_is_bit_identical(env):
    rng = np.random.default_rng(0)
    action = rng.uniform(-1, 1, 17).astype(np.float32)
    results = []
    for _ in range(2):
        obs0, _ = env.reset(seed=11)
        obs, r, *_, info = env.step(action)
        results.append((obs0, obs, r, _strip(info)))
    # a fresh env (fresh PyBullet client) gives the same bits as a reused one
    fresh = gym.make("NaoWalk-v0", **SHORT)
    obs0, _ = fresh.reset(seed=11)
    obs, r, *_, info = fresh.step(action)
    fresh.close()
    results.append((obs0, obs, r, _strip(info)))
    for other in results[1:]:
        assert np.array_equal(results[0][0], other[0])
        assert np.array_equal(results[0][1], other[1])
        assert results[0][2] == other[2]
        assert results[0][3] == other[3]


def test_reset_noise_depends_on_seed(env):
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    assert not np.array_equal(a, b)
    quiet = gym.make("NaoWalk-v0", reset_noise=0.0, **SHORT)
    c, _ = quiet.reset(seed=1)
    d, _ = quiet.reset(seed=2)
    quiet.close()
    assert np.array_equal(c, d)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_names_the_parameter(env, bad):
    env.reset(seed=0)
    a = np.array(nao_walk_env.DEFAULT_ACTION, dtype=np.float32)
    a[3] = bad
    with pytest.raises(ValueError, match="'H'"):
        env.step(a)


@pytest.mark.parametrize("shape", [(16,), (18,), (1, 17), ()])
def test_wrong_shape_raises(env, shape):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(shape, dtype=np.float32))


def test_out_of_range_is_clipped_and_reported(env):
    env.reset(seed=0)
    a = np.array(nao_walk_env.DEFAULT_ACTION)
    _, r_in, *_, info_in = env.step(a)
    assert info_in["action_clipped"] is False
    env.reset(seed=0)
    a2 = a.copy()
    a2[0] = 5.0
    _, r_out, *_, info_out = env.step(a2)
    env.reset(seed=0)
    a3 = a.copy()
    a3[0] = 1.0
    _, r_edge, *_, info_edge = env.step(a3)
    assert info_out["action_clipped"] is True
    assert r_out == r_edge  # clipped to the bound exactly


@pytest.mark.parametrize(
    "kwargs",
    [
        {"terrain": "lava"},
        {"trial_seconds": -1.0},
        {"trial_seconds": 0.0},
        {"control_dt": float("nan")},
        {"physics_substeps": 0},
        {"torque_limit": 0.0},
        {"reset_noise": -0.1},
        {"randomize_friction": (1.0, 0.5)},
        {"randomize_mass": (0.0, 1.0)},
        {"render_mode": "ascii"},
    ],
)
def test_bad_keyword_values_fail_at_construction(kwargs):
    with pytest.raises(ValueError):
        gym.make("NaoWalk-v0", **kwargs)


def test_physics_blowup_is_a_fall_with_finite_reward():
    # a 0.2 s physics step with huge torques and one solver iteration explodes
    e = gym.make(
        "NaoWalk-v0",
        trial_seconds=5.0,
        control_dt=0.2,
        physics_substeps=1,
        solver_iterations=1,
        torque_limit=1e4,
        fall_penalty=2.0,
    )
    e.reset(seed=0)
    _, r, *_, info = e.step(np.ones(17, dtype=np.float32))
    e.close()
    assert info["fell"] is True
    assert info["reward_fall"] == -2.0
    assert math.isfinite(r)
    assert all(math.isfinite(v) for v in (info["forward_distance_m"], info["sideways_drift_m"]))


def test_ablations_change_the_controller():
    kw = {"trial_seconds": 1.0, "reset_noise": 0.0}
    a = nao_walk_env.DEFAULT_ACTION
    alpha_max = nao_walk_env.DEFAULT_GAIT["alpha_max"]
    out = {}
    for name, extra in {
        "full": {},
        "no_stride": {"stride_update": False},
        "no_touch": {"touch_feedback": False},
    }.items():
        e = gym.make("NaoWalk-v0", **kw, **extra)
        e.reset(seed=0)
        out[name] = e.step(a)[4]
        e.close()
    assert out["no_stride"]["final_stride_m"] == pytest.approx(alpha_max)
    assert out["full"]["final_stride_m"] <= alpha_max
    assert _strip(out["no_touch"]) != _strip(out["full"])


def test_terrain_pushes_and_randomized_physics_run_and_matter():
    a = nao_walk_env.DEFAULT_ACTION
    base = {"trial_seconds": 2.0, "reset_noise": 0.0}

    def run(**kw):
        e = gym.make("NaoWalk-v0", **base, **kw)
        e.reset(seed=5)
        info = e.step(a)[4]
        e.close()
        return info

    flat = run()
    rough = run(terrain="rough", terrain_amplitude=0.01)
    pushed = run(push_impulse=1.0, push_count=2)
    random_phys = run(
        randomize_friction=(0.4, 0.8), randomize_torque=(4.0, 6.0), randomize_mass=(0.8, 1.2)
    )
    for other in (rough, pushed, random_phys):
        assert other["forward_distance_m"] != flat["forward_distance_m"]
    assert 0.4 <= random_phys["physics"]["friction"] <= 0.8
    assert 4.0 <= random_phys["physics"]["torque_limit"] <= 6.0


def test_randomized_physics_drawn_from_the_reset_seed():
    e = gym.make("NaoWalk-v0", trial_seconds=0.1, randomize_friction=(0.3, 1.2))
    f1 = e.reset(seed=1)[1]["physics"]["friction"]
    f2 = e.reset(seed=2)[1]["physics"]["friction"]
    f1b = e.reset(seed=1)[1]["physics"]["friction"]
    e.close()
    assert f1 == f1b != f2


def test_render_modes():
    e = gym.make(
        "NaoWalk-v0", trial_seconds=0.4, render_mode="rgb_array", render_width=64, render_height=48
    )
    e.reset(seed=0)
    frame = e.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    e.close()
    e = gym.make(
        "NaoWalk-v0",
        trial_seconds=0.4,
        render_mode="rgb_array_list",
        render_width=64,
        render_height=48,
    )
    e.reset(seed=0)
    e.step(nao_walk_env.DEFAULT_ACTION)
    frames = e.render()
    # first frame plus one per 1/render_fps s of the trial
    assert len(frames) == 1 + int(0.4 * e.metadata["render_fps"])
    e.close()


def test_ik_matches_the_urdf_in_pybullet():
    """The IK's geometry and joint signs agree with the robot PyBullet simulates."""
    e = gym.make("NaoWalk-v0", trial_seconds=0.1)
    sim = e.unwrapped.sim
    c = sim.cid
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    rng = np.random.default_rng(0)
    for _ in range(20):
        x, y, z = rng.uniform([-0.06, -0.03, -0.21], [0.06, 0.03, -0.15])
        (roll, pitch, knee, ankle, aroll), _ = leg_ik(x, y, z)
        q = stance_pose(0.25)
        for name, v in zip(
            ("llj2", "llj3", "llj4", "llj5", "llj6"), (roll, pitch, knee, ankle, aroll), strict=True
        ):
            q[idx[name]] = v
        sim.set_joint_angles(q)
        p.resetBasePositionAndOrientation(sim.robot, [0, 0, 1], [0, 0, 0, 1], physicsClientId=c)
        hip = np.array(p.getLinkState(sim.robot, sim.link_ids["l_hip2"], physicsClientId=c)[4])
        ankle_pos = np.array(
            p.getLinkState(sim.robot, sim.link_ids["l_ankle"], physicsClientId=c)[4]
        )
        foot = p.getLinkState(sim.robot, sim.link_ids["l_foot"], physicsClientId=c)[5]
        assert np.allclose(ankle_pos - hip, [x, y, z], atol=1e-5)
        _, _az = p.getMatrixFromQuaternion(foot)[2::3], None
        # the sole stays parallel to the torso (level here)
        rot = np.array(p.getMatrixFromQuaternion(foot)).reshape(3, 3)
        assert rot[2, 2] == pytest.approx(1.0, abs=1e-6)
    e.close()
    assert ANKLE_TO_SOLE == 0.05


#: (env, gait, drift bound in 10 s): the v1 default's claim-set mean |drift| is 0.32 m on
#: flat ground, single seeds reach 0.7 m
_DEFAULTS = [("NaoWalk-v1", "default", 1.0), ("NaoWalk-v0", "default-v0", 0.5)]


@pytest.mark.slow
@pytest.mark.parametrize("env_id,gait,drift", _DEFAULTS)
def test_default_gait_walks(env_id, gait, drift):
    """The shipped gait on its env: >= 3 m in 10 s, no fall, small drift, alternating steps."""
    e = gym.make(env_id)
    for seed in (0, 1, 2):
        e.reset(seed=seed)
        info = e.step(nao_walk_env.GAITS[gait])[4]
        assert info["fell"] is False, (seed, info)
        assert info["sim_time_s"] == pytest.approx(10.0)
        assert info["forward_distance_m"] >= 3.0, (seed, info)
        assert abs(info["sideways_drift_m"]) < drift, (seed, info)
        order = info["touchdown_order"]
        assert info["touchdowns_left"] >= 8 and info["touchdowns_right"] >= 8
        # real alternation: the feet land in turn (L R L R ...), allowing rare double taps
        same = sum(a == b for a, b in itertools.pairwise(order))
        assert same <= 0.1 * len(order), order
    e.close()


# -- regression: the trial loop's refactor (nao_walk_env.trial) changed no bit ---------------

#: Measured with the pre-refactor loop (commit 3ce430b): (kwargs, action, seed) ->
#: reward, forward, drift, gyro integral, touchdown order, fell, sim time.
_MIXED = {
    "trial_seconds": 2.0,
    "push_impulse": 1.0,
    "push_count": 2,
    "randomize_friction": (0.5, 1.0),
    "randomize_mass": (0.9, 1.1),
    "fall_penalty": 1.5,
    "c1": 0.5,
    "c2": 0.2,
}
_BLOWUP = {
    "trial_seconds": 5.0,
    "control_dt": 0.2,
    "physics_substeps": 1,
    "solver_iterations": 1,
    "torque_limit": 1e4,
    "fall_penalty": 2.0,
}
GOLDEN = [
    ({}, "rand0", 2, -0.3511985488150873, -0.24976219668953845, -0.07622409122592248,
     0.25212260899626365, "RRL", True, 0.9),
    ({"terrain": "rough", "terrain_seed": 0}, "default", 0, -0.06907028141747404,
     0.18239100821926937, -0.16181331342259622, 0.8964797621414718, "LRLRLL", True, 2.02),
    (_MIXED, "rand0", 1, -1.774475757418761, 0.014404126039558898, 0.2619472548387397,
     0.7895312801947505, "RRLRRLLRL", True, 1.7),
    (_MIXED, "default", 0, 0.24978847998696682, 0.45744251255062923, -0.005276893937673548,
     1.0250779279741282, "RLRLRLRL", False, 2.0),
    (_BLOWUP, "ones", 0, -2.616208051716729, 0.5161375654182712, 0.296442538199524,
     8.359030789354764, "", True, 0.2),
]  # fmt: skip
GOLDEN_FULL = (4.328010298226252, 0.492149389677876, 4.717260076108413, 3.3641349009375343)


def _golden_action(name: str) -> np.ndarray:
    if name == "default":  # the default gait the golden numbers were recorded with
        return gait_v0_action()
    if name == "ones":
        return np.ones(17, dtype=np.float32)
    rng = np.random.default_rng(2024)
    acts = [rng.uniform(-1, 1, 17).astype(np.float32) for _ in range(3)]
    return acts[int(name[-1])]


@pytest.mark.parametrize("case", GOLDEN, ids=lambda c: f"{c[1]}-{c[2]}-{sorted(c[0])[:2]}")
def test_trial_matches_the_pre_refactor_numbers(case):
    kwargs, action, seed, reward, fwd, drift, gyro, order, fell, sim_time = case
    e = gym.make("NaoWalk-v0", **kwargs)
    e.reset(seed=seed)
    _, r, *_, info = e.step(_golden_action(action))
    e.close()
    assert r == reward
    assert info["forward_distance_m"] == fwd
    assert info["sideways_drift_m"] == drift
    assert info["gyro_roll_integral_rad"] == gyro
    assert info["touchdown_order"] == order
    assert info["fell"] is fell
    assert info["sim_time_s"] == sim_time


@pytest.mark.slow
def test_full_default_trial_matches_the_pre_refactor_numbers():
    e = gym.make("NaoWalk-v0")
    e.reset(seed=0)
    _, r, *_, info = e.step(gait_v0_action())
    e.close()
    got = (info["forward_distance_m"], info["sideways_drift_m"], info["gyro_roll_integral_rad"], r)
    assert got == GOLDEN_FULL
    assert info["fell"] is False and info["sim_time_s"] == 10.0


# -- rough floors per reset ------------------------------------------------------------------


def _floor_heights(env) -> np.ndarray:
    """Ground heights under a grid of points near the start (ray tests)."""
    sim = env.unwrapped.sim
    xs, ys = np.meshgrid(np.linspace(0.3, 1.5, 9), np.linspace(-0.4, 0.4, 5))
    starts = [[x, y, 1.0] for x, y in zip(xs.ravel(), ys.ravel(), strict=True)]
    ends = [[x, y, -1.0] for x, y in zip(xs.ravel(), ys.ravel(), strict=True)]
    hits = p.rayTestBatch(starts, ends, physicsClientId=sim.cid)
    return np.array([h[3][2] for h in hits])


def test_rough_terrain_is_a_new_floor_per_reset_seed():
    kw = {"terrain": "rough", "trial_seconds": 0.6}
    e = gym.make("NaoWalk-v0", **kw)
    _, i1 = e.reset(seed=1)
    h1 = _floor_heights(e)
    r1 = e.step(nao_walk_env.DEFAULT_ACTION)
    _, i2 = e.reset(seed=2)
    h2 = _floor_heights(e)
    e.step(nao_walk_env.DEFAULT_ACTION)
    _, i1b = e.reset(seed=1)
    h1b = _floor_heights(e)
    r1b = e.step(nao_walk_env.DEFAULT_ACTION)
    e.close()
    assert i1["physics"]["terrain_seed"] is None
    assert i1["physics"]["terrain_floor"] != i2["physics"]["terrain_floor"]
    assert not np.array_equal(h1, h2)
    assert np.array_equal(h1, h1b) and i1 == i1b
    assert h1.max() <= 0.02 + 1e-9 and h1.min() >= -1e-9
    # same seed, same floor: a bit-identical trial, also in a fresh env
    fresh = gym.make("NaoWalk-v0", **kw)
    fresh.reset(seed=1)
    r1c = fresh.step(nao_walk_env.DEFAULT_ACTION)
    fresh.close()
    for other in (r1b, r1c):
        assert np.array_equal(r1[0], other[0]) and r1[1] == other[1] and r1[4] == other[4]


def test_int_terrain_seed_keeps_one_floor():
    e = gym.make("NaoWalk-v0", terrain="rough", terrain_seed=3, trial_seconds=0.1)
    _, i1 = e.reset(seed=1)
    h1 = _floor_heights(e)
    _, i2 = e.reset(seed=2)
    h2 = _floor_heights(e)
    e.close()
    assert np.array_equal(h1, h2)
    assert i1["physics"]["terrain_seed"] == i2["physics"]["terrain_seed"] == 3
    with pytest.raises(ValueError, match="terrain_seed"):
        gym.make("NaoWalk-v0", terrain="rough", terrain_seed=1.5)


@pytest.mark.slow
def test_rough_fraction_mixes_flat_resets_into_the_rough_floors():
    kw = {"terrain": "rough", "terrain_amplitude": 0.01}  # whole 10 s trials
    mixed = gym.make("NaoWalk-v0", rough_fraction=0.5, **kw)
    rough = gym.make("NaoWalk-v0", **kw)
    flat = gym.make("NaoWalk-v0")
    kinds = []
    try:
        for seed in range(10):
            mixed.reset(seed=seed)
            h = _floor_heights(mixed)
            got = mixed.step(nao_walk_env.GAITS["default-v0"])
            ph = got[4]["physics"]
            kinds.append(ph["terrain_rough"])
            if ph["terrain_rough"]:
                # the all-rough env's floor of this seed, bit for bit
                _, ir = rough.reset(seed=seed)
                assert ph["terrain_floor"] == ir["physics"]["terrain_floor"]
                assert np.array_equal(h, _floor_heights(rough))
                ref = rough.step(nao_walk_env.GAITS["default-v0"])
                assert got[1] == ref[1] and np.array_equal(got[0], ref[0])
                assert h.max() - h.min() > 0.005
            else:
                # flat ground at the pad's height, walked like the flat env's
                assert ph["terrain_floor"] is None and "terrain_offset_m" not in ph
                assert np.allclose(h, 0.01)
                flat.reset(seed=seed)
                ref = flat.step(nao_walk_env.GAITS["default-v0"])
                assert not got[4]["fell"] and not ref[4]["fell"]
                d, dref = got[4]["forward_distance_m"], ref[4]["forward_distance_m"]
                assert abs(d - dref) < 0.05 * dref, (d, dref)  # the flat env's 3.1 m
        assert 2 <= sum(kinds) <= 8  # about half rough
        # the same seed gives the same kind of floor and trial again
        mixed.reset(seed=0)
        again = mixed.step(nao_walk_env.GAITS["default-v0"])
        mixed.reset(seed=0)
        assert mixed.step(nao_walk_env.GAITS["default-v0"])[1] == again[1]
    finally:
        for e in (mixed, rough, flat):
            e.close()
    # 0 is all flat resets
    e = gym.make("NaoWalk-v0", rough_fraction=0.0, **kw)
    assert not any(e.reset(seed=s)[1]["physics"]["terrain_rough"] for s in range(5))
    e.close()
    for bad in (
        {"rough_fraction": 1.5, **kw},
        {"rough_fraction": -0.1, **kw},
        {"rough_fraction": True, **kw},
        {"rough_fraction": 0.5},  # flat terrain
        {"rough_fraction": 0.5, **kw, "terrain_seed": 3},  # one fixed floor
    ):
        with pytest.raises(ValueError, match="rough_fraction"):
            gym.make("NaoWalk-v0", **bad)
