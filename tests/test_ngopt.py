"""``ngopt`` (nevergrad's NGOpt through the ask/tell contract): what the conformance file does not.

The conformance file covers the contract, bounds, invalid values, determinism
and replay for every registered name; here: the lazy import and its install
hint, option errors, what nevergrad itself is told (never a NaN), the partial
last batch, ``recommend()`` mid-run leaving the candidates unchanged (held-out
evaluations call it), the global random streams left alone, and the
``MetaModel`` surrogate path that nevergrad 1.0.12 breaks under numpy >= 2.4.
"""

from __future__ import annotations

import math
import random
import subprocess
import sys

import numpy as np
import pytest

import optimizers
from optimizers import INVALID_LOSS, OptionsError, TrialResult, replay

ng = pytest.importorskip("nevergrad")

from optimizers.nevergrad_opt import NGOpt, _scalar_float, _seeded, _version  # noqa: E402


def sphere(dim: int):
    c = 0.6 * np.sin(1.0 + 2.0 * np.arange(dim))
    return lambda v: float(np.sum((v - c) ** 2))


def test_importing_optimizers_does_not_import_nevergrad():
    code = (
        "import sys, optimizers\n"
        "from optimizers.nevergrad_opt import NGOpt\n"
        "assert 'ngopt' in optimizers.default_registry().names()\n"
        "assert 'nevergrad' not in sys.modules\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_without_nevergrad_construction_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "nevergrad", None)  # import nevergrad -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'nao-walk\[nevergrad\]'"):
        NGOpt(3, budget=10)


def test_bad_options_are_refused():
    with pytest.raises(OptionsError, match=r"unknown nevergrad optimizer 'NGOptt'; e\.g\. NGOpt"):
        NGOpt(3, options={"optimizer": "NGOptt"})
    with pytest.raises(OptionsError, match="batch must be >= 1"):
        NGOpt(3, options={"batch": 0})
    with pytest.raises(OptionsError, match="option batch must be an integer"):
        NGOpt(3, options={"batch": 1.5})


def test_partial_last_batch_and_nevergrad_bookkeeping():
    opt = NGOpt(4, seed=0, budget=30)
    f, sizes = sphere(4), []
    while not opt.done():
        x = opt.ask()
        sizes.append(len(x))
        opt.tell(x, [f(v) for v in x])
    assert sizes == [12, 12, 6]
    assert opt._ng.num_ask == opt._ng.num_tell == 30 and opt.n_told == 30
    s = opt.state_dict()
    assert s["nevergrad_num_tell"] == 30 and s["selected"] == opt.selected()


def _spy_on_tells(opt: NGOpt) -> list[float]:
    told: list[float] = []
    real = opt._ng.tell

    def tell(candidate, loss, *args, **kwargs):
        told.append(loss)
        return real(candidate, loss, *args, **kwargs)

    opt._ng.tell = tell
    return told


def test_nevergrad_is_told_finite_losses_only():
    opt = NGOpt(3, seed=0, budget=36, options={"batch": 4})
    told = _spy_on_tells(opt)
    batches = [
        [1.0, math.nan, 2.0, math.inf],  # invalid: max(INVALID_LOSS, worst valid + 1)
        [5e9, -math.inf, 3.0, math.nan],  # a valid loss above INVALID_LOSS: worst + 1
        [math.nan] * 4,  # no valid trial: INVALID_LOSS throughout
    ]
    for losses in batches:
        x = opt.ask()
        ranked = opt.tell(x, [TrialResult(loss=v) for v in losses])
        assert all(
            r == INVALID_LOSS for r, v in zip(ranked, losses, strict=True) if not np.isfinite(v)
        )
    assert (
        told
        == [1.0, INVALID_LOSS, 2.0, INVALID_LOSS, 5e9, 5e9 + 1, 3.0, 5e9 + 1] + [INVALID_LOSS] * 4
    )
    assert (
        opt.invalid_told == 8 and opt.report()["invalid trials (told as a large finite loss)"] == 8
    )
    assert opt.best().loss == 1.0


def _drive(opt: NGOpt, f, recommend: bool) -> list[dict]:
    records, calls = [], 0
    while not opt.done():
        x = opt.ask()
        res = []
        for v in x:
            calls += 1
            res.append(TrialResult(loss=math.nan if calls % 5 == 0 else f(v)))
        ranked = opt.tell(x, res)
        for v, r, q in zip(x, res, ranked, strict=True):
            records.append(
                {"trial": len(records), "x": v.tolist(), **r.to_json(), "ranked_loss": q}
            )
        if recommend:
            opt.recommend()  # as held-out evaluations do mid-run
    return records


@pytest.mark.parametrize(("dim", "budget"), [(2, 60), (17, 60)])
def test_recommend_mid_run_changes_nothing_and_the_log_replays(dim, budget):
    bounds = (-2.0 * np.ones(dim), 0.5 * np.ones(dim))
    mk = lambda: NGOpt(dim, seed=3, budget=budget, bounds=bounds)  # noqa: E731
    ref = mk()
    records = _drive(ref, sphere(dim), recommend=True)
    plain = mk()
    assert _drive(plain, sphere(dim), recommend=False) == records
    again = mk()
    used, pending = replay(again, records)
    assert pending is None and len(used) == budget
    assert again.state_dict() == ref.state_dict()
    rec = ref.recommend()
    assert np.array_equal(again.recommend(), rec) and np.all(rec >= bounds[0])
    assert np.all(rec <= bounds[1])
    expected = np.clip(np.asarray(ref._ng.provide_recommendation().value), -1.0, 1.0)
    assert np.array_equal(rec, ref.from_unit(expected))


def test_the_callers_global_random_streams_are_left_alone():
    np.random.seed(123)
    random.seed(456)
    before = np.random.get_state()[1].copy(), random.getstate()
    opt = NGOpt(5, seed=0, budget=40)
    _drive(opt, sphere(5), recommend=True)
    assert np.array_equal(np.random.get_state()[1], before[0]) and random.getstate() == before[1]
    with _seeded(7):
        a = np.random.rand(), random.random()
    with _seeded(7):
        assert (np.random.rand(), random.random()) == a
    assert np.array_equal(np.random.get_state()[1], before[0])


def test_metamodel_surrogate_runs_under_this_numpy():
    # NGOpt picks MetaModel in 1-D at a small budget with 12 workers; its surrogate
    # (learn_on_k_best) raised TypeError under numpy >= 2.4 with nevergrad <= 1.0.12.
    assert _scalar_float(np.array([2.5])) == 2.5 and _scalar_float(3) == 3.0
    with pytest.raises(TypeError):
        _scalar_float(np.array([1.0, 2.0]))
    assert _version("1.0.12") == (1, 0, 12) and _version("2.4.0rc1") == (2, 4, 0)
    assert _version("2.4rc1") == (2, 4) and _version("1.0.12.post1") == (1, 0, 12)
    res = optimizers.minimize(sphere(1), 1, optimizer="ngopt", budget=60, seed=0)
    assert res.nfev == 60 and res.fun < 1e-6


def test_another_nevergrad_optimizer_by_name():
    opt = optimizers.make("ngopt", 3, seed=0, budget=24, options={"optimizer": "CMA", "batch": 6})
    f = sphere(3)
    while not opt.done():
        x = opt.ask()
        opt.tell(x, [f(v) for v in x])
    assert opt.selected().startswith("CMA") and opt.report()["nevergrad optimizer"] == "CMA"
