"""How far do PyBullet and MuJoCo agree on the Nao? ``NaoWalk-v1``, default env kwargs.

Subcommands (each writes JSON under ``--out``, default ``docs/results/engines/``;
work already done, a result file that exists, is skipped, so every part resumes):

- ``gaits``: >= 300 gaits (uniform draws, the shipped gaits, points along a
  CMA-ES path searched on MuJoCo), each walked on both engines at the same two
  reset seeds: rank and linear correlation of distance, the fall confusion
  table, the distance difference (``gaits.json``);
- ``transfer``: CMA-ES searches on one engine (the run machinery, run folders
  under ``--runs``), each best gait judged on both engines' held-out seeds
  (``transfer/<engine>-seed<k>.json``, ``transfer.json``);
- ``cards``: the shipped gaits on both engines, 3 held-out sets of 20 episodes,
  Wilson intervals (``cards.json``);
- ``probe``: what differs: friction sweep, contact penetration, motor tracking
  and the contact/motor settings of both engines (``probe.json``);
- ``report``: ``README.md`` and ``agreement.png`` from the JSON files.

    python experiments/engine_agreement.py gaits
    python experiments/engine_agreement.py transfer --engines mujoco pybullet --seeds 0 1 2 3 4
    python experiments/engine_agreement.py cards
    python experiments/engine_agreement.py probe
    python experiments/engine_agreement.py report
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

from nao_walk_env import gaits as _gaits

ENV_ID = "nao_walk_env:NaoWalk-v1"
#: The gaits this study walked: those shipped when it ran (searched on NaoWalk-v0),
#: today's ``-v0`` entries of nao_walk_env.GAITS, under their names then.
SHIPPED = {g: _gaits.GAITS[f"{g}-v0"] for g in _gaits.GAIT_NAMES}
SHIPPED_KWARGS = {g: _gaits.GAIT_ENV_KWARGS.get(f"{g}-v0", {}) for g in _gaits.GAIT_NAMES}
ENGINES = ("pybullet", "mujoco")
OUT = Path(__file__).resolve().parents[1] / "docs" / "results" / "engines"
WORK = Path("runs/engine-agreement")  # resume data, outside git (runs/ is ignored)
RUNS = Path("runs/engine-transfer")
CHUNK = 20  # gaits per resumable chunk of the gaits part
CARD_SEEDS = (123, 124, 125)  # held-out evaluation sets of the cards
FRICTIONS = (0.5, 1.0, 1.5)
METRICS = ("forward_distance_m", "fell", "sideways_drift_m", "mean_forward_speed_mps")


# -- files -----------------------------------------------------------------------------


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON atomically (temp file in the same folder, then os.replace),
    unindented (``docs/`` under 10 MB)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(obj, f)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def r4(v: float) -> float:
    return round(float(v), 4)


# -- pool workers ------------------------------------------------------------------------

_ENVS: dict[tuple[str, str], Any] = {}


def _env(engine: str, kw_json: str) -> Any:
    """This worker's env for (engine, extra kwargs), made once."""
    key = (engine, kw_json)
    if key not in _ENVS:
        import gymnasium as gym

        _ENVS[key] = gym.make(ENV_ID, engine=engine, **json.loads(kw_json))
    return _ENVS[key]


def walk(task: tuple[str, str, list[float], int]) -> dict[str, Any]:
    """One trial: (engine, extra kwargs as JSON, normalized gait, reset seed) -> figures."""
    engine, kw_json, x, seed = task
    env = _env(engine, kw_json)
    env.reset(seed=int(seed))
    _, reward, _, _, info = env.step(np.asarray(x, dtype=np.float32))
    out = {"reward": r4(reward), "seed": int(seed)}
    out["distance"] = r4(info["forward_distance_m"])
    out["fell"] = bool(info["fell"])
    out["drift"] = r4(info["sideways_drift_m"])
    out["speed"] = r4(info["mean_forward_speed_mps"])
    return out


def run_tasks(pool: Any, tasks: list[tuple]) -> list[dict[str, Any]]:
    return list(pool.imap(walk, tasks, chunksize=1))


# -- part 1: gaits -----------------------------------------------------------------------


def cma_path(pool: Any, work: Path, generations: int) -> list[dict[str, Any]]:
    """CMA-ES on MuJoCo from the default gait (reward maximized); every candidate, cached."""
    path = work / "cma_path.json"
    if path.exists():
        return read_json(path)
    import cma


    es = cma.CMAEvolutionStrategy(
        list(SHIPPED["default"]), 0.3, {"bounds": [-1, 1], "seed": 1, "verbose": -9}
    )
    out, n = [], 0
    for g in range(generations):
        xs = es.ask()
        seeds = [5000 + n + j for j in range(len(xs))]  # the fixed sequence 5000, 5001, ...
        res = run_tasks(
            pool, [("mujoco", "{}", list(x), s) for x, s in zip(xs, seeds, strict=True)]
        )
        es.tell(xs, [-r["reward"] for r in res])
        n += len(xs)
        for x, r in zip(xs, res, strict=True):
            out.append({"generation": g, "x": [float(v) for v in x], "train": r})
    write_json(path, out)
    return out


def gait_set(pool: Any, work: Path, n_uniform: int, n_path: int, gens: int) -> list[dict]:
    """The gaits: uniform draws, the shipped gaits, every 2nd CMA generation's candidates."""

    rng = np.random.default_rng(2026)
    gaits = [{"source": "uniform", "x": list(v)} for v in rng.uniform(-1, 1, (n_uniform, 17))]
    gaits += [{"source": f"shipped:{k}", "x": list(v)} for k, v in SHIPPED.items()]
    path = [c for c in cma_path(pool, work, gens) if c["generation"] % 2 == 0]
    kept: list[dict] = []
    for g in sorted({c["generation"] for c in path}):
        if len(kept) >= n_path:
            break
        kept += [c for c in path if c["generation"] == g]
    gaits += [{"source": f"cma-gen{c['generation']}", "x": c["x"]} for c in kept]
    for i, g in enumerate(gaits):
        g["id"] = i
        g["x"] = [float(v) for v in g["x"]]
        g["seeds"] = [1000 + 2 * i, 1001 + 2 * i]
    return gaits


def walk_gaits(pool: Any, work: Path, gaits: list[dict]) -> list[dict]:
    """Every gait on both engines at its two seeds, in resumable chunks of CHUNK gaits."""
    out = []
    for c in range(0, len(gaits), CHUNK):
        path = work / "gaits" / f"chunk-{c // CHUNK:03d}.json"
        part = gaits[c : c + CHUNK]
        if path.exists() and [g["id"] for g in read_json(path)] == [g["id"] for g in part]:
            out += read_json(path)
            continue
        tasks = [(e, "{}", g["x"], s) for g in part for e in ENGINES for s in g["seeds"]]
        res = iter(run_tasks(pool, tasks))
        done = []
        for g in part:
            rec = dict(g)
            for e in ENGINES:
                rec[e] = [next(res) for _ in g["seeds"]]
            done.append(rec)
        write_json(path, done)
        out += done
        print(f"gaits {c + len(part)}/{len(gaits)}", flush=True)
    return out


