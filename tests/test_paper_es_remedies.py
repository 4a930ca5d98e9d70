"""paper-es's remedies for the elite's luck (re-scoring parents, comma-selection).

On cheap numpy problems whose every trial draws its own noise from its trial
index (as a run gives every trial its own reset seeds), so that asking a
parent again is a fresh draw and a run is reproducible by replay.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from optimizers import INVALID_LOSS, OptionsError, TrialResult, replay
from optimizers.paper_es import PaperES

CENTRE = 0.3


def noisy(x: np.ndarray, trial: int, seed: int = 11) -> TrialResult:
    """A noisy sphere with a penalty: distance ``1 - |x - c|^2`` plus noise, trial-seeded."""
    g = np.random.default_rng([seed, trial])
    d = 1.0 - float(np.sum((x - CENTRE) ** 2)) + 0.3 * g.standard_normal()
    p = 0.1 * abs(float(x[0])) + 0.05 * g.random()
    return TrialResult(loss=-d, metrics={"distance": d, "penalty": p})


def drive(opt: PaperES, f=noisy, log: list | None = None, until: int | None = None) -> None:
    """Ask/tell until done (or until ``n_told >= until``), appending trial records to ``log``."""
    while not opt.done() and (until is None or opt.n_told < until):
        cand = opt.ask()
        start = opt.n_told
        results = [f(x, start + i) for i, x in enumerate(cand)]
        ranked = opt.tell(cand, results)
        if log is not None:
            for i, (x, r, rl) in enumerate(zip(cand, results, ranked, strict=True)):
                log.append({"trial": start + i, "x": x.tolist(), **r.to_json(), "ranked_loss": rl})


OPTS = {"mu": 6, "lam": 9, "init_batch": 5, "s": 0.5, "init_threshold": 0.0}


def digest(opts: dict) -> str:
    """SHA-256 of every asked batch, every ranked loss, the recommendation and best loss."""
    opt = PaperES(4, seed=3, budget=413, options={**OPTS, **opts})
    rng = np.random.default_rng(11)
    h = hashlib.sha256()
    while not opt.done():
        c = opt.ask()
        h.update(c.tobytes())
        res = []
        for x in c:
            d = 1.0 - float(np.sum((x - 0.3) ** 2)) + 0.3 * rng.standard_normal()
            p = 0.1 * abs(x[0]) + 0.05 * rng.random()
            res.append(TrialResult(loss=-d, metrics={"distance": d, "penalty": p}))
        h.update(np.asarray(opt.tell(c, res)).tobytes())
    h.update(opt.recommend().tobytes())
    h.update(np.float64(opt.best().loss).tobytes())
    return h.hexdigest()


# -- (a) the defaults are the paper's ES, unchanged ------------------------------------


#: digest({}) computed with paper_es.py before the remedies were added.
BEFORE = "ecf19ddbc05a797fe712805f5eafece382430671dabcd1c607361b029cc26f47"


def test_defaults_reproduce_the_es_before_the_remedies_bit_for_bit():
    assert digest({}) == BEFORE
    assert digest({"rescore_parents": False, "selection": "plus"}) == BEFORE
    assert digest({"rescore_parents": True}) != BEFORE
    assert digest({"selection": "comma"}) != BEFORE


def test_defaults_keep_the_checkpoint_and_report_keys():
    opt = PaperES(4, seed=0, budget=100, options=OPTS)
    drive(opt)
    assert not {"n_rescored", "parent_evaluations", "selection"} & set(opt.state_dict())
    assert not any("re-evaluation" in k or k == "selection" for k in opt.report())
    assert "rescore" not in (opt.last_origins or [])


# -- (b) re-scoring the parents --------------------------------------------------------


def rescore(**kw) -> PaperES:
    opts = {"mu": 4, "lam": 6, "init_batch": 4, "crossover_rate": 0.0, "rescore_parents": True}
    return PaperES(3, seed=kw.pop("seed", 0), budget=kw.pop("budget", 400), options=opts | kw)


def test_rescore_asks_the_parents_first_then_the_offspring():
    opt = rescore()
    drive(opt, until=4)  # the first parents
    assert not opt.initializing
    parents = opt.parents.copy()
    cand = opt.ask()
    assert cand.shape == (10, 3)
    assert np.array_equal(cand[:4].view(np.uint64), parents.view(np.uint64))
    assert opt.last_origins == ["rescore"] * 4 + ["mutation"] * 6
    # no random numbers are spent on the re-evaluations: the same offspring as without
    plain = PaperES(
        3, seed=0, budget=400, options={**opt.options.__dict__, "rescore_parents": False}
    )
    drive(plain, until=4)
    assert np.array_equal(plain.ask(), cand[4:])


def test_rescored_parent_scores_are_means_over_all_their_evaluations():
    opt = rescore(s=0.3, budget=300)
    evals: dict[bytes, list[tuple[float, float]]] = {}

    def f(x, trial):
        r = noisy(x, trial)
        evals.setdefault(x.tobytes(), []).append((r.metrics["distance"], r.metrics["penalty"]))
        return r

    checked = 0
    while not opt.done():
        drive(opt, f, until=opt.n_told + 1)
        if opt.initializing:
            continue
        for i, x in enumerate(opt.parents):
            e = np.array(evals[x.tobytes()])
            assert opt.parent_n[i] == len(e)
            assert opt.parent_distance[i] == pytest.approx(e[:, 0].mean(), rel=1e-12)
            assert opt.parent_penalty[i] == pytest.approx(e[:, 1].mean(), rel=1e-12)
            f8 = e[:, 0].mean() - (e[:, 1].mean() if opt.penalized else 0.0)
            assert opt.parent_fitness[i] == pytest.approx(f8, rel=1e-12)
            checked += 1
    assert opt.switch_generation is not None  # both branches were exercised
    assert max(opt.parent_n) >= 5
    assert checked > 100
    # best() and recommend() are the elite by its mean score
    assert np.array_equal(opt.recommend(), opt.parents[0])
    assert opt.best().loss == -opt.parent_fitness[0]
    assert opt.best_trial == opt.parent_trials[0]


def test_rescore_d_ave_is_the_mean_over_the_generations_fresh_trials():
    opt = rescore(s=0.3)
    drive(opt, until=4)
    cand = opt.ask()
    res = [noisy(x, opt.n_told + i) for i, x in enumerate(cand)]
    res[2] = TrialResult(loss=float("nan"), metrics={"distance": float("nan")})
    opt.tell(cand, res)
    fresh = [r.metrics["distance"] for k, r in enumerate(res) if k != 2]
    assert opt.d_ave == pytest.approx(np.mean(fresh), rel=1e-12)


def test_rescore_counts_its_trials_in_the_budget_and_reports_them():
    opt = rescore(budget=4 + 3 * 10 + 7)
    drive(opt)
    assert opt.n_asked == opt.n_told == opt.budget
    # the last batch was cut: the 4 parents, then 3 of the 6 offspring
    assert opt.last_origins == ["rescore"] * 4 + ["mutation"] * 3
    assert opt.n_rescored == 4 * 4
    assert opt.init_draws + opt.n_children + opt.n_rescored == opt.n_told
    assert opt.report()["parent re-evaluations (trials)"] == 16
    s = opt.state_dict()
    assert s["n_rescored"] == 16
    assert s["parent_evaluations"] == [int(v) for v in opt.parent_n]


def test_rescore_budget_cut_inside_the_re_evaluations():
    opt = rescore(budget=4 + 10 + 3)
    drive(opt, until=14)
    before = sorted(opt.parent_trials)
    n_before = float(np.sum(opt.parent_n))
    cand = opt.ask()
    assert opt.last_origins == ["rescore"] * 3  # the first 3 parents, no offspring
    assert np.array_equal(cand, opt.parents[:3])
    opt.tell(cand, [noisy(x, opt.n_told + i) for i, x in enumerate(cand)])
    assert opt.done()
    assert sorted(opt.parent_trials) == before  # no offspring, the same parents
    assert np.sum(opt.parent_n) == n_before + 3


def test_an_invalid_re_evaluation_fails_its_parent():
    opt = rescore()
    drive(opt, until=14)
    elite = opt.parent_trials[0]
    cand = opt.ask()
    res = [noisy(x, opt.n_told + i) for i, x in enumerate(cand)]
    res[0] = TrialResult(loss=float("inf"), metrics={"distance": float("nan")})  # the elite's
    ranked = opt.tell(cand, res)
    assert ranked[0] == INVALID_LOSS
    # invalid behind every valid individual: with 3 + 6 valid ones, it is dropped
    assert elite not in opt.parent_trials
    assert opt.parent_valid.all()
    assert np.isfinite(opt.best().loss) and opt.best().loss < INVALID_LOSS


def test_generations_of_only_invalid_trials_keep_the_parents_x_and_a_branch():
    opt = rescore(s=-1e9)  # penalized from the start
    drive(opt, until=14)
    parents, means = opt.parents.copy(), opt.parent_distance.copy()
    cand = opt.ask()
    opt.tell(cand, [float("nan")] * len(cand))
    assert opt.penalized and opt.d_ave == np.mean(means)  # the parents' means stand in
    assert np.array_equal(opt.parents, parents)  # every entry invalid: parents first
    assert not opt.parent_valid.any()
    assert opt.best().loss == INVALID_LOSS
    d_ave = opt.d_ave
    cand = opt.ask()
    opt.tell(cand, [float("nan")] * len(cand))
    assert opt.penalized and opt.d_ave == d_ave  # nothing valid at all: the branch stays
    drive(opt, until=opt.n_told + 1)  # valid offspring take over
    assert opt.parent_valid.sum() == 4
    assert opt.best().loss < INVALID_LOSS


@pytest.mark.parametrize("opts", [{"rescore_parents": True}, {"selection": "comma", "mu": 4}])
def test_remedies_are_deterministic_and_resume_by_replay(opts):
    options = {**OPTS, "mu": 4, **opts}
    logs = []
    for _ in range(2):
        opt = PaperES(4, seed=5, budget=257, options=options)
        log: list = []
        drive(opt, log=log)
        logs.append((log, opt.state_dict(), opt.recommend(), opt.best()))
    (log, state, rec, best), (log2, state2, rec2, best2) = logs
    assert log == log2 and state == state2
    assert np.array_equal(rec, rec2) and best.loss == best2.loss
    fresh = PaperES(4, seed=5, budget=257, options=options)
    used, pending = replay(fresh, log)
    assert pending is None and len(used) == 257
    assert fresh.state_dict() == state
    assert np.array_equal(fresh.recommend(), rec)
    # a log cut mid-batch leaves that batch pending, as the original asked it
    part = PaperES(4, seed=5, budget=257, options=options)
    used, pending = replay(part, log[:100])
    assert pending is not None
    assert np.array_equal(
        pending, np.array([r["x"] for r in log[len(used) : len(used) + len(pending)]])
    )


def lucky_sphere(seed: int):
    """Loss ``|x - c|^2`` minus an exponential bonus: a lucky draw can dominate."""

    def f(x: np.ndarray, trial: int) -> TrialResult:
        g = np.random.default_rng([seed, trial])
        return TrialResult(loss=float(np.sum((x - CENTRE) ** 2)) - 0.5 * g.exponential())

    return f


def true_loss_of_recommendation(seed: int, rescore_parents: bool) -> float:
    opts = {"mu": 10, "lam": 10, "init_batch": 10, "rescore_parents": rescore_parents}
    opt = PaperES(5, seed=seed, budget=1000, options=opts)
    drive(opt, lucky_sphere(seed))
    return float(np.sum((opt.recommend() - CENTRE) ** 2))


def test_rescoring_gives_a_truly_better_elite_on_a_noisy_function_at_equal_budget():
    """Plus-selection keeps lucky single scores; the re-scored elite is truly better
    although re-scoring leaves half the budget's trials to offspring."""
    plain = np.array([true_loss_of_recommendation(s, False) for s in range(12)])
    fixed = np.array([true_loss_of_recommendation(s, True) for s in range(12)])
    assert fixed.mean() < 0.6 * plain.mean()
    assert np.median(fixed) < np.median(plain)
    assert (fixed < plain).sum() >= 7


