"""Optimizer mechanics on plain numpy objectives (no env): contract, paper-es, cma, random."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import optimizers
from optimizers import INVALID_LOSS, OptionsError, ReplayMismatch, TrialResult, replay
from optimizers.base import describe_options, options_from_dict
from optimizers.cma_es import CMAES, default_popsize, restart_seed
from optimizers.paper_es import PaperES
from optimizers.random_search import RandomSearch
from optimizers.registry import BUILTINS, Registry, RegistryError, default_registry

DIM = 17
TARGET = np.linspace(-0.5, 0.5, DIM)


def fake_result(x: np.ndarray, penalty: float = 0.0) -> TrialResult:
    """A trial whose distance is a smooth function of x (peak 3 at TARGET); loss -(d - penalty)."""
    x = np.asarray(x, dtype=np.float64)
    d = 3.0 - float(np.sum((x - TARGET[: len(x)]) ** 2))
    return TrialResult(loss=penalty - d, metrics={"distance": d, "penalty": penalty})


def drive(opt, result_fn=fake_result, max_batches: int = 10_000):
    """Run ask/tell to the end; return the logged records (replay format)."""
    records = []
    for _ in range(max_batches):
        if opt.done():
            break
        x = opt.ask()
        res = [result_fn(xi) for xi in x]
        fit = opt.tell(x, res)
        for k in range(len(x)):
            records.append(
                {
                    "trial": len(records),
                    "x": [float(v) for v in x[k]],
                    **res[k].to_json(),
                    "ranked_loss": fit[k],
                }
            )
    return records


ALL = [
    (PaperES, {"mu": 5, "lam": 5, "init_batch": 5}),
    (CMAES, {"popsize": 6}),
    (RandomSearch, {"batch_size": 7}),
]
IDS = ["paper-es", "cma", "random"]


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=IDS)
def test_contract_shapes_bounds_budget(cls, opts):
    opt = cls(dim=DIM, seed=3, budget=23, options=opts)
    n = 0
    while not opt.done():
        x = opt.ask()
        assert x.dtype == np.float64 and x.ndim == 2 and x.shape[1] == DIM
        assert np.all(np.abs(x) <= 1.0)
        assert opt.last_origins is None or len(opt.last_origins) == len(x)
        with pytest.raises(RuntimeError):
            opt.ask()
        fit = opt.tell(x, [fake_result(v) for v in x])
        assert len(fit) == len(x) and all(isinstance(f, float) for f in fit)
        n += len(x)
    assert n == 23
    bx, bf, br = opt.best()
    assert bx.shape == (DIM,) and bx.dtype == np.float64 and math.isfinite(bf) and br is not None
    r = opt.recommend()
    assert r.shape == (DIM,) and r.dtype == np.float64 and np.all(np.abs(r) <= 1.0)


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=IDS)
def test_same_seed_same_candidates_and_global_random_untouched(cls, opts):
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a = drive(cls(dim=DIM, seed=5, budget=40, options=opts))
    after = np.random.get_state()[1]
    assert np.array_equal(before, after), "optimizer touched the global np.random"
    np.random.seed(999)  # perturbing the global generator must not matter
    b = drive(cls(dim=DIM, seed=5, budget=40, options=opts))
    assert [r["x"] for r in a] == [r["x"] for r in b]
    c = drive(cls(dim=DIM, seed=6, budget=40, options=opts))
    assert [r["x"] for r in a] != [r["x"] for r in c]


BOUNDS = (np.linspace(-3.0, 0.0, DIM), np.linspace(1.0, 10.0, DIM))


@pytest.mark.parametrize("bounds", [(-1.0, 1.0), BOUNDS], ids=["unit", "asym"])
@pytest.mark.parametrize(("cls", "opts"), ALL, ids=IDS)
def test_replay_restores_state_bit_for_bit(cls, opts, bounds):
    mk = lambda: cls(dim=DIM, seed=1, budget=30, options=opts, bounds=bounds)  # noqa: E731
    records = drive(mk())
    fresh = mk()
    used, pending = replay(fresh, records[:17])
    assert len(used) <= 17 and pending is not None  # stops at the first incomplete batch
    # continue from the pending batch and compare with the uninterrupted run
    cont = drive_from(fresh, pending, len(used))
    assert [r["x"] for r in records[len(used) :]] == [r["x"] for r in cont]
    full = mk()
    used, pending = replay(full, records)
    assert pending is None and len(used) == len(records)
    assert fresh.state_dict() == full.state_dict()


def drive_from(opt, pending, start):
    out = []
    x = pending
    while True:
        opt.tell(x, [fake_result(v) for v in x])
        out += [{"trial": start + len(out), "x": [float(v) for v in xi]} for xi in x]
        if opt.done():
            return out
        x = opt.ask()


def test_replay_x_key_and_mismatch_fails_clearly():
    records = drive(RandomSearch(dim=DIM, seed=1, budget=10))
    moved = [dict(r, normalized=r["x"]) for r in records]
    for r in moved:
        del r["x"]
    used, pending = replay(RandomSearch(dim=DIM, seed=1, budget=10), moved, x_key="normalized")
    assert len(used) == 10 and pending is None
    records[3]["x"][5] = float(np.nextafter(records[3]["x"][5], 2.0))  # one ulp (float64)
    with pytest.raises(ReplayMismatch, match="trial 3"):
        replay(RandomSearch(dim=DIM, seed=1, budget=10), records)
    records = drive(RandomSearch(dim=DIM, seed=1, budget=10))
    records[2]["ranked_loss"] += 1.0
    with pytest.raises(ReplayMismatch, match="ranked loss"):
        replay(RandomSearch(dim=DIM, seed=1, budget=10), records)


def test_tell_checks_candidates_and_counts_and_accepts_floats():
    opt = RandomSearch(dim=DIM, seed=0, budget=10, options={"batch_size": 4})
    x = opt.ask()
    with pytest.raises(ValueError, match="differ"):
        opt.tell(x + 1e-12, [fake_result(v) for v in x])
    with pytest.raises(ValueError, match="differ"):
        opt.tell(x.astype(np.float32), [fake_result(v) for v in x])
    with pytest.raises(ValueError, match="losses"):
        opt.tell(x, [fake_result(v) for v in x[:2]])
    with pytest.raises(TypeError):
        opt.tell(x, ["a"] * 4)
    with pytest.raises(TypeError, match="results"):
        opt.tell(x, results=[1.0] * 4)  # 0.1's keyword (then values to maximize)
    fit = opt.tell(x, [1.0, 2, np.float32(-3.5), -1.0])  # plain numbers are losses
    assert fit == [1.0, 2.0, -3.5, -1.0]
    best = opt.best()
    assert best.loss == best[1] == -3.5 and opt.best_trial == 2
    assert best.result == TrialResult(loss=-3.5)
    assert np.array_equal(best.x, x[2]) and np.array_equal(opt.recommend(), x[2])


def test_trial_result_json_round_trip_and_from_reward():
    r = TrialResult(loss=1.5, metrics={"distance": 2}, info={"fell": True})
    assert r.to_json() == {"loss": 1.5, "metrics": {"distance": 2.0}, "info": {"fell": True}}
    assert TrialResult.from_json(r.to_json()) == r
    assert TrialResult.from_json({"loss": 3}) == TrialResult(loss=3.0)
    assert TrialResult(loss=0.0, metrics={"d": math.nan}).finite is False
    assert TrialResult.from_reward(2.5, {"distance": 1.0}) == TrialResult(
        loss=-2.5, metrics={"distance": 1.0}
    )


def test_maximizing_calls_of_0_1_fail_loudly():
    """0.1's TrialResult(value) maximized; every spelling of it that can be seen is refused."""
    with pytest.raises(TypeError, match="loss"):
        TrialResult(1.5)  # positional: was the value to maximize
    with pytest.raises(TypeError, match="from_reward"):
        TrialResult(value=1.5)
    with pytest.raises(TypeError, match="loss="):
        TrialResult(metrics={"distance": 1.0})
    with pytest.raises(AttributeError, match="loss"):
        _ = TrialResult(loss=1.0).value
    with pytest.raises(ValueError, match="loss"):
        TrialResult.from_json({"value": 1.5, "metrics": {}})
    with pytest.raises(TypeError, match="rank_losses"):

        class OldHook(RandomSearch):  # noqa: F841 - defining it is the test
            def fitness(self, results):
                return np.array([r.loss for r in results])

    with pytest.raises(TypeError, match="losses"):

        class OldTell(optimizers.Optimizer):  # noqa: F841
            def _tell(self, candidates, results, fitness):
                del candidates, results, fitness

    assert not hasattr(optimizers, "FLOOR")  # renamed INVALID_LOSS, of the other sign


