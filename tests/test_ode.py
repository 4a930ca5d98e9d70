"""``engine="ode"``: SimSpark's physics, each of its semantics shown on the binding.

The settings read back from ODE itself, the standing sink, the servo's torque
and speed limits, the one-cycle command delay, slip instead of sliding, at most
4 contacts per geom pair, no self-collision. The env-level behaviour on all
three engines is in ``tests/test_engines.py``.
"""

from __future__ import annotations

import math
import sys

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env

pytest.importorskip("nao_walk_env._ode", reason="ODE (apt-get install libode-dev) not built")

from nao_walk_env.joints import JOINT_NAMES  # noqa: E402
from nao_walk_env.sim import binding  # noqa: E402
from nao_walk_env.sim.base import model_path  # noqa: E402
from nao_walk_env.sim.ode_sim import SIMSPARK, OdeSim, parse_urdf  # noqa: E402

SHOULDER = JOINT_NAMES.index("laj1")


@pytest.fixture(scope="module")
def sim():
    s = OdeSim()
    yield s
    s.close()


def _sole_z(sim: OdeSim, foot: str) -> float:
    """Lowest point of a foot box (m): its centre minus the half height along its z axis."""
    links, _ = parse_urdf(str(model_path("nao.urdf")))
    link = next(lk for lk in links if lk.name == foot)
    (_, size, at) = link.colliders[0]
    pos, orn = sim.w.body_pose(sim._index[foot])
    x, y, z, w = orn
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    centre = np.array(pos) + rot @ (at - link.com)
    corners = [
        centre + rot @ (np.array([sx, sy, sz]) * np.array(size) / 2)
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    ]
    return min(c[2] for c in corners)


def test_settings_read_back_from_ode_are_simsparks(sim):
    s = sim.physics_settings()
    assert s["step"] == 0.02 and sim.substeps == 1 and s["quick_step"] is False
    assert s["gravity"] == (0.0, 0.0, -9.81)
    assert s["erp"] == 0.2 and s["cfm"] == 1e-5 and s["surface_layer"] == 0.001
    assert s["auto_disable"] == 1 and s["max_contacts"] == 4
    # SimSpark sets only the flag: ODE's default thresholds (m/s, rad/s), steps and time
    assert s["auto_disable_defaults"] == {
        "linear_threshold": 0.01,
        "angular_threshold": 0.01,
        "steps": 10,
        "time": 0.0,
    }
    assert math.isinf(s["mu"])  # no Coulomb limit
    assert s["soft_erp"] == 0.4 and s["soft_cfm"] == 1e-4
    assert s["slip1"] == s["slip2"] == 5e-3
    assert s["drag_linear"] == s["drag_angular"] == 0.01
    assert s["command_delay"] == 1
    # dContactSoftERP | dContactSoftCFM | dContactSlip1 | dContactSlip2, nothing else
    assert s["contact_mode"] == 0x008 | 0x010 | 0x100 | 0x200
    assert len(s["hinges"]) == len(JOINT_NAMES)
    for h, low, high in zip(s["hinges"], sim.joint_low, sim.joint_high, strict=True):
        assert h["fmax"] == 10.0 and h["cfm"] == 1e-8
        assert h["stop_erp"] == 0.8 and h["stop_cfm"] == 1e-8 and h["bounce"] == 1.0
        assert h["fudge_factor"] == 1e-5
        assert h["lo_stop"] == low and h["hi_stop"] == high
    vmax = {n: h["vmax"] for n, h in zip(JOINT_NAMES, s["hinges"], strict=True)}
    assert {n for n, v in vmax.items() if v == 6.1395} == {"llj5", "llj6", "rlj5", "rlj6"}
    assert {v for v in vmax.values()} == {6.1395, 6.1395447}
    assert SIMSPARK["vmax"] == 6.1395447


def test_the_robot_stands_sunk_one_millimetre(sim):
    sim.restore()
    for foot in ("l_foot", "r_foot"):
        sink = -_sole_z(sim, foot)
        assert 0.8e-3 <= sink <= 1.2e-3, (foot, sink)
    fl, fr, other = sim.contacts()
    assert not other and abs(fl + fr - sum(sim.nominal_mass) * 9.81) < 0.05


def test_at_most_four_contacts_per_pair():
    flat = OdeSim()
    flat.restore()
    flat.command(np.zeros(len(JOINT_NAMES)))
    flat.advance()
    assert flat.w.last_contacts() == (8, 4)  # two feet flat on the plane, 4 each
    rough = OdeSim(terrain="rough", terrain_seed=None, terrain_amplitude=0.02)
    rough.restore()
    rough.set_floor(123)
    most = 0
    for _ in range(50):
        rough.command(np.full(len(JOINT_NAMES), 0.5))
        rough.advance()
        most = max(most, rough.w.last_contacts()[1])
    assert most == 4


def _arm_sim(torque: float = 10.0) -> OdeSim:
    s = OdeSim(torque_limit=torque)
    s.restore()
    return s


def test_a_command_acts_exactly_one_cycle_late():
    rates = {}
    for delay in (0, 1):
        s = OdeSim(command_delay=delay)
        s.restore()
        seen = []
        for cycle in range(4):
            u = np.zeros(len(JOINT_NAMES))
            u[SHOULDER] = 2.0 if cycle >= 1 else 0.0  # first sent in cycle 1
            s.command(u)
            s.advance()
            seen.append(s.joint_states()[1][SHOULDER])
        rates[delay] = seen
    assert abs(rates[0][0]) < 1e-3 and abs(rates[0][1] - 2.0) < 1e-3
    # one cycle late: cycle 1's command drives cycle 2's step
    assert abs(rates[1][1]) < 1e-3 and abs(rates[1][2] - 2.0) < 1e-3
    assert rates[1][2:] == pytest.approx(rates[0][1:3], abs=1e-3)


