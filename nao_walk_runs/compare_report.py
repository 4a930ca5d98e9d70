"""Report of a comparison: several entries (``optimizer@variant``) over several seeds.

This module reads plain data only: one dict per run (an (entry, seed) pair) with its
held-out evaluations. It writes, atomically, into the comparison folder:

* ``distance.png`` and ``success.png``: held-out mean distance (m) and held-out success
  rate against training episodes. Each run is a step function (its value at episode ``e``
  is its last held-out evaluation with ``at_episodes <= e``; before its first one it has no
  value, after its last one it keeps that value). At each episode where some run of the
  entry was evaluated, the line is the **median over the runs that have a value** and the
  shaded band the interquartile range (25-75 %). Medians and IQRs, not means and standard
  deviations: with 5-10 seeds, one diverged seed moves a mean a lot and a median little,
  and a band that is not symmetric tells whether the spread is up or down.
* ``ecdf.png``: the COCO-style runtime ECDF. A *target* is a pair (success rate, distance);
  a run reaches it at the first held-out evaluation with ``success_rate >= s`` **and**
  ``distance_mean_m >= d``. For each entry, the curve is the fraction of all (run, target)
  pairs reached by episode ``e``. Runs that never reach a target (or are still in
  progress and have not reached it yet) count in the denominator, as unsolved trials do
  in COCO. A curve that is higher and further left is better; its value at the right end
  is the fraction of targets reached at all; the area above it is a mean runtime.
* ``table.csv``: one row per entry; the statistics of each run's *final* (last) held-out
  evaluation over the entry's runs: median, 25 % and 75 % quantiles (``numpy.percentile``,
  linear interpolation), the median wall time of the complete runs, and the fraction of
  (run, target) pairs reached at the end. Missing values (no held-out evaluation yet) are
  empty fields.
* ``report.md``: the same table as ``median [q25, q75]``, the figures, and the pairwise
  comparisons.

Pairwise comparisons (on each run's final held-out mean distance, one value per seed):

* **Mann-Whitney U** (``scipy.stats.mannwhitneyu``, two-sided): does one entry tend to
  give larger values than the other? No normality assumed. ``U`` is the statistic of the
  first entry; ``U / (n1 n2)`` is the probability that a random run of the first entry
  beats a random run of the second (ties count one half). With few seeds the test is
  coarse: the smallest two-sided p the exact test can give is ``2 / C(n1 + n2, n1)``
  (``2/252 ≈ 0.008`` for 5 vs 5; ``2/20 = 0.1`` for 3 vs 3, so 3 seeds can never be
  significant at 0.05). The report prints this minimum for every pair.
* **Bootstrap 95 % CI** of ``median(first) - median(second)``: both samples resampled
  with replacement independently (10,000 resamples, fixed seed, percentile interval).
  It tells how large the difference is, the test only whether there is one. With few seeds
  the interval is rough (its coverage is below 95 %), read it as an order of magnitude.
* **Multiple comparisons**: with ``k`` entries there are ``k (k - 1) / 2`` pairs; testing
  each at 0.05 would find spurious differences. Significance is marked at a
  **Holm-corrected** family-wise level of 0.05 over the pairs actually tested (the number
  is stated); raw p-values are given too. Entries with fewer than 2 runs that have a
  held-out evaluation are not tested.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_write_text
from .reports import save_figure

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


# ---------------------------------------------------------------- small helpers


def _f(v: Any) -> float:
    """A float, NaN for ``None`` or anything not a number."""
    try:
        return float(v) if v is not None else _NAN
    except (TypeError, ValueError):
        return _NAN


def _holdouts(run: dict[str, Any]) -> list[dict[str, Any]]:
    """The run's held-out evaluations sorted by ``at_episodes`` (stable)."""
    hs = [h for h in (run.get("holdout") or []) if h.get("at_episodes") is not None]
    return sorted(hs, key=lambda h: float(h["at_episodes"]))


def _quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    """``(median, q25, q75)`` of the finite values (``numpy.percentile``); NaNs if none."""
    a = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if a.size == 0:
        return _NAN, _NAN, _NAN
    q25, med, q75 = np.percentile(a, [25, 50, 75])
    return float(med), float(q25), float(q75)


