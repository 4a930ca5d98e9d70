"""A run that starts from a point keeps its start when the search does not beat it:
the start walked on the final held-out seeds, the rule, ``best.json``, ``summary.md``,
backend independence and a kill during the start's walk."""

from __future__ import annotations

import json
import math
import os
import signal
import time

import pytest
from conftest import SHORT, assert_same_log, read_best, read_holdout, read_trials, start_cli

from nao_walk_runs.driver import keeps_recommendation, prepare_config, run_optimization
from nao_walk_runs.run_summary import KEPT_START, holdout_line
from nao_walk_runs.runfolder import HOLDOUT, SUMMARY, TRIALS
from nao_walk_runs.task import WalkTask, holdout_seed

#: A CMA-ES that cannot improve in one generation: a step as wide as the box.
WILD = {"popsize": 4, "sigma0": 1.0}
#: A CMA-ES with the usual step, from the box centre (a gait that walks backwards).
TAME = {"popsize": 4, "sigma0": 0.3}
CENTRE = [0.0] * 17
HOLD = 4


def _run(out, options, budget, x0=None, **kw):
    kw.setdefault("backend", "serial")
    kw.setdefault("workers", 1)
    cfg = prepare_config("cma", options, budget, 0, SHORT, holdout=HOLD, x0=x0, **kw)
    return run_optimization(out, cfg, progress=False)


def _split(out):
    hold = read_holdout(out)
    starts = [h for h in hold if h.get("of") == "start"]
    return [h for h in hold if h.get("of") != "start"], starts


def _figures(h):
    return {k: v for k, v in h.items() if k not in ("normalized", "physical")}


def test_the_rule_is_falls_first_then_speed():
    start = {"episodes": 20, "falls": 1, "speed_mean_mps": 0.40}
    assert keeps_recommendation({"episodes": 20, "falls": 1, "speed_mean_mps": 0.40}, start)
    assert keeps_recommendation({"episodes": 20, "falls": 0, "speed_mean_mps": 0.41}, start)
    assert not keeps_recommendation({"episodes": 20, "falls": 2, "speed_mean_mps": 0.60}, start)
    assert not keeps_recommendation({"episodes": 20, "falls": 1, "speed_mean_mps": 0.39}, start)
    assert not keeps_recommendation({"episodes": 20, "falls": 1, "speed_mean_mps": math.nan}, start)
    # fewer falls win whatever the speed: a fall's speed is its speed until the fall
    assert keeps_recommendation({"episodes": 20, "falls": 0, "speed_mean_mps": 0.39}, start)
    t1_start = {"episodes": 20, "falls": 20, "speed_mean_mps": 0.389}
    assert keeps_recommendation({"episodes": 20, "falls": 2, "speed_mean_mps": 0.241}, t1_start)
    # a start that never falls (the Nao studies'): the rule is the speed at 20/20
    nao_start = {"episodes": 20, "falls": 0, "speed_mean_mps": 0.319}
    assert not keeps_recommendation({"episodes": 20, "falls": 1, "speed_mean_mps": 0.9}, nao_start)
    assert keeps_recommendation({"episodes": 20, "falls": 0, "speed_mean_mps": 0.32}, nao_start)


def test_a_search_that_does_not_beat_its_start_keeps_it(tmp_path):
    out = tmp_path / "run"
    best = _run(out, WILD, 4)["best"]
    hold, (start,) = _split(out)
    final = hold[-1]
    assert final["final"] and start["due"] == "start" and start["at_episodes"] is None
    # the same seeds, the same count, the start's parameters
    seeds = [holdout_seed(0, j) for j in range(HOLD)]
    assert [e["reset_seed"] for e in start["per_episode"]] == seeds
    assert [e["reset_seed"] for e in final["per_episode"]] == seeds
    x0 = WalkTask(SHORT).x0.tolist()
    assert start["normalized"] == x0 and final["normalized"] != x0
    assert not keeps_recommendation(final, start)  # what this test is about
    assert best["kept_start"] is True
    assert best["normalized"] == x0 and best["physical"] == start["physical"]
    assert best["holdout"] == _figures(start)
    assert best["recommendation"]["normalized"] == final["normalized"]
    assert best["recommendation"]["holdout"] == _figures(final)
    assert read_best(out) == best
    summary = (out / SUMMARY).read_text()
    assert KEPT_START in summary
    assert holdout_line(start) in summary.splitlines()[2]  # the headline is the start's
    assert holdout_line(final) in summary
    assert "## Recommended parameters (the start, kept" in summary


