"""Kinematic ceiling of the paper's controller under the joint speed limit, and the measured gaits.

For a grid of hip heights ``H`` (crouch depth) and foot lifts ``h`` (lean
``gamma = 0``, which shifts hip pitch by a constant and changes no rate; roll
0), prints the fastest tracked walking speed ``v = alpha omega / pi`` whose
commanded joint targets never need more than 6.1395 rad/s
(:func:`nao_walk_env.kinematics_limits.max_trackable_speed`): free (any
stride inside reach and the joint ranges, any frequency), for the cosine
stance of eq. (3) and the linear stance, and capped by the box of
:mod:`nao_walk_env.params` (``f <= 2.5`` Hz, ``alpha <= 0.2`` m).

Then the test of that ceiling against what was walked: every gait of every
study whose parameters and measured speed are committed under
``docs/results/`` (:func:`collect_gaits`), with the ceiling at the gait's own
geometry (its ``H``, ``h``, ``gamma``, ``roll`` and stance profile), its own
commanded tracked speed ``alpha_max omega / pi`` and its measured mean forward
speed; per study and engine, how many gaits that did not fall (success rate
>= 0.95) walk faster than their ceiling (:func:`summary_rows`). The summary and
the ceilings go to ``docs/results/kinematic-ceiling/ceilings.json.gz``. Last,
the peak commanded rates of the shipped gaits. The ceiling is the speed at
which commanded targets can be tracked, no bound on the speed walked
(``docs/studies/kinematic-ceiling.md``). Pure numpy, no physics; two to four
minutes on one core.

    python experiments/kinematic_ceiling.py
"""

from __future__ import annotations

import functools
import gzip
import json
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_env.gaits import GAIT_ENV_KWARGS, GAITS
from nao_walk_env.kinematics_limits import (
    MAX_JOINT_SPEED,
    gait_kinematics,
    max_trackable_speed,
    trackable_omega,
    walking_speed,
)
from nao_walk_env.params import PARAM_HIGH, PARAM_INDEX, as_dict, decode

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "docs/results"
#: Where the per-gait rows and the summary are written.
OUT = RESULTS / "kinematic-ceiling/ceilings.json.gz"
H_GRID = (0.17, 0.19, 0.21, 0.23, 0.245, 0.265)
LIFT_GRID = (0.005, 0.01, 0.02, 0.03, 0.06)
OMEGA_BOX = float(PARAM_HIGH[PARAM_INDEX["omega"]])
ALPHA_BOX = float(PARAM_HIGH[PARAM_INDEX["alpha_max"]])
#: A gait "did not fall" when at least this share of its episodes ended standing.
STANDING = 0.95
ENGINES = ("pybullet", "mujoco", "ode")
#: The studies, in the order of the tables, with what was measured.
STUDIES: dict[str, str] = {
    "shipped": "the shipped gaits (`GAITS`, NaoWalk-v1), claim sets, 3 x 20 episodes, flat "
    "(rough and rough-ext: rough1, 1 cm rough floor)",
    "shipped-v0": "the `-v0` gaits, claim sets, flat, 3 x 20 (rough-ext-v0: 20 episodes)",
    "gaits-v1": "the re-search of the shipped gaits, 5 runs per gait, held out 20, search "
    "conditions",
    "study-0.1": "the optimizer study of 0.1 (NaoWalk-v0), 35 runs, held out 20",
    "optimizer-study": "the optimizer study (NaoWalk-v1), the 240 answers of its 12 entries judged "
    "on three engines, held out 20",
    "engine-transfer": "the engine-transfer study, 10 runs, held out 20",
    "three-engines": "the three-engine transfer, 40 runs, held out 20",
    "agreement": "the engine-agreement gaits, 312 gaits, 2 trials each",
    "long-cma": "the long CMA-ES run's best gait, 20 episodes (reset noise 0.01, 0.03)",
}


def _fmt(v: float, spec: str = ".3f") -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def _load(rel: str) -> Any:
    path = RESULTS / rel
    if path.suffix == ".gz":
        with gzip.open(path, "rt", encoding="utf-8") as f:
            return json.load(f)
    return json.loads(path.read_text(encoding="utf-8"))


