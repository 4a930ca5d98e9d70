"""``nao-walk compare`` and ``report``: optimizers x variants x seeds, and their report."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..errors import RunError
from .common import (
    DEFAULT_BUDGET,
    CliError,
    check_new_folder,
    check_resume_engine,
    cli_env_kwargs,
    engine_arg,
    holdout_args,
    json_arg,
    resume_override,
    run_or_resume,
    run_settings,
)


def cmd_compare(args: argparse.Namespace) -> int:
    """``nao-walk compare``: optimizers x variants x seeds, with a report (or ``--resume``).

    :param args: the parsed command line.
    :return: 0, or 130 when interrupted (the resume hint printed).
    """
    from ..compare import prepare_comparison, read_comparison, run_comparison

    override = None
    if args.resume:
        if args.out:
            raise CliError("give either --out (new comparison) or --resume DIR, not both")
        try:
            old = read_comparison(Path(args.resume))
        except RunError as exc:
            raise CliError(str(exc)) from exc
        out, config = Path(args.resume), None
        override = resume_override(args)
        check_resume_engine(out, [r["config"] for r in old["runs"]], args.engine)
    else:
        if not args.optimizers:
            raise CliError("--optimizers is required for a new comparison")
        out = Path(args.out or f"runs/compare-{time.strftime('%Y%m%d-%H%M%S')}")
        check_new_folder(out)
        variants = json_arg(args.variants, "--variants") if args.variants else None
        try:
            config = prepare_comparison(
                args.optimizers,
                seeds=args.seeds,
                budget=args.budget,
                variants=variants,
                env_kwargs=cli_env_kwargs(args),
                options=json_arg(args.options, "--options"),
                **run_settings(args),
                seed_base=args.seed_base,
                env_id=args.env_id,
            )
        except (RunError, ImportError) as exc:
            raise CliError(str(exc)) from exc
    res = run_or_resume("compare", run_comparison, out, config, args, override)
    if res is None:
        return 130
    u = res["utilization"]
    print(f"comparison folder: {out} (report: {out / 'report.md'})")
    if u["utilization_busy"] is not None:
        print(
            f"this session: {u['runs_this_session']} runs, wall {u['wall_s']:.1f} s, worker "
            f"utilization {u['utilization_busy']:.1%} (CPU {u['utilization_cpu']:.1%}) "
            f"on {u['workers']} workers"
        )
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """``nao-walk report DIR``: rewrite a comparison's report; ``--export DEST`` copies it.

    A single run folder (no ``compare.json``) can only be exported.

    :param args: the parsed command line.
    :return: 0.
    """
    from ..compare import CONFIG, export_comparison, read_comparison, write_comparison_report
    from ..runfolder import export_run

    if not (Path(args.dir) / CONFIG).exists() and (Path(args.dir) / "config.json").exists():
        if not args.export:
            raise CliError(f"{args.dir} is a run folder: its report is summary.md; use --export")
        try:
            files = export_run(Path(args.dir), Path(args.export))
        except RunError as exc:
            raise CliError(str(exc)) from exc
        print(f"exported {len(files)} files to {args.export}")
        return 0
    try:
        cfg = read_comparison(Path(args.dir))
        if args.export:
            files = export_comparison(Path(args.dir), Path(args.export))
            print(f"exported {len(files)} files to {args.export}")
        else:
            write_comparison_report(Path(args.dir), cfg)
    except RunError as exc:
        raise CliError(str(exc)) from exc
    print(f"report: {Path(args.export or args.dir) / 'report.md'}")
    return 0


def add_parsers(sub: Any) -> None:
    """Add the parsers of ``nao-walk compare`` and ``report``.

    :param sub: the subparsers of ``nao-walk``.
    """
    what = "optimizers x variants x seeds, with a report"
    c = sub.add_parser(
        "compare",
        help=what,
        description=f"Compare {what}: every entry on the same budget and held-out seeds, "
        "each run an ordinary run folder.",
    )
    c.add_argument(
        "--optimizers",
        help="entries: name or name@variant, comma-separated: optimizer plugins "
        "(nao-walk optimizers) or the RL drivers' algorithms (an unknown name lists them)",
    )
    c.add_argument(
        "--variants",
        help='named env-kwargs overrides as a JSON object (or @file); default {"full": {}}',
    )
    c.add_argument("--seeds", type=int, default=5, help="runs per entry (5)")
    c.add_argument("--seed-base", type=int, default=0, help="first run seed (0)")
    c.add_argument(
        "--budget",
        type=int,
        default=DEFAULT_BUDGET,
        help=f"training episodes per run ({DEFAULT_BUDGET})",
    )
    c.add_argument("--options", help="per-optimizer options: JSON object keyed by name")
    c.add_argument("--env-kwargs", help="base env kwargs: JSON object, @file, or a preset")
    engine_arg(c, 'of every variant that does not set its own ({"engine": ...})')
    c.add_argument(
        "--env-id",
        default="NaoWalk-v0",
        help="the env: NaoWalk-v0 (default), NaoWalk-v1, or NaoWalkResidual-v0 / -v1 "
        "(per-cycle policies)",
    )
    holdout_args(c)
    c.add_argument("--workers", type=int, default=None, help="runs at once (default 2)")
    c.add_argument("--backend", default=None, help="process (default) | ray | serial")
    c.add_argument("--ray-address", default=None, help="join this Ray cluster (ray backend)")
    c.add_argument("--out", help="new comparison folder")
    c.add_argument("--resume", metavar="DIR", help="continue the comparison in DIR")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_compare)

    what = "rewrite a comparison's report (and export it)"
    rp = sub.add_parser(
        "report",
        help=what,
        description=f"{what.capitalize()}: report.md, table.csv and the figures from the run "
        "folders.",
    )
    rp.add_argument("dir", help="a comparison folder (or a run folder, with --export)")
    rp.add_argument(
        "--export",
        metavar="DEST",
        help="copy the report and each run's small files (no trial logs) to DEST",
    )
    rp.set_defaults(func=cmd_report)
