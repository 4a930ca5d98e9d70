"""``--engine`` through the command line and the run machinery: recorded in the run
folder, kept on resume, validated (unknown names, conflicts), overriding the engine
that judges a gait (on the same held-out seeds), and a comparison variant's engine."""

from __future__ import annotations

import json

import pytest
from conftest import error_lines

from nao_walk_env.sim import DEFAULT_ENGINE, ENGINES
from nao_walk_runs.atomic import RunError
from nao_walk_runs.cli import main
from nao_walk_runs.task import WalkTask, engine_of, holdout_seed

SHORT = {"trial_seconds": 0.2}
TINY_RUN = ["--optimizer", "random", "--options", '{"batch_size": 3}', "--budget", "6",
            "--backend", "serial", "--holdout", "2", "--env-kwargs", json.dumps(SHORT),
            "--no-progress"]  # fmt: skip


def _mujoco() -> None:
    # the binding, not mujoco itself: it picks the headless GL before mujoco's first import
    pytest.importorskip(
        "nao_walk_env.sim.mujoco_sim", reason="engine='mujoco' needs pip install 'nao-walk[mujoco]'"
    )


def _error(capsys, argv: list[str]) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = error_lines(err)
    assert len(lines) == 1 and lines[0].startswith("nao-walk: error: "), err
    return lines[0]


def test_default_engine_is_recorded_resolved(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["optimize", *TINY_RUN, "--out", str(out)]) == 0
    assert f"judged on {DEFAULT_ENGINE}" in capsys.readouterr().out
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["env_kwargs"] == SHORT  # not given: only the resolved record names it
    assert cfg["engine"] == DEFAULT_ENGINE == "pybullet"
    assert "mujoco" in cfg["versions"]  # None when not installed
    assert json.loads((out / "best.json").read_text())["engine"] == DEFAULT_ENGINE
    assert f"| engine | {DEFAULT_ENGINE} |" in (out / "summary.md").read_text()


def test_optimize_on_mujoco_records_the_engine_and_resumes_with_it(tmp_path, capsys):
    _mujoco()
    out = tmp_path / "run"
    assert main(["optimize", *TINY_RUN, "--engine", "mujoco", "--out", str(out)]) == 0
    assert "judged on mujoco" in capsys.readouterr().out
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["env_kwargs"] == {**SHORT, "engine": "mujoco"} and cfg["engine"] == "mujoco"
    assert cfg["versions"]["mujoco"]
    best = json.loads((out / "best.json").read_text())
    assert best["engine"] == "mujoco" and best["env_kwargs"]["engine"] == "mujoco"
    assert "| engine | mujoco |" in (out / "summary.md").read_text()
    # an unfinished run (the last generation and the final held-out dropped) resumes on mujoco
    trials = (out / "trials.jsonl").read_text().splitlines()
    (out / "trials.jsonl").write_text("\n".join(trials[:3]) + "\n")
    (out / "holdout.jsonl").write_text("")
    (out / "status.json").unlink()
    assert main(["optimize", "--resume", str(out), "--engine", "mujoco", "--no-progress"]) == 0
    assert "judged on mujoco" in capsys.readouterr().out
    again = (out / "trials.jsonl").read_text().splitlines()
    assert again[:3] == trials[:3] and len(again) == 6
    assert json.loads((out / "best.json").read_text())["holdout"] == best["holdout"]
    # the held-out episodes are mujoco's: evaluate on mujoco repeats them, pybullet differs
    js = tmp_path / "eval.json"
    argv = ["evaluate", str(out), "--episodes", "2", "--backend", "serial", "--json", str(js)]
    assert main(argv) == 0
    assert json.loads(js.read_text())["per_episode"] == best["holdout"]["per_episode"]
    assert main([*argv, "--engine", "pybullet"]) == 0
    res = json.loads(js.read_text())
    assert res["engine"] == "pybullet" and res["env_kwargs"]["engine"] == "pybullet"
    assert [e["reset_seed"] for e in res["per_episode"]] == [
        e["reset_seed"] for e in best["holdout"]["per_episode"]
    ]
    assert res["per_episode"] != best["holdout"]["per_episode"]
    # a resume cannot change the engine of the run's episodes
    line = _error(capsys, ["optimize", "--resume", str(out), "--engine", "pybullet"])
    assert "runs on engine mujoco" in line and "drop --engine pybullet" in line