def test_a_search_that_beats_its_start_keeps_the_recommendation(tmp_path):
    out = tmp_path / "run"
    best = _run(out, TAME, 8, x0=CENTRE)["best"]
    hold, (start,) = _split(out)
    final = hold[-1]
    assert start["normalized"] == CENTRE
    assert keeps_recommendation(final, start)
    assert best["kept_start"] is False
    assert best["normalized"] == final["normalized"] and best["holdout"] == _figures(final)
    assert best["start"]["holdout"] == _figures(start)
    summary = (out / SUMMARY).read_text()
    assert KEPT_START not in summary
    assert holdout_line(final) in summary.splitlines()[2]
    assert f"The start on the same seeds: {holdout_line(start)}" in summary


def test_runs_from_random_draws_have_no_start_to_keep(tmp_path):
    out = tmp_path / "run"
    cfg = prepare_config("random", {"batch_size": 4}, 4, 0, SHORT, holdout=2, backend="serial",
                         workers=1)  # fmt: skip
    run_optimization(out, cfg, progress=False)
    hold, starts = _split(out)
    assert starts == [] and len(hold) == 1
    best = read_best(out)
    assert "kept_start" not in best and best["normalized"] == hold[-1]["normalized"]


def test_the_decision_is_the_same_on_any_backend(tmp_path):
    a, b = tmp_path / "serial", tmp_path / "process"
    _run(a, WILD, 4)
    _run(b, WILD, 4, backend="process", workers=2)
    assert_same_log(a / HOLDOUT, b / HOLDOUT)
    assert read_best(a) == read_best(b) and read_best(a)["kept_start"] is True


def _stable_summary(run) -> list[str]:
    """summary.md without the lines of one session (wall time, backend)."""
    skip = ("| wall time", "| backend |")
    return [x for x in (run / SUMMARY).read_text().splitlines() if not x.startswith(skip)]


def _in_start_walk(run) -> bool:
    """The final evaluation is logged and the start's is not (yet)."""
    p = run / HOLDOUT
    if not p.exists():
        return False
    lines = [json.loads(x) for x in p.read_text().split("\n")[:-1] if x.strip()]
    return any(h.get("final") for h in lines) and not any(h.get("of") == "start" for h in lines)


@pytest.mark.slow
def test_a_kill_during_the_starts_walk_resumes_to_the_same_result(tmp_path):
    hold = 16  # a walk long enough to be caught in
    args = ["--optimizer", "cma", "--options", json.dumps(WILD), "--budget", "4", "--seed", "0",
            "--holdout", str(hold), "--env-kwargs", json.dumps(SHORT), "--no-progress"]  # fmt: skip
    ref = tmp_path / "ref"
    cfg = prepare_config("cma", WILD, 4, 0, SHORT, holdout=hold, backend="process", workers=2)
    run_optimization(ref, cfg, progress=False)
    run = tmp_path / "run"
    proc = start_cli("optimize", *args, "--backend", "serial", "--out", str(run))
    deadline = time.time() + 60
    while proc.poll() is None and time.time() < deadline and not _in_start_walk(run):
        time.sleep(0.005)
    assert proc.poll() is None, "the run ended before its start was walked"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _in_start_walk(run)  # killed during the start's walk
    proc = start_cli("optimize", "--resume", str(run), "--no-progress")
    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
    assert_same_log(run / TRIALS, ref / TRIALS)
    assert_same_log(run / HOLDOUT, ref / HOLDOUT)
    assert read_best(run) == read_best(ref) and read_best(run)["kept_start"] is True
    assert _stable_summary(run) == _stable_summary(ref)
    assert len(read_trials(run)) == 4


def test_the_cli_says_the_start_is_kept(tmp_path, capsys):
    from nao_walk_runs.cli import main

    out = tmp_path / "run"
    rc = main(["optimize", "--optimizer", "cma", "--options", json.dumps(WILD), "--budget", "4",
               "--holdout", str(HOLD), "--backend", "serial", "--seed", "0",
               "--env-kwargs", json.dumps(SHORT), "--out", str(out), "--no-progress"])  # fmt: skip
    assert rc == 0
    stdout = capsys.readouterr().out
    best = read_best(out)
    assert best["kept_start"] is True
    assert f"held-out ({HOLD} seeds no search used): {holdout_line(best['holdout'])}" in stdout
    assert KEPT_START in stdout
