"""``nao-walk tally``: floors crossed per held-out set, with exact paired tests.

An *evaluation set* is what one ``nao-walk evaluate --seed S --json`` writes:
its evaluation seed ``seed`` (or, with ``--set NAME``, the named set's name:
``validation``, ``claim1``...), its figures and ``per_episode``, one record per
held-out reset seed. A study keeps the sets of one policy (or deployment) on
one kind of floor in one JSON-lines file, one set per line
(:func:`append_set` writes them), or in its gzip (``.jsonl.gz``, as the
studies commit them: :func:`write_sets` writes one); a lone ``evaluate --json``
file is read as one set.

Each ``--policy NAME FILE [FILE ...]`` names one policy and the files of its
sets; every policy needs the same evaluation seeds. The same seed gives every
policy the same reset seeds, so the same floors: the comparison with
``--against`` is paired per episode (floors one policy crosses and the other
does not, and the reverse: an exact two-sided sign test on those, McNemar's
exact test). Prints a markdown table::

    nao-walk tally --against reflex \\
        --policy reflex reflex_rough.jsonl --policy ft1 ft1_rough.jsonl

With ``--speed`` (for flat ground, where every policy crosses nearly every
reset) the table is of walking speed instead: mean +- sd and median over all
resets, the resets slower than ``--slow`` m/s, and, paired with ``--against``
on the same resets, the mean speed difference and the resets whose trial is
the same, bit for bit (the same forward distance).
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import sys
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .atomic import atomic_write_bytes, atomic_write_text
from .task import EVAL_SETS

#: Per policy, ``{reset seed: episode}`` per evaluation seed.
Records = dict[str, list[dict[int, dict[str, Any]]]]


class TallyError(ValueError):
    """Unreadable or mismatched evaluation sets, or bad arguments (one line, exit code 2)."""


def check_set(record: Mapping[str, Any], where: str = "a set") -> None:
    """Refuse a record that is not an evaluation set (an int ``seed``, episodes with reset seeds).

    :param record: the parsed record.
    :param where: how an error names it.
    :raises TallyError: the record is not an evaluation set.
    """
    if not isinstance(record, Mapping):
        raise TallyError(f"{where}: not a JSON object")
    seed = record.get("seed")
    if not _is_set_label(seed):
        raise TallyError(f"{where}: no 'seed' (an integer evaluation seed or a named set)")
    eps = record.get("per_episode")
    if not isinstance(eps, list) or not eps:
        raise TallyError(f"{where}: no 'per_episode' list")
    for e in eps:
        if not isinstance(e, Mapping) or not isinstance(e.get("reset_seed"), int):
            raise TallyError(f"{where}: an episode without an integer 'reset_seed'")
        if not isinstance(e.get("fell"), bool):
            raise TallyError(f"{where}: an episode's 'fell' is not true or false")


def _is_set_label(seed: Any) -> bool:
    """An evaluation set's label: an int evaluation seed, or a named set (``claim1``...)."""
    if isinstance(seed, str):
        return seed in EVAL_SETS
    return isinstance(seed, int) and not isinstance(seed, bool)


def set_order(seed: int | str) -> tuple[int, int | str]:
    """Sort key of set labels: evaluation seeds in order, then the named sets in theirs."""
    return (1, EVAL_SETS.index(seed)) if isinstance(seed, str) else (0, seed)


def _is_gzip(path: Path) -> bool:
    """A ``.jsonl.gz`` file of sets: the gzip of the ``.jsonl`` lines."""
    return path.name.endswith(".jsonl.gz")


