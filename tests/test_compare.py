"""``nao-walk compare``: optimizers x variants x seeds as ordinary run folders, the report,
bad input, and resume after kill -9 (complete runs kept, the rest ends as if uninterrupted)."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from conftest import assert_same_log, error_lines, read_holdout, read_trials, run_cli, snapshot
from conftest import start_cli as _start_cli

from nao_walk_runs.cli import main
from nao_walk_runs.runfolder import read_status
from nao_walk_runs.task import holdout_seed, train_seed

ENV = {"trial_seconds": 0.2}
VARIANTS = {"full": {}, "no-touch": {"touch_feedback": False}}
OPTIONS = {
    "random": {"batch_size": 4},
    "cma": {"popsize": 4},
    "paper-es": {"mu": 4, "lam": 4, "init_batch": 4},
    "sac": {"learning_starts": 8},
}
BUDGET, HOLDOUT, EVERY = 24, 4, 12
PNG = b"\x89PNG\r\n\x1a\n"


def _args(optimizers: str, seeds: int, out: Path) -> list[str]:
    names = {n.partition("@")[0] for n in optimizers.split(",")}
    return [
        "compare", "--optimizers", optimizers, "--seeds", str(seeds), "--budget", str(BUDGET),
        "--options", json.dumps({k: v for k, v in OPTIONS.items() if k in names}),
        "--variants", json.dumps(VARIANTS), "--env-kwargs", json.dumps(ENV),
        "--holdout", str(HOLDOUT), "--holdout-every", str(EVERY), "--out", str(out),
        "--no-progress",
    ]  # fmt: skip


@pytest.fixture(scope="module")
def comparison(tmp_path_factory) -> Path:
    """The uninterrupted comparison (14 runs)."""
    out = tmp_path_factory.mktemp("compare") / "cmp"
    r = run_cli(*_args("random,cma,paper-es@full,sac", 2, out), timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"comparison folder: {out}" in r.stdout and "worker utilization" in r.stdout
    return out


EXPECTED = {
    f"{e}/seed{s}"
    for e in ("random@full", "random@no-touch", "cma@full", "cma@no-touch", "paper-es@full",
              "sac@full", "sac@no-touch")
    for s in (0, 1)
}  # fmt: skip


@pytest.mark.slow
def test_comparison_folder_report_and_run_folders(comparison):
    out = comparison
    for name in ("compare.json", "report.md", "table.csv", "events.jsonl", "utilization.json"):
        assert (out / name).is_file(), name
    for name in ("distance.png", "success.png", "ecdf.png"):
        assert (out / name).read_bytes()[:8] == PNG, name
    dirs = {f"{p.parent.name}/{p.name}" for p in (out / "runs").glob("*/*") if p.is_dir()}
    assert dirs == EXPECTED
    cfg = json.loads((out / "compare.json").read_text())
    assert {r["dir"] for r in cfg["runs"]} == {f"runs/{d}" for d in EXPECTED}
    assert all(r["dir"] == f"runs/{r['entry']}/seed{r['seed']}" for r in cfg["runs"])
    assert {r["kind"] for r in cfg["runs"] if r["optimizer"] == "sac"} == {"sb3"}
    util = json.loads((out / "utilization.json").read_text())
    assert util["runs_this_session"] == 14 and util["workers"] == 2
    assert 0 < util["utilization_busy"] <= 1.0
    table = (out / "table.csv").read_text().splitlines()
    assert table[0].startswith("entry,optimizer,variant,n_runs,n_complete")
    rows = {line.split(",")[0]: line.split(",") for line in table[1:]}
    assert set(rows) == {d.split("/")[0] for d in EXPECTED}
    assert all(r[3:6] == ["2", "2", "2"] for r in rows.values())  # runs, complete, held out
    report = (out / "report.md").read_text()
    assert report.startswith("# Comparison: random@full, random@no-touch, cma@full")
    assert "nao-walk compare --optimizers random,cma,paper-es@full,sac" in report
    for e in rows:
        assert f"`{e}`" in report


@pytest.mark.slow
def test_every_run_on_the_same_budget_and_held_out_seeds(comparison):
    seeds = [holdout_seed(0, j) for j in range(HOLDOUT)]
    for d in sorted(EXPECTED):
        run = comparison / "runs" / d
        entry, seed = d.split("/seed")
        opt, variant = entry.split("@")
        st = read_status(run)
        assert st["complete"] and st["episodes"] == BUDGET, d
        trials = read_trials(run)
        # the same budget in episodes, and the same training-seed rule, SB3 included
        assert sum(len(t["episodes"]) for t in trials) == BUDGET, d
        assert [t["episodes"][0]["reset_seed"] for t in trials] == [
            train_seed(int(seed), i, 0) for i in range(len(trials))
        ], d
        hold = [h for h in read_holdout(run) if h.get("of") != "start"]  # cma: its start too
        assert [h["due"] for h in hold] == [12, 24, "final"], d
        for h in hold:
            assert [e["reset_seed"] for e in h["per_episode"]] == seeds, d
        cfg = json.loads((run / "config.json").read_text())
        assert cfg["env_kwargs"] == {**ENV, **VARIANTS[variant]}, d
        assert cfg["seed"] == int(seed) and cfg["budget"] == BUDGET, d
        assert (cfg["holdout"], cfg["holdout_every"]) == (HOLDOUT, EVERY), d
        if opt == "sac":
            assert cfg["optimizer"] == "sb3-sac" and cfg["algo"] == "sac", d
            assert cfg["options"]["learning_starts"] == 8, d
            assert (run / "policy.pt").is_file(), d
        else:
            assert cfg["optimizer"] == opt, d
            for k, v in OPTIONS[opt].items():
                assert cfg["options"][k] == v, d
    # the variant reaches the env: the same optimizer and seed walk differently
    for opt in ("random", "cma", "sac"):
        for s in (0, 1):
            a = comparison / "runs" / f"{opt}@full" / f"seed{s}" / "trials.jsonl"
            b = comparison / "runs" / f"{opt}@no-touch" / f"seed{s}" / "trials.jsonl"
            assert a.read_bytes() != b.read_bytes(), (opt, s)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--optimizers", "random,nope"], "entry nope@full: unknown optimizer 'nope'"),
        (["--optimizers", "random", "--variants", "{bad"], "--variants is not valid JSON"),
        (["--optimizers", "random", "--variants", "[1]"], "--variants must be a JSON object"),
        (["--optimizers", "random", "--variants", "{}"], "--variants must be a non-empty"),
        (["--optimizers", "random", "--variants", '{"full": 1}'], "variant 'full' must be a JSON"),
        (["--optimizers", "random", "--variants", '{"a/b": {}}'], "bad variant name 'a/b'"),
        (["--optimizers", "random@nope"], "entry 'random@nope': unknown variant 'nope'"),
        (["--optimizers", "random,random@full"], "entry random@full given twice"),
        (["--optimizers", ""], "--optimizers is required"),
        (["--optimizers", "random", "--seeds", "0"], "--seeds must be a positive integer"),
        # paper-es's default generation is mu + lam = 80 candidates
        (["--optimizers", "paper-es", "--budget", "50"], "entry paper-es@full: budget 50"),
        (["--optimizers", "cma", "--options", '{"cma": {"nope": 1}}'], "unknown option(s) nope"),
        (["--optimizers", "cma", "--options", '{"random": {}}'], "not in the comparison: random"),
        (["--optimizers", "cma", "--options", '{"cma": 3}'], "--options for cma must be a JSON"),
        (["--optimizers", "dqn@full"], "entry dqn@full: unknown optimizer 'dqn'"),
        (
            ["--optimizers", "random", "--variants", '{"lava": {"terrain": "lava"}}'],
            "variant 'lava': bad env kwargs",
        ),
        (["--optimizers", "random", "--backend", "gpu"], "unknown backend 'gpu'"),
        (["--optimizers", "random", "--env-kwargs", '{"preset": "x"}'], "unknown preset 'x'"),
    ],
)
def test_bad_input_exit_2_one_line_nothing_written(capsys, tmp_path, argv, message):
    out = tmp_path / "cmp"
    rc = main(["compare", "--out", str(out), "--budget", "8", "--no-progress", *argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = error_lines(err)
    assert len(lines) == 1 and lines[0].startswith("nao-walk: error: "), err
    assert message in lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_bad_resume(capsys, tmp_path):
    (tmp_path / "keep").write_text("x")
    for argv, message in (
        (["--resume", str(tmp_path)], "not a comparison folder"),
        (["--resume", str(tmp_path), "--out", str(tmp_path / "o")], "not both"),
        (["--optimizers", "random", "--out", str(tmp_path)], "not empty"),
    ):
        assert main(["compare", "--no-progress", *argv]) == 2
        lines = error_lines(capsys.readouterr().err)
        assert len(lines) == 1 and message in lines[0], lines
    assert [p.name for p in tmp_path.iterdir()] == ["keep"]


def _states(out: Path, dirs: list[str]) -> dict[str, str]:
    """Each run: complete, started (a trial logged) or waiting."""
    res = {}
    for d in dirs:
        run = out / "runs" / d
        if (run / "config.json").exists() and read_status(run).get("complete"):
            res[d] = "complete"
        elif (run / "trials.jsonl").exists() and (run / "trials.jsonl").stat().st_size:
            res[d] = "started"
        else:
            res[d] = "waiting"
    return res


def _kill_when(proc, out: Path, dirs: list[str], cond) -> dict[str, str] | None:
    """SIGKILL the comparison once ``cond(states)`` holds; the states then (None: it ended)."""
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        st = _states(out, dirs) if (out / "runs").exists() else {}
        if st and cond(st):
            os.kill(proc.pid, signal.SIGKILL)  # its workers get SIGKILL too (PDEATHSIG)
            proc.wait()
            return _states(out, dirs)
        time.sleep(0.005)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        raise AssertionError("the comparison made no progress in time")
    return None


@pytest.mark.slow
def test_resume_after_kill9_keeps_complete_runs_and_ends_as_uninterrupted(comparison, tmp_path):
    # SB3 first, on one worker: it is mid-run (torch import, 24 steps) while the other worker
    # runs random, then paper-es. Kill 1: paper-es mid-run; kill 2: the SB3 run mid-run.
    sac, rnd, pes = dirs = ["sac@full/seed0", "random@full/seed0", "paper-es@full/seed0"]
    out = tmp_path / "cmp"
    conds = (
        lambda st: st[rnd] == "complete" and st[pes] != "waiting",
        lambda st: st[sac] == "started",
    )
    proc = _start_cli(*_args("sac@full,random@full,paper-es@full", 1, out))
    kills: list[dict[str, str]] = []
    kept: dict[str, dict[str, bytes]] = {}
    for cond in conds:
        st = _kill_when(proc, out, dirs, cond)
        if st is None:
            break
        kills.append(st)
        for d, state in st.items():
            if state == "complete" and d not in kept:
                kept[d] = snapshot(out / "runs" / d)
        proc = _start_cli("compare", "--resume", str(out), "--no-progress")
    assert proc.wait(timeout=300) == 0, proc.stderr.read().decode()
    assert len(kills) == 2, kills
    assert kills[0][rnd] == "complete" and kills[1][sac] == "started", kills
    for d, files in kept.items():
        assert snapshot(out / "runs" / d) == files, d  # complete runs untouched
    for d in dirs:  # every run as in the uninterrupted comparison, SB3 restarted included
        run, ref = out / "runs" / d, comparison / "runs" / d
        assert read_status(run)["complete"], d
        assert_same_log(run / "trials.jsonl", ref / "trials.jsonl")
        assert_same_log(run / "holdout.jsonl", ref / "holdout.jsonl")
    # an ask/tell run killed mid-way resumed from its folder (its finished episodes kept)
    if kills[0][pes] == "started":
        events = (out / "runs" / pes / "events.jsonl").read_text()
        assert '"kind": "resumed"' in events
    sessions = [
        json.loads(x) for x in (out / "events.jsonl").read_text().splitlines() if '"session"' in x
    ]
    left = [sum(s != "complete" for s in k.values()) for k in kills]
    assert [s["todo"] for s in sessions] == [3, *left]
    util = json.loads((out / "utilization.json").read_text())
    assert util["runs_this_session"] == left[-1]
    table = (out / "table.csv").read_text().splitlines()
    assert len(table) == 4 and all(",1,1,1," in row for row in table[1:])


@pytest.mark.slow
def test_export_is_small_and_resumable(comparison, tmp_path, capsys):
    """`nao-walk report DIR --export DEST`: report + small per-run files; DEST resumes.

    A run missing from the export (as if never started) is run by `compare --resume DEST`
    and ends equal to the original's; the exported complete runs are left as they were.
    """
    dest = tmp_path / "exp"
    assert main(["report", str(comparison), "--export", str(dest)]) == 0
    assert (dest / "report.md").is_file() and (dest / "table.csv").is_file()
    for d in EXPECTED:
        names = {p.name for p in (dest / "runs" / d).iterdir()}
        small = {"config.json", "status.json", "holdout.jsonl", "best.json", "summary.md"}
        assert names == (small | {"policy.pt"} if d.startswith("sac") else small)
    gone = "random@full/seed1"
    for p in (dest / "runs" / gone).iterdir():
        p.unlink()
    (dest / "runs" / gone).rmdir()
    kept = snapshot(dest / "runs" / "cma@full" / "seed0")
    assert main(["compare", "--resume", str(dest), "--no-progress"]) == 0
    assert snapshot(dest / "runs" / "cma@full" / "seed0") == kept
    assert read_holdout(dest / "runs" / gone) == read_holdout(comparison / "runs" / gone)
    assert read_status(dest / "runs" / gone)["complete"]
    capsys.readouterr()
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "not a comparison folder" in capsys.readouterr().err