def test_bad_arguments_raise_options_error():
    with pytest.raises(OptionsError, match="dim"):
        RandomSearch(dim=0)
    with pytest.raises(OptionsError, match="dim"):
        RandomSearch(dim=2.0)
    with pytest.raises(OptionsError, match="shape"):
        RandomSearch(dim=3, bounds=(np.zeros(2), 1.0))
    with pytest.raises(OptionsError, match="low < high"):
        RandomSearch(dim=3, bounds=(1.0, 1.0))
    with pytest.raises(OptionsError, match="low < high"):
        RandomSearch(dim=2, bounds=([0.0, 2.0], [1.0, 1.0]))
    with pytest.raises(OptionsError, match="finite"):
        RandomSearch(dim=2, bounds=(-np.inf, 1.0))
    with pytest.raises(OptionsError, match="pair"):
        RandomSearch(dim=2, bounds=(0.0, 1.0, 2.0))
    with pytest.raises(OptionsError, match="inside"):
        CMAES(dim=2, x0=[0.0, 1.5])
    with pytest.raises(OptionsError, match="shape"):
        CMAES(dim=2, x0=[0.0])
    with pytest.raises(OptionsError, match="budget"):
        RandomSearch(dim=2, budget=0)
    with pytest.raises(OptionsError, match="seed"):
        RandomSearch(dim=2, seed=-1)