def mean_dist(rec: dict, engine: str) -> float:
    return float(np.mean([t["distance"] for t in rec[engine]]))


def any_fell(rec: dict) -> bool:
    return any(t["fell"] for e in ENGINES for t in rec[e])


def spearman_ci(a: np.ndarray, b: np.ndarray, resamples: int) -> dict[str, Any]:
    """Spearman rho, its p, Pearson r, and a BCa bootstrap 95 % CI of rho (paired)."""
    from scipy import stats

    rho = stats.spearmanr(a, b)
    out = {"n": len(a), "spearman_rho": r4(rho.statistic), "spearman_p": float(rho.pvalue)}
    pr = stats.pearsonr(a, b)
    out |= {"pearson_r": r4(pr.statistic), "pearson_p": float(pr.pvalue)}
    if len(a) >= 6 and resamples > 0:
        bs = stats.bootstrap(
            (a, b),
            lambda x, y: stats.spearmanr(x, y).statistic,
            paired=True,
            vectorized=False,
            n_resamples=resamples,
            method="BCa",
            rng=np.random.default_rng(0),
        )
        ci = bs.confidence_interval
        out["spearman_ci95"] = [r4(ci.low), r4(ci.high)]
    return out


def fell_confusion(recs: list[dict]) -> dict[str, int]:
    """Per trial (same gait, same seed): fell on PyBullet x fell on MuJoCo."""
    t = {"neither": 0, "pybullet_only": 0, "mujoco_only": 0, "both": 0}
    for r in recs:
        for p, m in zip(r["pybullet"], r["mujoco"], strict=True):
            key = ("both" if m["fell"] else "pybullet_only") if p["fell"] else None
            key = key or ("mujoco_only" if m["fell"] else "neither")
            t[key] += 1
    n = sum(t.values())
    t["agreement"] = r4((t["neither"] + t["both"]) / n) if n else float("nan")
    return t


def difference_vs_params(recs: list[dict], source: str = "") -> list[dict[str, Any]]:
    """Spearman of the per-gait distance difference (MuJoCo - PyBullet) with each parameter.

    On the gaits that fell on neither engine (whose source starts with ``source``);
    ``omega*stride`` is a nominal-speed proxy.
    """
    from scipy import stats

    from nao_walk_env.params import PARAM_NAMES, decode

    ok = [r for r in recs if not any_fell(r) and r["source"].startswith(source)]
    if len(ok) < 6:
        return []
    diff = np.array([mean_dist(r, "mujoco") - mean_dist(r, "pybullet") for r in ok])
    phys = np.array([decode(np.asarray(r["x"], dtype=np.float32)) for r in ok])
    cols = {n: phys[:, i] for i, n in enumerate(PARAM_NAMES)}
    cols["omega*stride"] = cols["omega"] * cols["stride"]
    cols["pybullet_distance"] = np.array([mean_dist(r, "pybullet") for r in ok])
    rows = []
    for name, v in cols.items():
        s = stats.spearmanr(v, diff)
        rows.append({"param": name, "rho": r4(s.statistic), "p": float(s.pvalue), "n": len(ok)})
    return sorted(rows, key=lambda r: -abs(r["rho"]))


def gait_stats(recs: list[dict], resamples: int) -> dict[str, Any]:
    """All figures of the gaits part."""
    pb = np.array([mean_dist(r, "pybullet") for r in recs])
    mj = np.array([mean_dist(r, "mujoco") for r in recs])
    keep = np.array([not any_fell(r) for r in recs])
    d = mj - pb
    q1, med, q3 = np.percentile(d, [25, 50, 75])
    out: dict[str, Any] = {"gaits": len(recs), "trials_per_engine": 2 * len(recs)}
    out["all"] = spearman_ci(pb, mj, resamples)
    out["no_fall"] = spearman_ci(pb[keep], mj[keep], resamples) if keep.sum() >= 3 else None
    out["by_source"] = {}
    for src in ("uniform", "shipped", "cma"):
        m = np.array([r["source"].startswith(src) for r in recs])
        if m.sum() >= 3:
            out["by_source"][src] = spearman_ci(pb[m], mj[m], 0) | {
                "median_diff_m": r4(np.median(d[m]))
            }
    out["fell_confusion"] = fell_confusion(recs)
    out["fell_confusion_by_source"] = {
        src: fell_confusion([r for r in recs if r["source"].startswith(src)])
        for src in ("uniform", "shipped", "cma")
    }
    gens = sorted({int(r["source"][7:]) for r in recs if r["source"].startswith("cma-gen")})
    out["cma_path_by_generation"] = [
        {
            "generation": g,
            "gaits": int(m.sum()),
            "median_diff_m": r4(np.median(d[m])),
            "median_pybullet_m": r4(np.median(pb[m])),
            "median_mujoco_m": r4(np.median(mj[m])),
            "trials_fell_pybullet": sum(t["fell"] for r in sel for t in r["pybullet"]),
            "trials_fell_mujoco": sum(t["fell"] for r in sel for t in r["mujoco"]),
        }
        for g in gens
        for m in [np.array([r["source"] == f"cma-gen{g}" for r in recs])]
        for sel in [[r for r, k in zip(recs, m, strict=True) if k]]
    ]
    out["distance_diff_mujoco_minus_pybullet"] = {
        "median_m": r4(med),
        "iqr_m": [r4(q1), r4(q3)],
        "mean_m": r4(d.mean()),
        "no_fall_median_m": r4(np.median(d[keep])) if keep.any() else None,
    }
    out["no_fall_by_source"] = {
        src: sum(r["source"].startswith(src) and not any_fell(r) for r in recs)
        for src in ("uniform", "shipped", "cma")
    }
    out["difference_vs_params"] = difference_vs_params(recs)
    out["difference_vs_params_by_source"] = {
        src: difference_vs_params(recs, src) for src in ("uniform", "cma")
    }
    return out


def cmd_gaits(args: argparse.Namespace) -> None:
    t0 = time.time()
    with Pool(args.workers) as pool:
        gaits = gait_set(pool, args.work, args.uniform, args.path, args.generations)
        recs = walk_gaits(pool, args.work, gaits)
    res = {
        "env_id": ENV_ID,
        "env_kwargs": {},
        "design": {
            "uniform": args.uniform,
            "uniform_rng": "numpy default_rng(2026), [-1,1]^17",
            "cma": "pycma from DEFAULT_ACTION, sigma 0.3, bounds [-1,1], seed 1, on MuJoCo, "
            f"{args.generations} generations, reset seeds 5000+n; every 2nd generation kept",
            "reset_seeds": "gait i: 1000+2i and 1001+2i on both engines",
            "distance": "per gait, the mean of its 2 trials",
        },
        "stats": gait_stats(recs, args.resamples),
        "wall_s_this_session": round(time.time() - t0, 1),
        "per_gait": [r | {"x": [round(v, 6) for v in r["x"]]} for r in recs],
    }
    write_json(args.out / "gaits.json", res)
    print(json.dumps({k: v for k, v in res["stats"].items() if "params" not in k}))


