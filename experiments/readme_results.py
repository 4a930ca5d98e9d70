"""The README's result table, recomputed from the data committed under ``docs/results/``.

Each row of the table in the README's "Results" section is built here from
per-episode (or per-run) records, never typed: ``tests/test_readme_results.py``
checks that every row below appears in the README verbatim, so a figure that
its data do not carry fails the suite. Every row names its judging engine and
its seed counts. Print the table, or write it into the README between its markers::

    python experiments/readme_results.py [--write]
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RES = REPO / "docs" / "results"
HEADER = (
    "| claim | judged on ODE (SimSpark's physics) | judged on the engine named | seeds | data |",
    "|---|---|---|---|---|",
)


def load(rel: str) -> Any:
    """A committed JSON file (``.json`` or ``.json.gz``) under ``docs/results``."""
    path = RES / rel
    if path.suffix == ".gz":
        return json.loads(gzip.decompress(path.read_bytes()))
    return json.loads(path.read_text())


def records(rel: str) -> list[dict[str, Any]]:
    """The records of a committed ``.jsonl`` or ``.jsonl.gz`` file, one a line."""
    path = RES / rel
    text = gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz" else path.read_text()
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def sets(rel: str) -> list[dict[str, Any]]:
    """The evaluation sets of a committed ``.jsonl`` or ``.jsonl.gz`` file."""
    from nao_walk_runs.tally import read_sets

    return read_sets(RES / rel)


def card_row(rel: str, gait: str, cond: str) -> Mapping[str, Any]:
    """One condition's row of a committed ``nao-walk card --json`` file."""
    return load(rel)["gaits"][gait]["card"][cond]


def _wilson(k: int, n: int) -> str:
    from nao_walk_runs.conditions import wilson_interval

    lo, hi = wilson_interval(k, n)
    return f"[{lo:.2f}, {hi:.2f}]"


def walk(row: Mapping[str, Any], ci: bool = False, speed: bool = True) -> str:
    """``57/60 at 0.34 m/s`` (with the Wilson interval when ``ci``) of a card row."""
    k, n = int(row["no_fall"]), int(row["episodes"])
    text = f"{k}/{n}" + (f" {_wilson(k, n)}" if ci else "")
    return text + (f" at {row['speed_mean_mps']:.2f} m/s" if speed else "")


Episodes = Sequence[Mapping[str, Any]]


def paired(a: Episodes, b: Episodes) -> tuple[int, int, float]:
    """Episodes ``a`` stands and ``b`` falls, the reverse, and the exact sign test's p
    (McNemar's exact test), paired by reset seed.

    :raises ValueError: the two lists have other reset seeds.
    """
    from nao_walk_runs.tally import sign_test

    ka = {int(e["reset_seed"]): bool(e["fell"]) for e in a}
    kb = {int(e["reset_seed"]): bool(e["fell"]) for e in b}
    if ka.keys() != kb.keys():
        raise ValueError("the two are not walked on the same reset seeds")
    up = sum(kb[s] and not ka[s] for s in ka)
    down = sum(ka[s] and not kb[s] for s in ka)
    return up, down, sign_test(up, down)


ODE_CARDS = "cards-ode/cards.json.gz"
PB = "claim-cards/pybullet-{}.json.gz"


def row_default() -> list[str]:
    """``default`` on flat ground and with three pushes; ``default-v0`` on the same resets."""
    pb = PB.format("default")
    flat_o, flat_p = card_row(ODE_CARDS, "default", "flat"), card_row(pb, "default", "flat")
    push_o, push_p = card_row(ODE_CARDS, "default", "pushes"), card_row(pb, "default", "pushes")
    v0 = card_row(PB.format("default-v0"), "default-v0", "pushes")  # on NaoWalk-v1 as well
    up, down, p = paired(push_p["per_episode"], v0["per_episode"])
    seeds = "5 search runs, chosen on the validation set; 3 x 20 claim episodes"
    return [
        f"| `default`, flat ground | {walk(flat_o)} | PyBullet: {walk(flat_p)} | {seeds} "
        "| [cards](docs/results/claim-cards/README.md) |",
        f"| `default`, three pushes of 0.5 N s | {walk(push_o, speed=False)} "
        f"| PyBullet: {walk(push_p, speed=False)}; `default-v0` {walk(v0, speed=False)} on the "
        f"same resets (+{up} / -{down}, exact p = {p:.3f}) | {seeds} "
        "| [cards](docs/results/claim-cards/README.md) |",
    ]


