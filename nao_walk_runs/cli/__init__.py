"""The ``nao-walk`` command: one module per subcommand (or group of them).

- :mod:`~nao_walk_runs.cli.optimize`: ``optimize`` (a run folder, or ``--resume``);
- :mod:`~nao_walk_runs.cli.compare`: ``compare`` and ``report``;
- :mod:`~nao_walk_runs.cli.optimizers`: ``optimizers`` (the plugins and their options);
- :mod:`~nao_walk_runs.cli.replay`: ``replay`` (a video or the viewer);
- :mod:`~nao_walk_runs.cli.evaluate`: ``evaluate`` and ``card``;
- :mod:`~nao_walk_runs.cli.play`: ``play`` (a gait on a running league server);
- :mod:`~nao_walk_runs.cli.common`: what they share (input parsing, gait loading, errors);
- ``tally``: :mod:`nao_walk_runs.tally` adds its own parser.

Each module's ``add_parsers(sub)`` adds its subcommands; a new subcommand is a
module here and one entry of :data:`SUBCOMMANDS`. Bad input (unknown optimizer,
gait or backend, bad JSON, a missing or corrupt file) prints one line on stderr
that names the valid choices where there is a list, and exits with code 2,
before anything is written.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import Any

from .. import tally
from . import compare, evaluate, optimize, optimizers, play, replay
from .common import CliError, Parser

#: What adds each group of subcommands to ``nao-walk``'s subparsers, in the order
#: ``nao-walk --help`` lists them.
SUBCOMMANDS: tuple[Callable[[Any], Any], ...] = (
    optimize.add_parsers,
    compare.add_parsers,
    optimizers.add_parsers,
    replay.add_parsers,
    evaluate.add_parsers,
    tally.add_parser,
    play.add_parsers,
)

#: What ``nao-walk --help`` says first (plain text: argparse prints it as it is).
DESCRIPTION = (
    "nao-walk: evolve and learn walking gaits for the RoboCup 3D Nao (Uchitane & "
    "Hatanaka's CPG) in Gymnasium, and judge them on held-out reset seeds."
)


def version() -> str:
    """The installed package's version (its metadata), or ``unknown`` from an uninstalled tree."""
    try:
        return metadata.version("nao-walk")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> Parser:
    """The argument parser of ``nao-walk``."""
    p = Parser(prog="nao-walk", description=DESCRIPTION)
    p.add_argument("--version", action="version", version=f"nao-walk {version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for add in SUBCOMMANDS:
        add(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``nao-walk``.

    :param argv: arguments (default ``sys.argv[1:]``).
    :return: exit code (0 ok, 2 bad input, 130 interrupted).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "workers", None) is not None and args.workers < 1:
            raise CliError("--workers must be >= 1")
        if getattr(args, "budget", None) is not None and args.budget < 1:
            raise CliError("--budget must be >= 1")
        return int(args.func(args))
    except CliError as exc:
        msg = " ".join(str(exc).split())
        print(f"nao-walk: error: {msg}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
