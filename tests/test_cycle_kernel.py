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
from nao_walk_env.sim.pybullet_sim import PyBulletSim as NaoSim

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
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        # several grounds (field and pad), the torso IMU path, a push, falls
        {
            "terrain": "rough",
            "terrain_amplitude": 0.01,
            "reflex_threshold": 1.2,
            "push_impulse": 4.0,
            "push_count": 1,
            "fall_penalty": 2.0,
        },
    ],
    ids=["flat", "rough-reflex-push"],
)
def test_residual_episode_is_the_pure_python_one(monkeypatch, kwargs) -> None:
    """Random residuals through the whole env: observations, rewards and summaries, bit for bit."""

    def episodes() -> tuple[bytes, list[float], list[dict]]:
        env = gym.make("NaoWalkResidual-v0", trial_seconds=3.0, **kwargs)
        rng = np.random.default_rng(2)
        frames, rewards, ends = [], [], []
        for seed in (5, 6):
            obs, _ = env.reset(seed=seed)
            frames.append(obs.tobytes())
            done = False
            while not done:
                obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 13).astype(np.float32))
                frames.append(obs.tobytes())
                rewards.append(r)
                done = term or trunc
            ends.append(info)
        env.close()
        return b"".join(frames), rewards, ends

    fast = episodes()
    monkeypatch.setattr(cycle_kernel, "KERNEL", None)
    slow = episodes()
    assert fast[0] == slow[0]
    assert bits(fast[1]) == bits(slow[1])
    assert repr(fast[2]) == repr(slow[2])  # repr: every float's digits, NaN == NaN


def _base_states(rng: np.random.Generator, k: int) -> dict:
    """A random torso state for after_physics, with its edge cases by turns."""
    orn = rng.normal(size=4)
    orn = tuple((orn / np.linalg.norm(orn)).tolist())
    if k % 4 == 0:
        orn = (0.0, 0.0, 0.0, 1.0)  # upright
    pos = tuple(rng.uniform([-1, -1, 0.0], [3, 1, 0.4]).tolist())
    lin = tuple(rng.normal(0, 1 if k % 3 else 30, 3).tolist())
    ang = tuple(rng.normal(0, 2 if k % 5 else 60, 3).tolist())
    if k % 7 == 0:
        pos = (pos[0], pos[1], float(rng.choice([math.nan, math.inf])))
    if k % 17 == 0:
        ang = (math.nan, 0.0, 0.0)
    if k % 19 == 0:
        lin = (math.inf, 0.0, 0.0)
    return {
        "pos": pos,
        "orn": orn,
        "lin": lin,
        "ang": ang,
        "lin_prev": tuple(rng.normal(0, 1, 3).tolist()),
        "last_pos": tuple(rng.uniform(-1, 1, 3).tolist()),
        "issued": rng.normal(0, 1, 4).tolist(),
        "gyro_int": float(rng.uniform(0, 5)),
        "other": bool(k % 6 == 0),
        "x0": float(rng.normal(0, 0.01)),
        "y0": float(rng.normal(0, 0.01)),
    }


@needs_kernel
def test_after_physics_matches_the_python_bit_for_bit() -> None:
    """Trial.cycle's bookkeeping after the physics: falls, blow-ups, NaN, both paths."""
    from nao_walk_env.sim.base import GRAVITY
    from nao_walk_env.trial import BLOWUP_SPEED, after_physics

    rng = np.random.default_rng(5)
    statuses = set()
    for k in range(3000):
        st = _base_states(rng, k)
        consts = (
            float(rng.choice([0.02, 0.01])),
            float(rng.choice([0.0, 0.01])),
            0.2,
            math.cos(0.8),
            float(rng.uniform(0, 2)),
            float(rng.uniform(0, 0.5)),
            float(rng.choice([0.0, 2.0])),
            BLOWUP_SPEED,
            GRAVITY,
        )
        args = (*st.values(), consts)
        fast, slow = kernel.after_physics(*args), after_physics(*args)
        statuses.add(slow[0])
        assert fast[0] == slow[0], k
        assert fast[1] == slow[1] and type(fast[1][0]) is tuple, k  # the axes
        assert bits([fast[2]]) == bits([slow[2]]), k
        assert bits(fast[3]) == bits(slow[3]), k
        assert fast[4] is slow[4], k  # the position object kept
        assert bits(fast[5]) == bits(slow[5]), k
        assert list(fast[6]) == list(slow[6])  # the keys, in order
        assert bits(list(fast[6].values())) == bits(list(slow[6].values())), k
    assert statuses == {0, 1, 2}


