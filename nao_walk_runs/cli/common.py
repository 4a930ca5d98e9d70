"""What the subcommands of ``nao-walk`` share: input parsing, gait loading, errors, options.

Every bad input raises :class:`CliError` with one line that names what is wrong
and, where there is a list, the valid choices; :func:`nao_walk_runs.cli.main`
prints it and exits with code 2 before anything is written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from ..errors import RunError

#: Default budget of ``nao-walk optimize`` and ``compare``: about five minutes on two cores.
DEFAULT_BUDGET = 600


class CliError(Exception):
    """Bad input: reported as one line on stderr, exit code 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are :class:`CliError` (one line, exit code 2)."""

    def error(self, message: str) -> NoReturn:
        """Raise ``message`` as a :class:`CliError` (argparse would print usage and exit)."""
        raise CliError(message)


def json_arg(text: str | None, what: str) -> dict[str, Any]:
    """Parse a JSON object given inline or as ``@path``.

    :param text: the option's value (None: an empty object).
    :param what: the option's name, for the error.
    :raises CliError: an unreadable file, not JSON, or not an object.
    """
    if text is None:
        return {}
    src = text
    if text.startswith("@"):
        try:
            src = Path(text[1:]).read_text(encoding="utf-8")
        except OSError as exc:
            raise CliError(f"{what}: cannot read {text[1:]}: {exc.strerror}") from exc
    try:
        value = json.loads(src)
    except json.JSONDecodeError as exc:
        raise CliError(f"{what} is not valid JSON ({exc.msg} at char {exc.pos})") from exc
    if not isinstance(value, dict):
        raise CliError(f"{what} must be a JSON object, got {type(value).__name__}")
    return value


def env_kwargs_arg(text: str | None) -> dict[str, Any]:
    """``--env-kwargs``: a preset name (``robust``, ``rough``...), a JSON object, or ``@file``.

    :param text: the option's value (None: no keyword arguments).
    :raises CliError: an unknown preset name, bad JSON, or a bad preset inside the object.
    """
    from ..task import PRESETS, resolve_env_kwargs

    if text is None:
        return {}
    name = text.strip()
    if name in PRESETS:
        return resolve_env_kwargs(name)
    try:
        return resolve_env_kwargs(json_arg(text, "--env-kwargs"))
    except CliError:
        if name.startswith(("{", "[", "@")):
            raise
        raise CliError(
            f"--env-kwargs {name!r} is neither a preset ({', '.join(PRESETS)}) nor a JSON "
            "object (or @file)"
        ) from None
    except RunError as exc:
        raise CliError(str(exc)) from exc


def with_engine(env_kwargs: dict[str, Any], engine: str | None) -> dict[str, Any]:
    """``env_kwargs`` with ``--engine`` laid in (unchanged when no ``--engine``).

    :param env_kwargs: the env kwargs of ``--env-kwargs``.
    :param engine: ``--engine`` (None: not given).
    :raises CliError: ``env_kwargs`` (``--env-kwargs``) name another engine.
    """
    if engine is None:
        return env_kwargs
    given = env_kwargs.get("engine")
    if given is not None and given != engine:
        raise CliError(
            f"--engine {engine} conflicts with engine {given!r} in --env-kwargs; give only one"
        )
    return {**env_kwargs, "engine": engine}


def cli_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``--env-kwargs`` and ``--engine`` of the command line, merged (conflicts refused).

    :param args: the parsed command line.
    """
    return with_engine(env_kwargs_arg(args.env_kwargs), args.engine)


def judge_kwargs(recorded: dict[str, Any] | None, args: argparse.Namespace) -> dict[str, Any]:
    """The env kwargs a recorded gait or policy is judged with.

    Its own env kwargs, overridden by ``--env-kwargs``; ``--engine`` overrides its
    engine (a gait searched on MuJoCo judged on PyBullet, say).

    :param recorded: the gait's or policy's own env kwargs.
    :param args: the parsed command line.
    """
    env_kwargs = dict(recorded or {})
    env_kwargs.update(cli_env_kwargs(args))
    return env_kwargs


def engine_name(env_kwargs: dict[str, Any]) -> str:
    """The engine env kwargs run on (their ``engine``, else the env's default).

    :param env_kwargs: env keyword arguments.
    """
    from ..task import engine_of

    return engine_of({"env_kwargs": env_kwargs})


def gait_names() -> str:
    """The shipped gaits' names, for the help of the options that take a gait."""
    import nao_walk_env

    return ", ".join(nao_walk_env.GAITS)