def test_options_validation_and_listing():
    with pytest.raises(OptionsError, match="unknown option"):
        PaperES(DIM, options={"nope": 1})
    with pytest.raises(OptionsError, match="unknown option"):
        PaperES(DIM, options={"c1": 1.0})  # the problem supplies the weighted penalty
    with pytest.raises(OptionsError, match="unknown option"):
        CMAES(DIM, options={"x0": "center"})  # the start is the constructor's x0
    with pytest.raises(OptionsError, match="integer"):
        PaperES(DIM, options={"mu": 2.5})
    with pytest.raises(OptionsError, match="crossover_rate"):
        PaperES(DIM, options={"crossover_rate": 2.0})
    with pytest.raises(OptionsError, match="crossover_parents"):
        PaperES(DIM, options={"crossover_parents": 1})
    with pytest.raises(OptionsError, match="crossover_parents"):
        PaperES(DIM, options={"mu": 4, "crossover_parents": 5})
    with pytest.raises(OptionsError, match="number or null"):
        PaperES(DIM, options={"init_threshold": "0.3"})
    with pytest.raises(OptionsError, match="number or null"):
        PaperES(DIM, options={"init_threshold": True})
    assert PaperES(DIM, options={"init_threshold": 1}).options.init_threshold == 1.0
    assert options_from_dict(PaperES.Options, {"init_threshold": None}).init_threshold is None
    with pytest.raises(OptionsError, match="popsize"):
        CMAES(DIM, options={"popsize": 1})
    names = {o["name"]: o for o in describe_options(PaperES.Options)}
    assert names["mu"]["default"] == 40 and names["lam"]["default"] == 40
    assert names["crossover_rate"]["default"] == 0.05 and names["crossover_parents"]["doc"]
    assert names["init_threshold"]["type"] == "float | None"
    assert "c1" not in names and "c2" not in names and "init_distance" not in names
    assert all(o["doc"] for o in names.values())


# -- bounds mapping -------------------------------------------------------------------------


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=IDS)
def test_points_inside_per_coordinate_bounds(cls, opts):
    lo, hi = BOUNDS
    opt = cls(dim=DIM, seed=0, budget=200, options=opts, bounds=BOUNDS)
    assert opt.lower.dtype == np.float64 and np.array_equal(opt.lower, lo)
    seen = []
    while not opt.done():
        x = opt.ask()
        assert np.all(x >= lo) and np.all(x <= hi)
        seen.append(x)
        opt.tell(x, [float(np.sum(v**2)) for v in x])
    seen = np.concatenate(seen)
    assert np.all(seen.max(axis=0) - seen.min(axis=0) > 0.05 * (hi - lo))  # the box is used
    r = opt.recommend()
    assert np.all(r >= lo) and np.all(r <= hi)