def test_the_servo_saturates_at_fmax_and_the_speed_clamp_holds():
    s = OdeSim(command_delay=0)
    s.restore()
    u = np.zeros(len(JOINT_NAMES))
    u[SHOULDER] = 100.0  # far past the clamp
    for _ in range(10):
        s.command(u)
        s.advance()
    assert s.joint_states()[1][SHOULDER] == pytest.approx(SIMSPARK["vmax"], abs=1e-6)
    # a heavy lower arm: holding it needs more than 10 N m, the servo gives exactly 10
    heavy = OdeSim(command_delay=0)
    scale = np.ones(len(heavy.nominal_mass))
    scale[heavy._index["l_lowerarm"]] = 100.0  # 20 kg at ~0.1 m from the shoulder
    heavy.set_mass_scale(scale)
    heavy.restore()
    q, _ = heavy.joint_states()
    q[SHOULDER] = 0.0  # the arm held forward, horizontal
    heavy.set_joint_angles(q)
    heavy.command(np.zeros(len(JOINT_NAMES)))
    heavy.advance()
    # (read at the bodies' places after the step, the torque about the anchor is off by ~1e-4)
    assert abs(heavy.motor_torques()[SHOULDER]) == pytest.approx(10.0, abs=1e-3)
    assert abs(heavy.joint_states()[1][SHOULDER]) > 0.1  # it cannot hold the arm


def _box_world(mu: float):
    """One 1 kg box of 0.1 m on the plane, SimSpark's contact but for ``mu``."""
    from nao_walk_env import _ode

    w = _ode.World(step=0.02, command_delay=0)
    w.add_body([0.0, 0.0, 0.05], 1.0, [1.0 / 600] * 3 + [0.0] * 3)
    w.add_box(0, [0.1, 0.1, 0.1], [0.0, 0.0, 0.0])
    w.add_plane(0.0)
    w.set_surface(mu, 0.4, 1e-4, 5e-3, 0.0)
    return w


def test_a_pushed_body_creeps_at_the_slip_rate_instead_of_sliding():
    """No Coulomb limit: a horizontal force F gives a steady creep of slip * F per contact."""
    force = 8.0  # N, beyond a Coulomb limit of 0.5 * 9.81 N
    w = _box_world(math.inf)
    for _ in range(400):  # 8 s: the rocking of the first second has died out
        w.set_push(force, 0.0, 0.0)
        w.step(1)
    n = w.last_contacts()[0]
    v = w.base()[2][0]
    assert n == 4
    assert v == pytest.approx(5e-3 * force / n, rel=0.01)  # 4 contacts share the force
    sliding = _box_world(0.5)
    for _ in range(100):
        sliding.set_push(force, 0.0, 0.0)
        sliding.step(1)
    assert sliding.base()[2][0] > 10 * v  # a finite mu: it slides and speeds up


def test_no_self_collision():
    """Thighs crossed into each other in the air: nothing pushes them apart."""
    with pytest.raises(ValueError, match="collides none"):
        OdeSim(self_collision=True)
    s = OdeSim(command_delay=0)
    s.restore()
    s.w.set_body(0, [0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 1.0], [0.0] * 3, [0.0] * 3)
    q, _ = s.joint_states()
    left, right = JOINT_NAMES.index("llj2"), JOINT_NAMES.index("rlj2")
    q[left], q[right] = -0.43, 0.43  # each leg rolled inward to its stop
    s.set_joint_angles(q)
    for _ in range(5):
        s.command(np.zeros(len(JOINT_NAMES)))
        s.advance()
    ql, _ = s.joint_states()
    assert ql[left] == pytest.approx(-0.43, abs=2e-3) and ql[right] == pytest.approx(0.43, abs=2e-3)
    yl = s.w.body_pose(s._index["l_shank"])[0][1]
    yr = s.w.body_pose(s._index["r_shank"])[0][1]
    assert abs(yl - yr) < 0.08  # closer than a shank's width: the boxes overlap
    assert s.self_contacts() == []


def test_v0_on_ode_is_one_clear_error():
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="NaoWalk-v1"):
        gym.make("NaoWalk-v0", engine="ode")


def test_missing_ode_is_one_clear_error(monkeypatch):
    monkeypatch.delitem(sys.modules, "nao_walk_env.sim.ode_sim", raising=False)
    monkeypatch.setitem(sys.modules, "nao_walk_env._ode", None)  # as if not built
    monkeypatch.delattr(nao_walk_env, "_ode", raising=False)
    with pytest.raises(ImportError, match="apt-get install libode-dev"):
        binding("ode")


def test_the_env_records_simsparks_step_and_contact():
    env = gym.make("NaoWalk-v1", engine="ode")
    u = env.unwrapped
    assert u.keywords["physics_substeps"] == 1 and u.keywords["friction"] is None
    assert u.sim.time_step == 0.02
    _, info = env.reset(seed=0)
    assert info["physics"]["friction"] is None
    env.close()
    finite = gym.make("NaoWalk-v1", engine="ode", friction=0.8)
    s = finite.unwrapped.sim.physics_settings()
    assert s["mu"] == 0.8 and s["contact_mode"] & 0x3000 == 0x3000  # dContactApprox1
    finite.close()


def test_a_finite_friction_is_a_coefficient():
    """mu = 0.5 holds a box pushed with 0.4 m g (no slide but the creep) and lets 0.6 m g slide."""
    for share, slides in ((0.4, False), (0.6, True)):
        w = _box_world(0.5)
        for _ in range(100):
            w.set_push(share * 9.81, 0.0, 0.0)
            w.step(1)
        assert (w.base()[2][0] > 0.1) is slides, share
