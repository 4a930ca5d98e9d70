"""``T1Walk-v2``: the paper's PD run by the server's motors; ``target_lookahead``."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import nao_walk_env  # noqa: F401 (registers the envs)
from nao_walk_env.controller import CPGController
from nao_walk_env.lookahead import extrapolate
from nao_walk_env.params import decode
from nao_walk_env.pd import motor_pd_gains, pd_velocity
from nao_walk_env.robots import NAO, T1


def test_the_motor_pd_makes_the_velocity_servos_torque_within_the_speed_limit():
    rng = np.random.default_rng(0)
    n = 200
    q_t, q = rng.uniform(-0.05, 0.05, n), rng.uniform(-0.05, 0.05, n)
    rate, qd = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    p, d, kv = rng.uniform(5, 60, n), rng.uniform(0, 0.5, n), rng.uniform(0.5, 10, n)
    u = pd_velocity(q_t, q, rate, qd, p, d, max_speed=1e9)
    kp, kd, scale = motor_pd_gains(p, d, kv)
    np.testing.assert_allclose(kp * (q_t - q) + kd * (scale * rate - qd), kv * (u - qd),
                               rtol=1e-12, atol=1e-12)  # fmt: skip
    assert np.all(kd >= kv) and np.all((scale >= 0) & (scale < 1))


def test_extrapolate_carries_the_last_change_on_and_is_off_at_zero():
    t, t0 = [0.3, -0.2], [0.1, -0.1]
    assert extrapolate(t, None, 1.0) is t and extrapolate(t, t0, 0.0) is t
    np.testing.assert_allclose(extrapolate(t, t0, 1.0), [0.5, -0.3])
    np.testing.assert_allclose(extrapolate(t, t0, 0.5), [0.4, -0.25])


def _controllers(robot, **config):
    from nao_walk_env.config import ControllerConfig

    lo, hi = robot.param_bounds
    params = decode(np.full(17, 0.1), lo, hi)
    low, high = np.full(robot.n_joints, -3.0), np.full(robot.n_joints, 3.0)
    cfg = ControllerConfig(**config)
    return [CPGController(params, 0.02, low, high, cfg, robot=robot) for _ in range(2)]


@pytest.mark.parametrize("robot", [NAO, T1], ids=["nao", "t1"])
@pytest.mark.parametrize("lookahead", [0.0, 0.5])
def test_step_targets_are_the_targets_and_rates_step_list_commands(robot, lookahead):
    a, b = _controllers(robot, target_lookahead=lookahead)
    rng = np.random.default_rng(1)
    for k in range(40):
        q = rng.uniform(-0.1, 0.1, robot.n_joints).tolist()
        qd = rng.uniform(-1, 1, robot.n_joints).tolist()
        contact = (k % 10 < 5, k % 10 >= 5)
        u = a.step_list(q, qd, contact)
        q_t, rate = b.step_targets(q, qd, contact)
        want = pd_velocity(np.array(q_t), np.array(q), np.array(rate), np.array(qd),
                           a.p_gain, a.d_gain, a.max_speed)  # fmt: skip
        np.testing.assert_allclose(u, want, rtol=1e-12, atol=1e-12)
    assert a.touchdowns == b.touchdowns


def test_lookahead_zero_is_the_paper_controller_bit_for_bit():
    a, b = _controllers(T1)
    (c,) = _controllers(T1, target_lookahead=0.0)[:1]
    q, qd = [0.0] * T1.n_joints, [0.0] * T1.n_joints
    for k in range(20):
        contact = (k % 8 < 4, k % 8 >= 4)
        assert a.step_list(q, qd, contact) == c.step_list(q, qd, contact)


def test_the_league_sims_pd_command_is_the_servers_torque_law():
    from nao_walk_env.sim.league_sim import LeagueSim

    pytest.importorskip("rcsssmj")
    sim = LeagueSim(settings={"motor": "pd"})
    try:
        n = T1.n_joints
        rng = np.random.default_rng(2)
        q, qd = sim.joint_states()
        q_t, rate = q + rng.uniform(-0.05, 0.05, n), rng.uniform(-0.5, 0.5, n)
        kp, kd = rng.uniform(10, 300, n), rng.uniform(1, 10, n)
        sim.command_pd(q_t.tolist(), rate.tolist(), kp, kd)
        mujoco.mj_forward(sim.m, sim.d)
        q_now = sim.d.qpos[sim.m.jnt_qposadr[sim._jids]]
        qd_now = sim.d.qvel[sim.m.jnt_dofadr[sim._jids]]
        tau = np.clip(kp * (q_t - q_now) + kd * (rate - qd_now), -sim.torque, sim.torque)
        got = sim.d.qfrc_actuator[sim.m.jnt_dofadr[sim._jids]]
        np.testing.assert_allclose(got, tau, rtol=1e-9, atol=1e-9)
        # back to the velocity servo at the next velocity command, and at restore
        sim.command(np.zeros(n))
        assert not sim.m.actuator_gainprm[sim._pos_ids, 0].any()
        sim.command_pd(q_t.tolist(), rate.tolist(), kp, kd)
        sim.restore()
        assert not sim.m.actuator_gainprm[sim._pos_ids, 0].any()
        np.testing.assert_array_equal(sim.m.actuator_gainprm[sim._vel_ids, 0], sim.motor_kv)
    finally:
        sim.close()


def test_a_bad_motor_setting_is_refused_and_velocity_engines_have_no_pd_command():
    pytest.importorskip("rcsssmj")
    with pytest.raises(ValueError, match="motor must be 'velocity' or 'pd'"):
        gym.make("T1Walk-v2", engine_settings={"motor": "torque"})
    e = gym.make("NaoWalk-v0")
    with pytest.raises(NotImplementedError, match="velocity commands"):
        e.unwrapped.sim.command_pd([0.0], [0.0], np.zeros(1), np.zeros(1))
    e.close()


def test_the_agent_sends_the_pd_command_in_the_protocols_units():
    from nao_walk_env.sim.league_server import LeagueAgent

    agent = object.__new__(LeagueAgent)
    agent._effectors = ("he1", "he2")
    agent.command_pd([np.pi / 2, 0.0], [np.pi, -np.pi], [100.0, 2.5], [10.0, 1.0])
    assert agent.message == "(he1 90.0 180.0 100.0 10.0 0)(he2 0.0 -180.0 2.5 1.0 0)"


@pytest.mark.slow
def test_the_shipped_v0_gait_falls_a_cycle_late_and_walks_with_the_motor_pd():
    """The measurement behind ``T1Walk-v2``: ``T1Walk-v0``'s shipped gait falls with
    velocity servos a cycle late (``T1Walk-v1``: 0/20 validation episodes) and walks
    with the PD in the motors (``T1Walk-v2``, lookahead 0.5: 60/60 at 0.526 m/s;
    ``docs/results/t1-study-v2/lookahead.json``)."""
    import json
    from pathlib import Path

    pytest.importorskip("rcsssmj")
    from nao_walk_runs.evaluation import evaluate_action, set_seeds

    results = Path(__file__).resolve().parents[1] / "docs" / "results"
    g = json.loads((results / "t1-study" / "chosen-stride60.json").read_text(encoding="utf-8"))
    lo, hi = T1.param_bounds
    p = decode(np.asarray(g["normalized"]), lo, hi).copy()
    from nao_walk_env.params import PARAM_INDEX, encode

    p[PARAM_INDEX["alpha_max"]] *= g["stride_scale"]
    x = encode(p, lo, hi).tolist()
    seeds = set_seeds("validation", 4)
    kw = {"target_lookahead": 0.5}
    v2 = evaluate_action(x, kw, seeds, env_id="nao_walk_env:T1Walk-v2")
    v1 = evaluate_action(x, kw, seeds, env_id="nao_walk_env:T1Walk-v1")
    assert v2["success_rate"] == 1.0 and v2["speed_mean_mps"] > 0.5
    assert v1["success_rate"] == 0.0