def test_default_bounds_mapping_is_identity_exactly():
    opt = RandomSearch(dim=DIM, seed=0, budget=16)
    raw = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(0,))).uniform(
        -1.0, 1.0, size=(16, DIM)
    )
    assert np.array_equal(opt.ask().view(np.uint64), raw.view(np.uint64))
    scaled = RandomSearch(dim=DIM, seed=0, budget=16, bounds=(0.0, 4.0)).ask()
    np.testing.assert_allclose(scaled, 2.0 + 2.0 * raw, rtol=0, atol=1e-15)


def test_cma_honours_x0_and_sigma_in_half_widths():
    lo, hi = np.zeros(DIM), np.full(DIM, 10.0)
    x0 = np.full(DIM, 7.0)
    opt = CMAES(dim=DIM, seed=0, budget=1000, bounds=(lo, hi), x0=x0, options={"sigma0": 0.01})
    assert np.array_equal(opt.x0, x0) and np.allclose(opt.x0_unit, 0.4)
    np.testing.assert_allclose(opt.recommend(), x0, atol=1e-12)
    x = opt.ask()
    assert np.all(np.abs(x - 7.0) < 0.5)  # sigma0 0.01 of the half-width 5
    opt2 = CMAES(dim=DIM, seed=0, budget=100)
    assert np.all(np.abs(opt2.ask().mean(axis=0)) < 0.5)  # the box centre without x0


def test_cma_uniform_start_is_paper_es_first_random_individual():
    lo, hi = np.zeros(DIM), np.full(DIM, 10.0)
    x0 = np.full(DIM, 7.0)  # ignored by start="uniform"
    for seed in (0, 3):
        es = PaperES(DIM, seed=seed, budget=200, bounds=(lo, hi))
        first = es.ask()[0]
        opt = CMAES(
            DIM, seed=seed, budget=200, bounds=(lo, hi), x0=x0, options={"start": "uniform"}
        )
        np.testing.assert_allclose(opt.recommend(), first, rtol=0, atol=1e-12)
        assert not opt.starts_from_x0
        assert CMAES(DIM, seed=seed, bounds=(lo, hi), x0=x0).starts_from_x0
        assert not np.allclose(first, x0)
    other = CMAES(DIM, seed=1, budget=200, options={"start": "uniform"}).recommend()
    assert not np.allclose(
        other, CMAES(DIM, seed=0, budget=200, options={"start": "uniform"}).recommend()
    )
    with pytest.raises(OptionsError, match="start must be 'x0' or 'uniform'"):
        CMAES(DIM, options={"start": "centre"})


def test_a_cma_run_from_a_uniform_start_has_no_start_to_keep():
    from nao_walk_runs.driver import has_start

    cfg = {"optimizer": "cma"}
    assert has_start(cfg, CMAES(DIM, x0=np.zeros(DIM)))
    assert not has_start(cfg, CMAES(DIM, x0=np.zeros(DIM), options={"start": "uniform"}))


# -- paper-es mechanics -----------------------------------------------------------------


def test_paper_es_initial_population_all_pass_threshold_and_counts_draws():
    threshold = -4.0  # about a third of uniform draws reach it (mean distance is -4.3)
    opt = PaperES(
        DIM,
        seed=2,
        budget=10_000,
        options={"mu": 10, "lam": 10, "init_threshold": threshold, "init_batch": 8},
    )
    draws = 0
    while opt.initializing:
        x = opt.ask()
        assert set(opt.last_origins) == {"init"}
        opt.tell(x, [fake_result(v) for v in x])
        draws += len(x)
    assert opt.init_draws == draws and opt.n_told == draws > 10
    assert len(opt.parents) == 10 and len(opt._init) >= 10
    d = np.array([fake_result(p).metrics["distance"] for p in opt.parents])
    assert np.all(d >= threshold)
    assert opt.report()["initial random draws"] == draws


def test_paper_es_init_threshold_none_takes_first_draws_and_minus_loss_as_distance():
    opt = PaperES(3, seed=0, budget=100, options={"mu": 4, "lam": 4, "init_batch": 4})
    x = opt.ask()
    fit = opt.tell(x, [1e6, 2e6, -5.0, -1.0])  # plain losses: distance = -loss
    assert not opt.initializing and opt.init_draws == 4
    assert fit == [1e6, 2e6, -5.0, -1.0]
    assert opt.parent_trials == [2, 3, 0, 1]
    assert np.array_equal(opt.recommend(), x[2]) and opt.best_trial == 2


