"""Kinematic ceiling of the paper's controller under the joint speed limit (no physics).

For a grid of hip heights ``H`` (crouch depth) and foot lifts ``h`` (lean
``gamma = 0``, which shifts hip pitch by a constant and changes no rate; roll
0), prints the fastest tracked walking speed ``v = alpha omega / pi`` whose
commanded joint targets never need more than 6.1395 rad/s
(:func:`nao_walk_env.kinematics_limits.max_trackable_speed`): free (any
stride inside reach and the joint ranges, any frequency), for the cosine
stance of eq. (3) and the linear stance, and capped by the box of
:mod:`nao_walk_env.params` (``f <= 2.5`` Hz, ``alpha <= 0.2`` m). Then the peak
target rates of the shipped ``DEFAULT_GAIT`` and of the long CMA-ES run's best
gait (``docs/results/long-cma/best.json``), and the ceiling of their geometry.
Pure numpy, a few seconds on one core.

    python experiments/kinematic_ceiling.py
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from nao_walk_env.gaits import DEFAULT_GAIT
from nao_walk_env.kinematics_limits import (
    MAX_JOINT_SPEED,
    gait_kinematics,
    max_trackable_speed,
    trackable_omega,
)
from nao_walk_env.params import PARAM_HIGH, PARAM_INDEX

REPO = Path(__file__).resolve().parents[1]
H_GRID = (0.17, 0.19, 0.21, 0.23, 0.245, 0.265)
LIFT_GRID = (0.005, 0.01, 0.02, 0.03, 0.06)
OMEGA_BOX = float(PARAM_HIGH[PARAM_INDEX["omega"]])
ALPHA_BOX = float(PARAM_HIGH[PARAM_INDEX["alpha_max"]])


def _fmt(v: float, spec: str = ".3f") -> str:
    return "-" if not math.isfinite(v) else format(v, spec)


def ceiling_table() -> None:
    print(f"Ceiling speed (m/s) under the joint speed limit {MAX_JOINT_SPEED} rad/s, gamma = 0")
    print("free: any valid stride and frequency; box: f <= 2.5 Hz and alpha <= 0.2 m;")
    print("'-': no stride keeps the targets inside reach and the joint ranges\n")
    print(
        "| H (m) | h (m) | cosine: v (m/s) | at f (Hz) | stride (m) | limiting joint "
        "| linear: v (m/s) | cosine in the box: v (m/s) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for H in H_GRID:  # noqa: N806
        for h in LIFT_GRID:
            c = max_trackable_speed(H, h, 0.0, "cosine")
            lin = max_trackable_speed(H, h, 0.0, "linear")
            box = max_trackable_speed(
                H, h, 0.0, "cosine", alpha_limit=ALPHA_BOX, omega_limit=OMEGA_BOX
            )
            print(
                f"| {H:.3f} | {h:.3f} | {_fmt(c.speed)} | {_fmt(c.frequency, '.2f')} "
                f"| {_fmt(c.alpha)} | {c.limiting_joint or '-'} | {_fmt(lin.speed)} "
                f"| {_fmt(box.speed)} |"
            )


def gait_rows() -> None:
    best = json.loads((REPO / "docs/results/long-cma/best.json").read_text())["physical"]
    print("\nPeak target rates (rad/s) of shipped gaits, at their full stride alpha_max\n")
    print(
        "| gait | profile | f (Hz) | stride (m) | hip pitch | knee | ankle pitch | hip/ankle roll "
        "| tracked v (m/s) | trackable f at this stride (Hz) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, g in (("DEFAULT_GAIT", DEFAULT_GAIT), ("long-cma best", best)):
        for profile in ("cosine", "linear"):
            k = gait_kinematics(g, profile)
            r = k.peak_rates
            w = trackable_omega(g["alpha_max"], g["H"], g["h"], g["gamma"], g["roll"], profile)
            print(
                f"| {name} | {profile} | {g['omega'] / (2 * math.pi):.3f} | {g['alpha_max']:.4f} "
                f"| {r['hip_pitch']:.2f} | {r['knee']:.2f} | {r['ankle_pitch']:.2f} "
                f"| {r['hip_roll']:.2f} | {k.speed:.3f} | {w / (2 * math.pi):.2f} |"
            )
    print("\nCeiling of each gait's geometry (its H, gamma, roll; cosine stance)\n")
    print("| gait | h (m) | v (m/s) | at f (Hz) | stride (m) | limiting joint | in the box (m/s) |")
    print("|---|---|---|---|---|---|---|")
    for name, g in (("DEFAULT_GAIT", DEFAULT_GAIT), ("long-cma best", best)):
        for h in (g["h"], 0.005):
            c = max_trackable_speed(g["H"], h, g["gamma"], "cosine", g["roll"])
            b = max_trackable_speed(
                g["H"], h, g["gamma"], "cosine", g["roll"], ALPHA_BOX, OMEGA_BOX
            )
            print(
                f"| {name} | {h:.4f} | {c.speed:.3f} | {c.frequency:.2f} | {c.alpha:.3f} "
                f"| {c.limiting_joint} | {b.speed:.3f} |"
            )


if __name__ == "__main__":
    ceiling_table()
    gait_rows()
