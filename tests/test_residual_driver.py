"""The per-cycle driver (baselines.sb3_residual) on NaoWalkResidual-v0: the run folder on exactly
the episode budget, held-out evaluations on the open-loop gait's held-out seeds, policy.pt that
loads as the model it was (and a zero ARS policy that walks the open-loop gait bit for bit),
determinism, bad input that writes nothing, and the policy paths of nao-walk evaluate, replay
and compare."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO, cli_env, error_lines, read_holdout, read_trials

import nao_walk_env

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from baselines.sb3_residual import (  # noqa: E402
    ALGOS,
    policy_act,
    prepare_residual_config,
    run_residual_config,
)
from nao_walk_runs.atomic import RunError  # noqa: E402
from nao_walk_runs.cli import main as cli  # noqa: E402
from nao_walk_runs.driver import prepare_config  # noqa: E402
from nao_walk_runs.evaluation import holdout_seeds  # noqa: E402
from nao_walk_runs.policies import OBS_SCALE, load_policy, make_env, run_episodes  # noqa: E402
from nao_walk_runs.task import holdout_seed, train_seed  # noqa: E402

ENV = {"trial_seconds": 0.4}  # 20 control cycles per episode
#: Tiny settings; ARS runs 2 * n_delta = 4 episodes per update.
TINY = {
    "sac": {"learning_starts": 10, "batch_size": 8, "buffer_size": 1000},
    "ppo": {"n_steps": 8, "batch_size": 8, "n_epochs": 1},
    "ars": {"n_delta": 2, "n_top": 1},
}
BUDGET, SEED, HOLDOUT, EVERY = 6, 3, 2, 4  # not a multiple of ARS's update nor of EVERY
#: config.json entries a residual run shares with an optimize run of the same settings.
SHARED = ("format", "budget", "seed", "env_kwargs", "seeds_per_candidate", "dim", "bounds", "x0",
          "param_names", "holdout", "holdout_every", "holdout_seed")  # fmt: skip


def _cfg(algo: str, env: dict | None = None, budget: int = BUDGET, **kw) -> dict:
    return prepare_residual_config(
        algo, budget, SEED, env or ENV, TINY[algo], holdout=HOLDOUT, holdout_every=EVERY, **kw
    )


def _rewards(rec: dict) -> list[float]:
    return [e["reward"] for e in rec["per_episode"]]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    """One trained run folder per algorithm (prepare_residual_config + run_residual_config)."""
    root = tmp_path_factory.mktemp("residual")
    out = {}
    for algo in ("sac", "ppo", "ars"):
        run_residual_config(root / algo, _cfg(algo), progress=False)
        out[algo] = root / algo
    return out


@pytest.mark.parametrize("algo", ["sac", "ppo", "ars"])
def test_run_folder_on_budget_with_held_out_seeds(runs, algo):
    import torch

    out = runs[algo]
    recs = read_trials(out)
    # exactly the budget in episodes (PPO's rollout and ARS's update cut at the budget)
    assert [r["trial"] for r in recs] == list(range(BUDGET))
    train = []
    for r in recs:
        ((ep,),) = [r["episodes"]]
        assert ep["reset_seed"] == train_seed(SEED, r["trial"], 0)
        assert r["value"] == r["fitness"] == ep["reward"] == ep["info"]["trial_reward"]
        train.append(ep["reset_seed"])
    status = json.loads((out / "status.json").read_text())
    assert status["complete"] and status["episodes"] == BUDGET == status["budget"]
    hold = read_holdout(out)
    assert [h["due"] for h in hold] == [EVERY, "final"]
    assert [h["at_episodes"] for h in hold] == [EVERY, BUDGET]
    seeds = [holdout_seed(0, j) for j in range(HOLDOUT)]
    assert seeds == holdout_seeds(0, HOLDOUT) and not set(seeds) & set(train)
    for h in hold:
        assert [e["reset_seed"] for e in h["per_episode"]] == seeds
        assert h["policy"] == "policy.pt"
    best = json.loads((out / "best.json").read_text())
    assert best["policy"] == "policy.pt" and best["policy_json"] == "policy.json"
    assert best["holdout"]["at_episodes"] == BUDGET and best["holdout"]["due"] == "final"
    assert _rewards(best["holdout"]) == _rewards(hold[-1])
    # policy.pt: a plain state dict (no pickle); policy.json: what rebuilds it
    state = torch.load(out / "policy.pt", weights_only=True)
    assert state and all(isinstance(v, torch.Tensor) for v in state.values())
    meta = json.loads((out / "policy.json").read_text())
    cfg = json.loads((out / "config.json").read_text())
    assert meta["algo"] == algo and meta["weights"] == "policy.pt"
    assert {k: meta[k] for k in ("env_id", "env_kwargs", "options", "obs_scale")} == {
        k: cfg[k] for k in ("env_id", "env_kwargs", "options", "obs_scale")
    }
    # config.json: an optimize run's keys, plus the algorithm and the observation scales
    ref = prepare_config("random", None, BUDGET, SEED, ENV, holdout=HOLDOUT, holdout_every=EVERY)
    assert set(cfg) == set(ref) | {
        "algo",
        "obs_scale",
        "paired_seeds",
        "base_gait_name",
        "observation",
        "init_policy",
    }
    assert cfg["observation"] == "all" and meta["observation"] == "all"
    for key in SHARED:
        if key != "env_kwargs":
            assert cfg[key] == ref[key], key
    # the base gait is recorded as its vector (the run outlives changes of GAITS)
    base = cfg["env_kwargs"].pop("base_gait")
    assert cfg["env_kwargs"] == ref["env_kwargs"] and cfg["base_gait_name"] == "default"
    assert base == [float(v) for v in nao_walk_env.GAITS["default-v0"]]  # the -v0 env's default
    assert cfg["env_id"] == "nao_walk_env:NaoWalkResidual-v0"
    assert cfg["optimizer"] == f"sb3-{algo}" and cfg["algo"] == algo
    assert cfg["obs_scale"] == [float(v) for v in OBS_SCALE] and len(cfg["obs_scale"]) == 60
    assert cfg["options"] == {**ALGOS[algo], **TINY[algo]}
    assert cfg["versions"]["stable-baselines3"] and cfg["versions"]["torch"]
    assert (out / "curve.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "summary.md").read_text().count("training episodes that fell") == 1


@pytest.mark.parametrize("algo", ["sac", "ppo", "ars"])
def test_loaded_policy_acts_as_the_model(runs, algo):
    meta, act = load_policy(runs[algo])
    assert meta["algo"] == algo
    seeds = holdout_seeds(0, HOLDOUT)
    env = make_env(meta["env_id"], meta["env_kwargs"])
    try:
        res = run_episodes(act, env, seeds)
        obs, _ = env.reset(seed=seeds[0])
    finally:
        env.close()
    final = read_holdout(runs[algo])[-1]
    # the final held-out episodes again, reward for reward
    assert [r for r, _ in res] == _rewards(final)
    assert [i["forward_distance_m"] for _, i in res] == [
        e["forward_distance_m"] for e in final["per_episode"]
    ]
    a = act(obs)
    assert a.shape == (13,) and np.all(np.abs(a) <= 1.0)
    if algo != "ars":  # a trained network, not the zero policy
        assert np.any(a != 0.0)


def _open_loop(tmp_path, env: dict, n: int) -> list[dict]:
    """``nao-walk evaluate default --seed 0`` on NaoWalk-v0 (per-episode rows)."""
    js = tmp_path / "open.json"
    # the -v0 residual env's base gait, walked open loop on NaoWalk-v0
    rc = cli(["evaluate", "default-v0", "--seed", "0", "--episodes", str(n), "--backend", "serial",
              "--env-kwargs", json.dumps(env), "--json", str(js)])  # fmt: skip
    assert rc == 0
    return json.loads(js.read_text())["per_episode"]


@pytest.mark.slow
def test_zero_ars_policy_is_the_open_loop_gait(tmp_path, capsys):
    from sb3_contrib import ARS

    env_kw = {**ENV, "terrain": "rough", "terrain_amplitude": 0.01}
    ref = _open_loop(tmp_path, env_kw, HOLDOUT)
    assert [e["reset_seed"] for e in ref] == holdout_seeds(0, HOLDOUT)
    # a budget below one ARS update (4 episodes): the policy stays the zero policy
    out = tmp_path / "ars0"
    run_residual_config(out, _cfg("ars", env_kw, budget=3), progress=False)
    assert len(read_trials(out)) == 3
    final = read_holdout(out)[-1]
    assert final["due"] == "final" and final["at_episodes"] == 3
    assert final["per_episode"] == ref  # rewards, distances, drifts, falls: bit for bit
    import torch

    state = torch.load(out / "policy.pt", weights_only=True)
    assert all(not torch.any(v) for v in state.values())
    # a freshly built ARS (zero_policy) and the loaded one: the same walk
    env = make_env("nao_walk_env:NaoWalkResidual-v0", env_kw)
    try:
        model = ARS("LinearPolicy", env, zero_policy=True, seed=0, device="cpu")
        fresh = run_episodes(policy_act(model), env, holdout_seeds(0, HOLDOUT))
        _, act = load_policy(out)
        loaded = run_episodes(act, env, holdout_seeds(0, HOLDOUT))
    finally:
        env.close()
    assert [r for r, _ in fresh] == [r for r, _ in loaded] == [e["reward"] for e in ref]
    capsys.readouterr()


def test_ars_init_policy_starts_from_the_saved_weights(tmp_path):
    """Fine-tuning: a run starts from another run's policy.pt, checked and copied."""
    import torch

    first = tmp_path / "first"
    cfg = prepare_residual_config("ars", 12, SEED, ENV, TINY["ars"], holdout=0)
    run_residual_config(first, cfg, progress=False)
    saved = torch.load(first / "policy.pt", weights_only=True)
    assert any(bool(v.abs().sum() > 0) for v in saved.values())  # trained: not the zero policy
    opts = {**TINY["ars"], "init_policy": str(first)}
    cfg = prepare_residual_config("ars", 4, SEED, ENV, opts, holdout=0)
    rec = cfg["init_policy"]
    assert "init_policy" not in cfg["options"] and rec["folder"] == str(first.resolve())
    assert len(rec["weights_sha256"]) == 64
    # the start, through the loader: the saved policy, in ARS's own weight vector too
    from baselines.sb3_residual import ALGOS, _load_init_policy, _model_class

    env = make_env(cfg["env_id"], cfg["env_kwargs"])
    o = {**ALGOS["ars"], **TINY["ars"]}
    model = _model_class("ars")(o.pop("policy"), env, seed=0, device="cpu", **o)
    assert float(model.weights.abs().sum()) == 0.0  # ARS's zero policy
    _load_init_policy(model, rec)
    vec = torch.nn.utils.parameters_to_vector(model.policy.parameters())
    assert torch.equal(model.weights, vec) and float(vec.detach().abs().sum()) > 0
    env.close()
    second = tmp_path / "second"
    run_residual_config(second, cfg, progress=False)
    assert (second / "init_policy.pt").read_bytes() == (first / "policy.pt").read_bytes()
    # fine-tuned trials differ from a run of the same seed from the zero policy
    plain = read_trials(first)
    tuned = read_trials(second)
    assert [t["value"] for t in plain[:4]] != [t["value"] for t in tuned]
    # refused: not a policy folder, another algorithm, changed weights
    with pytest.raises(ValueError, match="not a saved policy"):
        prepare_residual_config("ars", 4, SEED, ENV, {"init_policy": str(tmp_path)}, holdout=0)
    with pytest.raises(ValueError, match="a ars policy"):
        prepare_residual_config("ppo", 4, SEED, ENV, {"init_policy": str(first)}, holdout=0)
    (first / "policy.pt").write_bytes(b"changed")
    with pytest.raises(RunError, match="weights changed"):
        run_residual_config(tmp_path / "third", cfg, progress=False)
    assert not (tmp_path / "third").exists()


