"""``engine_settings``: the fast engines' opt-in calibration settings, each shown to act.

Off by default (the engines as tuned before, bit for bit); the calibration study
(``experiments/calibration.py``) chooses among them against ODE.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env
from nao_walk_env import GAITS
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.sim import make_sim

SHOULDER = JOINT_NAMES.index("laj1")


@pytest.fixture(params=["pybullet", "mujoco"])
def engine(request) -> str:
    if request.param == "mujoco":
        pytest.importorskip("mujoco")
    return request.param


def test_unknown_or_bad_settings_are_one_clear_error(engine):
    assert nao_walk_env
    with pytest.raises(ValueError, match="unknown .* settings.*command_delay"):
        gym.make("NaoWalk-v1", engine=engine, engine_settings={"stiffness": 1.0})
    with pytest.raises(ValueError, match="command_delay 0 or 1"):
        gym.make("NaoWalk-v1", engine=engine, engine_settings={"command_delay": 2})
    with pytest.raises(ValueError, match="engine_settings"):
        gym.make("NaoWalk-v1", engine=engine, engine_settings=[("command_delay", 1)])


def test_no_settings_is_the_engine_as_before(engine):
    rewards = []
    for settings in (None, {}):
        env = gym.make("NaoWalk-v1", engine=engine, engine_settings=settings, trial_seconds=2.0)
        env.reset(seed=3)
        rewards.append(env.step(GAITS["default"])[1])
        env.close()
    assert rewards[0] == rewards[1]


def test_the_delay_makes_a_command_act_one_cycle_late(engine):
    rates = {}
    for delay in (0, 1):
        sim = make_sim(engine, self_collision=False, settings={"command_delay": delay})
        sim.restore()
        seen = []
        for cycle in range(3):
            u = np.zeros(len(JOINT_NAMES))
            u[SHOULDER] = 2.0 if cycle >= 1 else 0.0
            sim.command(u)
            sim.advance()
            seen.append(sim.joint_states()[1][SHOULDER])
        sim.close()
        rates[delay] = seen
    assert abs(rates[0][1]) > 1.0 and abs(rates[1][1]) < 0.2  # not yet with the delay
    assert abs(rates[1][2]) > 1.0


def test_contact_settings_reach_the_engine(engine):
    if engine == "pybullet":
        import pybullet as p

        sim = make_sim(
            engine,
            self_collision=False,
            settings={"contact_stiffness": 2e5, "contact_damping": 6e3, "solver": "dantzig"},
        )
        info = p.getDynamicsInfo(sim.robot, sim.foot_ids[0], physicsClientId=sim.cid)
        assert (info[9], info[8]) == (2e5, 6e3)  # contact stiffness, contact damping
    else:
        sim = make_sim(engine, settings={"solref": [0.01, 1.0], "solimp": [0.99, 0.999, 0.001]})
        assert np.all(sim.m.geom_solref == [0.01, 1.0])
        assert np.allclose(sim.m.geom_solimp[:, :3], [0.99, 0.999, 0.001])
    sim.close()
