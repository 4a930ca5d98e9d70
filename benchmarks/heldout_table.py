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
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def crossed(path: Path) -> tuple[int, dict[int, bool]]:
    """The evaluation seed of one file and ``{reset seed: crossed without a fall}``."""
    try:
        data = json.loads(path.read_text())
        return int(data["seed"]), {int(e["reset_seed"]): not e["fell"] for e in data["per_episode"]}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"{path}: not a readable nao-walk evaluate --json file ({e})") from e


def sign_test(b: int, c: int) -> float:
    """Exact two-sided p of ``b`` against ``c`` discordant pairs under p = 1/2."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def table(policies: dict[str, list[str]], against: str | None) -> str:
    """The markdown table of crossings per seed, in all, and paired against ``against``."""
    runs: dict[str, list[dict[int, bool]]] = {}
    seeds: list[int] = []
    for name, files in policies.items():
        by_seed = dict(crossed(Path(f)) for f in files)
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--policy", nargs="+", action="append", metavar="NAME FILE", default=[], required=True
    )
    ap.add_argument("--against", help="the policy the others are paired against")
    args = ap.parse_args()
    if any(len(p) < 2 for p in args.policy):
        ap.error("--policy takes a name and at least one file")
    policies = {p[0]: p[1:] for p in args.policy}
    if len(policies) != len(args.policy):
        ap.error("a policy name is given twice")
    if args.against and args.against not in policies:
        ap.error(f"--against {args.against!r} is not among the policies")
    print(table(policies, args.against))


if __name__ == "__main__":
    main()