def test_paper_es_budget_spent_during_init_best_is_best_draw():
    opt = PaperES(DIM, seed=0, budget=12, options={"init_threshold": 100.0, "init_batch": 5})
    recs = drive(opt)
    assert len(recs) == 12 and opt.initializing and opt.done()
    losses = [r["ranked_loss"] for r in recs]
    assert opt.best().loss == min(losses) and opt.best_trial == int(np.argmin(losses))
    assert np.array_equal(opt.recommend(), np.array(recs[opt.best_trial]["x"]))


def test_paper_es_elitism_never_loses_the_best():
    opt = PaperES(DIM, seed=4, budget=600, options={"mu": 8, "lam": 8, "s": 1e9, "sigma": 0.3})
    best_ever = math.inf
    while not opt.done():
        x = opt.ask()
        fit = opt.tell(x, [fake_result(v) for v in x])
        best_ever = min(best_ever, min(fit))
        if not opt.initializing:
            assert opt.parent_fitness[0] == -best_ever  # eq. (8), maximized
            assert opt.best().loss == best_ever
            assert np.array_equal(opt.recommend(), opt.best()[0])
            assert np.all(np.diff(opt.parent_fitness) <= 0)


def test_paper_es_crossover_rate_is_five_percent():
    opt = PaperES(DIM, seed=7, budget=20_000, options={"mu": 10, "lam": 50})
    while not opt.done():
        x = opt.ask()
        opt.tell(x, [fake_result(v) for v in x])
    n, k = opt.n_children, opt.n_crossover
    assert n > 19_000
    p = k / n
    sd = math.sqrt(0.05 * 0.95 / n)
    assert abs(p - 0.05) < 4 * sd, (k, n)


def _one_generation(options):
    opt = PaperES(DIM, seed=1, budget=100, options={"mu": 4, "lam": 20, **options})
    x = opt.ask()
    opt.tell(x, [fake_result(v) for v in x])
    return opt, opt.ask()


def test_paper_es_crossover_default_is_centroid_of_all_parents_unmutated():
    opt, children = _one_generation({"crossover_rate": 1.0})
    assert opt.options.crossover_parents == 0 and opt.options.mutate_after_crossover is False
    assert set(opt.last_origins) == {"crossover"}
    assert np.array_equal(children, np.tile(opt.parents.mean(axis=0), (20, 1)))


def test_paper_es_crossover_k_parents_and_mutation():
    opt, children = _one_generation({"crossover_rate": 1.0, "crossover_parents": 2})
    pairs = [(opt.parents[i] + opt.parents[j]) / 2 for i in range(4) for j in range(i + 1, 4)]
    for c in children:
        assert min(np.max(np.abs(c - m)) for m in pairs) < 1e-12
    assert len({tuple(c) for c in children}) > 1
    opt, children = _one_generation(
        {"crossover_rate": 1.0, "crossover_parents": 0, "mutate_after_crossover": True}
    )
    dev = children - opt.parents.mean(axis=0)
    assert 0.1 < np.std(dev) < 0.3  # sigma 0.2 around the centroid (clipping aside)
    opt, children = _one_generation({"crossover_rate": 0.0})
    assert set(opt.last_origins) == {"mutation"}


def test_paper_es_fitness_switches_when_generation_mean_crosses_s():
    s = 2.5
    opt = PaperES(DIM, seed=3, budget=2000, options={"mu": 6, "lam": 6, "s": s, "sigma": 0.05})
    saw_below = saw_above = False
    pen = lambda x: fake_result(x, penalty=0.7)  # noqa: E731
    while not opt.done():
        init = opt.initializing
        parent_d = opt.parent_distance.copy()
        x = opt.ask()
        res = [pen(v) for v in x]
        d = np.array([r.metrics["distance"] for r in res])
        fit = -np.array(opt.tell(x, res))  # eq. (8)'s fitness: the ranked loss negated
        if init:
            np.testing.assert_array_equal(fit, d)
            continue
        d_ave = np.mean(np.concatenate([parent_d, d]))  # parents and offspring
        assert opt.d_ave == pytest.approx(d_ave, rel=1e-12)
        if d_ave < s:
            np.testing.assert_array_equal(fit, d)  # distance alone
            assert not opt.penalized
            saw_below = True
        else:
            np.testing.assert_allclose(fit, d - 0.7, rtol=0, atol=1e-12)  # penalized branch
            assert opt.penalized
            saw_above = True
            # parents re-scored under the same branch
            np.testing.assert_allclose(opt.parent_fitness, opt.parent_distance - 0.7, atol=1e-12)
    assert saw_below and saw_above
    assert opt.switch_generation is not None