@needs_kernel
def test_sensor_loops_match_the_python() -> None:
    """joint_split and contact_forces on PyBullet's reads of a walking robot on a rough floor."""
    from nao_walk_env.sim.pybullet_sim import PyBulletSim as NaoSim

    sim = NaoSim(terrain="rough", terrain_amplitude=0.01, terrain_seed=None, flat_resets=True)
    try:
        assert sim._joint_split is kernel.joint_split
        rng = np.random.default_rng(6)
        seen_other = False
        for k in range(150):
            if k == 100:
                sim.set_flat_floor()  # a third ground
            sim.command(rng.uniform(-3, 3, 22).tolist())
            sim.advance()
            fast = (sim.joint_lists(), sim.contacts())
            sim._joint_split = sim._contact_forces = None
            slow = (sim.joint_lists(), sim.contacts())
            sim._joint_split, sim._contact_forces = kernel.joint_split, kernel.contact_forces
            assert bits(fast[0][0] + fast[0][1]) == bits(slow[0][0] + slow[0][1]), k
            assert bits(fast[1][:2]) == bits(slow[1][:2]) and fast[1][2] is slow[1][2], k
            seen_other = seen_other or slow[1][2]
        assert seen_other  # the flailing robot fell: the other-link branch ran
    finally:
        sim.close()
    # synthetic points: order of the sums, links besides the feet, the base (-1)
    pts = tuple((0, 1, 2, link, 0, 0, 0, 0, 0, f) for link, f in ((5, 0.1), (6, 0.2), (5, 0.3)))
    assert kernel.contact_forces(pts, 5, 6, 0.0, 0.0, False) == (0.1 + 0.3, 0.2, False)
    assert kernel.contact_forces(pts + ((0, 1, 2, -1, 0, 0, 0, 0, 0, 1.0),), 5, 6, 1.0, 0.0, False)[
        2
    ]


@needs_kernel
def test_new_kernel_functions_refuse_bad_arguments() -> None:
    with pytest.raises(TypeError, match="joint states"):
        kernel.joint_split([(0.0, 0.0)])
    with pytest.raises(TypeError, match="joint state"):
        kernel.joint_split(((0.0,),))
    with pytest.raises(TypeError, match="contact point"):
        kernel.contact_forces(((0, 1, 2, 5),), 5, 6, 0.0, 0.0, False)
    with pytest.raises(TypeError):
        kernel.contact_forces((), 5, 6, 0.0, 0.0)
    st = _base_states(np.random.default_rng(7), 1)
    consts = (0.02, 0.0, 0.2, 0.7, 1.0, 0.1, 0.0, 50.0, 9.81)
    kernel.after_physics(*st.values(), consts)  # well-formed
    with pytest.raises(TypeError, match="consts"):
        kernel.after_physics(*st.values(), consts[:8])
    with pytest.raises(TypeError, match="orn"):
        kernel.after_physics(st["pos"], (0.0, 0.0, 1.0), *list(st.values())[2:], consts)
    with pytest.raises(TypeError, match="12 arguments"):
        kernel.after_physics(*st.values())


@needs_kernel
def test_observation_matches_the_python_bit_for_bit() -> None:
    """Random sensor states, NaN and out-of-bounds values among them, through both paths."""
    from nao_walk_env.sim.base import torso_axes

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


@needs_kernel
def test_residual_action_matches_the_python_bit_for_bit() -> None:
    """The step's action check, clip and scaling; anything but finite float arrays falls back."""
    from nao_walk_env.nao_walk_residual_v0 import check_action

    rng = np.random.default_rng(8)
    scales = (0.3 * RESIDUAL_SCALES).tolist()
    for k in range(3000):
        a = rng.uniform(-1.5 if k % 2 else -1.0, 1.5 if k % 2 else 1.0, 26)
        a = a.astype(np.float32 if k % 3 else np.float64)
        a = a[::2] if k % 5 == 0 else a[:13]  # strided views too
        if k % 7 == 0:
            a[int(rng.integers(13))] = float(rng.choice([-0.0, 1.0, -1.0]))
        fast = kernel.residual_action(a, scales)
        slow = check_action(a, scales)
        assert fast[1] is slow[1] and bits(fast[0]) == bits(slow[0]), k
    for bad in (
        np.full(13, np.nan),
        np.zeros(12),
        np.zeros((1, 13)),
        np.zeros(13, dtype=">f4"),
        np.zeros(13, dtype=np.int64),
        [0.0] * 13,
        "0" * 13,
    ):
        assert kernel.residual_action(bad, scales) is None  # to the Python's checks
    with pytest.raises(TypeError):
        kernel.residual_action(np.zeros(13), tuple(scales))


@needs_kernel
def test_constants_as_packed_bytes_are_the_same_floats() -> None:
    """cycle_kernel.packed constants read as their floats; bytes of another length refused."""
    rng = np.random.default_rng(9)
    t, t0, q = (rng.uniform(-2, 2, 22).tolist() for _ in range(3))
    qd, p, d = rng.uniform(-20, 20, 22).tolist(), [40.0] * 22, rng.uniform(0, 1, 22).tolist()
    as_lists = kernel.pd(t, t0, q, qd, p, d, 0.02, 6.0)
    packed = cycle_kernel.packed
    assert bits(kernel.pd(t, t0, q, qd, packed(p), packed(d), 0.02, 6.0)) == bits(as_lists)
    with pytest.raises(TypeError, match="p_gain"):
        kernel.pd(t, t0, q, qd, packed(p[:21]), packed(d), 0.02, 6.0)
