"""The robot seam: the Nao's trials bit for bit as before it; the robot descriptions' math."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from nao_walk_env import cycle_kernel
from nao_walk_env.ik import NAO_LEG, LegGeometry
from nao_walk_env.params import PARAM_HIGH, PARAM_LOW, bounds_for_leg, decode, encode
from nao_walk_env.robots import NAO, T1, get_robot
from nao_walk_env.sim import make_sim

DATA = Path(__file__).parent / "data" / "nao_trials.json"


def test_the_nao_trials_are_the_same_bits_as_before_the_seam():
    import mujoco

    from tests.nao_fingerprints import fingerprints

    recorded = json.loads(DATA.read_text())["by_mujoco"]
    now = fingerprints()
    # PyBullet's and ODE's trials do not depend on MuJoCo's version
    any_version = next(iter(recorded.values()))
    for label, fp in now.items():
        if not label.startswith("mujoco"):
            assert fp == any_version[label], label
    if mujoco.__version__ not in recorded:
        pytest.skip(f"no MuJoCo {mujoco.__version__} fingerprints (have {sorted(recorded)})")
    for label, fp in now.items():
        assert fp == recorded[mujoco.__version__][label], label


def test_the_nao_description_is_the_nao_of_before():
    from nao_walk_env.joints import JOINT_NAMES, UPPER_BODY_POSE

    assert NAO.joint_names == JOINT_NAMES and NAO.canonical_legs
    assert NAO.held_pose == tuple(UPPER_BODY_POSE.tolist())
    assert NAO.param_bounds == (PARAM_LOW, PARAM_HIGH)  # the same arrays
    assert cycle_kernel.fits(NAO) == (cycle_kernel.KERNEL is not None)
    assert not cycle_kernel.fits(T1)


def test_a_leg_geometry_inverts_its_forward_kinematics():
    for leg in (NAO_LEG, T1.leg):
        for x, z in ((0.0, -0.8 * leg.reach_max), (0.3 * leg.l2, -0.7 * leg.reach_max)):
            (roll, pitch, knee, ankle, _), clamped = leg.leg_ik(x, 0.02, z, foot_pitch=0.1)
            (fx, fy, fz), foot_pitch, _ = leg.leg_fk(roll, pitch, knee, ankle, -roll)
            assert not clamped
            assert (fx, fy, fz) == pytest.approx((x, 0.02, z), abs=1e-12)
            assert foot_pitch == pytest.approx(0.1)


def test_bounds_in_metres_scale_with_the_leg():
    low, high = bounds_for_leg(T1.leg.length)
    ratio = T1.leg.length / NAO_LEG.length
    assert ratio == pytest.approx(2.067, abs=1e-3)
    for i, (lo, hi, nlo, nhi) in enumerate(zip(low, high, PARAM_LOW, PARAM_HIGH, strict=True)):
        metres = i in (3, 4, 15, 16)  # H, h, stride, alpha_max
        assert (lo, hi) == pytest.approx((nlo * ratio, nhi * ratio) if metres else (nlo, nhi))
    a = np.linspace(-1, 1, 17)
    assert encode(decode(a, low, high), low, high) == pytest.approx(a, abs=1e-6)


def test_the_t1_legs_map_onto_its_own_joints():
    # the T1's chain is pitch, roll, yaw; its pitch axes are +y (the Nao's opposite)
    canonical = [0.1, 0.2, 0.3, -0.4, 0.5, -0.2]  # yaw, roll, pitch, knee, ankle pitch, roll
    assert T1.to_robot_leg(canonical) == [-0.3, 0.2, 0.1, 0.4, -0.5, -0.2]
    q = T1.stance_pose(T1.start_hip_height)
    hip_pitch, knee, ankle = q[T1.left_leg][[0, 3, 4]]
    assert knee > 0 and hip_pitch + knee + ankle == pytest.approx(0.0)  # bent, sole flat
    assert np.array_equal(q[T1.left_leg], q[T1.right_leg])


def test_a_robot_is_refused_on_an_engine_without_its_model():
    with pytest.raises(ValueError, match="robot='t1' has no model for engine='pybullet'"):
        make_sim("pybullet", robot="t1")
    with pytest.raises(ValueError, match="robot='nao' has no model for engine='rcssservermj'"):
        make_sim("rcssservermj", robot="nao")
    with pytest.raises(ValueError, match="unknown robot 'k2'"):
        get_robot("k2")


def test_a_leg_geometry_checks_its_reach():
    leg = LegGeometry((0.0, -0.3), 0.3, 0.05)
    (_, pitch, knee, _, _), clamped = leg.leg_ik(0.0, 0.0, -0.7)
    assert clamped
    assert (pitch, knee) == pytest.approx((0.0, 0.0), abs=1e-7)
    assert leg.length == pytest.approx(0.65) and math.isfinite(leg.thigh_offset)
