"""``nao-walk optimizers``: the optimizer plugins found, with their options."""

from __future__ import annotations

import argparse
import json
from typing import Any


def cmd_optimizers(args: argparse.Namespace) -> int:
    """``nao-walk optimizers``: the plugins found, with their options (``--json``: as JSON).

    :param args: the parsed command line.
    :return: 0.
    """
    import dataclasses

    from optimizers.base import describe_options
    from optimizers.registry import RegistryError, default_registry

    reg = default_registry()
    listing = []
    for name in reg.names():
        try:
            cls = reg.get(name)
        except RegistryError as exc:
            listing.append({"name": name, "error": str(exc)})
            continue
        opts_cls = getattr(cls, "Options", None)
        opts = describe_options(opts_cls) if dataclasses.is_dataclass(opts_cls) else []
        summary = getattr(cls, "summary", "") or (cls.__doc__ or "").strip().split("\n")[0]
        listing.append(
            {
                "name": name,
                "class": f"{cls.__module__}:{cls.__qualname__}",
                "summary": summary,
                "options": opts,
            }
        )
    if args.json:
        print(json.dumps(listing, indent=2))
        return 0
    for item in listing:
        if "error" in item:
            print(f"{item['name']}: {item['error']}")
            continue
        print(f"{item['name']}  ({item['class']})\n    {item['summary']}")
        if item["options"]:
            print("    options (--options JSON): name, type, default, meaning")
        for o in item["options"]:
            print(f"      {o['name']:<24} {o['type']:<5} {o['default']!r:<10} {o['doc']}")
        print()
    return 0


def add_parsers(sub: Any) -> None:
    """Add the parser of ``nao-walk optimizers``.

    :param sub: the subparsers of ``nao-walk``.
    """
    what = "list the optimizer plugins and their options"
    ls = sub.add_parser(
        "optimizers",
        help=what,
        description=f"{what.capitalize()} (the entry-point group nao_walk_env.optimizers).",
    )
    ls.add_argument("--json", action="store_true", help="machine-readable listing")
    ls.set_defaults(func=cmd_optimizers)
