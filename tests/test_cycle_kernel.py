"""The compiled per-cycle arithmetic (``nao_walk_env/_cycle.c``) is the Python's, bit for bit."""

from __future__ import annotations

import math
import os
import struct

import gymnasium as gym
import numpy as np
import pytest

from nao_walk_env import cycle_kernel
from nao_walk_env.controller import RESIDUAL_SCALES, CPGController
from nao_walk_env.gaits import DEFAULT_GAIT
from nao_walk_env.params import from_dict
from nao_walk_env.pd import pd_velocity_list
from nao_walk_env.robot import NaoSim

PURE = bool(os.environ.get("NAO_WALK_PURE_PYTHON"))
kernel = cycle_kernel.KERNEL
needs_kernel = pytest.mark.skipif(PURE, reason="NAO_WALK_PURE_PYTHON is set")


def bits(values: list[float]) -> bytes:
    """The exact bits of a list of floats (NaN payloads and signed zeros included)."""
    return struct.pack(f"{len(values)}d", *values)


@pytest.fixture(scope="module")
def limits() -> tuple[np.ndarray, np.ndarray]:
    sim = NaoSim()
    try:
        return sim.joint_low.copy(), sim.joint_high.copy()
    finally:
        sim.close()


def test_kernel_is_built() -> None:
    """An install with a C compiler builds it (setup.py); CI must run the compiled path."""
    if PURE:
        assert kernel is None
    else:
        assert kernel is not None, "nao_walk_env._cycle is not built: reinstall with gcc"


@needs_kernel
def test_targets_match_the_python_bit_for_bit(limits) -> None:
    rng = np.random.default_rng(0)
    ctrl = CPGController(from_dict(DEFAULT_GAIT), 0.02, *limits)
    assert ctrl._targets_c is kernel.targets
    edge_phases = [0.0, math.pi, 2 * math.pi - 1e-15, -1e-12, 1e-300, 7.5, -20.0]
    for k in range(3000):
        phi = rng.uniform(-1.0, 2 * math.pi + 1.0, 3).tolist()
        if k % 7 == 0:
            phi[rng.integers(3)] = float(rng.choice(edge_phases))
        ctrl.cpg.phi = phi
        ctrl.stride.alpha = float(rng.uniform(0.0, 0.3))  # beyond reach too
        ctrl.H = float(rng.uniform(0.12, 0.3))
        ctrl.h = float(rng.uniform(0.0, 0.08))
        ctrl.gamma = float(rng.uniform(-0.5, 0.5))
        ctrl.roll = float(rng.uniform(-0.3, 0.3))
        residual = None
        if k % 2:
            residual = (rng.uniform(-3, 3, 13) * RESIDUAL_SCALES).tolist()
        elif k % 4 == 2:
            residual = [0.0] * 13  # the same bits as None
        fast = ctrl.target_list(residual)
        ctrl._targets_c = None
        slow = ctrl.target_list(residual)
        ctrl._targets_c = kernel.targets
        assert bits(fast) == bits(slow), (k, phi, residual)


@needs_kernel
def test_pd_matches_the_python_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    for k in range(3000):
        t, t0, q = (rng.uniform(-2, 2, 22).tolist() for _ in range(3))
        qd = rng.uniform(-20, 20, 22).tolist()
        p, d = rng.uniform(0, 50, 22).tolist(), rng.uniform(0, 1, 22).tolist()
        if k % 5 == 0:
            q[rng.integers(22)] = math.nan  # a blown-up read
        prev = None if k % 3 == 0 else t0
        args = (t, prev, q, qd, p, d, 0.02, 6.1395)
        assert bits(kernel.pd(*args)) == bits(pd_velocity_list(*args)), k


@needs_kernel
def test_kernel_refuses_bad_arguments() -> None:
    good = [[0.0] * 22, None, [0.0] * 22, [0.0] * 22, [1.0] * 22, [0.1] * 22, 0.02, 6.0]
    for i, bad in ((0, [0.0] * 21), (2, {0.0}), (4, ["x"] * 22)):
        args = list(good)
        args[i] = bad
        with pytest.raises(TypeError):
            kernel.pd(*args)
    with pytest.raises(TypeError):
        kernel.pd(*good[:7])
    with pytest.raises(TypeError, match="residual"):
        kernel.targets(
            [0.0] * 3, 0.0, 0.2, 0.02, 0.1, 0.1, [0.0] * 12, [0.0] * 10, [-1.0] * 12, [1.0] * 12
        )


