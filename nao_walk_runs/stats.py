"""The statistics of a comparison: curves over seeds, runtime ECDFs, the table and the tests.

Plain data in, plain numbers out: one dict per run (an (entry, seed) pair) with
its held-out evaluations (``holdout``: ``at_episodes``, ``success_rate``,
``distance_mean_m``, ...). :mod:`nao_walk_runs.compare_report` draws and writes
what this module computes. Where scipy has the test, scipy computes it.

* **Curves** (:func:`curve_quantiles`): each run is a step function (its value
  at episode ``e`` is its last held-out evaluation with ``at_episodes <= e``;
  before its first one it has no value, after its last one it keeps that
  value). At each episode where some run of the entry was evaluated, the curve
  is the **median over the runs that have a value**, with the interquartile
  range (25-75 %). Medians and IQRs, not means and standard deviations: with
  5-10 seeds, one diverged seed moves a mean a lot and a median little, and a
  band that is not symmetric tells whether the spread is up or down.
* **Runtime ECDF** (:func:`ecdf`, COCO style): a *target* is a pair (success
  rate, distance); a run reaches it at the first held-out evaluation with
  ``success_rate >= s`` **and** ``distance_mean_m >= d``. The ECDF of an entry
  is the fraction of all (run, target) pairs reached by episode ``e``. Runs
  that never reach a target (or are in progress and have not reached it yet)
  count in the denominator, as unsolved trials do in COCO.
* **Table** (:func:`entry_row`): the statistics of each run's *final* (last)
  held-out evaluation over the entry's runs: median, 25 % and 75 % quantiles
  (``numpy.percentile``, linear interpolation), the median wall time of the
  complete runs, the fraction of (run, target) pairs reached at the end.

Pairwise comparisons (:func:`pairwise`, on each run's final held-out mean
distance, one value per seed):

* **Mann-Whitney U** (``scipy.stats.mannwhitneyu``, two-sided): does one entry
  tend to give larger values than the other? No normality assumed. ``U`` is
  the statistic of the first entry; ``U / (n1 n2)`` is the probability that a
  random run of the first entry beats a random run of the second (ties count
  one half). With few seeds the test is coarse: the smallest two-sided p the
  exact test can give is ``2 / C(n1 + n2, n1)`` (:func:`min_two_sided_p`:
  ``2/252 ≈ 0.008`` for 5 vs 5; ``2/20 = 0.1`` for 3 vs 3, so 3 seeds can never
  be significant at 0.05).
* **Bootstrap 95 % CI** of ``median(first) - median(second)``
  (``scipy.stats.bootstrap``, percentile method): both samples resampled with
  replacement independently (10,000 resamples, fixed seed). It tells how large
  the difference is, the test only whether there is one. With few seeds the
  interval is rough (its coverage is below 95 %): read it as an order of
  magnitude.
* **Multiple comparisons**: with ``k`` entries there are ``k (k - 1) / 2``
  pairs; testing each at 0.05 would find spurious differences. Significance is
  at a **Holm-corrected** family-wise level of 0.05 over the pairs actually
  tested (:func:`holm`; scipy has no Holm correction). Entries with fewer than
  2 runs that have a held-out evaluation are not tested.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: The default targets: (success rate, mean distance in m).
DEFAULT_TARGETS: tuple[tuple[float, float], ...] = tuple(
    (s, float(d)) for s in (0.9, 0.5) for d in (1, 2, 3, 4, 5)
)

#: Bootstrap settings of the pairwise CIs.
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20240611

#: Family-wise significance level (Holm).
ALPHA = 0.05

#: Columns of ``table.csv`` (and keys of the returned rows), in order.
TABLE_COLUMNS: tuple[str, ...] = (
    "entry",
    "optimizer",
    "variant",
    "n_runs",
    "n_complete",
    "n_with_holdout",
    "speed_median_mps",
    "speed_q25_mps",
    "speed_q75_mps",
    "success_median",
    "success_q25",
    "success_q75",
    "distance_median_m",
    "distance_q25_m",
    "distance_q75_m",
    "wall_time_median_s",
    "targets_reached_frac",
)


_NAN = float("nan")


def as_float(v: Any) -> float:
    """A float, NaN for ``None`` or anything not a number.

    :param v: a value read from a run folder.
    """
    try:
        return float(v) if v is not None else _NAN
    except (TypeError, ValueError):
        return _NAN


def holdouts(run: dict[str, Any]) -> list[dict[str, Any]]:
    """The run's held-out evaluations sorted by ``at_episodes`` (stable).

    :param run: a run dict with ``holdout``.
    """
    hs = [h for h in (run.get("holdout") or []) if h.get("at_episodes") is not None]
    return sorted(hs, key=lambda h: float(h["at_episodes"]))


def quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    """``(median, q25, q75)`` of the finite values (``numpy.percentile``); NaNs if none.

    :param values: the values (NaNs are left out).
    """
    a = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if a.size == 0:
        return _NAN, _NAN, _NAN
    q25, med, q75 = np.percentile(a, [25, 50, 75])
    return float(med), float(q25), float(q75)


def group_by_entry(runs: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Runs by entry, entries in order of first appearance.

    :param runs: run dicts with ``entry``.
    """
    out: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        out.setdefault(str(r["entry"]), []).append(r)
    return out


