"""The 17-parameter vector: names, bounds and their derivation (params.py), encode/decode."""

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import GAIT_V0

import nao_walk_env
from nao_walk_env import kinematics_limits as kl
from nao_walk_env.params import PARAM_UNITS, as_dict

REPO = Path(__file__).resolve().parents[1]
BEST = json.loads((REPO / "tests/data/long-cma/best.json").read_text())["physical"]


def test_names_in_the_papers_order():
    assert nao_walk_env.PARAM_NAMES == (
        "omega", "K12", "K23", "H", "h", "gamma",
        "p_gain1", "d_gain1", "p_gain2", "d_gain2", "p_gain3", "d_gain3", "p_gain4", "d_gain4",
        "roll", "stride", "alpha_max",
    )  # fmt: skip
    assert len(PARAM_UNITS) == 17


#: The box the running studies use: these values must not change without new gait searches.
BOX_LOW = [
    0.5 * 2 * math.pi, -10.0, -10.0, 0.17, 0.005, -0.10,
    1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0,
    0.0, 0.002, 0.0,
]  # fmt: skip
BOX_HIGH = [
    2.5 * 2 * math.pi, 0.0, 0.0, 0.265, 0.06, 0.40,
    60.0, 0.5, 60.0, 0.5, 60.0, 0.5, 60.0, 0.5,
    0.20, 0.04, 0.20,
]  # fmt: skip

LO = dict(zip(nao_walk_env.PARAM_NAMES, nao_walk_env.PARAM_LOW.tolist(), strict=True))
HI = dict(zip(nao_walk_env.PARAM_NAMES, nao_walk_env.PARAM_HIGH.tolist(), strict=True))
W_MAX, W_MIN = HI["omega"], LO["omega"]


def test_bounds_are_unchanged():
    assert nao_walk_env.PARAM_LOW.tolist() == BOX_LOW
    assert nao_walk_env.PARAM_HIGH.tolist() == BOX_HIGH
    assert np.all(nao_walk_env.PARAM_LOW < nao_walk_env.PARAM_HIGH)


def test_frequency_bound_is_the_control_rate_rule():
    """Half a cycle spans at least 10 control cycles of 20 ms: f <= 1 / (2 * 10 * 0.02 s)."""
    assert kl.min_control_cycles_per_half(W_MAX, kl.CONTROL_DT) == pytest.approx(10.0)
    assert W_MAX / (2 * math.pi) == pytest.approx(1.0 / (2 * 10 * kl.CONTROL_DT))
    assert W_MAX * kl.CONTROL_DT == pytest.approx(0.314, abs=1e-3)  # Euler step of eq. (1)
    assert kl.min_control_cycles_per_half(W_MIN) == pytest.approx(50.0)
    # the joint-speed ceiling of a small lift lies beyond the rule (documented: 4.8 Hz)
    c = kl.max_trackable_speed(0.245, 0.005)
    assert c.frequency == pytest.approx(4.8, abs=0.05) and c.speed == pytest.approx(0.646, abs=2e-3)
    assert kl.min_control_cycles_per_half(c.omega) < 5.5


def test_fastest_corner_is_untrackable_by_the_documented_factors():
    """Deliberately wider: 2.5 Hz at the 0.2 m stride exceeds the speed limit at every corner."""
    factors = []
    for H, h, gamma, roll in itertools.product(  # noqa: N806
        (LO["H"], HI["H"]), (LO["h"], HI["h"]), (LO["gamma"], HI["gamma"]), (LO["roll"], HI["roll"])
    ):
        k = kl.cycle_kinematics(W_MAX, HI["alpha_max"], H, h, gamma, roll)
        factors.append(k.peak_rate / kl.MAX_JOINT_SPEED)
    assert min(factors) == pytest.approx(2.45, abs=0.01)
    assert max(factors) == pytest.approx(20.9, abs=0.05)
    for H, lo, hi in ((0.20, 1.95, 2.05), (0.23, 1.73, 1.83), (0.245, 2.03, 2.13)):  # noqa: N806
        k = kl.cycle_kinematics(W_MAX, HI["alpha_max"], H, LO["h"], 0.0, HI["roll"])
        assert not k.limits_hit and lo < k.peak_rate / kl.MAX_JOINT_SPEED < hi


