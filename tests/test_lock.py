"""One writer per run or comparison folder: a second writer gets exit 2 naming the holder's
pid and writes nothing; the kernel frees the lock when the holder dies (even by kill -9)."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest
from conftest import SHORT, error_lines, run_cli, snapshot, start_cli

from nao_walk_runs.atomic import RunError
from nao_walk_runs.cli import main
from nao_walk_runs.lock import LOCK, FolderLock, FolderLocked
from nao_walk_runs.runfolder import read_status

SHORT_JSON = json.dumps(SHORT)


def test_second_lock_names_the_holder_and_release_frees_it(tmp_path):
    with FolderLock(tmp_path) as held:
        assert (tmp_path / LOCK).read_text() == f"{os.getpid()}\n"
        with pytest.raises(FolderLocked, match=rf"another nao-walk process \(pid {os.getpid()}\)"):
            FolderLock(tmp_path)
        assert issubclass(FolderLocked, RunError)
        assert (tmp_path / LOCK).read_text() == f"{os.getpid()}\n"  # the loser wrote nothing
        held.release()
        held.release()  # idempotent
        again = FolderLock(tmp_path)
        again.release()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("lock") / "run"
    rc = main(
        ["optimize", "--optimizer", "random", "--options", '{"batch_size": 2}', "--budget", "4",
         "--backend", "serial", "--holdout", "2", "--env-kwargs", SHORT_JSON,
         "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert rc == 0
    return out


def test_resume_of_a_held_run_exits_2_and_writes_nothing(tiny_run):
    before = snapshot(tiny_run)
    with FolderLock(tiny_run):
        r = run_cli("optimize", "--resume", str(tiny_run), "--no-progress")
        held = snapshot(tiny_run)  # the holder's own write: its pid
    assert r.returncode == 2, r.stderr
    lines = error_lines(r.stderr)
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("nao-walk: error: ") and f"(pid {os.getpid()})" in lines[0]
    assert r.stdout == ""
    assert {k: v for k, v in held.items() if k != LOCK} == {
        k: v for k, v in before.items() if k != LOCK
    }
    assert held[LOCK] == f"{os.getpid()}\n".encode()
    # control: once free, the same resume does write (a "resumed" event at least)
    r = run_cli("optimize", "--resume", str(tiny_run), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert snapshot(tiny_run)["events.jsonl"] != before.get("events.jsonl", b"")


@pytest.mark.slow
def test_second_writer_of_a_live_run_refused_then_resume_after_kill9(tmp_path, capsys):
    run = tmp_path / "run"
    # long enough trials that the holder is still running while we try
    proc = start_cli(
        "optimize", "--optimizer", "random", "--options", '{"batch_size": 2}', "--budget", "8",
        "--backend", "serial", "--holdout", "0", "--env-kwargs", '{"trial_seconds": 3.0}',
        "--out", str(run), "--no-progress",
    )  # fmt: skip
    try:
        deadline = time.time() + 60
        while not (run / "trials.jsonl").exists() and time.time() < deadline:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
        assert (run / LOCK).read_text() == f"{proc.pid}\n"
        rc = main(["optimize", "--resume", str(run), "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and f"(pid {proc.pid})" in err, err
        assert len(error_lines(err)) == 1
        assert proc.poll() is None  # the holder was still writing: the refusal was real
    finally:
        os.kill(proc.pid, signal.SIGKILL)  # no clean-up: the lock file stays behind
        proc.wait()
    assert (run / LOCK).exists() and not read_status(run)["complete"]
    rc = main(["optimize", "--resume", str(run), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    st = read_status(run)
    assert st["complete"] and st["episodes"] == 8


@pytest.mark.slow
def test_resume_of_a_held_comparison_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(
        ["compare", "--optimizers", "random", "--seeds", "1", "--budget", "4",
         "--options", '{"random": {"batch_size": 2}}', "--holdout", "2", "--backend", "serial",
         "--env-kwargs", SHORT_JSON, "--out", str(out), "--no-progress"]
    )  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    before = snapshot(out)
    with FolderLock(out):
        r = run_cli("compare", "--resume", str(out), "--no-progress")
        held = snapshot(out)
    assert r.returncode == 2, r.stderr
    lines = error_lines(r.stderr)
    assert len(lines) == 1 and f"(pid {os.getpid()})" in lines[0], r.stderr
    assert {k: v for k, v in held.items() if k != LOCK} == {
        k: v for k, v in before.items() if k != LOCK
    }
    # a run folder inside the comparison is locked on its own while written
    run = out / "runs" / "random@full" / "seed0"
    with FolderLock(run):
        r = run_cli("optimize", "--resume", str(run), "--no-progress")
    assert r.returncode == 2 and f"(pid {os.getpid()})" in r.stderr, r.stderr
    # control: once free, the resume runs (a session event is appended)
    r = run_cli("compare", "--resume", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert snapshot(out)["events.jsonl"] != before["events.jsonl"]