@pytest.mark.parametrize("command", ["optimize", "evaluate", "replay", "card", "compare"])
def test_unknown_engine_names_the_valid_ones(capsys, tmp_path, command):
    pos = {"evaluate": ["default"], "replay": ["default", "--gif", "a.gif"], "card": ["default"]}
    argv = [command, *pos.get(command, []), "--engine", "nosuch"]
    if command in ("optimize", "compare"):
        argv += ["--out", str(tmp_path / "out")]
    line = _error(capsys, argv)
    assert "--engine" in line and "'nosuch'" in line
    assert all(repr(e) in line for e in ENGINES), line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "env_kwargs", ['{"engine": "nosuch"}', '{"preset": "flat", "engine": "nosuch"}']
)
def test_unknown_engine_in_env_kwargs(capsys, tmp_path, env_kwargs):
    out = tmp_path / "run"
    line = _error(
        capsys, ["optimize", *TINY_RUN[:-3], "--env-kwargs", env_kwargs, "--out", str(out)]
    )
    assert f"unknown engine 'nosuch': expected one of {tuple(ENGINES)}" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["optimize", "evaluate", "replay", "compare"])
def test_engine_conflicting_with_env_kwargs_is_one_error(capsys, tmp_path, command):
    pos = {"evaluate": ["default"], "replay": ["default", "--gif", str(tmp_path / "a.gif")]}
    argv = [command, *pos.get(command, []), "--engine", "mujoco"]
    argv += ["--env-kwargs", '{"engine": "pybullet"}']
    if command in ("optimize", "compare"):
        argv += ["--out", str(tmp_path / "out")]
    if command == "compare":
        argv += ["--optimizers", "random"]
    line = _error(capsys, argv)
    assert "--engine mujoco conflicts with engine 'pybullet' in --env-kwargs" in line
    assert list(tmp_path.iterdir()) == []


def test_agreeing_engine_and_env_kwargs_are_no_conflict(capsys):
    argv = ["evaluate", "default", "--episodes", "1", "--backend", "serial", "--engine", "pybullet"]
    assert main([*argv, "--env-kwargs", json.dumps({**SHORT, "engine": "pybullet"})]) == 0
    assert "judged on pybullet" in capsys.readouterr().out


def test_evaluate_a_gait_on_mujoco_prints_the_engine_on_the_same_seeds(capsys, tmp_path):
    _mujoco()
    js = tmp_path / "eval.json"
    argv = ["evaluate", "default", "--episodes", "2", "--seed", "3", "--backend", "serial",
            "--env-kwargs", json.dumps(SHORT), "--json", str(js)]  # fmt: skip
    assert main([*argv, "--engine", "mujoco"]) == 0
    out = capsys.readouterr().out
    assert "held-out seeds of --seed 3, judged on mujoco" in out
    mj = json.loads(js.read_text())
    assert mj["engine"] == "mujoco" and mj["env_kwargs"] == {**SHORT, "engine": "mujoco"}
    assert main(argv) == 0
    assert "judged on pybullet" in capsys.readouterr().out
    pb = json.loads(js.read_text())
    assert pb["engine"] == "pybullet" and pb["env_kwargs"] == SHORT
    seeds = [holdout_seed(3, j) for j in range(2)]
    assert [e["reset_seed"] for e in mj["per_episode"]] == seeds
    assert [e["reset_seed"] for e in pb["per_episode"]] == seeds
    assert mj["per_episode"] != pb["per_episode"]  # same seeds, other physics


def test_card_and_replay_on_mujoco(capsys, tmp_path):
    _mujoco()
    js, md = tmp_path / "card.json", tmp_path / "card.md"
    argv = ["card", "default", "--conditions", "flat", "--episodes", "1", "--backend", "serial",
            "--engine", "mujoco", "--json", str(js), "--md", str(md)]  # fmt: skip
    assert main(argv) == 0
    assert "Judged on mujoco, NaoWalk-v1." in capsys.readouterr().out
    card = json.loads(js.read_text())["gaits"]["default"]
    assert card["engine"] == "mujoco" and card["card"]["flat"]["env_kwargs"]["engine"] == "mujoco"
    assert "### default\n" in md.read_text()
    gif = tmp_path / "a.gif"
    small = {"trial_seconds": 0.1, "render_width": 32, "render_height": 24}
    argv = ["replay", "default", "--gif", str(gif), "--engine", "mujoco", "--seed", "1",
            "--env-kwargs", json.dumps(small)]  # fmt: skip
    rc = main(argv)
    assert rc == 0 and gif.is_file()
    assert "on mujoco (seed 1)" in capsys.readouterr().out


