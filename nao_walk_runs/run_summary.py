"""The summary of a run folder: ``curve.png`` (matplotlib, Agg) and ``summary.md``.

The headline of a run is its held-out evaluation: the recommendation's
success rate and speed on reset seeds no search used. Training fitness is
shown beside it, and the best single trial only for reference.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import save_figure
from .task import engine_of


def curve_png(
    path: Path,
    records: list[dict[str, Any]],
    holdout: list[dict[str, Any]],
    title: str = "",
) -> None:
    """Training fitness (left) and held-out success rate and speed (right) against episodes.

    :param path: the PNG to write (atomically).
    :param records: trial records with ``generation``, ``fitness`` and ``episodes``.
    :param holdout: held-out evaluations with ``at_episodes``.
    :param title: plot title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
    if records:
        fit = np.array([float(r["fitness"]) for r in records])
        k = np.array([len(r.get("episodes", [1])) for r in records])
        eps = np.cumsum(k)
        ax.plot(eps, np.maximum.accumulate(fit), label="best fitness so far", lw=2)
        gens: dict[int, list[int]] = {}
        for i, r in enumerate(records):
            gens.setdefault(int(r["generation"]), []).append(i)
        gx = [eps[max(ks)] for ks in gens.values()]
        gy = [float(np.median(fit[ks])) for ks in gens.values()]
        ax.plot(gx, gy, "o-", ms=3, lw=1, label="generation median fitness")
        ax.scatter(eps, fit, s=3, alpha=0.25, color="gray", label="trials")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("fitness (training seeds)")
    ax.set_title("training")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if holdout:
        hx = [h["at_episodes"] for h in holdout]
        bx.plot(hx, [h["success_rate"] for h in holdout], "o-", color="C2", label="success rate")
        bx.set_ylim(-0.05, 1.05)
        cx = bx.twinx()
        cx.errorbar(
            hx,
            [h["speed_mean_mps"] for h in holdout],
            yerr=[h["speed_std_mps"] for h in holdout],
            fmt="s--",
            color="C3",
            capsize=3,
            label="speed (mean +- sd)",
        )
        cx.set_ylabel("held-out speed (m/s)")
        lines = bx.get_legend_handles_labels()
        more = cx.get_legend_handles_labels()
        bx.legend(lines[0] + more[0], lines[1] + more[1], loc="lower right", fontsize=8)
        n = holdout[-1]["episodes"]
        bx.set_title(f"recommendation on {n} held-out seeds")
    else:
        bx.set_title("no held-out evaluation yet")
    bx.set_xlabel("training episodes")
    bx.set_ylabel("held-out success rate (no fall)")
    bx.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict | list):
        return "`" + json.dumps(v) + "`"
    return str(v)


def holdout_line(h: Mapping[str, Any]) -> str:
    """One-line held-out result: successes, distance and speed with their spread."""
    return (
        f"{h['episodes'] - h['falls']}/{h['episodes']} without a fall, "
        f"distance {h['distance_mean_m']:.2f} +- {h['distance_std_m']:.2f} m, "
        f"speed {h['speed_mean_mps']:.3f} +- {h['speed_std_mps']:.3f} m/s, "
        f"mean |drift| {h['abs_drift_mean_m']:.2f} m"
    )


def _holdout_table(holdout: list[dict[str, Any]]) -> list[str]:
    """The summary's table of held-out evaluations (none: no lines)."""
    if not holdout:
        return []
    lines = [
        "## Held-out evaluations of the recommendation",
        "",
        "| training episodes | success | distance (m) | speed (m/s) | mean abs. drift (m) |",
        "|---|---|---|---|---|",
    ]
    shown = [
        h
        for i, h in enumerate(holdout)
        if i == 0 or h["at_episodes"] != holdout[i - 1]["at_episodes"]
    ]  # the final evaluation reuses the last due one when nothing changed since
    for h in shown:
        lines.append(
            f"| {h['at_episodes']} | {h['episodes'] - h['falls']}/{h['episodes']} | "
            f"{h['distance_mean_m']:.3f} +- {h['distance_std_m']:.3f} | "
            f"{h['speed_mean_mps']:.3f} +- {h['speed_std_mps']:.3f} | "
            f"{h['abs_drift_mean_m']:.3f} |"
        )
    lines.append("")
    return lines