def row_fast() -> list[str]:
    o, p = card_row(ODE_CARDS, "fast", "flat"), card_row(PB.format("fast"), "fast", "flat")
    return [
        f"| `fast`, flat ground | {walk(o)} | PyBullet: {walk(p, ci=True)} | 5 search runs, "
        "chosen on the validation set; 3 x 20 claim episodes "
        "| [cards](docs/results/claim-cards/README.md) |"
    ]


def row_rough() -> list[str]:
    o, p = card_row(ODE_CARDS, "rough", "rough1"), card_row(PB.format("rough"), "rough", "rough1")
    lo = card_row("rough-30s/ode.json.gz", "rough", "long-rough1")
    lp = card_row("rough-30s/pybullet.json.gz", "rough", "long-rough1")
    seeds = "the 0.1 gait, kept over 5 search runs on the validation set; 3 x 20 claim floors"
    return [
        f"| `rough`, 1 cm rough floors, open loop | {walk(o)} | PyBullet: {walk(p)} | {seeds} "
        "| [cards](docs/results/claim-cards/README.md) |",
        f"| `rough`, 30 s on 1 cm rough floors | {walk(lo)} | PyBullet: {walk(lp)} | {seeds} "
        "| [30 s](docs/results/rough-30s/pybullet.md) |",
    ]


def _floors(rel: str) -> tuple[int, int]:
    eps = [e for s in sets(rel) for e in s["per_episode"]]
    return sum(not e["fell"] for e in eps), len(eps)


def _speed(rel: str) -> float:
    eps = [e for s in sets(rel) for e in s["per_episode"]]
    return sum(e["mean_forward_speed_mps"] for e in eps) / len(eps)


def _policies(engine: str) -> str:
    """The landing-trained policies (all three seeds) against their start and the reflex,
    from the sets (:func:`claim_floors.summary`)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import claim_floors  # noqa: PLC0415

    rows = claim_floors.summary(RES / "claim-floors").get(engine, {})
    if not all(e in rows for e in ("lt1", "lt2", "lt3", "gated", "reflex", "open")):
        return "-"
    ks = sorted(rows[e]["rough_crossed"] for e in ("lt1", "lt2", "lt3"))
    n = rows["lt1"]["rough_floors"]
    flat = [rows[e]["flat_speed_mps"] for e in ("lt1", "lt2", "lt3")]
    crossed = {e: rows[e]["rough_crossed"] for e in ("gated", "reflex", "open")}
    return (f"{ks[0]}-{ks[2]}/{n} ({100 * ks[0] / n:.0f}-{100 * ks[2] / n:.0f} %); their start "
            f"{crossed['gated']}, the reflex alone {crossed['reflex']}, the open loop "
            f"{crossed['open']}; flat {min(flat):.3f}-{max(flat):.3f} m/s against the open "
            f"loop's {rows['open']['flat_speed_mps']:.3f}")  # fmt: skip


def row_policies() -> list[str]:
    return [
        "| stride reflex (both triggers) + landing-trained ARS, 1 cm rough floors, base gait "
        f"`default-v0` | {_policies('ode')} | PyBullet: {_policies('pybullet')} "
        "| 3 training seeds, all reported; ODE 402 fresh claim floors and 60 flat resets, "
        "PyBullet 134 and 20 "
        "| [claim floors](docs/results/claim-floors/README.md) |"
    ]


def row_ppo() -> list[str]:
    k, n = _floors("per-cycle-10x/sets/ppo-seed0-rough.jsonl.gz")
    v = _speed("per-cycle-10x/sets/ppo-seed0-rough.jsonl.gz")
    a, m = _floors("per-cycle-10x/sets/ars-seed0-rough.jsonl.gz")
    return [
        "| per-cycle PPO / ARS without the landing trigger, 30,000 episodes on MuJoCo, 1 cm "
        f"rough floors | - | PyBullet: PPO {k}/{n} ({100 * k / n:.0f} %) at {v:.2f} m/s, "
        f"ARS {a}/{m} "
        "| 1 training seed each; held-out evaluation seeds 0-19 "
        "| [per-cycle 10x](docs/results/per-cycle-10x/README.md) |"
    ]


def _study() -> tuple[Any, dict[str, Any], list[dict[str, Any]]]:
    """The optimizer study's module, its runs by entry and its pairs on ``claim1``."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import optimizer_study as os_  # noqa: PLC0415

    study, _ = os_.load_study(os_.OUT)
    return os_, study, os_.family_pairs(study, judges=("claim1 ode", "claim1 mujoco"))


