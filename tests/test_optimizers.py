"""Optimizer mechanics on plain numpy objectives (no env): contract, paper-es, cma, random."""

from __future__ import annotations

import math

import numpy as np
import pytest

from optimizers import OptionsError, ReplayMismatch, TrialResult, replay
from optimizers.base import describe_options
from optimizers.cma_es import CMAES
from optimizers.paper_es import PaperES
from optimizers.random_search import RandomSearch
from optimizers.registry import BUILTINS, Registry, RegistryError, default_registry

TARGET = np.linspace(-0.5, 0.5, 17)


def fake_result(x: np.ndarray, drift: float = 0.0, gyro: float = 0.0) -> TrialResult:
    """A trial result whose distance is a smooth function of x (peak 3 m at TARGET)."""
    d = 3.0 - float(np.sum((np.asarray(x, dtype=np.float64) - TARGET) ** 2))
    info = {"forward_distance_m": d, "sideways_drift_m": drift, "gyro_roll_integral_rad": gyro}
    return TrialResult(reward=d - abs(drift) - 0.1 * gyro, info=info)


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
                    "normalized": [float(v) for v in x[k]],
                    "reward": res[k].reward,
                    "info": res[k].info,
                    "fitness": fit[k],
                }
            )
    return records


ALL = [
    (PaperES, {"mu": 5, "lam": 5, "init_distance": -100.0, "init_batch": 5}),
    (CMAES, {"popsize": 6, "x0": "center"}),
    (RandomSearch, {"batch_size": 7}),
]


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=lambda v: getattr(v, "__name__", ""))
def test_contract_shapes_bounds_budget(cls, opts):
    opt = cls(seed=3, budget=23, options=opts)
    n = 0
    while not opt.done():
        x = opt.ask()
        assert x.dtype == np.float32 and x.ndim == 2 and x.shape[1] == 17
        assert np.all(np.abs(x) <= 1.0)
        with pytest.raises(RuntimeError):
            opt.ask()
        fit = opt.tell(x, [fake_result(v) for v in x])
        assert len(fit) == len(x) and all(isinstance(f, float) for f in fit)
        n += len(x)
    assert n == 23
    bx, bf, br = opt.best()
    assert bx.shape == (17,) and math.isfinite(bf) and br is not None


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=lambda v: getattr(v, "__name__", ""))
def test_same_seed_same_candidates_and_global_random_untouched(cls, opts):
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a = drive(cls(seed=5, budget=40, options=opts))
    after = np.random.get_state()[1]
    assert np.array_equal(before, after), "optimizer touched the global np.random"
    np.random.seed(999)  # perturbing the global generator must not matter
    b = drive(cls(seed=5, budget=40, options=opts))
    assert [r["normalized"] for r in a] == [r["normalized"] for r in b]
    c = drive(cls(seed=6, budget=40, options=opts))
    assert [r["normalized"] for r in a] != [r["normalized"] for r in c]


@pytest.mark.parametrize(("cls", "opts"), ALL, ids=lambda v: getattr(v, "__name__", ""))
def test_replay_restores_state_bit_for_bit(cls, opts):
    records = drive(cls(seed=1, budget=30, options=opts))
    fresh = cls(seed=1, budget=30, options=opts)
    used, pending = replay(fresh, records[:17])
    assert len(used) <= 17 and pending is not None  # stops at the first incomplete batch
    # continue from the pending batch and compare with the uninterrupted run
    cont = drive_from(fresh, pending, len(used))
    assert [r["normalized"] for r in records[len(used) :]] == [r["normalized"] for r in cont]
    assert fresh.state_dict() == replay_all(cls, opts, records).state_dict()


def drive_from(opt, pending, start):
    out = []
    x = pending
    while True:
        res = [fake_result(v) for v in x]
        opt.tell(x, res)
        out += [{"trial": start + len(out), "normalized": [float(v) for v in xi]} for xi in x]
        if opt.done():
            return out
        x = opt.ask()


def replay_all(cls, opts, records):
    o = cls(seed=1, budget=30, options=opts)
    used, pending = replay(o, records)
    assert pending is None and len(used) == len(records)
    return o


