"""Conformance of every registered optimizer on numpy functions (no env, no PyBullet).

Parametrized over ``default_registry().names()`` with ``tests/plugins`` on the
path, so the built-ins and the ``demo-hill`` entry-point plugin are covered
(and any other installed plugin), over several dimensions: the ask/tell
contract, bounds, the direction (losses are minimized), invalid values (NaN,
inf, -inf), determinism, checkpoint/restore by replay, improvement over
``random``, the registry's refusal of duplicate names, and seeded golden
values of the built-ins. ``ngopt`` (nevergrad, in the ``test`` extra) is
covered like the built-ins but for the golden values, which would change with
each nevergrad release: for it, as for any plugin, that test checks that a
run repeats exactly.
"""

from __future__ import annotations

import importlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from optimizers import INVALID_LOSS, TrialResult, replay
from optimizers.random_search import RandomSearch
from optimizers.registry import BUILTINS, RegistryError, default_registry

PLUGINS = str(Path(__file__).resolve().parent / "plugins")
DIMS = (1, 2, 17, 40)
SMALL_DIMS = (1, 2, 17)


def _names() -> list[str]:
    sys.path.insert(0, PLUGINS)
    importlib.invalidate_caches()
    try:
        return default_registry().names()
    finally:
        sys.path.remove(PLUGINS)
        importlib.invalidate_caches()


NAMES = _names()


@pytest.fixture
def registry(monkeypatch):
    """The default registry with ``tests/plugins`` on the path (entry points found)."""
    monkeypatch.syspath_prepend(PLUGINS)
    return default_registry()


def asym_bounds(dim: int) -> tuple[np.ndarray, np.ndarray]:
    lo = -2.0 - np.arange(dim) % 3
    hi = 0.5 + 0.25 * (np.arange(dim) % 5)
    return lo, hi


def shift(dim: int, lo: float | np.ndarray = -1.0, hi: float | np.ndarray = 1.0) -> np.ndarray:
    """An optimum away from the centre, inside the box."""
    u = 0.6 * np.sin(1.0 + 2.0 * np.arange(dim))
    return (np.asarray(lo) + np.asarray(hi)) / 2 + u * (np.asarray(hi) - np.asarray(lo)) / 2


def run(opt, f) -> list[np.ndarray]:
    asked = []
    while not opt.done():
        x = opt.ask()
        asked.append(x)
        opt.tell(x, [f(v) for v in x])
    return asked


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("name", NAMES)
def test_ask_tell_contract_and_bounds(registry, name, dim):
    lo, hi = asym_bounds(dim)
    budget = 37
    opt = registry.create(name, dim=dim, seed=0, budget=budget, bounds=(lo, hi))
    c = shift(dim, lo, hi)
    total = 0
    first = True
    while not opt.done():
        x = opt.ask()
        assert isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape[1:] == (dim,)
        assert 1 <= len(x) <= budget - total
        assert np.all(x >= lo) and np.all(x <= hi)
        with pytest.raises(RuntimeError):
            opt.ask()
        if first:
            bad = x.copy()
            bad[0, 0] = np.nextafter(bad[0, 0], np.inf)
            with pytest.raises(ValueError):
                opt.tell(bad, [0.0] * len(x))
            with pytest.raises(ValueError):
                opt.tell(x, [0.0] * (len(x) + 1))
            first = False
        fit = opt.tell(x, [TrialResult(loss=float(np.sum((v - c) ** 2))) for v in x])
        assert len(fit) == len(x) and all(np.isfinite(fit))
        total += len(x)
        assert opt.n_asked == opt.n_told == total <= budget
    assert opt.done() and total <= budget
    with pytest.raises(RuntimeError):
        opt.ask()
    bx, bf, _ = opt.best()
    assert bx.shape == (dim,) and bx.dtype == np.float64 and np.all(bx >= lo) and np.all(bx <= hi)
    assert 0 <= opt.best_trial < total
    r = opt.recommend()
    assert r.shape == (dim,) and r.dtype == np.float64 and np.all(r >= lo) and np.all(r <= hi)
    assert isinstance(opt.state_dict(), dict) and isinstance(opt.report(), dict)


def sphere(dim: int):
    c = shift(dim)
    return lambda v: float(np.sum((v - c) ** 2))