def test_ars_paired_seeds_give_each_antithetic_pair_one_floor(tmp_path):
    env_kw = {**ENV, "terrain": "rough", "terrain_amplitude": 0.01}
    opts = {**TINY["ars"], "paired_seeds": True}  # n_delta 2: blocks of 4 episodes
    cfg = prepare_residual_config("ars", 8, SEED, env_kw, opts, holdout=0)
    assert cfg["paired_seeds"] is True and "paired_seeds" not in cfg["options"]
    run_residual_config(tmp_path / "run", cfg, progress=False)
    seeds = [t["episodes"][0]["reset_seed"] for t in read_trials(tmp_path / "run")]
    s = [train_seed(SEED, i, 0) for i in range(4)]
    assert seeds == [s[0], s[1], s[0], s[1], s[2], s[3], s[2], s[3]]
    # without it every episode has its own seed (the default)
    cfg = prepare_residual_config("ars", 4, SEED, env_kw, TINY["ars"], holdout=0)
    assert cfg["paired_seeds"] is False
    run_residual_config(tmp_path / "plain", cfg, progress=False)
    plain = [t["episodes"][0]["reset_seed"] for t in read_trials(tmp_path / "plain")]
    assert plain == [train_seed(SEED, i, 0) for i in range(4)]


@pytest.mark.parametrize("algo", ["sac", "ars"])
def test_same_config_twice_gives_the_same_logs(runs, tmp_path, algo):
    out = tmp_path / algo
    run_residual_config(out, _cfg(algo), progress=False)
    for name in ("trials.jsonl", "holdout.jsonl", "policy.json"):
        assert (out / name).read_bytes() == (runs[algo] / name).read_bytes(), name


