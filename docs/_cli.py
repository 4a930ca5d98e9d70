"""The ``nao-walk`` parser the CLI page documents (``docs/cli.md``).

The page's ``argparse`` directive names :func:`parser` here, so a move of the
command line's module changes this one import.
"""

from __future__ import annotations

import argparse

from nao_walk_runs.cli import build_parser


def parser() -> argparse.ArgumentParser:
    """The ``nao-walk`` command's argument parser, subcommands included."""
    return build_parser()
