"""Can MuJoCo's contact settings make its verdicts agree with PyBullet's? A probe.

The optimizer study (``docs/results/optimizer-study/``) searched 240 gaits on
MuJoCo and walked each on the same 20 held-out seeds on both engines: on
MuJoCo most hold, on PyBullet almost none. This probe re-walks a subset of
those gaits (every ``--every``-th of the 180 on the full controller) on MuJoCo under
other contact settings, patched into the compiled model of ``NaoWalk-v1``
(the start pose settled again under them), and scores each setting by how
well its figures agree with the recorded PyBullet ones: the rank correlation
of the gaits' mean distance, the mean distance difference, the mean absolute
difference of the no-fall rate, and how often both engines agree on whether
the gait holds (>= 19/20 without a fall, >= 3 m).

    python experiments/contact_probe.py --every 3 --workers 2
    python experiments/contact_probe.py --gaits agreement --every 1 \
        --out docs/results/engines/contact-probe-agreement.json
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "docs" / "results" / "optimizer-study" / "runs.jsonl"
AGREEMENT = ROOT / "docs" / "results" / "engines" / "gaits.json"
OUT = ROOT / "docs" / "results" / "engines" / "contact-probe.json"

#: Entries of the study whose env kwargs are not the default ones.
ABLATIONS = ("paper-es no stride update", "paper-es no touch feedback", "paper-es neither")

#: name -> contact settings laid over nao.xml's (MuJoCo's defaults: solref (0.02, 1),
#: solimp (0.9, 0.95, 0.001), pyramidal cone, impratio 1, no noslip).
SETTINGS: dict[str, dict[str, Any]] = {
    "nao.xml": {},
    "solref 0.01": {"solref": (0.01, 1.0)},
    "solimp hard": {"solimp": (0.99, 0.999, 0.001)},
    "solref 0.01 + solimp hard": {"solref": (0.01, 1.0), "solimp": (0.99, 0.999, 0.001)},
    "elliptic cone, impratio 10": {"cone": "elliptic", "impratio": 10.0},
    "noslip 10": {"noslip": 10},
    "all of the above": {
        "solref": (0.01, 1.0),
        "solimp": (0.99, 0.999, 0.001),
        "cone": "elliptic",
        "impratio": 10.0,
        "noslip": 10,
    },
}


def patch(sim: Any, s: dict[str, Any]) -> None:
    """Lay contact settings over a MuJoCoSim's compiled model and settle the start again."""
    import mujoco

    m = sim.m
    if "solref" in s:
        m.geom_solref[:] = s["solref"]
    if "solimp" in s:
        m.geom_solimp[:, :3] = s["solimp"]
    if s.get("cone") == "elliptic":
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    if "impratio" in s:
        m.opt.impratio = s["impratio"]
    if "noslip" in s:
        m.opt.noslip_iterations = s["noslip"]
    # the start pose settled again under these contacts, from fresh data as at construction
    mujoco.mj_resetData(m, sim.d)
    sim._place_grounds()
    sim.command(np.zeros(sim.m.nu))
    sim.start_state = sim._settle()


def walk(job: tuple[str, list[float], list[int]], **env_kwargs: Any) -> dict[str, Any]:
    """One gait on the held-out seeds on MuJoCo under one setting.

    :param job: ``(setting name, normalized gait, reset seeds)``.
    :param env_kwargs: more env keywords (the probe uses the defaults).
    """
    import gymnasium as gym

    name, x, seeds = job
    env = gym.make("nao_walk_env:NaoWalk-v1", engine="mujoco", **env_kwargs)
    patch(env.unwrapped.sim, SETTINGS[name])
    fell, dist = episodes(env, x, seeds)
    env.close()
    return {"success_rate": 1.0 - float(np.mean(fell)), "distance_mean_m": float(np.mean(dist))}


def episodes(env: Any, x: Sequence[float], seeds: Sequence[int]) -> tuple[list[bool], list[float]]:
    """One gait on each reset seed of a one-step env: whether it fell, its distance (m)."""
    fell, dist = [], []
    for s in seeds:
        env.reset(seed=int(s))
        info = env.step(np.asarray(x, dtype=np.float32))[4]
        fell.append(bool(info["fell"]))
        dist.append(float(info["forward_distance_m"]))
    return fell, dist