# -- (c) comma-selection -----------------------------------------------------------------


def test_comma_options_are_checked():
    with pytest.raises(OptionsError, match="lam >= mu"):
        PaperES(3, options={"selection": "comma", "mu": 10, "lam": 5})
    with pytest.raises(OptionsError, match="rescore_parents"):
        PaperES(3, options={"selection": "comma", "mu": 5, "lam": 10, "rescore_parents": True})
    with pytest.raises(OptionsError, match="plus' or 'comma"):
        PaperES(3, options={"selection": "best"})
    with pytest.raises(OptionsError, match="string"):
        PaperES(3, options={"selection": 1})
    PaperES(3, options={"selection": "comma", "mu": 5, "lam": 5})  # legal, if pressureless


def comma(**kw) -> PaperES:
    opts = {"selection": "comma", "mu": 4, "lam": 8, "init_batch": 4, "s": 1e9}
    return PaperES(
        3, seed=kw.pop("seed", 1), budget=kw.pop("budget", 4 + 8 * 40), options=opts | kw
    )


def test_comma_parents_come_only_from_the_offspring_and_best_is_kept():
    opt = comma()
    drive(opt, until=4)
    ranked_all = [opt.best().loss]  # the first parents' elite
    lost = 0
    while not opt.done():
        first = opt.n_told
        cand = opt.ask()
        assert "rescore" not in opt.last_origins
        ranked = opt.tell(cand, [noisy(x, first + i) for i, x in enumerate(cand)])
        ranked_all += ranked
        assert set(opt.parent_trials) <= set(range(first, first + len(cand)))
        # the parents are the best mu offspring
        assert sorted(-opt.parent_fitness) == sorted(ranked)[:4]
        assert np.array_equal(opt.recommend(), opt.parents[0])
        lost += opt.best_trial not in opt.parent_trials
    assert lost > 0  # the best trial was lost from the parents, best() kept it
    assert opt.best().loss == min(ranked_all)
    assert opt.state_dict()["selection"] == "comma"
    assert opt.report()["selection"].startswith("comma (4, 8)")