def test_replay_mismatch_fails_clearly():
    records = drive(RandomSearch(seed=1, budget=10))
    records[3]["normalized"][5] = float(
        np.nextafter(np.float32(records[3]["normalized"][5]), np.float32(2))
    )
    with pytest.raises(ReplayMismatch, match="trial 3"):
        replay(RandomSearch(seed=1, budget=10), records)
    records = drive(RandomSearch(seed=1, budget=10))
    records[2]["fitness"] += 1.0
    with pytest.raises(ReplayMismatch, match="fitness"):
        replay(RandomSearch(seed=1, budget=10), records)


def test_tell_checks_candidates_and_counts():
    opt = RandomSearch(seed=0, budget=10, options={"batch_size": 4})
    x = opt.ask()
    with pytest.raises(ValueError, match="differ"):
        opt.tell(x + 0.01, [fake_result(v) for v in x])
    with pytest.raises(ValueError, match="results"):
        opt.tell(x, [fake_result(v) for v in x[:2]])
    opt.tell(x, [fake_result(v) for v in x])


def test_options_validation_and_listing():
    with pytest.raises(OptionsError, match="unknown option"):
        PaperES(options={"nope": 1})
    with pytest.raises(OptionsError, match="integer"):
        PaperES(options={"mu": 2.5})
    with pytest.raises(OptionsError, match="crossover_rate"):
        PaperES(options={"crossover_rate": 2.0})
    with pytest.raises(OptionsError, match="x0"):
        CMAES(options={"x0": "left"})
    with pytest.raises(OptionsError, match="budget"):
        RandomSearch(budget=0)
    names = {o["name"]: o for o in describe_options(PaperES.Options)}
    assert names["mu"]["default"] == 40 and names["lam"]["default"] == 40
    assert names["crossover_rate"]["default"] == 0.05 and names["crossover_parents"]["doc"]
    assert all(o["doc"] for o in names.values())


# -- paper-es mechanics -----------------------------------------------------------------


def test_paper_es_initial_population_all_pass_threshold_and_counts_draws():
    threshold = -4.0  # about a third of uniform draws reach it (mean distance is -4.3)
    opt = PaperES(
        seed=2,
        budget=10_000,
        options={"mu": 10, "lam": 10, "init_distance": threshold, "init_batch": 8},
    )
    draws = 0
    while opt.initializing:
        x = opt.ask()
        opt.tell(x, [fake_result(v) for v in x])
        draws += len(x)
    assert opt.init_draws == draws and opt.n_told == draws > 10
    assert len(opt.parents) == 10 and len(opt._init_x) >= 10
    d = np.array([fake_result(p).info["forward_distance_m"] for p in opt.parents])
    assert np.all(d >= threshold)
    assert opt.report()["initial random draws"] == draws


def test_paper_es_elitism_never_loses_the_best():
    opt = PaperES(
        seed=4,
        budget=600,
        options={"mu": 8, "lam": 8, "init_distance": -1e9, "s": 1e9, "sigma": 0.3},
    )
    best_ever = -math.inf
    while not opt.done():
        x = opt.ask()
        fit = opt.tell(x, [fake_result(v) for v in x])
        best_ever = max(best_ever, max(fit))
        if not opt.initializing:
            assert opt.parent_fitness[0] == pytest.approx(best_ever, abs=0)
            assert opt.best()[1] == best_ever
            assert np.all(np.diff(opt.parent_fitness) <= 0)


def test_paper_es_crossover_rate_is_five_percent():
    opt = PaperES(seed=7, budget=20_000, options={"mu": 10, "lam": 50, "init_distance": -1e9})
    while not opt.done():
        x = opt.ask()
        opt.tell(x, [fake_result(v) for v in x])
    n, k = opt.n_children, opt.n_crossover
    assert n > 19_000
    p = k / n
    sd = math.sqrt(0.05 * 0.95 / n)
    assert abs(p - 0.05) < 4 * sd, (k, n)


