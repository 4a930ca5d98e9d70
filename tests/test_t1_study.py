"""experiments/t1_study.py's arithmetic: the choice on the validation set, the goal's verdict."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from nao_walk_runs.evaluation import set_seeds
from nao_walk_runs.selection import SelectionError

_spec = importlib.util.spec_from_file_location(
    "t1_study", Path(__file__).resolve().parents[1] / "experiments" / "t1_study.py"
)
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)


def _episodes(label, n, falls, speed):
    return [
        {"reset_seed": s, "reward": 1.0, "forward_distance_m": 10 * speed,
         "mean_forward_speed_mps": speed, "sideways_drift_m": 0.1, "fell": i < falls}
        for i, s in enumerate(set_seeds(label, n))
    ]  # fmt: skip


def _row(opt, label, falls, speed):
    eps = _episodes(label, 20, falls, speed)
    return {"optimizer": opt, "seed": 0, "validation": {
        "success_rate": 1 - falls / 20, "speed_mean_mps": speed, "per_episode": eps}}  # fmt: skip


def test_the_gait_is_chosen_on_validation_no_fall_first_then_speed():
    rows = [_row("cma", "validation", 1, 0.9), _row("ngopt", "validation", 0, 0.4),
            _row("paper-es", "validation", 0, 0.5)]  # fmt: skip
    assert study.chosen(rows)["optimizer"] == "paper-es"


def test_a_choice_on_claim_episodes_is_refused():
    rows = [_row("cma", "claim1", 0, 0.9)]
    with pytest.raises(SelectionError, match="claim1"):
        study.chosen(rows)


def test_the_verdict_needs_59_of_60_and_the_speed():
    def claims(falls, speed):
        per = _episodes("claim1", 60, falls, speed)
        return [{"condition": "flat", "engine": "mujoco", "set": "claim1", "per_episode": per}]

    assert ": met, 60/60" in study.verdict(claims(0, 0.5))
    assert "not met, 58/60" in study.verdict(claims(2, 0.9))
    assert "not met, 60/60 at 0.490" in study.verdict(claims(0, 0.49))
    assert study.T1_PUSH == pytest.approx(3.43, abs=0.01)


def _scale(scale, falls, speed, label="validation"):
    n = study.STRIDE60_EPISODES
    return {"stride_scale": scale, "validation": {
        "success_rate": 1 - falls / n, "speed_mean_mps": speed,
        "per_episode": _episodes(label, n, falls, speed)}}  # fmt: skip


def test_the_second_stride_attempt_takes_the_smallest_scale_past_the_margin_without_a_fall():
    rows = [_scale(1.0, 0, 0.49), _scale(1.05, 0, 0.509), _scale(1.075, 0, 0.519),
            _scale(1.1, 0, 0.529), _scale(1.125, 1, 0.537)]  # fmt: skip
    assert study.chosen_stride60(rows)["stride_scale"] == 1.075
    # none past the margin: the fastest without a fall
    assert study.chosen_stride60(rows[:2])["stride_scale"] == 1.05
    # a fall rules a scale out whatever its speed
    assert study.chosen_stride60([_scale(1.0, 0, 0.40), _scale(1.2, 1, 0.6)])["stride_scale"] == 1.0
    with pytest.raises(SelectionError, match="claim2"):
        study.chosen_stride60([_scale(1.0, 0, 0.52, "claim2")])


def test_the_second_attempt_claims_on_claim_episodes_no_gait_had_walked():
    first = {s for c in study.CLAIM_SETS for s in set_seeds(c, study.EPISODES)}
    fresh = {study.named_seed(c, j) for c in study.CLAIM_SETS for j in study.FRESH}
    assert len(fresh) == 60 and not first & fresh
    assert study.GAITS["stride60"][2] == study.FRESH


def test_the_steady_gait_is_chosen_on_30_s_validation_trials_then_speed():
    def row(long_falls, speed, label="validation"):
        longs = {"success_rate": 1 - long_falls / 20,
                 "per_episode": _episodes(label, 20, long_falls, 0.3)}  # fmt: skip
        return {"long": longs, "validation": {"speed_mean_mps": speed,
                "per_episode": _episodes("validation", 20, 0, speed)}}  # fmt: skip

    rows = [row(20, 0.38), row(0, 0.27), row(8, 0.32), row(0, 0.25)]
    assert study.chosen_long(rows) is rows[1]
    with pytest.raises(SelectionError, match="claim3"):
        study.chosen_long([row(0, 0.3, "claim3")])
    assert study.GAITS["steady-long"][2] == study.FRESH


def _load_v2():
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
    spec = importlib.util.spec_from_file_location(
        "t1_study_v2", Path(__file__).resolve().parents[1] / "experiments" / "t1_study_v2.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_v2_study_chooses_on_validation_and_claims_on_episodes_no_t1_claim_walked():
    v2 = _load_v2()
    rows = [_row("transfer", "validation", 0, 0.5), _row("cma-robust", "validation", 1, 0.7),
            _row("cma-robust", "validation", 0, 0.68)]  # fmt: skip
    assert v2._pick(rows, "a gait")["validation"]["speed_mean_mps"] == 0.68
    bad = [_row("transfer", "claim1", 0, 0.5)]
    with pytest.raises(SelectionError):
        v2._pick(bad, "a gait")
    earlier = set(range(study.EPISODES)) | set(study.FRESH)
    assert not earlier & set(v2.CLAIM_EPISODES) and len(v2.CLAIM_EPISODES) == study.EPISODES
    # the robust stage makes a fall dearer than the first search did
    assert v2.ROBUST["fall_penalty"] > study.ENV_KWARGS["fall_penalty"]
    assert v2.ROBUST["seeds_per_candidate"] > study.K