def test_paper_es_d_ave_counts_parents_and_offspring():
    # parents walk 2.0; offspring 0.0; mean over both is 1.0 >= s = 1.0: penalized.
    # (The offspring alone, 0.0 < s, would give distance alone.)
    opt = PaperES(2, seed=0, budget=100, options={"mu": 2, "lam": 2, "init_batch": 2, "s": 1.0})
    x = opt.ask()
    opt.tell(x, [TrialResult(loss=-1.5, metrics={"distance": 2.0, "penalty": 0.5})] * 2)
    assert opt.d_ave == 2.0 and opt.penalized
    x = opt.ask()
    fit = opt.tell(x, [TrialResult(loss=0.5, metrics={"distance": 0.0, "penalty": 0.5})] * 2)
    assert opt.d_ave == 1.0 and opt.penalized and fit == [0.5, 0.5]


def test_paper_es_latch_keeps_penalized_branch():
    opt = PaperES(
        DIM, seed=0, budget=100, options={"mu": 2, "lam": 2, "s": -10.0, "latch_switch": True}
    )
    x = opt.ask()
    opt.tell(x, [fake_result(v, penalty=0.7) for v in x])
    assert opt.penalized
    x = opt.ask()
    far = [TrialResult(loss=501.0, metrics={"distance": -500.0, "penalty": 1.0}) for _ in x]
    fit = opt.tell(x, far)  # mean < s, but the branch is latched
    assert opt.penalized and fit == [501.0, 501.0]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_paper_es_non_finite_never_parent_nor_in_d_ave(bad):
    opt = PaperES(2, seed=0, budget=100, options={"mu": 2, "lam": 3, "init_batch": 4, "s": 1.0})
    x = opt.ask()
    init = [
        TrialResult(loss=bad, metrics={"distance": 5.0}),  # bad loss: invalid, distance fine
        TrialResult(loss=-0.5, metrics={"distance": bad}),
        TrialResult(loss=-0.3, metrics={"distance": 0.4, "penalty": 0.1}),
        TrialResult(loss=-0.6, metrics={"distance": 0.6, "penalty": bad}),
    ]
    fit = opt.tell(x, init)
    assert fit[0] == fit[1] == fit[3] == INVALID_LOSS and fit[2] == -0.4
    assert opt.initializing  # only one valid draw accepted
    x = opt.ask()
    fit = opt.tell(
        x, [TrialResult(loss=-0.3, metrics={"distance": 0.3})] + [TrialResult(loss=1e12)] * 3
    )
    assert not opt.initializing and opt.parent_trials == [2, 4]
    # d_ave over the accepted draws: the valid ones of both batches
    assert opt.d_ave == pytest.approx((0.4 + 0.3 - 3e12) / 5) and not opt.penalized
    assert opt.best_trial == 2 and opt.best().loss == -0.4
    # offspring: huge invalid distances must not flip the branch or enter the parents
    x = opt.ask()
    res = [
        TrialResult(loss=-1e9, metrics={"distance": bad}),
        TrialResult(loss=bad, metrics={"distance": 1e9}),
        # valid but terrible: still ahead of invalid
        TrialResult(loss=1e15, metrics={"distance": -1e15}),
    ]
    fit = opt.tell(x, res)
    assert fit[:2] == [INVALID_LOSS, INVALID_LOSS] and fit[2] == 1e15
    assert opt.d_ave == pytest.approx((0.4 + 0.3 - 1e15) / 3)
    assert opt.parent_trials == [2, 4] and np.all(np.isfinite(opt.parent_fitness))
    # all-invalid offspring keep the parents and d_ave over the parents alone
    x = opt.ask()
    opt.tell(x, [bad] * 3)
    assert opt.parent_trials == [2, 4] and opt.d_ave == pytest.approx(0.35)


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=IDS)
def test_non_finite_never_best_ahead_of_finite(cls, opts):
    opt = cls(dim=3, seed=0, budget=40, options=opts)
    x = opt.ask()
    vals = [math.nan] * len(x)
    vals[-1] = 1e20  # the only valid trial, a loss far above INVALID_LOSS
    fit = opt.tell(x, vals)
    assert fit[:-1] == [INVALID_LOSS] * (len(x) - 1)
    assert opt.best_trial == len(x) - 1 and opt.best().loss == 1e20
    while not opt.done():
        x = opt.ask()
        opt.tell(x, [-math.inf] * len(x))  # "the smallest loss" but invalid
    assert opt.best_trial == len(vals) - 1 and opt.best().loss == 1e20


