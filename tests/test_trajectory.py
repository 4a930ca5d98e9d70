"""Foot trajectory, eq. (3)-(6) as read in docs/method.md."""

import math

import numpy as np
import pytest

from nao_walk_env.trajectory import foot_target, in_support

ALPHA, H, h = 0.1, 0.23, 0.03


def test_closed_continuous_curve():
    phis = np.linspace(0.0, 2 * math.pi, 20001)
    pts = np.array([foot_target(f, ALPHA, H, h) for f in phis])
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # continuous: no jump larger than the arc of one small phase step
    assert steps.max() < 1e-4
    assert np.allclose(pts[0], pts[-1], atol=1e-12)  # closed


def test_support_is_straight_at_minus_H_and_moves_backward():
    phis = np.linspace(0.0, math.pi, 500, endpoint=False)
    pts = np.array([foot_target(f, ALPHA, H, h) for f in phis])
    assert np.all(pts[:, 1] == -H)
    assert np.all(np.diff(pts[:, 0]) < 0)  # backward relative to the hip
    assert pts[0, 0] == pytest.approx(ALPHA / 2)
    assert all(in_support(f) for f in phis)


def test_swing_lifts_at_most_h_and_moves_forward():
    phis = np.linspace(math.pi, 2 * math.pi, 500, endpoint=False)[1:]
    pts = np.array([foot_target(f, ALPHA, H, h) for f in phis])
    lift = pts[:, 1] + H
    assert np.all(lift > 0) and lift.max() <= h + 1e-15
    assert lift.max() == pytest.approx(h, rel=1e-4)  # reached at 3 pi / 2
    assert np.all(np.diff(pts[:, 0]) > 0)
    assert not any(in_support(f) for f in phis)


def test_swing_ends_at_phi_touch_zero():
    end_of_swing = foot_target(2 * math.pi - 1e-9, ALPHA, H, h)
    start_of_support = foot_target(0.0, ALPHA, H, h)
    assert np.allclose(end_of_swing, start_of_support, atol=1e-9)


def test_phase_is_taken_modulo_two_pi():
    assert foot_target(-0.5, ALPHA, H, h) == pytest.approx(
        foot_target(2 * math.pi - 0.5, ALPHA, H, h)
    )