@pytest.mark.slow
def test_command_line_run_matches_the_api_run(runs, tmp_path):
    """``python -m baselines.sb3_residual``: the same run as the API's, byte for byte."""
    out = tmp_path / "ppo"
    r = subprocess.run(
        [sys.executable, "-m", "baselines.sb3_residual", "--algo", "ppo", "--budget", str(BUDGET),
         "--seed", str(SEED), "--holdout", str(HOLDOUT), "--holdout-every", str(EVERY),
         "--options", json.dumps(TINY["ppo"]), "--env-kwargs", json.dumps(ENV),
         "--out", str(out), "--no-progress"],
        capture_output=True, text=True, timeout=120, env=cli_env(), cwd=REPO,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("held-out: ") and "without a fall" in r.stdout
    for name in ("trials.jsonl", "holdout.jsonl", "policy.json"):
        assert (out / name).read_bytes() == (runs["ppo"] / name).read_bytes(), name
    a = json.loads((out / "config.json").read_text())
    b = json.loads((runs["ppo"] / "config.json").read_text())
    assert {k: v for k, v in a.items() if k not in ("argv", "created")} == {
        k: v for k, v in b.items() if k not in ("argv", "created")
    }


BAD = [
    ("dqn", {}, {}, {}),  # unknown algorithm
    ("td3", {}, {}, {}),  # a one-step algorithm only
    ("sac", {}, {}, {"seeds_per_candidate": 2}),  # K != 1
    ("sac", {}, {"nope": 1}, {}),  # unknown option name
    ("ars", {}, {"seed": 1}, {}),  # the driver sets the seed
    ("ppo", {}, {"n_steps": 0}, {}),  # the constructor's assertion
    ("ars", {}, {"policy": "Nope"}, {}),  # unknown policy class
    ("sac", {"terrain": "lava"}, {}, {}),
    ("sac", {"trial_seconds": -1.0}, {}, {}),
    ("sac", {"nope": 1}, {}, {}),  # not an env kwarg
    ("sac", {}, {}, {"holdout": -1}),
    ("sac", {}, {"paired_seeds": True}, {}),  # an ARS option
    ("ars", {}, {"paired_seeds": 1}, {}),
    ("ars", {}, {"paired_seeds": True, "n_eval_episodes": 2}, {}),
    ("ars", {}, {"observation": "eyes"}, {}),  # not an observation set
    ("ppo", {}, {"observation": ["imu-phase"]}, {}),
]


@pytest.mark.parametrize(("algo", "env", "opts", "kw"), BAD)
def test_bad_input_raises_before_any_file(tmp_path, algo, env, opts, kw):
    out = tmp_path / "run"
    with pytest.raises((ValueError, RunError)):
        cfg = prepare_residual_config(algo, 4, 0, {**ENV, **env}, opts, **kw)
        run_residual_config(out, cfg, progress=False)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_budget_and_non_empty_folder(tmp_path):
    for budget in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="budget"):
            prepare_residual_config("ars", budget, 0, ENV, TINY["ars"])
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(RunError, match="not empty"):
        run_residual_config(out, _cfg("ars"), progress=False)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_command_line_bad_input_exit_2_and_nothing_written(tmp_path, capsys):
    from baselines.sb3_residual import main

    out = tmp_path / "x"
    argvs = [
        ["--algo", "dqn"],
        ["--algo", "ars", "--env-kwargs", '{"terrain": "lava"}'],
        ["--algo", "ars", "--env-kwargs", "{bad"],
        ["--algo", "ars", "--options", '{"nope": 1}'],
        ["--algo", "ars", "--options", "[1]"],
        ["--algo", "ppo", "--options", '{"n_steps": 0}'],
        ["--algo", "ars", "--budget", "0"],
    ]
    for argv in argvs:
        assert main([*argv, "--out", str(out), "--no-progress"]) == 2, argv
        err = error_lines(capsys.readouterr().err)
        assert len(err) == 1 and err[0].startswith("sb3_residual: "), (argv, err)
        assert not out.exists(), argv


