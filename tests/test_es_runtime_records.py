"""The ES runtime study recomputes from its committed records (docs/results/es-runtime/):
runs.jsonl and judged.jsonl give summary.json and README.md, and the paired counts and
their words are what the rules say."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _load(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


runtime = _load("es_runtime")


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(s) for s in path.read_text(encoding="utf-8").splitlines() if s.strip()]


def _committed() -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, Any], str]:
    if not runtime.RUNS.exists():
        pytest.skip("no committed records")
    return (
        _lines(runtime.RUNS),
        _lines(runtime.JUDGED),
        json.loads(runtime.SUMMARY.read_text(encoding="utf-8")),
        (runtime.OUT / "README.md").read_text(encoding="utf-8"),
    )


def _holds(line: dict[str, Any]) -> bool:
    """The target recomputed by hand: <= 1 fall in 20 and a mean of >= 3 m."""
    return sum(line["fell"]) <= 1 and float(np.mean(line["forward_distance_m"])) >= 3.0


def test_headline_numbers_recompute_from_runs_and_judged_records():
    """Median episodes to target and the runs whose reached / final gait holds on each
    judge, computed here without the module, against summary.json and the README."""
    records, judged, summary, readme = _committed()
    by_key = {(j["entry"], j["seed"], j["gait"], j["engine"]): j for j in judged}
    assert summary["runs"]["complete"] == sum(r["complete"] for r in records)
    assert f"Runs complete: {summary['runs']['complete']} of 30" in readme
    for label, e in summary["entries"].items():
        runs = [r for r in records if r["entry"] == label and r["complete"]]
        at = []
        for r in runs:
            hit = [c for c in r["checks"] if c["success_rate"] >= 0.95 and
                   c["distance_mean_m"] >= 3.0]  # fmt: skip
            if hit:
                at.append(min(c["at_episodes"] for c in hit))
                assert r["reached"]["at_episodes"] == at[-1]
        assert (e["runs"], e["reached"]) == (len(runs), len(at))
        if at:
            assert e["episodes_to_target"][0] == pytest.approx(float(np.median(at)))
            assert f"at a median of {np.median(at):.0f} episodes" in readme
        for gait in ("reached", "final"):
            for engine in ("mujoco", "ode"):
                got = [by_key[(label, r["seed"], gait, engine)] for r in runs if r[gait]]
                want = [sum(map(_holds, got)), len(got)]
                assert e[f"{gait}_{engine}"] == want, (label, gait, engine)
        reached = f"{e['reached']} of {e['runs']} runs reached the target"
        assert f"- **{label}**: {reached}" in readme


def test_report_is_regenerated_from_the_committed_records_alone():
    records, judged, summary, readme = _committed()
    again = runtime.build_summary(records, judged)
    assert json.loads(json.dumps(again)) == summary
    assert runtime.render(summary) == readme


def test_every_gait_of_every_complete_run_was_judged_on_claim1_on_both_engines():
    from nao_walk_runs.evaluation import named_seeds

    records, judged, _, _ = _committed()
    seeds = named_seeds("claim1", 20)
    by_key = {(j["entry"], j["seed"], j["gait"], j["engine"]): j for j in judged}
    for r in (r for r in records if r["complete"]):
        for gait in ("reached", "final"):
            if r[gait] is None:
                continue
            for engine in ("mujoco", "ode"):
                j = by_key[(r["entry"], r["seed"], gait, engine)]
                assert j["digest"] == runtime.digest(r[gait]["x"]) and j["set"] == "claim1"
                assert j["reset_seed"] == seeds and j["at_episodes"] == r[gait]["at_episodes"]


def test_records_state_their_scale_and_stay_small():
    records, _, summary, readme = _committed()
    for r in records:
        assert (r["budget"], r["holdout_every"], r["holdout_episodes"]) == (1500, 100, 20)
        assert r["search_engine"] == "mujoco" and len(r["checks"]) >= 1
        assert r["final"] is None or len(r["final"]["x"]) == 17
    assert summary["scale"]["grid_episodes"] == 100 and summary["scale"]["judges"] == [
        "mujoco",
        "ode",
    ]
    assert "10 seeds per entry x 1,500 training episodes" in readme
    assert "resolved to 100 episodes" in readme and "withdrawn" in readme
    for name in ("runs.jsonl", "judged.jsonl", "summary.json"):
        assert (runtime.OUT / name).stat().st_size < 200_000, name


def _row(seed: int, reach: float, final_heldout: bool, mujoco: bool | None, ode: bool | None):
    def summ(ok: bool | None) -> dict[str, float] | None:
        return None if ok is None else {"success_rate": 1.0 if ok else 0.5, "distance_mean_m": 4}

    judged = {(g, e): None for g in ("reached", "final") for e in runtime.JUDGES}
    judged[("final", "mujoco")], judged[("final", "ode")] = summ(mujoco), summ(ode)
    return {"seed": seed, "reach": reach, "final_check": summ(final_heldout), "judged": judged}


def test_pair_counts_take_the_common_seeds_and_drop_ties_and_unjudged():
    es = [_row(0, 300.0, True, True, False), _row(1, math.inf, False, False, None),
          _row(2, 500.0, True, True, True), _row(3, 200.0, True, True, True)]  # fmt: skip
    other = [_row(0, 200.0, True, False, True), _row(1, 900.0, True, True, True),
             _row(2, 500.0, False, True, True)]  # fmt: skip
    got = runtime.pair_counts(es, other)
    assert got["seeds"] == 3  # seed 3 only in the base
    assert got["first"] == [2, 0]  # seed 0 earlier, seed 1 reached at all; seed 2 a tie
    assert got["final_heldout"] == [1, 1] and got["final_mujoco"] == [1, 1]
    assert got["final_ode"] == [1, 0]  # seed 1 unjudged for the ES: dropped


def test_only_a_holm_p_under_005_differs_and_the_words_give_the_counts():
    study = {
        "paper-es": [_row(s, 1000.0, False, False, False) for s in range(10)],
        "paper-es, (20,40) comma": [_row(s, 100.0, True, True, s < 5) for s in range(10)],
    }
    tests = {t["measure"]: t for t in runtime.pair_tests(study)}
    assert tests["first"]["p"] == pytest.approx(2 / 2**10)
    assert tests["first"]["p_holm"] == pytest.approx(4 * 2 / 2**10)  # 4 tests, the smallest
    assert tests["first"]["differs"] and "**differs** (10 / 0" in runtime.verdict(tests["first"])
    assert not tests["final_ode"]["differs"]  # 5 / 0: p = 0.0625 before Holm
    assert runtime.verdict(tests["final_ode"]).startswith("not resolved (5 / 0, Holm p = ")
    text = "\n".join(runtime.findings_md({"entries": {}, "pairs": list(tests.values())}))
    assert "keeps up" not in text and "ties" not in text


def test_first_reach_and_the_target_need_both_the_rate_and_the_distance():
    checks = [
        {"at_episodes": 300, "success_rate": 1.0, "distance_mean_m": 3.5},
        {"at_episodes": 200, "success_rate": 0.9, "distance_mean_m": 3.5},
        {"at_episodes": 100, "success_rate": 1.0, "distance_mean_m": 2.99},
    ]
    assert runtime.first_reach(checks)["at_episodes"] == 300
    assert runtime.frac(19, 20).startswith("19/20 [0.7") and runtime.frac(0, 0) == "-"
    line = {"fell": [True] + [False] * 19, "forward_distance_m": [3.0] * 20}
    assert runtime.reaches(runtime.summary_of(line))
    assert not runtime.reaches(runtime.summary_of({**line, "fell": [True, True] + [False] * 18}))


def test_the_study_page_quotes_the_report():
    """The hand-written lines of docs/studies/es-runtime.md against summary.json."""
    _, _, summary, _ = _committed()
    page = (runtime.OUT.parents[1] / "studies" / "es-runtime.md").read_text(encoding="utf-8")
    page = " ".join(page.split())
    es, cma = summary["entries"]["paper-es"], summary["entries"]["cma (same random starts)"]
    assert f"All {es['reached']} ES runs" in page and es["reached"] == es["runs"]
    assert f"at a median of {es['episodes_to_target'][0]:.0f} episodes" in page
    assert f"check (median {cma['episodes_to_target'][0]:.0f})" in page
    pairs = {(t["entry"], t["measure"]): t for t in summary["pairs"]}
    first = pairs[("cma (same random starts)", "first")]
    assert f"not resolved ({first['entry_ahead']} / {first['base_ahead']} seeds)" in page
    comma = [pairs[("paper-es, (20,40) comma", m)] for m in ("final_mujoco", "final_ode")]
    assert "on MuJoCo `claim1` {} / {}, on ODE {} / {}".format(
        comma[0]["entry_ahead"], comma[0]["base_ahead"], comma[1]["entry_ahead"],
        comma[1]["base_ahead"]
    ) in page  # fmt: skip
    assert not any(t["differs"] for t in summary["pairs"]) or "differs" in page