def _pair(pairs: list[dict[str, Any]], a: str, b: str, judge: str) -> dict[str, Any]:
    return next(p for p in pairs if (p["a"], p["b"], p["engine"]) == (a, b, judge))


def _v(p: Mapping[str, Any]) -> str:
    """A pair's verdict with its median difference and 90 % interval (m)."""
    return f"{p['verdict']}, {p['diff']:+.2f} m [{p['lo90']:+.2f}, {p['hi90']:+.2f}]"


def row_optimizers() -> list[str]:
    """The optimizer study on ``claim1``: holds on ODE, the order and ngopt's start."""
    import statistics

    os_, study, pairs = _study()
    opts = [e for e in os_._OPTIMIZERS if e in study]
    held = [os_.count_holds(study[e], "claim1 ode") for e in opts]
    every = [os_.count_holds(rows, "claim1 ode") for rows in study.values()]
    order = [p for p in pairs if p["family"] == "optimizers" and p["engine"] == "claim1 ode"]
    med = {e: statistics.median(os_.values(study[e], "claim1 mujoco", "distance_mean_m"))
           for e in ("ngopt", "ngopt (random start)")}  # fmt: skip
    hm = {e: os_.count_holds(study[e], "claim1 mujoco") for e in med}
    start = _pair(pairs, "ngopt", "ngopt (random start)", "claim1 mujoco")
    same = _pair(pairs, "ngopt (random start)", "cma (random start)", "claim1 mujoco")
    return [
        f"| {len(opts)} optimizers at 600 episodes, searched on MuJoCo | runs that hold: "
        f"{sum(k for k, _ in held)}/{sum(n for _, n in held)} "
        f"({sum(k for k, _ in every)}/{sum(n for _, n in every)} with the ablations and K = 4); "
        f"of the {len(order)} pairs {sum(p['verdict'] == 'differs' for p in order)} differ, "
        f"{sum(p['verdict'] == 'not resolved' for p in order)} not resolved "
        f"| MuJoCo: `ngopt` {med['ngopt']:.2f} m, {hm['ngopt'][0]}/20 hold; from the others' "
        f"random starts {med['ngopt (random start)']:.2f} m, {hm['ngopt (random start)'][0]}/20 "
        f"({_v(start)}); against CMA-ES from the same starts {_v(same)} "
        "| 20 seeds per entry; 20 `claim1` episodes each "
        "| [optimizer study](docs/results/optimizer-study/README.md) |"
    ]


def row_mechanisms() -> list[str]:
    """The paper's two mechanisms and K = 4 against the ES, on ``claim1``."""
    _, _, pairs = _study()
    es = "paper-es"
    cells = []
    for judge in ("claim1 ode", "claim1 mujoco"):
        k4 = _pair(pairs, "paper-es K=4", es, judge)
        touch = _pair(pairs, es, "paper-es no touch feedback", judge)
        stride = _pair(pairs, es, "paper-es no stride update", judge)
        cells.append(f"K = 4 against K = 1: {_v(k4)}; the ES against no touch feedback: "
                     f"{_v(touch)}; against no stride update: {_v(stride)}")  # fmt: skip
    return [
        f"| the paper's mechanisms and K = 4 (the ES, 600 episodes, MuJoCo) | {cells[0]} "
        f"| MuJoCo: {cells[1]} | 20 seeds per entry; 20 `claim1` episodes each; Holm within "
        "each family, equivalence margin +-0.3 m (TOST) "
        "| [optimizer study](docs/results/optimizer-study/README.md) |"
    ]