def read_sets(path: Path) -> list[dict[str, Any]]:
    """The evaluation sets of one file: one per line of a ``.jsonl`` file, else the file's one.

    :param path: a ``.jsonl`` file of sets (or its gzip, ``.jsonl.gz``), or one
        ``nao-walk evaluate --json`` file.
    :raises TallyError: the file is missing, not valid JSON, or holds something else.
    """
    path = Path(path)
    try:
        if _is_gzip(path):
            text = gzip.decompress(path.read_bytes()).decode("utf-8")
        else:
            text = path.read_text(encoding="utf-8")
    except OSError as exc:  # gzip.BadGzipFile too
        raise TallyError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except (EOFError, zlib.error, UnicodeDecodeError) as exc:  # a torn or corrupt gzip
        raise TallyError(f"{path}: cannot read ({exc})") from exc
    if path.suffix == ".jsonl" or _is_gzip(path):
        lines = [(k + 1, line) for k, line in enumerate(text.split("\n")) if line.strip()]
    else:
        lines = [(0, text)]
    sets = []
    for k, line in lines:
        where = f"{path}, line {k}" if k else str(path)
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            raise TallyError(f"{where}: not valid JSON ({exc.msg})") from exc
        check_set(record, where)
        sets.append(record)
    if not sets:
        raise TallyError(f"{path}: no evaluation set in it")
    return sets


def append_set(path: Path, record: Mapping[str, Any]) -> None:
    """Append one evaluation set to a JSON-lines file as one line (flushed and fsynced).

    :param path: the ``.jsonl`` file (made if missing); not its gzip: a committed
        ``.jsonl.gz`` is read back with :func:`read_sets` and rewritten with :func:`write_sets`.
    :param record: a set as ``nao-walk evaluate --json`` writes it.
    :raises TallyError: the record is not a set, or the file holds a set of its seed already.
    """
    path = Path(path)
    if _is_gzip(path):
        raise TallyError(
            f"{path}: sets are appended to a plain .jsonl file, not its gzip "
            "(read it with read_sets, add the set, rewrite it with write_sets)"
        )
    if path.suffix != ".jsonl":
        raise TallyError(f"{path}: evaluation sets go to a .jsonl file")
    check_set(record, f"the set for {path}")
    if path.exists() and path.stat().st_size:
        if record["seed"] in {s["seed"] for s in read_sets(path)}:
            raise TallyError(f"{path} holds a set of evaluation seed {record['seed']} already")
    line = json.dumps(dict(record), allow_nan=False) + "\n"
    with open(path, "a", encoding="utf-8") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def write_sets(path: Path, records: Sequence[Mapping[str, Any]]) -> None:
    """Write evaluation sets to a JSON-lines file whole (atomically), in order of seed.

    A ``.jsonl.gz`` path gets the gzip of the same lines, deterministic (no name, no
    time stamp in its header), so the same sets give the same bytes.

    :param path: the ``.jsonl`` file, or ``.jsonl.gz``.
    :param records: the sets, each of another evaluation seed.
    :raises TallyError: a record is not a set, or two share a seed.
    """
    for r in records:
        check_set(r, f"a set for {path}")
    seeds = [r["seed"] for r in records]
    if len(set(seeds)) != len(seeds):
        raise TallyError(f"{path}: two sets of the same evaluation seed")
    ordered = sorted(records, key=lambda r: set_order(r["seed"]))
    text = "".join(json.dumps(dict(r), allow_nan=False) + "\n" for r in ordered)
    if _is_gzip(Path(path)):
        atomic_write_bytes(Path(path), gzip.compress(text.encode("utf-8"), 9, mtime=0))
    else:
        atomic_write_text(Path(path), text)


def sign_test(b: int, c: int) -> float:
    """Exact two-sided p of ``b`` against ``c`` discordant pairs under p = 1/2.

    :param b: pairs the policy wins.
    :param c: pairs it loses.
    """
    if b + c == 0:
        return 1.0
    from scipy.stats import binomtest  # here: the CLI imports this module for its parser

    return float(binomtest(b, b + c, 0.5).pvalue)


