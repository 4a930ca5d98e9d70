"""Issue 28, item 1: the rough-floor policies re-measured on fresh claim floors.

The landing-trained ARS policies (``docs/results/landing-trained/``, training
seeds 1-3, all of them) were compared and one of them quoted on the 400 floors
of evaluation seeds 0-19, the floors that had also chosen the fine-tuned seed
before them. Here every entry walks floors no choice has touched: the first
:data:`ROUGH_EPISODES` episodes of each claim set (``claim1``-``claim3``,
:func:`nao_walk_runs.task.named_seed`), 1 cm rough, and the first
:data:`FLAT_EPISODES` of each on flat ground (the flat speed every line names).
Nothing is chosen here: every entry and every training seed is reported.

Entries (:data:`ENTRIES`): the three landing-trained policies, the policy they
were fine-tuned from (``ars_reflex`` gated, deployed with both triggers), the
stride reflex alone (both triggers) and the open loop, all on the base gait
``default-v0`` (the 0.1 ``default``, ``NaoWalkResidual-v0``/``NaoWalk-v0``).
Each is judged on PyBullet (the engine the policies trained on) and on ODE,
SimSpark's physics (``NaoWalkResidual-v1``/``NaoWalk-v1``: ODE has no
self-colliding ``-v0``), into ``--out/<entry>_<floor>_<engine>.jsonl``, one
evaluation set (``nao-walk tally``'s format) per claim set; a set that is
there is skipped, so the study resumes.

    python experiments/claim_floors.py run --workers 2
    python experiments/claim_floors.py pack      # gzip the sets, as committed
    python experiments/claim_floors.py report
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results" / "claim-floors"
RL = REPO / "docs" / "results"
CLAIMS = ("claim1", "claim2", "claim3")
#: 3 x 134 = 402 rough floors, 3 x 20 = 60 flat resets.
ROUGH_EPISODES = 134
FLAT_EPISODES = 20
ENGINES = ("pybullet", "ode")
#: The claim sets walked per engine: all three on ODE, the judge (402 floors); ``claim1``
#: (134 floors) on PyBullet, the training engine, for the comparison with the old figures
#: (the machine's two cores did not allow more there within the session).
CLAIMS_OF = {"ode": CLAIMS, "pybullet": CLAIMS[:1]}
_X = {"reflex_threshold": 1.6, "reflex_stride": 0.02, "reflex_tau": 0.6}
_L = {"reflex_landing_window": [0.45, 1.5]}
_G = {"residual_after_reflex": True, **_X}
FLOORS = {
    "rough": {"terrain": "rough", "terrain_amplitude": 0.01, "rough_fraction": 1.0},
    "flat": {"terrain": "flat", "rough_fraction": 1.0},
}
#: entry -> (label, policy run folder or gait name, env kwargs over the run's own).
ENTRIES: dict[str, tuple[str, str, dict[str, Any]]] = {
    "lt1": ("landing-trained ARS, seed 1", "landing-trained/landing_ft_seed1", _L),
    "lt2": ("landing-trained ARS, seed 2", "landing-trained/landing_ft_seed2", _L),
    "lt3": ("landing-trained ARS, seed 3", "landing-trained/landing_ft_seed3", _L),
    "gated": ("`ars_reflex` gated, both triggers (their start)", "rl-reflex/ars_reflex",
              {**_G, **_L}),
    "reflex": ("the stride reflex alone, both triggers", "default-v0", {**_X, **_L}),
    "open": ("the open loop", "default-v0", {}),
}  # fmt: skip


def set_path(out: Path, entry: str, floor: str, engine: str) -> Path:
    """The entry's set file: the committed ``.jsonl.gz`` when there, else the ``.jsonl``
    a run appends to (``pack`` gzips it)."""
    gz = out / f"{entry}_{floor}_{engine}.jsonl.gz"
    return gz if gz.exists() else gz.with_suffix("")


def _episodes(floor: str) -> int:
    return ROUGH_EPISODES if floor == "rough" else FLAT_EPISODES


def evaluate_set(entry: str, floor: str, engine: str, claim: str) -> dict[str, Any]:
    """One entry's set: the first episodes of ``claim`` on ``floor``, judged on ``engine``."""
    import numpy as np

    from nao_walk_runs.evaluation import evaluate_action, evaluation_record, named_seeds
    from nao_walk_runs.policies import load_policy, make_env, observation, run_episodes

    _, what, extra = ENTRIES[entry]
    kw = {**FLOORS[floor], **extra, "engine": engine}
    seeds = named_seeds(claim, _episodes(floor))
    version = "v1" if engine == "ode" else "v0"  # ODE has no self-colliding -v0
    folder = RL / what
    if folder.is_dir():
        meta, act = load_policy(folder)
        kw = {**meta["env_kwargs"], **kw}
        env = make_env(f"nao_walk_env:NaoWalkResidual-{version}", kw, observation(meta))
        rec = evaluation_record(seeds, run_episodes(act, env, seeds))
        env.close()
    else:
        from nao_walk_env import GAITS

        x = np.asarray(GAITS[what], dtype=np.float64)
        rec = evaluate_action(x, kw, seeds, env_id=f"nao_walk_env:NaoWalk-{version}",
                              backend_name="serial", workers=1)  # fmt: skip
    return {"seed": claim, "entry": entry, "what": what, "engine": engine, "env_kwargs": kw, **rec}


