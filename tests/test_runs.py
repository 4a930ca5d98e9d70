"""Run folders on the real env: files, trial log, checkpoint, resume after a real SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import REPO, SHORT, read_best, read_trials

from nao_walk_runs.driver import (
    BEST,
    CHECKPOINT,
    CONFIG,
    CURVE,
    PARTIAL,
    SUMMARY,
    TRIALS,
    RunError,
    build_config,
    run_optimization,
)

PES = {"mu": 3, "lam": 4, "init_distance": -1.0, "init_batch": 5}


def test_run_folder_contents(tmp_path):
    cfg = build_config("paper-es", PES, 13, 3, SHORT, backend="serial", workers=1)
    out = tmp_path / "run"
    res = run_optimization(out, cfg, progress=False)
    assert res["trials"] == 13
    assert {p.name for p in out.iterdir()} >= {CONFIG, TRIALS, CHECKPOINT, BEST, CURVE, SUMMARY}
    assert not (out / PARTIAL).exists()
    config = json.loads((out / CONFIG).read_text())
    assert config["optimizer"] == "paper-es" and config["seed"] == 3 and config["budget"] == 13
    assert config["options"]["crossover_rate"] == 0.05  # defaults are stored too
    assert config["env_kwargs"] == SHORT and config["env_id"] == "nao_walk_env:NaoWalk-v0"
    assert config["versions"]["numpy"] and config["versions"]["cma"]
    trials = read_trials(out, drop=())
    assert [t["trial"] for t in trials] == list(range(13))
    t = trials[0]
    for key in (
        "generation",
        "candidate",
        "reset_seed",
        "normalized",
        "physical",
        "reward",
        "fitness",
        "info",
        "origin",
    ):
        assert key in t
    assert len(t["normalized"]) == 17 and len(t["physical"]) == 17
    assert "wall_time_s" in t["info"] and "forward_distance_m" in t["info"]
    best = json.loads((out / BEST).read_text())
    assert best["trial"] in range(13) and len(best["normalized"]) == 17
    assert best["env_kwargs"] == SHORT
    ck = json.loads((out / CHECKPOINT).read_text())
    assert ck["trials_committed"] == 13 and ck["state"]["init_draws"] == 5
    assert (out / CURVE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = (out / SUMMARY).read_text()
    assert "## Best trial" in summary and "initial random draws" in summary


def test_refuses_non_empty_folder(tmp_path):
    (tmp_path / "x").write_text("keep me")
    cfg = build_config("random", None, 4, 0, SHORT, backend="serial")
    with pytest.raises(RunError, match="not empty"):
        run_optimization(tmp_path, cfg, progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["x"]


def test_resume_repairs_torn_lines_and_rejects_foreign_logs(tmp_path):
    cfg = build_config("random", {"batch_size": 3}, 9, 5, SHORT, backend="serial")
    ref = tmp_path / "ref"
    run_optimization(ref, cfg, progress=False)
    run = tmp_path / "run"
    run.mkdir()
    for name in (CONFIG, TRIALS):
        (run / name).write_text((ref / name).read_text())
    lines = (run / TRIALS).read_text().splitlines(keepends=True)
    (run / TRIALS).write_text("".join(lines[:4]) + lines[4][:40])  # kill mid-commit
    (run / PARTIAL).write_text(lines[5][:-30])  # kill mid-journal
    run_optimization(run, resume=True, progress=False)
    assert read_trials(run) == read_trials(ref)
    assert read_best(run) == read_best(ref)
    # a checkpoint that the replay does not reproduce is refused
    ck_text = (run / CHECKPOINT).read_text()
    ck = json.loads(ck_text)
    ck["state"]["best_fitness"] += 1.0
    (run / CHECKPOINT).write_text(json.dumps(ck))
    with pytest.raises(RunError, match="differs from checkpoint.json"):
        run_optimization(run, resume=True, progress=False)
    (run / CHECKPOINT).write_text(ck_text)
    # a log from another seed must not be silently continued
    bad = json.loads((run / CONFIG).read_text())
    bad["seed"] = 6
    (run / CONFIG).write_text(json.dumps(bad))
    with pytest.raises(RunError, match="differs from the logged one"):
        run_optimization(run, resume=True, progress=False)


def _count_lines(run) -> int:
    n = 0
    for name in (TRIALS, PARTIAL):
        p = run / name
        if p.exists():
            n += p.read_bytes().count(b"\n")
    return n


def _finished_trials(run) -> set[int]:
    """Indices of the trials written completely (newline-terminated) to the log or journal."""
    done = set()
    for name in (TRIALS, PARTIAL):
        p = run / name
        if p.exists():
            for line in p.read_text().split("\n")[:-1]:
                if line.strip():
                    done.add(json.loads(line)["trial"])
    return done


def _start(args):
    return subprocess.Popen(
        [sys.executable, "-m", "nao_walk_runs.cli", "optimize", *args, "--no-progress"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["process", "serial"])
def test_resume_after_sigkill_loses_nothing_and_matches_uninterrupted(tmp_path, backend):
    env = json.dumps({"trial_seconds": 0.6})
    common = [
        "--optimizer",
        "paper-es",
        "--options",
        json.dumps(PES),
        "--budget",
        "33",
        "--seed",
        "9",
        "--env-kwargs",
        env,
    ]
    ref = tmp_path / "ref"
    cfg = build_config("paper-es", PES, 33, 9, json.loads(env), backend="serial")
    run_optimization(ref, cfg, progress=False)

    run = tmp_path / "run"
    kills = 0
    finished: list[set[int]] = []
    proc = _start([*common, "--backend", backend, "--workers", "2", "--out", str(run)])
    for target in (2, 9, 17, 26):  # inside the initial draws, mid-generation, ...
        deadline = time.time() + 60
        while _count_lines(run) < target and proc.poll() is None and time.time() < deadline:
            time.sleep(0.005)
        if proc.poll() is not None:
            break
        os.kill(proc.pid, signal.SIGKILL)  # a real kill, no clean-up
        proc.wait()
        kills += 1
        finished.append(_finished_trials(run))
        proc = _start(["--resume", str(run)])
    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
    assert kills >= 3
    assert read_trials(run) == read_trials(ref)
    assert read_best(run) == read_best(ref)
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()]
    resumed = [e for e in events if e["kind"] == "resumed"]
    assert len(resumed) == kills
    # every trial finished before a kill was reused by the resume, none was run again
    for e, done in zip(resumed, finished, strict=True):
        assert e["trials_committed"] + e["journaled"] == len(done)