def test_documented_trackable_points():
    # at 2.5 Hz: the trackable stride is 0.124 m at H 0.245, h 5 mm; 0.10 m at H 0.23, h 2 cm
    assert kl.trackable_alpha(W_MAX, 0.245, 0.005, 0.0, HI["roll"]) == pytest.approx(
        0.124, abs=1e-3
    )
    assert kl.trackable_alpha(W_MAX, 0.23, 0.02, 0.0, HI["roll"]) == pytest.approx(0.102, abs=1e-3)
    box = kl.max_trackable_speed(0.245, 0.005, omega_limit=W_MAX, alpha_limit=HI["alpha_max"])
    assert box.speed == pytest.approx(0.620, abs=2e-3)
    # at 0.5 Hz the full stride is trackable (2.2-2.5 rad/s at H 0.20-0.23, h 5 mm)
    for H in (0.20, 0.23):  # noqa: N806
        for gamma in (LO["gamma"], HI["gamma"]):
            k = kl.cycle_kinematics(W_MIN, HI["alpha_max"], H, LO["h"], gamma, HI["roll"])
            assert not k.limits_hit and 2.15 < k.peak_rate < 2.5
    # the shipped gaits run beyond the limit: trackable only up to 2.05 / 1.89 Hz
    for g, f in ((GAIT_V0, 2.05), (BEST, 1.89)):
        w = kl.trackable_omega(g["alpha_max"], g["H"], g["h"], g["gamma"], g["roll"])
        assert w / (2 * math.pi) == pytest.approx(f, abs=0.01) and w < g["omega"]


def test_roll_is_trackable_everywhere():
    peak = HI["roll"] * W_MAX
    assert peak == pytest.approx(3.14, abs=0.01) and peak / kl.MAX_JOINT_SPEED < 0.52
    k = kl.cycle_kinematics(W_MAX, 0.0, 0.23, 0.005, 0.0, HI["roll"], n=2000)
    assert k.peak_rates["hip_roll"] == pytest.approx(peak, rel=1e-5)
    # inside hip and ankle roll on both sides; sideways shift up to the hip's half width
    assert HI["roll"] < np.radians(25.0)
    shift = HI["H"] * math.sin(HI["roll"])
    assert shift == pytest.approx(0.053, abs=1e-3) and shift < 0.055


def test_coupling_sign_and_euler_margin():
    assert LO["K12"] < 0 and LO["K23"] < 0 and HI["K12"] == 0 and HI["K23"] == 0
    r1, r2 = kl.cpg_lock_rates(LO["K12"], LO["K23"])
    assert max(r1, r2) * kl.CONTROL_DT == pytest.approx(0.6)  # monotone Euler contraction
    assert all(r < 0 for r in kl.cpg_lock_rates(1.0, 1.0))  # positive coupling: unstable lock


def test_hip_height_reach_and_joint_ranges():
    straight = 0.1201 + 0.100 + 0.050
    assert HI["H"] == pytest.approx(straight - 0.005, abs=2e-4)
    assert kl.alpha_reach(HI["H"]) == pytest.approx(0.094, abs=1e-3)
    assert kl.alpha_reach(0.246) >= HI["alpha_max"] > kl.alpha_reach(0.247)
    stand = kl.cycle_kinematics(1.0, 0.0, LO["H"], 0.0)
    ankle, knee = np.degrees(stand.q[0, 3]), np.degrees(stand.q[0, 2])
    assert ankle == pytest.approx(65.4, abs=0.1) and ankle < 75.0
    assert knee == pytest.approx(-112.3, abs=0.1) and knee > -130.0
    assert kl.static_knee_torque(LO["H"]) == pytest.approx(4.1, abs=0.05)
    assert kl.alpha_valid(LO["H"], LO["h"]) == pytest.approx(0.042, abs=1e-3)
    # the full stride is inside the joint ranges from these heights up to 0.245 m
    for h, H in ((0.005, 0.20), (0.02, 0.21), (0.04, 0.225), (0.06, 0.24)):  # noqa: N806
        assert kl.alpha_valid(H, h) >= HI["alpha_max"] > kl.alpha_valid(H - 0.005, h)
        assert kl.alpha_valid(0.245, h) >= HI["alpha_max"]