# -- cma ----------------------------------------------------------------------------------


def test_cma_improves_and_default_popsize():
    assert default_popsize(17) == 12 and default_popsize(1) == 4 and default_popsize(5) == 8
    opt = CMAES(DIM, seed=0, budget=600, options={"sigma0": 0.3})
    assert opt.popsize == 12 and len(opt.ask()) == 12
    opt = CMAES(DIM, seed=0, budget=600, options={"popsize": 10, "sigma0": 0.3})
    drive(opt)
    assert opt.best().loss < -2.9
    # the mean: near the best, inside the box
    assert np.max(np.abs(opt.recommend() - TARGET)) < 0.2


def test_cma_asks_exactly_what_pycma_asks():
    import cma

    dim, seed, budget = 5, 3, 8 * 6
    opt = optimizers.make("cma", dim=dim, seed=seed, budget=budget)
    es = cma.CMAEvolutionStrategy(
        np.zeros(dim).tolist(),
        0.3,
        {
            "bounds": [-1.0, 1.0],
            "popsize": 8,
            "randn": np.random.RandomState(restart_seed(seed, 0)).randn,
            "seed": np.nan,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        },
    )
    f = lambda v: float(np.sum((v - 0.3) ** 2))  # noqa: E731
    for _ in range(6):
        x = opt.ask()
        ref = np.array(es.ask(), dtype=np.float64)
        assert x.dtype == np.float64 and np.array_equal(x, ref)
        opt.tell(x, [f(v) for v in x])
        es.tell(list(ref), [f(v) for v in ref])
    assert opt.done()
    np.testing.assert_array_equal(opt.recommend(), np.clip(es.result.xfavorite, -1, 1))


def test_cma_restart_seeds_distinct():
    seeds = {restart_seed(s, k) for s in (0, 1, 1000, 1001) for k in range(10)}
    assert len(seeds) == 40
    assert restart_seed(0, 1) != restart_seed(1000, 0)
    assert restart_seed(7, 2) == int(
        np.random.SeedSequence(7, spawn_key=(0, 2)).generate_state(1, dtype=np.uint32)[0]
    )


def test_cma_flat_fitness_restarts_then_ends_cleanly():
    opt = CMAES(DIM, seed=0, budget=1000, options={"popsize": 6, "restarts": 2})
    recs = drive(opt, lambda x: TrialResult(loss=0.0))
    assert opt.done() and opt.restart_count == 2
    assert len(recs) < 1000  # ended before the budget, without an exception
    assert opt.report()["ended before budget"] is True


class WarmUpNaN:
    """The issue's objective: NaN for the first ``n_bad`` calls, then a shifted sphere."""

    def __init__(self, n_bad: int = 60, optimum: float = 0.3) -> None:
        self.calls, self.n_bad, self.optimum = 0, n_bad, optimum

    def __call__(self, x: np.ndarray) -> float:
        self.calls += 1
        return math.nan if self.calls <= self.n_bad else float(np.sum((x - self.optimum) ** 2))