def _job(job: tuple[str, str, str, str, str]) -> str:
    from nao_walk_runs.tally import append_set, read_sets, write_sets

    out, entry, floor, engine, claim = job
    rec = evaluate_set(entry, floor, engine, claim)
    path = set_path(Path(out), entry, floor, engine)
    if path.suffix == ".gz":
        write_sets(path, [*read_sets(path), rec])
    else:
        append_set(path, rec)
    return f"{entry} {floor} {engine} {claim}: {rec['episodes'] - rec['falls']}/{rec['episodes']}"


def jobs(out: Path) -> list[tuple[str, str, str, str, str]]:
    """Every set not yet in its file (cheap engine first, rough floors first)."""
    from nao_walk_runs.tally import read_sets

    todo = []
    for engine in ("ode", "pybullet"):
        for floor in FLOORS:
            for entry in ENTRIES:
                p = set_path(out, entry, floor, engine)
                have = {s["seed"] for s in read_sets(p)} if p.exists() else set()
                todo += [(str(out), entry, floor, engine, c) for c in CLAIMS_OF[engine]
                         if c not in have]  # fmt: skip
    return todo


def cmd_run(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    todo = jobs(out)
    print(f"{len(todo)} sets to walk", flush=True)
    with Pool(args.workers, maxtasksperchild=1) as pool:
        for line in pool.imap_unordered(_job, todo):
            print(line, flush=True)


def cmd_pack(out: Path) -> None:
    """Gzip every plain ``.jsonl`` set file (the same lines, deterministic) and remove it."""
    from nao_walk_runs.tally import read_sets, write_sets

    for plain in sorted(out.glob("*.jsonl")):
        write_sets(plain.with_name(plain.name + ".gz"), read_sets(plain))
        plain.unlink()


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="walk every set not yet walked")
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--out", default=str(OUT))
    rep = sub.add_parser("report", help="write README.md from the sets")
    rep.add_argument("--out", default=str(OUT))
    pk = sub.add_parser("pack", help="gzip the set files (what is committed)")
    pk.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    if args.cmd == "run":
        cmd_run(args)
    elif args.cmd == "pack":
        cmd_pack(Path(args.out))
    else:
        write_report(Path(args.out))


def summary(out: Path) -> dict[str, Any]:
    """Per engine and entry: rough floors crossed (per claim set, in all, Wilson 95 %) and
    the flat resets' crossings and mean speed; what the README's lines quote."""
    from nao_walk_runs.conditions import wilson_interval
    from nao_walk_runs.tally import read_sets

    res: dict[str, Any] = {}
    for engine in ENGINES:
        for entry in ENTRIES:
            sets = {f: set_path(out, entry, f, engine) for f in FLOORS}
            if not all(p.exists() for p in sets.values()):
                continue
            mine = CLAIMS_OF[engine]
            rough = [s for s in read_sets(sets["rough"]) if s["seed"] in mine]
            flat = [e for s in read_sets(sets["flat"]) if s["seed"] in mine
                    for e in s["per_episode"]]  # fmt: skip
            if {s["seed"] for s in rough} != set(mine):
                continue
            per = {s["seed"]: sum(not e["fell"] for e in s["per_episode"]) for s in rough}
            n = sum(len(s["per_episode"]) for s in rough)
            k = sum(per.values())
            speed = sum(e["mean_forward_speed_mps"] for e in flat) / len(flat)
            stood = {e["reset_seed"]: not e["fell"] for s in rough for e in s["per_episode"]}
            res.setdefault(engine, {})[entry] = {
                "rough_per_set": per, "rough_crossed": k, "rough_floors": n, "_stood": stood,
                "rough_ci95": list(wilson_interval(k, n)),
                "flat_crossed": sum(not e["fell"] for e in flat), "flat_resets": len(flat),
                "flat_speed_mps": speed,
            }  # fmt: skip
    return res


