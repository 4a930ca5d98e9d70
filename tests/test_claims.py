"""Claims on enough episodes: named evaluation sets, intervals and the card's statuses."""

from __future__ import annotations

import json
import math

import pytest

import nao_walk_env
from nao_walk_runs.cli import main
from nao_walk_runs.conditions import (
    CONDITIONS,
    MET,
    MISSED,
    NOT_SHOWN,
    TARGETS,
    Z95,
    Target,
    episodes_to_meet,
    mean_interval,
    row_status,
    wilson_interval,
)
from nao_walk_runs.evaluation import named_seeds, set_seeds
from nao_walk_runs.task import (
    CLAIM_SETS,
    EVAL_SETS,
    NAMED_SEED_BASE,
    holdout_seed,
    named_seed,
    train_seed,
)


def test_named_sets_are_apart_from_each_other_training_and_every_holdout_seed():
    n = 3000
    sets = {name: named_seeds(name, n) for name in EVAL_SETS}
    assert set(CLAIM_SETS) | {"validation"} == set(EVAL_SETS) and len(CLAIM_SETS) == 3
    every = [s for ss in sets.values() for s in ss]
    assert all(s % 2 == 1 and NAMED_SEED_BASE <= s < 2**32 for s in every)
    # no two sets share a seed (nor do two episodes of one set, here)
    assert len(set(every)) == len(every)
    named = set(every)
    # held-out seeds of many evaluation seeds (0: what searches score on; 123: the
    # card's old default) and training seeds of many runs: none is named
    held = {holdout_seed(s, j) for s in range(300) for j in range(40)}
    assert max(held) < NAMED_SEED_BASE and not held & named
    train = {train_seed(r, t, k) for r in range(300) for t in range(40) for k in range(2)}
    assert all(s % 2 == 0 for s in train) and not train & named
    # each set's seeds are its own, from its name only
    assert named_seeds("claim2", 5) == [named_seed("claim2", j) for j in range(5)]
    assert set_seeds("claim1", 4) == sets["claim1"][:4]
    assert set_seeds(7, 3) == [holdout_seed(7, j) for j in range(3)]


def test_an_unknown_set_name_is_refused():
    with pytest.raises(ValueError, match="unknown evaluation set 'claim4'; known: validation"):
        named_seed("claim4", 0)


def test_wilson_interval_matches_its_formula():
    lo, hi = wilson_interval(60, 60)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(60 / (60 + Z95**2))
    lo, hi = wilson_interval(30, 60)
    half = Z95 * math.sqrt(0.25 / 60 + Z95**2 / (4 * 60**2)) / (1 + Z95**2 / 60)
    assert (lo, hi) == pytest.approx((0.5 - half, 0.5 + half))
    assert mean_interval([1.0]) is None
    lo, hi = mean_interval([1.0, 2.0, 3.0, 4.0])
    assert (lo + hi) / 2 == pytest.approx(2.5)
    assert hi - lo == pytest.approx(2 * Z95 * math.sqrt(5 / 3) / 2)


def _row(k: int, n: int, speeds=(0.5, 0.5), drifts=(0.1, 0.1)) -> dict:
    return {
        "no_fall": k,
        "episodes": n,
        "no_fall_ci95": list(wilson_interval(k, n)),
        "speed_ci95": mean_interval(speeds),
        "abs_drift_ci95": mean_interval(drifts),
    }


@pytest.mark.parametrize(
    "k, n, target, status",
    [
        (59, 60, (59, 60), NOT_SHOWN),  # the interval reaches below the target
        (60, 60, (59, 60), NOT_SHOWN),  # 60 episodes cannot show 59/60
        (60, 60, (54, 60), MET),
        (59, 60, (54, 60), MET),
        (58, 60, (54, 60), NOT_SHOWN),
        (40, 60, (54, 60), MISSED),  # upper bound 0.77 < 0.90
        (20, 20, (54, 60), NOT_SHOWN),  # 20 episodes are not enough for 90 %
    ],
)
def test_no_fall_status_on_the_interval(k, n, target, status):
    assert row_status(_row(k, n), Target(no_fall=target)) == {"no_fall": status, "row": status}


