"""``T1Walk-v0``: the Booster T1 of rcssservermj in-process, through the public API."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env  # noqa: F401 (registers the envs)
from nao_walk_env.robots import T1

pytest.importorskip("rcsssmj", reason="the league extra: pip install 'nao-walk[league]'")


def _ours(caught) -> list[str]:
    return [
        str(w.message)
        for w in caught
        if any(s in w.filename for s in ("gymnasium", "stable_baselines3", "nao_walk"))
    ]


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["T1Walk-v0", "T1Walk-v1", "T1Walk-v2"])
def test_gymnasium_and_sb3_check_env_at_default_kwargs(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    e = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e.unwrapped, skip_render_check=True)
        sb3_check_env(e.unwrapped, warn=True)
    e.close()
    assert not _ours(caught)


def test_the_t1_env_has_the_t1s_spaces_and_defaults():
    e = gym.make("T1Walk-v0", trial_seconds=0.2)
    u = e.unwrapped
    assert e.observation_space.shape == (T1.n_joints + 10,) and e.action_space.shape == (17,)
    assert u.engine == "mujoco" and u.torque_limit is None and u.fall_height == T1.fall_height
    assert "foot" not in u.keywords
    assert np.array_equal(u.param_bounds[1], T1.param_bounds[1])
    assert u.sim.torque.max() == 60.0 and u.sim.torque.min() == 7.0  # the joints' own ranges
    e.close()
    with pytest.raises(ValueError, match="engine must be"):
        gym.make("T1Walk-v0", engine="pybullet")
    with pytest.raises(TypeError, match="foot"):
        gym.make("T1Walk-v0", foot="2008")


def test_a_t1_trial_is_deterministic_and_its_terms_sum_to_the_reward():
    e = gym.make("T1Walk-v0", trial_seconds=2.0, push_count=1, push_impulse=5.0)
    a = np.full(17, 0.1, dtype=np.float32)
    out = []
    for _ in range(2):
        obs, _ = e.reset(seed=7)
        obs2, r, term, _, info = e.step(a)
        out.append((obs.tobytes(), obs2.tobytes(), r))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert term and r == pytest.approx(sum(terms))
    assert out[0] == out[1]
    e.close()


def test_the_t1_stands_at_the_start_on_both_feet():
    # the server's perception: both soles within the touch height; exact: the weight on them
    for perception in ("server", "exact"):
        e = gym.make("T1Walk-v0", trial_seconds=0.2, reset_noise=0.0,
                     engine_settings={"perception": perception})  # fmt: skip
        e.reset(seed=0)
        sim = e.unwrapped.sim
        pos, _, lin, _ = sim.base()
        left, right, other = sim.contacts()
        weight = 9.81 * sum(sim.nominal_mass)
        assert not other
        if perception == "server":
            assert (left, right) == (1.0, 1.0)
        else:
            assert left + right == pytest.approx(weight, rel=0.05)
        assert pos[2] > T1.fall_height + 0.1 and max(abs(v) for v in lin) < 0.05
        e.close()
    with pytest.raises(ValueError, match="perception must be"):
        gym.make("T1Walk-v0", engine_settings={"perception": "psychic"})


def test_rough_floors_and_frames():
    e = gym.make(
        "T1Walk-v0", trial_seconds=0.1, terrain="rough", render_mode="rgb_array",
        render_width=32, render_height=24,
    )
    _, info = e.reset(seed=3)
    assert info["physics"]["terrain_floor"] is not None
    assert e.render().shape == (24, 32, 3)
    e.close()


@pytest.mark.slow
def test_the_k1_through_the_same_seam_passes_the_checkers_and_stands():
    from gymnasium.utils.env_checker import check_env

    from nao_walk_env.robots import K1

    e = gym.make("K1Walk-v0")  # default kwargs
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e.unwrapped, skip_render_check=True)
    assert not _ours(caught)
    e.reset(seed=0)
    sim = e.unwrapped.sim
    left, right, other = sim.contacts()
    assert e.observation_space.shape == (K1.n_joints + 10,) and K1.n_joints == 22
    assert left > 0 and right > 0 and not other and sim.base()[0][2] > K1.fall_height + 0.1
    e.close()


def test_make_vec_and_randomized_physics():
    envs = gym.make_vec("T1Walk-v0", num_envs=2, vectorization_mode="sync", trial_seconds=0.2,
                        randomize_friction=(0.6, 1.2), randomize_mass=(0.9, 1.1))  # fmt: skip
    obs, info = envs.reset(seed=[1, 2])
    assert obs.shape == (2, T1.n_joints + 10)
    _, rewards, terms, _, infos = envs.step(np.zeros((2, 17), dtype=np.float32))
    assert terms.all() and np.isfinite(rewards).all()
    frictions = info["physics"]["friction"]
    assert frictions[0] != frictions[1] and 0.6 <= min(frictions) <= max(frictions) <= 1.2
    envs.close()


def _trial(env_id: str, **kw) -> tuple:
    e = gym.make(env_id, trial_seconds=1.0, **kw)
    obs0, _ = e.reset(seed=3)
    obs, r, term, trunc, info = e.step(np.full(17, 0.1, dtype=np.float32))
    e.close()
    return obs0.tobytes(), obs.tobytes(), r, info["fell"], info["forward_distance_m"]


def test_v1_is_v0_with_commands_one_cycle_late_bit_for_bit():
    v1 = _trial("T1Walk-v1")
    assert v1 == _trial("T1Walk-v0", engine_settings={"command_delay": 1})
    # the delay changes the trial; an explicit setting overrides the version's
    v0 = _trial("T1Walk-v0")
    assert v1[1:] != v0[1:]
    assert _trial("T1Walk-v1", engine_settings={"command_delay": 0}) == v0
    assert gym.make("T1Walk-v1").unwrapped.sim._delay == 1


def test_v2_is_v0_with_the_delay_and_the_motor_pd_bit_for_bit():
    v2 = _trial("T1Walk-v2")
    assert v2 == _trial("T1Walk-v0", engine_settings={"command_delay": 1, "motor": "pd"})
    assert v2[1:] != _trial("T1Walk-v1")[1:]
    sim = gym.make("T1Walk-v2").unwrapped.sim
    assert sim.motor == "pd" and sim._delay == 1


@pytest.mark.parametrize("engine", ["pybullet", "mujoco", "ode"])
def test_target_lookahead_is_off_at_zero_and_acts_on_every_nao_engine(engine):
    base = _trial("NaoWalk-v1", engine=engine)
    assert _trial("NaoWalk-v1", engine=engine, target_lookahead=0.0) == base
    assert _trial("NaoWalk-v1", engine=engine, target_lookahead=0.5)[1:] != base[1:]


def test_the_server_backend_takes_only_a_command_delay_of_0_or_1():
    from nao_walk_env.sim.league_server import ServerSim

    for bad in ({"command_delay": 2}, {"command_delay": True}, {"motor_kv": 3.0}):
        with pytest.raises(ValueError, match="command_delay"):
            ServerSim(settings=bad)