def _policy_sets(name: str, files: Sequence[str]) -> dict[int, dict[int, dict[str, Any]]]:
    """``{evaluation seed: {reset seed: episode}}`` of one policy's files."""
    by_seed: dict[int, dict[int, dict[str, Any]]] = {}
    for f in files:
        for s in read_sets(Path(f)):
            if s["seed"] in by_seed:
                raise TallyError(f"{name}: two sets of evaluation seed {s['seed']}")
            by_seed[s["seed"]] = {e["reset_seed"]: e for e in s["per_episode"]}
    return by_seed


def load(policies: Mapping[str, Sequence[str]]) -> tuple[list[int], Records]:
    """Every policy's episodes per evaluation seed, the seeds and reset seeds checked alike.

    :param policies: ``{name: files}``.
    :return: the evaluation seeds (sorted) and, per policy, ``{reset seed: episode}`` per seed.
    :raises TallyError: a policy has other seeds or reset seeds than the first.
    """
    runs: Records = {}
    seeds: list[int] = []
    for name, files in policies.items():
        by_seed = _policy_sets(name, files)
        if not seeds:
            seeds = sorted(by_seed, key=set_order)
        elif sorted(by_seed, key=set_order) != seeds:
            got = sorted(by_seed, key=set_order)
            raise TallyError(f"{name}: seeds {got}, not the first policy's {seeds}")
        runs[name] = [by_seed[s] for s in seeds]
    first = runs[next(iter(runs))]
    for name, sets in runs.items():
        for s, ref, got in zip(seeds, first, sets, strict=True):
            if ref.keys() != got.keys():
                raise TallyError(f"{name}: seed {s} has other reset seeds than the first policy")
    return seeds, runs


def _p_text(p: float) -> str:
    return f"p = {p:.2f}" if p >= 0.01 else f"p = {p:.1g}"


def table(policies: Mapping[str, Sequence[str]], against: str | None) -> str:
    """The markdown table of crossings per seed, in all, and paired against ``against``.

    :param policies: ``{name: files}``.
    :param against: the policy the others are paired against, or None.
    """
    seeds, records = load(policies)
    runs = {
        name: [{k: not e["fell"] for k, e in d.items()} for d in sets]
        for name, sets in records.items()
    }
    head = "| | " + " | ".join(f"seed {s}" for s in seeds) + " | in all |"
    if against:
        head += f" paired against {against} |"
    lines = [head, "|---" * (len(seeds) + 2 + bool(against)) + "|"]
    for name, sets in runs.items():
        cells = [f"{sum(d.values())}/{len(d)}" for d in sets]
        total = sum(sum(d.values()) for d in sets)
        n = sum(len(d) for d in sets)
        row = f"| {name} | " + " | ".join(cells) + f" | {total}/{n} ({100 * total / n:.0f} %) |"
        if against and name == against:
            row += " |"
        elif against:
            b = c = 0
            for mine, ref in zip(sets, runs[against], strict=True):
                for k, ok in mine.items():
                    b += ok and not ref[k]
                    c += ref[k] and not ok
            row += f" +{b} / -{c}, {_p_text(sign_test(b, c))} |"
        lines.append(row)
    return "\n".join(lines)


def _speeds(records: Records, seeds: list[int]) -> dict[str, dict[tuple[int, int], dict]]:
    """Episodes keyed by (evaluation seed, reset seed): two sets may share a reset seed."""
    flat = {
        name: {(s, k): e for s, d in zip(seeds, sets, strict=True) for k, e in d.items()}
        for name, sets in records.items()
    }
    for name, eps in flat.items():
        for e in eps.values():
            try:
                float(e["mean_forward_speed_mps"]), float(e["forward_distance_m"])
            except (KeyError, TypeError, ValueError) as exc:
                raise TallyError(
                    f"{name}: an episode without its speed and distance ({exc})"
                ) from exc
    return flat