# -- part 2: transfer ----------------------------------------------------------------------


def search(folder: Path, engine: str, seed: int, budget: int, holdout: int, workers: int) -> dict:
    """One CMA-ES run of the run machinery on ``engine`` (resumed if the folder holds one)."""
    from nao_walk_runs.driver import prepare_config, run_optimization
    from nao_walk_runs.runfolder import read_status

    if (folder / "config.json").exists():
        if not read_status(folder).get("complete"):
            run_optimization(
                folder, resume=True, progress=False, backend_override={"workers": workers}
            )
    else:
        cfg = prepare_config(
            "cma",
            None,
            budget,
            seed,
            {"engine": engine},
            holdout=holdout,
            holdout_seed=0,
            backend="process",
            workers=workers,
            env_id=ENV_ID,
        )
        run_optimization(folder, cfg, progress=False)
    return read_json(folder / "best.json")


def judge(best: dict, holdout: int, workers: int) -> dict[str, Any]:
    """The run's best gait on both engines at the run machinery's held-out seeds (seed 0)."""
    from nao_walk_runs.evaluation import evaluate_action, holdout_seeds

    seeds = holdout_seeds(0, holdout)
    out = {}
    for e in ENGINES:
        res = evaluate_action(
            best["normalized"], {"engine": e}, seeds, env_id=ENV_ID, workers=workers
        )
        res.pop("per_episode")
        out[e] = {k: (r4(v) if isinstance(v, float) else v) for k, v in res.items()}
    return out


def cmd_transfer(args: argparse.Namespace) -> None:
    for engine in args.engines:
        for seed in args.seeds:
            path = args.out / "transfer" / f"{engine}-seed{seed}.json"
            if path.exists():
                continue
            t0 = time.time()
            folder = args.runs / f"{engine}-seed{seed}"
            best = search(folder, engine, seed, args.budget, args.holdout, args.workers)
            status = read_json(folder / "status.json")
            res = {
                "search_engine": engine,
                "run_seed": seed,
                "run_folder": str(folder),
                "budget": args.budget,
                "normalized": best["normalized"],
                "physical": best.get("physical"),
                "run_holdout": {
                    k: best["holdout"].get(k) for k in ("success_rate", "distance_mean_m")
                }
                if best.get("holdout")
                else None,
                "search_wall_s": status.get("wall_time_s"),
                "judged": judge(best, args.holdout, args.workers),
                "wall_s": round(time.time() - t0, 1),
            }
            write_json(path, res)
            print(f"transfer {engine} seed {seed}: {json.dumps(res['judged'])}", flush=True)
    write_json(args.out / "transfer.json", transfer_stats(args.out))


def transfer_stats(out: Path) -> dict[str, Any]:
    """Search engine x judge engine table, the gap (other - own) and a paired test."""
    from scipy import stats

    runs = [read_json(p) for p in sorted((out / "transfer").glob("*-seed*.json"))]
    res: dict[str, Any] = {"runs": runs, "directions": {}}
    same = [
        r["run_holdout"] is not None
        and abs(
            r["run_holdout"]["distance_mean_m"] - r["judged"][r["search_engine"]]["distance_mean_m"]
        )
        < 1e-3
        for r in runs
    ]
    res["own_judge_equals_run_holdout"] = f"{sum(same)}/{len(same)}"
    for e in ENGINES:
        rs = sorted([r for r in runs if r["search_engine"] == e], key=lambda r: r["run_seed"])
        if not rs:
            continue
        other = ENGINES[1 - ENGINES.index(e)]
        own = np.array([r["judged"][e]["distance_mean_m"] for r in rs])
        oth = np.array([r["judged"][other]["distance_mean_m"] for r in rs])
        gap = oth - own
        d: dict[str, Any] = {"seeds": [r["run_seed"] for r in rs], "judge_other": other}
        for j in ENGINES:
            d[f"success_{j}"] = [
                round(r["judged"][j]["success_rate"] * r["judged"][j]["episodes"]) for r in rs
            ]
            d[f"distance_{j}"] = [r4(r["judged"][j]["distance_mean_m"]) for r in rs]
        d["gap_m"] = [r4(g) for g in gap]
        d["gap_mean_m"], d["gap_range_m"] = r4(gap.mean()), [r4(gap.min()), r4(gap.max())]
        d["success_own_total"] = int(sum(d[f"success_{e}"]))
        d["success_other_total"] = int(sum(d[f"success_{other}"]))
        d["episodes_total"] = int(sum(r["judged"][e]["episodes"] for r in rs))
        if len(rs) >= 2:
            t = stats.ttest_rel(oth, own)
            ci = t.confidence_interval()
            d["paired_t"] = {
                "t": r4(t.statistic),
                "p": float(t.pvalue),
                "ci95": [r4(ci.low), r4(ci.high)],
            }
            if np.any(gap != 0):
                w = stats.wilcoxon(oth, own)
                d["wilcoxon"] = {"W": float(w.statistic), "p": float(w.pvalue)}
        res["directions"][e] = d
    return res


# -- part 3: cards -----------------------------------------------------------------------------


def wilson(successes: int, n: int) -> list[float]:
    from scipy import stats

    ci = stats.binomtest(int(successes), int(n)).proportion_ci(method="wilson")
    return [r4(ci.low), r4(ci.high)]


def card_summary(trials: list[dict]) -> dict[str, Any]:
    ok = sum(not t["fell"] for t in trials)
    return {
        "episodes": len(trials),
        "no_fall": ok,
        "success_rate": r4(ok / len(trials)),
        "wilson95": wilson(ok, len(trials)),
        "distance_mean_m": r4(np.mean([t["distance"] for t in trials])),
        "distance_std_m": r4(np.std([t["distance"] for t in trials])),
        "speed_mean_mps": r4(np.mean([t["speed"] for t in trials])),
        "abs_drift_mean_m": r4(np.mean([abs(t["drift"]) for t in trials])),
    }