def test_paper_es_crossover_child_is_centroid():
    opt = PaperES(
        seed=1,
        budget=100,
        options={
            "mu": 4,
            "lam": 20,
            "init_distance": -1e9,
            "crossover_rate": 1.0,
            "crossover_parents": 4,
            "mutate_after_crossover": False,
        },
    )
    x = opt.ask()
    opt.tell(x, [fake_result(v) for v in x])
    children = opt.ask()
    assert set(opt.last_origins) == {"crossover"}
    np.testing.assert_allclose(children, np.tile(opt.parents.mean(axis=0), (20, 1)), atol=1e-7)


def _drift_result(x):
    # constant drift and gyro: the penalized branch lowers fitness by 0.5 + 0.1 * 2.0
    return fake_result(x, drift=0.5, gyro=2.0)


def test_paper_es_fitness_switches_when_generation_mean_crosses_s():
    s = 2.5
    opt = PaperES(
        seed=3,
        budget=2000,
        options={
            "mu": 6,
            "lam": 6,
            "init_distance": -1e9,
            "s": s,
            "c1": 1.0,
            "c2": 0.1,
            "sigma": 0.05,
        },
    )
    saw_below = saw_above = False
    while not opt.done():
        x = opt.ask()
        res = [_drift_result(v) for v in x]
        d = np.array([r.info["forward_distance_m"] for r in res])
        fit = np.array(opt.tell(x, res))
        if d.mean() < s:
            np.testing.assert_allclose(fit, d)  # distance alone
            assert not opt.penalized
            saw_below = True
        else:
            np.testing.assert_allclose(fit, d - 0.5 - 0.2)  # eq. (8) penalized branch
            assert opt.penalized
            saw_above = True
            # parents re-scored under the same branch
            pd = np.array([fake_result(p).info["forward_distance_m"] for p in opt.parents])
            np.testing.assert_allclose(opt.parent_fitness, pd - 0.7)
    assert saw_below and saw_above
    assert opt.switch_generation is not None


def test_paper_es_latch_keeps_penalized_branch():
    opt = PaperES(
        seed=0,
        budget=100,
        options={"mu": 2, "lam": 2, "init_distance": -1e9, "s": -10.0, "latch_switch": True},
    )
    x = opt.ask()
    opt.tell(x, [_drift_result(v) for v in x])
    assert opt.penalized
    x = opt.ask()
    far = [
        TrialResult(
            0.0,
            {"forward_distance_m": -50.0, "sideways_drift_m": 1.0, "gyro_roll_integral_rad": 0.0},
        )
        for _ in x
    ]
    fit = opt.tell(x, far)  # mean -50 < s, but the branch is latched
    assert opt.penalized and fit == [-51.0, -51.0]


# -- cma ----------------------------------------------------------------------------------


def test_cma_improves_and_respects_bounds():
    opt = CMAES(seed=0, budget=600, options={"popsize": 10, "x0": "center", "sigma0": 0.3})
    drive(opt)
    assert opt.best()[1] > 2.9


def test_cma_flat_fitness_restarts_then_ends_cleanly():
    flat = lambda x: TrialResult(0.0, {"forward_distance_m": 0.0})  # noqa: E731
    opt = CMAES(seed=0, budget=1000, options={"popsize": 6, "x0": "center", "restarts": 2})
    recs = drive(opt, flat)
    assert opt.done() and opt.restart_count == 2
    assert len(recs) < 1000  # ended before the budget, without an exception
    assert opt.report()["ended before budget"] is True


def test_cma_partial_last_batch():
    opt = CMAES(seed=0, budget=14, options={"popsize": 6, "x0": "center"})
    sizes = []
    while not opt.done():
        x = opt.ask()
        sizes.append(len(x))
        opt.tell(x, [fake_result(v) for v in x])
    assert sizes == [6, 6, 2]


# -- registry -----------------------------------------------------------------------------


def test_registry_builtins_entry_points_and_errors():
    reg = default_registry()
    assert set(BUILTINS) <= set(reg.names())
    assert reg.get("paper-es") is PaperES and reg.get("cma") is CMAES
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