def row_fast_search() -> list[str]:
    """``fast`` re-searched on ODE: the chosen run and the spread of all six, claim sets."""
    chosen = load("ode-gaits/gaits.json")["fast-ode"]["chosen"]
    cards = load("ode-gaits/fast-ode/cards.json.gz")
    claims = {k.split("-claim-")[0]: v["card"]["flat"] for k, v in cards.items() if "-claim-" in k}
    runs = [r for c, r in claims.items() if c != "start"]
    fast = sum(r["no_fall"] >= 59 and r["speed_mean_mps"] >= 0.58 for r in claims.values())
    nf = sorted(int(r["no_fall"]) for r in runs)
    sp = sorted(r["speed_mean_mps"] for r in runs)
    return [
        f"| 0.58 m/s without a fall: `fast` re-searched on ODE, {len(runs)} CMA-ES runs x 1,200 "
        f"episodes from 3 starts | chosen on the validation set ({chosen}): "
        f"{walk(claims[chosen], ci=True)}; the {len(runs)} runs {nf[0]}-{nf[-1]}/60 at "
        f"{sp[0]:.2f}-{sp[-1]:.2f} m/s; candidates at >= 59/60 and 0.58 m/s: {fast} "
        f"| - | {len(runs)} search seeds; validation 20, claim 3 x 20 episodes "
        "| [ODE gaits](docs/results/ode-gaits/README.md) |"
    ]


def _tradeoff_cell(done: Mapping[str, Any], engine: str) -> str:
    rows = {v["gait"]: v["card"] for v in done.values() if v["engine"] == engine}
    ok = {g: c for g, c in rows.items() if c["pushes"]["no_fall"] >= 19}
    best = max(ok, key=lambda g: ok[g]["flat"]["speed_mean_mps"])
    d, v0 = rows["default, stride x1.0"], rows["default-v0"]
    return (f"the fastest with >= 19/20 under pushes: `{best}` at "
            f"{ok[best]['flat']['speed_mean_mps']:.2f} m/s; `default` "
            f"{walk(d['pushes'], speed=False)} under pushes at "
            f"{d['flat']['speed_mean_mps']:.2f}, `default-v0` {walk(v0['pushes'], speed=False)} at "
            f"{v0['flat']['speed_mean_mps']:.2f}")  # fmt: skip


def row_tradeoff() -> list[str]:
    """``default``'s flat speed against pushes: every gait of the trade-off, ``claim1``."""
    done = load("ode-gaits/tradeoff.json.gz")
    n = len({v["gait"] for v in done.values()})
    return [
        f"| `default`'s flat speed against three pushes ({n} gaits: its stride x0.7-1.0, the "
        f"search's 5 answers, `default-v0`) | {_tradeoff_cell(done, 'ode')} "
        f"| PyBullet: {_tradeoff_cell(done, 'pybullet')} | 20 `claim1` episodes per gait and "
        "condition; nothing chosen on them | [trade-off](docs/results/ode-gaits/README.md) |"
    ]


def row_ceiling() -> list[str]:
    """The kinematic ceiling against the measured gaits of every study, per engine."""
    summ = load("kinematic-ceiling/ceilings.json.gz")["summary"]
    by: dict[str, list[int]] = {}
    for r in summ:
        if r["study"] != "all" and r["engine"] != "all":
            got = by.setdefault(r["engine"], [0, 0])
            got[0] += r["over_ceiling"]
            got[1] += r["standing"] - r["no_valid_stride"]
    tot = next(r for r in summ if r["study"] == "all")
    cell = {e: f"{k}/{n}" for e, (k, n) in by.items()}
    return [
        "| the joint speed limit as a cap: gaits that did not fall and walk faster than their "
        f"geometry's tracked ceiling | {cell['ode']} | PyBullet {cell['pybullet']}, MuJoCo "
        f"{cell['mujoco']}; up to +{tot['largest_excess_mps']:.2f} m/s over it: no cap "
        "| every committed gait of every study "
        "| [ceiling](docs/studies/kinematic-ceiling.md) |"
    ]


