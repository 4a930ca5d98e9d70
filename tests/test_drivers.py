"""The driver registry: the installed drivers found by entry point, compare's entries routed
to the one driver that takes their name on the env, duplicates refused, policies loaded
through the driver of their env."""

from __future__ import annotations

import dataclasses

import pytest

from nao_walk_runs.compare import prepare_comparison
from nao_walk_runs.drivers import ASK_TELL, DriverRegistry, default_registry, load_entry_points
from nao_walk_runs.errors import RunError
from nao_walk_runs.policies import policy_folder

V0, RESIDUAL = "nao_walk_env:NaoWalk-v0", "nao_walk_env:NaoWalkResidual-v0"


def test_installed_drivers_are_found_through_their_entry_points():
    reg = DriverRegistry()
    load_entry_points(reg)  # no built-in: the package metadata alone
    assert reg.kinds() == ["optimize", "sb3", "sb3-residual"]
    assert reg.get("optimize") is ASK_TELL
    assert reg.env_ids() == {
        "NaoWalk-v0": V0,
        "NaoWalk-v1": "nao_walk_env:NaoWalk-v1",
        "NaoWalkResidual-v0": RESIDUAL,
        "NaoWalkResidual-v1": "nao_walk_env:NaoWalkResidual-v1",
        "T1Walk-v0": "nao_walk_env:T1Walk-v0",
        "T1Walk-v1": "nao_walk_env:T1Walk-v1",
        "T1Walk-v2": "nao_walk_env:T1Walk-v2",
    }
    assert [d.kind for d in reg.on("T1Walk-v0")] == ["optimize"]
    for v in ("v0", "v1"):
        assert [d.kind for d in reg.on(f"NaoWalk-{v}")] == ["optimize", "sb3"]
        assert [d.kind for d in reg.on(f"NaoWalkResidual-{v}")] == ["sb3-residual"]


def test_compare_runs_carry_the_comparisons_env_id():
    cfg = prepare_comparison("paper-es,sac", seeds=1, budget=80, env_id="NaoWalk-v1")
    assert {r["config"]["env_id"] for r in cfg["runs"]} == {"nao_walk_env:NaoWalk-v1"}


@pytest.mark.parametrize(
    ("name", "env_id", "kind"),
    [
        ("cma", "NaoWalk-v0", "optimize"),
        ("paper-es", V0, "optimize"),
        ("sac", "NaoWalk-v0", "sb3"),
        ("td3", "NaoWalk-v0", "sb3"),
        ("sac", "NaoWalkResidual-v0", "sb3-residual"),
        ("ars", RESIDUAL, "sb3-residual"),
    ],
)
def test_an_entry_goes_to_the_driver_that_takes_its_name_on_the_env(name, env_id, kind):
    assert default_registry().for_entry(name, env_id).kind == kind


def test_unknown_entries_name_every_valid_choice():
    reg = default_registry()
    with pytest.raises(RunError) as e:
        reg.for_entry("dqn", "NaoWalk-v0")
    msg = str(e.value)
    assert msg.startswith("unknown optimizer 'dqn' on NaoWalk-v0; known: ")
    assert (
        "cma, ngopt, paper-es, random (optimizer plugins" in msg
        and "ars, ppo, sac, td3 (SB3" in msg
    )
    with pytest.raises(RunError, match=r"on NaoWalkResidual-v0; known: ars, ppo, sac \(per-cycle"):
        reg.for_entry("td3", "NaoWalkResidual-v0")
    with pytest.raises(RunError, match="unknown driver 'nope'; known: optimize, sb3, sb3-residual"):
        reg.get("nope")


def test_duplicates_are_refused():
    reg = default_registry()
    reg.register("optimize", "nao_walk_runs.drivers:ASK_TELL")  # the same target: no duplicate
    with pytest.raises(RunError, match="driver 'sb3' registered twice"):
        reg.register("sb3", "baselines.sb3_residual:DRIVER")
    # a second driver that takes the optimizers' names on the same env
    reg.register("copy", dataclasses.replace(ASK_TELL, kind="copy"))
    with pytest.raises(RunError, match="'cma' on NaoWalk-v0 is taken by drivers copy and optimize"):
        reg.for_entry("cma", "NaoWalk-v0")
    assert reg.for_entry("sac", "NaoWalk-v0").kind == "sb3"  # names no other driver takes
    with pytest.raises(RunError, match="entry cma@full: 'cma' on NaoWalk-v0 is taken by drivers"):
        prepare_comparison("cma", seeds=1, budget=12, check_env=False, registry=reg)


def test_a_target_must_be_the_driver_of_its_kind():
    reg = DriverRegistry()
    reg.register("sb3", "baselines.sb3_residual:DRIVER")  # another driver's object
    with pytest.raises(RunError, match=r"driver 'sb3' \(baselines.sb3_residual:DRIVER\) is not"):
        reg.get("sb3")
    reg.register("gone", "no_such_module:DRIVER")
    with pytest.raises(RunError, match="driver 'gone' .* failed to load"):
        reg.get("gone")


def test_comparison_records_each_runs_driver():
    cfg = prepare_comparison("random,cma,sac", seeds=1, budget=24, check_env=False)
    kinds = {r["entry"]: r["kind"] for r in cfg["runs"]}
    assert kinds == {"random@full": "optimize", "cma@full": "optimize", "sac@full": "sb3"}
    known = "known: NaoWalk-v0, NaoWalk-v1, T1Walk-v0, T1Walk-v1, T1Walk-v2, NaoWalkRes"
    with pytest.raises(RunError, match=f"unknown env 'NaoWalk-v9'; {known}"):
        prepare_comparison("cma", seeds=1, budget=24, env_id="NaoWalk-v9")


def test_policies_load_through_the_driver_of_their_env(tmp_path):
    reg = default_registry()
    assert reg.for_policy({"env_id": RESIDUAL}).kind == "sb3-residual"
    with pytest.raises(RunError, match="no one driver loads policies on nao_walk_env:NaoWalk-v0"):
        reg.for_policy({"env_id": V0})
    assert policy_folder(tmp_path) is None
    (tmp_path / "policy.json").write_text("{}")
    assert policy_folder(tmp_path) == policy_folder(tmp_path / "best.json") == tmp_path