def test_lift_bounds():
    assert 0 < LO["h"] and HI["h"] < LO["H"]
    assert kl.max_trackable_speed(0.23, HI["h"]).speed == pytest.approx(0.249, abs=2e-3)
    assert kl.max_trackable_speed(0.23, 0.02).speed == pytest.approx(0.518, abs=2e-3)
    assert not kl.cycle_kinematics(1.0, 0.0, 0.208, HI["h"]).limits_hit
    assert "ankle_pitch" in kl.cycle_kinematics(1.0, 0.0, 0.207, HI["h"]).limits_hit
    assert "knee" in kl.cycle_kinematics(1.0, 0.0, 0.200, HI["h"]).limits_hit


def test_lean_bounds():
    k = kl.cycle_kinematics(1.0, HI["alpha_max"], LO["H"], LO["h"], HI["gamma"])
    assert "hip_pitch" in k.limits_hit  # the front foot reaches the hip's 100 deg
    assert kl.alpha_valid(0.245, LO["h"], LO["gamma"]) == pytest.approx(0.190, abs=1e-3)
    assert kl.alpha_valid(0.245, LO["h"], 0.0) == pytest.approx(0.2005, abs=1e-3)


def test_pd_gain_bounds():
    dt = kl.CONTROL_DT
    assert HI["p_gain1"] * dt < 2.0  # stable at d = 0 in the idealised servo
    assert kl.pd_loop_radius(HI["p_gain1"], 0.0) < 1.0
    assert kl.pd_loop_radius(1.0 / dt, HI["d_gain1"]) == pytest.approx(1.0)  # edge at deadbeat
    assert kl.pd_loop_radius(HI["p_gain1"], HI["d_gain1"]) > 1.0  # corner deliberately wider
    assert kl.pd_loop_radius(HI["p_gain1"], 0.39) < 1.0
    assert LO["p_gain1"] == 1.0 and LO["d_gain1"] == 0.0 and HI["d_gain1"] < 1.0


def test_stride_increment_bounds():
    assert math.ceil(HI["alpha_max"] / HI["stride"] - 1e-9) == 5
    touchdowns_10s = 2 * 10.0 * W_MAX / (2 * math.pi)
    assert touchdowns_10s * LO["stride"] == pytest.approx(0.1)


def test_encode_decode_roundtrip():
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, 17).astype(np.float32)
    assert np.allclose(nao_walk_env.encode(nao_walk_env.decode(a)), a, atol=1e-6)
    assert np.allclose(nao_walk_env.decode(-np.ones(17)), nao_walk_env.PARAM_LOW)
    assert np.allclose(nao_walk_env.decode(np.ones(17)), nao_walk_env.PARAM_HIGH)


def test_dict_roundtrip_and_errors():
    x = nao_walk_env.decode(np.zeros(17))
    assert np.array_equal(nao_walk_env.from_dict(as_dict(x)), x)
    with pytest.raises(ValueError, match="missing"):
        nao_walk_env.from_dict({"omega": 1.0})
    with pytest.raises(ValueError, match="shape"):
        nao_walk_env.decode(np.zeros(3))


def test_default_action_is_inside_the_box():
    a = nao_walk_env.DEFAULT_ACTION
    assert a.dtype == np.float32 and a.shape == (17,)
    assert np.all(np.abs(a) <= 1.0)
