"""nao_walk_runs.tally: the held-out tally, its exact paired test and its JSON-lines sets."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest

from nao_walk_runs import tally
from nao_walk_runs.tally import TallyError


def _set(seed: int, falls: list[bool], speeds: list[float] | None = None) -> dict:
    """An evaluation set of reset seeds ``100 * seed + k``, as ``nao-walk evaluate`` writes it."""
    episodes = []
    for k, f in enumerate(falls):
        e = {"reset_seed": 100 * seed + k, "fell": f}
        if speeds is not None:
            e |= {"mean_forward_speed_mps": speeds[k], "forward_distance_m": 10.0 * speeds[k]}
        episodes.append(e)
    return {"seed": seed, "episodes": len(falls), "per_episode": episodes}


def _jsonl(path: Path, *sets: dict) -> str:
    path.write_text("".join(json.dumps(s) + "\n" for s in sets))
    return str(path)


def test_sign_test_is_the_exact_binomial() -> None:
    assert tally.sign_test(0, 0) == 1.0
    assert tally.sign_test(5, 5) == pytest.approx(1.0)
    assert tally.sign_test(6, 0) == pytest.approx(2 / 64)
    # 12 against 5: 2 * P(X <= 5), X ~ Bin(17, 1/2)
    tail = sum(math.comb(17, k) for k in range(6)) / 2**17
    assert tally.sign_test(12, 5) == pytest.approx(2 * tail)
    assert tally.sign_test(5, 12) == tally.sign_test(12, 5)


def test_table_pairs_episodes_by_reset_seed(tmp_path) -> None:
    # a's sets in one JSON-lines file; b's as two lone `evaluate --json` files, seeds swapped
    a = [
        _jsonl(
            tmp_path / "a.jsonl",
            _set(3, [False, False, True, True]),
            _set(4, [False] * 2 + [True] * 2),
        )
    ]
    b = []
    for s in (4, 3):
        (tmp_path / f"b{s}.json").write_text(json.dumps(_set(s, [False, True, False, True])))
        b.append(str(tmp_path / f"b{s}.json"))
    lines = tally.table({"a": a, "b": b}, against="a").splitlines()
    assert lines[0] == "| | seed 3 | seed 4 | in all | paired against a |"
    assert lines[2] == "| a | 2/4 | 2/4 | 4/8 (50 %) | |"
    # b crosses episode 2 where a falls, and falls on episode 1 where a crosses: per seed
    assert lines[3] == "| b | 2/4 | 2/4 | 4/8 (50 %) | +2 / -2, p = 1.00 |"


def test_table_counts_a_one_sided_gain(tmp_path) -> None:
    ref = _jsonl(tmp_path / "ref.jsonl", _set(0, [True] * 6 + [False] * 2))
    new = _jsonl(tmp_path / "new.jsonl", _set(0, [False] * 8))
    lines = tally.table({"ref": [ref], "new": [new]}, against="ref").splitlines()
    assert lines[2] == "| ref | 2/8 | 2/8 (25 %) | |"
    assert lines[3] == f"| new | 8/8 | 8/8 (100 %) | +6 / -0, p = {2 / 64:.2f} |"


def test_table_refuses_mismatched_sets(tmp_path) -> None:
    a = [_jsonl(tmp_path / "a.jsonl", _set(3, [False]))]
    b = [_jsonl(tmp_path / "b.jsonl", _set(4, [False]))]
    with pytest.raises(TallyError, match="seeds"):
        tally.table({"a": a, "b": b}, against=None)
    twice = [_jsonl(tmp_path / "c.jsonl", _set(3, [False]), _set(3, [True]))]
    with pytest.raises(TallyError, match="two sets of evaluation seed 3"):
        tally.table({"c": twice}, against=None)
    other = _set(3, [False])
    other["per_episode"][0]["reset_seed"] = 7
    with pytest.raises(TallyError, match="other reset seeds"):
        tally.table({"a": a, "d": [_jsonl(tmp_path / "d.jsonl", other)]}, against=None)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('{"seed": 0, "per_episode": [{"reset_seed": 1, "fell": false}]}\n{not json\n', "line 2"),
        ('{"per_episode": [{"reset_seed": 1, "fell": false}]}\n', "no 'seed'"),
        ('{"seed": 0, "per_episode": [{"reset_seed": 1, "fell": 0}]}\n', "'fell'"),
        ('{"seed": 0, "per_episode": [{"fell": true}]}\n', "reset_seed"),
        ('{"seed": 0, "per_episode": []}\n', "per_episode"),
        ("\n", "no evaluation set"),
    ],
)
def test_read_sets_refuses_what_is_not_a_set(tmp_path, text, match) -> None:
    path = tmp_path / "x.jsonl"
    path.write_text(text)
    with pytest.raises(TallyError, match=match):
        tally.read_sets(path)
    with pytest.raises(TallyError, match="cannot read"):
        tally.read_sets(tmp_path / "missing.jsonl")


def test_append_and_write_sets_round_trip(tmp_path) -> None:
    path = tmp_path / "sets.jsonl"
    tally.append_set(path, _set(5, [False, True]))
    tally.append_set(path, _set(2, [True]))
    assert [s["seed"] for s in tally.read_sets(path)] == [5, 2]
    assert len(path.read_text().splitlines()) == 2  # one line per set
    with pytest.raises(TallyError, match="seed 5 already"):
        tally.append_set(path, _set(5, [False]))
    with pytest.raises(TallyError, match=".jsonl"):
        tally.append_set(tmp_path / "sets.json", _set(1, [False]))
    whole = tmp_path / "whole.jsonl"
    tally.write_sets(whole, tally.read_sets(path))
    assert tally.read_sets(whole) == [_set(2, [True]), _set(5, [False, True])]  # by seed
    with pytest.raises(TallyError, match="same evaluation seed"):
        tally.write_sets(whole, [_set(1, [False]), _set(1, [True])])


def test_speed_table_pairs_resets(tmp_path) -> None:
    ref = [_jsonl(tmp_path / "r.jsonl", _set(1, [False] * 3, [0.30, 0.31, 0.32]))]
    new = [_jsonl(tmp_path / "n.jsonl", _set(1, [False, False, True], [0.30, 0.10, 0.32]))]
    lines = tally.speed_table({"ref": ref, "new": new}, against="ref").splitlines()
    assert lines[0].startswith(
        "| | resets | crossed | speed, mean +- sd (median), m/s | below 0.25"
    )
    assert lines[2] == "| ref | 3 | 3 | 0.310 +- 0.010 (0.310) | 0 | | |"
    # mean (0.30 + 0.10 + 0.32) / 3, sd about 0.121; one reset 0.21 m/s slower; two the same trial
    mean = (0.30 + 0.10 + 0.32) / 3
    sd = math.sqrt(sum((v - mean) ** 2 for v in (0.30, 0.10, 0.32)) / 2)
    assert (
        lines[3]
        == f"| new | 3 | 2 | {mean:.3f} +- {sd:.3f} (0.300) | 1 | {-0.21 / 3:+.4f} | 2 of 3 |"
    )


def test_speed_table_refuses_records_without_speeds(tmp_path) -> None:
    a = [_jsonl(tmp_path / "a.jsonl", _set(3, [False]))]
    with pytest.raises(TallyError, match="speed"):
        tally.speed_table({"a": a}, against=None)


def test_main_prints_the_table_and_reports_bad_input(tmp_path, capsys) -> None:
    a = _jsonl(tmp_path / "a.jsonl", _set(0, [False, True]))
    b = _jsonl(tmp_path / "b.jsonl", _set(0, [False, False]))
    assert tally.main(["--policy", "a", a, "--policy", "b", b, "--against", "a"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[3] == "| b | 2/2 | 2/2 (100 %) | +1 / -0, p = 1.00 |"
    for argv, match in [
        (["--policy", "a", a, "--against", "z"], "'z' is not among the policies (a)"),
        (["--policy", "a", a, "--policy", "a", b], "given twice"),
        (["--policy", "a"], "a name and at least one file"),
        (["--policy", "a", str(tmp_path / "no.jsonl")], "cannot read"),
    ]:
        assert tally.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("nao-walk tally: error: ") and match in err, err
        assert len(err.strip().splitlines()) == 1


def test_add_parser_registers_the_subcommand(tmp_path, capsys) -> None:
    parser = argparse.ArgumentParser(prog="nao-walk")
    tally.add_parser(parser.add_subparsers(dest="command"))
    a = _jsonl(tmp_path / "a.jsonl", _set(0, [False] * 3, [0.3, 0.3, 0.2]))
    args = parser.parse_args(["tally", "--speed", "--slow", "0.25", "--policy", "a", a])
    assert args.func(args) == 0
    assert capsys.readouterr().out.splitlines()[2] == "| a | 3 | 3 | 0.267 +- 0.058 (0.300) | 1 |"


def test_reads_the_shipped_sets() -> None:
    """The shipped sets of one policy in tests/data read as the evaluation seed they name."""
    data = Path(__file__).resolve().parent / "data" / "policies" / "rl-reflex"
    (s,) = tally.read_sets(data / "ars_reflex" / "rough_seed1.json")
    assert s["seed"] == 1 and len(s["per_episode"]) == s["episodes"] == 20
    out = tally.table({"gated": [str(data / "ars_reflex_gated16" / "rough_seed0.json")]}, None)
    assert out.splitlines()[0] == "| | seed 0 | in all |"


def test_evaluate_appends_sets_that_tally_reads(tmp_path, capsys):
    """``nao-walk evaluate --jsonl``: one line per evaluation seed; a taken seed or a
    file that is not ``.jsonl`` is refused before any episode runs, the file untouched."""
    from nao_walk_runs.cli import main

    out = tmp_path / "sets.jsonl"
    kw = '{"trial_seconds": 0.3}'
    for seed in (0, 1):
        args = [
            "evaluate",
            "default",
            "--episodes",
            "2",
            "--seed",
            str(seed),
            "--backend",
            "serial",
        ]
        assert main([*args, "--env-kwargs", kw, "--jsonl", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert [json.loads(x)["seed"] for x in lines] == [0, 1]
    before = out.read_bytes()
    args = ["evaluate", "default", "--episodes", "2", "--seed", "1", "--backend", "serial"]
    assert main([*args, "--env-kwargs", kw, "--jsonl", str(out)]) == 2
    assert main([*args, "--jsonl", str(tmp_path / "sets.json")]) == 2
    assert out.read_bytes() == before and not (tmp_path / "sets.json").exists()
    err = capsys.readouterr().err
    assert "already" in err and ".jsonl file" in err


def test_evaluate_set_walks_a_named_set_that_tally_reads(tmp_path, capsys):
    """``nao-walk evaluate --set claim1``: the named set's first episodes, its name as the
    set's label; named sets sort after evaluation seeds; --set with --seed is refused."""
    from nao_walk_runs.cli import main
    from nao_walk_runs.evaluation import named_seeds

    out = tmp_path / "sets.jsonl"
    base = ["evaluate", "default", "--episodes", "2", "--backend", "serial"]
    base += ["--env-kwargs", '{"trial_seconds": 0.3}', "--jsonl", str(out)]
    for which in (["--set", "claim2"], ["--seed", "3"], ["--set", "claim1"]):
        assert main([*base, *which]) == 0
    sets = tally.read_sets(out)
    assert [s["seed"] for s in sets] == ["claim2", 3, "claim1"]
    assert [e["reset_seed"] for e in sets[0]["per_episode"]] == named_seeds("claim2", 2)
    tally.write_sets(out, sets)
    assert [s["seed"] for s in tally.read_sets(out)] == [3, "claim1", "claim2"]
    before = out.read_bytes()
    assert main([*base, "--set", "claim1"]) == 2  # taken
    assert main([*base, "--set", "claim1", "--seed", "0"]) == 2
    assert main([*base, "--set", "claim4"]) == 2
    assert out.read_bytes() == before
    err = capsys.readouterr().err
    assert "already" in err and "not both" in err and "one of validation" in err


