"""experiments/per_cycle_10x.py's own arithmetic (issue 20, item 6), without a simulation:
the training commands (what they train, and that nao-walk compare takes them), which
runs and sets the judging still has to walk, and the paired figures of the report."""

from __future__ import annotations

import copy
import importlib.util
import json
import shlex
from pathlib import Path

import pytest
from scipy.stats import binomtest

from nao_walk_runs.conditions import wilson_interval
from nao_walk_runs.tally import TallyError, read_sets, write_sets

REPO = Path(__file__).resolve().parents[1]
REFLEX_STUDY = REPO / "docs" / "results" / "rl-reflex" / "ars_reflex" / "config.json"


def _load():
    path = REPO / "experiments" / "per_cycle_10x.py"
    spec = importlib.util.spec_from_file_location("per_cycle_10x", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


pc = _load()


def _parse(command: str):
    from nao_walk_runs.cli import build_parser

    argv = shlex.split(command)
    assert argv[:2] == ["nao-walk", "compare"]
    return build_parser().parse_args(argv[1:])


def _prepare(args):
    """The comparison config ``nao-walk compare`` builds from the parsed command."""
    pytest.importorskip("sb3_contrib")
    from nao_walk_runs.cli.common import cli_env_kwargs
    from nao_walk_runs.compare import prepare_comparison

    return prepare_comparison(
        args.optimizers,
        seeds=args.seeds,
        budget=args.budget,
        variants=json.loads(args.variants),
        env_kwargs=cli_env_kwargs(args),
        options=json.loads(args.options),
        holdout=args.holdout,
        holdout_every=args.holdout_every,
        holdout_seed=args.holdout_seed,
        workers=args.workers,
        seed_base=args.seed_base,
        env_id=args.env_id,
        check_env=False,
    )


def test_the_base_gait_and_the_budget_are_the_reflex_studys():
    last = json.loads(REFLEX_STUDY.read_text())
    assert list(pc.BASE_GAIT) == last["env_kwargs"]["base_gait"]
    assert pc.LAST_STUDY_EPISODES == last["budget"] == 3000 and pc.BUDGET == 30_000


def test_commands_train_ars_and_ppo_on_mujoco_without_the_landing_trigger():
    last = json.loads(REFLEX_STUDY.read_text())
    cmds = pc.commands(seeds=4, seed_base=10, runs="/r")
    assert sorted(cmds) == [pc.folder_name(a, 4, 10) for a in ("ars", "ppo")]
    for folder, cmd in cmds.items():
        args = _parse(cmd)
        assert args.out == f"/r/{folder}" and args.workers == 1
        assert (args.env_id, args.engine, args.budget) == ("NaoWalkResidual-v1", "mujoco", 30_000)
        assert args.holdout_seed not in pc.EVAL_SEEDS  # training never walks the judging floors
        cfg = _prepare(args)
        assert [r["seed"] for r in cfg["runs"]] == [10, 11, 12, 13]
        for r in cfg["runs"]:
            pc.check_run_config(r["config"], r["dir"])
            kw = r["config"]["env_kwargs"]
            assert not [k for k in kw if k.startswith("reflex_")]  # no reflex at all
            assert (kw["terrain"], kw["terrain_amplitude"]) == ("rough", 0.01)
            assert r["config"]["observation"] == "imu-phase"
            assert {k: kw[k] for k in ("residual_scale", "fall_penalty")} == {
                k: last["env_kwargs"][k] for k in ("residual_scale", "fall_penalty")
            }
        if args.optimizers == "ars":  # the reflex study's ARS settings
            assert r["config"]["options"] == last["options"]
            assert r["config"]["paired_seeds"] is True
        else:  # the driver's PPO, 8 envs x 128 steps: its 1,024 samples per update
            assert r["config"]["n_envs"] * r["config"]["options"]["n_steps"] == 1024
    assert pc.COMMANDS == pc.commands(pc.DEFAULT_SEEDS, 0)


@pytest.mark.parametrize("seeds, base", [(0, 0), (2, -1), (True, 0), (1.5, 0)])
def test_commands_refuse_bad_seeds(seeds, base):
    with pytest.raises(pc.StudyError):
        pc.commands(seeds, base)


def _run_config(algo: str = "ars") -> dict:
    args = _parse(pc.commands(1, 0)[pc.folder_name(algo, 1, 0)])
    return _prepare(args)["runs"][0]["config"]


def test_check_run_config_refuses_what_is_not_this_study():
    cfg = _run_config()
    pc.check_run_config(cfg, "ok")
    bad = copy.deepcopy(cfg)
    bad["env_kwargs"]["reflex_landing_window"] = [0.45, 1.5]
    with pytest.raises(pc.StudyError, match="landing trigger"):
        pc.check_run_config(bad, "x")
    bad = copy.deepcopy(cfg)
    bad["env_kwargs"]["engine"] = "pybullet"
    with pytest.raises(pc.StudyError, match="not mujoco"):
        pc.check_run_config(bad, "x")
    bad = copy.deepcopy(cfg)
    bad["env_kwargs"]["base_gait"][0] = 0.5
    with pytest.raises(pc.StudyError, match="base gait"):
        pc.check_run_config(bad, "x")
    bad = dict(cfg, env_id="nao_walk_env:NaoWalkResidual-v0")
    with pytest.raises(pc.StudyError, match="NaoWalkResidual-v1"):
        pc.check_run_config(bad, "x")


def _episode(seed: int, fell: bool, speed: float) -> dict:
    return {
        "reset_seed": seed,
        "reward": speed * 10,
        "forward_distance_m": speed * 10,
        "mean_forward_speed_mps": speed,
        "sideways_drift_m": 0.0,
        "fell": fell,
        "fall_time_s": 5.0 if fell else None,
    }


def _set(seed: int, fells: list[bool], speeds: list[float], resets: list[int]) -> dict:
    eps = [_episode(r, f, v) for r, f, v in zip(resets, fells, speeds, strict=True)]
    return {"seed": seed, "per_episode": eps}


def _comparison(root: Path, algo: str, seeds: int) -> Path:
    """A comparison folder as ``nao-walk compare`` makes it, before any run trained."""
    args = _parse(pc.commands(seeds, 0, str(root))[pc.folder_name(algo, seeds, 0)])
    cfg = _prepare(args)
    folder = Path(args.out)
    folder.mkdir(parents=True)
    (folder / "compare.json").write_text(json.dumps(cfg))
    for r in cfg["runs"]:
        (folder / r["dir"]).mkdir(parents=True)
        (folder / r["dir"] / "config.json").write_text(json.dumps(r["config"]))
    return folder


def test_judge_jobs_walk_only_the_sets_not_yet_walked(tmp_path):
    folder = _comparison(tmp_path, "ars", 2)
    done = folder / "runs" / "ars@rough" / "seed0"
    (done / "status.json").write_text(json.dumps({"complete": True, "episodes": 30000}))
    (done / "policy.json").write_text("{}")
    resets = list(range(1, 41, 2))
    write_sets(
        pc.judged_path(done, "rough"), [_set(s, [False] * 20, [0.1] * 20, resets) for s in (0, 3)]
    )
    jobs = {Path(j[1]).name if "reference" in j[1] else j[1]: j for j in pc.judge_jobs(tmp_path)}
    assert (tmp_path / "reference" / pc.REFERENCE_GAIT).is_file()
    ref = json.loads((tmp_path / "reference" / pc.REFERENCE_GAIT).read_text())
    assert ref["normalized"] == list(pc.BASE_GAIT) and ref["env_id"].endswith("NaoWalk-v1")
    reflex = jobs["reflex-v1-rough.jsonl"]
    assert json.loads(reflex[2])["reflex_landing_window"] == [0.45, 1.5]
    assert (
        reflex[3] == list(range(20)) and json.loads(jobs["open-loop-v1-flat.jsonl"][2]) == pc.FLAT
    )
    rough, flat = jobs[str(pc.judged_path(done, "rough"))], jobs[str(pc.judged_path(done, "flat"))]
    assert rough[0] == str(done) and json.loads(rough[2]) == pc.ROUGH
    assert rough[3] == [s for s in range(20) if s not in (0, 3)] and flat[3] == list(range(20))
    assert json.loads(jobs["open-loop-v1-rough.jsonl"][2]) == pc.ROUGH
    assert len(jobs) == 5  # seed 1 has not finished training: nothing of it is judged
    only = pc.judge_jobs(tmp_path, only=folder.name)  # this comparison's, no references
    assert [j[1] for j in only] == [str(pc.judged_path(done, t)) for t in ("rough", "flat")]
    assert pc.judge_jobs(tmp_path, only="per-cycle-10x-other") == []
    runs = pc.study_runs(tmp_path)
    assert [(r["label"], r["complete"]) for r in runs] == [
        ("ARS seed 0", True),
        ("ARS seed 1", False),
    ]
    assert runs[0]["command"] == pc.commands(2, 0, "runs")[folder.name]


def test_the_report_gives_the_study_line_for_a_comparison_made_into_another_folder():
    import shlex

    line = pc.commands(3, 0, "/somewhere")[pc.folder_name("ars", 3, 0)]
    argv = ["/venv/bin/nao-walk", *shlex.split(line)[1:]]
    argv[argv.index("--out") + 1] = "/somewhere/per-cycle-10x-ars"
    cfg = {"seeds": 3, "seed_base": 0, "argv": argv}
    assert (
        pc._command(cfg, "per-cycle-10x-ars")
        == pc.commands(3, 0, "runs")[pc.folder_name("ars", 3, 0)]
    )
    other = [*argv[:-2], "--budget", "10", "--out", "/x/per-cycle-10x-mine"]
    got = pc._command({**cfg, "argv": other}, "per-cycle-10x-mine")
    assert got.startswith("nao-walk compare")
    assert got.endswith("--budget 10 --out runs/per-cycle-10x-mine")


def test_study_runs_refuse_a_second_run_of_one_seed(tmp_path):
    _comparison(tmp_path, "ppo", 2)
    args = _parse(pc.commands(1, 1, str(tmp_path))[pc.folder_name("ppo", 1, 1)])
    cfg = _prepare(args)
    Path(args.out).mkdir()
    (Path(args.out) / "compare.json").write_text(json.dumps(cfg))
    with pytest.raises(pc.StudyError, match="a second ppo run of seed 1"):
        pc.study_runs(tmp_path)


def test_paired_rows_count_floors_gained_and_lost_on_the_same_floors(tmp_path):
    resets = list(range(1, 41, 2))
    ref = [
        _set(0, [False] * 15 + [True] * 5, [0.1] * 20, resets),
        _set(1, [True] * 20, [0.05] * 20, resets),
    ]
    mine = [
        _set(0, [True] * 2 + [False] * 18, [0.2] * 20, resets),
        _set(1, [False] * 20, [0.2] * 20, resets),
    ]
    write_sets(tmp_path / "ref.jsonl", ref)
    write_sets(tmp_path / "mine.jsonl", mine)
    rows = pc.paired_rows(
        {"ref": [tmp_path / "ref.jsonl"], "mine": [tmp_path / "mine.jsonl"]}, "ref"
    )
    r = rows["mine"]
    # seed 0: gains the 5 floors the reference falls on, loses 2; seed 1: gains 20
    assert (r["gained"], r["lost"]) == (25, 2)
    assert r["p"] == pytest.approx(binomtest(25, 27, 0.5).pvalue)
    assert (r["no_fall"], r["episodes"]) == (38, 40)
    assert r["no_fall_ci95"] == pytest.approx(list(wilson_interval(38, 40)))
    assert r["sets_at_goal"] == 2 and rows["ref"]["sets_at_goal"] == 1  # 15/20 reaches the goal
    assert r["speed_mean_mps"] == pytest.approx(0.2) and r["speed_crossed_mps"] == pytest.approx(
        0.2
    )
    assert r["speed_diff_mps"] == pytest.approx((20 * 0.1 + 20 * 0.15) / 40)
    assert r["same_trials"] == 0 and rows["ref"]["same_trials"] == 40
    assert (rows["ref"]["gained"], rows["ref"]["lost"], rows["ref"]["p"]) == (0, 0, 1.0)
    other = [_set(0, [False] * 20, [0.1] * 20, [r + 100 for r in resets]), ref[1]]
    write_sets(tmp_path / "other.jsonl", other)
    with pytest.raises(TallyError, match="other reset seeds"):
        pc.paired_rows({"ref": [tmp_path / "ref.jsonl"], "x": [tmp_path / "other.jsonl"]}, "ref")
    with pytest.raises(pc.StudyError):
        pc.paired_rows({"mine": [tmp_path / "mine.jsonl"]}, "ref")


def _fake_run(tmp_path: Path, label: str, sets: list[dict], terrain: str = "rough") -> dict:
    d = tmp_path / label.replace(" ", "_")
    d.mkdir(exist_ok=True)
    write_sets(pc.judged_path(d, terrain), sets)
    return {"label": label, "dir": d}


def _recorded(paths) -> list[dict]:
    return [s for p in paths for s in read_sets(p)]


def test_rough_rows_pair_runs_with_the_recorded_reflex_and_correct_for_the_runs(tmp_path):
    reflex = _recorded(pc.RECORDED_REFLEX_ROUGH)
    every = copy.deepcopy(reflex)  # crosses every floor, at 0.2 m/s
    for s in every:
        s["per_episode"] = [
            dict(e, fell=False, mean_forward_speed_mps=0.2) for e in s["per_episode"]
        ]
    same = copy.deepcopy(reflex)  # the reflex's own floors, at 0.1 m/s
    for s in same:
        s["per_episode"] = [dict(e, mean_forward_speed_mps=0.1) for e in s["per_episode"]]
    runs = [_fake_run(tmp_path, "ARS seed 0", every), _fake_run(tmp_path, "PPO seed 0", same)]
    runs.append({"label": "PPO seed 1", "dir": tmp_path / "none"})  # not judged: left out
    rows = pc.rough_rows(tmp_path, runs)
    assert list(rows) == [pc.REF_REFLEX_V0, "ARS seed 0", "PPO seed 0"]
    ref = rows[pc.REF_REFLEX_V0]
    assert (ref["no_fall"], ref["episodes"]) == (331, 400)  # the landing-trigger study's row
    a, p = rows["ARS seed 0"], rows["PPO seed 0"]
    assert (a["gained"], a["lost"], p["gained"], p["lost"]) == (69, 0, 0, 0)
    assert a["p_holm"] == pytest.approx(min(1.0, 2 * a["p"])) and a["significant"]
    assert p["p_holm"] == 1.0 and not p["significant"]
    assert a["status"] == {"no_fall": "met", "speed": "met", "row": "met"}
    assert p["status"] == {"no_fall": "not shown", "speed": "missed", "row": "missed"}
    assert "v1" not in a  # the v1 reflex is not walked yet
    ref_dir = tmp_path / "reference"
    ref_dir.mkdir()
    write_sets(ref_dir / "reflex-v1-rough.jsonl", same)
    rows = pc.rough_rows(tmp_path, runs)
    assert rows["ARS seed 0"]["v1"]["gained"] == 69 and rows[pc.REF_REFLEX_V1]["gained"] == 0
    line = pc.rough_line("ARS seed 0", rows["ARS seed 0"])
    assert "400/400 (100 %" in line and "+69 / -0" in line and "floors met, speed met" in line


def test_flat_rows_pair_with_the_v1_open_loop_when_walked(tmp_path):
    open_loop = _recorded(pc.RECORDED_OPEN_LOOP_FLAT)
    runs = [_fake_run(tmp_path, "ARS seed 0", open_loop, "flat")]
    rows = pc.flat_rows(tmp_path, runs)
    r = rows["ARS seed 0"]
    assert (r["episodes"], r["same_trials"], r["speed_diff_mps"]) == (400, 400, 0.0)
    assert r["v0"]["speed_diff_ci95"] == [0.0, 0.0]
    slower = copy.deepcopy(open_loop)
    for s in slower:
        s["per_episode"] = [
            dict(e, mean_forward_speed_mps=e["mean_forward_speed_mps"] + 0.01)
            for e in s["per_episode"]
        ]
    (tmp_path / "reference").mkdir()
    write_sets(tmp_path / "reference" / "open-loop-v1-flat.jsonl", slower)
    rows = pc.flat_rows(tmp_path, runs)
    r = rows["ARS seed 0"]
    assert r["speed_diff_mps"] == pytest.approx(-0.01) and r["v0"]["speed_diff_mps"] == 0.0
    assert "-0.0100" in pc.flat_line("ARS seed 0", r, pc.REF_OPEN_V1)


def test_report_lists_the_runs_in_progress_and_copies_the_judged_sets(tmp_path):
    reflex = _recorded(pc.RECORDED_REFLEX_ROUGH)
    run = _fake_run(tmp_path, "ARS seed 0", reflex)
    run.update(algo="ars", seed=0, config={"budget": 30000}, episodes=30000, complete=True)
    run.update(holdout=[], command="nao-walk compare ...")
    out = tmp_path / "out"
    out.mkdir()
    lines = pc.report_lines(tmp_path, out, [run])
    text = "\n".join(lines)
    assert "**In progress**: 0 of 1 runs judged on both floors." in text  # flat not walked
    assert "| ARS seed 0 | 18 / 20 | 331/400 (83 %" in text and "+0 / -0, p = 1.00" in text
    assert (out / "sets" / "ars-seed0-rough.jsonl.gz").is_file()
    tables = text.split(pc.TABLES[0])[1].split(pc.TABLES[1])[0]  # what the study page includes
    assert "| ARS seed 0 | 18 / 20" in tables and "| flat, evaluation seeds" in tables
    assert not (out / "sets" / "ars-seed0-flat.jsonl.gz").exists()
    rows = (out / "table.csv").read_text().splitlines()
    assert rows[0].startswith("run,algo,seed,budget") and rows[1].startswith("ARS seed 0,ars,0")