def test_control_dt_and_holdout_zero(tmp_path):
    """The budget holds at another control_dt; without held-out evaluations policy.pt is
    still written (and loads)."""
    out = tmp_path / "sac"
    cfg = prepare_residual_config(
        "sac", 3, 0, {"trial_seconds": 0.2, "control_dt": 0.01}, TINY["sac"], holdout=0
    )
    run_residual_config(out, cfg, progress=False)
    recs = read_trials(out)
    assert [r["trial"] for r in recs] == [0, 1, 2]
    assert read_holdout(out) == []
    assert (out / "policy.pt").is_file() and (out / "policy.json").is_file()
    meta, _ = load_policy(out)
    assert meta["env_kwargs"]["control_dt"] == 0.01


# -- nao-walk evaluate / replay on a trained policy --------------------------------------


def test_cli_evaluate_a_trained_policy(runs, tmp_path, capsys):
    final = read_holdout(runs["sac"])[-1]
    for target in (runs["sac"], runs["sac"] / "best.json"):
        js = tmp_path / "eval.json"
        assert cli(["evaluate", str(target), "--episodes", "2", "--json", str(js)]) == 0
        out = capsys.readouterr().out
        assert "episodes 2, env kwargs" in out and "success rate (no fall): " in out
        assert "distance: " in out and f"wrote {js}" in out
        res = json.loads(js.read_text())
        assert res["episodes"] == 2 and res["policy"] == str(runs["sac"])
        assert [e["reset_seed"] for e in res["per_episode"]] == [holdout_seed(0, j) for j in (0, 1)]
        assert res["per_episode"] == final["per_episode"]  # the run's final held-out episodes
        js.unlink()