def test_compare_variant_engine_is_validated_and_recorded(capsys, tmp_path):
    from nao_walk_runs.compare import prepare_comparison

    base = {"seeds": 1, "budget": 6, "options": {"random": {"batch_size": 3}}, "holdout": 1,
            "env_kwargs": SHORT, "check_env": False}  # fmt: skip
    with pytest.raises(RunError, match=r"unknown engine 'nosuch': expected one of"):
        prepare_comparison("random", variants={"bad": {"engine": "nosuch"}}, **base)
    out = tmp_path / "cmp"
    bad = ["compare", "--optimizers", "random", "--variants", '{"bad": {"engine": "nosuch"}}',
           "--out", str(out)]  # fmt: skip
    line = _error(capsys, bad)
    assert "variant 'bad'" in line and "unknown engine 'nosuch'" in line
    assert not out.exists()
    variants = {"pb": {}, "mj": {"engine": "mujoco"}}
    cfg = prepare_comparison("random", variants=variants, **base)
    assert cfg["engines"] == {"pb": "pybullet", "mj": "mujoco"}
    engines = {r["variant"]: r["config"]["engine"] for r in cfg["runs"]}
    assert engines == {"pb": "pybullet", "mj": "mujoco"}
    # --engine sets the base engine; a variant's own engine wins over it
    cfg = prepare_comparison(
        "random", variants=variants, **{**base, "env_kwargs": {"engine": "mujoco"}}
    )
    assert cfg["engines"] == {"pb": "mujoco", "mj": "mujoco"}


@pytest.mark.slow
def test_compare_runs_a_mujoco_variant_and_reports_its_engine(capsys, tmp_path):
    _mujoco()
    out = tmp_path / "cmp"
    argv = ["compare", "--optimizers", "random", "--seeds", "1", "--budget", "3",
            "--options", '{"random": {"batch_size": 3}}', "--holdout", "1",
            "--variants", '{"pb": {}, "mj": {"engine": "mujoco"}}',
            "--env-kwargs", json.dumps(SHORT), "--backend", "serial", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    report = (out / "report.md").read_text()
    assert "`random@pb`: 1 seed (0), engine pybullet" in report
    assert "`random@mj`: 1 seed (0), engine mujoco" in report
    run = json.loads((out / "runs" / "random@mj" / "seed0" / "config.json").read_text())
    assert run["engine"] == "mujoco" and run["env_kwargs"]["engine"] == "mujoco"
    line = _error(capsys, ["compare", "--resume", str(out), "--engine", "mujoco"])
    assert "runs on engine mujoco, pybullet" in line


def test_task_validates_and_resolves_the_engine():
    with pytest.raises(RunError, match=r"unknown engine 'nosuch': expected one of \('pybullet'"):
        WalkTask({"engine": "nosuch"})
    assert WalkTask().config()["engine"] == DEFAULT_ENGINE
    task = WalkTask({"engine": "mujoco"})
    assert task.engine == "mujoco" and task.config()["engine"] == "mujoco"
    again = WalkTask.from_config(json.loads(json.dumps(task.config())))
    assert again.config() == task.config()
    # env kwargs win; a recorded engine stands in when they have none; else the default
    assert engine_of({"env_kwargs": {"engine": "mujoco"}, "engine": "pybullet"}) == "mujoco"
    assert engine_of({"env_kwargs": {}, "engine": "mujoco"}) == "mujoco"
    assert engine_of({}) == DEFAULT_ENGINE


def test_check_env_kwargs_accepts_an_engine():
    from nao_walk_runs.checks import check_env_kwargs

    check_env_kwargs({**SHORT, "engine": "pybullet"})
    with pytest.raises(RunError, match=r"unknown engine 'nosuch'"):
        check_env_kwargs({"engine": "nosuch"})


def test_a_best_json_recording_another_engine_is_judged_on_it(tmp_path):
    """A run whose engine was the default then (so not in its env kwargs) keeps it
    when the default changes."""
    from nao_walk_runs.cli.common import load_gait

    best = {"normalized": [0.0] * 17, "env_kwargs": dict(SHORT), "engine": "mujoco"}
    p = tmp_path / "best.json"
    p.write_text(json.dumps(best))
    assert load_gait(str(p))["env_kwargs"] == {**SHORT, "engine": "mujoco"}
    p.write_text(json.dumps({**best, "engine": DEFAULT_ENGINE}))
    assert load_gait(str(p))["env_kwargs"] == SHORT