def test_comma_best_is_rescored_under_the_current_branch():
    opt = comma(s=0.0, latch_switch=True)  # penalized from the first parents on
    drive(opt)
    b = opt.best()
    r = b.result
    assert b.loss == pytest.approx(-(r.metrics["distance"] - r.metrics["penalty"]))


def test_comma_old_parents_fill_places_the_offspring_cannot():
    opt = comma(budget=4 + 8 + 8 + 2)
    drive(opt, until=12)
    parents = sorted(opt.parent_trials)
    cand = opt.ask()
    res = [noisy(x, opt.n_told + i) for i, x in enumerate(cand)]
    for k in range(6):  # only 2 valid offspring
        res[k] = TrialResult(loss=float("nan"))
    first = opt.n_told
    opt.tell(cand, res)
    assert opt.parent_valid.all()
    kept = set(opt.parent_trials)
    assert {first + 6, first + 7} <= kept and len(kept & set(parents)) == 2
    # a budget cut leaves 2 offspring: 2 old parents fill
    parents = set(opt.parent_trials)
    cand = opt.ask()
    assert len(cand) == 2
    opt.tell(cand, [noisy(x, opt.n_told + i) for i, x in enumerate(cand)])
    assert len(opt.parents) == 4 and len(set(opt.parent_trials) & parents) == 2
