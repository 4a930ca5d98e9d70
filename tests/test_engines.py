"""The three engines behind the same envs: contract, determinism, walking, every env feature.

Parametrized over ``engine``; the MuJoCo cases skip (with the reason) only when
the ``mujoco`` extra is absent, the ODE cases only when ``nao_walk_env._ode`` was
not built (no ``libode-dev``). CI installs both, and checks the build, so there
they run.
"""

from __future__ import annotations

import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env
from nao_walk_env import DEFAULT_ACTION, GAITS
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.robots import NAO
from nao_walk_env.sim import binding, check_engine

ENGINE_NAMES = NAO.engines  # the engines that have the Nao's model
ARM_ROLLS = [JOINT_NAMES.index(n) for n in ("laj2", "raj2")]


def _needs(engine: str) -> None:
    if engine == "mujoco":
        pytest.importorskip("mujoco", reason="the mujoco extra is not installed")
    if engine == "ode":
        pytest.importorskip("nao_walk_env._ode", reason="ODE not built (apt-get libode-dev)")


@pytest.fixture(params=ENGINE_NAMES)
def engine(request) -> str:
    _needs(request.param)
    return request.param


def _our_warnings(caught) -> list[str]:
    return [
        str(w.message)
        for w in caught
        if any(s in w.filename for s in ("gymnasium", "stable_baselines3", "nao_walk"))
    ]


def _trial(env, seed, action=DEFAULT_ACTION):
    obs0, info0 = env.reset(seed=seed)
    obs, reward, term, trunc, info = env.step(action)
    return obs0, info0, obs, reward, info


def _same(a, b) -> None:
    """Bit for bit: observations, rewards and every info entry."""
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            assert x.tobytes() == y.tobytes()
        else:
            assert x == y


# -- the env contract -------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["NaoWalk-v1", "NaoWalkResidual-v1"])
def test_gymnasium_check_env_at_default_kwargs(engine, env_id):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        e = gym.make(env_id, engine=engine)
        check_env(e.unwrapped, skip_render_check=True)
        e.close()
    assert not _our_warnings(caught)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["NaoWalk-v1", "NaoWalkResidual-v1"])
def test_sb3_check_env_at_default_kwargs(engine, env_id):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    e = gym.make(env_id, engine=engine).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e, warn=True)
    e.close()
    assert not _our_warnings(caught)


def test_unknown_engine_names_the_known_ones():
    with pytest.raises(ValueError, match="pybullet.*mujoco.*ode"):
        gym.make("NaoWalk-v1", engine="bullet")
    with pytest.raises(ValueError, match="unknown engine"):
        check_engine(None)


def test_missing_mujoco_is_one_clear_error(monkeypatch):
    monkeypatch.delitem(sys.modules, "nao_walk_env.sim.mujoco_sim", raising=False)
    monkeypatch.setitem(sys.modules, "mujoco", None)  # as if not installed
    with pytest.raises(ImportError, match=r"pip install 'nao-walk\[mujoco\]'"):
        binding("mujoco")
    with pytest.raises(ImportError, match="nao-walk"):
        gym.make("NaoWalk-v1", engine="mujoco")


# -- determinism ------------------------------------------------------------------------


@pytest.mark.slow
def test_same_seed_same_trial_bit_for_bit_with_every_draw(engine):
    """Rough per-reset floors, reset noise, pushes, randomized physics: same seed, same bits."""
    kw = dict(
        engine=engine,
        terrain="rough",
        terrain_amplitude=0.01,
        reset_noise=0.03,
        push_impulse=0.5,
        push_count=2,
        randomize_friction=(0.6, 1.2),
        randomize_torque=(7.0, 13.0),
        randomize_mass=(0.9, 1.1),
        trial_seconds=4.0,
    )
    env = gym.make("NaoWalk-v1", **kw)
    a = _trial(env, 7)
    _trial(env, 8)  # another trial in between changes nothing
    b = _trial(env, 7)
    env.close()
    other = gym.make("NaoWalk-v1", **kw)  # nor does a fresh env
    c = _trial(other, 7)
    other.close()
    _same(a, b)
    _same(a, c)
    assert a[4]["physics"]["terrain_floor"] is not None


def test_reset_draws_do_not_depend_on_the_engine():
    """The per-reset draws come from the reset seed alone: every engine walks the same ones."""
    for e in ENGINE_NAMES:
        _needs(e)
    kw = dict(randomize_friction=(0.6, 1.2), randomize_torque=(7.0, 13.0), trial_seconds=2.0)
    kw |= dict(terrain="rough", randomize_mass=(0.9, 1.1), push_impulse=0.5, push_count=1)
    draws = []
    for engine in ENGINE_NAMES:
        env = gym.make("NaoWalk-v1", engine=engine, **kw)
        draws.append([env.reset(seed=s)[1]["physics"] for s in range(5)])
        env.close()
    assert draws[0] == draws[1] == draws[2]


# -- walking ----------------------------------------------------------------------------


