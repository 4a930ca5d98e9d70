"""``nao-walk play``: a gait walks on a running league server as one player of a team.

The agent a team can run: it connects to ``rcssservermj`` (started by the team,
e.g. ``rcssservermj --sync`` with its monitor), joins as player ``--unum`` of
``--team`` with the league robot (the T1), beams to ``--beam`` (allowed before
kick-off), servos to the stance and walks the gait by the paper's controller
for ``--seconds``, reading the server's percepts and sending one message of
PD commands per 20 ms cycle (:class:`nao_walk_env.sim.league_server.LeagueAgent`).
Watch it in the league's monitor. It prints how far the torso went.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from .common import CliError, load_gait

#: What ``nao-walk play --help`` says (plain text: argparse and the docs print it as it is).
DESCRIPTION = (
    "Join a running rcssservermj as player --unum of --team with the league robot, beam to "
    "--beam (before kick-off), servo to the stance and walk the gait for --seconds; print how "
    "far the torso went."
)


def add_parsers(sub: Any) -> None:
    """Add ``play``."""
    p = sub.add_parser(
        "play",
        help="walk a gait on a running rcssservermj as player N of a team",
        description=DESCRIPTION,
    )
    p.add_argument("gait", help="a best.json or run folder of a T1Walk search")
    p.add_argument("--host", default="127.0.0.1", help="the server's host (127.0.0.1)")
    p.add_argument("--port", type=int, default=60000, help="the server's agent port (60000)")
    p.add_argument("--team", default="NaoWalk", help="the team name (NaoWalk)")
    p.add_argument("--unum", type=int, default=1, help="the player's number (1)")
    p.add_argument("--seconds", type=float, default=30.0, help="how long to walk (30 s)")
    p.add_argument(
        "--beam", type=float, nargs=3, metavar=("X", "Y", "DEG"), default=(-5.0, 0.0, 0.0),
        help="where to beam before walking: x, y (m) and heading (deg) (-5 0 0)",
    )  # fmt: skip
    p.set_defaults(func=cmd_play)


def cmd_play(args: argparse.Namespace) -> int:
    """Walk the gait on the server; print the distance walked as JSON."""
    from nao_walk_env import env_class

    best = load_gait(args.gait)
    env_id = str(best.get("env_id", ""))
    cls = env_class(env_id)
    if "rcssservermj" not in cls.robot.engines:
        raise CliError(f"{args.gait}: a gait of {env_id}, whose robot the league has not")
    if not (args.seconds > 0 and math.isfinite(args.seconds)):
        raise CliError(f"--seconds must be a positive number, got {args.seconds}")
    kw = best.get("env_kwargs") or {}
    # the env version's motor interface (T1Walk-v2: the PD in the server's motors)
    motor = {**cls.engine_defaults, **(kw.get("engine_settings") or {})}.get("motor", "velocity")
    print(json.dumps(play(best, cls.robot, args, motor)), flush=True)
    return 0


def play(
    best: dict[str, Any], robot: Any, args: argparse.Namespace, motor: str = "velocity"
) -> dict[str, Any]:
    """Join, beam, settle and walk; the torso's start, end and lowest, and the touchdowns.

    :param motor: ``"velocity"`` (velocity servos, ``T1Walk-v0``/``-v1``) or ``"pd"`` (the
        paper's PD in the server's motors, ``T1Walk-v2``).
    """
    from nao_walk_env.config import ControllerConfig, controller_keys
    from nao_walk_env.controller import CPGController
    from nao_walk_env.params import decode
    from nao_walk_env.pd import motor_pd_gains
    from nao_walk_env.sim.league_server import LeagueAgent
    from nao_walk_env.sim.league_sim import TOUCH_HEIGHT, SoleKinematics

    kw = best.get("env_kwargs") or {}
    config = ControllerConfig.from_keywords({k: kw[k] for k in controller_keys() if k in kw})
    params = decode(np.asarray(best["normalized"], dtype=float), *robot.param_bounds)
    kin = SoleKinematics(robot)
    try:
        agent = LeagueAgent(robot, args.host, args.port, args.team, args.unum, connect_timeout=5)
    except OSError as e:
        raise CliError(f"no rcssservermj at {args.host}:{args.port}: {e}") from e
    try:
        x, y, deg = args.beam
        agent.exchange(f"(beam {x} {y} {deg})")
        agent.settle()
        ctrl = CPGController(params, 0.02, *kin.ranges, config, robot=robot)
        kp, kd, scale = motor_pd_gains(ctrl.p_gain, ctrl.d_gain, robot.motor_kv)
        start = list(agent.percept["pos"])
        lowest = start[2]
        for _ in range(int(round(args.seconds / 0.02))):
            p = agent.percept
            lowest = min(lowest, p["pos"][2])
            left, right = kin.sole_heights(p["pos"], p["quat"], p["q"])
            touch = (left <= TOUCH_HEIGHT, right <= TOUCH_HEIGHT)
            if motor == "pd":
                q_target, rate = ctrl.step_targets(p["q"], p["qd"], touch)
                agent.command_pd(q_target, np.asarray(rate) * scale, kp, kd)
            else:
                agent.command(ctrl.step_list(p["q"], p["qd"], touch))
            agent.exchange()
        end = list(agent.percept["pos"])
    finally:
        agent.close()
    return {
        "start_m": start,
        "end_m": end,
        "distance_m": math.dist(start[:2], end[:2]),
        "touchdowns": ctrl.touchdowns,
        "seconds": args.seconds,
        # the fall rule's height part (the server perceives no other body on the ground)
        "lowest_torso_m": lowest,
        "fell": lowest < robot.fall_height,
    }
