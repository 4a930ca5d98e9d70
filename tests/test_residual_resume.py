"""ARS runs of the per-cycle driver resume after a kill at any point, and extend to a larger
budget, bit for bit.

A run is killed (``os._exit``, no clean-up, as ``kill -9``) right after a given
trial was logged, in a child process; ``--resume`` then finishes it, and its
run folder must be the uninterrupted run's: the same trials, held-out
evaluations, policy and best record. A corrupt checkpoint is one clear error
that changes nothing; SAC runs refuse to resume (PPO's: tests/test_ppo_resume.py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import REPO, cli_env, error_lines, same_residual_run

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from baselines.sb3_residual import (  # noqa: E402
    CHECKPOINT_PT,
    main,
    prepare_residual_config,
    read_checkpoint,
    resume_residual,
    run_residual_config,
)
from nao_walk_runs.atomic import RunError  # noqa: E402

ENV = {"trial_seconds": 0.4, "terrain": "rough", "terrain_amplitude": 0.01}
#: 2 directions: 4 episodes per update; paired seeds (each pair on one floor).
OPTS = {"n_delta": 2, "n_top": 1, "paired_seeds": True}
BUDGET, SEED, HOLDOUT, EVERY = 14, 5, 2, 6  # neither a multiple of the update's 4 episodes
FILES = ("trials.jsonl", "holdout.jsonl", "policy.json", "status.json")

#: Runs the driver in a child that dies (os._exit, no clean-up) right after trial K is logged.
KILLER = """
import json, os, sys
from pathlib import Path
from baselines import common
from baselines.sb3_residual import run_residual_config
out, cfg, k = Path(sys.argv[1]), json.loads(sys.argv[2]), int(sys.argv[3])
log = common.SB3Run.log_trial
def log_trial(self, rec):
    log(self, rec)
    if self.trials == k:
        os._exit(9)
common.SB3Run.log_trial = log_trial
run_residual_config(out, cfg, progress=False)
"""


def _cfg() -> dict:
    return prepare_residual_config(
        "ars", BUDGET, SEED, ENV, dict(OPTS), holdout=HOLDOUT, holdout_every=EVERY
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run."""
    out = tmp_path_factory.mktemp("ars") / "ref"
    run_residual_config(out, _cfg(), progress=False)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("k", [3, 4, 6, 13])