#: Shipped gaits that walk each engine's flat ground at these resets without a fall, and
#: how far at least (m). The gaits were searched on PyBullet: on ODE (SimSpark's physics)
#: on the claim sets' flat floors ``default`` falls in 3 of 60 resets, ``fast`` in 4,
#: ``rough`` in none (docs/results/cards-ode/cards.md).
WALKING = {
    "pybullet": (("default", 2.5), ("fast", 2.5)),
    "mujoco": (("default", 2.5), ("fast", 2.5)),
    "ode": (("default", 2.5), ("rough", 1.5)),
}


@pytest.mark.slow
@pytest.mark.parametrize("which", [0, 1])
def test_shipped_gaits_walk_on_flat_ground(engine, which):
    gait, distance = WALKING[engine][which]
    env = gym.make("NaoWalk-v1", engine=engine)
    for seed in range(3):
        *_, info = _trial(env, seed, GAITS[gait])
        assert not info["fell"], (gait, seed)
        assert info["forward_distance_m"] > distance, (gait, seed, info["forward_distance_m"])
    env.close()


def test_a_bad_gait_falls_and_the_fall_rules_fire(engine):
    env = gym.make("NaoWalk-v1", engine=engine, trial_seconds=4.0)
    *_, info = _trial(env, 0, np.ones(17, dtype=np.float32))
    env.close()
    assert info["fell"] and 0 < info["fall_time_s"] < 4.0
    assert not info["physics_blowup"]


def test_a_blowup_is_reported(engine):
    """An absurd push makes the engine diverge; the trial ends with the last finite position."""
    env = gym.make("NaoWalk-v1", engine=engine, push_impulse=1e4, push_count=1)
    *_, reward, info = _trial(env, 0)
    env.close()
    assert info["physics_blowup"] and info["fell"]
    assert np.isfinite(reward) and np.isfinite(info["forward_distance_m"])


# -- the robot at rest ------------------------------------------------------------------


@pytest.mark.parametrize("env_id", ["NaoWalk-v0", "NaoWalk-v1"])
def test_arms_clamp_the_thighs_only_in_v0(engine, env_id):
    """v0 keeps 0.1's self-collision (arms pressed on thighs, shoulder roll saturated);
    v1 has SimSpark's none: no self-contact, the arm motors idle after reset.
    ODE is SimSpark's physics: v0's self-collision on it is one clear error."""
    if engine == "ode" and env_id == "NaoWalk-v0":
        with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="collides none"):
            gym.make(env_id, engine=engine)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # v0 is out of date
        env = gym.make(env_id, engine=engine)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    contacts, torques = sim.self_contacts(), sim.motor_torques()
    env.close()
    if env_id == "NaoWalk-v0":
        pairs = {frozenset(c[:2]) for c in contacts}
        assert {frozenset(("l_lowerarm", "l_thigh")), frozenset(("r_lowerarm", "r_thigh"))} <= pairs
        assert np.abs(torques[ARM_ROLLS]).max() > 8.0
    else:
        assert contacts == []
        assert np.abs(torques[ARM_ROLLS]).max() < 1.0


def test_touch_sensors_carry_the_weight_at_rest(engine):
    env = gym.make("NaoWalk-v1", engine=engine, reset_noise=0.0)
    env.reset(seed=0)
    fl, fr, other = env.unwrapped.sim.contacts()
    mass = sum(env.unwrapped.sim.nominal_mass)
    env.close()
    assert not other
    assert fl > 5 and fr > 5
    assert abs(fl + fr - mass * 9.81) < 0.15 * mass * 9.81


def test_randomized_physics_reach_the_engine(engine):
    env = gym.make("NaoWalk-v1", engine=engine, randomize_torque=(7.0, 13.0), trial_seconds=0.1)
    _, info = env.reset(seed=3)
    sim = env.unwrapped.sim
    assert np.allclose(sim.torque, info["physics"]["torque_limit"])
    if engine == "mujoco":
        assert np.allclose(sim.m.actuator_forcerange[:, 1], info["physics"]["torque_limit"])
    env.close()


# -- the floors -------------------------------------------------------------------------


def _heights(sim, xy: np.ndarray) -> np.ndarray:
    """The ground's height under each point, by a ray from 1 m down (the robot moved away)."""
    if sim.engine == "pybullet":
        import pybullet as p

        p.resetBasePositionAndOrientation(
            sim.robot, [500, 500, 5], [0, 0, 0, 1], physicsClientId=sim.cid
        )
        starts = [[x, y, 1.0] for x, y in xy]
        ends = [[x, y, -1.0] for x, y in xy]
        hits = p.rayTestBatch(starts, ends, physicsClientId=sim.cid)
        return np.array([h[3][2] for h in hits])
    if sim.engine == "ode":
        return np.array([sim.w.ground_height(float(x), float(y)) for x, y in xy])
    import mujoco

    sim.d.qpos[:3] = (500, 500, 5)
    mujoco.mj_forward(sim.m, sim.d)
    out, gid = [], np.zeros(1, dtype=np.int32)
    for x, y in xy:
        dist = mujoco.mj_ray(
            sim.m, sim.d, np.array([x, y, 1.0]), np.array([0, 0, -1.0]), None, 1, -1, gid
        )
        out.append(1.0 - dist)
    return np.array(out)


