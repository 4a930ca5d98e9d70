"""``nao-walk evaluate`` and ``card``: gaits and policies judged on held-out reset seeds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write_json, atomic_write_text
from ..drivers import short_env_id
from ..policies import policy_folder
from .common import (
    CliError,
    check_backend_name,
    check_env,
    engine_arg,
    engine_name,
    gait_names,
    judge_kwargs,
    load_gait,
    load_trained_policy,
)


def evaluate_gait(
    action: np.ndarray,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int | str = 0,
    backend: str = "process",
    workers: int = 2,
    env_id: str | None = None,
) -> dict[str, Any]:
    """Run a gait over ``episodes`` held-out reset seeds and summarize.

    The seeds are :func:`nao_walk_runs.task.holdout_seed` ``(seed, j)``: odd,
    so never a training seed, and the same as a run's held-out evaluation
    with ``holdout_seed`` = ``seed``.

    :param action: normalized parameters (17,).
    :param env_kwargs: env keyword arguments (terrain, pushes, reset noise, engine...).
        The held-out seeds do not depend on them: on another engine, the same seeds.
    :param episodes: number of reset seeds.
    :param seed: evaluation seed, or the name of a named set (``claim1``...:
        :func:`nao_walk_runs.evaluation.set_seeds`).
    :param backend: evaluation backend name.
    :param workers: workers of the backend.
    :param env_id: the env (a run's ``best.json`` records it); None: the task's
        ``NaoWalk-v0``, on which the shipped gaits were found.
    :return: success rate (no fall), distance and speed mean and std, per-episode rows.
    """
    from ..evaluation import evaluate_action, set_seeds
    from ..task import ENV_ID, engine_of

    env_id = env_id or ENV_ID
    res = evaluate_action(
        action,
        env_kwargs,
        set_seeds(seed, episodes),
        env_id=env_id,
        backend_name=backend,
        workers=workers,
    )
    engine = engine_of({"env_kwargs": env_kwargs})
    return {"seed": seed, "env_id": env_id, "env_kwargs": env_kwargs, "engine": engine, **res}


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``nao-walk evaluate BEST.json|RUN|GAIT``: the figures over held-out reset seeds.

    :param args: the parsed command line.
    :return: 0.
    """
    if args.episodes < 1:
        raise CliError("--episodes must be >= 1")
    _resolve_set(args)
    _check_jsonl(args)
    folder = policy_folder(args.best)
    if folder is not None:
        return _evaluate_policy(args, folder)
    best = load_gait(args.best)
    check_backend_name(args.backend)
    env_kwargs = judge_kwargs(best.get("env_kwargs"), args)
    check_env(env_kwargs)
    if args.backend == "ray":
        from ..backends import import_ray

        try:
            import_ray()
        except ImportError as exc:
            raise CliError(str(exc)) from exc
    res = evaluate_gait(
        np.asarray(best["normalized"]),
        env_kwargs,
        args.episodes,
        args.label,
        args.backend,
        args.workers,
        env_id=best.get("env_id"),
    )
    _print_eval(res, env_kwargs)
    _write(args, res)
    return 0


def _resolve_set(args: argparse.Namespace) -> None:
    """``args.label``: the named set of ``--set``, else the evaluation seed ``--seed`` (0).

    :raises CliError: both given, or an unknown set name.
    """
    from ..task import EVAL_SETS

    if args.set is None:
        args.label = 0 if args.seed is None else args.seed
        return
    if args.seed is not None:
        raise CliError("give --set or --seed, not both")
    if args.set not in EVAL_SETS:
        raise CliError(f"--set {args.set!r}: one of {', '.join(EVAL_SETS)}")
    args.label = args.set


def _check_jsonl(args: argparse.Namespace) -> None:
    """Refuse a ``--jsonl`` file before any episode runs: not ``.jsonl``, or its seed taken."""
    if not args.jsonl:
        return
    from ..tally import TallyError, read_sets

    path = Path(args.jsonl)
    if path.suffix != ".jsonl":
        raise CliError(f"--jsonl {path}: evaluation sets go to a .jsonl file")
    try:
        taken = {s["seed"] for s in read_sets(path)} if path.exists() else set()
    except TallyError as exc:
        raise CliError(str(exc)) from exc
    if args.label in taken:
        raise CliError(f"--jsonl {path} holds a set of evaluation seed {args.label} already")


def _write(args: argparse.Namespace, res: dict[str, Any]) -> None:
    """The figures to ``--json`` (one file) and ``--jsonl`` (one line of a set file)."""
    if args.json:
        atomic_write_json(Path(args.json), res)
        print(f"wrote {args.json}")
    if args.jsonl:
        from ..tally import TallyError, append_set

        try:
            append_set(Path(args.jsonl), res)
        except TallyError as exc:
            raise CliError(str(exc)) from exc
        print(f"appended the set of seed {args.label} to {args.jsonl}")


def _evaluate_policy(args: argparse.Namespace, folder: Path) -> int:
    """``nao-walk evaluate RUN`` for a trained per-cycle policy (serial, in this process).

    :param args: the parsed command line.
    :param folder: the policy's run folder.
    :return: 0.
    """
    from ..evaluation import evaluation_record, set_seeds
    from ..policies import make_env, observation, run_episodes

    meta, act = load_trained_policy(folder)
    env_kwargs = judge_kwargs(meta["env_kwargs"], args)
    try:
        env = make_env(meta["env_id"], env_kwargs, observation(meta))
    except (TypeError, ValueError) as exc:
        raise CliError(f"bad env kwargs {json.dumps(env_kwargs)}: {exc}") from exc
    seeds = set_seeds(args.label, args.episodes)
    res = {
        "seed": args.label,
        "env_kwargs": env_kwargs,
        "engine": engine_name(env_kwargs),
        "policy": str(folder),
        **evaluation_record(seeds, run_episodes(act, env, seeds)),
    }
    env.close()
    _print_eval(res, env_kwargs)
    _write(args, res)
    return 0


def _print_eval(res: dict[str, Any], env_kwargs: dict[str, Any]) -> None:
    """Print an evaluation's figures.

    :param res: the evaluation (``success_rate``, ``distance_mean_m``...).
    :param env_kwargs: the env kwargs it ran with.
    """
    print(f"episodes {res['episodes']}, env kwargs {json.dumps(env_kwargs)}")
    which = res["seed"]
    where = f"the set {which}" if isinstance(which, str) else f"held-out seeds of --seed {which}"
    print(f"{where}, judged on {engine_name(env_kwargs)}")
    print(f"success rate (no fall): {res['success_rate']:.0%} ({res['falls']} falls)")
    print(f"distance: {res['distance_mean_m']:.3f} +- {res['distance_std_m']:.3f} m")
    print(f"speed:    {res['speed_mean_mps']:.3f} +- {res['speed_std_mps']:.3f} m/s")
    print(f"|drift|:  {res['abs_drift_mean_m']:.3f} m")


def card_sets(args: argparse.Namespace) -> list[str | int]:
    """The evaluation sets of ``nao-walk card``: ``--seed S`` (one set), else ``--sets``.

    :param args: the parsed command line (``sets``, ``seed``).
    :raises CliError: both given, or an unknown ``--sets``.
    """
    from ..task import CLAIM_SETS

    if args.seed is not None:
        if args.sets is not None:
            raise CliError("give --sets or --seed, not both")
        return [args.seed]
    named = {"claim": list(CLAIM_SETS), "validation": ["validation"]}
    which = args.sets or "claim"
    if which not in named:
        raise CliError(f"--sets {which!r}: claim or validation")
    return list(named[which])


def _card_gaits(args: argparse.Namespace) -> list[tuple[str, np.ndarray, dict[str, Any], str]]:
    """Each gait of the command line with the env kwargs and env it is judged with (checked).

    The env: ``--env-id``, else the one the gait's run trained on, else ``NaoWalk-v0``.
    """
    from ..conditions import controller_kwargs

    gaits = []
    for g in args.gaits:  # check every input before the first episode
        best = load_gait(g, args.env_id)
        # a run's best.json carries its training distribution: keep the controller
        # only, and the engine (--engine overrides it)
        own = best.get("env_kwargs") or {}
        kw = controller_kwargs(own)
        if args.engine or own.get("engine"):
            kw["engine"] = args.engine or own["engine"]
        env_id = _one_step_env(args.env_id or best.get("env_id"))
        check_env(kw, env_id)
        gaits.append((g, np.asarray(best["normalized"]), kw, env_id))
    return gaits


#: The envs a gait (one step per trial) is judged on.
GAIT_ENVS = ("NaoWalk-v0", "NaoWalk-v1", "T1Walk-v0", "T1Walk-v1", "T1Walk-v2")


def _one_step_env(env_id: str | None) -> str:
    """The module-qualified id of a gait's env (``NaoWalk-v0`` when None).

    :raises CliError: not one of :data:`GAIT_ENVS`.
    """
    short = short_env_id(env_id or GAIT_ENVS[0])
    if short not in GAIT_ENVS:
        raise CliError(f"--env-id {env_id!r}: a gait is judged on {' or '.join(GAIT_ENVS)}")
    return f"nao_walk_env:{short}"


def _sets_line(sets: list[str | int], episodes: int) -> str:
    """The card's first line: which evaluation sets, how many episodes."""
    from ..conditions import set_label

    names = ", ".join(set_label(s) for s in sets)
    kind = "held-out seeds" if isinstance(sets[0], int) else "named evaluation sets"
    return (
        f"Evaluation sets ({kind}): {names}; {len(sets)} x {episodes} episodes per "
        "condition (the same on every engine)."
    )


def cmd_card(args: argparse.Namespace) -> int:
    """``nao-walk card GAIT|best.json ...``: each gait under every test condition.

    :param args: the parsed command line.
    :return: 0.
    """
    from ..conditions import CONDITIONS, TARGETS, card_rows, check_conditions, gait_card

    if args.episodes < 1:
        raise CliError("--episodes must be >= 1")
    check_backend_name(args.backend)
    sets = card_sets(args)
    conditions = args.conditions.split(",") if args.conditions is not None else list(CONDITIONS)
    try:
        names = check_conditions([c for c in conditions if c])
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    gaits = _card_gaits(args)
    out: dict[str, Any] = {
        "episodes": args.episodes,
        "seed": args.seed,
        "sets": [s if isinstance(s, str) else int(s) for s in sets],
        "gaits": {},
    }
    lines = [_sets_line(sets, args.episodes), ""]
    print(lines[0], flush=True)
    for g, x, kw, env_id in gaits:
        card = gait_card(
            x, kw, names, args.episodes, sets=sets, targets=TARGETS.get(g.removesuffix("-v0")),
            backend=args.backend, workers=args.workers, env_id=env_id,
        )  # fmt: skip
        engine = engine_name(kw)
        out["gaits"][g] = {
            "normalized": [float(v) for v in x],
            "env_id": env_id,
            "env_kwargs": kw,
            "engine": engine,
            "card": card,
        }
        shown = {k: v for k, v in kw.items() if k != "engine"}
        block = [f"### {g}" + (f" ({json.dumps(shown)})" if shown else ""), ""]
        block += [f"Judged on {engine}, {short_env_id(env_id)}.", "", *card_rows(card), ""]
        lines += block
        print("\n".join(block), flush=True)
    if args.json:
        atomic_write_json(Path(args.json), out)
        print(f"wrote {args.json}")
    if args.md:
        atomic_write_text(Path(args.md), "\n".join(lines))
        print(f"wrote {args.md}")
    return 0


def add_parsers(sub: Any) -> None:
    """Add the parsers of ``nao-walk evaluate`` and ``card``.

    :param sub: the subparsers of ``nao-walk``.
    """
    from ..conditions import CONDITIONS

    what = "success rate, distance and speed over reset seeds"
    e = sub.add_parser(
        "evaluate",
        help=what,
        description=f"The {what} no search used: a gait, a run's result or a trained policy.",
    )
    e.add_argument(
        "best",
        help=f"a gait name ({gait_names()}), or a run's best.json or folder (a trained "
        "policy's too)",
    )
    e.add_argument("--episodes", type=int, default=20, help="number of reset seeds")
    e.add_argument(
        "--seed",
        type=int,
        default=None,
        help="evaluation seed (default 0: the held-out seeds of runs with holdout seed 0)",
    )
    e.add_argument(
        "--set",
        default=None,
        help="instead of --seed: a named evaluation set no search scores on (validation, "
        "for choosing; claim1, claim2, claim3, for claims), its first --episodes episodes",
    )
    e.add_argument("--env-kwargs", help="override env keyword arguments (JSON object)")
    engine_arg(e, "that judges (overrides the gait's or run's; the same held-out seeds)")
    e.add_argument("--backend", default="process", help="serial | process | ray")
    e.add_argument("--workers", type=int, default=2, help="workers")
    e.add_argument("--json", help="also write the figures to this JSON file")
    e.add_argument(
        "--jsonl",
        help="also append the figures as one evaluation set (a line) to this JSON-lines "
        "file, which nao-walk tally reads",
    )
    e.set_defaults(func=cmd_evaluate)

    what = "gaits under every test condition, on held-out seeds"
    cd = sub.add_parser("card", help=what, description=f"The card of {what}.")
    cd.add_argument(
        "gaits", nargs="+", help=f"gait names ({gait_names()}), or best.json files or run folders"
    )
    cd.add_argument(
        "--conditions",
        default=None,
        help=f"comma-separated condition names (default: all: {','.join(CONDITIONS)})",
    )
    cd.add_argument("--episodes", type=int, default=20, help="held-out episodes per condition")
    cd.add_argument(
        "--sets",
        default=None,
        help="named evaluation sets no search scores on: claim (default: the three claim "
        "sets, the card's claims) or validation (for choosing among search runs)",
    )
    cd.add_argument(
        "--seed",
        type=int,
        default=None,
        help="instead of --sets: the held-out seeds of this one evaluation seed",
    )
    engine_arg(cd, "that judges (overrides each gait's; the same held-out seeds)")
    cd.add_argument(
        "--env-id",
        default=None,
        help="the env: NaoWalk-v0 or NaoWalk-v1 (default: the gait's run's, else NaoWalk-v0)",
    )
    cd.add_argument("--backend", default="process", help="serial | process | ray")
    cd.add_argument("--workers", type=int, default=2, help="workers")
    cd.add_argument("--json", help="also write the figures to this JSON file")
    cd.add_argument("--md", help="also write the cards as markdown to this file")
    cd.set_defaults(func=cmd_card)