@needs_kernel
@pytest.mark.slow
def test_residual_episode_is_the_pure_python_one(monkeypatch) -> None:
    """Random residuals through the whole env: observations and rewards, bit for bit."""

    def episode() -> tuple[bytes, list[float]]:
        env = gym.make("NaoWalkResidual-v0", trial_seconds=3.0)
        obs, _ = env.reset(seed=5)
        rng = np.random.default_rng(2)
        frames, rewards = [obs.tobytes()], []
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 13).astype(np.float32))
            frames.append(obs.tobytes())
            rewards.append(r)
            done = term or trunc
        env.close()
        return b"".join(frames), rewards

    fast = episode()
    monkeypatch.setattr(cycle_kernel, "KERNEL", None)
    slow = episode()
    assert fast[0] == slow[0]
    assert bits(fast[1]) == bits(slow[1])


@needs_kernel
def test_observation_matches_the_python_bit_for_bit() -> None:
    """Random sensor states, NaN and out-of-bounds values among them, through both paths."""
    from nao_walk_env.robot import torso_axes

    env = gym.make("NaoWalkResidual-v0").unwrapped
    env.reset(seed=0)
    trial, rng = env.trial, np.random.default_rng(3)
    assert env._observation_c is kernel.observation
    for k in range(2000):
        q = rng.uniform(-8, 8, 22).tolist()
        qd = rng.uniform(-60, 60, 22).tolist()
        fl, fr = (float(v) for v in rng.choice([0.0, 10.0, 600.0, -1.0], 2))
        orn = rng.normal(size=4)
        if k % 9 == 0:
            orn = np.array([0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5)])  # pitch at 90 degrees
        orn = tuple((orn / np.linalg.norm(orn)).tolist())
        ang = tuple(rng.normal(0, 50 if k % 3 else 200, 3).tolist())
        accel = rng.normal(0, 100 if k % 2 else 300, 3).tolist()
        if k % 11 == 0:
            q[int(rng.integers(10, 22))] = math.nan  # a blow-up
        if k % 13 == 0:
            accel[int(rng.integers(3))] = math.inf
        trial._sensors = (q, qd, fl, fr, False)
        trial.base = ((0.0, 0.0, 0.3), orn, (0.0, 0.0, 0.0), ang)
        trial.axes = torso_axes(orn)
        trial.accel_world = accel
        trial.ctrl.stride.alpha = float(rng.uniform(-0.01, 0.25))
        trial.ctrl.cpg.phi = rng.uniform(0, 2 * math.pi, 3).tolist()
        fast = env._observation()
        env._observation_c = None
        slow = env._observation()
        env._observation_c = kernel.observation
        assert fast.dtype == slow.dtype == np.float32 and fast.shape == slow.shape == (60,)
        assert fast.tobytes() == slow.tobytes(), k
        assert env.observation_space.contains(fast)
    fast[0] = 1.0  # a writable array, as numpy's own
    env.close()


@needs_kernel
def test_cpg_step_matches_the_python_bit_for_bit() -> None:
    """Eq. (1)'s Euler step, random phases, couplings, offsets and edge phases."""
    from nao_walk_env.cpg import PhaseOscillators

    rng = np.random.default_rng(4)
    for k in range(3000):
        fast = PhaseOscillators(*rng.uniform(-12, 16, 3).tolist())
        assert fast._step_c is kernel.cpg_step
        slow = PhaseOscillators(fast.omega, fast.k12, fast.k23)
        slow._step_c = None
        phi = rng.uniform(-1.0, 2 * math.pi + 1.0, 3).tolist()
        if k % 5 == 0:
            phi[int(rng.integers(3))] = float(rng.choice([0.0, -1e-17, 2 * math.pi, 1e3]))
        fast.phi, slow.phi = list(phi), list(phi)
        off = 0.0 if k % 2 else float(rng.uniform(-3, 3))
        dt = float(rng.choice([0.02, 0.005, 0.1]))
        assert bits(fast.step(dt, omega_offset=off)) == bits(slow.step(dt, omega_offset=off)), k
