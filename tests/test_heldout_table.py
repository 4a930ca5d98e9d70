"""benchmarks/heldout_table.py: the held-out tally and its exact paired test."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "heldout_table.py"
_spec = importlib.util.spec_from_file_location("heldout_table", _PATH)
heldout_table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(heldout_table)


def _write(path: Path, seed: int, falls: list[bool]) -> str:
    episodes = [{"reset_seed": 100 * seed + k, "fell": f} for k, f in enumerate(falls)]
    path.write_text(json.dumps({"seed": seed, "per_episode": episodes}))
    return str(path)


def test_sign_test_is_the_exact_binomial() -> None:
    assert heldout_table.sign_test(0, 0) == 1.0
    assert heldout_table.sign_test(5, 5) == 1.0
    assert heldout_table.sign_test(6, 0) == pytest.approx(2 / 64)
    # 12 against 5: 2 * P(X <= 5), X ~ Bin(17, 1/2)
    tail = sum(math.comb(17, k) for k in range(6)) / 2**17
    assert heldout_table.sign_test(12, 5) == pytest.approx(2 * tail)
    assert heldout_table.sign_test(5, 12) == heldout_table.sign_test(12, 5)


def test_table_pairs_episodes_by_reset_seed(tmp_path) -> None:
    a = [_write(tmp_path / f"a{s}.json", s, [False, False, True, True]) for s in (3, 4)]
    b = [_write(tmp_path / f"b{s}.json", s, [False, True, False, True]) for s in (4, 3)]
    out = heldout_table.table({"a": a, "b": b}, against="a")
    lines = out.splitlines()
    assert lines[0].startswith("| | seed 3 | seed 4 | in all | paired against a |")
    assert lines[2] == "| a | 2/4 | 2/4 | 4/8 (50 %) | |"
    # b crosses episode 2 where a falls, and falls on episode 1 where a crosses: per seed
    assert lines[3] == "| b | 2/4 | 2/4 | 4/8 (50 %) | +2 / -2, p = 1.00 |"


def test_table_refuses_mismatched_files(tmp_path) -> None:
    a = [_write(tmp_path / "a3.json", 3, [False])]
    b = [_write(tmp_path / "b4.json", 4, [False])]
    with pytest.raises(SystemExit, match="seeds"):
        heldout_table.table({"a": a, "b": b}, against=None)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit, match="not a readable"):
        heldout_table.table({"a": [str(bad)]}, against=None)


def _write_speeds(path: Path, seed: int, speeds: list[float], fell: list[bool]) -> str:
    episodes = [
        {
            "reset_seed": 100 * seed + k,
            "fell": f,
            "mean_forward_speed_mps": v,
            "forward_distance_m": 10.0 * v,
        }
        for k, (v, f) in enumerate(zip(speeds, fell, strict=True))
    ]
    path.write_text(json.dumps({"seed": seed, "per_episode": episodes}))
    return str(path)


def test_speed_table_pairs_resets(tmp_path) -> None:
    ref = [_write_speeds(tmp_path / "r1.json", 1, [0.30, 0.31, 0.32], [False] * 3)]
    new = [_write_speeds(tmp_path / "n1.json", 1, [0.30, 0.10, 0.32], [False, False, True])]
    lines = heldout_table.speed_table({"ref": ref, "new": new}, against="ref").splitlines()
    assert lines[0].startswith(
        "| | resets | crossed | speed, mean +- sd (median), m/s | below 0.25"
    )
    assert lines[2] == "| ref | 3 | 3 | 0.310 +- 0.010 (0.310) | 0 | | |"
    # mean (0.30 + 0.10 + 0.32) / 3, sd about 0.121; one reset 0.21 m/s slower; two the same trial
    mean = (0.30 + 0.10 + 0.32) / 3
    sd = math.sqrt(sum((v - mean) ** 2 for v in (0.30, 0.10, 0.32)) / 2)
    assert (
        lines[3]
        == f"| new | 3 | 2 | {mean:.3f} +- {sd:.3f} (0.300) | 1 | {-0.21 / 3:+.4f} | 2 of 3 |"
    )


def test_speed_table_refuses_records_without_speeds(tmp_path) -> None:
    a = [_write(tmp_path / "a3.json", 3, [False])]
    with pytest.raises(SystemExit, match="speed"):
        heldout_table.speed_table({"a": a}, against=None)
