"""Floors crossed per held-out set, and exact paired tests, from ``nao-walk evaluate --json`` files.

Each ``--policy NAME FILE [FILE ...]`` names one policy (or deployment) and
its evaluation files, one per evaluation seed (each file records its own);
every policy needs the same seeds. The
same ``--seed`` gives every policy the same reset seeds, so the same floors:
the comparison with ``--against`` is paired per episode (floors one policy
crosses and the other does not, and the reverse: an exact two-sided sign
test on those, McNemar's exact test). Prints a markdown table.

    python benchmarks/heldout_table.py --against reflex \\
        --policy reflex out/reflex_rough_seed*.json --policy ft1 out/ft1_rough_seed*.json

With ``--speed`` (for flat ground, where every policy crosses nearly every
reset) the table is of walking speed instead: mean +- sd and median over all
resets, the resets slower than ``--slow`` m/s, and, paired with ``--against``
on the same resets, the mean speed difference and the resets whose trial is
the same, bit for bit (the same forward distance).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def episodes(path: Path) -> tuple[int, dict[int, dict]]:
    """The evaluation seed of one file and ``{reset seed: its per-episode record}``."""
    try:
        data = json.loads(path.read_text())
        out = {int(e["reset_seed"]): e for e in data["per_episode"]}
        if not all(isinstance(e["fell"], bool) for e in out.values()):
            raise TypeError("an episode's fell is not true or false")
        return int(data["seed"]), out
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"{path}: not a readable nao-walk evaluate --json file ({e})") from e


def sign_test(b: int, c: int) -> float:
    """Exact two-sided p of ``b`` against ``c`` discordant pairs under p = 1/2."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _load(policies: dict[str, list[str]]) -> tuple[list[int], dict[str, list[dict[int, dict]]]]:
    """Every policy's records per evaluation seed, the seeds and reset seeds checked alike."""
    runs: dict[str, list[dict[int, dict]]] = {}
    seeds: list[int] = []
    for name, files in policies.items():
        by_seed = dict(episodes(Path(f)) for f in files)
        if len(by_seed) != len(files):
            raise SystemExit(f"{name}: two files of the same evaluation seed")
        if not seeds:
            seeds = sorted(by_seed)
        elif sorted(by_seed) != seeds:
            raise SystemExit(f"{name}: seeds {sorted(by_seed)}, not the first policy's {seeds}")
        runs[name] = [by_seed[s] for s in seeds]
    first = runs[next(iter(runs))]
    for name, sets in runs.items():
        for s, ref, got in zip(seeds, first, sets, strict=True):
            if ref.keys() != got.keys():
                raise SystemExit(f"{name}: seed {s} has other reset seeds than the first policy")
    return seeds, runs


def table(policies: dict[str, list[str]], against: str | None) -> str:
    """The markdown table of crossings per seed, in all, and paired against ``against``."""
    seeds, records = _load(policies)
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
        if against:
            if name == against:
                row += " |"
            else:
                b = c = 0
                for mine, ref in zip(sets, runs[against], strict=True):
                    for k, ok in mine.items():
                        b += ok and not ref[k]
                        c += ref[k] and not ok
                pv = sign_test(b, c)
                row += (
                    f" +{b} / -{c}, p = {pv:.2f} |"
                    if pv >= 0.01
                    else f" +{b} / -{c}, p = {pv:.1g} |"
                )
        lines.append(row)
    return "\n".join(lines)


def speed_table(policies: dict[str, list[str]], against: str | None, slow: float = 0.25) -> str:
    """The markdown table of walking speeds over all resets, paired against ``against``.

    :param slow: speed (m/s) below which a reset counts as slowed.
    """
    seeds, records = _load(policies)
    # keyed by (evaluation seed, reset seed): two sets may share a reset seed
    flat = {
        name: {(s, k): e for s, d in zip(seeds, sets, strict=True) for k, e in d.items()}
        for name, sets in records.items()
    }
    for name, eps in flat.items():
        for e in eps.values():
            try:
                float(e["mean_forward_speed_mps"]), float(e["forward_distance_m"])
            except (KeyError, TypeError, ValueError) as exc:
                raise SystemExit(
                    f"{name}: an episode without its speed and distance ({exc})"
                ) from exc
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
        if against:
            if name == against:
                row += " | |"
            else:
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--policy", nargs="+", action="append", metavar="NAME FILE", default=[], required=True
    )
    ap.add_argument("--against", help="the policy the others are paired against")
    ap.add_argument("--speed", action="store_true", help="a table of speeds (flat ground)")
    ap.add_argument("--slow", type=float, default=0.25, help="with --speed: slowed below (m/s)")
    args = ap.parse_args()
    if any(len(p) < 2 for p in args.policy):
        ap.error("--policy takes a name and at least one file")
    policies = {p[0]: p[1:] for p in args.policy}
    if len(policies) != len(args.policy):
        ap.error("a policy name is given twice")
    if args.against and args.against not in policies:
        ap.error(f"--against {args.against!r} is not among the policies")
    if args.speed:
        print(speed_table(policies, args.against, args.slow))
    else:
        print(table(policies, args.against))


if __name__ == "__main__":
    main()