def load_gait(path: str, env_id: str | None = None) -> dict[str, Any]:
    """A gait: a name of ``nao_walk_env.GAITS``, a ``best.json``, or a run folder's.

    Any JSON object with a 17-long ``normalized`` list is a gait; a name of
    ``nao_walk_env.GAITS`` (e.g. ``default``) stands for that shipped gait, with
    its controller's env kwargs and the env it was searched on (``NaoWalk-v1``;
    ``NaoWalk-v0`` for the ``-v0`` names). Given ``env_id``, a plain name means
    the gait shipped for that env's version (``nao_walk_env.gaits.gait_name``).

    :param path: the gait's name, or a file or run folder.
    :param env_id: the env the gait will walk on, if known.
    :return: the ``best.json`` content (``normalized``, ``env_kwargs``, ``env_id``...).
    :raises CliError: neither a gait name nor a file, a corrupt file, or a trained
        policy's result without its ``policy.json``.
    """
    import nao_walk_env
    from nao_walk_env.gaits import env_version, gait_name
    from nao_walk_env.params import N_PARAMS

    gaits = nao_walk_env.GAITS
    if path in gaits:
        name = gait_name(path, env_version(env_id)) if env_id else path
        kw = dict(nao_walk_env.GAIT_ENV_KWARGS.get(name, {}))
        searched_on = "NaoWalk-v0" if name.endswith("-v0") else "NaoWalk-v1"
        return {
            "normalized": [float(v) for v in gaits[name]],
            "env_kwargs": kw,
            "env_id": env_id or f"nao_walk_env:{searched_on}",
        }
    p = Path(path)
    if p.is_dir():  # a run folder
        p = p / "best.json"
        if not p.is_file():
            raise CliError(f"{p}: no such file (the run has no result yet)")
    if not p.is_file():
        raise CliError(
            f"{path}: no such file or run folder, and not a gait name ({', '.join(gaits)})"
        )
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CliError(f"{path} is corrupt: not valid JSON") from exc
    if isinstance(data, dict) and data.get("policy_json"):
        # a trained per-cycle policy's result: its "normalized" is only the base gait
        raise CliError(f"{path}: the trained policy's {data['policy_json']} is missing beside it")
    x = data.get("normalized") if isinstance(data, dict) else None
    if (
        not isinstance(x, list)
        or len(x) != N_PARAMS
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in x)
    ):
        raise CliError(f"{path} is corrupt: no 'normalized' list of {N_PARAMS} finite numbers")
    _recorded_engine(data)
    return data


def _recorded_engine(best: dict[str, Any]) -> None:
    """Put a ``best.json``'s recorded ``engine`` into its env kwargs, if they lack it.

    Runs record their engine resolved beside ``env_kwargs``; one that differs from
    today's default (it changed since) must still judge the gait on its physics.

    :param best: a ``best.json`` content (changed in place).
    """
    from nao_walk_env.sim import DEFAULT_ENGINE

    kw = best.get("env_kwargs")
    engine = best.get("engine")
    if isinstance(kw, dict) and "engine" not in kw and engine not in (None, DEFAULT_ENGINE):
        best["env_kwargs"] = {**kw, "engine": engine}


def check_env(env_kwargs: dict[str, Any], env_id: str | None = None) -> None:
    """Build the env once (:func:`nao_walk_runs.checks.check_env_kwargs`).

    :param env_kwargs: env keyword arguments.
    :param env_id: the env they are for; None: ``NaoWalk-v0``, or ``NaoWalk-v1`` for
        ``engine="ode"`` (SimSpark's physics has no self-collision, so no ``-v0``).
    :raises CliError: the env rejects them.
    """
    from ..checks import check_env_kwargs

    if env_id is None:
        env_id = "nao_walk_env:NaoWalk-v1" if env_kwargs.get("engine") == "ode" else None
    try:
        check_env_kwargs(env_kwargs, *([] if env_id is None else [env_id]))
    except RunError as exc:
        raise CliError(str(exc)) from exc


def run_settings(args: argparse.Namespace) -> dict[str, Any]:
    """K, held-out settings and backend of a new run or comparison, from the command line.

    :param args: the parsed command line.
    """
    return {
        "seeds_per_candidate": args.seeds_per_candidate,
        "holdout": args.holdout,
        "holdout_every": args.holdout_every,
        "holdout_seed": args.holdout_seed,
        "backend": args.backend or "process",
        "workers": args.workers or 2,
        "ray_address": args.ray_address,
    }


def resume_override(args: argparse.Namespace) -> dict[str, Any]:
    """The backend settings a resume takes from the command line (None: the folder's own).

    :param args: the parsed command line.
    """
    return {"backend": args.backend, "workers": args.workers, "ray_address": args.ray_address}