def cmd_cards(args: argparse.Namespace) -> None:
    from nao_walk_runs.evaluation import holdout_seeds

    t0 = time.time()
    cards: dict[str, Any] = {}
    with Pool(args.workers) as pool:
        for g, x in SHIPPED.items():
            kw = dict(SHIPPED_KWARGS.get(g, {}))
            cards[g] = {"env_kwargs": kw}
            for e in ENGINES:
                path = args.work / "cards" / f"{g}-{e}.json"
                if not path.exists():
                    tasks = [
                        (e, json.dumps(kw, sort_keys=True), list(x), s)
                        for seed in args.card_seeds
                        for s in holdout_seeds(seed, args.episodes)
                    ]
                    write_json(path, run_tasks(pool, tasks))
                trials = read_json(path)
                n = args.episodes
                sets = {
                    str(seed): card_summary(trials[i * n : (i + 1) * n])
                    for i, seed in enumerate(args.card_seeds)
                }
                cards[g][e] = {"sets": sets, "pooled": card_summary(trials)}
            print(
                f"card {g}: {json.dumps({e: cards[g][e]['pooled'] for e in ENGINES})}", flush=True
            )
    res = {
        "env_id": ENV_ID,
        "held_out_seeds": f"holdout_seeds(s, {args.episodes}) for s in {list(args.card_seeds)}",
        "note": "flat floor, default kwargs; a gait's own controller kwargs (GAIT_ENV_KWARGS) kept",
        "cards": cards,
        "wall_s_this_session": round(time.time() - t0, 1),
    }
    write_json(args.out / "cards.json", res)


# -- part 3b: probe (why they differ) ------------------------------------------------------------


def _penetration(sim: Any) -> float:
    """Deepest robot-ground penetration now (m, > 0 inside), NaN without contact."""
    if sim.engine == "mujoco":
        d, n = sim.d, sim.d.ncon
        if not n:
            return float("nan")
        import mujoco

        m = sim.m
        robot = m.body_rootid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")]
        root = m.body_rootid[m.geom_bodyid[d.contact.geom[:n]]]  # (ncon, 2)
        dist = d.contact.dist[:n][(root != robot).any(axis=1)]  # a pair with a non-robot geom
        return float(-dist.min()) if dist.size else float("nan")
    import pybullet as p

    pts = [
        cp for g in sim.grounds for cp in p.getContactPoints(sim.robot, g, physicsClientId=sim.cid)
    ]
    return float(-min(cp[8] for cp in pts)) if pts else float("nan")


def _foot_speeds(sim: Any) -> tuple[float, float]:
    """Horizontal speed (m/s) of the left and right foot bodies now."""
    if sim.engine == "mujoco":
        import mujoco

        out = []
        for f in ("l_foot", "r_foot"):
            v = np.zeros(6)
            b = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_BODY, f)
            mujoco.mj_objectVelocity(sim.m, sim.d, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
            out.append(float(np.hypot(v[3], v[4])))  # (angular, linear), world frame
        return out[0], out[1]
    import pybullet as p

    vs = [
        p.getLinkState(sim.robot, sim.link_ids[f], computeLinkVelocity=1, physicsClientId=sim.cid)[
            6
        ]
        for f in ("l_foot", "r_foot")
    ]
    return float(np.hypot(*vs[0][:2])), float(np.hypot(*vs[1][:2]))


def trace(gait: str, engine: str, seed: int) -> dict[str, Any]:
    """One trial of a shipped gait with per-cycle readings: penetration, leg rate error, height."""
    import gymnasium as gym

    from nao_walk_env.joints import LEGS

    x = SHIPPED[gait]
    env = gym.make(ENV_ID, engine=engine, **SHIPPED_KWARGS.get(gait, {}))
    env.reset(seed=int(seed))
    sim = env.unwrapped.sim
    sent: list[np.ndarray] = []
    pen: list[float] = []
    err: list[float] = []
    z: list[float] = []
    slip: list[float] = []  # horizontal speed of a foot bearing > 20 N (stance)
    command, advance = sim.command, sim.advance

    def cmd(u: Any) -> None:
        sent.append(np.asarray(u, dtype=np.float64))
        command(u)

    def adv(substeps: int | None = None) -> None:
        advance(substeps)
        _, qd = sim.joint_states()
        if sent:
            err.append(float(np.mean((np.asarray(qd)[LEGS] - sent[-1][LEGS]) ** 2)))
        pen.append(_penetration(sim))
        z.append(float(sim.base()[0][2]))
        forces, speeds = sim.contacts()[:2], _foot_speeds(sim)
        slip.extend(v for f, v in zip(forces, speeds, strict=True) if f > 20.0)

    sim.command, sim.advance = cmd, adv
    _, _, _, _, info = env.step(np.asarray(x, dtype=np.float32))
    env.close()
    pen_a = np.array(pen)
    return {
        "gait": gait,
        "engine": engine,
        "seed": int(seed),
        "distance_m": r4(info["forward_distance_m"]),
        "fell": bool(info["fell"]),
        "penetration_mean_mm": r4(1000 * np.nanmean(pen_a)),
        "penetration_p95_mm": r4(1000 * np.nanpercentile(pen_a, 95)),
        "leg_rate_error_rms": r4(math.sqrt(np.mean(err))),
        "torso_height_mean_m": r4(np.mean(z)),
        "stance_foot_speed_median_mps": r4(np.median(slip)) if slip else None,
        "stance_foot_speed_p90_mps": r4(np.percentile(slip, 90)) if slip else None,
    }


def engine_settings() -> dict[str, Any]:
    """The contact and motor settings each engine actually runs with (read from the models)."""
    import gymnasium as gym
    import pybullet as p

    out: dict[str, Any] = {}
    env = gym.make(ENV_ID, engine="mujoco")
    import mujoco

    m = env.unwrapped.sim.m
    foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "l_foot")
    feet = [g for g in range(m.ngeom) if m.geom_bodyid[g] == foot and m.geom_contype[g]]
    out["mujoco"] = {
        "timestep_s": float(m.opt.timestep),
        "cone": int(m.opt.cone),
        "impratio": float(m.opt.impratio),
        "foot_condim": sorted({int(m.geom_condim[g]) for g in feet}),
        "foot_friction": m.geom_friction[feet[0]].tolist() if feet else None,
        "foot_solref": m.geom_solref[feet[0]].tolist() if feet else None,
        "foot_solimp": m.geom_solimp[feet[0]].tolist() if feet else None,
        "actuator_kv": sorted({r4(v) for v in m.actuator_gainprm[:, 0]}),
        "leg_armature": sorted({r4(v) for v in m.dof_armature[6:]}),
    }
    env.close()
    env = gym.make(ENV_ID, engine="pybullet")
    sim = env.unwrapped.sim
    pe = p.getPhysicsEngineParameters(physicsClientId=sim.cid)
    foot = sim.link_ids["l_foot"]
    dyn = p.getDynamicsInfo(sim.robot, foot, physicsClientId=sim.cid)
    out["pybullet"] = {
        "timestep_s": float(pe["fixedTimeStep"]),
        "solver_iterations": int(pe["numSolverIterations"]),
        "erp": float(pe.get("erp", float("nan"))),
        "contact_erp": float(pe.get("contactERP", float("nan"))),
        "foot_lateral_friction": float(dyn[1]),
        "foot_contact_stiffness": float(dyn[9]),
        "foot_contact_damping": float(dyn[8]),
        "motor": "VELOCITY_CONTROL (a velocity constraint, force limited by the torque limit)",
    }
    env.close()
    return out