@pytest.mark.slow
def test_cli_replay_beside_the_open_loop_gait(runs, tmp_path, capsys):
    import gymnasium as gym
    import imageio.v3 as iio

    gif = tmp_path / "out.gif"
    rc = cli(["replay", str(runs["ars"]), "--gif", str(gif), "--beside", "default",
              "--env-kwargs", json.dumps(ENV)])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "default (left): reward " in out and f"wrote {gif}" in out
    frames = iio.imread(gif, index=None)
    e = gym.make("nao_walk_env:NaoWalkResidual-v0", trial_seconds=0.02)
    w, h = e.unwrapped.render_width, e.unwrapped.render_height
    e.close()
    assert frames.ndim == 4 and frames.shape[1:3] == (h, 2 * w) and len(frames) > 1
    assert [p.name for p in tmp_path.iterdir()] == ["out.gif"]
    # a policy deployed gated on the reflex: the residual env's own keywords stay
    # out of the open-loop gait's env beside it
    gated = {**ENV, "reflex_threshold": 1.6, "reflex_stride": 0.02, "residual_after_reflex": True}
    rc = cli(["replay", str(runs["ars"]), "--gif", str(gif), "--beside", "default",
              "--env-kwargs", json.dumps(gated)])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    # and with the reflex's landing trigger: it goes with the reflex, not to the gait beside
    landing = {**gated, "reflex_landing_window": [0.45, 1.5]}
    rc = cli(["replay", str(runs["ars"]), "--gif", str(gif), "--beside", "default",
              "--env-kwargs", json.dumps(landing)])  # fmt: skip
    assert rc == 0, capsys.readouterr().err