@pytest.mark.parametrize("name", ["cma", "paper-es", "random"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_invalid_first_generations_spend_no_restart_and_the_whole_budget(name, seed):
    # NaN for the first 60 of 400 calls, d = 2: cma used to stop with tolfun on the
    # flat batches, restart from an invalid "best" 9 times and end at 60 calls, fun nan.
    f = WarmUpNaN()
    res = optimizers.minimize(f, 2, optimizer=name, budget=400, seed=seed)
    assert res.nfev == f.calls == 400
    assert math.isfinite(res.fun) and res.fun == float(np.sum((res.x - 0.3) ** 2))
    assert np.max(np.abs(res.x - 0.3)) < {"cma": 1e-4, "paper-es": 0.02, "random": 0.1}[name]


def test_cma_all_invalid_batches_are_resampled_not_told():
    opt = CMAES(2, seed=0, budget=400)
    assert opt.popsize == 6
    f = WarmUpNaN()
    ranked, asked = [], []
    while opt.generation < 10:  # the 60 invalid calls: 10 batches of 6
        x = opt.ask()
        asked += [tuple(v) for v in x]
        ranked += opt.tell(x, [f(v) for v in x])
    assert ranked == [INVALID_LOSS] * 60
    assert opt._es.countiter == 0 and opt.resampled == 10 and opt.restart_count == 0
    assert not opt._best_valid and np.array_equal(opt.recommend(), np.zeros(2))
    x = opt.ask()  # new draws from pycma's unchanged first distribution
    asked += [tuple(v) for v in x]
    assert len(set(asked)) == 66
    opt.tell(x, [f(v) for v in x])
    assert opt._es.countiter == 1 and opt._best_valid
    assert opt.report()["resampled batches (no valid trial)"] == 10
    assert opt.state_dict()["resampled"] == 10


def test_cma_never_valid_spends_the_budget_and_reports_nan():
    f = lambda x: math.nan  # noqa: E731
    res = optimizers.minimize(f, 3, optimizer="cma", budget=100, seed=0)
    assert res.nfev == 100 and math.isnan(res.fun)


def test_cma_partial_last_batch():
    opt = CMAES(DIM, seed=0, budget=14, options={"popsize": 6})
    sizes = []
    while not opt.done():
        x = opt.ask()
        sizes.append(len(x))
        opt.tell(x, [fake_result(v) for v in x])
    assert sizes == [6, 6, 2]


# -- make / minimize / registry -----------------------------------------------------------


def test_make_and_minimize():
    opt = optimizers.make("random", 4, seed=1, budget=10, bounds=None)
    assert isinstance(opt, RandomSearch) and np.array_equal(opt.lower, -np.ones(4))
    opt = optimizers.make("paper-es", 4, options={"mu": 3}, bounds=(0.0, 2.0), x0=[1.0] * 4)
    assert opt.options.mu == 3 and np.array_equal(opt.x0, np.ones(4))
    with pytest.raises(RegistryError):
        optimizers.make("nope", 3)
    shift = np.array([0.5, -0.25, 1.5])
    f = lambda x: float(np.sum((x - shift) ** 2)) + 1.0  # noqa: E731
    res = optimizers.minimize(f, 3, optimizer="cma", budget=400, seed=0, bounds=(-2.0, 2.0))
    assert isinstance(res, optimizers.MinimizeResult)
    assert res.nfev == 400 and res.optimizer == "cma" and res.nit == 400 // 7 + 1
    assert res.fun == f(res.x) and res.fun < 1.0 + 1e-6
    res = optimizers.minimize(f, 3, optimizer="paper-es", budget=100, seed=0)
    assert res.nfev == 100 and res.fun == f(res.x) and np.all(np.abs(res.x) <= 1)


def test_import_does_not_pull_in_env_or_physics():
    code = (
        "import sys, numpy as np, optimizers\n"
        "for name in ('paper-es', 'cma', 'random'):\n"
        "    optimizers.minimize(lambda x: float(np.sum(x**2)), 3, optimizer=name, budget=50)\n"
        "    optimizers.make(name, 3).ask()\n"
        "bad = [m for m in ('gymnasium', 'pybullet', 'nao_walk_env') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_registry_builtins_entry_points_and_errors():
    reg = default_registry()
    assert set(BUILTINS) <= set(reg.names())
    assert reg.get("paper-es") is PaperES and reg.get("cma") is CMAES
    opt = reg.create("random", dim=2, seed=0, budget=5, bounds=(0.0, 1.0))
    assert isinstance(opt, RandomSearch) and opt.dim == 2
    with pytest.raises(RegistryError, match="unknown optimizer 'nope'; known: .*paper-es"):
        reg.get("nope")
    r = Registry()
    r.register("x", RandomSearch)
    r.register("x", RandomSearch)  # same factory: fine
    with pytest.raises(RegistryError, match="registered twice"):
        r.register("x", PaperES)
    r.register("broken", "no_such_module_xyz:Thing")
    with pytest.raises(RegistryError, match="failed to load"):
        r.get("broken")
