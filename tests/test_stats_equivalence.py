"""The equivalence test and the verdicts of nao_walk_runs.stats on constructed data: two
samples that differ, two that are equivalent within the margin, and two the data cannot
tell apart either way."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nao_walk_runs import stats


def _sample(centre: float, spread: float, n: int = 20, seed: int = 0) -> list[float]:
    return list(centre + spread * np.random.default_rng(seed).standard_normal(n))


def _verdict(a, b, paired=False):
    p = stats.wilcoxon_paired(a, b) if paired else stats.mann_whitney(a, b)[1]
    eq = stats.equivalence_interval(a, b, paired=paired)
    return stats.verdict(p, eq["lo"], eq["hi"]), eq


def test_far_apart_samples_differ():
    v, eq = _verdict(_sample(4.0, 0.2), _sample(2.0, 0.2, seed=1))
    assert v == stats.DIFFERS == "differs"
    assert not eq["equivalent"] and eq["lo"] > 1.5


def test_close_tight_samples_are_equivalent_within_the_margin():
    a, b = _sample(3.0, 0.1), _sample(3.02, 0.1, seed=1)
    v, eq = _verdict(a, b)
    assert v == "equivalent within ±0.3 m"
    assert eq["equivalent"] and -0.3 <= eq["lo"] <= eq["hi"] <= 0.3
    assert eq["margin"] == stats.EQUIVALENCE_MARGIN_M == 0.3


def test_wide_samples_with_no_clear_difference_are_not_resolved():
    a, b = _sample(3.0, 1.5), _sample(3.1, 1.5, seed=1)
    v, eq = _verdict(a, b)
    assert v == stats.NOT_RESOLVED == "not resolved"
    assert eq["lo"] < -0.3 or eq["hi"] > 0.3  # the interval leaves a difference > margin
    text = stats.describe_verdict(1.0, eq["lo"], eq["hi"])
    assert text.startswith("not resolved (90 % CI [") and "margin ±0.3 m" in text


def test_the_tost_interval_is_the_90_percent_bootstrap_interval():
    a, b = _sample(3.0, 0.5), _sample(3.2, 0.5, seed=1)
    eq = stats.equivalence_interval(a, b)
    assert (eq["lo"], eq["hi"]) == stats.bootstrap_median_diff_ci(a, b, level=0.90)
    lo95, hi95 = stats.bootstrap_median_diff_ci(a, b)
    assert lo95 <= eq["lo"] and eq["hi"] <= hi95  # the 90 % interval is inside the 95 % one


def test_verdict_rules_significance_first_then_the_margin_then_nan():
    assert stats.verdict(0.01, -0.1, 0.1) == "differs"  # resolved and small: differs wins
    assert stats.verdict(0.05, -0.1, 0.1) == "equivalent within ±0.3 m"  # p not below 0.05
    assert stats.verdict(0.5, -0.3, 0.3) == "equivalent within ±0.3 m"  # inclusive ends
    assert stats.verdict(0.5, -0.31, 0.1) == "not resolved"
    assert stats.verdict(0.5, -0.5, 0.5, margin=0.5) == "equivalent within ±0.5 m"
    assert stats.verdict(math.nan, math.nan, math.nan) == "not resolved"
    assert stats.describe_verdict(math.nan, math.nan, math.nan) == "not resolved"


def test_paired_samples_resolve_what_unpaired_ones_cannot():
    base = _sample(3.0, 1.5)  # large spread between seeds, small shift within a seed
    shifted = [x + 0.5 + 0.05 * (k % 2) for k, x in enumerate(base)]
    v_unpaired, _ = _verdict(shifted, base)
    v_paired, eq = _verdict(shifted, base, paired=True)
    assert v_unpaired == "not resolved" and v_paired == "differs"
    assert 0.45 <= eq["lo"] <= eq["hi"] <= 0.6
    assert stats.bootstrap_paired_median_ci(base, base) == (0.0, 0.0)
    assert stats.wilcoxon_paired(base, base) == 1.0


def test_paired_equivalence_of_nearly_identical_runs():
    base = _sample(3.0, 1.5)
    near = [x + 0.02 * (-1) ** k for k, x in enumerate(base)]
    v, eq = _verdict(near, base, paired=True)
    assert v == "equivalent within ±0.3 m" and eq["equivalent"]
    assert eq["lo"] == pytest.approx(-0.02) and eq["hi"] == pytest.approx(0.02)