def row_es_runtime() -> list[str]:
    """The paper's claim: episodes to a gait that holds, and whether that gait holds on ODE."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import es_runtime  # noqa: PLC0415

    d = RES / "es-runtime"
    summ = es_runtime.build_summary(es_runtime.read_jsonl(d / "runs.jsonl"),
                                    es_runtime.read_jsonl(d / "judged.jsonl"))  # fmt: skip
    sc, e = summ["scale"], summ["entries"]
    es, cma = e["paper-es"], e["cma (same random starts)"]
    comma_name = "paper-es, (20,40) comma"
    comma = e[comma_name]
    pair = next(p for p in summ["pairs"]
                if p["entry"] == comma_name and p["measure"] == "final_mujoco")  # fmt: skip

    def q(x: dict[str, Any]) -> str:
        return f"median {x['episodes_to_target'][0]:.0f} episodes"

    return [
        f"| the paper's claim: the (40+40)-ES reaches a gait that holds (>= 19/20, >= 3 m), "
        f"searched on MuJoCo from random starts | the reached gaits that hold on ODE: ES "
        f"{es['reached_ode'][0]}/{es['reached_ode'][1]}, CMA-ES {cma['reached_ode'][0]}/"
        f"{cma['reached_ode'][1]}, the (20,40) comma {comma['reached_ode'][0]}/"
        f"{comma['reached_ode'][1]} | MuJoCo: reached by the ES in {es['reached']}/{es['runs']} "
        f"runs ({q(es)}), CMA-ES {cma['reached']}/{cma['runs']} ({q(cma)}); comma against the "
        f"ES, final gaits that hold {pair['entry_ahead']} / {pair['base_ahead']}: not resolved "
        f"(Holm p = {pair['p_holm']:.2f}) | {sc['seeds']} seeds x {sc['budget']:,} episodes per "
        f"entry; checks every {sc['grid_episodes']} episodes; 20 `claim1` episodes "
        "| [ES runtime](docs/results/es-runtime/README.md) |"
    ]


def row_t1() -> list[str]:
    """The league's T1: the shipped gait on the flat claim sets, in-process and via the server.

    The shipped gait is the study's second stride attempt (``chosen-stride60.json``).
    """
    pick = load("t1-study/chosen-stride60.json")
    claims = records("t1-study/claims-stride60.jsonl.gz")
    runs = records("t1-study/runs.jsonl")
    claims_v2 = records("t1-study-v2/claims.jsonl.gz")

    def cell(cond: str, engine: str, rows: list = claims) -> str:
        eps = [e for c in rows if (c["condition"], c["engine"]) == (cond, engine)
               for e in c["per_episode"]]  # fmt: skip
        k = sum(not e["fell"] for e in eps)
        v = sum(e["mean_forward_speed_mps"] for e in eps) / len(eps)
        return f"{k}/{len(eps)} {_wilson(k, len(eps))} at {v:.2f} m/s"

    seeds = len({r["seed"] for r in runs})
    opts = sorted({r["optimizer"] for r in runs})
    return [
        f"| the league's 2026 robot, rcssservermj's Booster T1: a gait of {', '.join(opts)} "
        f"(chosen on validation: {pick['optimizer']} seed {pick['seed']}, its stride "
        f"x{pick['stride_scale']:g} chosen on 60 validation episodes), flat, no fall "
        "| no ODE model (the league's server is MuJoCo) "
        f"| in-process MuJoCo at the server's physics: {cell('flat', 'mujoco')}; through "
        f"rcssservermj itself (`--sequential`, no reset noise): "
        f"{cell('flat-no-noise', 'rcssservermj')}; "
        "in the game loop (commands 20 ms late, the PD in the server's motors: `T1Walk-v2`, "
        f"CMA-ES from that gait): {cell('flat', 'mujoco', claims_v2)}, through the server's "
        f"parallel loop {cell('flat-no-noise', 'rcssservermj', claims_v2)} (30 s: "
        f"{cell('long', 'mujoco', claims_v2)}) "
        f"| {seeds} seeds x {len(opts)} optimizers (v2: 21 answers of 4 stages); "
        "60 claim episodes each "
        "| [T1 study](docs/results/t1-study/README.md), [v2](docs/results/t1-study-v2/README.md) |"
    ]


ROWS: tuple[Callable[[], list[str]], ...] = (
    row_default, row_tradeoff, row_fast, row_fast_search, row_ceiling, row_rough, row_policies,
    row_ppo, row_optimizers, row_mechanisms, row_es_runtime, row_t1,
)  # fmt: skip


def table() -> list[str]:
    """The README's result table, header included."""
    out = list(HEADER)
    for fn in ROWS:
        out += fn()
    return out


BEGIN, END = "<!-- results table: experiments/readme_results.py -->", "<!-- /results table -->"


def block(text: str) -> str:
    """The README's result table: the lines between :data:`BEGIN` and :data:`END`.

    :raises ValueError: the markers are missing.
    """
    if BEGIN not in text or END not in text:
        raise ValueError(f"README.md has no {BEGIN} ... {END} block")
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n")


def write(readme: Path = REPO / "README.md") -> None:
    """Replace the README's result table by :func:`table`."""
    text = readme.read_text(encoding="utf-8")
    block(text)  # the markers are there
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    new = head + BEGIN + "\n" + "\n".join(table()) + "\n" + END + tail
    readme.write_text(new, encoding="utf-8")


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["--write"]:
        write()
    else:
        print("\n".join(table()))