def drive(opt, result_of) -> tuple[list[dict], list[float]]:
    """Run to the end; return the replay records and the losses told."""
    records, told = [], []
    while not opt.done():
        x = opt.ask()
        res = [result_of(v) for v in x]
        ranked = opt.tell(x, res)
        for v, r, q in zip(x, res, ranked, strict=True):
            records.append(
                {"trial": len(records), "x": v.tolist(), **r.to_json(), "ranked_loss": q}
            )
            told.append(r.loss)
    return records, told


@pytest.mark.parametrize("dim", SMALL_DIMS)
@pytest.mark.parametrize("name", NAMES)
def test_minimizes_the_told_losses(registry, name, dim):
    f = sphere(dim)
    opt = registry.create(name, dim=dim, seed=1, budget=90)
    records, told = drive(opt, lambda v: TrialResult(loss=f(v)))
    best = opt.best()
    assert told[opt.best_trial] == min(told)  # the smallest loss told, not the largest
    assert best.loss == records[opt.best_trial]["ranked_loss"] and best.result.loss == min(told)
    assert np.array_equal(best.x, records[opt.best_trial]["x"])


def flaky(dim: int, bad: float, every: int = 3):
    """The sphere, but ``bad`` as the loss (or as a metric) of every ``every``-th call."""
    f, calls = sphere(dim), [0]

    def result_of(v: np.ndarray) -> TrialResult:
        calls[0] += 1
        if calls[0] % every == 0:
            return TrialResult(loss=bad)
        if calls[0] % every == 1 and calls[0] % 2:
            return TrialResult(loss=f(v), metrics={"aux": bad})  # a bad metric: invalid too
        return TrialResult(loss=f(v))

    return result_of


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("dim", SMALL_DIMS)
@pytest.mark.parametrize("name", NAMES)
def test_invalid_values_rank_last_and_never_best(registry, name, dim, bad):
    opt = registry.create(name, dim=dim, seed=0, budget=80)
    records, _ = drive(opt, flaky(dim, bad))
    assert len(records) == 80  # invalid trials do not end a run early
    invalid = [not TrialResult.from_json(r).finite for r in records]
    assert sum(invalid) > 20
    assert all(r["ranked_loss"] == INVALID_LOSS for r, b in zip(records, invalid, strict=True) if b)
    valid = [r for r, b in zip(records, invalid, strict=True) if not b]
    assert all(math.isfinite(r["ranked_loss"]) for r in valid)
    best = opt.best()
    assert best.result.finite and not invalid[opt.best_trial]
    assert best.result.loss == min(r["loss"] for r in valid)


@pytest.mark.parametrize("dim", SMALL_DIMS)
@pytest.mark.parametrize("name", NAMES)
def test_invalid_first_generations_do_not_end_the_run(registry, name, dim):
    # The case in every dimension: the objective fails for its first 60 calls.
    f, calls = sphere(dim), [0]

    def result_of(v):
        calls[0] += 1
        return TrialResult(loss=math.nan if calls[0] <= 60 else f(v))

    opt = registry.create(name, dim=dim, seed=0, budget=200)
    drive(opt, result_of)
    assert opt.n_told == 200 and opt.done()
    assert opt.best().result.finite and opt.best_trial >= 60


@pytest.mark.parametrize("dim", SMALL_DIMS)
@pytest.mark.parametrize("name", NAMES)
def test_checkpoint_restore_round_trip(registry, name, dim):
    lo, hi = asym_bounds(dim)
    mk = lambda: registry.create(name, dim=dim, seed=2, budget=70, bounds=(lo, hi))  # noqa: E731
    ref = mk()
    records, _ = drive(ref, flaky(dim, math.nan, every=4))
    state = ref.state_dict()
    assert json.loads(json.dumps(state)) == state  # a JSON checkpoint
    cut = mk()
    used, pending = replay(cut, records[:33])
    assert len(used) <= 33 and pending is not None
    cont = flaky(dim, math.nan, every=4)
    for _ in used:
        cont(np.zeros(dim))  # the same call count as the uninterrupted run
    x, rest = pending, []
    while True:
        res = [cont(v) for v in x]
        rest += [v.tolist() for v in x]
        cut.tell(x, res)
        if cut.done():
            break
        x = cut.ask()
    assert rest == [r["x"] for r in records[len(used) :]]
    assert cut.state_dict() == state and cut.best_trial == ref.best_trial
    full = mk()
    used, pending = replay(full, records)
    assert pending is None and len(used) == len(records) and full.state_dict() == state
    assert np.array_equal(full.recommend(), ref.recommend())