def check_new_folder(out: Path) -> None:
    """Refuse to start a new run or comparison in a folder that holds anything.

    :param out: the new folder.
    :raises CliError: ``out`` is a file or a non-empty directory.
    """
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CliError(f"{out} exists and is not empty (use --resume {out} to continue it)")


def run_or_resume(
    command: str,
    run: Callable[..., dict[str, Any]],
    out: Path,
    config: dict[str, Any] | None,
    args: argparse.Namespace,
    override: dict[str, Any] | None,
) -> dict[str, Any] | None:
    """Run (or resume) ``nao-walk COMMAND`` into ``out``.

    :param command: ``optimize`` or ``compare``, for the resume hint.
    :param run: :func:`~nao_walk_runs.driver.run_optimization` or
        :func:`~nao_walk_runs.compare.run_comparison`.
    :param out: the run or comparison folder.
    :param config: the new folder's config (None to resume).
    :param args: the parsed command line (``resume``, ``no_progress``).
    :param override: backend settings of a resume.
    :return: ``run``'s result, or None when interrupted (the resume hint printed).
    :raises CliError: the run fails on bad input (RunError, ImportError).
    """
    try:
        return run(
            out,
            config,
            resume=bool(args.resume),
            progress=not args.no_progress,
            backend_override=override,
        )
    except (RunError, ImportError) as exc:
        raise CliError(str(exc)) from exc
    except KeyboardInterrupt:
        print(f"\ninterrupted; continue with: nao-walk {command} --resume {out}", file=sys.stderr)
        return None


def check_resume_engine(out: Path, configs: Sequence[dict[str, Any]], engine: str | None) -> None:
    """Refuse ``--engine`` on a resume that would change the engine of a run.

    A resumed run keeps its engine (recorded in its config): its episodes so far
    ran on it. ``--engine`` naming that same engine is allowed.

    :param out: the run or comparison folder.
    :param configs: the config of each run in it.
    :param engine: ``--engine`` (None: not given).
    :raises CliError: ``engine`` differs from a run's recorded engine.
    """
    from ..task import engine_of

    if engine is None:
        return
    recorded = sorted({engine_of(c) for c in configs})
    if recorded != [engine]:
        raise CliError(
            f"{out} runs on engine {', '.join(recorded)}; a resume keeps it "
            f"(drop --engine {engine})"
        )


def check_backend_name(name: str | None) -> None:
    """Refuse a ``--backend`` that is not one of :data:`nao_walk_runs.backends.BACKENDS`.

    :param name: ``--backend`` (None: not given).
    :raises CliError: an unknown name (the message lists the known ones).
    """
    from ..backends import BACKENDS

    if name is not None and name not in BACKENDS:
        raise CliError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")


def load_trained_policy(folder: Path) -> tuple[dict[str, Any], Any]:
    """A trained policy's ``policy.json`` and act (:func:`nao_walk_runs.policies.load_policy`).

    :param folder: the policy's run folder.
    :raises CliError: the policy cannot be loaded, or SB3 is missing.
    """
    from ..policies import load_policy

    try:
        return load_policy(folder)
    except ImportError as exc:
        raise CliError(f"trained policies need SB3: pip install 'nao-walk[sb3]' ({exc})") from exc
    except RunError as exc:
        raise CliError(str(exc)) from exc


def engine_arg(p: argparse.ArgumentParser, what: str) -> None:
    """Add ``--engine {pybullet,mujoco,ode}``: an env keyword (default: the env's, pybullet).

    :param p: the subcommand's parser.
    :param what: what the engine runs, for the help.
    """
    from nao_walk_env.sim import DEFAULT_ENGINE, ENGINES

    p.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        default=None,
        help=f"physics engine {what} (default: the recorded one, else {DEFAULT_ENGINE}; "
        "mujoco: pip install 'nao-walk[mujoco]'; ode, SimSpark's physics: "
        "apt-get install libode-dev before installing nao-walk)",
    )


def holdout_args(p: argparse.ArgumentParser) -> None:
    """Add K and the held-out settings of a new run or comparison.

    :param p: the subcommand's parser.
    """
    p.add_argument(
        "--seeds-per-candidate",
        type=int,
        default=1,
        help="K: score each candidate by its mean over K reset seeds; the budget counts "
        "episodes (1)",
    )
    p.add_argument(
        "--holdout",
        type=int,
        default=20,
        help="held-out episodes per evaluation of the recommendation (20; 0: none)",
    )
    p.add_argument(
        "--holdout-every",
        type=int,
        default=None,
        help="also evaluate every M training episodes (default: at the end only)",
    )
    p.add_argument("--holdout-seed", type=int, default=0, help="seed of the held-out seeds (0)")
