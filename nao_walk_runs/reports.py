"""``curve.png`` (matplotlib, Agg) and ``summary.md`` of a run folder."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import share_mode


def curve_png(path: Path, records: list[dict[str, Any]], title: str = "") -> None:
    """Plot best-so-far and per-generation median fitness against trials.

    :param path: the PNG to write (atomically).
    :param records: trial records with ``trial``, ``generation`` and ``fitness``.
    :param title: plot title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    if records:
        fit = np.array([float(r["fitness"]) for r in records])
        trials = np.arange(1, len(fit) + 1)
        ax.plot(trials, np.maximum.accumulate(fit), label="best fitness so far", lw=2)
        gens: dict[int, list[int]] = {}
        for k, r in enumerate(records):
            gens.setdefault(int(r["generation"]), []).append(k)
        gx = [max(ks) + 1 for ks in gens.values()]
        gy = [float(np.median(fit[ks])) for ks in gens.values()]
        ax.plot(gx, gy, "o-", ms=3, lw=1, label="generation median fitness")
        ax.scatter(trials, fit, s=3, alpha=0.25, color="gray", label="trials")
    ax.set_xlabel("trials")
    ax.set_ylabel("fitness")
    ax.set_title(f"{title}: fitness against trials" if title else "fitness against trials")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format="png")
        share_mode(tmp)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict | list):
        return "`" + json.dumps(v) + "`"
    return str(v)


def summary_md(
    config: Mapping[str, Any],
    records: list[dict[str, Any]],
    best: Mapping[str, Any] | None,
    extra: Mapping[str, Any],
) -> str:
    """Markdown summary of a run.

    :param config: the run config.
    :param records: all trial records.
    :param best: ``best.json`` content or None.
    :param extra: more key/value rows.
    """
    lines = [f"# Run summary: {config.get('optimizer')}", ""]
    lines += ["| setting | value |", "|---|---|"]
    for k in ("optimizer", "budget", "seed", "env_kwargs", "options"):
        lines.append(f"| {k} | {_fmt(config.get(k))} |")
    for k, v in extra.items():
        lines.append(f"| {k} | {_fmt(v)} |")
    falls = sum(bool(r["info"].get("fell")) for r in records)
    lines.append(f"| trials that fell | {falls} of {len(records)} |")
    lines.append("")
    if best is None:
        lines.append("No trial was completed.")
        return "\n".join(lines) + "\n"
    info = best["info"]
    lines += ["## Best trial", "", "| figure | value |", "|---|---|"]
    rows = [
        ("trial", best["trial"]),
        ("fitness", best["fitness"]),
        ("reward", best["reward"]),
        ("forward distance (m)", info.get("forward_distance_m")),
        ("mean forward speed (m/s)", info.get("mean_forward_speed_mps")),
        ("sideways drift (m)", info.get("sideways_drift_m")),
        ("roll gyro integral (rad)", info.get("gyro_roll_integral_rad")),
        ("fell", info.get("fell")),
        ("fall time (s)", info.get("fall_time_s")),
        ("simulated time (s)", info.get("sim_time_s")),
        (
            "touchdowns left / right",
            f"{info.get('touchdowns_left')} / {info.get('touchdowns_right')}",
        ),
        ("final stride (m)", info.get("final_stride_m")),
    ]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in rows]
    lines += [
        "",
        "## Best parameters",
        "",
        "| parameter | physical | normalized |",
        "|---|---|---|",
    ]
    for (name, phys), norm in zip(best["physical"].items(), best["normalized"], strict=True):
        lines.append(f"| {name} | {phys:.6g} | {norm:+.4f} |")
    lines += [
        "",
        "Replay: `nao-walk replay best.json --gif best.gif`; robustness: "
        "`nao-walk evaluate best.json --episodes 20`.",
        "",
    ]
    return "\n".join(lines)