def test_killed_ars_run_resumes_to_the_uninterrupted_run(reference, tmp_path, k):
    # 3: mid-update; 4: an update's last episode, before the next update; 6: just
    # before a held-out evaluation; 13: in the last, unfinished update
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "-c", KILLER, str(out), json.dumps(_cfg()), str(k)],
        capture_output=True, text=True, timeout=300, env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 9, r.stderr
    assert len((out / "trials.jsonl").read_text().splitlines()) == k
    assert not (out / "status.json").exists()
    ckpt = read_checkpoint(out)
    assert ckpt is not None and ckpt["trials"] == 4 * ((k - 1) // 4)  # the last update's start
    resume_residual(out, progress=False)
    same_residual_run(reference, out, FILES)
    # resuming a complete run changes nothing
    before = {n: (out / n).read_bytes() for n in FILES}
    resume_residual(out, progress=False)
    assert before == {n: (out / n).read_bytes() for n in FILES}


@pytest.mark.slow
def test_command_line_resume_after_kill_9(reference, tmp_path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "baselines.sb3_residual", "--algo", "ars", "--budget",
            str(BUDGET), "--seed", str(SEED), "--holdout", str(HOLDOUT), "--holdout-every",
            str(EVERY), "--options", json.dumps(OPTS), "--env-kwargs", json.dumps(ENV),
            "--no-progress"]  # fmt: skip
    proc = subprocess.Popen([*args, "--out", str(out)], env=cli_env(), cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    trials = out / "trials.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if trials.exists() and len(trials.read_text().splitlines()) >= 5:
            break
        time.sleep(0.02)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    r = subprocess.run(
        [sys.executable, "-m", "baselines.sb3_residual", "--resume", str(out), "--no-progress"],
        capture_output=True, text=True, timeout=300, env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("held-out: ")
    same_residual_run(reference, out, FILES)


def test_corrupt_checkpoint_is_one_error_and_changes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    (out).mkdir()
    cfg = _cfg()
    (out / "config.json").write_text(json.dumps(cfg))
    (out / "trials.jsonl").write_text("")
    for bad in (b"not a torch file", b""):
        (out / CHECKPOINT_PT).write_bytes(bad)
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        with pytest.raises(RunError, match="not a checkpoint of this driver"):
            resume_residual(out, progress=False)
        assert main(["--resume", str(out), "--no-progress"]) == 2
        err = error_lines(capsys.readouterr().err)
        assert len(err) == 1 and err[0].startswith("sb3_residual: "), err
        assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lock"} == {
            k: v for k, v in before.items() if k != ".lock"
        }


def test_foreign_checkpoint_entries_are_refused(tmp_path):
    import torch

    (tmp_path / CHECKPOINT_PT).write_bytes(b"")
    torch.save({"weights": torch.zeros(3)}, tmp_path / CHECKPOINT_PT)
    with pytest.raises(RunError, match="expected the entries"):
        read_checkpoint(tmp_path)
    assert read_checkpoint(tmp_path / "nowhere") is None


def test_sac_runs_do_not_resume(tmp_path):
    cfg = prepare_residual_config("sac", 4, SEED, ENV, {"learning_starts": 8, "batch_size": 8},
                                  holdout=0)  # fmt: skip
    (tmp_path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(RunError, match="sac runs do not resume"):
        resume_residual(tmp_path, progress=False)
    with pytest.raises(RunError, match="not a run folder|config"):
        resume_residual(tmp_path / "nowhere", progress=False)


@pytest.mark.slow
def test_comparison_resumes_an_unfinished_ars_run(reference, tmp_path, monkeypatch):
    """``nao-walk compare --resume``'s per-run step continues a killed ARS run, walking only
    the episodes after its checkpoint."""
    from baselines import common
    from nao_walk_runs.compare import run_one

    out = tmp_path / "cmp"
    d = out / "runs" / "ars"
    r = subprocess.run(
        [sys.executable, "-c", KILLER, str(d), json.dumps(_cfg()), "10"],
        capture_output=True, text=True, timeout=300, env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 9, r.stderr
    start = read_checkpoint(d)["trials"]
    assert start == 8
    walked = []
    log = common.SB3Run.log_trial
    monkeypatch.setattr(
        common.SB3Run, "log_trial", lambda self, rec: (walked.append(rec["trial"]), log(self, rec))
    )
    res = run_one(str(out), {"dir": "runs/ars", "kind": "sb3-residual", "config": _cfg()})
    assert not res["skipped"]
    assert walked == list(range(start, BUDGET))
    same_residual_run(reference, d, FILES)


@pytest.mark.slow
def test_a_run_extended_to_a_larger_budget_is_the_longer_run(reference, tmp_path, capsys):
    """Budget 8 run to the end, then ``--resume --budget 14``: the run of budget 14 (also when
    the shorter run was killed on the way); a smaller budget is refused and changes nothing."""
    short = {**_cfg(), "budget": 8}  # 8: a whole number of updates, with a final evaluation
    out = tmp_path / "run"
    run_residual_config(out, short, progress=False)
    assert json.loads((out / "status.json").read_text())["complete"]
    before = {n: (out / n).read_bytes() for n in FILES}
    for bad in (7, 0, "9"):
        with pytest.raises(RunError, match="can only grow"):
            resume_residual(out, progress=False, budget=bad)
    assert before == {n: (out / n).read_bytes() for n in FILES}
    assert resume_residual(out, progress=False, budget=8) == json.loads(
        (out / "best.json").read_text()
    )  # its own budget: nothing to do
    resume_residual(out, progress=False, budget=BUDGET)
    same_residual_run(reference, out, FILES)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["budget"] == BUDGET
    events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    assert {"event": "budget", "from": 8, "to": BUDGET}.items() <= events[-1].items()
    # the command line, on a run killed before its end
    r = subprocess.run(
        [sys.executable, "-c", KILLER, str(tmp_path / "k2"), json.dumps(short), "6"],
        capture_output=True, text=True, timeout=300, env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 9, r.stderr
    assert main(["--resume", str(tmp_path / "k2"), "--budget", str(BUDGET), "--no-progress"]) == 0
    same_residual_run(reference, tmp_path / "k2", FILES)
    capsys.readouterr()
    # a SAC run does not resume, extended or not
    sac = prepare_residual_config("sac", 4, SEED, ENV, {"learning_starts": 8}, holdout=0)
    (tmp_path / "sac").mkdir()
    (tmp_path / "sac" / "config.json").write_text(json.dumps(sac))
    assert main(["--resume", str(tmp_path / "sac"), "--budget", "9", "--no-progress"]) == 2
    assert "do not resume" in capsys.readouterr().err