def _corrupt(name: str, folder):
    if name == "policy.json: not JSON":
        (folder / "policy.json").write_text("{bad")
    elif name == "policy.json: not an object":
        (folder / "policy.json").write_text("[]")
    elif name == "policy.json: no algo":
        meta = json.loads((folder / "policy.json").read_text())
        del meta["algo"]
        (folder / "policy.json").write_text(json.dumps(meta))
    elif name == "policy.json: bad env kwargs":
        meta = json.loads((folder / "policy.json").read_text())
        meta["env_kwargs"] = {"nope": 1}
        (folder / "policy.json").write_text(json.dumps(meta))
    elif name == "policy.pt missing":
        (folder / "policy.pt").unlink()
    elif name == "policy.pt: not a torch file":
        (folder / "policy.pt").write_bytes(b"garbage\n")
    elif name == "policy.pt: truncated":
        (folder / "policy.pt").write_bytes((folder / "policy.pt").read_bytes()[:100])


CORRUPT = ["policy.json: not JSON", "policy.json: not an object", "policy.json: no algo",
           "policy.json: bad env kwargs", "policy.pt missing", "policy.pt: not a torch file",
           "policy.pt: truncated"]  # fmt: skip


@pytest.mark.parametrize("case", CORRUPT)
def test_cli_corrupt_policy_exit_2_nothing_written(runs, tmp_path, case, capsys):
    run = tmp_path / "run"
    shutil.copytree(runs["ars"], run)
    _corrupt(case, run)
    before = sorted(p.name for p in run.iterdir())
    out = tmp_path / "out"
    for argv in (
        ["evaluate", str(run), "--episodes", "1", "--json", str(out)],
        ["evaluate", str(run / "best.json"), "--episodes", "1", "--json", str(out)],
        ["replay", str(run), "--gif", str(out)],
        ["replay", str(run), "--gif", str(out), "--beside", "default"],
    ):
        assert cli(argv) == 2, (case, argv)
        err = error_lines(capsys.readouterr().err)
        assert len(err) == 1 and err[0].startswith("nao-walk: error: "), (case, err)
        assert "cannot load the policy" in err[0], (case, err)
        assert not out.exists()
        assert sorted(p.name for p in run.iterdir()) == before
    assert {p.name for p in tmp_path.iterdir()} == {"run"}


def test_cli_best_json_without_policy_json_is_an_error(runs, tmp_path, capsys):
    """Not the base gait open-loop in disguise: best.json's normalized is only the base gait."""
    run = tmp_path / "run"
    shutil.copytree(runs["ars"], run)
    (run / "policy.json").unlink()
    out = tmp_path / "out.json"
    for argv in (
        ["evaluate", str(run / "best.json"), "--episodes", "1", "--json", str(out)],
        ["replay", str(run / "best.json"), "--gif", str(out)],
    ):
        assert cli(argv) == 2, argv
        err = error_lines(capsys.readouterr().err)
        assert len(err) == 1 and "policy.json is missing" in err[0], err
        assert not out.exists()