def cmd_probe(args: argparse.Namespace) -> None:
    from nao_walk_runs.evaluation import holdout_seeds

    path = args.out / "probe.json"
    if path.exists():
        print(f"{path} exists")
        return
    t0 = time.time()
    seeds = holdout_seeds(7, args.episodes)
    gaits = dict(SHIPPED)
    tasks = [
        (
            e,
            json.dumps({"friction": f, **SHIPPED_KWARGS.get(g, {})}, sort_keys=True),
            list(x),
            s,
        )
        for g, x in gaits.items()
        for e in ENGINES
        for f in FRICTIONS
        for s in seeds
    ]
    with Pool(args.workers) as pool:
        res = iter(run_tasks(pool, tasks))
        sweep = []
        for g in gaits:
            for e in ENGINES:
                for f in FRICTIONS:
                    tr = [next(res) for _ in seeds]
                    sweep.append({"gait": g, "engine": e, "friction": f} | card_summary(tr))
        traces = pool.starmap(trace, [(g, e, s) for g in gaits for e in ENGINES for s in seeds[:2]])
    out = {
        "seeds": seeds,
        "friction_sweep": sweep,
        "traces": traces,
        "settings": engine_settings(),
        "wall_s": round(time.time() - t0, 1),
    }
    write_json(path, out)
    print(json.dumps(out["traces"]))


# -- part 4: report ------------------------------------------------------------------------------