def ceiling_table() -> float:
    """Print the ceiling per geometry of the grid; return its largest free cosine ceiling (m/s)."""
    print(f"Ceiling speed (m/s) under the joint speed limit {MAX_JOINT_SPEED} rad/s, gamma = 0")
    print("free: any valid stride and frequency; box: f <= 2.5 Hz and alpha <= 0.2 m;")
    print("'-': no stride keeps the targets inside reach and the joint ranges\n")
    print(
        "| H (m) | h (m) | cosine: v (m/s) | at f (Hz) | stride (m) | limiting joint "
        "| linear: v (m/s) | cosine in the box: v (m/s) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    top = 0.0
    for H in H_GRID:  # noqa: N806
        for h in LIFT_GRID:
            c = max_trackable_speed(H, h, 0.0, "cosine")
            lin = max_trackable_speed(H, h, 0.0, "linear")
            box = max_trackable_speed(
                H, h, 0.0, "cosine", alpha_limit=ALPHA_BOX, omega_limit=OMEGA_BOX
            )
            if math.isfinite(c.speed):
                top = max(top, float(c.speed))
            print(
                f"| {H:.3f} | {h:.3f} | {_fmt(c.speed)} | {_fmt(c.frequency, '.2f')} "
                f"| {_fmt(c.alpha)} | {c.limiting_joint or '-'} | {_fmt(lin.speed)} "
                f"| {_fmt(box.speed)} |"
            )
    print(f"\nlargest free cosine ceiling of the grid: {top:.3f} m/s")
    return top


def _row(
    study: str,
    engine: str,
    gait: str,
    normalized: Iterable[float],
    measured: dict[str, Any],
    env_kwargs: dict[str, Any] | None = None,
    condition: str = "",
) -> dict[str, Any]:
    """One measured gait: its geometry, commanded tracked speed and measured figures.

    :param study: a key of :data:`STUDIES`.
    :param engine: the engine it was walked on.
    :param gait: its label inside the study.
    :param normalized: its normalized 17-vector (decoded with :func:`nao_walk_env.params.decode`).
    :param measured: a card or held-out evaluation: ``episodes``, ``success_rate``,
        ``speed_mean_mps`` (the mean forward speed over its episodes).
    :param env_kwargs: the env kwargs it was walked with (only ``stance_profile`` matters here).
    :param condition: the card's condition it was walked on, if a card's.
    """
    p = as_dict(decode(np.asarray(list(normalized), dtype=np.float64)))
    return {
        "study": study,
        "engine": engine,
        "gait": gait,
        "condition": condition,
        "profile": (env_kwargs or {}).get("stance_profile", "cosine"),
        **{k: p[k] for k in ("omega", "alpha_max", "H", "h", "gamma", "roll")},
        "commanded_mps": walking_speed(p["alpha_max"], p["omega"]),
        "episodes": int(measured["episodes"]),
        "success_rate": float(measured["success_rate"]),
        "measured_mps": float(measured["speed_mean_mps"]),
    }


def _shipped_gaits() -> list[dict[str, Any]]:
    """The shipped gaits on the claim sets: v1 on three engines, -v0 on two.

    A v1 gait on the first condition of its claims (``flat``; ``rough1`` for
    ``rough`` and ``rough-ext``), on ODE the same condition; a -v0 gait on ``flat``.
    """
    rows = []
    v1 = _load("gaits-v1/gaits.json")
    ode = _load("cards-ode/cards.json.gz")["gaits"]
    for name, g in v1.items():
        kw = GAIT_ENV_KWARGS.get(name)
        cond = next(iter(g["claims"]["pybullet"]))
        for engine in ("pybullet", "mujoco"):
            card = g["claims"][engine][cond]
            rows.append(_row("shipped", engine, name, GAITS[name], card, kw, cond))
        rows.append(_row("shipped", "ode", name, GAITS[name], ode[name]["card"][cond], kw, cond))
    for engine in ("pybullet", "mujoco"):
        cards = _load(f"gaits/claim-sets/cards-v0-{engine}.json")["gaits"]
        for name, g in cards.items():
            _same(g["normalized"], f"{name}-v0")
            card = g["card"]["flat"]
            rows.append(
                _row("shipped-v0", engine, f"{name}-v0", GAITS[f"{name}-v0"], card, None, "flat")
            )
    g = _load("gaits/cards.json")["gaits"]["rough-ext"]  # NaoWalk-v0, PyBullet, 20 episodes
    _same(g["normalized"], "rough-ext-v0")
    kw = GAIT_ENV_KWARGS["rough-ext-v0"]
    v = GAITS["rough-ext-v0"]
    rows.append(_row("shipped-v0", "pybullet", "rough-ext-v0", v, g["card"]["flat"], kw, "flat"))
    return rows


def _same(normalized: list[float], name: str) -> None:
    """Refuse a card whose gait is not the shipped gait ``name``."""
    if not np.allclose(normalized, GAITS[name], atol=1e-6):
        raise ValueError(f"the card's gait is not GAITS[{name!r}]")


def _search_runs() -> list[dict[str, Any]]:
    """Runs with a ``best.json`` (answer and held-out evaluation): gaits-v1 and the 0.1 study."""
    rows = []
    for study, pattern in (("gaits-v1", "gaits-v1/*/seed*"), ("study-0.1", "study/runs/*/seed*")):
        for run in sorted(RESULTS.glob(pattern)):
            best = json.loads((run / "best.json").read_text(encoding="utf-8"))
            engine = best.get("engine") or best["env_kwargs"].get("engine", "pybullet")
            label = f"{run.parent.name}/{run.name}"
            rows.append(
                _row(study, engine, label, best["normalized"], best["holdout"], best["env_kwargs"])
            )
    return rows


def _optimizer_study() -> list[dict[str, Any]]:
    """The 240 answers of the optimizer study, judged on MuJoCo, PyBullet and ODE.

    The answers of the 12 entries judged on all three engines (the entries of
    ``engines-ode/answers.json``, their ODE judgements from there); entries
    added to ``runs.jsonl`` later are not read.
    """
    ode = {
        (entry, run["seed"]): run["judged_ode"]
        for entry, e in _load("engines-ode/answers.json")["entries"].items()
        for run in e["runs"]
    }
    rows = []
    path = RESULTS / "optimizer-study/runs.jsonl"
    for line in path.read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        if (r["entry"], r["seed"]) not in ode:
            continue
        label = f"{r['entry']}/seed{r['seed']}"
        judged = {
            "mujoco": r["judged_mujoco"],
            "pybullet": r["judged_pybullet"],
            "ode": ode[(r["entry"], r["seed"])],
        }
        for engine, j in judged.items():
            rows.append(_row("optimizer-study", engine, label, r["answer"], j))
    return rows


def _transfer_studies() -> list[dict[str, Any]]:
    """The engine-transfer runs (two engines) and the three-engine transfer (three)."""
    rows = []
    for study, rel, key in (
        ("engine-transfer", "engines/transfer.json", "normalized"),
        ("three-engines", "engines-ode/transfer.json", "answer"),
    ):
        for r in _load(rel)["runs"]:
            label = f"searched on {r['search_engine']}/seed{r['run_seed']}"
            for engine, j in r["judged"].items():
                rows.append(_row(study, engine, label, r[key], j))
    return rows


def _agreement_gaits() -> list[dict[str, Any]]:
    """The 312 engine-agreement gaits, two trials per engine (speed: the mean of the two)."""
    ode = {g["id"]: g["ode"] for g in _load("engines-ode/gaits.json")["per_gait"]}
    rows = []
    for g in _load("engines/gaits.json")["per_gait"]:
        trials = {"pybullet": g["pybullet"], "mujoco": g["mujoco"], "ode": ode[g["id"]]}
        for engine, ts in trials.items():
            measured = {
                "episodes": len(ts),
                "success_rate": sum(not t["fell"] for t in ts) / len(ts),
                "speed_mean_mps": sum(t["speed"] for t in ts) / len(ts),
            }
            rows.append(_row("agreement", engine, f"{g['source']}/{g['id']}", g["x"], measured))
    return rows


def _long_cma() -> list[dict[str, Any]]:
    """The long CMA-ES run's best gait on its two 20-episode evaluations (PyBullet, v0)."""
    best = _load("long-cma/best.json")
    return [
        _row("long-cma", "pybullet", f"best, {label}", best["normalized"], _load(rel))
        for label, rel in (
            ("reset noise 0.01", "long-cma/eval20.json"),
            ("reset noise 0.03", "long-cma/eval20_noise003.json"),
        )
    ]


def collect_gaits() -> list[dict[str, Any]]:
    """Every committed gait with a measured speed, one row per gait and engine (no ceilings)."""
    return (
        _shipped_gaits()
        + _search_runs()
        + _optimizer_study()
        + _transfer_studies()
        + _agreement_gaits()
        + _long_cma()
    )


@functools.cache
def gait_ceiling(
    H: float,  # noqa: N803
    h: float,
    gamma: float,
    roll: float,
    profile: str,
) -> tuple[float, float, str]:
    """The free ceiling of one gait's geometry: speed (m/s), frequency (Hz), limiting joint.

    :param H: hip height (m).
    :param h: foot lift (m).
    :param gamma: lean (rad).
    :param roll: sway amplitude (rad).
    :param profile: stance profile.
    :return: ``(nan, nan, "")`` when no stride keeps the targets in reach and the ranges.
    """
    c = max_trackable_speed(H, h, gamma, profile, roll)
    return float(c.speed), float(c.frequency), c.limiting_joint


def with_ceilings(
    rows: list[dict[str, Any]],
    ceiling: Callable[[float, float, float, float, str], tuple[float, float, str]] = gait_ceiling,
) -> list[dict[str, Any]]:
    """The rows with the ceiling of each gait's own geometry (``ceiling_mps`` and its frequency).

    :param rows: rows of :func:`collect_gaits`.
    :param ceiling: the ceiling of ``(H, h, gamma, roll, profile)``, :func:`gait_ceiling`.
    """
    out = []
    for r in rows:
        v, f, joint = ceiling(r["H"], r["h"], r["gamma"], r["roll"], r["profile"])
        out.append({**r, "ceiling_mps": v, "ceiling_hz": f, "ceiling_joint": joint})
    return out


def summary_rows(rows: list[dict[str, Any]], top: float) -> list[dict[str, Any]]:
    """Per study and engine: the gaits that did not fall and how many outrun their ceiling.

    :param rows: rows with ceilings (:func:`with_ceilings`).
    :param top: the grid's largest ceiling (m/s), counted against as well.
    """
    out = []
    for study in STUDIES:
        for engine in ENGINES:
            sel = [r for r in rows if r["study"] == study and r["engine"] == engine]
            if not sel:
                continue
            up = [r for r in sel if r["success_rate"] >= STANDING]
            valid = [r for r in up if math.isfinite(r["ceiling_mps"])]
            over = [r for r in valid if r["measured_mps"] > r["ceiling_mps"]]
            worst = max(valid, key=lambda r: r["measured_mps"] - r["ceiling_mps"], default=None)
            out.append(
                {
                    "study": study,
                    "engine": engine,
                    "gaits": len(sel),
                    "standing": len(up),
                    "no_valid_stride": len(up) - len(valid),
                    "over_ceiling": len(over),
                    "largest_excess_mps": worst["measured_mps"] - worst["ceiling_mps"]
                    if worst
                    else math.nan,
                    "largest_excess_gait": worst["gait"] if worst else "",
                    "largest_excess_of": [worst["measured_mps"], worst["ceiling_mps"]]
                    if worst
                    else [],
                    "fastest_mps": max((r["measured_mps"] for r in up), default=math.nan),
                    "over_top": sum(r["measured_mps"] > top for r in up),
                    "over_commanded": sum(r["measured_mps"] > r["commanded_mps"] for r in up),
                }
            )
    return out


def with_total(summary: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`summary_rows` and a last row over every study and engine (``study = "all"``)."""
    if not summary:
        return []
    worst = max(
        (s for s in summary if math.isfinite(s["largest_excess_mps"])),
        key=lambda s: s["largest_excess_mps"],
    )
    total: dict[str, Any] = {"study": "all", "engine": "all"}
    for k in ("gaits", "standing", "no_valid_stride", "over_ceiling", "over_top", "over_commanded"):
        total[k] = sum(s[k] for s in summary)
    total["largest_excess_mps"] = worst["largest_excess_mps"]
    total["largest_excess_gait"] = (
        f"{worst['study']}, {worst['engine']}: {worst['largest_excess_gait']}"
    )
    total["largest_excess_of"] = worst["largest_excess_of"]
    total["fastest_mps"] = max(s["fastest_mps"] for s in summary if math.isfinite(s["fastest_mps"]))
    return [*summary, total]


def summary_table(summary: list[dict[str, Any]], top: float) -> list[str]:
    """The Markdown lines of the page's first table (:func:`with_total` of :func:`summary_rows`).

    :param summary: its rows.
    :param top: the grid's largest ceiling (m/s), named in a header.
    """
    lines = [
        "| study | engine | gaits | did not fall | faster than their ceiling "
        "| largest excess (m/s): measured - ceiling, gait | fastest (m/s) "
        f"| faster than {top:.3f} m/s | faster than commanded |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        if s["largest_excess_of"]:
            m, c = s["largest_excess_of"]
            excess = (
                f"{s['largest_excess_mps']:+.3f} ({m:.3f} - {c:.3f}), {s['largest_excess_gait']}"
            )
        else:
            excess = "-"
        valid = s["standing"] - s["no_valid_stride"]
        lines.append(
            f"| {s['study']} | {s['engine']} | {s['gaits']} | {s['standing']} "
            f"| {s['over_ceiling']}/{valid} | {excess} | {_fmt(s['fastest_mps'])} "
            f"| {s['over_top']} | {s['over_commanded']} |"
        )
    return lines


def shipped_table(rows: list[dict[str, Any]]) -> list[str]:
    """The Markdown lines of the shipped gaits' table: ceiling, commanded and measured speeds.

    :param rows: rows with ceilings (:func:`with_ceilings`); the ``shipped`` studies are used.
    """
    lines = [
        "| gait | condition | profile | H (m) | h (m) | ceiling (m/s) | at f (Hz) | limiting joint "
        "| commanded (m/s) | at f (Hz) | measured, PyBullet | MuJoCo | ODE |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    names = dict.fromkeys(r["gait"] for r in rows if r["study"] in ("shipped", "shipped-v0"))
    for name in names:
        sel = {
            r["engine"]: r for r in rows if r["study"].startswith("shipped") and r["gait"] == name
        }
        r = next(iter(sel.values()))
        cells = []
        for engine in ENGINES:
            m = sel.get(engine)
            stood = round(m["success_rate"] * m["episodes"]) if m else 0
            cells.append(f"{m['measured_mps']:.3f} ({stood}/{m['episodes']})" if m else "-")
        lines.append(
            f"| {name} | {r['condition']} | {r['profile']} | {r['H']:.3f} | {r['h']:.4f} "
            f"| {_fmt(r['ceiling_mps'])} "
            f"| {_fmt(r['ceiling_hz'], '.2f')} | {r['ceiling_joint'] or '-'} "
            f"| {r['commanded_mps']:.3f} | {r['omega'] / (2 * math.pi):.2f} | "
            + " | ".join(cells)
            + " |"
        )
    return lines


def rates_table() -> list[str]:
    """The Markdown lines of the peak commanded rates of the shipped gaits and the long-cma best."""
    lines = [
        "| gait | profile | f (Hz) | stride (m) | hip pitch | knee | ankle pitch | hip/ankle roll "
        "| commanded v (m/s) | trackable f at this stride (Hz) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    gaits = {n: as_dict(decode(np.asarray(v, dtype=np.float64))) for n, v in GAITS.items()}
    gaits["long-cma best"] = _load("long-cma/best.json")["physical"]
    for name, g in gaits.items():
        profile = GAIT_ENV_KWARGS.get(name, {}).get("stance_profile", "cosine")
        k = gait_kinematics(g, profile)
        r = k.peak_rates
        w = trackable_omega(g["alpha_max"], g["H"], g["h"], g["gamma"], g["roll"], profile)
        lines.append(
            f"| {name} | {profile} | {g['omega'] / (2 * math.pi):.3f} | {g['alpha_max']:.4f} "
            f"| {r['hip_pitch']:.2f} | {r['knee']:.2f} | {r['ankle_pitch']:.2f} "
            f"| {r['hip_roll']:.2f} | {k.speed:.3f} | {w / (2 * math.pi):.2f} |"
        )
    return lines


def _jsonable(v: Any) -> Any:
    """NaN as None (strict JSON), recursively."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    return v


#: The fields of a row that fix its ceiling (:func:`gait_ceiling`'s arguments).
GEOMETRY = ("H", "h", "gamma", "roll", "profile")


def write_ceilings(rows: list[dict[str, Any]], summary: list[dict[str, Any]], top: float) -> None:
    """Write the summary and every geometry's ceiling to :data:`OUT`, gzipped (``null``: no stride).

    The rows themselves are not stored: :func:`collect_gaits` reads them from the
    committed results; ``ceilings`` holds ``[H, h, gamma, roll, profile, speed (m/s),
    frequency (Hz), limiting joint]`` per distinct geometry, one per line.

    :param rows: rows with ceilings (:func:`with_ceilings`).
    :param summary: :func:`with_total` of :func:`summary_rows`.
    :param top: the grid's largest ceiling (m/s).
    """
    doc = {
        "made_by": "python experiments/kinematic_ceiling.py",
        "max_joint_speed": MAX_JOINT_SPEED,
        "standing": STANDING,
        "grid_top_mps": top,
        "studies": STUDIES,
        "summary": summary,
    }
    geo: dict[tuple, list] = {}
    for r in rows:
        key = tuple(r[k] for k in GEOMETRY)
        geo[key] = [*key, r["ceiling_mps"], r["ceiling_hz"], r["ceiling_joint"]]
    lines = ",\n".join("  " + json.dumps(_jsonable(geo[k])) for k in sorted(geo))
    head = json.dumps(_jsonable(doc), indent=1)[: -len("\n}")]
    text = head + ',\n "ceilings": [\n' + lines + "\n ]\n}\n"
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_bytes(gzip.compress(text.encode("utf-8"), mtime=0))  # byte-stable


def read_stored(path: Path = OUT) -> dict[str, Any]:
    """The document :func:`write_ceilings` wrote (gzipped JSON).

    :param path: the written file.
    """
    return json.loads(gzip.decompress(path.read_bytes()).decode("utf-8"))


def stored_ceilings(
    path: Path = OUT,
) -> Callable[[float, float, float, float, str], tuple[float, float, str]]:
    """The ceilings written by :func:`write_ceilings`, as a ``ceiling`` for :func:`with_ceilings`.

    :param path: the written file.
    :return: a function of ``(H, h, gamma, roll, profile)``; KeyError for a geometry not stored.
    """
    doc = read_stored(path)
    nan = math.nan
    table = {
        tuple(c[:5]): (nan if c[5] is None else c[5], nan if c[6] is None else c[6], c[7])
        for c in doc["ceilings"]
    }

    def ceiling(H: float, h: float, gamma: float, roll: float, profile: str) -> tuple:  # noqa: N803
        return table[(H, h, gamma, roll, profile)]

    return ceiling


def main() -> None:
    """Print every table of the page and write :data:`OUT`."""
    top = ceiling_table()
    rows = with_ceilings(collect_gaits())
    summary = with_total(summary_rows(rows, top))
    print("\nMeasured gaits against the ceiling of their own geometry")
    print(f"(did not fall: success rate >= {STANDING}; 'faster than their ceiling' out of the")
    print("gaits whose geometry has a valid stride)\n")
    print("\n".join(summary_table(summary, top)))
    print("\nStudies:")
    for key, what in STUDIES.items():
        print(f"- {key}: {what}")
    print("\nThe shipped gaits: ceiling, commanded and measured speeds (flat claim sets)\n")
    print("\n".join(shipped_table(rows)))
    print("\nPeak commanded rates (rad/s) at the full stride alpha_max, own stance profile\n")
    print("\n".join(rates_table()))
    write_ceilings(rows, summary, top)
    print(f"\nsummary and ceilings: {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