# -- nao-walk compare on the residual env ------------------------------------------------


def test_compare_residual_takes_per_cycle_policies_only(tmp_path, capsys):
    for opt in ("cma", "td3", "ars,paper-es"):
        out = tmp_path / "cmp"
        rc = cli(["compare", "--env-id", "NaoWalkResidual-v0", "--optimizers", opt, "--seeds",
                  "1", "--budget", "4", "--out", str(out), "--no-progress"])  # fmt: skip
        assert rc == 2, opt
        err = error_lines(capsys.readouterr().err)
        assert len(err) == 1 and "known: ars, ppo, sac (per-cycle policies" in err[0], err
        assert not out.exists()
    # bad option values of an entry fail before the comparison folder exists
    out = tmp_path / "cmp"
    rc = cli(["compare", "--env-id", "NaoWalkResidual-v0", "--optimizers", "ars", "--seeds",
              "1", "--budget", "4", "--options", '{"ars": {"nope": 1}}', "--out", str(out),
              "--no-progress"])  # fmt: skip
    assert rc == 2 and not out.exists()
    assert len(error_lines(capsys.readouterr().err)) == 1


@pytest.mark.slow
def test_tiny_residual_comparison(tmp_path, capsys):
    out = tmp_path / "cmp"
    variants = {"flat": {}, "rough": {"terrain": "rough", "terrain_amplitude": 0.01}}
    options = {"ars": TINY["ars"], "ppo": TINY["ppo"]}
    rc = cli(["compare", "--env-id", "NaoWalkResidual-v0", "--optimizers", "ars,ppo",
              "--seeds", "1", "--budget", "4", "--variants", json.dumps(variants),
              "--options", json.dumps(options), "--env-kwargs", json.dumps({"trial_seconds": 0.2}),
              "--holdout", "2", "--backend", "serial", "--out", str(out),
              "--no-progress"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    assert (out / "report.md").is_file() and (out / "table.csv").is_file()
    cfg = json.loads((out / "compare.json").read_text())
    assert cfg["env_id"] == "nao_walk_env:NaoWalkResidual-v0"
    assert {r["kind"] for r in cfg["runs"]} == {"sb3-residual"}
    dirs = {f"{p.parent.name}/{p.name}" for p in (out / "runs").glob("*/*") if p.is_dir()}
    assert dirs == {f"{e}@{v}/seed0" for e in ("ars", "ppo") for v in variants}
    for d in sorted(dirs):
        run = out / "runs" / d
        assert (run / "policy.pt").is_file() and (run / "policy.json").is_file(), d
        st = json.loads((run / "status.json").read_text())
        assert st["complete"] and st["episodes"] == 4, d
        trials = read_trials(run)
        assert [t["episodes"][0]["reset_seed"] for t in trials] == [
            train_seed(0, i, 0) for i in range(4)
        ]
        (final,) = read_holdout(run)
        assert [e["reset_seed"] for e in final["per_episode"]] == holdout_seeds(0, 2), d
        variant = d.split("@")[1].split("/")[0]
        run_cfg = json.loads((run / "config.json").read_text())
        base = run_cfg["env_kwargs"].pop("base_gait")
        assert run_cfg["env_kwargs"] == {"trial_seconds": 0.2, **variants[variant]}, d
        assert base == [float(v) for v in nao_walk_env.GAITS["default-v0"]], d
    report = (out / "report.md").read_text()
    for e in ("ars@flat", "ars@rough", "ppo@flat", "ppo@rough"):
        assert f"`{e}`" in report


def test_imu_phase_observation_end_to_end(tmp_path, capsys):
    """A policy on the 16 IMU, contact and phase entries: its config, its 16-input weights,
    the same episodes when reloaded, and nao-walk evaluate on its run folder."""
    import torch

    from nao_walk_runs.policies import OBSERVATIONS

    out = tmp_path / "imu"
    opts = {**TINY["ars"], "delta_std": 0.5, "observation": "imu-phase"}  # moves the weights
    cfg = prepare_residual_config("ars", 8, SEED, ENV, opts, holdout=HOLDOUT)
    assert cfg["observation"] == "imu-phase" and "observation" not in cfg["options"]
    run_residual_config(out, cfg, progress=False)
    meta, act = load_policy(out)
    assert meta["observation"] == "imu-phase"
    (w, *_) = [v for k, v in torch.load(out / "policy.pt", weights_only=True).items()
               if k.endswith("weight")]  # fmt: skip
    assert tuple(w.shape) == (13, 16) and torch.any(w != 0)
    # the observation is the full one's entries, scaled alike
    part, full = make_env(meta["env_id"], ENV, "imu-phase"), make_env(meta["env_id"], ENV)
    try:
        o16, _ = part.reset(seed=7)
        o60, _ = full.reset(seed=7)
        assert o16.shape == (16,) == part.observation_space.shape
        assert np.array_equal(o16, o60[list(OBSERVATIONS["imu-phase"])])
        res = run_episodes(act, part, holdout_seeds(0, HOLDOUT))
    finally:
        part.close()
        full.close()
    assert [r for r, _ in res] == _rewards(read_holdout(out)[-1])
    js = tmp_path / "ev.json"
    assert cli(["evaluate", str(out), "--episodes", str(HOLDOUT), "--json", str(js)]) == 0
    assert [e["reward"] for e in json.loads(js.read_text())["per_episode"]] == [r for r, _ in res]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("run", "figures", "override"),
    [
        ("rl-ars-variants/ars_imu_fallpen", "rough.json", {}),
        (
            "rl-ars-variants/ars_mixed_imu_fallpen",
            "flat.json",
            {"terrain": "flat", "rough_fraction": 1.0},
        ),
        ("rl-ars-variants/ppo_imu_fallpen", "flat.json", {"terrain": "flat"}),
        ("rl-reflex/ars_reflex", "rough_seed1.json", {}),
        (
            "rl-reflex/ars_reflex16_mixed",
            "flat_seed0.json",
            {"terrain": "flat", "rough_fraction": 1.0},
        ),
        ("rl-reflex/ars_gated", "rough_seed0.json", {}),
        (  # ars_reflex deployed otherwise: gated, with the reflex chosen for the open loop
            "rl-reflex/ars_reflex",
            "../ars_reflex_gated16/rough_seed0.json",
            {"residual_after_reflex": True, "reflex_threshold": 1.6, "reflex_stride": 0.02},
        ),
        ("rl-reflex/ars_reflex_gated16_ft_seed1", "rough_seed1.json", {}),
        (  # gated, with the reflex's landing trigger added (docs/results/landing-reflex/)
            "rl-reflex/ars_reflex",
            "../../landing-reflex/gated_landing_rough_seed0.json",
            {
                "residual_after_reflex": True,
                "reflex_threshold": 1.6,
                "reflex_stride": 0.02,
                "reflex_landing_window": [0.45, 1.5],
            },
        ),
        ("landing-trained/landing_ft_seed1", "../landing_ft1_rough_seed3.json", {}),
    ],
)
def test_shipped_policies_walk_their_recorded_episodes(run, figures, override):
    """The policies of docs/results/rl-* (copied to tests/data/policies/) load (weights
    only) and walk the first held-out episodes of their recorded figures again, reward
    for reward."""
    folder = REPO / "tests" / "data" / "policies" / run
    meta, act = load_policy(folder)
    rec = json.loads((folder / figures).read_text())
    env = make_env(meta["env_id"], {**meta["env_kwargs"], **override}, meta["observation"])
    try:
        seeds = [e["reset_seed"] for e in rec["per_episode"][:2]]
        res = run_episodes(act, env, seeds)
    finally:
        env.close()
    assert [r for r, _ in res] == [e["reward"] for e in rec["per_episode"][:2]]
