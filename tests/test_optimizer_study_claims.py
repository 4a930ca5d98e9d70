"""The optimizer study's headline figures recompute from its committed files.

``docs/results/optimizer-study/``: ``runs.jsonl`` (every run's answer),
``validation.jsonl`` (the keep-start rule's evidence) and ``claim1.jsonl.gz`` (every
answer on the claim set on ODE and MuJoCo, per episode). Recomputed here without the
study script: which answer each run of ``cma (from default)`` keeps on the validation
set, that every claim walk is the right answer on ``claim1``'s seeds, and the README's
claim table (median distance and runs that hold per entry and engine)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from nao_walk_runs.driver import keeps_recommendation
from nao_walk_runs.evaluation import named_seeds
from nao_walk_runs.selection import SelectionError, check_choosable, named_set_of

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results" / "optimizer-study"
KEEP = "cma (from default)"
VARIANT = {
    "no stride update": {"stride_update": False},
    "no touch feedback": {"touch_feedback": False},
    "neither": {"stride_update": False, "touch_feedback": False},
}


def _lines(name: str) -> list[dict]:
    raw = (OUT / name).read_bytes()
    text = gzip.decompress(raw).decode() if name.endswith(".gz") else raw.decode()
    return [json.loads(x) for x in text.splitlines() if x.strip()]


RUNS, VALIDATION, CLAIMS = (
    _lines(n) for n in ("runs.jsonl", "validation.jsonl", "claim1.jsonl.gz")
)


def _kwargs(entry: str) -> dict:
    return next((kw for k, kw in VARIANT.items() if entry.endswith(k)), {})


def _figures(episodes: list[dict]) -> dict:
    fell = np.array([e["fell"] for e in episodes], dtype=bool)
    out = {"episodes": len(episodes), "falls": int(fell.sum())}
    out["distance"] = float(np.mean([e["distance_m"] for e in episodes]))
    out["success"] = float(np.mean(~fell))
    if all("speed_mps" in e for e in episodes):
        out["speed_mean_mps"] = float(np.mean([e["speed_mps"] for e in episodes]))
    return out


def _decisions() -> dict[int, list[float]]:
    """seed -> the answer the keep-start rule keeps on the validation set."""
    (start,) = [v for v in VALIDATION if v["what"] == "start"]
    kept = {r["answer"] == start["x"] for r in RUNS if r["entry"] == KEEP and r["kept_start"]}
    assert kept == {True}  # the runs that kept their start agree on it
    out = {}
    for v in VALIDATION:
        if v["what"] != "recommendation":
            continue
        keeps = keeps_recommendation(_figures(v["episodes"]), _figures(start["episodes"]))
        out[v["seed"]] = v["x"] if keeps else start["x"]
    return out


def test_the_keep_start_evidence_is_the_validation_set_on_mujoco():
    seeds = named_seeds("validation", 20)
    assert len(VALIDATION) == 21  # the start and 20 recommendations
    for v in VALIDATION:
        assert v["entry"] == KEEP and v["set"] == "validation" and v["engine"] == "mujoco"
        assert [e["reset_seed"] for e in v["episodes"]] == seeds
        check_choosable([v["set"]], seeds)  # choosable: no claim set
    recs = {r["seed"]: r["recommendation"] for r in RUNS if r["entry"] == KEEP}
    assert {v["seed"]: v["x"] for v in VALIDATION if v["seed"] is not None} == recs


def test_every_answer_walks_claim1_on_ode_and_mujoco_with_its_variant():
    seeds = named_seeds("claim1", 20)
    assert {named_set_of(s) for s in seeds} == {"claim1"}
    with pytest.raises(SelectionError):
        check_choosable((), seeds)  # no choice may rest on these seeds
    assert len(RUNS) == 260 and len({(r["entry"], r["seed"]) for r in RUNS}) == 260
    keys = {(c["entry"], c["seed"], c["engine"]) for c in CLAIMS}
    assert len(CLAIMS) == len(keys) == 520
    assert keys == {(r["entry"], r["seed"], e) for r in RUNS for e in ("ode", "mujoco")}
    answers = {(r["entry"], r["seed"]): r["answer"] for r in RUNS}
    decided = _decisions()
    for c in CLAIMS:
        assert c["set"] == "claim1" and c["env_id"] == "nao_walk_env:NaoWalk-v1"
        assert c["env_kwargs"] == _kwargs(c["entry"])
        assert [e["reset_seed"] for e in c["episodes"]] == seeds
        want = decided[c["seed"]] if c["entry"] == KEEP else answers[(c["entry"], c["seed"])]
        assert c["x"] == want


def _readme_table() -> dict[str, list[str]]:
    text = (OUT / "README.md").read_text(encoding="utf-8").splitlines()
    head = next(
        i for i, x in enumerate(text) if x.startswith("| entry | runs | ODE success | ODE dist")
    )
    assert "MuJoCo distance (m) | runs that hold on MuJoCo |" in text[head]
    rows = {}
    for line in text[head + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells
    return rows


def test_the_readme_claim_table_recomputes_from_the_claim_walks():
    rows = _readme_table()
    entries = list(dict.fromkeys(r["entry"] for r in RUNS))
    assert list(rows) == entries and len(entries) == 13
    for entry in entries:
        cells = rows[entry]
        assert cells[1] == "20"
        for k, engine in ((3, "ode"), (6, "mujoco")):
            runs = [
                _figures(c["episodes"])
                for c in CLAIMS
                if (c["entry"], c["engine"]) == (entry, engine)
            ]  # noqa: E501
            med = float(np.median([f["distance"] for f in runs]))
            hold = sum(f["success"] >= 0.95 and f["distance"] >= 3.0 for f in runs)
            assert cells[k].split(" [")[0] == f"{med:.2f}", (entry, engine)
            assert cells[k + 1].split(" [")[0] == f"{hold}/20", (entry, engine)


def test_the_study_page_carries_the_readme_claim_table():
    page = (REPO / "docs" / "studies" / "optimizer-comparison.md").read_text(encoding="utf-8")
    for cells in _readme_table().values():
        assert "| " + " | ".join(cells) + " |" in page


def test_the_report_regenerates_from_the_committed_files_alone(tmp_path):
    pytest.importorskip("matplotlib")
    import importlib.util
    import shutil

    spec = importlib.util.spec_from_file_location(
        "optimizer_study", REPO / "experiments" / "optimizer_study.py"
    )
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    for name in ("runs.jsonl", "validation.jsonl", "claim1.jsonl.gz"):
        shutil.copy(OUT / name, tmp_path / name)
    study.main(["report", "--out", str(tmp_path)])
    for name in ("README.md", "table.csv", "pairs.csv", "cuts.csv"):
        assert (tmp_path / name).read_text() == (OUT / name).read_text(), name
    for name in ("distance.png", "holds-claim1.png", "holds-held-out.png"):
        assert (tmp_path / name).stat().st_size < 80_000, name
