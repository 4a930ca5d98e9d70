"""experiments/kinematic_ceiling.py: the measured gaits against the ceiling of their geometry.

The page's first table (``docs/studies/kinematic-ceiling.md``) and the summary
of ``docs/results/kinematic-ceiling/ceilings.json.gz`` recompute from the
committed results (the measured speeds are re-read from them) and the stored
ceilings; a sample of the stored ceilings recomputes from the kinematics.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs/studies/kinematic-ceiling.md"


def _load():
    path = REPO / "experiments/kinematic_ceiling.py"
    spec = importlib.util.spec_from_file_location("kinematic_ceiling", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


kc = _load()
STORED = kc.read_stored()


def _close(a: Any, b: Any) -> bool:
    """Equal, floats to 1e-12 relative, recursively."""
    if isinstance(a, float) or isinstance(b, float):
        return a == pytest.approx(b, rel=1e-12, abs=1e-15)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_close, a, b))
    return a == b


@pytest.fixture(scope="module")
def rows() -> list[dict[str, Any]]:
    """Every committed gait, measured speeds read afresh, ceilings from the stored file."""
    return kc.with_ceilings(kc.collect_gaits(), kc.stored_ceilings())


@pytest.fixture(scope="module")
def summary(rows) -> list[dict[str, Any]]:
    return kc.with_total(kc.summary_rows(rows, STORED["grid_top_mps"]))


def test_every_study_and_engine_is_read(rows):
    got = {(r["study"], r["engine"]) for r in rows}
    assert {s for s, _ in got} == set(kc.STUDIES)
    n = {k: sum((r["study"], r["engine"]) == k for r in rows) for k in got}
    assert n[("optimizer-study", "mujoco")] == n[("optimizer-study", "ode")] == 240
    assert n[("agreement", "ode")] == 312 and n[("gaits-v1", "pybullet")] == 20
    assert n[("three-engines", "pybullet")] == 40 and n[("shipped", "ode")] == 4


def test_summary_recomputes_from_the_committed_results(rows, summary):
    assert _close(kc._jsonable(summary), STORED["summary"])
    # the counts by hand, over every study and engine
    up = [r for r in rows if r["success_rate"] >= 0.95]
    over = [
        r for r in up if math.isfinite(r["ceiling_mps"]) and r["measured_mps"] > r["ceiling_mps"]
    ]
    total = summary[-1]
    assert total["study"] == "all"
    assert (total["gaits"], total["standing"], total["over_ceiling"]) == (
        len(rows),
        len(up),
        len(over),
    )
    assert total["largest_excess_mps"] == max(r["measured_mps"] - r["ceiling_mps"] for r in over)


def test_the_pages_tables_are_the_scripts(rows, summary):
    page = PAGE.read_text(encoding="utf-8")
    lines = kc.summary_table(summary, STORED["grid_top_mps"]) + kc.shipped_table(rows)
    missing = [line for line in lines if line not in page.splitlines()]
    assert not missing, "lines of the script's tables not on the page:\n" + "\n".join(missing)


def test_stored_ceilings_recompute_from_the_kinematics(rows):
    shipped = {tuple(r[k] for k in kc.GEOMETRY) for r in rows if r["study"] == "shipped"}
    sample = sorted(shipped) + [tuple(c[:5]) for c in STORED["ceilings"][::101]]
    stored = kc.stored_ceilings()
    for geo in sample:
        v, f, joint = kc.gait_ceiling(*geo)
        sv, sf, sjoint = stored(*geo)
        if math.isfinite(sv):
            assert (v, f, joint) == (
                pytest.approx(sv, rel=1e-9),
                pytest.approx(sf, rel=1e-9),
                sjoint,
            )
        else:
            assert not math.isfinite(v) and not math.isfinite(sf)


def test_summary_counts_only_standing_gaits_with_a_valid_stride():
    def row(measured: float, ceiling: float, success: float) -> dict[str, Any]:
        return {
            "study": "shipped",
            "engine": "pybullet",
            "gait": f"g{measured}",
            "measured_mps": measured,
            "ceiling_mps": ceiling,
            "commanded_mps": 0.5,
            "success_rate": success,
        }

    rows = [row(0.6, 0.4, 1.0), row(0.3, 0.4, 1.0), row(0.9, 0.1, 0.9), row(0.2, math.nan, 1.0)]
    (s,) = kc.summary_rows(rows, top=0.55)
    assert (s["gaits"], s["standing"], s["no_valid_stride"], s["over_ceiling"]) == (4, 3, 1, 1)
    assert s["largest_excess_mps"] == pytest.approx(0.2) and s["largest_excess_gait"] == "g0.6"
    assert (s["over_top"], s["over_commanded"], s["fastest_mps"]) == (1, 1, 0.6)
