"""Run folders on the real env: files, K seeds per candidate, held-out evaluation, trial
log, checkpoint, resume (torn lines, foreign logs, a real SIGKILL)."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest
from conftest import (
    SHORT,
    assert_same_log,
    read_best,
    read_holdout,
    read_jsonl,
    read_trials,
    run_cli,
    start_cli,
)

from nao_walk_runs.cli import main
from nao_walk_runs.driver import prepare_config, run_optimization
from nao_walk_runs.run_summary import holdout_line
from nao_walk_runs.runfolder import (
    BEST,
    CHECKPOINT,
    CONFIG,
    CURVE,
    EVENTS,
    HOLDOUT,
    PARTIAL,
    STATUS,
    SUMMARY,
    TRIALS,
    RunError,
    build_config,
)
from nao_walk_runs.task import WalkTask, holdout_seed, train_seed

#: A tiny paper-es: 5 initial draws (any distance), then generations of 4.
PES = {"mu": 3, "lam": 4, "init_threshold": None, "init_batch": 5}
PNG = b"\x89PNG\r\n\x1a\n"


def _config(optimizer, options, budget, seed, env=SHORT, **kw):
    kw.setdefault("backend", "serial")
    kw.setdefault("workers", 1)
    kw.setdefault("holdout", 0)
    return prepare_config(optimizer, options, budget, seed, env, **kw)


def test_run_folder_contents(tmp_path):
    cfg = _config("paper-es", PES, 13, 3, holdout=2)
    out = tmp_path / "run"
    res = run_optimization(out, cfg, progress=False)
    assert res["trials"] == 13 and res["episodes"] == 13
    names = {p.name for p in out.iterdir()}
    assert names >= {CONFIG, TRIALS, CHECKPOINT, HOLDOUT, BEST, STATUS, CURVE, SUMMARY, ".lock"}
    assert not (out / PARTIAL).exists()
    config = json.loads((out / CONFIG).read_text())
    assert config["format"] == 2
    assert config["optimizer"] == "paper-es" and config["seed"] == 3 and config["budget"] == 13
    assert config["options"]["crossover_rate"] == 0.05  # defaults are stored too
    assert config["options"]["init_threshold"] is None  # the user's null beats the task's 0.3
    assert config["env_kwargs"] == SHORT and config["env_id"] == "nao_walk_env:NaoWalk-v0"
    assert config["engine"] == "pybullet"  # resolved: the env's default ran
    assert config["seeds_per_candidate"] == 1 and config["dim"] == 17
    assert config["bounds"] == [-1.0, 1.0] and len(config["x0"]) == 17
    assert len(config["param_names"]) == 17
    assert (config["holdout"], config["holdout_every"], config["holdout_seed"]) == (2, None, 0)
    assert config["backend"] == "serial" and config["workers"] == 1
    assert config["versions"]["numpy"] and config["versions"]["cma"]
    assert "mujoco" in config["versions"]  # None when not installed
    trials = read_trials(out)
    assert [t["trial"] for t in trials] == list(range(13))
    assert [t["generation"] for t in trials] == [0] * 5 + [1] * 4 + [2] * 4
    assert [t["candidate"] for t in trials] == [0, 1, 2, 3, 4] + [0, 1, 2, 3] * 2
    t = trials[0]
    assert set(t) == {
        "trial",
        "generation",
        "candidate",
        "normalized",
        "physical",
        "value",
        "metrics",
        "fitness",
        "origin",
        "episodes",
    }
    assert len(t["normalized"]) == 17 and len(t["physical"]) == 17
    assert set(t["metrics"]) == {"distance", "penalty"}
    (e,) = t["episodes"]
    assert set(e) == {"k", "reset_seed", "reward", "info"}
    assert e["k"] == 0 and e["reset_seed"] == train_seed(3, 0, 0)
    assert "forward_distance_m" in e["info"] and "reward_drift" in e["info"]
    assert t["value"] == e["reward"] and t["metrics"]["distance"] == e["info"]["forward_distance_m"]
    best = json.loads((out / BEST).read_text())
    assert len(best["normalized"]) == 17 and best["env_kwargs"] == SHORT
    assert best["holdout"]["episodes"] == 2 and best["holdout"]["final"] is True
    assert best["best_trial"]["trial"] == max(trials, key=lambda r: r["fitness"])["trial"]
    ck = json.loads((out / CHECKPOINT).read_text())
    assert ck["trials_committed"] == 13 and ck["state"]["init_draws"] == 5
    st = json.loads((out / STATUS).read_text())
    assert st["complete"] and st["episodes"] == 13 and st["trials"] == 13
    assert (out / CURVE).read_bytes()[:8] == PNG
    summary = (out / SUMMARY).read_text()
    assert "initial random draws" in summary and "## Recommended parameters" in summary
    assert summary.count("training episodes that fell") == 1


def test_refuses_non_empty_folder(tmp_path):
    (tmp_path / "x").write_text("keep me")
    cfg = _config("random", None, 4, 0)
    with pytest.raises(RunError, match="not empty"):
        run_optimization(tmp_path, cfg, progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["x"]


def test_resume_repairs_torn_lines_and_rejects_foreign_logs(tmp_path):
    # K = 2: the journal holds single episodes (trial, k)
    cfg = _config("random", {"batch_size": 3}, 18, 5, seeds_per_candidate=2, holdout=2,
                  holdout_every=6)  # fmt: skip
    ref = tmp_path / "ref"
    run_optimization(ref, cfg, progress=False)
    assert len(read_trials(ref)) == 9
    run = tmp_path / "run"
    run.mkdir()
    (run / CONFIG).write_text((ref / CONFIG).read_text())
    lines = (ref / TRIALS).read_text().splitlines(keepends=True)
    (run / TRIALS).write_text("".join(lines[:4]) + lines[4][:40])  # kill mid-commit
    t5 = json.loads(lines[5])
    journal = [{"trial": 5, "normalized": t5["normalized"], **e} for e in t5["episodes"]]
    text = [json.dumps(j) + "\n" for j in journal]
    (run / PARTIAL).write_text(text[0] + text[1][:-30])  # kill mid-journal
    hold = (ref / HOLDOUT).read_text().splitlines(keepends=True)
    (run / HOLDOUT).write_text(hold[0] + hold[1][:25])  # torn held-out line
    run_optimization(run, resume=True, progress=False)
    assert_same_log(run / TRIALS, ref / TRIALS)
    assert_same_log(run / HOLDOUT, ref / HOLDOUT)
    assert read_best(run) == read_best(ref)
    (ev,) = [e for e in read_jsonl(run / EVENTS) if e["kind"] == "resumed"]
    # trials 0-2 replayed; trial 3 (committed, its generation not) and trial 5's k=0 reused
    assert ev["trials_committed"] == 3 and ev["journaled_episodes"] == 3
    # killed between a commit and clearing the journal: the journal still holds the episodes
    # of the committed generation; they are not reused twice nor kept in the journal
    late = tmp_path / "late"
    late.mkdir()
    (late / CONFIG).write_text((ref / CONFIG).read_text())
    (late / TRIALS).write_text("".join(lines[:6]))
    told = [json.loads(x) for x in lines[3:6]]
    stale = [{"trial": r["trial"], "normalized": r["normalized"], **e} for r in told
             for e in r["episodes"]]  # fmt: skip
    (late / PARTIAL).write_text("".join(json.dumps(j) + "\n" for j in stale))
    run_optimization(late, resume=True, progress=False)
    assert_same_log(late / TRIALS, ref / TRIALS)
    (ev,) = [e for e in read_jsonl(late / EVENTS) if e["kind"] == "resumed"]
    assert ev["trials_committed"] == 6 and ev["journaled_episodes"] == 0
    # a checkpoint that the replay does not reproduce is refused
    ck_text = (run / CHECKPOINT).read_text()
    ck = json.loads(ck_text)
    ck["state"]["best_loss"] += 1.0
    (run / CHECKPOINT).write_text(json.dumps(ck))
    with pytest.raises(RunError, match="differs from checkpoint.json"):
        run_optimization(run, resume=True, progress=False)
    (run / CHECKPOINT).write_text(ck_text)
    # a log from another seed must not be silently continued
    good = (run / CONFIG).read_text()
    bad = json.loads(good)
    bad["seed"] = 6
    (run / CONFIG).write_text(json.dumps(bad))
    with pytest.raises(RunError, match="differs from the logged one"):
        run_optimization(run, resume=True, progress=False)
    # nor one whose told values were edited (replayed fitness differs)
    (run / CONFIG).write_text(good)
    recs = [json.loads(x) for x in (run / TRIALS).read_text().splitlines()]
    recs[1]["value"] += 1.0
    (run / TRIALS).write_text("".join(json.dumps(r) + "\n" for r in recs))
    with pytest.raises(RunError, match="cannot resume"):
        run_optimization(run, resume=True, progress=False)


@pytest.mark.slow
def test_k_seeds_per_candidate_spend_exactly_the_budget_on_any_backend(tmp_path):
    opts = {"popsize": 4}
    ref = tmp_path / "cli"
    r = run_cli(
        "optimize", "--optimizer", "cma", "--options", json.dumps(opts),
        "--seeds-per-candidate", "2", "--budget", "16", "--seed", "7", "--holdout", "0",
        "--backend", "serial", "--env-kwargs", json.dumps(SHORT), "--out", str(ref),
        "--no-progress",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "episodes: 16 of 16 (8 candidates x 2 seeds)" in r.stdout
    trials = read_trials(ref)
    task = WalkTask(SHORT, seeds_per_candidate=2)
    assert len(trials) == 8  # B / K trials
    assert sum(len(t["episodes"]) for t in trials) == 16  # exactly B episodes
    for t in trials:
        eps = t["episodes"]
        assert [e["k"] for e in eps] == [0, 1]
        assert [e["reset_seed"] for e in eps] == [train_seed(7, t["trial"], k) for k in (0, 1)]
        assert eps[0]["reward"] != eps[1]["reward"]  # two different reset seeds
        assert t["value"] == float(np.mean([e["reward"] for e in eps]))
        assert t["metrics"] == task.result([(e["reward"], e["info"]) for e in eps]).metrics
    st = json.loads((ref / STATUS).read_text())
    assert st["episodes"] == 16 and st["trials"] == 8 and st["complete"]
    cfg = json.loads((ref / CONFIG).read_text())
    assert cfg["seeds_per_candidate"] == 2 and cfg["budget"] == 16
    # the same run on the process backend, 1 and 2 workers: the same log, byte for byte
    for workers in (1, 2):
        c = _config("cma", opts, 16, 7, seeds_per_candidate=2, backend="process",
                    workers=workers)  # fmt: skip
        out = tmp_path / f"process{workers}"
        run_optimization(out, c, progress=False)
        assert_same_log(out / TRIALS, ref / TRIALS)
        assert read_best(out) == read_best(ref)
    # a budget that K does not divide: floor(B / K) candidates, never more than B episodes
    c = _config("random", {"batch_size": 2}, 7, 1, seeds_per_candidate=3)
    out = tmp_path / "odd"
    run_optimization(out, c, progress=False)
    assert [len(t["episodes"]) for t in read_trials(out)] == [3, 3]


def test_holdout_evaluations_at_due_points_apart_from_the_budget(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        ["optimize", "--optimizer", "random", "--options", '{"batch_size": 6}', "--budget", "24",
         "--holdout", "4", "--holdout-every", "8", "--backend", "serial", "--seed", "2",
         "--env-kwargs", json.dumps(SHORT), "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert rc == 0
    stdout = capsys.readouterr().out
    trials = read_trials(out)
    assert len(trials) == 24 and sum(len(t["episodes"]) for t in trials) == 24  # the budget
    st = json.loads((out / STATUS).read_text())
    assert st["episodes"] == 24 and st["holdout_evaluations"] == 4
    hold = read_holdout(out)
    # generations end at 6, 12, 18, 24 episodes: due 8 is run at 12, 16 at 18, 24 at 24
    assert [h["due"] for h in hold] == [8, 16, 24, "final"]
    assert [h["at_episodes"] for h in hold] == [12, 18, 24, 24]
    assert [h["covers"] for h in hold] == [[8], [16], [24], ["final"]]
    assert [h["final"] for h in hold] == [False, False, False, True]
    train = {e["reset_seed"] for t in trials for e in t["episodes"]}
    for h in hold:
        seeds = [e["reset_seed"] for e in h["per_episode"]]
        assert seeds == [holdout_seed(0, j) for j in range(4)]
        assert not train & set(seeds)
        assert h["episodes"] == 4 and h["holdout_seed"] == 0
        # the recommendation of random search: the best trial so far
        done = trials[: h["at_trials"]]
        assert h["normalized"] == max(done, key=lambda t: t["fitness"])["normalized"]
        assert h["distance_mean_m"] == pytest.approx(
            np.mean([e["forward_distance_m"] for e in h["per_episode"]]), rel=1e-12
        )
    # the final evaluation at 24 episodes is the one due at 24 (same recommendation)
    assert {k: v for k, v in hold[3].items() if k not in ("due", "covers", "final")} == {
        k: v for k, v in hold[2].items() if k not in ("due", "covers", "final")
    }
    best = read_best(out)
    last = hold[-1]
    assert best["normalized"] == last["normalized"] and best["physical"] == last["physical"]
    assert best["holdout"] == {k: v for k, v in last.items() if k not in ("normalized", "physical")}
    summary = (out / SUMMARY).read_text().splitlines()
    assert summary[0] == "# Run summary: random"
    assert summary[2].startswith("**Result (held-out, 4 reset seeds no search used, after 24 ")
    assert holdout_line(last) in summary[2]
    assert f"held-out (4 seeds no search used): {holdout_line(last)}" in stdout
    assert (out / CURVE).read_bytes()[:8] == PNG


def test_holdout_seed_and_no_holdout(tmp_path):
    out = tmp_path / "seed3"
    c = _config("random", {"batch_size": 4}, 8, 0, seeds_per_candidate=2, holdout=2,
                holdout_seed=3)  # fmt: skip
    run_optimization(out, c, progress=False)
    (h,) = read_holdout(out)  # at the end only
    assert [e["reset_seed"] for e in h["per_episode"]] == [holdout_seed(3, 0), holdout_seed(3, 1)]
    assert h["due"] == "final" and h["at_episodes"] == 8 and h["at_trials"] == 4
    out = tmp_path / "none"
    run_optimization(out, _config("random", {"batch_size": 4}, 8, 0), progress=False)
    assert not (out / HOLDOUT).exists()
    assert read_best(out)["holdout"] is None
    assert "**No held-out evaluation**" in (out / SUMMARY).read_text().splitlines()[2]
    assert (out / CURVE).read_bytes()[:8] == PNG


def _finished(run) -> set:
    """Episodes (trial, k) written completely (newline-terminated) to the log or journal."""
    logged, journal = set(), set()
    p = run / TRIALS
    if p.exists():
        for line in p.read_text().split("\n")[:-1]:
            if line.strip():
                r = json.loads(line)
                logged |= {(r["trial"], e["k"]) for e in r["episodes"]}
    p = run / PARTIAL
    if p.exists():
        for line in p.read_text().split("\n")[:-1]:
            if line.strip():
                e = json.loads(line)
                journal.add((e["trial"], e["k"]))
    return logged | journal


def _resumes(run) -> int:
    p = run / EVENTS
    return p.read_text().count('"kind": "resumed"') if p.exists() else 0


def _wait(proc, run, kills: int, target: int) -> None:
    """Until the session has restored (a resumed event per kill) and ``target`` episodes
    are finished, or the process ended."""
    deadline = time.time() + 60
    while proc.poll() is None and time.time() < deadline:
        if _resumes(run) >= kills and len(_finished(run)) >= target:
            return
        time.sleep(0.005)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["process", "serial"])
def test_resume_after_sigkill_loses_nothing_and_matches_uninterrupted(tmp_path, backend):
    k, budget = 2, 34  # 17 trials: 5 initial draws, then generations of 4
    hold = {"holdout": 4, "holdout_every": 8}
    ref = tmp_path / "ref"
    run_optimization(ref, _config("paper-es", PES, budget, 9, seeds_per_candidate=k, **hold),
                     progress=False)  # fmt: skip
    run = tmp_path / "run"
    kills = 0
    finished: list[set] = []
    proc = start_cli(
        "optimize", "--optimizer", "paper-es", "--options", json.dumps(PES),
        "--budget", str(budget), "--seed", "9", "--seeds-per-candidate", str(k),
        "--holdout", "4", "--holdout-every", "8", "--env-kwargs", json.dumps(SHORT),
        "--backend", backend, "--workers", "2", "--out", str(run), "--no-progress",
    )  # fmt: skip
    for target in (3, 11, 19, 27):  # inside the initial draws, mid-generation, ...
        _wait(proc, run, kills, target)
        if proc.poll() is not None:
            break
        os.kill(proc.pid, signal.SIGKILL)  # a real kill, no clean-up
        proc.wait()
        kills += 1
        finished.append(_finished(run))
        proc = start_cli("optimize", "--resume", str(run), "--no-progress")
    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
    assert kills >= 3
    assert_same_log(run / TRIALS, ref / TRIALS)
    assert_same_log(run / HOLDOUT, ref / HOLDOUT)
    assert read_best(run) == read_best(ref)
    assert json.loads((run / STATUS).read_text())["episodes"] == budget
    resumed = [e for e in read_jsonl(run / "events.jsonl") if e["kind"] == "resumed"]
    assert len(resumed) == kills
    # every episode finished before a kill was reused by the resume, none was run again
    for e, done in zip(resumed, finished, strict=True):
        assert e["trials_committed"] * k + e["journaled_episodes"] == len(done), (e, len(done))


def test_build_config_is_shared_and_complete():
    task = WalkTask(SHORT, seeds_per_candidate=2)
    c = build_config("x", {"a": 1}, 10, 4, task.config(), holdout=3, holdout_every=5, algo="y")
    assert c["format"] == 2 and c["algo"] == "y" and c["budget"] == 10 and c["seed"] == 4
    assert c["seeds_per_candidate"] == 2 and c["holdout"] == 3 and c["holdout_every"] == 5
    assert set(task.config()) <= set(c)
    assert json.loads(json.dumps(c)) == c  # JSON as it is
