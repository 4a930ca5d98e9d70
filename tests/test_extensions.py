"""Controller extensions beyond the paper: stance profile, heading and ankle feedback.

The pure parts (:mod:`nao_walk_env.stance_profile`, :mod:`nao_walk_env.heading`,
:mod:`nao_walk_env.ankle`), their glue in the controller, and that every
extension off is the paper's controller bit for bit.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env
from nao_walk_env.ankle import ANKLE_LIMIT, ankle_correction, support_window, torso_tilt
from nao_walk_env.config import ControllerConfig
from nao_walk_env.controller import CPGController
from nao_walk_env.heading import (
    YAW_LIMIT,
    HeadingFeedback,
    heading_rate,
    hip_yaw_targets,
    rotation_rate,
    turn_command,
    yaw_window,
)
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.params import decode
from nao_walk_env.stance_profile import STANCE_PROFILES, foot_target_fn, foot_target_linear
from nao_walk_env.trajectory import foot_target

ALPHA, H, LIFT = 0.1, 0.22, 0.03
EPS = 1e-9

# -- stance profile ------------------------------------------------------------------


def test_cosine_profile_is_eq_3():
    assert foot_target_fn("cosine") is foot_target
    for phi in np.linspace(-7.0, 7.0, 101):
        assert foot_target_fn("cosine")(phi, ALPHA, H, LIFT) == foot_target(phi, ALPHA, H, LIFT)
    with pytest.raises(ValueError, match="stance_profile"):
        foot_target_fn("square")
    assert STANCE_PROFILES == ("cosine", "linear")


def test_linear_profile_is_continuous_at_both_phase_ends():
    f = foot_target_linear
    for a, b in ((math.pi - EPS, math.pi), (2 * math.pi - EPS, 0.0), (-EPS, 0.0)):
        xa, za = f(a, ALPHA, H, LIFT)
        xb, zb = f(b, ALPHA, H, LIFT)
        assert xa == pytest.approx(xb, abs=1e-8) and za == pytest.approx(zb, abs=1e-8)
    assert f(0.0, ALPHA, H, LIFT) == (pytest.approx(ALPHA / 2), -H)
    assert f(math.pi, ALPHA, H, LIFT) == (pytest.approx(-ALPHA / 2), pytest.approx(-H))


def test_linear_profile_has_constant_speed_in_stance_and_the_same_swing():
    phis = np.linspace(0.0, math.pi, 201)[:-1]
    x = np.array([foot_target_linear(p, ALPHA, H, LIFT)[0] for p in phis])
    z = np.array([foot_target_linear(p, ALPHA, H, LIFT)[1] for p in phis])
    dx = np.diff(x) / np.diff(phis)
    assert np.allclose(dx, -ALPHA / math.pi)  # m per rad: the mean speed of eq. (3)
    assert np.all(z == -H)
    # eq. (3) peaks at pi/2 times that mean; the linear profile's peak is the mean
    xc = np.array([foot_target(p, ALPHA, H, LIFT)[0] for p in phis])
    peak_cos = np.max(np.abs(np.diff(xc) / np.diff(phis)))
    assert peak_cos == pytest.approx(math.pi / 2 * ALPHA / math.pi, rel=1e-3)
    for phi in np.linspace(math.pi, 2 * math.pi, 50, endpoint=False):
        assert foot_target_linear(phi, ALPHA, H, LIFT) == foot_target(phi, ALPHA, H, LIFT)


# -- heading feedback ----------------------------------------------------------------


def test_heading_integrates_the_yaw_rate_and_steers_back():
    fb = HeadingFeedback(gain=0.5, dt=0.02)
    for _ in range(50):  # 1 s at 0.1 rad/s: turned 0.1 rad left
        u = fb.update(0.1)
    assert fb.heading == pytest.approx(0.1)
    assert u == pytest.approx(-0.05)  # turned left -> turn right
    fb.reset()
    assert fb.heading == 0.0 and fb.command == 0.0
    assert fb.update(-0.5) == pytest.approx(0.5 * 0.5 * 0.02)  # turned right -> turn left


def test_rotation_rate_is_the_mean_torso_frame_rate_over_the_cycle():
    import pybullet as p

    q0 = p.getQuaternionFromEuler((0.1, 0.2, 0.3))
    assert rotation_rate(q0, q0, 0.02) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # turn by 0.01 rad about the torso's own z axis in 0.02 s: 0.5 rad/s on z
    _, q1 = p.multiplyTransforms((0, 0, 0), q0, (0, 0, 0), (0, 0, math.sin(0.005), math.cos(0.005)))
    assert rotation_rate(q0, q1, 0.02) == pytest.approx((0.0, 0.0, 0.5), abs=1e-4)  # float32
    # the sign of a quaternion does not matter
    assert rotation_rate(q0, tuple(-v for v in q1), 0.02) == pytest.approx((0, 0, 0.5), abs=1e-4)


def test_heading_rate_is_the_euler_yaw_rate():
    import pybullet as p

    dt = 1e-4
    for roll, pitch in ((0.0, 0.0), (0.1, 0.18), (-0.2, 0.1)):
        a = (roll, pitch, 0.4)
        b = (roll + 0.3 * dt, pitch - 0.2 * dt, 0.4 + 0.5 * dt)  # yaw rate 0.5 rad/s
        g = rotation_rate(p.getQuaternionFromEuler(a), p.getQuaternionFromEuler(b), dt)
        assert heading_rate(g, roll, pitch) == pytest.approx(0.5, rel=1e-3)
    assert heading_rate((0.0, 0.0, 0.7), 0.0, 0.0) == 0.7


def test_turn_command_is_clipped():
    assert turn_command(10.0, 1.0) == -YAW_LIMIT
    assert turn_command(-10.0, 1.0) == YAW_LIMIT
    assert turn_command(0.1, 1.0) == pytest.approx(-0.1)
    assert turn_command(0.1, 1.0, limit=0.05) == -0.05
    assert turn_command(0.3, 0.0) == 0.0
    with pytest.raises(ValueError):
        HeadingFeedback(-1.0, 0.02)


def test_hip_yaw_targets_use_the_outward_leg_within_the_joint_limits():
    # llj1/rlj1 reach only [-pi/2, 0.017]: negative turns each foot outward
    yl, yr = hip_yaw_targets(0.1, 0.0, math.pi)  # turn left: left leg at touchdown
    assert yl == pytest.approx(-0.1) and yr == 0.0
    yl, yr = hip_yaw_targets(-0.1, 0.0, math.pi)  # turn right: right leg at lift-off
    assert yl == 0.0 and yr == pytest.approx(0.0, abs=1e-12)
    yl, yr = hip_yaw_targets(-0.1, math.pi, 0.0)
    assert yr == pytest.approx(-0.1)
    for phi in np.linspace(0, 2 * math.pi, 37):
        for u in (-0.2, 0.2):
            assert all(-0.2 - EPS <= v <= 0.0 for v in hip_yaw_targets(u, phi, phi + math.pi))
    # the window is continuous: 1 at touchdown (phi = 0 = 2 pi), 0 at lift-off
    assert yaw_window(0.0) == 1.0 and yaw_window(2 * math.pi) == pytest.approx(1.0)
    assert yaw_window(math.pi) == pytest.approx(0.0)


# -- ankle feedback ------------------------------------------------------------------


def _axes(roll: float, pitch: float, yaw: float) -> tuple[tuple, tuple]:
    import pybullet as p

    from nao_walk_env.sim.base import torso_axes

    return torso_axes(p.getQuaternionFromEuler((roll, pitch, yaw)))


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_torso_tilt_matches_the_euler_angles_at_any_heading(yaw):
    for roll, pitch in ((0.0, 0.0), (0.1, 0.0), (0.0, 0.2), (-0.05, 0.15)):
        r, q = torso_tilt(*_axes(roll, pitch, yaw))
        assert r == pytest.approx(roll, abs=2e-2) and q == pytest.approx(pitch, abs=2e-2)
        # one tilt alone is exact
    assert torso_tilt(*_axes(0.1, 0.0, yaw))[0] == pytest.approx(0.1)
    assert torso_tilt(*_axes(0.0, 0.2, yaw))[1] == pytest.approx(0.2)


def test_ankle_correction_signs_window_and_clip():
    mid = math.pi / 2  # mid-support
    dp, dr = ankle_correction(0.0, 0.25, 0.2, 1.0, mid)  # leaning 0.05 rad too far forward
    assert dp == pytest.approx(-0.05) and dr == 0.0  # toes down: push the body back
    dp, dr = ankle_correction(0.04, 0.2, 0.2, 1.0, mid)  # leaning right
    assert dp == pytest.approx(0.0) and dr == pytest.approx(0.04)
    assert ankle_correction(0.04, 0.3, 0.2, 1.0, 1.5 * math.pi) == (0.0, 0.0)  # swing leg
    assert ankle_correction(0.04, 0.3, 0.2, 0.0, mid) == (0.0, 0.0)  # gain 0
    assert ankle_correction(1.0, -1.0, 0.0, 5.0, mid) == (ANKLE_LIMIT, ANKLE_LIMIT)
    assert support_window(0.0) == 0.0 and support_window(mid) == 1.0
    assert support_window(math.pi) == 0.0 and support_window(-0.5 * math.pi) == 0.0


# -- glue ----------------------------------------------------------------------------


def _ctrl(**kw) -> CPGController:
    n = len(JOINT_NAMES)
    config = ControllerConfig.from_keywords(kw)
    return CPGController(
        decode(nao_walk_env.DEFAULT_ACTION), 0.02, np.full(n, -3.0), np.full(n, 3.0), config
    )


def test_controller_feedback_needs_the_torso_and_moves_the_right_joints():
    off = _ctrl()
    assert not off.uses_torso
    on = _ctrl(heading_gain=1.0, ankle_gain=1.0)
    assert on.uses_torso
    q = np.zeros(len(JOINT_NAMES))
    with pytest.raises(ValueError, match="torso"):
        on.step(q, q, (True, True))
    # turned 0.1 rad left and leaning 0.1 rad right: the left leg supports
    ax, az = _axes(0.1, 0.0, 0.0)
    on.heading.heading = 0.1
    on.step(q, q, (True, True), torso=(ax, az, (0.0, 0.0, 0.0)))
    assert on.heading.command == pytest.approx(-0.1)  # turn right: the right leg
    ref = _ctrl()  # the paper's controller in the same state
    ref.cpg.phi = list(on.cpg.phi)
    ref.stride.alpha = on.stride.alpha
    d = on.targets() - ref.targets()
    i = {n: k for k, n in enumerate(JOINT_NAMES)}
    assert d[i["llj1"]] == 0.0 and d[i["rlj1"]] < 0.0  # right foot outward
    assert d[i["rlj3"]] == pytest.approx(math.sqrt(0.5) * d[i["rlj1"]])
    assert d[i["llj6"]] > 0.0  # left support ankle rolls against the lean
    assert abs(d[i["rlj6"]]) < abs(d[i["llj6"]])  # the right leg swings (phi_r ~ pi)
    with pytest.raises(ValueError):
        _ctrl(ankle_gain=-1.0)
    with pytest.raises(ValueError):
        _ctrl(stance_profile="square")


@pytest.mark.parametrize(
    "kw",
    [{"stance_profile": "cosine", "heading_gain": 0.0, "ankle_gain": 0.0}, {}],
)
def test_extensions_off_is_the_paper_controller_bit_for_bit(kw):
    base = {"trial_seconds": 0.6}
    out = []
    for extra in ({}, kw):
        e = gym.make("NaoWalk-v0", **base, **extra)
        e.reset(seed=1)
        out.append(e.step(nao_walk_env.DEFAULT_ACTION))
        e.close()
    assert np.array_equal(out[0][0], out[1][0]) and out[0][1] == out[1][1]
    assert out[0][4] == out[1][4]


@pytest.mark.parametrize("env_id", ["NaoWalk-v0", "NaoWalkResidual-v0"])
@pytest.mark.parametrize(
    "kw", [{"stance_profile": "linear"}, {"heading_gain": 1.0}, {"ankle_gain": 0.5}]
)
def test_both_envs_accept_each_extension_and_it_changes_the_trial(env_id, kw):
    def run(extra):
        e = gym.make(env_id, trial_seconds=1.0, **extra)
        e.reset(seed=1)
        if env_id == "NaoWalk-v0":
            info = e.step(nao_walk_env.DEFAULT_ACTION)[4]
        else:
            zero = np.zeros(e.action_space.shape, dtype=np.float32)
            done = False
            while not done:
                *_, term, trunc, info = e.step(zero)
                done = term or trunc
        e.close()
        return info["forward_distance_m"], info["sideways_drift_m"], info["gyro_roll_integral_rad"]

    assert run(kw) != run({})


@pytest.mark.parametrize(
    "kw",
    [
        {"stance_profile": "square"},
        {"heading_gain": -0.5},
        {"ankle_gain": float("nan")},
        {"heading_gain": "1"},
    ],
)
def test_bad_extension_keywords_fail_at_construction(kw):
    for env_id in ("NaoWalk-v0", "NaoWalkResidual-v0"):
        with pytest.raises(ValueError):
            gym.make(env_id, **kw)