def figure(recs: list[dict], path: Path) -> None:
    """Scatter of the per-gait mean distance, PyBullet x MuJoCo, coloured by falls."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def cls(r: dict) -> str:
        p = any(t["fell"] for t in r["pybullet"])
        m = any(t["fell"] for t in r["mujoco"])
        return {
            (0, 0): "no fall",
            (1, 0): "fell on PyBullet only",
            (0, 1): "fell on MuJoCo only",
        }.get((int(p), int(m)), "fell on both")

    colours = {
        "no fall": "tab:green",
        "fell on PyBullet only": "tab:blue",
        "fell on MuJoCo only": "tab:orange",
        "fell on both": "tab:red",
    }
    fig, ax = plt.subplots(figsize=(5.2, 5.0), dpi=100)
    for c, col in colours.items():
        sel = [r for r in recs if cls(r) == c]
        if sel:
            ax.scatter(
                [mean_dist(r, "pybullet") for r in sel],
                [mean_dist(r, "mujoco") for r in sel],
                s=12,
                c=col,
                alpha=0.7,
                label=f"{c} ({len(sel)})",
                edgecolors="none",
            )
    lo = min(min(mean_dist(r, e) for r in recs) for e in ENGINES)
    hi = max(max(mean_dist(r, e) for r in recs) for e in ENGINES)
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
    ax.set_xlabel("PyBullet distance (m, mean of 2 trials)")
    ax.set_ylabel("MuJoCo distance (m, same seeds)")
    ax.set_title(f"NaoWalk-v1: {len(recs)} gaits on both engines", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _fmt_ci(s: dict | None) -> str:
    if not s:
        return "n/a"
    ci = s.get("spearman_ci95")
    ci_txt = f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else ""
    return f"{s['spearman_rho']:.3f}{ci_txt} | {s['pearson_r']:.3f} | {s['n']}"


def report_gaits(g: dict) -> list[str]:
    s = g["stats"]
    c = s["fell_confusion"]
    n_trials = sum(v for k, v in c.items() if k != "agreement")
    d = s["distance_diff_mujoco_minus_pybullet"]
    lines = [
        "## 1. Do the engines rank gaits alike? (`gaits.json`)",
        "",
        f"{s['gaits']} gaits ({g['design']['uniform']} uniform draws, the 4 shipped gaits, "
        f"{s['gaits'] - g['design']['uniform'] - 4} candidates along a CMA-ES path on MuJoCo), "
        "each walked twice per engine at the same reset seeds; a gait's distance is the mean "
        "of its 2 trials. CI: BCa bootstrap, 2000 resamples, paired.",
        "",
        "| subset | Spearman rho [95 % CI] | Pearson r | gaits |",
        "|---|---|---|---|",
        f"| all | {_fmt_ci(s['all'])} |",
        f"| no fall on either engine | {_fmt_ci(s['no_fall'])} |",
    ]
    for src, v in s["by_source"].items():
        lines.append(f"| {src} only | {_fmt_ci(v)} |")
    lines += [
        "",
        f"Falls per trial (same gait, same seed; {n_trials} trials), "
        f"agreement {c['agreement']:.1%}:",
        "",
        "| | MuJoCo no fall | MuJoCo fell |",
        "|---|---|---|",
        f"| **PyBullet no fall** | {c['neither']} | {c['mujoco_only']} |",
        f"| **PyBullet fell** | {c['pybullet_only']} | {c['both']} |",
        "",
        f"Distance difference MuJoCo - PyBullet per gait: median {d['median_m']:+.3f} m, "
        f"IQR [{d['iqr_m'][0]:+.3f}, {d['iqr_m'][1]:+.3f}] m, mean {d['mean_m']:+.3f} m; "
        f"on the gaits that never fell: median {d['no_fall_median_m']:+.3f} m.",
        "",
        "![PyBullet vs MuJoCo distance](agreement.png)",
        "",
        "Falls and differences by source (trials; CMA path: every 2nd generation kept):",
        "",
        "| source | neither fell | PyBullet only | MuJoCo only | both | median diff (m) |",
        "|---|---|---|---|---|---|",
    ]
    for src, cs in s["fell_confusion_by_source"].items():
        med = s["by_source"].get(src, {}).get("median_diff_m")
        med_txt = f"{med:+.3f}" if med is not None else "n/a"
        lines.append(
            f"| {src} | {cs['neither']} | {cs['pybullet_only']} | {cs['mujoco_only']} | "
            f"{cs['both']} | {med_txt} |"
        )
    lines += [
        "",
        "| CMA generation (on MuJoCo) | median PyBullet (m) | median MuJoCo (m) | "
        "trials fell PyBullet / MuJoCo |",
        "|---|---|---|---|",
    ]
    for x in s["cma_path_by_generation"]:
        lines.append(
            f"| {x['generation']} | {x['median_pybullet_m']:.2f} | {x['median_mujoco_m']:.2f} | "
            f"{x['trials_fell_pybullet']} / {x['trials_fell_mujoco']} of {2 * x['gaits']} |"
        )
    return lines + [""]


def report_transfer(t: dict) -> list[str]:
    lines = [
        "## 2. Transfer gap (`transfer.json`, `transfer/`)",
        "",
        "CMA-ES of the run machinery (`cma`, from the default gait, 600 episodes, K = 1) on one "
        "engine; its best gait (`best.json`: the final recommendation) judged on both engines at "
        "the run machinery's 20 held-out seeds (`holdout_seeds(0, 20)`, the same for both). "
        f"The judgement on the search engine reproduces the run's own held-out evaluation "
        f"({t.get('own_judge_equals_run_holdout', 'n/a')} runs).",
        "",
        "| searched on | run seed | no fall /20 PyBullet | no fall /20 MuJoCo | "
        "distance PyBullet (m) | distance MuJoCo (m) | gap: other - own (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for e, d in t["directions"].items():
        for i, seed in enumerate(d["seeds"]):
            lines.append(
                f"| {e} | {seed} | {d['success_pybullet'][i]} | {d['success_mujoco'][i]} | "
                f"{d['distance_pybullet'][i]:.2f} | {d['distance_mujoco'][i]:.2f} | "
                f"{d['gap_m'][i]:+.2f} |"
            )
    lines += [
        "",
        "| searched on | judged on the other | seeds | gap mean (m) | gap range (m) | "
        "paired t: 95 % CI, p | Wilcoxon p |",
        "|---|---|---|---|---|---|---|",
    ]
    for e, d in t["directions"].items():
        pt = d.get("paired_t")
        ptxt = f"[{pt['ci95'][0]:+.2f}, {pt['ci95'][1]:+.2f}], p = {pt['p']:.3g}" if pt else "n/a"
        w = d.get("wilcoxon")
        wtxt = f"{w['p']:.3g}" if w else "n/a"
        lines.append(
            f"| {e} | {d['judge_other']} | {len(d['seeds'])} | {d['gap_mean_m']:+.2f} | "
            f"[{d['gap_range_m'][0]:+.2f}, {d['gap_range_m'][1]:+.2f}] | {ptxt} | {wtxt} |"
        )
    return lines + [""]


def report_cards(c: dict) -> list[str]:
    lines = [
        "## 3. Shipped gaits on both engines (`cards.json`)",
        "",
        f"Flat floor, default kwargs (rough-ext with its own controller kwargs), "
        f"held-out seeds {c['held_out_seeds']}: per set no fall, then pooled over the sets.",
        "",
        "| gait | engine | no fall per set | pooled no fall [Wilson 95 %] | distance (m) | "
        "speed (m/s) | abs. drift (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for g, card in c["cards"].items():
        for e in ENGINES:
            p = card[e]["pooled"]
            sets = ", ".join(str(s["no_fall"]) for s in card[e]["sets"].values())
            lines.append(
                f"| {g} | {e} | {sets} | {p['no_fall']}/{p['episodes']} "
                f"[{p['wilson95'][0]:.2f}, {p['wilson95'][1]:.2f}] | "
                f"{p['distance_mean_m']:.2f} +- {p['distance_std_m']:.2f} | "
                f"{p['speed_mean_mps']:.3f} | {p['abs_drift_mean_m']:.2f} |"
            )
    return lines + [
        "",
        "Every test condition of the CLI's card (`NaoWalk-v0`, the env the gaits were "
        "searched on), one set of 20 per condition and engine: "
        "[cards-v0-both.md](cards-v0-both.md) "
        "(`nao-walk card default fast rough rough-ext --engine pybullet|mujoco`). "
        "A comparison on MuJoCo (`nao-walk compare ... --engine mujoco --workers 2`): "
        "[compare-mujoco/report.md](compare-mujoco/report.md), worker utilization in "
        "[compare-mujoco/utilization.json](compare-mujoco/utilization.json).",
        "",
    ]


def param_table(s: dict) -> list[str]:
    """Spearman rho (p) of the distance difference with the parameters, per subset of gaits."""
    subsets = {"all": s["difference_vs_params"], **s["difference_vs_params_by_source"]}
    look = {k: {r["param"]: r for r in v} for k, v in subsets.items() if v}
    names = [r["param"] for v in subsets.values() for r in v[:4]]
    names = list(dict.fromkeys([*names, "omega", "stride", "omega*stride"]))
    head = [f"{k} no-fall gaits (n = {next(iter(v.values()))['n']})" for k, v in look.items()]
    lines = ["| parameter | " + " | ".join(head) + " |", "|---|" + "---|" * len(look)]
    for n in names:
        cells = [f"{v[n]['rho']:+.2f} (p = {v[n]['p']:.1g})" for v in look.values()]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines + [""]


def findings(g: dict | None, t: dict | None, pr: dict | None) -> list[str]:
    """The measured statements of the why-section, as bullets with their numbers."""
    out = []
    if g:
        s, bs = g["stats"], g["stats"]["by_source"]
        c, cc = s["fell_confusion"], s["fell_confusion_by_source"]["cma"]
        gen = s["cma_path_by_generation"]
        n_cc = cc["pybullet_only"] + cc["mujoco_only"]
        out += [
            f"- Ranking: where both engines walk (no fall), they order gaits almost alike "
            f"(rho {s['no_fall']['spearman_rho']:.3f}, n = {s['no_fall']['n']}); the falls "
            f"bring it to {s['all']['spearman_rho']:.3f} overall.",
            f"- Falls: of the {c['pybullet_only'] + c['mujoco_only']} trials where only one "
            f"engine fell, PyBullet fell in {c['pybullet_only']} "
            f"(on the CMA path {cc['pybullet_only']} of {n_cc}).",
        ]
        if "uniform" in bs and "cma" in bs and gen:
            more = bs["cma"]["median_diff_m"] > bs["uniform"]["median_diff_m"]
            out.append(
                "- Search-selected gaits: on uniform draws the median difference MuJoCo - "
                f"PyBullet is {bs['uniform']['median_diff_m']:+.3f} m (rho "
                f"{bs['uniform']['spearman_rho']:.2f}); on the CMA path searched on MuJoCo "
                f"{bs['cma']['median_diff_m']:+.3f} m (rho {bs['cma']['spearman_rho']:.2f}; per "
                f"kept generation {min(x['median_diff_m'] for x in gen):+.2f} to "
                f"{max(x['median_diff_m'] for x in gen):+.2f} m)"
                + (": the search on MuJoCo drifts toward gaits MuJoCo favours." if more else ".")
            )
        rows = {k: v[0] for k, v in s["difference_vs_params_by_source"].items() if v}
        if len({v["param"] for v in rows.values()}) > 1:
            top = "; ".join(f"{k}: {v['param']} (rho {v['rho']:+.2f})" for k, v in rows.items())
            out.append(
                f"- Parameters: the strongest association of the difference with a gait "
                f"parameter differs between subsets ({top}); no single stride or frequency "
                "parameter accounts for it (table below)."
            )
    if t:
        for e, d in t["directions"].items():
            out.append(
                f"- Transfer, searched on {e}: on {d['judge_other']} the best gaits walk "
                f"{d['gap_mean_m']:+.2f} m (mean of {len(d['seeds'])} seeds) and keep "
                f"{d['success_other_total']}/{d['episodes_total']} held-out trials without a "
                f"fall (on {e}: {d['success_own_total']}/{d['episodes_total']})."
            )
    if pr:
        out += probe_findings(pr)
    return out + [""]


def probe_findings(pr: dict) -> list[str]:
    sw, tr = pr["friction_sweep"], pr["traces"]

    def mean(rows: list[dict], key: str) -> float:
        return float(np.mean([r[key] for r in rows]))

    def at(e: str, f: float) -> float:
        return mean([r for r in sw if r["engine"] == e and r["friction"] == f], "distance_mean_m")

    lo, hi = FRICTIONS[0], FRICTIONS[-1]
    gap = at("mujoco", 1.0) - at("pybullet", 1.0)
    pen = {e: mean([x for x in tr if x["engine"] == e], "penetration_mean_mm") for e in ENGINES}
    err = {e: mean([x for x in tr if x["engine"] == e], "leg_rate_error_rms") for e in ENGINES}
    slip = {
        e: mean([x for x in tr if x["engine"] == e], "stance_foot_speed_median_mps")
        for e in ENGINES
    }
    return [
        f"- Friction: from {lo} to {hi} the shipped gaits' mean distance changes by "
        f"{at('pybullet', hi) - at('pybullet', lo):+.2f} m on PyBullet and "
        f"{at('mujoco', hi) - at('mujoco', lo):+.2f} m on MuJoCo; the engine difference at "
        f"1.0 is {gap:+.2f} m. Both bindings set the effective foot-ground coefficient "
        "(PyBullet's product rule: ground 1.0 x link; MuJoCo's max rule: all geoms equal), so "
        "the two combination rules give the same coefficient by construction; what differs is "
        "how much each engine's walk depends on it.",
        f"- Contact softness: the deepest robot-ground penetration averages "
        f"{pen['mujoco']:.2f} mm on MuJoCo vs {pen['pybullet']:.2f} mm on PyBullet "
        f"({pen['mujoco'] / pen['pybullet']:.1f}x; MuJoCo's soft contact, solref and solimp "
        "below); the stance foot body's median horizontal speed is "
        f"{1000 * slip['mujoco']:.0f} vs {1000 * slip['pybullet']:.0f} mm/s.",
        f"- Motors: RMS of leg joint rate minus command {err['mujoco']:.3f} rad/s on MuJoCo "
        f"(damper kv (u - qd) with armature) vs {err['pybullet']:.3f} on PyBullet (velocity "
        "constraint); `motor_model.json` has the kv x armature sweep behind MuJoCo's setting.",
    ]


def spread_bullet(c: dict) -> list[str]:
    """Seed-to-seed spread of the shipped gaits' distance on each engine (cards)."""
    sd = {e: [card[e]["pooled"]["distance_std_m"] for card in c["cards"].values()] for e in ENGINES}
    per = ", ".join(
        f"{g} {card['pybullet']['pooled']['distance_std_m']:.2f} vs "
        f"{card['mujoco']['pooled']['distance_std_m']:.2f}"
        for g, card in c["cards"].items()
    )
    big: dict[str, list[str]] = {e: [] for e in ENGINES}
    for g, card in c["cards"].items():
        p, m = (card[e]["pooled"]["distance_std_m"] for e in ENGINES)
        if p != m:
            big["pybullet" if p > m else "mujoco"].append(g)
    return [
        "- Sensitivity to the reset: over the cards' 60 held-out resets (reset noise 0.01 rad), "
        f"the shipped gaits' distance std is {np.mean(sd['pybullet']):.2f} m on PyBullet vs "
        f"{np.mean(sd['mujoco']):.2f} m on MuJoCo (PyBullet vs MuJoCo: {per}); larger on "
        f"PyBullet for {', '.join(big['pybullet']) or 'none'}, on MuJoCo for "
        f"{', '.join(big['mujoco']) or 'none'}."
    ]