def speed_table(
    policies: Mapping[str, Sequence[str]], against: str | None, slow: float = 0.25
) -> str:
    """The markdown table of walking speeds over all resets, paired against ``against``.

    :param policies: ``{name: files}``.
    :param against: the policy the others are paired against, or None.
    :param slow: speed (m/s) below which a reset counts as slowed.
    """
    seeds, records = load(policies)
    flat = _speeds(records, seeds)
    head = f"| | resets | crossed | speed, mean +- sd (median), m/s | below {slow} m/s |"
    if against:
        head += f" paired against {against}: mean difference, m/s | the same trial, bit for bit |"
    lines = [head, "|---" * (5 + 2 * bool(against)) + "|"]
    for name, eps in flat.items():
        v = [float(e["mean_forward_speed_mps"]) for e in eps.values()]
        n = len(v)
        mean = sum(v) / n
        sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (n - 1)) if n > 1 else 0.0
        srt = sorted(v)
        median = (srt[(n - 1) // 2] + srt[n // 2]) / 2
        ok = sum(not e["fell"] for e in eps.values())
        row = (
            f"| {name} | {n} | {ok} | {mean:.3f} +- {sd:.3f} ({median:.3f}) "
            f"| {sum(x < slow for x in v)} |"
        )
        if against and name == against:
            row += " | |"
        elif against:
            ref = flat[against]
            diff = sum(
                float(e["mean_forward_speed_mps"]) - float(ref[k]["mean_forward_speed_mps"])
                for k, e in eps.items()
            )
            same = sum(
                e["forward_distance_m"] == ref[k]["forward_distance_m"] for k, e in eps.items()
            )
            row += f" {diff / n:+.4f} | {same} of {n} |"
        lines.append(row)
    return "\n".join(lines)


DESCRIPTION = __doc__.split("\n\n")[0].replace("``", "")


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        nargs="+",
        action="append",
        metavar="NAME FILE",
        default=[],
        required=True,
        help="a policy's name and its files of evaluation sets (.jsonl, or evaluate --json files)",
    )
    p.add_argument("--against", help="the policy the others are paired against")
    p.add_argument("--speed", action="store_true", help="a table of speeds (flat ground)")
    p.add_argument("--slow", type=float, default=0.25, help="with --speed: slowed below (m/s)")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``tally`` subcommand (its function in ``func``) on a CLI's subparsers.

    :param subparsers: what ``ArgumentParser.add_subparsers`` returned.
    :return: the subcommand's parser.
    """
    p = subparsers.add_parser("tally", help=DESCRIPTION, description=DESCRIPTION)
    _arguments(p)
    p.set_defaults(func=run)
    return p


def _policies(args: argparse.Namespace) -> dict[str, list[str]]:
    """``{name: files}`` from ``--policy``, checked."""
    if any(len(p) < 2 for p in args.policy):
        raise TallyError("--policy takes a name and at least one file")
    policies = {p[0]: p[1:] for p in args.policy}
    if len(policies) != len(args.policy):
        raise TallyError("a policy name is given twice")
    if args.against and args.against not in policies:
        known = ", ".join(policies)
        raise TallyError(f"--against {args.against!r} is not among the policies ({known})")
    if args.speed and not args.slow > 0:
        raise TallyError("--slow must be > 0 (m/s)")
    return policies


def run(args: argparse.Namespace) -> int:
    """Print the table the arguments ask for.

    :param args: parsed ``tally`` arguments.
    :return: exit code (0 ok, 2 bad input, reported as one line on stderr).
    """
    try:
        policies = _policies(args)
        if args.speed:
            out = speed_table(policies, args.against, args.slow)
        else:
            out = table(policies, args.against)
    except TallyError as exc:
        print(f"nao-walk tally: error: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m nao_walk_runs.tally``: the subcommand on its own.

    :param argv: arguments (default ``sys.argv[1:]``).
    :return: exit code.
    """
    p = argparse.ArgumentParser(prog="nao-walk tally", description=DESCRIPTION)
    _arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