def holds(r: dict[str, Any]) -> bool:
    return r["success_rate"] >= 0.95 and r["distance_mean_m"] >= 3.0


def agreement(mj: Sequence[dict[str, Any]], pb: Sequence[dict[str, Any]]) -> dict[str, float]:
    """How far one setting's figures agree with PyBullet's, over the gaits."""
    from scipy.stats import spearmanr

    dm = np.array([r["distance_mean_m"] for r in mj])
    dp = np.array([r["distance_mean_m"] for r in pb])
    sm = np.array([r["success_rate"] for r in mj])
    sp = np.array([r["success_rate"] for r in pb])
    return {
        "spearman_distance": float(spearmanr(dm, dp).statistic),
        "distance_bias_m": float(np.mean(dm - dp)),
        "success_abs_diff": float(np.mean(np.abs(sm - sp))),
        "holds_agree": float(np.mean([holds(a) == holds(b) for a, b in zip(mj, pb, strict=True)])),
        "holds_mujoco": int(sum(holds(r) for r in mj)),
        "holds_pybullet": int(sum(holds(r) for r in pb)),
    }


def study_gaits(every: int) -> list[dict[str, Any]]:
    """Every ``every``-th answer of the optimizer study on the full controller, its seeds
    (the study's 20 held-out seeds) and its recorded figures on both engines."""
    from nao_walk_runs.evaluation import holdout_seeds

    lines = [json.loads(s) for s in STUDY.read_text().splitlines() if s.strip()]
    # the entries on the full controller (the ablations' env kwargs differ)
    full = [g for g in lines if g.get("judged_pybullet") and g["entry"] not in ABLATIONS]
    seeds = holdout_seeds(0, 20)  # holdout seed 0, 20 episodes: the study's
    return [
        {"x": g["answer"], "seeds": seeds, "pybullet": g["judged_pybullet"],
         "mujoco": g["judged_mujoco"]}
        for g in full[::every]
    ]  # fmt: skip


def agreement_gaits(every: int) -> list[dict[str, Any]]:
    """Every ``every``-th gait of the engine agreement study (200 uniform draws, the
    shipped gaits, a CMA-ES path), chosen by neither engine's verdict, 2 seeds each."""

    def summary(trials: list[dict[str, Any]]) -> dict[str, float]:
        return {
            "success_rate": 1.0 - float(np.mean([t["fell"] for t in trials])),
            "distance_mean_m": float(np.mean([t["distance"] for t in trials])),
        }

    per = json.loads(AGREEMENT.read_text())["per_gait"][::every]
    return [
        {"x": g["x"], "seeds": g["seeds"], "pybullet": summary(g["pybullet"]),
         "mujoco": summary(g["mujoco"])}
        for g in per
    ]  # fmt: skip


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--gaits",
        choices=("study", "agreement"),
        default="study",
        help="the optimizer study's answers, or the engine agreement study's gaits",
    )
    p.add_argument("--every", type=int, default=4, help="every k-th gait")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    gaits = (study_gaits if args.gaits == "study" else agreement_gaits)(args.every)
    pb = [g["pybullet"] for g in gaits]
    out: dict[str, Any] = {"gaits": len(gaits), "source": args.gaits, "settings": {}}
    with Pool(args.workers) as pool:
        for name, setting in SETTINGS.items():
            mj = pool.map(walk, [(name, g["x"], g["seeds"]) for g in gaits])
            out["settings"][name] = {"contact": setting, **agreement(mj, pb)}
            rec = [g["mujoco"]["distance_mean_m"] for g in gaits]
            got = [r["distance_mean_m"] for r in mj]
            # the check: nao.xml's setting repeats the study's own MuJoCo walks
            out["settings"][name]["distance_vs_recorded_mujoco_m"] = float(
                np.mean(np.abs(np.subtract(got, rec)))
            )
            print(name, json.dumps(out["settings"][name]), flush=True)
    Path(args.out).write_text(json.dumps(out, indent=1), encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