@pytest.mark.parametrize("terrain_seed", [None, 5])
def test_every_engine_walks_the_same_rough_floor(terrain_seed):
    """Same reset seed, same floor: the grid heights agree (float32), the surfaces closely."""
    for e in ENGINE_NAMES:
        _needs(e)
    rng = np.random.default_rng(0)
    # grid vertices of the walked area (both fields have an even number of grid points per
    # side, centred, and shift by whole cells: vertices at odd multiples of 2.5 cm) and cell centres
    vertices = np.stack([rng.integers(-40, 120, 40), rng.integers(-50, 50, 40)], axis=1) * 0.05
    vertices += 0.025
    centres = vertices + 0.025
    kw = dict(terrain="rough", terrain_amplitude=0.02, terrain_seed=terrain_seed, trial_seconds=0.1)
    heights, floors = {}, {}
    for engine in ENGINE_NAMES:
        env = gym.make("NaoWalk-v1", engine=engine, **kw)
        _, info = env.reset(seed=11)
        # the floor drawn; friction is the engine's own (ODE's None: no Coulomb limit)
        floors[engine] = {k: v for k, v in info["physics"].items() if k != "friction"}
        heights[engine] = (
            _heights(env.unwrapped.sim, vertices),
            _heights(env.unwrapped.sim, centres),
        )
        env.close()
    pb_v, pb_c = heights["pybullet"]
    for other in ("mujoco", "ode"):
        assert floors["pybullet"] == floors[other]
        o_v, o_c = heights[other]
        assert np.abs(pb_v - o_v).max() < 1e-5, other  # the same data at the vertices
        # inside a cell the engines may split it along different diagonals
        assert np.abs(pb_c - o_c).max() < 0.02, other
        assert np.abs(pb_c - o_c).mean() < 0.005, other


# -- the other envs and wrappers --------------------------------------------------------


@pytest.mark.slow
def test_residual_zero_action_is_the_one_step_trial(engine):
    kw = dict(
        engine=engine, terrain="rough", terrain_amplitude=0.01, push_impulse=0.5, push_count=1
    )
    one = gym.make("NaoWalk-v1", **kw)
    *_, reward, info = _trial(one, 4, GAITS["default"])
    one.close()
    env = gym.make("NaoWalkResidual-v1", **kw)
    env.reset(seed=4)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    done, last = False, {}
    while not done:
        _, _, term, trunc, last = env.step(zero)
        done = term or trunc
    env.close()
    assert last["trial_reward"] == reward
    assert last["forward_distance_m"] == info["forward_distance_m"]


def test_stride_reflex_runs_on_rough_floors(engine):
    env = gym.make(
        "NaoWalk-v1",
        engine=engine,
        terrain="rough",
        terrain_amplitude=0.01,
        reflex_threshold=0.05,
        reflex_landing_window=(0.45, 1.5),
        trial_seconds=4.0,
    )
    *_, info = _trial(env, 2)
    env.close()
    assert {"reflex_fired", "reflex_time_s", "reflex_by_landing"} <= set(info)


def test_mixed_flat_and_rough_resets(engine):
    env = gym.make(
        "NaoWalk-v1", engine=engine, terrain="rough", rough_fraction=0.5, trial_seconds=2.0
    )
    kinds = set()
    for seed in range(8):
        *_, info = _trial(env, seed)
        kinds.add(info["physics"]["terrain_rough"])
        assert not info["fell"]
    env.close()
    assert kinds == {True, False}


def test_make_vec(engine):
    envs = gym.make_vec(
        "NaoWalk-v1", num_envs=2, vectorization_mode="sync", engine=engine, trial_seconds=1.0
    )
    envs.reset(seed=0)
    _, reward, term, _, _ = envs.step(np.stack([DEFAULT_ACTION] * 2))
    envs.close()
    assert term.all() and np.isfinite(reward).all()


@pytest.mark.parametrize("mode", ["rgb_array", "rgb_array_list"])
def test_headless_render_modes(engine, mode):
    env = gym.make(
        "NaoWalk-v1",
        engine=engine,
        render_mode=mode,
        trial_seconds=0.2,
        render_width=64,
        render_height=48,
    )
    env.reset(seed=0)
    env.step(DEFAULT_ACTION)
    out = env.render()
    env.close()
    frames = out if mode == "rgb_array_list" else [out]
    assert frames and all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    assert frames[-1].std() > 5  # a picture, not a blank buffer


def test_engine_is_a_registered_env_keyword():
    assert nao_walk_env  # registered on import
    spec = gym.spec("NaoWalk-v1")
    env = gym.make(spec.id)
    assert env.unwrapped.engine == "pybullet" and env.unwrapped.sim.engine == "pybullet"
    env.close()