def report_why(g: dict | None, t: dict | None, pr: dict | None, c: dict | None) -> list[str]:
    """Measured differences: parameters vs the distance difference, friction, contacts, motors."""
    lines = ["## 4. Where they disagree and why (measured)", "", *findings(g, t, pr)]
    if c:
        lines[-1:-1] = spread_bullet(c)
    if g and g["stats"]["difference_vs_params"]:
        lines += [
            "Spearman rho of the per-gait distance difference (MuJoCo - PyBullet) with gait "
            "parameters, on the gaits that fell on neither engine (`omega*stride`: a "
            "nominal-speed proxy; `pybullet_distance`: the gait's PyBullet distance):",
            "",
            *param_table(g["stats"]),
        ]
    if pr:
        lines += probe_lines(pr)
    return lines


def probe_lines(pr: dict) -> list[str]:
    sw = pr["friction_sweep"]
    lines = [
        f"Friction sweep (`probe.json`): effective foot-ground friction (`friction` kwarg; "
        f"PyBullet multiplies the two bodies' coefficients, ground 1.0; MuJoCo takes the larger, "
        f"every geom set to it), {sw[0]['episodes']} held-out seeds each: mean distance (m), "
        "no fall.",
        "",
        "| gait | engine | " + " | ".join(f"friction {f}" for f in FRICTIONS) + " |",
        "|---|---|" + "---|" * len(FRICTIONS),
    ]
    for g in dict.fromkeys(r["gait"] for r in sw):
        for e in ENGINES:
            cells = [
                f"{r['distance_mean_m']:.2f} ({r['no_fall']}/{r['episodes']})"
                for f in FRICTIONS
                for r in sw
                if r["gait"] == g and r["engine"] == e and r["friction"] == f
            ]
            lines.append(f"| {g} | {e} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Shipped gaits, per-cycle readings over a trial (friction 1.0; mean of 2 seeds per "
        "engine): deepest robot-ground penetration (> 0: inside the ground), RMS of leg joint "
        "rate minus commanded rate, torso height, horizontal speed of the origin of a foot "
        "body bearing > 20 N (a stance-foot slip proxy; includes heel-toe roll), median / p90.",
        "",
        "| gait | engine | distance (m) | penetration mean / p95 (mm) | leg rate error RMS "
        "(rad/s) | torso height (m) | stance foot speed (mm/s) |",
        "|---|---|---|---|---|---|---|",
    ]
    keys = ("distance_m", "penetration_mean_mm", "penetration_p95_mm", "leg_rate_error_rms")
    keys += ("torso_height_mean_m", "stance_foot_speed_median_mps", "stance_foot_speed_p90_mps")
    for g in dict.fromkeys(t["gait"] for t in pr["traces"]):
        for e in ENGINES:
            ts = [t for t in pr["traces"] if t["gait"] == g and t["engine"] == e]
            m = {k: float(np.mean([t[k] for t in ts])) for k in keys}
            lines.append(
                f"| {g} | {e} | {m['distance_m']:.2f} | {m['penetration_mean_mm']:.2f} / "
                f"{m['penetration_p95_mm']:.2f} | {m['leg_rate_error_rms']:.3f} | "
                f"{m['torso_height_mean_m']:.3f} | {1000 * m['stance_foot_speed_median_mps']:.0f} "
                f"/ {1000 * m['stance_foot_speed_p90_mps']:.0f} |"
            )
    st = pr["settings"]
    lines += ["", "Settings read from the running models:", ""]
    for e in ENGINES:
        kv = [(k, v) for k, v in st[e].items() if not (isinstance(v, float) and math.isnan(v))]
        lines.append(f"- {e}: " + ", ".join(f"{k} = {v}" for k, v in kv))
    return lines + [""]


