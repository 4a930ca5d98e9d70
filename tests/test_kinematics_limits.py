"""Kinematic analysis of the paper's controller: joint rates, reach, the speed ceiling."""

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import GAIT_V0

from nao_walk_env.config import ControllerConfig
from nao_walk_env.controller import CPGController
from nao_walk_env.cpg import PhaseOscillators
from nao_walk_env.joints import JOINT_NAMES, LEFT_LEG
from nao_walk_env.kinematics_limits import (
    JOINT_HIGH,
    JOINT_LOW,
    JOINT_SERVER_NAMES,
    MAX_JOINT_SPEED,
    alpha_reach,
    alpha_valid,
    cpg_lock_rates,
    cycle_kinematics,
    gait_kinematics,
    max_trackable_speed,
    pd_loop_radius,
    static_knee_torque,
    trackable_alpha,
    trackable_omega,
    walking_speed,
)
from nao_walk_env.params import from_dict

REPO = Path(__file__).resolve().parents[1]
BEST = json.loads((REPO / "tests/data/long-cma/best.json").read_text())["physical"]


def _urdf_limits() -> dict[str, tuple[float, float]]:
    root = ET.parse(REPO / "urdf/nao.urdf").getroot()
    out = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if lim is not None:
            out[j.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
    return out


def test_joint_ranges_are_the_urdfs():
    lim = _urdf_limits()
    for name, lo, hi in zip(JOINT_SERVER_NAMES, JOINT_LOW, JOINT_HIGH, strict=True):
        assert lim[name] == pytest.approx((lo, hi), abs=1e-9)


def test_targets_are_the_controllers():
    """The analysed targets are the controller's own (same functions, same clipping)."""
    lim = _urdf_limits()
    low = np.array([lim[n][0] for n in JOINT_NAMES])
    high = np.array([lim[n][1] for n in JOINT_NAMES])
    g = dict(GAIT_V0)
    ctl = CPGController(from_dict(g), 0.02, low, high, ControllerConfig(stride_update=False))
    k = gait_kinematics(g, n=16)
    for i in (0, 3, 8, 13):
        phi = float(k.phi[i])
        ctl.cpg.reset((phi, phi, phi + math.pi))
        q = ctl.targets()[LEFT_LEG]
        assert np.allclose(q[1:], k.q[i], atol=1e-12)


def test_rates_scale_linearly_with_frequency():
    a = cycle_kinematics(5.0, 0.1, 0.22, 0.02, 0.1, 0.1)
    b = cycle_kinematics(15.0, 0.1, 0.22, 0.02, 0.1, 0.1)
    assert np.array_equal(a.q, b.q)
    for j, r in a.peak_rates.items():
        assert b.peak_rates[j] == pytest.approx(3.0 * r, rel=1e-12)
    assert b.speed == pytest.approx(3.0 * a.speed)


def test_lean_shifts_hip_pitch_and_changes_no_rate():
    a = cycle_kinematics(10.0, 0.1, 0.22, 0.02, 0.0)
    b = cycle_kinematics(10.0, 0.1, 0.22, 0.02, 0.2)
    assert not a.limits_hit and not b.limits_hit
    assert np.allclose(b.q[:, 1], a.q[:, 1] + 0.2, atol=1e-12)
    assert np.allclose(b.q[:, 2:4], a.q[:, 2:4], atol=1e-12)
    for j in a.peak_rates:
        assert b.peak_rates[j] == pytest.approx(a.peak_rates[j], rel=1e-9)


@pytest.mark.parametrize("profile, support_ratio", [("cosine", math.pi / 2), ("linear", 1.0)])
def test_peak_foot_speed_against_the_mean(profile, support_ratio):
    omega, alpha, n = 12.0, 0.12, 2000
    k = cycle_kinematics(omega, alpha, 0.22, 0.02, profile=profile, n=n)
    mean = walking_speed(alpha, omega)  # alpha backward in half a cycle
    assert mean == pytest.approx(alpha / (math.pi / omega))
    support = k.foot_speed[1 : n // 2]  # away from the joins
    assert support.max() == pytest.approx(support_ratio * mean, rel=1e-3)
    assert support.mean() == pytest.approx(mean, rel=2e-3)
    # the swing returns the foot on eq. (5): its x speed alone peaks at pi/2 the mean
    swing_x = np.abs(np.gradient(k.foot[n // 2 + 2 : -2, 0])) * n / (2 * math.pi) * omega
    assert swing_x.max() == pytest.approx(math.pi / 2 * mean, rel=1e-3)


def test_linear_stance_raises_no_ceiling_the_swing_binds():
    for g in (GAIT_V0, BEST):
        c, lin = gait_kinematics(g, "cosine"), gait_kinematics(g, "linear")
        assert lin.peak_rates == pytest.approx(c.peak_rates, rel=1e-9)
        peak_phase = c.phi[np.argmax(np.abs(c.dq_dphi[:, 1:4]), axis=0)]
        assert np.all(peak_phase > math.pi)  # hip, knee and ankle pitch peak in the swing


def test_roll_rates():
    k = cycle_kinematics(10.0, 0.0, 0.22, 0.01, roll=0.15, n=2000)
    assert k.peak_rates["hip_roll"] == pytest.approx(1.5, rel=1e-5)
    assert k.peak_rates["ankle_roll"] == pytest.approx(1.5, rel=1e-5)
    assert np.allclose(k.q[:, 0], -k.q[:, 4])


def test_reach_limits():
    H = 0.22  # noqa: N806
    a = alpha_reach(H)
    assert a == pytest.approx(2 * math.sqrt((0.1201 + 0.1) ** 2 - (H - 0.05) ** 2), rel=1e-3)
    assert not cycle_kinematics(1.0, 0.999 * a, H, 0.005).ik_clamped
    assert cycle_kinematics(1.0, 1.01 * a, H, 0.005).ik_clamped
    assert alpha_reach(0.265) == pytest.approx(0.0943, abs=1e-4)
    assert alpha_reach(0.30) == 0.0
    # valid strides never leave reach or the joint ranges; targets always inside the ranges
    for H, h in ((0.17, 0.005), (0.21, 0.02), (0.245, 0.06), (0.265, 0.005)):  # noqa: N806
        av = alpha_valid(H, h)
        assert av <= alpha_reach(H)
        k = cycle_kinematics(1.0, av, H, h)
        assert not k.ik_clamped and not k.limits_hit
        assert np.all(k.q >= JOINT_LOW) and np.all(k.q <= JOINT_HIGH)
    assert math.isnan(alpha_valid(0.17, 0.06))  # the knee cannot lift 6 cm from a deep crouch
    # out-of-range targets are clipped as the controller does
    k = cycle_kinematics(1.0, 0.2, 0.17, 0.06)
    assert "knee" in k.limits_hit and k.q[:, 2].min() == pytest.approx(JOINT_LOW[2])


def test_gait_peak_rates_and_the_issues_estimates():
    """The issue's figures: 6.8 / 8.1 / 7.4 rad/s for the best gait; ceilings 0.48 and 0.65 m/s."""
    r = gait_kinematics(BEST).peak_rates
    assert (r["hip_pitch"], r["knee"], r["ankle_pitch"]) == pytest.approx(
        (6.75, 8.12, 7.42), abs=0.01
    )
    r = gait_kinematics(GAIT_V0).peak_rates
    assert (r["hip_pitch"], r["knee"], r["ankle_pitch"]) == pytest.approx(
        (6.26, 7.20, 6.96), abs=0.01
    )
    g = BEST
    c = max_trackable_speed(g["H"], g["h"], g["gamma"], "cosine", g["roll"])
    assert c.speed == pytest.approx(0.488, abs=0.002)
    c = max_trackable_speed(g["H"], 0.005, g["gamma"], "cosine", g["roll"])
    assert c.speed == pytest.approx(0.646, abs=0.002)


def test_ceiling_is_the_fastest_trackable_gait():
    H, h = 0.23, 0.02  # noqa: N806
    c = max_trackable_speed(H, h)
    k = cycle_kinematics(c.omega, c.alpha, H, h)
    assert k.peak_rate == pytest.approx(MAX_JOINT_SPEED, rel=1e-9)
    assert c.speed == pytest.approx(k.speed)
    assert c.limiting_joint == k.limiting_joint
    assert trackable_omega(c.alpha, H, h) == pytest.approx(c.omega)
    # no other stride does better at its own trackable frequency
    for a in np.linspace(0.01, c.alpha_valid, 15):
        assert walking_speed(a, trackable_omega(a, H, h)) <= c.speed * (1 + 1e-6)
    # caps
    box = max_trackable_speed(0.245, 0.005, omega_limit=5 * math.pi, alpha_limit=0.2)
    free = max_trackable_speed(0.245, 0.005)
    assert box.omega <= 5 * math.pi + 1e-9 and box.speed < free.speed
    assert math.isnan(max_trackable_speed(0.17, 0.06).speed)


def test_ceiling_ordering_lift_and_crouch():
    """Less lift raises the ceiling; a deeper crouch lowers it; so does the straight leg."""
    v = {
        (H, h): max_trackable_speed(H, h).speed for H in (0.19, 0.23, 0.265) for h in (0.005, 0.02)
    }
    for H in (0.19, 0.23, 0.265):  # noqa: N806
        assert v[(H, 0.005)] > v[(H, 0.02)]
    for h in (0.005, 0.02):
        assert v[(0.19, h)] < v[(0.23, h)] and v[(0.265, h)] < v[(0.23, h)]


def test_trackable_alpha():
    w = 5 * math.pi
    a = trackable_alpha(w, 0.245, 0.005)
    assert cycle_kinematics(w, a, 0.245, 0.005).peak_rate <= MAX_JOINT_SPEED
    assert cycle_kinematics(w, a + 0.002, 0.245, 0.005).peak_rate > MAX_JOINT_SPEED
    assert trackable_alpha(GAIT_V0["omega"], 0.2255, 0.0293, 0.1782) == 0.0  # lift alone too fast


def test_static_knee_torque():
    # foot under the hip at 0.17 m: weight times the knee's lever
    assert static_knee_torque(0.17) == pytest.approx(4.607 * 9.81 * 0.0909, rel=0.01)
    assert static_knee_torque(0.2701 - 1e-6) < 0.1  # straight leg: no lever
    for H in np.linspace(0.17, 0.265, 9):  # noqa: N806
        for a in (0.0, 0.1, 0.2):
            if a <= alpha_reach(H):
                assert static_knee_torque(H, a) < 10.0


def _idealised_loop(p, d, rate, cycles=400, dt=0.02):
    """Velocity servo: the joint moves at the command for a cycle; measured rate = last command."""
    q, u, t = 0.0, 0.0, 0.0
    errs = []
    for _ in range(cycles):
        err = rate * t - q
        u = p * err + d * (rate - u)
        q += dt * u
        t += dt
        errs.append(rate * t - q)
    return np.array(errs)


def test_pd_loop_stability_and_no_feed_forward():
    assert pd_loop_radius(30.0, 0.2) < 1.0
    assert pd_loop_radius(99.0, 0.0) < 1.0 < pd_loop_radius(101.0, 0.0)
    assert pd_loop_radius(50.0, 0.49) < 1.0 < pd_loop_radius(50.0, 0.51)
    assert pd_loop_radius(60.0, 0.39) < 1.0 < pd_loop_radius(60.0, 0.5)
    assert pd_loop_radius(1.0, 1.0) >= 1.0
    # steady lag of a ramp is rate / p, whatever d (d gives no feed-forward)
    for d in (0.0, 0.2, 0.4):
        e = _idealised_loop(30.0, d, 2.0)
        assert e[-1] == pytest.approx(2.0 / 30.0, rel=1e-6)
    assert np.max(np.abs(_idealised_loop(60.0, 0.5, 2.0)[-50:])) > 1.0  # diverges


def test_cpg_lock_rates_match_the_jacobian():
    k12, k23 = -2.0, -5.0
    osc = PhaseOscillators(10.0, k12, k23)
    lock = np.array([0.3, 0.3, 0.3 + math.pi])
    jac = np.zeros((3, 3))
    eps = 1e-6
    for j in range(3):
        dp = np.zeros(3)
        dp[j] = eps
        jac[:, j] = (
            np.array(osc.derivative(list(lock + dp))) - osc.derivative(list(lock - dp))
        ) / (2 * eps)
    ev = np.sort(np.linalg.eigvals(jac).real)
    r1, r2 = cpg_lock_rates(k12, k23)
    assert ev == pytest.approx(np.sort([-r1, -r2, 0.0]), abs=1e-6)