#: The summary's sentence when a run keeps its start (see ``nao_walk_runs.driver``).
KEPT_START = (
    "The search did not beat its start on the held-out seeds, so the start is kept "
    "as the recommendation."
)


def _result_figures(h: Mapping[str, Any], best: Mapping[str, Any] | None) -> Mapping[str, Any]:
    """The held-out figures of the run's result: the start's when it was kept."""
    if best is not None and best.get("kept_start") and best.get("holdout"):
        return best["holdout"]
    return h


def _start_lines(best: Mapping[str, Any] | None) -> list[str]:
    """The summary's lines comparing the recommendation with the start (none: no start)."""
    if best is None or "kept_start" not in best:
        return []
    if best["kept_start"]:
        rec = best["recommendation"]["holdout"]
        return [
            f"{KEPT_START} The search's recommendation on the same seeds: {holdout_line(rec)}.",
            "",
        ]
    start = best["start"]["holdout"]
    return [
        f"The start on the same seeds: {holdout_line(start)}; the recommendation is at "
        "least as good on both success and mean speed, so it is the result.",
        "",
    ]


def summary_md(
    config: Mapping[str, Any],
    records: list[dict[str, Any]],
    holdout: list[dict[str, Any]],
    best: Mapping[str, Any] | None,
    extra: Mapping[str, Any],
) -> str:
    """Markdown summary of a run.

    :param config: the run config.
    :param records: all trial records.
    :param holdout: held-out evaluations.
    :param best: ``best.json`` content or None.
    :param extra: more key/value rows.
    """
    lines = [f"# Run summary: {config.get('optimizer')}", ""]
    if holdout:
        h = holdout[-1]
        lines += [
            f"**Result (held-out, {h['episodes']} reset seeds no search used, "
            f"after {h['at_episodes']} training episodes):** "
            f"{holdout_line(_result_figures(h, best))}.",
            "",
            *_start_lines(best),
        ]
    else:
        lines += ["**No held-out evaluation** (holdout 0): this run has no result to report.", ""]
    lines += ["| setting | value |", "|---|---|"]
    for k in ("optimizer", "budget", "seeds_per_candidate", "seed"):
        lines.append(f"| {k} | {_fmt(config.get(k))} |")
    lines.append(f"| engine | {engine_of(config)} |")
    for k in ("env_kwargs", "options"):
        lines.append(f"| {k} | {_fmt(config.get(k))} |")
    for k in ("holdout", "holdout_every", "holdout_seed"):
        lines.append(f"| {k} | {_fmt(config.get(k))} |")
    for k, v in extra.items():
        lines.append(f"| {k} | {_fmt(v)} |")
    eps = [e for r in records for e in r.get("episodes", [])]
    falls = sum(bool(e["info"].get("fell")) for e in eps)
    lines.append(f"| training episodes that fell | {falls} of {len(eps)} |")
    lines.append("")
    lines += _holdout_table(holdout)
    if best is not None:
        kept = " (the start, kept: the search did not beat it)" if best.get("kept_start") else ""
        lines += [
            f"## Recommended parameters{kept}",
            "",
            "| parameter | physical | normalized |",
            "|---|---|---|",
        ]
        for (name, phys), norm in zip(best["physical"].items(), best["normalized"], strict=True):
            lines.append(f"| {name} | {phys:.6g} | {norm:+.4f} |")
        lines.append("")
        bt = best.get("best_trial")
        if bt is not None:
            lines += [
                "## Best single training trial (for reference only: a lucky draw, not a result)",
                "",
                f"Trial {bt['trial']}, fitness {_fmt(bt['fitness'])}, metrics "
                f"{_fmt(bt.get('metrics'))}, on reset seeds {bt['reset_seeds']}.",
                "",
            ]
    lines += [
        "Replay: `nao-walk replay best.json --gif best.gif`; more seeds: "
        "`nao-walk evaluate best.json --episodes 20 --seed 1`.",
        "",
    ]
    return "\n".join(lines)
