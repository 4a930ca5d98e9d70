"""The study scripts' own arithmetic (experiments/optimizer_study.py, es_runtime.py): which
runs hold, which pairs are tested and corrected together, and what a line claims."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


study = _load("optimizer_study")
runtime = _load("es_runtime")


def _judged(success: float, distance: float) -> dict:
    return {"success_rate": success, "distance_mean_m": distance}


def test_holds_needs_both_the_rate_and_the_distance():
    assert study.holds(_judged(0.95, 3.0))
    assert not study.holds(_judged(0.90, 5.0)) and not study.holds(_judged(1.0, 2.99))
    assert runtime.reaches(_judged(0.95, 3.0)) and not runtime.reaches(_judged(0.9, 4.0))


def test_first_reach_is_the_first_evaluation_that_holds_in_episode_order():
    run = {
        "holdout": [
            {"at_episodes": 500, **_judged(1.0, 3.5)},
            {"at_episodes": 250, **_judged(0.9, 3.5)},
            {"at_episodes": 750, **_judged(1.0, 4.0)},
            {"at_episodes": None, "of": "start", **_judged(1.0, 9.0)},
        ]
    }
    assert runtime.first_reach(run["holdout"])["at_episodes"] == 500
    assert runtime.first_reach([{"at_episodes": 1, **_judged(0.5, 1)}]) is None


def _rows(distances: list[float], engine: str = "mujoco") -> list[dict]:
    return [{engine: _judged(1.0, d), "own": None} for d in distances]


def test_family_pairs_are_holm_corrected_within_a_family_and_engine():
    study_runs = {
        "paper-es": _rows([3.0 + 0.01 * k for k in range(20)]),
        "paper-es no stride update": _rows([1.0 + 0.01 * k for k in range(20)]),
        "paper-es no touch feedback": _rows([3.005 + 0.01 * k for k in range(20)]),
    }
    pairs = [p for p in study.family_pairs(study_runs) if p["engine"] == "mujoco"]
    assert [p["family"] for p in pairs] == ["the paper's mechanisms"] * 2  # "neither" absent
    clear, same = pairs
    assert clear["p"] < 1e-6 and clear["significant"] and clear["diff"] == pytest.approx(2.0)
    assert clear["p_holm"] == pytest.approx(min(1.0, 2 * clear["p"]))  # 2 tests in the family
    assert not same["significant"] and same["lo"] < 0 < same["hi"]
    assert clear["verdict"] == "differs"
    assert same["verdict"] == "equivalent within ±0.3 m"  # 5 mm apart: inside the margin
    assert -0.3 <= same["lo90"] <= same["hi90"] <= 0.3
    table = "\n".join(study.pairs_md([clear, same]))
    assert "| differs |" in table and "| equivalent within ±0.3 m |" in table
    assert "tie" not in table and "significant" not in table
    # the PyBullet family: nothing judged there, nothing tested
    pb = [p for p in study.family_pairs(study_runs) if p["engine"] == "pybullet"]
    assert all(math.isnan(p["p"]) for p in pb)
    assert all(p["verdict"] == "not tested" for p in pb)
    assert "not tested" in study.pairs_md(pb)[2]


def test_paired_family_pairs_runs_by_seed():
    rows = {
        "ngopt (random start)": [
            {"seed": s, "claim1 ode": _judged(1.0, 2.0 + s + 0.3)} for s in range(20)
        ],
        "cma (random start)": [{"seed": s, "claim1 ode": _judged(1.0, 2.0 + s)} for s in range(20)],
    }
    (p,) = [q for q in study.family_pairs(rows, ("claim1 ode",)) if q["family"] in study.PAIRED]
    assert p["paired"] and p["diff"] == pytest.approx(0.3) and p["verdict"] == "differs"
    unpaired = study.compare_pair(
        study.values(rows["ngopt (random start)"], "claim1 ode", "distance_mean_m"),
        study.values(rows["cma (random start)"], "claim1 ode", "distance_mean_m"),
    )
    assert unpaired["p"] > 0.5  # the seeds' spread hides the shift unless paired


def test_entry_table_counts_runs_that_hold_per_engine():
    rows = [
        {"mujoco": _judged(1.0, 4.0), "pybullet": _judged(0.9, 4.0)},
        {"mujoco": _judged(1.0, 2.0), "pybullet": None},
    ]
    (row,) = study.entry_table({"x": rows})
    assert (row["mujoco_holds"], row["mujoco_judged"]) == (1, 2)
    assert (row["pybullet_holds"], row["pybullet_judged"]) == (0, 1)
    assert row["mujoco_distance_median"] == pytest.approx(3.0)


def test_every_study_entry_names_a_comparison_with_a_command():
    for folder, _ in study.ENTRIES.values():
        assert folder in study.COMMANDS
    for folder, _ in runtime.ENTRIES.values():
        assert folder in runtime.COMMANDS
    for pairs in study.FAMILIES.values():
        assert all(a in study.ENTRIES and b in study.ENTRIES for a, b in pairs)
    json.dumps(study.COMMANDS)  # plain strings


def test_contact_probe_repeats_the_plain_env_and_patches_the_model():
    pytest.importorskip("mujoco")
    import gymnasium as gym
    import numpy as np

    import nao_walk_env

    probe = _load("contact_probe")
    x = [float(v) for v in nao_walk_env.DEFAULT_ACTION]
    env = gym.make("nao_walk_env:NaoWalk-v1", engine="mujoco", trial_seconds=1.0)
    env.reset(seed=5)
    plain = env.step(np.asarray(x, dtype=np.float32))[4]
    sim = env.unwrapped.sim
    probe.patch(sim, probe.SETTINGS["all of the above"])
    assert np.all(sim.m.geom_solref[:, 0] == 0.01) and sim.m.opt.noslip_iterations == 10
    env.close()
    got = probe.walk(("nao.xml", x, [5]), trial_seconds=1.0)
    assert got["distance_mean_m"] == plain["forward_distance_m"]
    assert got["success_rate"] == (0.0 if plain["fell"] else 1.0)


gait_search = _load("gait_search")


def _row(no_fall: int, speed: float, drift: float = 0.5, episodes: int = 20) -> dict:
    return {
        "no_fall": no_fall,
        "episodes": episodes,
        "speed_mean_mps": speed,
        "abs_drift_ci95": [drift - 0.1, drift + 0.1],
    }


def test_validation_rule_reaches_a_target_only_at_its_rate_speed_and_drift():
    from nao_walk_runs.conditions import Target

    t = Target(no_fall=(57, 60), min_speed_mps=0.4, max_drift_m=1.0)
    assert gait_search.passes(_row(19, 0.40, 0.9), t)  # 19/20 = 0.95 = 57/60
    assert not gait_search.passes(_row(18, 0.50, 0.5), t)
    assert not gait_search.passes(_row(20, 0.39, 0.5), t)
    assert not gait_search.passes(_row(20, 0.50, 1.0), t)


def test_choose_takes_the_most_targets_then_fewest_falls_then_speed_and_the_start_on_ties():
    card = lambda flat, phys, push, long, v: {  # noqa: E731
        "flat": _row(flat, v), "physics": _row(phys, v), "pushes": _row(push, v),
        "long": _row(long, v, 0.5),
    }  # fmt: skip
    cards = {
        "start": card(20, 20, 18, 20, 0.31),  # three targets: flat misses its speed
        "seed0": card(20, 20, 18, 20, 0.45),  # all four
        "seed1": card(20, 20, 19, 20, 0.41),  # all four, one fall fewer: chosen
    }
    assert gait_search.validation_score("default", cards["start"])[0] == 3
    assert gait_search.choose("default", cards) == "seed1"
    assert gait_search.choose("default", {"seed2": cards["start"], "start": cards["start"]}) == (
        "start"
    )


def test_recipes_cover_the_shipped_gaits_and_rough_ext_is_judged_as_rough():
    import nao_walk_env

    assert set(gait_search.RECIPES) <= set(nao_walk_env.GAITS)
    assert gait_search.conditions_of("rough-ext") == gait_search.conditions_of("rough")
    argv = gait_search.optimize_argv("fast", 3, Path("x"))
    assert argv[argv.index("--seed") + 1] == "3" and "NaoWalk-v1" in argv


def test_shipped_form_is_what_a_gait_name_walks():
    import numpy as np

    import nao_walk_env
    from nao_walk_env.params import as_dict, decode, encode, from_dict

    x = np.random.default_rng(0).uniform(-1, 1, 17)
    got = gait_search.shipped_form(x)
    assert got == [float(v) for v in encode(from_dict(as_dict(decode(np.asarray(got)))))]
    assert np.max(np.abs(np.asarray(got) - x)) < 1e-6
    assert gait_search.shipped_form(nao_walk_env.GAITS["fast"]) == [
        float(v) for v in nao_walk_env.GAITS["fast"]
    ]


# es_runtime's paired counts and report: tests/test_es_runtime_records.py


three = _load("three_engines")


def _trial(distance: float, fell: bool) -> dict:
    return {"distance": distance, "fell": fell}


def _gait(i: int, pb: float, mj: float, ode: float, fell: tuple = (False,) * 3) -> dict:
    return {"id": i, "source": "uniform", "seeds": [1000 + 2 * i, 1001 + 2 * i]} | {
        e: [_trial(d, f), _trial(d, f)]
        for e, d, f in zip(three.ENGINES, (pb, mj, ode), fell, strict=True)
    }


def test_fell_confusion_of_a_pair_counts_trials_and_gives_the_wilson_interval():
    recs = [_gait(0, 1, 1, 1, (True, False, True)), _gait(1, 1, 1, 1), _gait(2, 1, 1, 1,
            (False, True, True))]  # fmt: skip
    c = three.confusion(recs, "pybullet", "ode")
    assert (c["neither"], c["pybullet_only"], c["ode_only"], c["both"]) == (2, 0, 2, 2)
    assert c["trials"] == 6 and c["agreement"] == pytest.approx(4 / 6, abs=1e-4)
    lo, hi = c["wilson95"]
    assert lo < 4 / 6 < hi and (lo, hi) == pytest.approx(
        [round(v, 4) for v in study.wilson_interval(4, 6)]
    )
    assert three.confusion(recs, "pybullet", "mujoco")["mujoco_only"] == 2


def test_operating_range_takes_a_gait_over_3_m_on_any_engine():
    recs = [_gait(0, 3.5, 1, 1), _gait(1, 1, 1, 3.01), _gait(2, 3.0, 3.0, 3.0)]
    assert [r["id"] for r in three.operating(recs)] == [0, 1]


def test_gait_stats_rank_each_pair_with_a_seeded_interval():
    # ODE ranks like PyBullet; MuJoCo reverses the ranking above 3 m
    recs = [_gait(i, 0.5 * i, 0.5 * i if i < 7 else 10 - 0.5 * i, 0.5 * i - 0.1)
            for i in range(12)]  # fmt: skip
    s = three.gait_stats(recs, resamples=100)
    assert s["gaits"] == 12 and s["operating_gaits"] == 5  # 3.5 .. 5.5 m
    assert s["all"]["pybullet-ode"]["spearman_rho"] == pytest.approx(1.0)
    assert s["operating_range"]["pybullet-mujoco"]["spearman_rho"] == pytest.approx(-1.0)
    assert s["operating_range"]["pybullet-ode"]["n"] == 5
    again = three.gait_stats(recs, resamples=100)
    assert again["all"]["pybullet-mujoco"] == s["all"]["pybullet-mujoco"]  # seeded bootstrap
    assert s["distance_diff"]["ode-pybullet"]["median_m"] == pytest.approx(-0.1)
    md = "\n".join(three.gaits_md({"stats": s}))
    assert "| PyBullet - ODE | 1.000" in md and "| **MuJoCo fell** | 0 | 0 |" in md


def test_the_study_entries_keep_their_variant_and_the_searches_the_study_command():
    assert three.variant_kwargs("paper-es neither") == {
        "stride_update": False,
        "touch_feedback": False,
    }
    assert three.variant_kwargs("cma (random start) K=4") == {}
    argv = three.search_argv("ode", 10, Path("x"), 1)
    assert argv[argv.index("--engine") + 1] == "ode" and argv[argv.index("--seeds") + 1] == "10"
    study_argv = study.COMMANDS["study20-uniform"].split()
    for flag in ("--budget", "--holdout", "--holdout-every", "--env-id"):
        assert argv[argv.index(flag) + 1] == study_argv[study_argv.index(flag) + 1]


def _summary(success: float, distance: float) -> dict:
    return {"success_rate": success, "distance_mean_m": distance}


def test_answer_table_and_transfer_matrix_count_runs_that_hold(tmp_path):
    rows = [{"entry": "x", "seed": s, "judged_mujoco": _summary(1.0, 4.0),
             "judged_pybullet": _summary(0.5, 4.0)} for s in range(3)]  # fmt: skip
    ans = {"entries": {"x": {"env_kwargs": {}, "runs": [
        {"seed": 0, "judged_ode": _summary(1.0, 3.5)},
        {"seed": 1, "judged_ode": _summary(0.9, 3.5)},
        {"seed": 2, "judged_ode": _summary(1.0, 2.0)}]}}}  # fmt: skip
    (row,) = three.answer_table(rows, ans)
    assert row["ode_holds"][:2] == [1, 3] and row["mujoco_holds"][:2] == [3, 3]
    assert row["pybullet_holds"][:2] == [0, 3] and row["ode_distance"][0] == pytest.approx(3.5)
    assert three.answers_md([row])[2].startswith("| x | 3 | 1.00 [0.95, 1.00] | 3.50 [2.75")
    runs = [{"search_engine": "ode", "run_seed": s, "judged": {
        "pybullet": _summary(1.0, 3.0 + s), "mujoco": _summary(0.0, 1.0), "ode": _summary(1, 4)}}
        for s in range(2)]  # fmt: skip
    m = three.transfer_matrix(runs)
    assert list(m) == ["ode"] and m["ode"]["pybullet"]["holds"][:2] == [2, 2]
    assert m["ode"]["pybullet"]["distance_median_m"] == pytest.approx(3.5)
    assert three.matrix_md(m)[2].startswith("| **ODE** (2 runs) | 2/2 [0.34, 1.00]; 3.50 m")


def test_report_renders_every_part_and_names_what_is_missing(tmp_path):
    recs = [_gait(i, 0.4 * i, 0.45 * i, 0.3 * i, (i % 3 == 0, i % 4 == 0, i % 2 == 0))
            for i in range(10)]  # fmt: skip
    gaits = {"design": {"uniform": 200}, "full_precision_gaits": "10/10",
             "stats": three.gait_stats(recs, 50),
             "per_gait": [{"id": r["id"], "ode": r["ode"]} for r in recs]}  # fmt: skip
    three.ea.write_json(tmp_path / "gaits.json", gaits)
    study_readme = tmp_path / "study.md"
    study_readme.write_text("![distance](distance.png)\n")
    three.main(["--out", str(tmp_path), "report"])
    text = (tmp_path / "README.md").read_text()
    assert "**Missing (not run yet): answers, transfer.**" in text
    assert "- PyBullet vs ODE: Spearman rho of distance" in text and "three_engines.py" in text
    assert (tmp_path / "agreement.png").stat().st_size > 1000
    assert study_readme.read_text() == "![distance](distance.png)\n"  # never written
    runs = [{"seed": s, "judged_ode": {**_summary(1.0, 3.2), "episodes": 20}} for s in range(20)]
    ans = {"protocol_check": {"identical_on_mujoco": [True]},
           "entries": {"paper-es": {"env_kwargs": {}, "runs": runs}}}  # fmt: skip
    three.ea.write_json(tmp_path / "answers.json", ans)
    judged = {e: {**_summary(0.95, 3.0), "episodes": 20} for e in ("pybullet", "ode")}
    t_runs = [{"search_engine": "ode", "run_seed": 0, "judged": judged}]
    three.ea.write_json(tmp_path / "transfer.json", {"command": "c", "held_out_seeds": "h",
                        "matrix": three.transfer_matrix(t_runs), "runs": t_runs})  # fmt: skip
    three.main(["--out", str(tmp_path), "report"])
    text = (tmp_path / "README.md").read_text()
    assert "Missing" not in text and "20 hold on ODE, against 11 on MuJoCo" in text
    assert "| ODE | 0 | 19, 3.00 m * | - | 19, 3.00 m * |" in text
    assert "**Not finished: searched on PyBullet, MuJoCo.**" in text
    assert study_readme.read_text() == "![distance](distance.png)\n"  # the study judges itself


# -- calibration.py (issue 27 item 7) ------------------------------------------------------

calibration = _load("calibration")


def _trials(dists: list[float], falls: list[bool]) -> list[dict]:
    return [{"distance": d, "fell": f} for d, f in zip(dists, falls, strict=True)]


def test_calibration_splits_the_gaits_into_disjoint_choice_and_judging_sets():
    split = calibration.gait_split()
    choose = {g["id"] for g in split["choose"]}
    judge = {g["id"] for g in split["judge"]}
    assert choose and judge and not choose & judge
    assert len(choose) + len(judge) == 312


def test_calibration_agreement_scores_the_worse_goal_on_the_operating_range():
    # gait 0 walks on both, 1 only on the candidate, 2 on neither (out of the range)
    ref = {
        0: _trials([4.0, 4.0], [False, False]),
        1: _trials([1.0, 1.0], [True, True]),
        2: _trials([0.5, 0.5], [True, True]),
        3: _trials([3.5, 3.5], [False, False]),
    }
    cand = {
        0: _trials([5.0, 5.0], [False, False]),
        1: _trials([4.0, 4.0], [False, True]),
        2: _trials([0.2, 0.2], [True, True]),
        3: _trials([3.2, 3.2], [False, False]),
    }
    a = calibration.agreement(ref, cand, resamples=0)
    assert a["operating_range_gaits"] == 3  # > 3 m on either engine
    assert calibration.operating_range(ref, cand) == [0, 1, 3]
    assert calibration.agreement(ref, cand, [0, 3], resamples=0)["range"]["trials"] == 4
    r = a["range"]
    assert r["trials"] == 6 and r["fell_agreement"] == round(5 / 6, 4)
    assert a["all"]["trials"] == 8 and a["all"]["fell_agreement"] == round(7 / 8, 4)
    rho = r["spearman_rho"]
    assert a["score"] == round(min((5 / 6) / 0.95, rho / 0.9), 4)


def test_calibration_claims_recompute_from_the_committed_trials():
    """The judged rows of docs/results/calibration/sweep.json from its trials.json.gz."""
    import gzip

    folder = calibration.OUT
    sweep = json.loads((folder / "sweep.json").read_text())
    with gzip.open(folder / "trials.json.gz", "rt", encoding="utf-8") as f:
        trials = {k: {int(i): v for i, v in t.items()} for k, t in json.load(f).items()}
    ref = trials["judge-ode"]
    walking = calibration.operating_range(
        ref, trials["judge-pybullet-default"], trials["judge-mujoco-default"]
    )
    for name, row in sweep["judged"].items():
        again = calibration.agreement(ref, trials[f"judge-{name}"], walking, resamples=0)
        for part in ("range", "all"):
            assert again[part]["fell_agreement"] == row[part]["fell_agreement"], (name, part)
            assert again[part]["spearman_rho"] == row[part]["spearman_rho"], (name, part)