def _json(v: Any) -> Any:
    """JSON-safe value: NaN / inf floats become ``None``, numpy scalars plain Python."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _group(runs: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Runs by entry, entries in order of first appearance."""
    out: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        out.setdefault(str(r["entry"]), []).append(r)
    return out


# ---------------------------------------------------------------- statistics


def step_value(run: dict[str, Any], episode: float, key: str) -> float:
    """The run's held-out ``key`` at ``episode`` as a step function.

    :param run: a run dict with ``holdout``.
    :param episode: training episodes.
    :param key: a held-out field, e.g. ``distance_mean_m``.
    :return: the value of the last evaluation with ``at_episodes <= episode``; NaN before
        the first one.
    """
    val = _NAN
    for h in _holdouts(run):
        if float(h["at_episodes"]) <= episode:
            val = _f(h.get(key))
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
    grid = sorted({float(h["at_episodes"]) for r in runs for h in _holdouts(r)})
    med, lo, hi, n = [], [], [], []
    for e in grid:
        vals = [step_value(r, e, key) for r in runs]
        vals = [v for v in vals if math.isfinite(v)]
        m, q25, q75 = _quartiles(vals)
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
    hs = _holdouts(run)
    out = []
    for s, d in targets:
        hit = math.inf
        for h in hs:
            if _f(h.get("success_rate")) >= s and _f(h.get("distance_mean_m")) >= d:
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
    """Percentile bootstrap CI of ``median(a) - median(b)`` (independent resampling).

    :param a: first sample.
    :param b: second sample.
    :param resamples: number of bootstrap resamples.
    :param seed: seed of the ``numpy.random.Generator`` (the CI is reproducible).
    :param level: coverage of the interval.
    :return: ``(low, high)``.
    """
    rng = np.random.default_rng(seed)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ma = np.median(a[rng.integers(0, a.size, size=(resamples, a.size))], axis=1)
    mb = np.median(b[rng.integers(0, b.size, size=(resamples, b.size))], axis=1)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(ma - mb, [tail, 100.0 - tail])
    return float(lo), float(hi)


# ---------------------------------------------------------------- table and tests


def _final(run: dict[str, Any], key: str) -> float:
    hs = _holdouts(run)
    return _f(hs[-1].get(key)) if hs else _NAN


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
        "n_with_holdout": sum(1 for r in runs if _holdouts(r)),
    }
    for name, key, unit in (
        ("speed", "speed_mean_mps", "_mps"),
        ("success", "success_rate", ""),
        ("distance", "distance_mean_m", "_m"),
    ):
        med, q25, q75 = _quartiles([_final(r, key) for r in runs])
        row[f"{name}_median{unit}"] = med
        row[f"{name}_q25{unit}"] = q25
        row[f"{name}_q75{unit}"] = q75
    walls = [_f(r.get("wall_time_s")) for r in runs if r.get("complete")]
    row["wall_time_median_s"] = _quartiles(walls)[0]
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
        e: [v for v in (_final(r, "distance_mean_m") for r in rs) if math.isfinite(v)]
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
                "median_a_m": _quartiles(a)[0],
                "median_b_m": _quartiles(b)[0],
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


# ---------------------------------------------------------------- figures


def _label(entry: str, runs: Sequence[dict[str, Any]]) -> str:
    n = len(runs)
    extra = []
    running = sum(1 for r in runs if not r.get("complete"))
    if running:
        extra.append(f"{running} in progress")
    if not any(_holdouts(r) for r in runs):
        extra.append("no held-out yet")
    tail = (", " + ", ".join(extra)) if extra else ""
    return f"{entry} (n={n} seed{'s' if n != 1 else ''}{tail})"


