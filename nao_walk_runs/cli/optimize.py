"""``nao-walk optimize``: evolve a gait into a run folder (or resume one)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..errors import RunError
from .common import (
    DEFAULT_BUDGET,
    CliError,
    check_backend_name,
    check_env,
    check_new_folder,
    check_resume_engine,
    cli_env_kwargs,
    engine_arg,
    gait_names,
    holdout_args,
    json_arg,
    load_gait,
    resume_override,
    run_or_resume,
    run_settings,
)


def cmd_optimize(args: argparse.Namespace) -> int:
    """``nao-walk optimize``: a new run from the options, or ``--resume DIR``.

    :param args: the parsed command line.
    :return: 0, or 130 when interrupted (the resume hint printed).
    """
    from optimizers.base import OptionsError
    from optimizers.registry import RegistryError

    from ..driver import prepare_config, run_optimization
    from ..runfolder import read_config
    from ..task import engine_of

    if args.resume:
        if args.out:
            raise CliError("give either --out (new run) or --resume DIR, not both")
        try:
            cfg = read_config(Path(args.resume))
        except RunError as exc:
            raise CliError(str(exc)) from exc
        out = Path(args.resume)
        config = None
        override = resume_override(args)
        check_backend_name(args.backend)
        check_resume_engine(out, [cfg], args.engine)
    else:
        env_kwargs = cli_env_kwargs(args)
        options = json_arg(args.options, "--options")
        try:
            config = prepare_config(
                args.optimizer,
                options,
                args.budget,
                args.seed,
                env_kwargs,
                **run_settings(args),
                env_id=f"nao_walk_env:{args.env_id}",
                x0=None if args.x0 is None else load_gait(args.x0, args.env_id)["normalized"],
            )
        except (RegistryError, OptionsError, RunError, ImportError) as exc:
            raise CliError(str(exc)) from exc
        check_env(env_kwargs, f"nao_walk_env:{args.env_id}")
        out = Path(
            args.out or f"runs/{args.optimizer}-seed{args.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
        )
        check_new_folder(out)
        cfg = config
        override = None
    res = run_or_resume("optimize", run_optimization, out, config, args, override)
    if res is None:
        return 130
    best = res["best"]
    print(f"run folder: {out}")
    print(
        f"episodes: {res['episodes']} of {cfg['budget']} ({res['trials']} candidates x "
        f"{cfg.get('seeds_per_candidate', 1)} seeds), wall time {res['wall_time_s']:.1f} s"
    )
    if best is not None and best.get("holdout"):
        from ..run_summary import holdout_line

        h = best["holdout"]
        print(
            f"held-out ({h['episodes']} seeds no search used): {holdout_line(h)}; "
            f"judged on {engine_of(cfg)}"
        )
        if best.get("kept_start"):
            from ..run_summary import KEPT_START

            print(KEPT_START)
    return 0


def add_parsers(sub: Any) -> None:
    """Add the parser of ``nao-walk optimize``.

    :param sub: the subparsers of ``nao-walk``.
    """
    what = "evolve a gait into a run folder"
    o = sub.add_parser(
        "optimize",
        help=what,
        description=f"{what.capitalize()}: an optimizer plugin searches the 17 CPG parameters "
        "on training seeds; the recommendation is judged on held-out seeds.",
    )
    o.add_argument(
        "--optimizer", default="paper-es", help="plugin name, see nao-walk optimizers (paper-es)"
    )
    o.add_argument("--options", help="optimizer options as a JSON object (or @file)")
    o.add_argument(
        "--budget",
        type=int,
        default=DEFAULT_BUDGET,
        help=f"training episodes ({DEFAULT_BUDGET})",
    )
    o.add_argument("--workers", type=int, default=None, help="workers (default 2)")
    o.add_argument("--backend", default=None, help="serial | process (default) | ray")
    o.add_argument("--ray-address", default=None, help="join this Ray cluster (ray backend)")
    o.add_argument("--seed", type=int, default=0, help="run seed (0)")
    o.add_argument(
        "--x0",
        metavar="GAIT",
        help=f"start point: a gait name ({gait_names()}), or a best.json or run folder "
        "(default: default)",
    )
    o.add_argument(
        "--env-kwargs",
        help="env keyword arguments: a JSON object, @file, or a preset (flat, robust, rough)",
    )
    engine_arg(o, "of the run (an env keyword, kept on --resume)")
    o.add_argument(
        "--env-id",
        default="NaoWalk-v0",
        choices=("NaoWalk-v0", "NaoWalk-v1", "T1Walk-v0", "T1Walk-v1", "T1Walk-v2"),
        help="the env: NaoWalk-v0 (default; the shipped gaits were found on it), NaoWalk-v1 "
        "(no self-collision, as SimSpark), T1Walk-v0 (the league's Booster T1), T1Walk-v1 "
        "(the T1 with the league's one-cycle command delay) or T1Walk-v2 (the delay, the PD "
        "in the server's motors)",
    )
    holdout_args(o)
    o.add_argument("--out", help="new run folder (default runs/NAME-seedS-TIME)")
    o.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    o.set_defaults(func=cmd_optimize)
