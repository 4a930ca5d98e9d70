"""SB3 drivers write the same run folder as nao-walk optimize, on exactly the budget."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("stable_baselines3")

from baselines.sb3_baseline import main  # noqa: E402


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_sb3_run_folder_on_budget(tmp_path, algo, monkeypatch):
    import baselines.sb3_baseline as b

    # tiny settings for a smoke test; the real defaults are in ALGOS
    small = {"ppo": {"n_steps": 8, "batch_size": 4, "n_epochs": 1, "gamma": 0.0},
             "sac": {"learning_starts": 4, "gamma": 0.0, "batch_size": 4}}  # fmt: skip
    monkeypatch.setitem(b.ALGOS, algo, small[algo])
    out = tmp_path / algo
    rc = main(["--algo", algo, "--budget", "10", "--seed", "3", "--out", str(out),
               "--env-kwargs", '{"trial_seconds": 0.2}'])  # fmt: skip
    assert rc == 0
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 10  # exactly the budget, even for PPO's rollouts
    recs = [json.loads(x) for x in lines]
    assert [r["trial"] for r in recs] == list(range(10))
    assert len({r["reset_seed"] for r in recs}) == 10
    best = json.loads((out / "best.json").read_text())
    assert best["reward"] == max(r["reward"] for r in recs)
    assert len(best["normalized"]) == 17
    assert (out / "summary.md").exists() and (out / "curve.png").exists()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["optimizer"] == f"sb3-{algo}" and cfg["versions"]["stable-baselines3"]


def test_sb3_bad_input_exit_2_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["--algo", "dqn", "--budget", "5", "--out", str(out)]) == 2
    assert main(["--algo", "sac", "--env-kwargs", "{bad", "--out", str(out)]) == 2
    assert main(["--algo", "sac", "--env-kwargs", '{"terrain": "lava"}', "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("sb3_baseline: ") for e in err)
    assert not out.exists()
