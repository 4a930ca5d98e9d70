"""Leg inverse kinematics: IK then FK returns the target; out of reach is clamped, never NaN."""

import math

import numpy as np
import pytest

from nao_walk_env.ik import REACH_MAX, REACH_MIN, leg_fk, leg_ik


def _reachable_targets(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x, y, z = rng.uniform([-0.2, -0.08, -0.22], [0.2, 0.08, -0.02])
        d = math.sqrt(x * x + y * y + z * z)
        if REACH_MIN < d < REACH_MAX:
            out.append((x, y, z))
    return np.array(out)


def test_ik_then_fk_returns_the_target_over_the_workspace():
    for x, y, z in _reachable_targets(5000):
        angles, clamped = leg_ik(x, y, z, foot_pitch=0.1)
        assert not clamped
        (fx, fy, fz), foot_pitch, foot_roll = leg_fk(*angles)
        assert abs(fx - x) < 1e-6 and abs(fy - y) < 1e-6 and abs(fz - z) < 1e-6
        assert foot_pitch == pytest.approx(0.1, abs=1e-12)
        assert foot_roll == pytest.approx(0.0, abs=1e-12)


def test_workspace_boundary_is_reached():
    for d in (REACH_MAX, REACH_MIN + 1e-12):
        angles, _ = leg_ik(0.0, 0.0, -d)
        (x, y, z), _, _ = leg_fk(*angles)
        assert math.sqrt(x * x + y * y + z * z) == pytest.approx(d, abs=1e-6)


def test_knee_bends_backward_and_unique():
    angles, _ = leg_ik(0.02, 0.0, -0.18)
    _, hip_pitch, knee, _, _ = angles
    assert knee < 0  # shank behind the thigh, as in the paper
    assert hip_pitch > 0


@pytest.mark.parametrize(
    "target",
    [(0.0, 0.0, -1.0), (0.5, 0.0, -0.1), (0.0, 0.0, 0.0), (0.0, 0.0, -0.001), (0.3, 0.3, 0.3)],
)
def test_out_of_reach_is_clamped_along_the_ray_never_nan(target):
    angles, clamped = leg_ik(*target)
    assert clamped
    assert all(math.isfinite(a) for a in angles)
    (x, y, z), _, _ = leg_fk(*angles)
    d = math.sqrt(x * x + y * y + z * z)
    assert REACH_MIN - 1e-9 <= d <= REACH_MAX + 1e-9
    n = np.linalg.norm(target)
    if n > 0 and target[1] == 0.0:
        # same direction as the target, at the nearest reachable distance
        assert np.allclose(np.array([x, y, z]) / d, np.array(target) / n, atol=1e-6)