def _paired(r: Mapping[str, Any], ref: Mapping[str, Any] | None) -> str:
    """Floors ``r`` crosses and ``ref`` does not, the reverse, exact two-sided sign test."""
    from nao_walk_runs.tally import sign_test

    if ref is None or ref is r:
        return ""
    a, b = r["_stood"], ref["_stood"]
    up = sum(v and not b[k] for k, v in a.items())
    down = sum(b[k] and not v for k, v in a.items())
    p = sign_test(up, down)
    return f"+{up} / -{down}, p = {p:.2f}" if p >= 0.01 else f"+{up} / -{down}, p = {p:.1g}"


def _summary_lines(res: Mapping[str, Any]) -> list[str]:
    lines = []
    for engine, rows in res.items():
        open_v = rows.get("open", {}).get("flat_speed_mps")
        mine = CLAIMS_OF[engine]
        lines += [f"## Judged on {engine}", "",
                  "| entry | rough: " + " | ".join(mine) + " | all floors | 95 % | paired against "
                  "their start | flat: crossed | flat speed (m/s) | against the open loop's |",
                  "|---" * (len(mine) + 7) + "|"]  # fmt: skip
        for entry, r in rows.items():
            rel = f"{100 * (r['flat_speed_mps'] / open_v - 1):+.1f} %" if open_v else "-"
            lo, hi = r["rough_ci95"]
            lines.append(
                f"| {ENTRIES[entry][0]} | "
                + " | ".join(f"{r['rough_per_set'][c]}/{ROUGH_EPISODES}" for c in mine)
                + f" | {r['rough_crossed']}/{r['rough_floors']} "
                f"({100 * r['rough_crossed'] / r['rough_floors']:.0f} %) "
                f"| {100 * lo:.0f}-{100 * hi:.0f} % | {_paired(r, rows.get('gated'))} "
                f"| {r['flat_crossed']}/{r['flat_resets']} "
                f"| {r['flat_speed_mps']:.3f} | {rel} |"
            )
        lt = [rows[e]["rough_crossed"] for e in ("lt1", "lt2", "lt3") if e in rows]
        if len(lt) == 3:
            lines += ["", f"The three training seeds: {', '.join(map(str, lt))} of "
                      f"{rows['lt1']['rough_floors']} (median {sorted(lt)[1]}, range "
                      f"{min(lt)}-{max(lt)}); none is chosen here."]  # fmt: skip
        lines.append("")
    return lines


def write_report(out: Path) -> None:
    """``README.md`` (the summary, paired tables) and ``summary.json`` from the sets alone."""
    from nao_walk_runs.atomic import atomic_write_json, atomic_write_text

    res = summary(out)
    lines = [*_HEAD, *_summary_lines(res), _PAIRED]
    atomic_write_text(out / "README.md", "\n".join(lines))
    plain = {e: {k: {f: v for f, v in r.items() if not f.startswith("_")} for k, r in rows.items()}
             for e, rows in res.items()}  # fmt: skip
    atomic_write_json(out / "summary.json", plain)
    print(f"wrote {out / 'README.md'}")


_PAIRED = (
    "Paired: floors the entry crosses and its start (`ars_reflex` gated) does not, and the "
    "reverse, on the same floors (exact two-sided sign test). The flat speed is the mean "
    "over the flat resets; its last column against the open loop's on the same resets."
)
_HEAD = [
    "# The rough-floor policies on fresh claim floors (issue 28, item 1)", "",
    "Every entry on floors no choice has touched: the first 134 episodes of each claim "
    "set (`claim1`-`claim3`: 402 rough 1 cm floors, `nao_walk_runs.task.named_seed`) and "
    "the first 20 of each on flat ground (60 resets, for the flat speed), judged on ODE; "
    "on PyBullet `claim1` only (134 rough floors, 20 flat resets). All three "
    "training seeds of the landing-trained policies are reported; nothing is chosen here. "
    "Base gait of every entry: `default-v0` (the 0.1 `default`; flat speed "
    "0.309 m/s on `NaoWalk-v0`, PyBullet), on `NaoWalkResidual-v0` (PyBullet, the "
    "policies' training engine) and `NaoWalkResidual-v1` (ODE, SimSpark's physics, the "
    "judge: ODE has no self-colliding `-v0`; the policies never trained there).", "",
    "```bash", "python experiments/claim_floors.py run --workers 2",
    "python experiments/claim_floors.py pack", "python experiments/claim_floors.py report",
    "```", "",
]  # fmt: skip


if __name__ == "__main__":
    main()