def test_speed_and_drift_status_and_the_rows_status():
    speeds = [0.42, 0.44] * 30  # mean 0.43, sd 0.01: the interval clears 0.40
    t = Target(no_fall=(54, 60), min_speed_mps=0.40)
    assert row_status(_row(60, 60, speeds), t) == {"no_fall": MET, "speed": MET, "row": MET}
    # the same mean with a wide spread: the interval reaches below 0.40
    wide = [0.23, 0.63] * 30
    assert row_status(_row(60, 60, wide), t)["speed"] == NOT_SHOWN
    # one part missed misses the row, whatever the others
    slow = [0.30, 0.32] * 30
    assert row_status(_row(60, 60, slow), t) == {"no_fall": MET, "speed": MISSED, "row": MISSED}
    d = Target(max_drift_m=1.0)
    assert row_status(_row(60, 60, drifts=[0.8, 0.9] * 30), d)["row"] == MET
    assert row_status(_row(60, 60, drifts=[1.2, 1.4] * 30), d)["row"] == MISSED
    assert row_status(_row(60, 60, drifts=[0.2, 1.9] * 30), d)["row"] == NOT_SHOWN
    # a single episode shows no speed
    assert row_status(_row(1, 1, [0.9]), Target(min_speed_mps=0.1))["row"] == NOT_SHOWN


def test_episodes_to_meet_is_the_fewest_that_can_clear_the_target():
    for k, n in [(54, 60), (57, 60), (59, 60), (19, 20)]:
        m = episodes_to_meet(k, n)
        assert wilson_interval(m, m)[0] >= k / n > wilson_interval(m - 1, m - 1)[0]
    assert episodes_to_meet(54, 60) == 35
    with pytest.raises(ValueError, match="rate of 1"):
        episodes_to_meet(60, 60)


def test_targets_name_shipped_gaits_and_known_conditions():
    assert set(TARGETS) <= set(nao_walk_env.GAITS)
    assert all(c in CONDITIONS for t in TARGETS.values() for c in t)
    assert TARGETS["default"]["long"].describe() == ">= 57/60, drift < 1.0 m"


def test_card_walks_the_three_claim_sets_and_names_them(tmp_path, capsys):
    out_json, out_md = tmp_path / "card.json", tmp_path / "card.md"
    argv = ["card", "default", "--sets", "claim", "--episodes", "2", "--conditions", "flat"]
    argv += ["--backend", "serial", "--json", str(out_json), "--md", str(out_md)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    data = json.loads(out_json.read_text())
    assert data["sets"] == ["claim1", "claim2", "claim3"]
    row = data["gaits"]["default"]["card"]["flat"]
    assert list(row["sets"]) == ["claim1", "claim2", "claim3"] and row["episodes"] == 6
    assert [e["reset_seed"] for e in row["per_episode"]] == [
        s for name in CLAIM_SETS for s in named_seeds(name, 2)
    ]
    assert sum(s["no_fall"] for s in row["sets"].values()) == row["no_fall"]
    assert row["no_fall_ci95"] == list(wilson_interval(row["no_fall"], 6))
    # default's flat target: 6 episodes cannot show 59/60
    assert row["target"] == ">= 59/60, >= 0.40 m/s" and row["status"]["row"] != MET
    md = out_md.read_text()
    for text in (printed, md):
        assert "claim1, claim2, claim3; 3 x 2 episodes" in text
        assert f"| {row['no_fall']}/6 |" in text and ">= 59/60, >= 0.40 m/s" in text
        lo, hi = row["speed_ci95"]
        assert f"[{lo:.3f}, {hi:.3f}]" in text


def test_card_on_the_validation_set_or_one_seed(tmp_path, capsys):
    out = tmp_path / "card.json"
    argv = ["card", "default", "--conditions", "flat", "--episodes", "1", "--backend", "serial"]
    assert main([*argv, "--sets", "validation", "--json", str(out)]) == 0
    row = json.loads(out.read_text())["gaits"]["default"]["card"]["flat"]
    assert [e["reset_seed"] for e in row["per_episode"]] == named_seeds("validation", 1)
    assert main([*argv, "--seed", "5", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["sets"] == [5] and data["seed"] == 5
    assert list(data["gaits"]["default"]["card"]["flat"]["sets"]) == ["seed 5"]
    assert "(held-out seeds): seed 5; 1 x 1 episodes" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, msg",
    [
        (["--sets", "claim", "--seed", "3"], "give --sets or --seed, not both"),
        (["--sets", "train"], "--sets 'train': claim or validation"),
    ],
)
def test_card_bad_sets_exit_2_before_any_episode(tmp_path, capsys, extra, msg):
    out = tmp_path / "card.json"
    assert main(["card", "default", *extra, "--json", str(out)]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()