COMMANDS = """\
pip install -e ".[mujoco]"
# wall times measured here: 2 workers, on 2 cores shared with other jobs
python experiments/engine_agreement.py gaits                                    # 7 min
python experiments/engine_agreement.py transfer --engines mujoco --seeds 0 1 2 3 4    # 7 min
python experiments/engine_agreement.py transfer --engines pybullet --seeds 0 1 2 3 4  # 38 min
python experiments/engine_agreement.py cards                                    # 2 min
python experiments/engine_agreement.py probe                                    # < 1 min
python experiments/engine_agreement.py report
# run folders: runs/engine-transfer/<engine>-seed<k>; chunks: runs/engine-agreement
# smoke test: --out /tmp/ea --work /tmp/ea-work before the subcommand, and
#   gaits --uniform 4 --path 2 --generations 2; transfer --budget 20 --seeds 0 --holdout 4
#   --runs /tmp/ea-runs; cards --episodes 2; probe --episodes 1
"""


LIMITS = [
    "## Limits",
    "",
    "- The CMA-ES path is one search (seed 1) on MuJoCo: its 108 points are correlated, and "
    "they are 50 of the 86 gaits that never fell, so the no-fall figures lean on it.",
    "- Transfer: 5 searches per direction, K = 1 (one reset seed per candidate), 600 "
    "episodes; the Wilcoxon test on 5 pairs cannot go below p = 0.0625.",
    "- The shipped gaits were searched on `NaoWalk-v0` with PyBullet (run configs in "
    "`docs/results/<gait>/`), which favours them on PyBullet; `rough-ext` runs with its "
    "controller extensions (`GAIT_ENV_KWARGS`), in the gaits part without them.",
    "- The env package had uncommitted edits by another engineer while this ran (the "
    "MuJoCo binding changed during the gaits part); 10 stored trials per engine re-ran "
    "bit-identical afterwards.",
    "",
]


def headline(g: dict | None, t: dict | None) -> list[str]:
    """The summary at the top."""
    out = ["## Headline", ""]
    if g:
        s = g["stats"]
        c, a, nf = s["fell_confusion"], s["all"], s["no_fall"]
        out.append(
            f"- {s['gaits']} gaits x 2 seeds: Spearman rho of distance {a['spearman_rho']:.3f} "
            f"[{a['spearman_ci95'][0]:.3f}, {a['spearman_ci95'][1]:.3f}] overall, "
            f"{nf['spearman_rho']:.3f} [{nf['spearman_ci95'][0]:.3f}, "
            f"{nf['spearman_ci95'][1]:.3f}] on the {nf['n']} gaits that never fell; falls agree "
            f"on {c['agreement']:.0%} of trials (PyBullet-only {c['pybullet_only']}, MuJoCo-only "
            f"{c['mujoco_only']})."
        )
    for e, d in (t or {}).get("directions", {}).items():
        pt = d.get("paired_t", {})
        out.append(
            f"- Searched on {e}, judged on {d['judge_other']}: gap {d['gap_mean_m']:+.2f} m "
            f"(range {d['gap_range_m'][0]:+.2f} to {d['gap_range_m'][1]:+.2f}, paired t p = "
            f"{pt.get('p', float('nan')):.2g}); no fall {d['success_other_total']}/"
            f"{d['episodes_total']} vs {d['success_own_total']}/{d['episodes_total']} on {e}."
        )
    return out + [""]


def cmd_report(args: argparse.Namespace) -> None:
    def load(name: str) -> Any:
        p = args.out / name
        return read_json(p) if p.exists() else None

    g, c, pr = load("gaits.json"), load("cards.json"), load("probe.json")
    t = transfer_stats(args.out) if (args.out / "transfer").is_dir() else None
    lines = [
        "# PyBullet vs MuJoCo on the Nao (`NaoWalk-v1`, default env kwargs)",
        "",
        "Asked: how far do the two engines agree on this robot? (1) do they rank random, "
        "shipped and search-path gaits alike, and fall on the same trials; (2) how much does a "
        "gait searched on one engine lose on the other (the transfer gap); (3) the shipped "
        "gaits' held-out cards on both; (4) where they disagree, and what differs.",
        "",
        "Commands (from the repository root; every part resumes, skipping finished work):",
        "",
        "```",
        COMMANDS.rstrip(),
        "```",
        "",
    ]
    missing = [n for n, v in (("gaits", g), ("transfer", t), ("cards", c), ("probe", pr)) if not v]
    if missing:
        lines += [f"**Missing (not finished): {', '.join(missing)}.**", ""]
    lines += headline(g, t)
    if g:
        lines += report_gaits(g)
        figure(g["per_gait"], args.out / "agreement.png")
    if t and t["directions"]:
        lines += report_transfer(t)
    if c:
        lines += report_cards(c)
    lines += report_why(g, t, pr, c)
    lines += LIMITS
    text = "\n".join(lines).rstrip() + "\n"
    path = args.out / "README.md"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".README.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    print(f"wrote {path}")


# -- command line --------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help=f"result folder ({OUT})")
    ap.add_argument("--work", type=Path, default=WORK, help=f"resumable chunks ({WORK})")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    sub = ap.add_subparsers(dest="command", required=True)
    gp = sub.add_parser("gaits", help="many gaits on both engines: rank agreement, falls")
    gp.add_argument("--uniform", type=int, default=200)
    gp.add_argument("--path", type=int, default=100, help="at least this many CMA-path points")
    gp.add_argument("--generations", type=int, default=20)
    gp.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
    tp = sub.add_parser("transfer", help="search on one engine, judge on both")
    tp.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    tp.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    tp.add_argument("--budget", type=int, default=600)
    tp.add_argument("--holdout", type=int, default=20)
    tp.add_argument("--runs", type=Path, default=RUNS, help=f"run folders ({RUNS})")
    cp = sub.add_parser("cards", help="shipped gaits on both engines, 3 held-out sets")
    cp.add_argument("--episodes", type=int, default=20)
    cp.add_argument("--card-seeds", type=int, nargs="+", default=list(CARD_SEEDS))
    pp = sub.add_parser("probe", help="friction sweep, contact and motor readings")
    pp.add_argument("--episodes", type=int, default=4)
    sub.add_parser("report", help="README.md and agreement.png from the JSON files")
    return ap


def main(argv: Sequence[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if args.workers < 1 or args.workers > 2:
        raise SystemExit("--workers must be 1 or 2 (a 2-core machine)")
    commands: dict[str, Callable[[argparse.Namespace], None]] = {
        "gaits": cmd_gaits,
        "transfer": cmd_transfer,
        "cards": cmd_cards,
        "probe": cmd_probe,
        "report": cmd_report,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    commands[args.command](args)


if __name__ == "__main__":
    main()
