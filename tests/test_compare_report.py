"""nao_walk_runs.compare_report and nao_walk_runs.stats on synthetic runs (no simulator)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from nao_walk_runs import compare_report as cr
from nao_walk_runs import stats

FILES = {"distance.png", "success.png", "ecdf.png", "table.csv", "report.md"}


def _h(at: int, success: float, dist: float, speed: float | None = None) -> dict:
    speed = dist / 10.0 if speed is None else speed
    return {
        "at_episodes": at,
        "episodes": 20,
        "success_rate": success,
        "distance_mean_m": dist,
        "distance_median_m": dist,
        "speed_mean_mps": speed,
        "abs_drift_mean_m": 0.3,
        "per_episode": [
            {"reset_seed": 11, "forward_distance_m": dist, "mean_forward_speed_mps": speed}
        ],
    }


def _run(entry: str, seed: int, holdout: list[dict], complete: bool = True, wall=100.0) -> dict:
    opt, var = entry.split("@")
    return {
        "entry": entry,
        "optimizer": opt,
        "variant": var,
        "seed": seed,
        "complete": complete,
        "wall_time_s": wall,
        "episodes": max([h["at_episodes"] for h in holdout], default=0),
        "holdout": holdout,
    }


# A: 6 seeds on grid 100/200/300; every seed reaches the same targets at the same time:
#   at 100: (0.5, 1 m) -> 1 of 10;  at 200: (0.9|0.5, 1..3 m) -> 6;  at 300: (.., 1..4 m) -> 8.
A_FINAL = [4.05, 4.10, 4.20, 4.30, 4.40, 4.55]
A_SPEED = [0.40, 0.41, 0.43, 0.45, 0.47, 0.50]
# B: 6 seeds on grid 150/300 (different grid); 5 complete reach only (0.5, 1 m) at 300;
#   one run in progress, only evaluated at 150, reaches nothing.
B_FINAL = [1.20, 1.30, 1.40, 1.50, 1.70]
B_RUNNING = 0.80


def _runs() -> list[dict]:
    runs = []
    for k, (d, v) in enumerate(zip(A_FINAL, A_SPEED, strict=True)):
        runs.append(
            _run(
                "es@full",
                k,
                [_h(100, 0.5, 1.5 + 0.01 * k), _h(200, 0.9, 3.2 + 0.01 * k), _h(300, 0.95, d, v)],
                wall=500.0 + 10 * k,
            )
        )
    for k, d in enumerate(B_FINAL):
        runs.append(_run("sb3@ppo", k, [_h(150, 0.2, 0.5), _h(300, 0.6, d)], wall=50.0 + k))
    runs.append(_run("sb3@ppo", 5, [_h(150, 0.3, B_RUNNING)], complete=False, wall=20.0))
    runs.append(_run("cma@one", 0, [_h(300, 1.0, 2.5)]))
    runs.append(_run("rand@none", 0, [], complete=False, wall=1.0))
    runs.append(_run("rand@none", 1, []))
    return runs


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("cmp")
    res = cr.write_report(
        out, _runs(), title="Test comparison", budget=300, command="nao-walk compare x"
    )
    return out, res


def _read_csv(path: Path) -> dict[str, dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return {r["entry"]: r for r in csv.DictReader(f)}


def _fl(s: str) -> float:
    return float(s) if s != "" else math.nan


def test_files_exist_and_no_temp_files(report) -> None:
    out, res = report
    names = {p.name for p in out.iterdir()}
    assert names == FILES  # nothing else, in particular no .*.tmp / .*.png leftovers
    for n in FILES:
        assert (out / n).stat().st_size > 0
    assert (out / "distance.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    json.dumps(res, allow_nan=False)  # JSON types only
    assert set(res["files"]) == FILES


def test_table_quartiles_equal_numpy(report) -> None:
    out, res = report
    table = _read_csv(out / "table.csv")
    assert list(table) == ["es@full", "sb3@ppo", "cma@one", "rand@none"]
    a = table["es@full"]
    assert int(a["n_runs"]) == 6 and int(a["n_complete"]) == 6
    q25, med, q75 = np.percentile(A_FINAL, [25, 50, 75])
    assert _fl(a["distance_median_m"]) == pytest.approx(med)
    assert _fl(a["distance_q25_m"]) == pytest.approx(q25)
    assert _fl(a["distance_q75_m"]) == pytest.approx(q75)
    q25, med, q75 = np.percentile(A_SPEED, [25, 50, 75])
    assert _fl(a["speed_median_mps"]) == pytest.approx(med)
    assert _fl(a["speed_q25_mps"]) == pytest.approx(q25)
    assert _fl(a["speed_q75_mps"]) == pytest.approx(q75)
    assert _fl(a["success_median"]) == pytest.approx(0.95)
    assert _fl(a["wall_time_median_s"]) == pytest.approx(
        np.median([500 + 10 * k for k in range(6)])
    )

    b = table["sb3@ppo"]
    assert int(b["n_runs"]) == 6 and int(b["n_complete"]) == 5
    b_final = [*B_FINAL, B_RUNNING]
    q25, med, q75 = np.percentile(b_final, [25, 50, 75])
    assert _fl(b["distance_median_m"]) == pytest.approx(med)
    assert _fl(b["distance_q25_m"]) == pytest.approx(q25)
    assert _fl(b["distance_q75_m"]) == pytest.approx(q75)
    assert _fl(b["success_median"]) == pytest.approx(np.median([0.6] * 5 + [0.3]))
    assert _fl(b["wall_time_median_s"]) == pytest.approx(np.median([50 + k for k in range(5)]))

    d = table["rand@none"]
    assert d["distance_median_m"] == "" and d["speed_q75_mps"] == ""
    row_d = next(r for r in res["rows"] if r["entry"] == "rand@none")
    assert row_d["distance_median_m"] is None and row_d["n_with_holdout"] == 0
    assert row_d["targets_reached_frac"] == 0.0


def test_ecdf_by_hand(report) -> None:
    out, res = report
    runs = stats.group_by_entry(_runs())
    tg = stats.DEFAULT_TARGETS
    assert len(tg) == 10
    # A: 1/10 at 100, 6/10 at 200, 8/10 at 300 for every seed
    assert res["ecdf"]["es@full"] == {
        "episodes": [100.0, 200.0, 300.0],
        "fraction": [0.1, 0.6, 0.8],
    }
    assert stats.ecdf_at(runs["es@full"], tg, 99) == 0.0
    assert stats.ecdf_at(runs["es@full"], tg, 250) == pytest.approx(0.6)
    # B: 5 of 6 runs reach 1 of 10 targets at 300 -> 5/60
    assert res["ecdf"]["sb3@ppo"]["fraction"][-1] == pytest.approx(5 / 60)
    table = _read_csv(out / "table.csv")
    assert _fl(table["es@full"]["targets_reached_frac"]) == pytest.approx(0.8)
    assert _fl(table["sb3@ppo"]["targets_reached_frac"]) == pytest.approx(5 / 60)
    # C: success 1.0, 2.5 m -> (0.9|0.5, 1..2 m) = 4 of 10
    assert _fl(table["cma@one"]["targets_reached_frac"]) == pytest.approx(0.4)
    assert res["ecdf"]["rand@none"] == {"episodes": [], "fraction": []}
    # custom targets
    assert stats.reach_episodes(runs["es@full"][0], [(0.9, 4.0), (0.99, 0.0)]) == [300.0, math.inf]


def test_step_function_on_different_grids() -> None:
    runs = stats.group_by_entry(_runs())
    b0 = runs["sb3@ppo"][0]
    assert math.isnan(stats.step_value(b0, 149, "distance_mean_m"))
    assert stats.step_value(b0, 150, "distance_mean_m") == 0.5
    assert stats.step_value(b0, 299, "distance_mean_m") == 0.5
    assert stats.step_value(b0, 1000, "distance_mean_m") == B_FINAL[0]
    xs, med, lo, hi, n = stats.curve_quantiles(runs["es@full"] + runs["sb3@ppo"], "distance_mean_m")
    assert xs.tolist() == [100, 150, 200, 300]
    assert n.tolist() == [6, 12, 12, 12]
    at150 = [1.5 + 0.01 * k for k in range(6)] + [0.5] * 5 + [B_RUNNING]
    assert med[1] == pytest.approx(np.median(at150))
    assert lo[1] == pytest.approx(np.percentile(at150, 25))
    assert hi[1] == pytest.approx(np.percentile(at150, 75))


def test_pairwise_equals_scipy_and_is_significant(report) -> None:
    out, res = report
    pairs = {(p["entry_a"], p["entry_b"]): p for p in res["pairwise"]}
    assert len(pairs) == 6  # 4 entries
    ab = pairs[("es@full", "sb3@ppo")]
    b_final = [*B_FINAL, B_RUNNING]
    ref = mannwhitneyu(A_FINAL, b_final, alternative="two-sided")
    assert ab["tested"] and ab["n1"] == 6 and ab["n2"] == 6
    assert ab["U"] == pytest.approx(float(ref.statistic))
    assert ab["p"] == pytest.approx(float(ref.pvalue))
    assert ab["U"] == 36.0 and ab["prob_a_beats_b"] == 1.0
    assert ab["min_p"] == pytest.approx(2 / 924)
    assert ab["significant"]
    assert ab["p_holm"] == pytest.approx(ab["p"])  # the only tested pair
    assert ab["diff_median_m"] == pytest.approx(np.median(A_FINAL) - np.median(b_final))
    assert 0 < ab["ci_low_m"] <= ab["diff_median_m"] <= ab["ci_high_m"]
    # entries with < 2 runs with a held-out evaluation are not tested
    for key, p in pairs.items():
        if key != ("es@full", "sb3@ppo"):
            assert not p["tested"] and p["p"] is None and "fewer than 2" in p["reason"]
    # bootstrap is reproducible
    again = stats.bootstrap_median_diff_ci(A_FINAL, b_final)
    assert again == (ab["ci_low_m"], ab["ci_high_m"])


def test_report_md_flags(report) -> None:
    out, _ = report
    md = (out / "report.md").read_text(encoding="utf-8")
    assert md.startswith("# Test comparison")
    assert "nao-walk compare x" in md and "Budget: 300" in md
    assert "2 of 15 runs still in progress" in md
    assert "1 of 6 runs still in progress" in md  # sb3@ppo
    assert "1 of 2 runs still in progress" in md  # rand@none
    assert "no test possible" in md
    assert "`es@full`: 6 seeds (0, 1, 2, 3, 4, 5)" in md
    assert "## Pairwise comparisons" in md
    assert "1 comparison tested" in md and "Holm" in md
    assert "2/924" in md
    for img in ("distance.png", "success.png", "ecdf.png"):
        assert f"]({img})" in md
    # the row of an entry without a held-out evaluation renders as "-"
    row = next(line for line in md.splitlines() if line.startswith("| `rand@none`"))
    assert "| - |" in row
    a_row = next(line for line in md.splitlines() if line.startswith("| `es@full`"))
    assert f"{np.median(A_FINAL):.2f} [" in a_row


def test_holm_known_decisions() -> None:
    adj, rej = stats.holm([0.01, 0.04, 0.03, 0.005])
    assert adj == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert rej == [True, False, False, True]
    assert stats.holm([]) == ([], [])
    adj, rej = stats.holm([0.2, 0.01], alpha=0.05)
    assert adj == pytest.approx([0.2, 0.02]) and rej == [False, True]


def test_min_attainable_p() -> None:
    assert stats.min_two_sided_p(5, 5) == pytest.approx(2 / 252)
    assert stats.min_two_sided_p(3, 3) == pytest.approx(0.1)
    assert stats.min_two_sided_p(1, 1) == 1.0
    # the exact test attains it for fully separated samples
    p = mannwhitneyu([1, 2, 3, 4, 5], [6, 7, 8, 9, 10], method="exact").pvalue
    assert p == pytest.approx(2 / 252)


def test_identical_samples_and_single_entry(tmp_path: Path) -> None:
    runs = [_run("x@a", k, [_h(100, 1.0, 3.0)]) for k in range(3)]
    runs += [_run("y@b", k, [_h(100, 1.0, 3.0)]) for k in range(4)]
    res = cr.write_report(tmp_path / "same", runs)
    (p,) = res["pairwise"]
    assert p["tested"] and p["p"] == 1.0 and p["U"] == 6.0 and not p["significant"]
    assert p["ci_low_m"] == 0.0 and p["ci_high_m"] == 0.0
    md = (tmp_path / "same" / "report.md").read_text(encoding="utf-8")
    assert "2/35" in md and "no difference can be significant" in md

    res = cr.write_report(tmp_path / "one", runs[:3], title="Solo")
    assert res["pairwise"] == [] and len(res["rows"]) == 1
    md = (tmp_path / "one" / "report.md").read_text(encoding="utf-8")
    assert "Pairwise comparisons" not in md and "still in progress" not in md
    for sub in ("same", "one"):
        assert {q.name for q in (tmp_path / sub).iterdir()} == FILES

    # nothing at all yet
    res = cr.write_report(tmp_path / "empty", [_run("z@c", 0, [], complete=False)])
    assert res["rows"][0]["distance_median_m"] is None and res["n_in_progress"] == 1
    json.dumps(res, allow_nan=False)


#: The percentile bootstrap CIs of nao-walk 0.1's own resampling code (replaced by
#: scipy.stats.bootstrap), at the default settings and at 999 resamples, seed 3, 90 %.
BOOTSTRAP_01 = [
    ([5.1, 4.8, 5.5, 6.0, 4.9], [3.0, 3.5, 2.9, 4.1, 3.3], (1.0, 2.7), (1.3, 2.5)),
    ([1.0, 2.0, 3.0], [2.0, 3.0, 4.0], (-3.0, 1.0), (-3.0, 1.0)),
    (
        [0.31, 2.4, 1.7, 0.9, 2.2, 1.1, 3.05],
        [0.2, 0.25, 1.9, 0.4],
        (-0.25, 2.15),
        (-0.175, 2.075),
    ),
    ([7.2, 6.1, 6.5, 7.0, 6.8, 5.9], [1.2, 1.5, 0.9, 2.2, 1.8, 1.1], (4.45, 5.85), (4.5, 5.8)),
]


@pytest.mark.parametrize(("a", "b", "default", "other"), BOOTSTRAP_01)
def test_scipy_bootstrap_gives_the_cis_of_the_hand_written_one(a, b, default, other) -> None:
    """The same draws from the same seed: 0.1's ends, up to the last bit of interpolation."""
    assert stats.bootstrap_median_diff_ci(a, b) == pytest.approx(default, rel=1e-12, abs=1e-12)
    ci = stats.bootstrap_median_diff_ci(a, b, resamples=999, seed=3, level=0.9)
    assert ci == pytest.approx(other, rel=1e-12, abs=1e-12)
