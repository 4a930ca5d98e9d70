"""Phase oscillators, eq. (1)-(2)."""

import math

import numpy as np
import pytest

from nao_walk_env.cpg import TWO_PI, PhaseOscillators, wrap


def _dist(a: float, b: float) -> float:
    """Circular distance between two angles (rad)."""
    d = wrap(a - b)
    return min(d, TWO_PI - d)


@pytest.mark.parametrize("seed", range(10))
def test_locks_to_stated_phase_differences_from_random_phases(seed):
    rng = np.random.default_rng(seed)
    osc = PhaseOscillators(omega=2 * math.pi, k12=-2.0, k23=-3.0)
    osc.reset(tuple(rng.uniform(0, TWO_PI, 3)))
    for _ in range(1500):  # 30 s at 20 ms
        osc.step(0.02)
    d12, d23 = osc.phase_differences()
    # roll in phase with the left leg, legs anti-phase (-delta_ij)
    assert _dist(d12, 0.0) < 1e-3
    assert _dist(d23, math.pi) < 1e-3


def test_positive_coupling_does_not_lock():
    # the reading: the locked state is stable only for K < 0
    osc = PhaseOscillators(omega=2 * math.pi, k12=0.0, k23=+3.0)
    osc.reset((0.0, 0.0, math.pi - 0.3))
    for _ in range(1500):
        osc.step(0.02)
    assert _dist(osc.phase_differences()[1], math.pi) > 0.5


def test_free_running_frequency_is_omega():
    osc = PhaseOscillators(omega=3.0, k12=-2.0, k23=-2.0)
    osc.reset((0.0, 0.0, math.pi))  # already locked: coupling terms vanish
    for _ in range(10):
        osc.step(0.01)
    assert osc.phi[1] == pytest.approx(0.3, abs=1e-12)
    assert osc.phi[2] == pytest.approx(math.pi + 0.3, abs=1e-12)


def test_touch_sets_phase_to_phi_touch():
    osc = PhaseOscillators(omega=2.0, k12=-1.0, k23=-1.0, phi_touch=0.0)
    osc.reset((0.0, 1.8 * math.pi, 0.8 * math.pi))
    phi = osc.step(0.01, touched=(True, False))
    assert phi[1] == 0.0  # left landed late in swing: reset to phi_touch
    assert phi[2] != 0.0


def test_late_landing_pulls_the_phase_back():
    # the foot lags its target and lands early in support: support restarts
    osc = PhaseOscillators(omega=2.0, k12=0.0, k23=0.0)
    osc.reset((0.0, 0.2 * math.pi, 1.2 * math.pi))
    assert osc.step(0.01, touched=(True, False))[1] == 0.0


def test_touch_outside_the_window_is_ignored():
    # a bounce in mid-support or a toe scuffing at lift-off is not a landing
    osc = PhaseOscillators(omega=2.0, k12=0.0, k23=0.0)
    osc.reset((0.0, 0.6 * math.pi, 1.1 * math.pi))
    assert not osc.in_touch_window(0) and not osc.in_touch_window(1)
    phi = osc.step(0.01, touched=(True, True))
    assert phi[1] == pytest.approx(0.6 * math.pi + 0.02)
    assert phi[2] == pytest.approx(1.1 * math.pi + 0.02)


def test_nonzero_phi_touch():
    osc = PhaseOscillators(omega=2.0, k12=-1.0, k23=-1.0, phi_touch=0.25)
    osc.reset((0.0, 1.9 * math.pi, 0.9 * math.pi))
    assert osc.step(0.01, touched=(True, False))[1] == 0.25


def test_rejects_inconsistent_offsets():
    bad = ((0.0, 0.1, 0.0), (0.1, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        PhaseOscillators(1.0, -1.0, -1.0, delta=bad)


def test_wrap():
    assert wrap(-1e-18) == 0.0
    assert wrap(TWO_PI) == 0.0
    assert wrap(-math.pi) == pytest.approx(math.pi)
