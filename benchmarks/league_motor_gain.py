"""The league robots' velocity-servo gain: which leg gain holds the start's stance.

rcssservermj steps its actuators explicitly (MuJoCo's Euler integrator), so the
servo ``kd (u - qd)`` the paper's velocity commands go through is stable only
up to a gain per joint inertia. For each leg gain (the held joints at 2 N m
s/rad), the in-process robot is placed as the server places a player and
servoed to the stance for 4 s (``LeagueSim``'s start); printed: the torso's
height and speed at the end, the largest joint rate (chatter), whether it fell.

    python benchmarks/league_motor_gain.py --robot t1 --gains 6 10 15
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from nao_walk_env.robots import get_robot
from nao_walk_env.sim.league_sim import LeagueSim


def measure(robot_name: str, gain: float) -> dict[str, float]:
    """The settled start of ``robot_name`` with leg gain ``gain``."""
    robot = get_robot(robot_name)
    kv = robot.motor_kv[: robot.n_held] + (float(gain),) * 12
    sim = LeagueSim(robot=dataclasses.replace(robot, motor_kv=kv), time_step=0.005, substeps=4)
    pos, _, lin, _ = sim.base()
    _, qd = sim.joint_states()
    left, right, other = sim.contacts()
    return {
        "gain": gain,
        "torso_z_m": float(pos[2]),
        "torso_speed_mps": float(np.linalg.norm(lin)),
        "max_joint_rate_rad_s": float(np.abs(qd).max()),
        "fell": bool(pos[2] < robot.fall_height or other),
        "feet_force_n": float(left + right),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="t1", choices=("t1", "k1"))
    ap.add_argument("--gains", type=float, nargs="+", default=(6.0, 10.0, 15.0))
    args = ap.parse_args()
    print("| leg gain (N m s/rad) | torso z (m) | torso speed (m/s) | max joint rate (rad/s) "
          "| fell | feet force (N) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for g in args.gains:
        r = measure(args.robot, g)
        print(
            f"| {g:g} | {r['torso_z_m']:.3f} | {r['torso_speed_mps']:.3f} | "
            f"{r['max_joint_rate_rad_s']:.2f} | {r['fell']} | {r['feet_force_n']:.0f} |"
        )


if __name__ == "__main__":
    main()
