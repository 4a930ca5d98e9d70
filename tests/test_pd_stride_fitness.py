"""PD control, the stride update rule (eq. 7), reward terms and eq. (8)."""

import numpy as np
import pytest

from nao_walk_env.fitness import reward_terms
from nao_walk_env.pd import MAX_JOINT_SPEED, leg_gains, pd_velocity, pd_velocity_list
from nao_walk_env.stride import StrideRule
from nao_walk_runs.task import WalkTask
from optimizers import TrialResult
from optimizers.paper_es import PaperES


def test_pd_law_and_clip():
    u = pd_velocity(
        np.array([0.1, 0.0, 1.0]),
        np.array([0.0, 0.0, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        np.array([0.0, 0.5, 0.0]),
        np.array([10.0, 10.0, 100.0]),
        np.array([0.2, 0.2, 0.0]),
    )
    assert u[0] == pytest.approx(1.0)
    assert u[1] == pytest.approx(0.1)
    assert u[2] == MAX_JOINT_SPEED == 6.1395


def test_pd_on_floats_is_the_numpy_law_bit_for_bit():
    rng = np.random.default_rng(0)
    n, dt = 22, 0.02
    for k in range(200):
        t, t0, q, qd = rng.normal(0.0, 0.5 if k % 2 else 5.0, (4, n))
        t[:3], q[:3] = 0.0, [0.0, -0.0, 0.0]  # zero errors and their signs
        qd[3], t[4] = np.nan, np.inf  # a blow-up propagates as in numpy
        p, d = rng.uniform(0.0, 60.0, n), rng.uniform(0.0, 0.5, n)
        d[:10] = 0.0  # the upper body's
        lists = (t.tolist(), q.tolist(), qd.tolist(), p.tolist(), d.tolist())
        for prev in (None, t0):
            rate = np.zeros(n) if prev is None else (t - prev) / dt
            with np.errstate(invalid="ignore"):  # 0 * inf
                ref = pd_velocity(t, q, rate, qd, p, d)
            tl, ql, qdl, pl, dl = lists
            got = pd_velocity_list(tl, None if prev is None else prev.tolist(), ql, qdl, pl, dl, dt)
            assert np.array(got).tobytes() == ref.tobytes()


def test_pd_converges_on_a_velocity_joint():
    # a joint that follows its velocity command: q' = u
    q, dt = 0.0, 0.02
    for _ in range(200):
        q += dt * float(pd_velocity(np.array([0.5]), np.array([q]), 0.0, 0.0, 10.0, 0.0)[0])
    assert q == pytest.approx(0.5, abs=1e-6)


def test_leg_gains_map_the_papers_eight():
    p, d = leg_gains(np.arange(1.0, 9.0))
    # lj1..lj6: yaw-pitch, hip roll, hip pitch, knee, ankle pitch, ankle roll
    assert p.tolist() == [1.0, 7.0, 1.0, 3.0, 5.0, 7.0]
    assert d.tolist() == [2.0, 8.0, 2.0, 4.0, 6.0, 8.0]


def test_stride_grows_per_touchdown_up_to_alpha_max():
    rule = StrideRule(stride=0.02, alpha_max=0.05)
    assert rule.alpha == 0.0
    assert rule.touchdown() == pytest.approx(0.02)
    assert rule.touchdown() == pytest.approx(0.04)
    assert rule.touchdown() == 0.05
    assert rule.touchdown(3) == 0.05
    rule.reset()
    assert rule.alpha == 0.0


def test_stride_rule_off_uses_alpha_max():
    rule = StrideRule(stride=0.02, alpha_max=0.05, enabled=False)
    assert rule.alpha == 0.05 and rule.touchdown() == 0.05


def test_reward_terms_are_signed():
    t = reward_terms(2.0, -0.3, 4.0, c1=1.0, c2=0.1)
    assert t == {
        "reward_forward": 2.0,
        "reward_drift": -0.3,
        "reward_gyro": pytest.approx(-0.4),
        "reward_fall": 0.0,
    }
    assert reward_terms(2.0, 0.0, 0.0, 1.0, 0.1, fell=True, fall_penalty=3.0)["reward_fall"] == -3.0


@pytest.mark.parametrize(("s", "penalized"), [(1.6, False), (1.5, True)])
def test_eq8_is_the_env_terms_switched_by_paper_es(s, penalized):
    """Eq. (8) end to end: the env's signed terms, the task's metrics, paper-es's switch."""
    c1, c2 = 1.0, 0.1
    trials = [(2.0, 0.5, 3.0), (1.0, -0.2, 1.0)]  # (d, d_y, integral of |roll rate|)

    def result(d, d_y, gyro):
        terms = reward_terms(d, d_y, gyro, c1, c2, fell=True, fall_penalty=3.0)
        reward = sum(terms.values())
        info = {"forward_distance_m": d, **terms}
        return TrialResult.from_reward(reward, WalkTask.metrics(reward, info))

    opt = PaperES(3, budget=10, options={"mu": 2, "lam": 2, "init_batch": 2, "s": s})
    x = opt.ask()
    assert opt.tell(x, [result(*t) for t in trials]) == [-2.0, -1.0]  # initial draws: -d
    x = opt.ask()
    ranked = opt.tell(x, [result(*t) for t in trials])  # d_ave = 1.5 over parents and offspring
    eq8 = [d - c1 * abs(d_y) - c2 * g if penalized else d for d, d_y, g in trials]
    assert opt.penalized is penalized and opt.d_ave == 1.5
    assert ranked == pytest.approx(
        [-f for f in eq8], rel=0, abs=1e-12
    )  # the fall penalty is not in eq. (8)