def test_gzipped_sets_read_and_write_as_the_plain_lines(tmp_path) -> None:
    """``.jsonl.gz``: the gzip of the same lines, read by read_sets and tally, written
    deterministically by write_sets; append_set refuses it (plain ``.jsonl`` only)."""
    import gzip

    plain = tmp_path / "sets.jsonl"
    tally.append_set(plain, _set(3, [False, True]))
    tally.append_set(plain, _set(1, [True]))
    packed = tmp_path / "sets.jsonl.gz"
    tally.write_sets(packed, tally.read_sets(plain))
    first = packed.read_bytes()
    assert gzip.decompress(first).decode() == "".join(
        json.dumps(s) + "\n" for s in (_set(1, [True]), _set(3, [False, True]))
    )
    assert tally.read_sets(packed) == [_set(1, [True]), _set(3, [False, True])]
    tally.write_sets(packed, tally.read_sets(packed))
    assert packed.read_bytes() == first  # no time stamp: the same sets, the same bytes
    assert tally.table({"a": [str(packed)]}, None) == tally.table({"a": [str(plain)]}, None)
    with pytest.raises(TallyError, match="not its gzip"):
        tally.append_set(packed, _set(5, [False]))
    assert packed.read_bytes() == first
    (tmp_path / "bad.jsonl.gz").write_bytes(b"not gzip")
    (tmp_path / "torn.jsonl.gz").write_bytes(first[:-12])
    for name in ("bad.jsonl.gz", "torn.jsonl.gz", "missing.jsonl.gz"):
        with pytest.raises(TallyError, match="cannot read"):
            tally.read_sets(tmp_path / name)
