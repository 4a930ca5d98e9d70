"""The tooling refuses to choose on a claim set (issue 28, item 1)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from nao_walk_runs.evaluation import holdout_seeds, named_seeds
from nao_walk_runs.selection import (
    SelectionError,
    card_evidence,
    check_choosable,
    choose,
    named_set_of,
)
from nao_walk_runs.task import CLAIM_SETS, EVAL_SETS, train_seed

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))


def test_named_set_of_recognizes_every_set_by_its_seeds():
    for name in EVAL_SETS:
        assert {named_set_of(s) for s in named_seeds(name, 200)} == {name}
    assert {named_set_of(s) for s in holdout_seeds(0, 200) + holdout_seeds(7, 50)} == {None}
    assert {named_set_of(train_seed(3, i, k)) for i in range(50) for k in range(4)} == {None}


def test_choose_on_validation_and_held_out_seeds():
    scores = {"a": 1.0, "b": 3.0, "c": 3.0}
    assert choose(scores, labels=["validation"], reset_seeds=named_seeds("validation", 5)) == "b"
    assert choose(scores, labels=[0, 1], reset_seeds=holdout_seeds(0, 5)) == "b"


@pytest.mark.parametrize("claim", CLAIM_SETS)
def test_choose_refuses_a_claim_set_by_label_or_by_seed(claim):
    with pytest.raises(SelectionError, match=f"claim set.*{claim}"):
        choose({"a": 1.0}, labels=["validation", claim])
    # a claim set's seeds under another label are refused all the same
    with pytest.raises(SelectionError, match=claim):
        choose({"a": 1.0}, labels=["validation"], reset_seeds=named_seeds(claim, 3))
    with pytest.raises(SelectionError):
        check_choosable(reset_seeds=[*holdout_seeds(0, 3), named_seeds(claim, 1)[0]])


def test_choose_with_no_candidate_is_a_clear_error():
    with pytest.raises(ValueError, match="no candidate"):
        choose({}, labels=["validation"])


def _card(sets, seeds):
    row = {"no_fall": 20, "episodes": 20, "speed_mean_mps": 0.5, "abs_drift_ci95": [0.1, 0.2]}
    row["sets"] = {s: {} for s in sets}
    row["per_episode"] = [{"reset_seed": s} for s in seeds]
    return {"flat": row, "env_kwargs": {}}


def test_card_evidence_reads_sets_and_seeds():
    labels, seeds = card_evidence(_card(["validation"], [1, 3]))
    assert labels == ["validation"] and seeds == [1, 3]


def test_gait_search_chooses_on_validation_cards_only():
    import gait_search

    val = named_seeds("validation", 20)
    ok = {"start": _card(["validation"], val), "seed0": _card(["validation"], val)}
    assert gait_search.choose("fast", ok) == "start"
    claim = {"start": _card(["claim1"], named_seeds("claim1", 20))}
    with pytest.raises(SelectionError, match="choosing the fast gait"):
        gait_search.choose("fast", claim)
    disguised = {"start": _card(["validation"], named_seeds("claim2", 20))}
    with pytest.raises(SelectionError):
        gait_search.choose("fast", disguised)


def test_the_run_keeps_its_start_only_on_held_out_seeds(tmp_path, monkeypatch):
    """A run whose final held-out walk came from a claim set refuses to keep its start."""
    from conftest import SHORT

    from nao_walk_runs import driver

    def _prepare(out):
        cfg = driver.prepare_config(
            "cma", {"popsize": 4, "sigma0": 1.0}, 4, 0, SHORT, holdout=2, backend="serial",
            workers=1,
        )  # fmt: skip
        return driver.run_optimization(out, cfg, progress=False)

    assert "kept_start" in _prepare(tmp_path / "ok")["best"]  # held-out seeds: allowed
    monkeypatch.setattr(driver, "holdout_seeds", lambda seed, n: named_seeds("claim1", n))
    with pytest.raises(SelectionError, match="keeping the start.*claim1"):
        _prepare(tmp_path / "claim")
