"""The ``nao-walk`` command: listing, error paths (exit 2, one line, nothing written),
evaluate, replay, and an outside plugin found through its entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, SHORT, error_lines, run_cli

from nao_walk_runs.cli import main
from nao_walk_runs.task import holdout_seed

SHORT_JSON = json.dumps(SHORT)
PLUGINS = str(REPO / "tests" / "plugins")


def _error(capsys, argv: list[str]) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("nao-walk: error: ")
    return lines[0]


def test_optimizers_lists_builtins_with_options(capsys):
    assert main(["optimizers"]) == 0
    out = capsys.readouterr().out
    for name in (
        "paper-es",
        "cma",
        "random",
        "crossover_rate",
        "popsize",
        "sigma0",
        "init_threshold",
        "batch_size",
    ):
        assert name in out
    assert main(["optimizers", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    pes = next(x for x in listing if x["name"] == "paper-es")
    assert {o["name"]: o["default"] for o in pes["options"]}["mu"] == 40
    assert pes["class"] == "optimizers.paper_es:PaperES"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--optimizer", "nope"], "unknown optimizer 'nope'; known: cma, ngopt, paper-es, random"),
        (["--backend", "gpu"], "unknown backend 'gpu'"),
        (["--env-kwargs", "{bad json"], "--env-kwargs is not valid JSON"),
        (["--env-kwargs", "[1, 2]"], "--env-kwargs must be a JSON object"),
        (["--env-kwargs", "lava"], "--env-kwargs 'lava' is neither a preset (flat, robust, rough"),
        (["--env-kwargs", '{"preset": "lava"}'], "unknown preset 'lava'; known: flat, robust"),
        (["--env-kwargs", '{"terrain": "lava"}'], "bad env kwargs"),
        (["--env-kwargs", '{"no_such_kwarg": 1}'], "bad env kwargs"),
        (["--options", '{"mu": "many"}'], "option mu must be an integer, got 'many'"),
        (["--options", '{"nope": 1}'], "unknown option(s) nope"),
        (["--options", "[1]"], "--options must be a JSON object"),
        (["--budget", "0"], "--budget must be >= 1"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--budget", "ten"], "invalid int value"),
        (["--env-kwargs", "@/no/such/file.json"], "cannot read"),
        (["--seeds-per-candidate", "0"], "seeds per candidate must be a positive integer"),
        (
            ["--optimizer", "random", "--seeds-per-candidate", "3", "--budget", "2"],
            "budget 2 episodes is less than 3 seeds per candidate",
        ),
        (["--holdout", "-1"], "holdout must be an integer >= 0"),
        (["--holdout-every", "0"], "holdout every must be a positive integer"),
        # paper-es's default generation is mu + lam = 80 candidates
        (["--budget", "50"], "fewer than one generation of paper-es (80)"),
        (
            ["--budget", "100", "--seeds-per-candidate", "2"],
            "gives 50 candidates, fewer than one generation of paper-es (80)",
        ),
        (["--optimizer", "cma", "--budget", "5"], "fewer than one generation of cma (12)"),
    ],
)
def test_optimize_bad_input_exit_2_nothing_written(capsys, tmp_path, argv, message):
    out = tmp_path / "run"
    line = _error(capsys, ["optimize", "--out", str(out), "--no-progress", *argv])
    assert message in line
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_optimize_refuses_non_empty_out_and_bad_resume(capsys, tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    line = _error(
        capsys, ["optimize", "--optimizer", "random", "--out", str(tmp_path), "--budget", "2"]
    )
    assert "not empty" in line and "--resume" in line
    assert "not found" in _error(capsys, ["optimize", "--resume", str(tmp_path / "missing")])
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text("{not json")
    assert "corrupt" in _error(capsys, ["optimize", "--resume", str(bad)])
    assert "not both" in _error(capsys, ["optimize", "--resume", str(bad), "--out", "x"])
    old = tmp_path / "old"
    old.mkdir()
    (old / "config.json").write_text('{"format": 1, "optimizer": "random"}')
    assert "not a nao-walk run config" in _error(capsys, ["optimize", "--resume", str(old)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad", "keep.txt", "old"]
    assert [p.name for p in bad.iterdir()] == ["config.json"]
    assert [p.name for p in old.iterdir()] == ["config.json"]


def test_unknown_subcommand_and_replay_evaluate_bad_files(capsys, tmp_path):
    _error(capsys, ["fly"])
    line = _error(capsys, ["replay", str(tmp_path / "best.json"), "--gif", "a"])
    names = "default, fast, rough, rough-ext, default-v0, fast-v0, rough-v0, rough-ext-v0"
    assert line.endswith(f"best.json: no such file or run folder, and not a gait name ({names})")
    assert "no such file (the run has no result yet)" in _error(capsys, ["evaluate", str(tmp_path)])
    corrupt = tmp_path / "best.json"
    corrupt.write_text('{"normalized": [1, 2]}')
    assert "corrupt" in _error(capsys, ["evaluate", str(corrupt)])
    corrupt.write_text("\x00\x01garbage")
    assert "corrupt" in _error(capsys, ["replay", str(corrupt), "--gif", str(tmp_path / "a.gif")])
    assert "--episodes must be >= 1" in _error(capsys, ["evaluate", "default", "--episodes", "0"])
    assert "unknown backend" in _error(capsys, ["evaluate", "default", "--backend", "gpu"])
    assert "bad env kwargs" in _error(
        capsys, ["evaluate", "default", "--env-kwargs", '{"terrain": "lava"}']
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.json"]


def test_an_unknown_gait_names_the_gaits(capsys):
    import nao_walk_env

    line = _error(capsys, ["evaluate", "nosuch-gait"])
    names = ", ".join(nao_walk_env.GAITS)
    assert line == (
        f"nao-walk: error: nosuch-gait: no such file or run folder, and not a gait name ({names})"
    )
    assert "and not a gait name (default, " in _error(capsys, ["card", "default", "nosuch-gait"])


def test_version_from_the_package_metadata(capsys):
    import configparser
    from importlib import metadata

    assert main(["--version"]) == 0
    cfg = configparser.ConfigParser()
    cfg.read(REPO / "setup.cfg")
    assert capsys.readouterr().out == f"nao-walk {metadata.version('nao-walk')}\n"
    assert metadata.version("nao-walk") == cfg["metadata"]["version"]


@pytest.mark.parametrize(
    "command",
    [[], ["optimize"], ["compare"], ["report"], ["optimizers"], ["replay"], ["evaluate"]]
    + [["card"], ["tally"]],
)
def test_help_is_plain_text_and_describes_the_command(capsys, command):
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: nao-walk {command[0] if command else ''}".rstrip())
    description = out.split("\n\n")[1]
    assert len(description) > 30, out
    for markup in ("``", ":func:", ":mod:", ":data:", ":class:", "GAITS)"):
        assert markup not in out, (markup, out)


def test_tally_is_a_subcommand(capsys, tmp_path):
    """``nao-walk tally`` is :mod:`nao_walk_runs.tally`'s parser and function."""
    assert main(["tally", "--policy", "a"]) == 2
    assert error_lines(capsys.readouterr().err) == [
        "nao-walk tally: error: --policy takes a name and at least one file"
    ]
    assert "the following arguments are required: --policy" in _error(capsys, ["tally"])


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "run"
    rc = main(
        [
            "optimize",
            "--optimizer",
            "random",
            "--options",
            '{"batch_size": 3}',
            "--budget",
            "6",
            "--backend",
            "serial",
            "--holdout",
            "2",
            "--env-kwargs",
            SHORT_JSON,
            "--seed",
            "4",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    return out


def test_optimize_prints_result_and_resume_of_finished_run_is_a_no_op(tiny_run, capsys):
    before = (tiny_run / "trials.jsonl").read_text()
    hold = (tiny_run / "holdout.jsonl").read_text()
    assert main(["optimize", "--resume", str(tiny_run), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"run folder: {tiny_run}" in out
    assert "episodes: 6 of 6 (6 candidates x 1 seeds)" in out
    assert "held-out (2 seeds no search used): " in out and "without a fall" in out
    assert "; judged on pybullet" in out
    assert (tiny_run / "trials.jsonl").read_text() == before
    assert (tiny_run / "holdout.jsonl").read_text() == hold
    events = (tiny_run / "events.jsonl").read_text()
    line = _error(capsys, ["optimize", "--resume", str(tiny_run), "--backend", "gpu"])
    assert "unknown backend 'gpu'" in line
    assert (tiny_run / "events.jsonl").read_text() == events


def test_evaluate_reproduces_the_runs_holdout_and_takes_overrides(tiny_run, capsys, tmp_path):
    best = json.loads((tiny_run / "best.json").read_text())
    js = tmp_path / "eval.json"
    # the run's held-out evaluation, repeated: seed 0, the run's env kwargs
    argv = ["evaluate", str(tiny_run / "best.json"), "--episodes", "2", "--backend", "serial"]
    assert main([*argv, "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert res["per_episode"] == best["holdout"]["per_episode"]
    assert res["distance_mean_m"] == best["holdout"]["distance_mean_m"]
    rc = main(
        [
            "evaluate",
            str(tiny_run / "best.json"),
            "--episodes",
            "3",
            "--seed",
            "1",
            "--workers",
            "2",
            "--env-kwargs",
            '{"reset_noise": 0.01}',
            "--json",
            str(js),
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "success rate (no fall)" in out and "distance:" in out and "speed:" in out
    assert "held-out seeds of --seed 1, judged on pybullet" in out
    res = json.loads(js.read_text())
    assert res["episodes"] == 3 and len(res["per_episode"]) == 3
    assert res["env_kwargs"] == {**SHORT, "reset_noise": 0.01}
    assert [e["reset_seed"] for e in res["per_episode"]] == [holdout_seed(1, j) for j in range(3)]
    assert 0.0 <= res["success_rate"] <= 1.0
    # a shipped gait by name
    assert main(["evaluate", "default", "--episodes", "1", "--backend", "serial"]) == 0
    assert "episodes 1" in capsys.readouterr().out


def test_replay_gif(tiny_run, capsys, tmp_path):
    import imageio.v3 as iio

    gif = tmp_path / "best.gif"
    assert main(["replay", str(tiny_run / "best.json"), "--gif", str(gif)]) == 0
    out = capsys.readouterr().out
    frames = iio.imread(gif, index=None)
    assert frames.ndim == 4 and frames.shape[0] >= 5
    assert f"wrote {gif} ({frames.shape[0]} frames" in out
    # default seed: the first held-out seed, so the run's first held-out episode
    first = json.loads((tiny_run / "best.json").read_text())["holdout"]["per_episode"][0]
    assert first["reset_seed"] == holdout_seed(0, 0)
    assert f"reward {first['reward']:.4f}," in out
    assert "give --gif" in _error(capsys, ["replay", str(tiny_run / "best.json")])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.gif"]


def test_replay_mp4(tiny_run, tmp_path):
    import imageio.v3 as iio

    mp4 = tmp_path / "best.mp4"
    assert main(["replay", str(tiny_run / "best.json"), "--mp4", str(mp4)]) == 0
    frames = iio.imread(mp4, index=None)
    assert frames.ndim == 4 and frames.shape[0] >= 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.mp4"]


@pytest.mark.slow
def test_outside_plugin_registered_through_entry_point(tmp_path):
    env = {"PYTHONPATH": PLUGINS}
    listing = run_cli("optimizers", env=env)
    assert listing.returncode == 0, listing.stderr
    assert "demo-hill" in listing.stdout and "nao_walk_demo_plugin:HillClimb" in listing.stdout
    out = tmp_path / "plugin-run"
    r = run_cli(
        "optimize",
        "--optimizer",
        "demo-hill",
        "--budget",
        "5",
        "--workers",
        "2",
        "--holdout",
        "2",
        "--env-kwargs",
        SHORT_JSON,
        "--out",
        str(out),
        "--no-progress",
        env=env,
    )
    assert r.returncode == 0, r.stderr
    assert len((out / "trials.jsonl").read_text().splitlines()) == 5
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["optimizer"] == "demo-hill" and cfg["options"] == {"sigma": 0.2}
    assert json.loads((out / "status.json").read_text())["complete"]
    # without the plugin on the path, the name is unknown (exit 2, one line)
    r = run_cli("optimize", "--optimizer", "demo-hill", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and len(error_lines(r.stderr)) == 1
    assert "unknown optimizer 'demo-hill'" in r.stderr
    assert not (tmp_path / "x").exists()


def test_optimize_starts_from_x0_a_gait_or_a_runs_best(tmp_path, capsys):
    import nao_walk_env

    start = [0.1] * 17
    (tmp_path / "start.json").write_text(json.dumps({"normalized": start}))
    run = tmp_path / "run"
    argv = ["optimize", "--optimizer", "cma", "--budget", "12", "--backend", "serial"]
    argv += ["--holdout", "0", "--env-kwargs", SHORT_JSON, "--no-progress"]
    assert main([*argv, "--x0", str(tmp_path / "start.json"), "--out", str(run)]) == 0
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["x0"] == start
    # resume rebuilds the optimizer from the recorded start, not from the default gait
    assert main(["optimize", "--resume", str(run), "--no-progress"]) == 0
    assert main([*argv, "--x0", "default", "--out", str(tmp_path / "run2")]) == 0
    cfg2 = json.loads((tmp_path / "run2" / "config.json").read_text())
    # on NaoWalk-v0 (the run machinery's default env) the name means default-v0
    assert cfg2["x0"] == [float(v) for v in nao_walk_env.GAITS["default-v0"]]
    capsys.readouterr()
    (tmp_path / "bad.json").write_text(json.dumps({"normalized": [2.0] * 17}))
    bad = [*argv, "--x0", str(tmp_path / "bad.json"), "--out", str(tmp_path / "r3")]
    line = _error(capsys, bad)
    assert "start point must be 17 finite numbers in [-1, 1]" in line
    assert not (tmp_path / "r3").exists()
    line = _error(capsys, [*argv, "--x0", "nope", "--out", str(tmp_path / "r4")])
    assert "nope: no such file or run folder, and not a gait name (default, fast," in line


def test_evaluate_judges_a_gait_on_the_env_its_run_trained_on(tmp_path):
    import gymnasium as gym

    import nao_walk_env

    x = [float(v) for v in nao_walk_env.DEFAULT_ACTION]
    kw = {**SHORT, "engine": "mujoco"}
    best = tmp_path / "best.json"
    best.write_text(json.dumps({"normalized": x, "env_kwargs": kw, "env_id": "NaoWalk-v1"}))
    js = tmp_path / "eval.json"
    argv = ["evaluate", str(best), "--episodes", "1", "--backend", "serial", "--json", str(js)]
    assert main(argv) == 0
    res = json.loads(js.read_text())
    assert res["env_id"] == "NaoWalk-v1"
    got = {}
    for v in ("v0", "v1"):
        env = gym.make(f"nao_walk_env:NaoWalk-{v}", **kw)
        env.reset(seed=holdout_seed(0, 0))
        got[v] = env.step(nao_walk_env.DEFAULT_ACTION)[4]["forward_distance_m"]
        env.close()
    assert got["v0"] != got["v1"]  # so the check below tells the versions apart
    assert res["per_episode"][0]["forward_distance_m"] == got["v1"]


def test_optimize_on_v1_records_the_env_and_its_trials_are_v1s(tmp_path):
    import gymnasium as gym

    run = tmp_path / "run"
    argv = ["optimize", "--optimizer", "random", "--budget", "2", "--backend", "serial"]
    argv += ["--holdout", "1", "--env-kwargs", SHORT_JSON, "--no-progress", "--out", str(run)]
    assert main([*argv, "--env-id", "NaoWalk-v1"]) == 0
    cfg = json.loads((run / "config.json").read_text())
    best = json.loads((run / "best.json").read_text())
    assert cfg["env_id"] == best["env_id"] == "nao_walk_env:NaoWalk-v1"
    hold = best["holdout"]["per_episode"][0]
    env = gym.make("nao_walk_env:NaoWalk-v1", **SHORT)
    env.reset(seed=hold["reset_seed"])
    info = env.step(np.asarray(best["normalized"], dtype=np.float32))[4]
    env.close()
    assert info["forward_distance_m"] == hold["forward_distance_m"]