def _curve_png(
    path: Path,
    groups: dict[str, list[dict[str, Any]]],
    key: str,
    ylabel: str,
    title: str,
    budget: int | None,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for k, (entry, rs) in enumerate(groups.items()):
        color = f"C{k % 10}"
        xs, med, lo, hi, _ = curve_quantiles(rs, key)
        if xs.size == 0:
            ax.plot([], [], color=color, label=_label(entry, rs))
            continue
        ax.plot(xs, med, "o", ms=4, color=color)  # the evaluation points
        if budget is not None and budget > xs[-1]:
            xs = np.append(xs, float(budget))
            med, lo, hi = (np.append(v, v[-1]) for v in (med, lo, hi))
        ax.step(xs, med, where="post", color=color, lw=2, label=_label(entry, rs))
        ax.fill_between(xs, lo, hi, step="post", color=color, alpha=0.2, lw=0)
    if budget is not None:
        ax.axvline(budget, color="gray", ls=":", lw=1)
    ax.set_xlabel("training episodes")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title}: {ylabel} (median over seeds, IQR shaded)")
    ax.set_xlim(left=0)
    if key == "success_rate":
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _ecdf_png(
    path: Path,
    groups: dict[str, list[dict[str, Any]]],
    targets: Sequence[tuple[float, float]],
    title: str,
    x_end: float,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for k, (entry, rs) in enumerate(groups.items()):
        xs, ys = ecdf(rs, targets)
        px = np.concatenate([[0.0], xs, [max(x_end, xs[-1] if xs.size else 0.0)]])
        py = np.concatenate([[0.0], ys, [ys[-1] if ys.size else 0.0]])
        ax.step(px, py, where="post", color=f"C{k % 10}", lw=2, label=_label(entry, rs))
        ax.plot(xs, ys, "o", ms=4, color=f"C{k % 10}")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("fraction of (run, target) pairs reached")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlim(left=0)
    ax.set_title(f"{title}: runtime ECDF over runs and {len(targets)} targets")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


# ---------------------------------------------------------------- text outputs


def _csv_value(v: Any) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def _table_csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TABLE_COLUMNS)
    for r in rows:
        w.writerow([_csv_value(r[c]) for c in TABLE_COLUMNS])
    return buf.getvalue()


def _num(v: float, fmt: str) -> str:
    return format(v, fmt) if isinstance(v, int | float) and math.isfinite(v) else "-"


def _miqr(row: dict[str, Any], name: str, unit: str, fmt: str) -> str:
    med = row[f"{name}_median{unit}"]
    if not math.isfinite(med):
        return "-"
    q25, q75 = row[f"{name}_q25{unit}"], row[f"{name}_q75{unit}"]
    return f"{_num(med, fmt)} [{_num(q25, fmt)}, {_num(q75, fmt)}]"