def step_value(run: dict[str, Any], episode: float, key: str) -> float:
    """The run's held-out ``key`` at ``episode`` as a step function.

    :param run: a run dict with ``holdout``.
    :param episode: training episodes.
    :param key: a held-out field, e.g. ``distance_mean_m``.
    :return: the value of the last evaluation with ``at_episodes <= episode``; NaN before
        the first one.
    """
    val = _NAN
    for h in holdouts(run):
        if float(h["at_episodes"]) <= episode:
            val = as_float(h.get(key))
        else:
            break
    return val


def curve_quantiles(
    runs: Sequence[dict[str, Any]], key: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Median and IQR over runs of a held-out field, on the union of their episode grids.

    :param runs: the runs of one entry.
    :param key: a held-out field.
    :return: ``(episodes, median, q25, q75, n)``; ``n`` is the number of runs with a
        value at each episode. Empty arrays if no run has a held-out evaluation.
    """
    grid = sorted({float(h["at_episodes"]) for r in runs for h in holdouts(r)})
    med, lo, hi, n = [], [], [], []
    for e in grid:
        vals = [step_value(r, e, key) for r in runs]
        vals = [v for v in vals if math.isfinite(v)]
        m, q25, q75 = quartiles(vals)
        med.append(m)
        lo.append(q25)
        hi.append(q75)
        n.append(len(vals))
    return (
        np.asarray(grid, dtype=float),
        np.asarray(med, dtype=float),
        np.asarray(lo, dtype=float),
        np.asarray(hi, dtype=float),
        np.asarray(n, dtype=int),
    )


def reach_episodes(run: dict[str, Any], targets: Sequence[tuple[float, float]]) -> list[float]:
    """First episode at which the run reaches each target.

    :param run: a run dict with ``holdout``.
    :param targets: ``(success_rate, distance_m)`` pairs.
    :return: one value per target: the ``at_episodes`` of the first held-out evaluation with
        ``success_rate >= s`` and ``distance_mean_m >= d``, ``inf`` if none (yet).
    """
    hs = holdouts(run)
    out = []
    for s, d in targets:
        hit = math.inf
        for h in hs:
            if as_float(h.get("success_rate")) >= s and as_float(h.get("distance_mean_m")) >= d:
                hit = float(h["at_episodes"])
                break
        out.append(hit)
    return out


def ecdf(
    runs: Sequence[dict[str, Any]], targets: Sequence[tuple[float, float]]
) -> tuple[np.ndarray, np.ndarray]:
    """The runtime ECDF of an entry over its (run, target) pairs.

    :param runs: the runs of one entry.
    :param targets: ``(success_rate, distance_m)`` pairs.
    :return: ``(episodes, fraction)``: the sorted distinct reach episodes and the fraction of
        all ``len(runs) * len(targets)`` pairs reached at or before each (a right-continuous
        step function, 0 before the first). Empty arrays if nothing is reached.
    """
    total = len(runs) * len(targets)
    hits = np.asarray([e for r in runs for e in reach_episodes(r, targets)], dtype=float)
    hits = np.sort(hits[np.isfinite(hits)])
    if total == 0 or hits.size == 0:
        return np.zeros(0), np.zeros(0)
    xs, counts = np.unique(hits, return_counts=True)
    return xs, np.cumsum(counts) / total


def ecdf_at(
    runs: Sequence[dict[str, Any]], targets: Sequence[tuple[float, float]], episode: float
) -> float:
    """Fraction of (run, target) pairs reached by ``episode`` (0.0 if there are no pairs).

    :param runs: the runs of one entry.
    :param targets: ``(success_rate, distance_m)`` pairs.
    :param episode: training episodes.
    """
    total = len(runs) * len(targets)
    if total == 0:
        return 0.0
    n = sum(
        1 for r in runs for e in reach_episodes(r, targets) if math.isfinite(e) and e <= episode
    )
    return n / total


def holm(pvalues: Sequence[float], alpha: float = ALPHA) -> tuple[list[float], list[bool]]:
    """Holm-Bonferroni step-down correction.

    :param pvalues: raw p-values (any order).
    :param alpha: family-wise error rate.
    :return: ``(adjusted, reject)`` in the input order; ``adjusted[i] <= alpha`` iff
        ``reject[i]``.
    """
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(pvalues[i])))
        adjusted[i] = running
    return adjusted, [a <= alpha for a in adjusted]


def min_two_sided_p(n1: int, n2: int) -> float:
    """The smallest two-sided p-value the exact Mann-Whitney U test can give.

    :param n1: size of the first sample.
    :param n2: size of the second sample.
    :return: ``min(1, 2 / C(n1 + n2, n1))`` (both extreme rank orders out of all splits).
    """
    if n1 < 1 or n2 < 1:
        return 1.0
    return min(1.0, 2.0 / math.comb(n1 + n2, n1))


def mann_whitney(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Two-sided Mann-Whitney U test; safe for all-identical samples.

    :param a: first sample.
    :param b: second sample.
    :return: ``(U of a, p)``; ``(n1 n2 / 2, 1.0)`` when every value is the same.
    """
    from scipy.stats import mannwhitneyu

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    both = np.concatenate([a, b])
    if np.all(both == both[0]):
        return a.size * b.size / 2.0, 1.0
    try:
        res = mannwhitneyu(a, b, alternative="two-sided")
    except ValueError:  # degenerate input scipy refuses
        return a.size * b.size / 2.0, 1.0
    p = float(res.pvalue)
    return float(res.statistic), (p if math.isfinite(p) else 1.0)


def bootstrap_median_diff_ci(
    a: Sequence[float],
    b: Sequence[float],
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap CI of ``median(a) - median(b)`` (``scipy.stats.bootstrap``).

    The two samples are resampled independently (``paired=False``). scipy draws
    the resamples as nao-walk 0.1's own code did, from the same seed: the ends
    are 0.1's up to the last bit of their interpolation.

    :param a: first sample (at least 2 values).
    :param b: second sample (at least 2 values).
    :param resamples: number of bootstrap resamples.
    :param seed: seed of the ``numpy.random.Generator`` (the CI is reproducible).
    :param level: coverage of the interval.
    :return: ``(low, high)``.
    """
    from scipy.stats import bootstrap

    def diff(x: np.ndarray, y: np.ndarray, axis: int) -> np.ndarray:
        return np.median(x, axis=axis) - np.median(y, axis=axis)

    res = bootstrap(
        (np.asarray(a, dtype=float), np.asarray(b, dtype=float)),
        diff,
        n_resamples=resamples,
        confidence_level=level,
        method="percentile",
        vectorized=True,
        paired=False,
        random_state=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def final_value(run: dict[str, Any], key: str) -> float:
    """The run's last held-out ``key`` (NaN without a held-out evaluation)."""
    hs = holdouts(run)
    return as_float(hs[-1].get(key)) if hs else _NAN


def entry_row(
    entry: str, runs: Sequence[dict[str, Any]], targets: Sequence[tuple[float, float]]
) -> dict[str, Any]:
    """One table row (floats, NaN where missing).

    :param entry: the entry label.
    :param runs: its runs.
    :param targets: ``(success_rate, distance_m)`` pairs.
    """
    first = runs[0]
    opt, _, var = entry.partition("@")
    row: dict[str, Any] = {
        "entry": entry,
        "optimizer": str(first.get("optimizer") or opt),
        "variant": str(first.get("variant") or var),
        "n_runs": len(runs),
        "n_complete": sum(1 for r in runs if r.get("complete")),
        "n_with_holdout": sum(1 for r in runs if holdouts(r)),
    }
    for name, key, unit in (
        ("speed", "speed_mean_mps", "_mps"),
        ("success", "success_rate", ""),
        ("distance", "distance_mean_m", "_m"),
    ):
        med, q25, q75 = quartiles([final_value(r, key) for r in runs])
        row[f"{name}_median{unit}"] = med
        row[f"{name}_q25{unit}"] = q25
        row[f"{name}_q75{unit}"] = q75
    walls = [as_float(r.get("wall_time_s")) for r in runs if r.get("complete")]
    row["wall_time_median_s"] = quartiles(walls)[0]
    row["targets_reached_frac"] = ecdf_at(runs, targets, math.inf) if targets and runs else _NAN
    return row


def pairwise(groups: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Every pair of entries: U test and bootstrap CI on the final held-out mean distance.

    :param groups: runs by entry (order kept).
    :return: one dict per pair (first entry before second, in ``groups`` order), with
        ``tested`` False and a ``reason`` when a sample has fewer than 2 values; Holm
        adjustment over the tested pairs.
    """
    samples = {
        e: [v for v in (final_value(r, "distance_mean_m") for r in rs) if math.isfinite(v)]
        for e, rs in groups.items()
    }
    names = list(groups)
    out: list[dict[str, Any]] = []
    for i, ea in enumerate(names):
        for eb in names[i + 1 :]:
            a, b = samples[ea], samples[eb]
            res: dict[str, Any] = {
                "entry_a": ea,
                "entry_b": eb,
                "n1": len(a),
                "n2": len(b),
                "median_a_m": quartiles(a)[0],
                "median_b_m": quartiles(b)[0],
                "tested": False,
                "reason": None,
                "U": _NAN,
                "p": _NAN,
                "prob_a_beats_b": _NAN,
                "min_p": min_two_sided_p(len(a), len(b)),
                "p_holm": _NAN,
                "significant": False,
                "diff_median_m": _NAN,
                "ci_low_m": _NAN,
                "ci_high_m": _NAN,
            }
            few = [f"{e} has {len(s)}" for e, s in ((ea, a), (eb, b)) if len(s) < 2]
            if few:
                res["reason"] = (
                    "fewer than 2 runs with a held-out evaluation (" + ", ".join(few) + ")"
                )
            else:
                u, p = mann_whitney(a, b)
                lo, hi = bootstrap_median_diff_ci(a, b)
                res.update(
                    tested=True,
                    U=u,
                    p=p,
                    prob_a_beats_b=u / (len(a) * len(b)),
                    diff_median_m=res["median_a_m"] - res["median_b_m"],
                    ci_low_m=lo,
                    ci_high_m=hi,
                )
            out.append(res)
    tested = [r for r in out if r["tested"]]
    adjusted, reject = holm([r["p"] for r in tested])
    for r, adj, rej in zip(tested, adjusted, reject, strict=True):
        r["p_holm"] = adj
        r["significant"] = bool(rej)
    return out


# -- equivalence and verdicts -----------------------------------------------------------
#
# A comparison that is not significant is not a tie: it is either an equivalence,
# shown by its own test, or unresolved. The equivalence test is TOST (two one-sided
# tests at 0.05) by interval inclusion: the two samples are equivalent within a
# margin ``m`` iff the bootstrap 90 % interval of the difference lies inside
# ``[-m, +m]`` (a 1 - 2 x 0.05 interval inside the margin rejects both "below -m"
# and "above +m" at 0.05). :func:`verdict` names what a comparison carries:
# "differs" (Holm-corrected p below 0.05), "equivalent within +-m m" (TOST), or
# "not resolved" (neither: the interval says how large a difference stays possible).

#: The equivalence margin (m) of :func:`verdict`: 0.3 m in 10 s is 3 cm/s of mean
#: forward speed, under a tenth of what a gait that holds (>= 3 m) walks.
EQUIVALENCE_MARGIN_M = 0.3
#: Coverage of the TOST interval (1 - 2 alpha).
TOST_LEVEL = 0.90
#: The three verdicts of :func:`verdict` (the equivalence one formatted with the margin).
DIFFERS, EQUIVALENT, NOT_RESOLVED = "differs", "equivalent within ±{margin:g} m", "not resolved"


def wilcoxon_paired(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p of the pairs ``(a[i], b[i])``; safe for no difference.

    :param a: first sample.
    :param b: second sample, paired with ``a`` (same length).
    :return: p (1.0 when every difference is 0).
    """
    from scipy.stats import wilcoxon

    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if d.size == 0 or np.all(d == 0):
        return 1.0
    p = float(wilcoxon(d, alternative="two-sided").pvalue)
    return p if math.isfinite(p) else 1.0


def bootstrap_paired_median_ci(
    a: Sequence[float],
    b: Sequence[float],
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap CI of the median of the paired differences ``a[i] - b[i]``.

    The pairs are resampled together (one sample of differences).

    :param a: first sample (at least 2 values).
    :param b: second sample, paired with ``a``.
    :param resamples: number of bootstrap resamples.
    :param seed: seed of the ``numpy.random.Generator``.
    :param level: coverage of the interval.
    :return: ``(low, high)``.
    """
    from scipy.stats import bootstrap

    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if np.all(d == d[0]):  # scipy refuses a degenerate sample
        return float(d[0]), float(d[0])
    res = bootstrap(
        (d,),
        np.median,
        n_resamples=resamples,
        confidence_level=level,
        method="percentile",
        vectorized=True,
        random_state=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def equivalence_interval(
    a: Sequence[float],
    b: Sequence[float],
    *,
    paired: bool = False,
    margin: float = EQUIVALENCE_MARGIN_M,
    level: float = TOST_LEVEL,
) -> dict[str, Any]:
    """TOST by interval inclusion on the median difference of two samples.

    :param a: first sample (at least 2 values).
    :param b: second sample (paired with ``a`` when ``paired``).
    :param paired: the median of the paired differences (else the difference of the
        medians, samples resampled independently).
    :param margin: the equivalence margin.
    :param level: the interval's coverage (0.90: TOST at 0.05).
    :return: ``lo``, ``hi`` (the interval), ``margin`` and ``equivalent`` (the interval
        inside ``[-margin, +margin]``).
    """
    ci = bootstrap_paired_median_ci if paired else bootstrap_median_diff_ci
    lo, hi = ci(a, b, level=level)
    return {"lo": lo, "hi": hi, "margin": margin, "equivalent": -margin <= lo and hi <= margin}


def verdict(
    p_holm: float,
    lo: float,
    hi: float,
    *,
    margin: float = EQUIVALENCE_MARGIN_M,
    alpha: float = ALPHA,
) -> str:
    """What one comparison carries: "differs", "equivalent within ±m m" or "not resolved".

    "differs" when the Holm-corrected p is below ``alpha`` (it wins over the
    equivalence: a small difference can be both resolved and inside the margin);
    else "equivalent within ±m m" when the TOST interval ``[lo, hi]`` lies inside
    ``[-margin, +margin]``; else "not resolved" (NaN inputs: not resolved).

    :param p_holm: the Holm-corrected p of the difference test.
    :param lo: low end of the TOST (90 %) interval of the difference.
    :param hi: high end.
    :param margin: the equivalence margin.
    :param alpha: the family-wise level.
    """
    if math.isfinite(p_holm) and p_holm < alpha:
        return DIFFERS
    if math.isfinite(lo) and math.isfinite(hi) and -margin <= lo and hi <= margin:
        return EQUIVALENT.format(margin=margin)
    return NOT_RESOLVED


def describe_verdict(
    p_holm: float, lo: float, hi: float, *, margin: float = EQUIVALENCE_MARGIN_M
) -> str:
    """:func:`verdict` with the interval it rests on, e.g. ``not resolved (90 % CI [-0.52,
    +0.81] m)``.

    :param p_holm: the Holm-corrected p.
    :param lo: low end of the 90 % interval.
    :param hi: high end.
    :param margin: the equivalence margin.
    """
    v = verdict(p_holm, lo, hi, margin=margin)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return v
    return f"{v} (90 % CI [{lo:+.2f}, {hi:+.2f}] m, margin ±{margin:g} m)"
