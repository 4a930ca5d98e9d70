"""The stride reflex (an extension beyond the paper): its math alone, the glue, and walking."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import nao_walk_env
from nao_walk_env.config import ControllerConfig, StrideReflexConfig
from nao_walk_env.controller import CPGController
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.params import decode
from nao_walk_env.stride import StrideRule
from nao_walk_env.stride_reflex import StrideReflex

#: The reflex of BENCHMARKS.md, "A stride reflex".
REFLEX = {"reflex_threshold": 1.2, "reflex_stride": 0.03, "reflex_tau": 0.6}
ROUGH = {"terrain": "rough", "terrain_amplitude": 0.01}
#: train_seed(99, 0): a training floor (not a held-out one) where the open loop falls at 7.3 s.
SEED = 693025846


def _reflex(threshold, stride, tau, dt, **kw) -> StrideReflex:
    return StrideReflex(StrideReflexConfig(threshold, stride, tau, **kw), dt)


def test_energy_is_the_moving_average_of_the_squared_yaw_rate():
    r = _reflex(threshold=100.0, stride=0.03, tau=0.6, dt=0.02)
    k = 0.02 / 0.6
    for n in range(1, 40):
        r.update(2.0)
        # constant input: e_n = g^2 (1 - (1 - k)^n)
        assert r.energy == pytest.approx(4.0 * (1.0 - (1.0 - k) ** n), rel=1e-12)
    assert not r.fired and r.fired_time_s is None
    # tau below dt: the last cycle's square
    fast = _reflex(threshold=100.0, stride=0.03, tau=0.001, dt=0.02)
    fast.update(3.0)
    fast.update(-1.0)
    assert fast.energy == 1.0


def test_fires_at_the_first_cycle_above_the_threshold_and_latches():
    r = _reflex(threshold=0.5, stride=0.03, tau=0.02, dt=0.02)  # k = 1
    assert r.update(0.7) is False  # 0.49
    assert r.update(0.8) is True  # 0.64 > 0.5: fired in the 2nd cycle
    assert r.fired_cycle == 2 and r.fired_time_s == pytest.approx(0.04)
    assert r.update(0.0) is True  # stays on when the torso calms down
    assert r.fired_cycle == 2 and r.energy == 0.0 and r.peak == pytest.approx(0.64)
    r.reset()
    assert not r.fired and r.energy == 0.0 and r.peak == 0.0 and r.fired_time_s is None


@pytest.mark.parametrize(
    "kw",
    [
        {"threshold": 0.0},
        {"threshold": -1.0},
        {"threshold": math.nan},
        {"stride": -0.01},
        {"tau": 0.0},
        {"tau": math.inf},
    ],
)
def test_bad_reflex_settings_raise(kw):
    args = {"threshold": 1.0, "stride": 0.03, "tau": 0.6, "dt": 0.02, **kw}
    with pytest.raises(ValueError, match="reflex_"):
        _reflex(**args)


def test_stride_cap_holds_against_later_touchdowns():
    s = StrideRule(stride=0.01, alpha_max=0.08)
    s.touchdown(5)
    assert s.alpha == pytest.approx(0.05)
    s.cap(0.03)
    assert s.alpha == 0.03 and s.alpha_max == 0.03
    s.touchdown(10)
    assert s.alpha == 0.03
    s.cap(0.06)  # a cap never lengthens
    assert s.alpha == 0.03 and s.alpha_max == 0.03
    s.reset()  # a new trial: the paper's rule again
    assert s.alpha == 0.0 and s.alpha_max == 0.08


def _ctrl(**kw) -> CPGController:
    n = len(JOINT_NAMES)
    config = ControllerConfig.from_keywords(kw)
    return CPGController(
        decode(nao_walk_env.DEFAULT_ACTION), 0.02, np.full(n, -3.0), np.full(n, 3.0), config
    )


def test_controller_caps_the_stride_once_the_yaw_rate_shakes():
    ctrl = _ctrl(**REFLEX)
    assert ctrl.uses_torso and _ctrl().reflex is None
    q = np.zeros(len(JOINT_NAMES))
    with pytest.raises(ValueError, match="torso"):
        ctrl.step(q, q, (True, True))
    ax, az = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    ctrl.stride.alpha = 0.07
    calm = (0.0, 0.0, 0.5)  # energy tends to 0.25 < 1.2
    for _ in range(100):
        ctrl.step(q, q, (True, True), torso=(ax, az, calm))
    assert not ctrl.reflex.fired and ctrl.stride.alpha == 0.07
    shaky = (0.0, 0.0, 2.0)  # energy tends to 4
    n = 0
    while not ctrl.reflex.fired:
        ctrl.step(q, q, (True, True), torso=(ax, az, shaky))
        n += 1
    assert 0 < n < 50
    assert ctrl.stride.alpha == 0.03 and ctrl.stride.alpha_max == 0.03
    ctrl.reset()
    assert not ctrl.reflex.fired and ctrl.stride.alpha == 0.0
    assert ctrl.stride.alpha_max == _ctrl().stride.alpha_max


@pytest.mark.parametrize(
    "kw",
    [
        {"reflex_threshold": -1.0},
        {"reflex_threshold": math.nan},
        {"reflex_threshold": 1.0, "reflex_stride": -0.01},
        {"reflex_tau": 0.0},
        {"reflex_tau": "0.6"},
    ],
)
def test_bad_reflex_keywords_fail_at_construction(kw):
    for env_id in ("NaoWalk-v0", "NaoWalkResidual-v0"):
        with pytest.raises(ValueError, match="reflex_"):
            gym.make(env_id, **kw)


def _trial(seed: int = SEED, **kw):
    e = gym.make("NaoWalk-v0", **kw)
    e.reset(seed=seed)
    out = e.step(nao_walk_env.GAITS["default-v0"])  # the -v0 envs' default gait
    e.close()
    return out


def test_a_reflex_that_never_fires_is_the_paper_controller_bit_for_bit():
    r0, info0 = _trial(trial_seconds=2.0, **ROUGH)[1::3]
    r1, info1 = _trial(trial_seconds=2.0, **ROUGH, reflex_threshold=1e6)[1::3]
    assert r0 == r1
    assert info1.pop("reflex_fired") is False and info1.pop("reflex_time_s") == 0.0
    assert 0.0 < info1.pop("reflex_peak_energy") < 1e6
    assert info0 == info1


def test_residual_env_zero_action_walks_the_reflex_trial_bit_for_bit():
    kw = {"trial_seconds": 4.0, **ROUGH, **REFLEX}
    r1, info1 = _trial(**kw)[1::3]
    assert info1["reflex_fired"]  # within the 4 s on this floor
    e = gym.make("NaoWalkResidual-v0", **kw)
    e.reset(seed=SEED)
    zero = np.zeros(e.action_space.shape, np.float32)
    done, total = False, 0.0
    while not done:
        _, r, term, trunc, info = e.step(zero)
        total += r
        done = term or trunc
    e.close()
    for k in ("forward_distance_m", "fell", "final_stride_m", "reflex_fired", "reflex_time_s"):
        assert info[k] == info1[k], k
    assert info["trial_reward"] == r1
    assert total == pytest.approx(r1, abs=1e-12)


@pytest.mark.slow
def test_the_reflex_crosses_a_rough_floor_the_open_loop_falls_on_and_keeps_the_flat_gait():
    open_loop = _trial(**ROUGH)[4]
    assert open_loop["fell"] and open_loop["fall_time_s"] > 5.0
    reflex = _trial(**ROUGH, **REFLEX)[4]
    assert not reflex["fell"]
    assert reflex["reflex_fired"] and 1.0 < reflex["reflex_time_s"] < 3.0
    assert reflex["final_stride_m"] == 0.03
    # flat ground, the same reset: the reflex stays off and the trial is the open loop's
    flat0, flat1 = _trial()[1::3], _trial(**REFLEX)[1::3]
    assert flat1[1]["reflex_fired"] is False
    assert flat0[0] == flat1[0] and flat0[1]["forward_distance_m"] > 2.9


@pytest.mark.slow
def test_replay_beside_walks_the_open_loop_with_its_own_controller(tmp_path, capsys):
    """``--beside default`` of a reflex episode is the plain open loop on the same reset."""
    import json

    from nao_walk_runs.cli import main as cli

    kw = {"reflex_threshold": 0.01, "reflex_stride": 0.0}
    gif = tmp_path / "out.gif"
    rc = cli(["replay", "default", "--gif", str(gif), "--beside", "default", "--seed", "3",
              "--env-kwargs", json.dumps({"trial_seconds": 1.0, **kw})])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    left = next(line for line in out.splitlines() if line.startswith("default (left):"))
    right = out.splitlines()[-1]

    def distance(**extra):  # a gait's name walks on the env it was searched on, NaoWalk-v1
        e = gym.make("NaoWalk-v1", trial_seconds=1.0, **extra)
        e.reset(seed=3)
        d = e.step(nao_walk_env.GAITS["default"])[4]["forward_distance_m"]
        e.close()
        return f"distance {d:.3f} m"

    assert distance() != distance(**kw)  # the reflex (fired at once, stride 0) walks apart
    assert distance() in left and distance(**kw) in right


def _residual_episode(seed, policy, **kw):
    e = gym.make("NaoWalkResidual-v0", **kw)
    e.reset(seed=seed)
    done, total, n = False, 0.0, 0
    while not done:
        _, r, term, trunc, info = e.step(policy(n))
        total, n = total + r, n + 1
        done = term or trunc
    e.close()
    return total, info


def test_a_gated_policy_acts_only_after_the_reflex_fired():
    rng = np.random.default_rng(0)
    noise = rng.uniform(-1, 1, (500, 13)).astype(np.float32)
    zero = np.zeros(13, np.float32)
    kw = {"trial_seconds": 4.0, **ROUGH, **REFLEX, "residual_scale": 0.5}
    r0, i0 = _residual_episode(SEED, lambda n: zero, **kw)
    assert i0["reflex_fired"]
    # gated, the policy's noise changes nothing up to the firing cycle, then acts
    r1, i1 = _residual_episode(SEED, lambda n: noise[n], residual_after_reflex=True, **kw)
    assert i1["reflex_time_s"] == i0["reflex_time_s"]
    assert i1["forward_distance_m"] != i0["forward_distance_m"]
    # where the reflex never fires, any policy walks the base gait's trial bit for bit
    calm = {"trial_seconds": 2.0, **REFLEX, "reflex_threshold": 1e6}
    rz, iz = _residual_episode(SEED, lambda n: zero, **calm)
    rg, ig = _residual_episode(SEED, lambda n: noise[n], residual_after_reflex=True, **calm)
    assert rz == rg and iz["forward_distance_m"] == ig["forward_distance_m"]
    assert iz["trial_reward"] == ig["trial_reward"]
    ru, iu = _residual_episode(SEED, lambda n: noise[n], **calm)  # not gated: it acts
    assert iu["forward_distance_m"] != iz["forward_distance_m"]
    with pytest.raises(ValueError, match="reflex"):
        gym.make("NaoWalkResidual-v0", residual_after_reflex=True)
    with pytest.raises(ValueError, match="residual_after_reflex"):
        gym.make("NaoWalkResidual-v0", residual_after_reflex=1, **REFLEX)


# -- the landing-phase trigger -------------------------------------------------------


def test_touch_offset_is_the_phase_from_phi_touch_in_minus_pi_to_pi():
    ctrl = _ctrl()
    cpg = ctrl.cpg
    cpg.phi = [0.0, 0.5, 2.0 * math.pi - 0.25]
    assert cpg.touch_offset(0) == pytest.approx(0.5)
    assert cpg.touch_offset(1) == pytest.approx(-0.25)
    cpg.phi = [0.0, math.pi, 0.0]
    assert cpg.touch_offset(0) == pytest.approx(-math.pi)  # [-pi, pi): pi wraps to -pi
    assert cpg.in_touch_window(1) and not cpg.in_touch_window(0)


def test_a_landing_outside_the_window_fires_after_landing_after():
    r = _reflex(100.0, 0.02, 0.6, 0.02, landing_window=(0.4, 1.5), landing_after=0.1)
    for _ in range(5):  # cycles 1-5: t <= 0.1 s, landings do not count yet
        r.update(0.0)
        assert r.landing(0.1) is False
    r.update(0.0)  # cycle 6
    assert r.landing_range is None  # the early landings do not count
    assert r.landing(0.9) is False and r.landing(0.4) is False and r.landing(1.5) is False
    assert r.landing_range == (0.4, 1.5)
    assert r.landing(1.51) is True
    assert r.landing_range == (0.4, 1.5)  # the firing landing is not in it
    assert r.fired and r.fired_by_landing and r.fired_cycle == 6
    assert r.fired_time_s == pytest.approx(0.12)
    r.update(0.0)
    assert r.landing(0.9) is True  # latched
    r.reset()
    assert not r.fired and not r.fired_by_landing
    # the yaw-rate energy firing first: not by a landing
    r2 = _reflex(0.5, 0.02, 0.02, 0.02, landing_window=(0.4, 1.5), landing_after=0.0)
    r2.update(1.0)
    assert r2.fired and r2.landing(0.0) is True and not r2.fired_by_landing
    # no window: landings never fire it
    r3 = _reflex(100.0, 0.02, 0.6, 0.02)
    r3.update(0.0)
    assert r3.landing(-3.0) is False and not r3.fired


@pytest.mark.parametrize(
    "window",
    [(1.0, 0.5), (0.5, 0.5), (math.nan, 1.0), (0.0, 4.0), (0.1, 0.2, 0.3), "ab", "12", 1.0],
)
def test_bad_landing_windows_raise(window):
    with pytest.raises(ValueError, match="reflex_landing_window"):
        _reflex(1.0, 0.02, 0.6, 0.02, landing_window=window)
    with pytest.raises(ValueError, match="reflex_landing_window"):
        gym.make("NaoWalk-v0", reflex_threshold=1.6, reflex_landing_window=window)


def test_landing_keywords_are_checked_at_construction():
    with pytest.raises(ValueError, match="reflex_threshold > 0"):
        gym.make("NaoWalkResidual-v0", reflex_landing_window=(0.45, 1.5))
    with pytest.raises(ValueError, match="reflex_landing_after"):
        gym.make("NaoWalk-v0", reflex_threshold=1.6, reflex_landing_after=-1.0)
    with pytest.raises(ValueError, match="reflex_landing_after"):
        _reflex(1.0, 0.02, 0.6, 0.02, landing_after=math.inf)
    with pytest.raises(ValueError, match="reflex_threshold > 0"):
        _ctrl(reflex_landing_window=(0.45, 1.5))  # the controller alone refuses it too


def test_controller_caps_the_stride_at_a_landing_outside_the_window():
    """Landings the CPG sees (contact after min_air_s, inside the touch window) feed the trigger."""
    ctrl = _ctrl(
        reflex_threshold=1e6, reflex_stride=0.02, reflex_landing_window=(-0.1, 0.1),
        reflex_landing_after=0.0,
    )  # fmt: skip
    q = np.zeros(len(JOINT_NAMES))
    torso = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    ctrl.stride.alpha = 0.07
    for _ in range(ctrl.min_air_cycles):  # the left foot in the air
        ctrl.step(q, q, (False, True), torso=torso)
    ctrl.cpg.phi[1] = ctrl.cpg.phi_touch + 0.5  # it lands 0.5 rad late: in the touch window
    ctrl.step(q, q, (True, True), torso=torso)
    assert ctrl.touchdowns[0] == 1
    assert ctrl.reflex.fired and ctrl.reflex.fired_by_landing
    assert ctrl.stride.alpha == 0.02 and ctrl.stride.alpha_max == 0.02


LANDING = {**REFLEX, "reflex_stride": 0.02, "reflex_threshold": 1.6}
#: train_seed(777, 0): a training floor on which the yaw-rate energy fires at 2.84 s
#: and the walk falls; a landing outside (0.45, 1.5) fires the reflex at 1.52 s.
LANDING_SEED = 1918414266


@pytest.mark.slow
def test_the_landing_trigger_fires_before_the_yaw_energy_on_a_rough_floor():
    kw = {**ROUGH, **LANDING, "trial_seconds": 4.0}
    yaw = _trial(LANDING_SEED, **kw)[4]
    both = _trial(LANDING_SEED, **kw, reflex_landing_window=(0.45, 1.5))[4]
    assert "reflex_by_landing" not in yaw
    assert both["reflex_by_landing"] and both["reflex_fired"]
    assert 1.0 < both["reflex_time_s"] < yaw["reflex_time_s"] - 1.0
    # on flat ground this reset lands inside the window: the trial is the reflex's, bit for bit
    flat0 = _trial(**LANDING, trial_seconds=4.0)
    flat1 = _trial(**LANDING, reflex_landing_window=(0.45, 1.5), trial_seconds=4.0)
    assert flat1[4].pop("reflex_by_landing") is False
    low, high = flat1[4].pop("reflex_landing_range_rad")
    assert 0.45 <= low < 0.93 < high <= 1.5
    assert flat0[1] == flat1[1] and flat0[4] == flat1[4]


@pytest.mark.slow
def test_the_landing_trigger_crosses_a_floor_the_yaw_reflex_falls_on():
    yaw = _trial(LANDING_SEED, **ROUGH, **LANDING)[4]
    both = _trial(LANDING_SEED, **ROUGH, **LANDING, reflex_landing_window=(0.45, 1.5))[4]
    assert yaw["fell"] and not both["fell"]
    assert both["final_stride_m"] == 0.02 and both["forward_distance_m"] > 0.7