def _p(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{v:.2e}" if v < 1e-3 else f"{v:.4f}"


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|")


def _entries_md(groups: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The list of entries: seeds, engine, and what is missing."""
    L: list[str] = ["## Entries and seeds", ""]
    for entry, rs in groups.items():
        seeds = ", ".join(str(r.get("seed")) for r in rs)
        notes = []
        running = sum(1 for r in rs if not r.get("complete"))
        if running:
            notes.append(f"{running} of {len(rs)} runs still in progress")
        no_h = sum(1 for r in rs if not _holdouts(r))
        if no_h:
            notes.append(f"{no_h} of {len(rs)} runs have no held-out evaluation yet")
        n_h = len(rs) - no_h
        if n_h == 1:
            notes.append("only 1 run with a held-out evaluation: no test possible")
        elif n_h == 0:
            notes.append("no test possible")
        tail = f" — **{'; '.join(notes)}**" if notes else ""
        engines = sorted({str(r["engine"]) for r in rs if r.get("engine")})
        on = f", engine {', '.join(engines)}" if engines else ""
        L.append(f"- `{entry}`: {len(rs)} seed{'s' if len(rs) != 1 else ''} ({seeds}){on}{tail}")
    L.append("")
    return L


def _pairwise_md(pairs: Sequence[dict[str, Any]]) -> list[str]:
    """The pairwise comparisons section (two entries or more)."""
    L: list[str] = []
    tested = [p for p in pairs if p["tested"]]
    m = len(tested)
    L += [
        "## Pairwise comparisons",
        "",
        "On each run's final held-out mean distance (one value per seed). Two-sided "
        "Mann-Whitney U test (scipy.stats.mannwhitneyu); `U` is the statistic of entry A, "
        "`P(A>B)` = U / (n1 n2) the probability that a random run of A goes further than "
        "a random run of B (ties count 1/2). Difference of medians A − B with a "
        f"percentile bootstrap 95 % CI ({BOOTSTRAP_RESAMPLES} resamples, seed "
        f"{BOOTSTRAP_SEED}).",
        "",
        f"**{m} comparison{'s' if m != 1 else ''} tested** out of {len(pairs)} pairs. "
        f"Significance (`*`) is at a Holm-corrected family-wise level of {ALPHA} over "
        f"the {m} test{'s' if m != 1 else ''}; the raw p-values are **not** corrected, use "
        "the Holm column. The exact U test cannot give a two-sided p below "
        "2 / C(n1 + n2, n1) (e.g. 2/252 ≈ 0.008 for 5 vs 5 seeds)"
        + ("; for the sample sizes here:" if m else "."),
        "",
    ]
    sizes = sorted({(p["n1"], p["n2"]) for p in tested})
    for n1, n2 in sizes:
        c = math.comb(n1 + n2, n1)
        L.append(
            f"- With {n1} vs {n2} seeds the smallest two-sided p the U test can give is "
            f"2 / C({n1 + n2}, {n1}) = 2/{c} ≈ {min_two_sided_p(n1, n2):.4g}"
            + (
                f" — above {ALPHA}: no difference can be significant with so few seeds."
                if min_two_sided_p(n1, n2) > ALPHA
                else "."
            )
        )
    if sizes:
        L.append("")
    if tested:
        L += [
            "| A | B | n1 | n2 | median A (m) | median B (m) | A − B [95 % CI] (m) "
            "| U | P(A>B) | p | min p | p (Holm) | sig. |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for p in tested:
            L.append(
                f"| `{_md_escape(p['entry_a'])}` | `{_md_escape(p['entry_b'])}` "
                f"| {p['n1']} | {p['n2']} | {_num(p['median_a_m'], '.2f')} "
                f"| {_num(p['median_b_m'], '.2f')} | {_num(p['diff_median_m'], '+.2f')} "
                f"[{_num(p['ci_low_m'], '+.2f')}, {_num(p['ci_high_m'], '+.2f')}] "
                f"| {p['U']:g} | {_num(p['prob_a_beats_b'], '.2f')} | {_p(p['p'])} "
                f"| {_p(p['min_p'])} | {_p(p['p_holm'])} "
                f"| {'*' if p['significant'] else ''} |"
            )
        L.append("")
    untested = [p for p in pairs if not p["tested"]]
    if untested:
        L += ["Not tested:", ""]
        for p in untested:
            L.append(f"- `{p['entry_a']}` vs `{p['entry_b']}`: {p['reason']}.")
        L.append("")
    L += [
        "Reading: a significant difference says the entries differ at this budget on "
        "these seeds, the CI says by how much; a non-significant one with a wide CI says "
        "more seeds are needed, not that the entries are equal.",
        "",
    ]
    return L


def _report_md(
    title: str,
    command: str | None,
    budget: int | None,
    targets: Sequence[tuple[float, float]],
    groups: dict[str, list[dict[str, Any]]],
    rows: Sequence[dict[str, Any]],
    pairs: Sequence[dict[str, Any]],
) -> str:
    L: list[str] = [f"# {title}", ""]
    if command:
        L += ["Command:", "", "```", command, "```", ""]
    L.append(
        f"Budget: {budget} training episodes per run."
        if budget is not None
        else "Budget: not given."
    )
    L.append("")
    n_all = sum(len(rs) for rs in groups.values())
    n_running = sum(1 for rs in groups.values() for r in rs if not r.get("complete"))
    if n_running:
        L += [
            f"**Warning: {n_running} of {n_all} runs still in progress**; their last held-out "
            "evaluation so far stands in for the final one. The results below are provisional.",
            "",
        ]
    L += _entries_md(groups)

    L += [
        "## Final held-out results",
        "",
        "Each run's last held-out evaluation; `median [q25, q75]` over the entry's runs "
        "(`-`: no held-out evaluation yet). Wall time: median over complete runs. "
        f"Targets reached: fraction of (run, target) pairs over {len(targets)} targets "
        "(success rate, mean distance): "
        + ", ".join(f"({s:g}, {d:g} m)" for s, d in targets)
        + ".",
        "",
        "| entry | runs (complete) | speed (m/s) | success rate | distance (m) "
        "| wall time / run (s) | targets reached |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        L.append(
            f"| `{_md_escape(r['entry'])}` | {r['n_runs']} ({r['n_complete']}) "
            f"| {_miqr(r, 'speed', '_mps', '.3f')} | {_miqr(r, 'success', '', '.2f')} "
            f"| {_miqr(r, 'distance', '_m', '.2f')} | {_num(r['wall_time_median_s'], '.0f')} "
            f"| {_num(r['targets_reached_frac'], '.2f')} |"
        )
    L += ["", "Machine-readable: [table.csv](table.csv).", ""]

    L += [
        "## Learning curves",
        "",
        "Median over seeds of the held-out evaluations against training episodes, "
        "interquartile range shaded. Each run is a step function (last evaluation so far); "
        "at each episode the median is over the runs evaluated by then.",
        "",
        "![held-out mean distance](distance.png)",
        "",
        "![held-out success rate](success.png)",
        "",
        "## Runtime ECDF",
        "",
        "Fraction of (run, target) pairs reached against training episodes (COCO style): "
        "higher and further left is better; runs that never reach a target count as "
        "not reached.",
        "",
        "![runtime ECDF](ecdf.png)",
        "",
    ]

    if len(groups) >= 2:
        L += _pairwise_md(pairs)
    return "\n".join(L)


# ---------------------------------------------------------------- entry point


def write_report(
    out_dir: Path,
    runs: list[dict],
    *,
    title: str = "Comparison",
    targets: Sequence[tuple[float, float]] | None = None,
    budget: int | None = None,
    command: str | None = None,
) -> dict:
    """Write the comparison report (figures, ``table.csv``, ``report.md``) into ``out_dir``.

    :param out_dir: the folder (created if missing); every file is written atomically.
    :param runs: one dict per run: ``entry``, ``optimizer``, ``variant``, ``seed``,
        ``complete``, ``wall_time_s``, ``episodes``, optionally ``engine`` (named in
        the list of entries) and ``holdout`` (a list of held-out
        evaluations with ``at_episodes``, ``success_rate``, ``distance_mean_m``,
        ``speed_mean_mps``, ...).
    :param title: report title.
    :param targets: ``(success_rate, distance_m)`` pairs for the ECDF and the
        "targets reached" column; :data:`DEFAULT_TARGETS` if ``None``.
    :param budget: training episodes per run (stated; the x axes extend to it).
    :param command: the command that produced the comparison (stated).
    :return: ``{"rows": [...], "pairwise": [...], "ecdf": {entry: {"episodes", "fraction"}},
        "files": [...], "n_in_progress": int}``, JSON types only (NaN as ``None``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tgts = [(float(s), float(d)) for s, d in (DEFAULT_TARGETS if targets is None else targets)]
    groups = _group(runs)
    rows = [entry_row(e, rs, tgts) for e, rs in groups.items()]
    pairs = pairwise(groups) if len(groups) >= 2 else []

    ends = [float(budget)] if budget is not None else []
    for r in runs:
        ends.append(_f(r.get("episodes")))
        ends += [float(h["at_episodes"]) for h in _holdouts(r)]
    x_end = max([x for x in ends if math.isfinite(x)], default=0.0)

    _curve_png(
        out_dir / "distance.png",
        groups,
        "distance_mean_m",
        "held-out mean distance (m)",
        title,
        budget,
    )
    _curve_png(
        out_dir / "success.png", groups, "success_rate", "held-out success rate", title, budget
    )
    _ecdf_png(out_dir / "ecdf.png", groups, tgts, title, x_end)
    atomic_write_text(out_dir / "table.csv", _table_csv(rows))
    atomic_write_text(
        out_dir / "report.md", _report_md(title, command, budget, tgts, groups, rows, pairs)
    )

    ecdfs = {}
    for e, rs in groups.items():
        xs, ys = ecdf(rs, tgts)
        ecdfs[e] = {"episodes": [float(x) for x in xs], "fraction": [float(y) for y in ys]}
    return {
        "rows": [{k: _json(v) for k, v in r.items()} for r in rows],
        "pairwise": [{k: _json(v) for k, v in p.items()} for p in pairs],
        "ecdf": ecdfs,
        "targets": [list(t) for t in tgts],
        "n_in_progress": sum(1 for r in runs if not r.get("complete")),
        "files": ["distance.png", "success.png", "ecdf.png", "table.csv", "report.md"],
    }
