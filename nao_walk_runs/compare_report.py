"""The report of a comparison: figures, ``table.csv`` and ``report.md``.

Several entries (``optimizer@variant``) over several seeds; the numbers come
from :mod:`nao_walk_runs.stats` (curves, runtime ECDFs, the table, the tests,
and what each means). This module draws and writes them, atomically, into the
comparison folder:

* ``distance.png`` and ``success.png``: held-out mean distance (m) and held-out
  success rate against training episodes: the median over the entry's runs
  (:func:`~nao_walk_runs.stats.curve_quantiles`), the interquartile range shaded.
* ``ecdf.png``: the COCO-style runtime ECDF (:func:`~nao_walk_runs.stats.ecdf`).
  A curve that is higher and further left is better; its value at the right end
  is the fraction of targets reached at all; the area above it is a mean runtime.
* ``table.csv``: one row per entry (:data:`~nao_walk_runs.stats.TABLE_COLUMNS`);
  missing values (no held-out evaluation yet) are empty fields.
* ``report.md``: the same table as ``median [q25, q75]``, the figures, and the
  pairwise comparisons (:func:`~nao_walk_runs.stats.pairwise`).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_write_text, save_figure
from .stats import (
    ALPHA,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    DEFAULT_TARGETS,
    TABLE_COLUMNS,
    as_float,
    curve_quantiles,
    ecdf,
    entry_row,
    group_by_entry,
    holdouts,
    min_two_sided_p,
    pairwise,
)


def _json(v: Any) -> Any:
    """JSON-safe value: NaN / inf floats become ``None``, numpy scalars plain Python."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


# ---------------------------------------------------------------- figures


def _label(entry: str, runs: Sequence[dict[str, Any]]) -> str:
    """An entry's legend: its seeds, and what is missing."""
    n = len(runs)
    extra = []
    running = sum(1 for r in runs if not r.get("complete"))
    if running:
        extra.append(f"{running} in progress")
    if not any(holdouts(r) for r in runs):
        extra.append("no held-out yet")
    tail = (", " + ", ".join(extra)) if extra else ""
    return f"{entry} (n={n} seed{'s' if n != 1 else ''}{tail})"


def _axes() -> tuple[Any, Any]:
    """A new figure and its axes (the Agg backend: no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(8, 4.5), dpi=100)


def _save(fig: Any, ax: Any, path: Path, title: str, ylabel: str, fraction: bool) -> None:
    """Label the axes (episodes on x; ``fraction``: y in [0, 1]) and save the figure."""
    ax.set_xlabel("training episodes")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.set_xlim(left=0)
    if fraction:
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _curve_png(
    path: Path,
    groups: dict[str, list[dict[str, Any]]],
    key: str,
    ylabel: str,
    title: str,
    budget: int | None,
) -> None:
    """One held-out field against episodes: each entry's median step curve, IQR shaded."""
    fig, ax = _axes()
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
    head = f"{title}: {ylabel} (median over seeds, IQR shaded)"
    _save(fig, ax, path, head, ylabel, key == "success_rate")


def _ecdf_png(
    path: Path,
    groups: dict[str, list[dict[str, Any]]],
    targets: Sequence[tuple[float, float]],
    title: str,
    x_end: float,
) -> None:
    """Each entry's runtime ECDF against episodes, drawn to ``x_end``."""
    fig, ax = _axes()
    for k, (entry, rs) in enumerate(groups.items()):
        xs, ys = ecdf(rs, targets)
        px = np.concatenate([[0.0], xs, [max(x_end, xs[-1] if xs.size else 0.0)]])
        py = np.concatenate([[0.0], ys, [ys[-1] if ys.size else 0.0]])
        ax.step(px, py, where="post", color=f"C{k % 10}", lw=2, label=_label(entry, rs))
        ax.plot(xs, ys, "o", ms=4, color=f"C{k % 10}")
    head = f"{title}: runtime ECDF over runs and {len(targets)} targets"
    _save(fig, ax, path, head, "fraction of (run, target) pairs reached", True)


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
        no_h = sum(1 for r in rs if not holdouts(r))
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
    groups = group_by_entry(runs)
    rows = [entry_row(e, rs, tgts) for e, rs in groups.items()]
    pairs = pairwise(groups) if len(groups) >= 2 else []

    ends = [float(budget)] if budget is not None else []
    for r in runs:
        ends.append(as_float(r.get("episodes")))
        ends += [float(h["at_episodes"]) for h in holdouts(r)]
    x_end = max([x for x in ends if math.isfinite(x)], default=0.0)
    for name, key, ylabel in (
        ("distance.png", "distance_mean_m", "held-out mean distance (m)"),
        ("success.png", "success_rate", "held-out success rate"),
    ):
        _curve_png(out_dir / name, groups, key, ylabel, title, budget)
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
