"""The README's result table recomputes from the committed data (issue 28, item 4).

Every row of the table in the README's "Results" section is rebuilt from per-episode
and per-run records under ``docs/results/`` by ``experiments/readme_results.py``; a
figure the data do not carry, or data changed without the README, fails here.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "experiments"))

import readme_results  # noqa: E402

README = (REPO / "README.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("row", readme_results.ROWS, ids=lambda f: f.__name__)
def test_each_result_row_recomputes_from_the_committed_data(row):
    block = readme_results.block(README).splitlines()
    for line in row():
        assert line in block, f"the README's result table lacks the recomputed row:\n{line}"


def test_the_results_table_is_exactly_the_recomputed_one():
    assert readme_results.block(README) == "\n".join(readme_results.table())


def test_every_row_names_the_judging_engine_and_its_seeds():
    for line in readme_results.table()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert len(cells) == 5, line
        assert cells[3], f"no seed count: {line}"
        assert cells[2] == "-" or cells[2].split(":")[0] in ("MuJoCo", "PyBullet") or any(
            c.isdigit() for c in cells[2]
        ), line


@pytest.mark.parametrize("gait", ["default", "fast", "rough"])
def test_the_per_episode_cards_are_the_shipped_totals(gait):
    """The claim-set cards walked again per episode give ``gaits.json``'s totals, bit for bit."""
    shipped = json.loads((REPO / "docs/results/gaits-v1/gaits.json").read_text())
    totals = shipped[gait]["claims"]["pybullet"]
    card = readme_results.load(f"claim-cards/pybullet-{gait}.json.gz")["gaits"][gait]["card"]
    for cond, row in card.items():
        if cond == "env_kwargs":
            continue
        assert row["no_fall"] == totals[cond]["no_fall"]
        assert row["speed_mean_mps"] == totals[cond]["speed_mean_mps"]
        assert len(row["per_episode"]) == row["episodes"] == 60