@pytest.mark.parametrize("name", NAMES)
def test_registry_refuses_a_second_factory_under_a_taken_name(registry, name):
    factory = registry.get(name)
    registry.register(name, factory)  # the same factory again: not a duplicate
    other = RandomSearch if factory is not RandomSearch else "optimizers.paper_es:PaperES"
    with pytest.raises(RegistryError, match="registered twice"):
        registry.register(name, other)
    assert registry.get(name) is factory


def test_registry_refuses_a_plugin_that_takes_a_builtin_name(monkeypatch, tmp_path):
    dist = tmp_path / "clash_plugin-0.1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: clash-plugin\nVersion: 0.1.0\n")
    (dist / "entry_points.txt").write_text(
        "[nao_walk_env.optimizers]\ncma = nao_walk_demo_plugin:HillClimb\n"
    )
    monkeypatch.syspath_prepend(PLUGINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(RegistryError, match="'cma' registered twice"):
        default_registry()


@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("name", NAMES)
def test_determinism(registry, name, dim):
    c = shift(dim)
    f = lambda v: float(np.sum((v - c) ** 2))  # noqa: E731

    def go(seed):
        opt = registry.create(name, dim=dim, seed=seed, budget=60)
        asked = run(opt, f)
        return np.concatenate(asked), opt.best()

    a, best_a = go(4)
    b, best_b = go(4)
    other, _ = go(5)
    assert np.array_equal(a, b)
    assert np.array_equal(best_a[0], best_b[0]) and best_a[1] == best_b[1]
    assert a.shape != other.shape or not np.array_equal(a, other)


@pytest.mark.parametrize("dim", (17, 40))
@pytest.mark.parametrize("name", [n for n in NAMES if n != "random"])
def test_beats_random_on_shifted_sphere(registry, name, dim):
    # Not in 1-2 dimensions: 400 uniform draws come within ~1e-4 there, finer than a
    # fixed mutation step of 0.2 (paper-es, demo-hill) resolves in that budget.
    c = shift(dim)
    f = lambda v: float(np.sum((v - c) ** 2))  # noqa: E731

    def median_best(n):
        out = []
        for seed in range(3):
            opt = registry.create(n, dim=dim, seed=seed, budget=400)
            run(opt, f)
            out.append(opt.best().loss)
        return float(np.median(out))

    assert median_best(name) < median_best("random")


def golden_f(x: np.ndarray) -> float:
    """Shifted Rosenbrock in 5-D (optimum 0 at ``shift(5)``, inside the unit box)."""
    z = 2.0 * (x - shift(5)) + 1.0
    return float(np.sum(100.0 * (z[1:] - z[:-1] ** 2) ** 2 + (1.0 - z[:-1]) ** 2))


def golden_run(registry, name: str, case: str) -> float:
    bounds = (-1.0, 1.0) if case == "unit" else ((-1.0, -2.0, 0.0, -1.0, -3.0), 1.5)
    opt = registry.create(name, dim=5, seed=0, budget=300, bounds=bounds)
    run(opt, golden_f)
    return opt.best().loss


#: Best f after 300 evaluations of golden_f, seed 0, default options. Any change
#: of an optimizer's behaviour shows here. Regenerate (after an intended change) with
#:   python -c "import tests.test_optimizers_conformance as t; t.print_golden()"
GOLDEN = {
    ("cma", "unit"): 4.939935259497673,
    ("cma", "asym"): 746.8456975210981,
    ("paper-es", "unit"): 33.04097267062308,
    ("paper-es", "asym"): 1733.8643937858053,
    ("random", "unit"): 82.27441407267105,
    ("random", "asym"): 2102.9925593196267,
}


def print_golden() -> None:
    reg = default_registry()
    for name, case in GOLDEN:
        print(f"    ({name!r}, {case!r}): {golden_run(reg, name, case)!r},")


@pytest.mark.parametrize("case", ["unit", "asym"])
@pytest.mark.parametrize("name", NAMES)
def test_golden_values(registry, name, case):
    if (name, case) not in GOLDEN:
        # a plugin: determinism only
        assert golden_run(registry, name, case) == golden_run(registry, name, case)
        return
    assert name in BUILTINS
    assert golden_run(registry, name, case) == pytest.approx(GOLDEN[(name, case)], rel=1e-9)
