"""The ``nao-walk`` command: optimize, list optimizers, replay and evaluate gaits.

Bad input (unknown optimizer or backend, bad JSON, a missing or corrupt file)
prints one line on stderr and exits with code 2, before anything is written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .atomic import share_mode
from .errors import RunError
from .policies import policy_folder

#: Default budget of ``nao-walk optimize``: about five minutes on two cores.
DEFAULT_BUDGET = 600


class CliError(Exception):
    """Bad input: reported as one line on stderr, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise CliError(message)


def _json_arg(text: str | None, what: str) -> dict[str, Any]:
    """Parse a JSON object given inline or as ``@path``."""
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


def _env_kwargs(text: str | None) -> dict[str, Any]:
    """``--env-kwargs``: a preset name (``robust``, ``rough``...), a JSON object, or ``@file``."""
    from .task import PRESETS, resolve_env_kwargs

    if text is None:
        return {}
    if text.strip() in PRESETS:
        return resolve_env_kwargs(text.strip())
    try:
        return resolve_env_kwargs(_json_arg(text, "--env-kwargs"))
    except RunError as exc:
        raise CliError(str(exc)) from exc


def _with_engine(env_kwargs: dict[str, Any], engine: str | None) -> dict[str, Any]:
    """``env_kwargs`` with ``--engine`` laid in (unchanged when no ``--engine``).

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


def _cli_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``--env-kwargs`` and ``--engine`` of the command line, merged (conflicts refused)."""
    return _with_engine(_env_kwargs(args.env_kwargs), args.engine)


def _judge_kwargs(recorded: dict[str, Any] | None, args: argparse.Namespace) -> dict[str, Any]:
    """The env kwargs a recorded gait or policy is judged with.

    Its own env kwargs, overridden by ``--env-kwargs``; ``--engine`` overrides its
    engine (a gait searched on MuJoCo judged on PyBullet, say).
    """
    env_kwargs = dict(recorded or {})
    env_kwargs.update(_cli_env_kwargs(args))
    return env_kwargs


def _engine(env_kwargs: dict[str, Any]) -> str:
    """The engine env kwargs run on (their ``engine``, else the env's default)."""
    from .task import engine_of

    return engine_of({"env_kwargs": env_kwargs})


def _load_best(path: str) -> dict[str, Any]:
    """Read a ``best.json`` (or any JSON with a 17-long ``normalized`` list).

    A name of ``nao_walk_env.GAITS`` (e.g. ``default``) stands for that shipped gait.
    """
    import nao_walk_env
    from nao_walk_env.params import N_PARAMS

    gaits = nao_walk_env.GAITS
    if path in gaits:
        kw = dict(nao_walk_env.GAIT_ENV_KWARGS.get(path, {}))
        return {"normalized": [float(v) for v in gaits[path]], "env_kwargs": kw}
    p = Path(path)
    if p.is_dir():  # a run folder
        p = p / "best.json"
    if not p.is_file():
        raise CliError(f"{p}: no such file")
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
    """
    from nao_walk_env.sim import DEFAULT_ENGINE

    kw = best.get("env_kwargs")
    engine = best.get("engine")
    if isinstance(kw, dict) and "engine" not in kw and engine not in (None, DEFAULT_ENGINE):
        best["env_kwargs"] = {**kw, "engine": engine}


def _check_env(env_kwargs: dict[str, Any]) -> None:
    from .checks import check_env_kwargs

    try:
        check_env_kwargs(env_kwargs)
    except RunError as exc:
        raise CliError(str(exc)) from exc


def _run_settings(args: argparse.Namespace) -> dict[str, Any]:
    """K, held-out settings and backend of a new run or comparison, from the command line."""
    return {
        "seeds_per_candidate": args.seeds_per_candidate,
        "holdout": args.holdout,
        "holdout_every": args.holdout_every,
        "holdout_seed": args.holdout_seed,
        "backend": args.backend or "process",
        "workers": args.workers or 2,
        "ray_address": args.ray_address,
    }


def _resume_override(args: argparse.Namespace) -> dict[str, Any]:
    """The backend settings a resume takes from the command line (None: the folder's own)."""
    return {"backend": args.backend, "workers": args.workers, "ray_address": args.ray_address}


def _check_new_folder(out: Path) -> None:
    """Refuse to start a new run or comparison in a folder that holds anything.

    :raises CliError: ``out`` is a file or a non-empty directory.
    """
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CliError(f"{out} exists and is not empty (use --resume {out} to continue it)")


def _run_or_resume(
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


# -- optimize ----------------------------------------------------------------------


def cmd_optimize(args: argparse.Namespace) -> int:
    """``nao-walk optimize``."""
    from optimizers.base import OptionsError
    from optimizers.registry import RegistryError

    from .driver import prepare_config, run_optimization
    from .runfolder import read_config
    from .task import engine_of

    if args.resume:
        if args.out:
            raise CliError("give either --out (new run) or --resume DIR, not both")
        try:
            cfg = read_config(Path(args.resume))
        except RunError as exc:
            raise CliError(str(exc)) from exc
        out = Path(args.resume)
        config = None
        override = _resume_override(args)
        if args.backend is not None and args.backend not in ("serial", "process", "ray"):
            raise CliError(f"unknown backend {args.backend!r}; known: serial, process, ray")
        _check_resume_engine(out, [cfg], args.engine)
    else:
        env_kwargs = _cli_env_kwargs(args)
        options = _json_arg(args.options, "--options")
        try:
            config = prepare_config(
                args.optimizer,
                options,
                args.budget,
                args.seed,
                env_kwargs,
                **_run_settings(args),
                x0=None if args.x0 is None else _load_best(args.x0)["normalized"],
            )
        except (RegistryError, OptionsError, RunError, ImportError) as exc:
            raise CliError(str(exc)) from exc
        _check_env(env_kwargs)
        out = Path(
            args.out or f"runs/{args.optimizer}-seed{args.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
        )
        _check_new_folder(out)
        cfg = config
        override = None
    res = _run_or_resume("optimize", run_optimization, out, config, args, override)
    if res is None:
        return 130
    best = res["best"]
    print(f"run folder: {out}")
    print(
        f"episodes: {res['episodes']} of {cfg['budget']} ({res['trials']} candidates x "
        f"{cfg.get('seeds_per_candidate', 1)} seeds), wall time {res['wall_time_s']:.1f} s"
    )
    if best is not None and best.get("holdout"):
        from .reports import holdout_line

        h = best["holdout"]
        print(
            f"held-out ({h['episodes']} seeds no search used): {holdout_line(h)}; "
            f"judged on {engine_of(cfg)}"
        )
    return 0


def _check_resume_engine(out: Path, configs: Sequence[dict[str, Any]], engine: str | None) -> None:
    """Refuse ``--engine`` on a resume that would change the engine of a run.

    A resumed run keeps its engine (recorded in its config): its episodes so far
    ran on it. ``--engine`` naming that same engine is allowed.

    :raises CliError: ``engine`` differs from a run's recorded engine.
    """
    from .task import engine_of

    if engine is None:
        return
    recorded = sorted({engine_of(c) for c in configs})
    if recorded != [engine]:
        raise CliError(
            f"{out} runs on engine {', '.join(recorded)}; a resume keeps it "
            f"(drop --engine {engine})"
        )


# -- optimizers ---------------------------------------------------------------------


def cmd_optimizers(args: argparse.Namespace) -> int:
    """``nao-walk optimizers``: the plugins found, with their options."""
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


# -- replay -------------------------------------------------------------------------


def _load_policy(folder: Path) -> tuple[dict[str, Any], Any]:
    """A trained policy's ``policy.json`` and act (:func:`nao_walk_runs.policies.load_policy`)."""
    from .policies import load_policy

    try:
        return load_policy(folder)
    except ImportError as exc:
        raise CliError(f"trained policies need SB3: pip install 'nao-walk[sb3]' ({exc})") from exc
    except RunError as exc:
        raise CliError(str(exc)) from exc


def _rollout(
    best: dict[str, Any], policy: Any, env_kwargs: dict[str, Any], seed: int, render_mode: str
) -> tuple[list[np.ndarray] | None, float, dict[str, Any]]:
    """One episode of a gait (NaoWalk-v0) or of a trained policy (its per-cycle env)."""
    import gymnasium as gym

    if policy is not None:
        from .policies import make_env, observation, run_episodes

        meta, act = policy
        env = make_env(meta["env_id"], env_kwargs, observation(meta), render_mode=render_mode)
        ((reward, info),) = run_episodes(act, env, [seed])
    else:
        env = gym.make("nao_walk_env:NaoWalk-v0", render_mode=render_mode, **env_kwargs)
        env.reset(seed=seed)
        _, reward, _, _, info = env.step(np.asarray(best["normalized"], dtype=np.float32))
    frames = env.render() if render_mode == "rgb_array_list" else None
    env.close()
    return frames, float(reward), info


def _write_video(frames: list[np.ndarray], path: str, kind: str, fps: int) -> None:
    import imageio.v3 as iio

    dest = Path(path)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{dest.name}.", suffix=f".{kind}", dir=dest.parent if str(dest.parent) else "."
    )
    os.close(fd)
    try:
        if kind == "gif":
            iio.imwrite(tmp, np.asarray(frames), duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(tmp, np.asarray(frames), fps=fps)
        share_mode(tmp)
        os.replace(tmp, dest)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    print(f"wrote {dest} ({len(frames)} frames at {fps} fps)")


def _side_by_side(left: list[np.ndarray], right: list[np.ndarray]) -> list[np.ndarray]:
    """Frames of two episodes next to each other (the shorter one holds its last frame)."""
    n = max(len(left), len(right))
    return [
        np.concatenate([left[min(i, len(left) - 1)], right[min(i, len(right) - 1)]], axis=1)
        for i in range(n)
    ]


def cmd_replay(args: argparse.Namespace) -> int:
    """``nao-walk replay BEST.json|RUN``: a video of a gait's or a trained policy's episode."""
    folder = policy_folder(args.best)
    policy = _load_policy(folder) if folder is not None else None
    best = (
        {"normalized": None, "env_kwargs": policy[0]["env_kwargs"]}
        if policy is not None
        else _load_best(args.best)
    )
    if not (args.gif or args.mp4 or args.gui):
        raise CliError("give --gif PATH, --mp4 PATH or --gui")
    env_kwargs = _judge_kwargs(best.get("env_kwargs"), args)
    engine = _engine(env_kwargs)
    from nao_walk_env.nao_walk_residual_v0 import RESIDUAL_ENV_KWARGS

    base_kwargs = {k: v for k, v in env_kwargs.items() if k not in RESIDUAL_ENV_KWARGS}
    _check_env(base_kwargs)
    seed = args.seed
    if seed is None:
        from .task import holdout_seed

        seed = holdout_seed(0, 0)  # the first held-out seed
    if args.mp4:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:
            raise CliError("--mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg") from exc
    if args.gui:
        try:
            _, reward, info = _rollout(best, policy, env_kwargs, seed, "human")
        except RuntimeError as exc:  # no display
            raise CliError(f"--gui: {exc}") from exc
        print(f"reward {reward:.4f}, distance {info['forward_distance_m']:.3f} m, on {engine}")
        return 0
    if args.beside:
        other, other_kwargs = _beside(args.beside, base_kwargs)
    frames, reward, info = _rollout(best, policy, env_kwargs, seed, "rgb_array_list")
    if args.beside:
        oframes, oreward, oinfo = _rollout(other, None, other_kwargs, seed, "rgb_array_list")
        print(
            f"{args.beside} (left): reward {oreward:.4f}, distance "
            f"{oinfo['forward_distance_m']:.3f} m, fell {oinfo['fell']}"
        )
        frames = _side_by_side(oframes, frames)
    fps = 25
    for path, kind in ((args.gif, "gif"), (args.mp4, "mp4")):
        if path:
            _write_video(frames, path, kind, fps)
    print(
        f"reward {reward:.4f}, distance {info['forward_distance_m']:.3f} m, "
        f"fell {info['fell']}, on {engine} (seed {seed})"
    )
    return 0


def _beside(gait: str, base_kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``--beside GAIT``: the gait and its env kwargs, checked before anything is rendered.

    The open-loop gait runs on the same reset seed (the same rough floor), on the
    left, with its own controller (extensions) and this episode's conditions and
    engine.
    """
    from .conditions import CONTROLLER_KEYS, controller_kwargs

    other = _load_best(gait)
    other_kwargs = {k: v for k, v in base_kwargs.items() if k not in CONTROLLER_KEYS}
    other_kwargs.update(controller_kwargs(other.get("env_kwargs")))
    _check_env(other_kwargs)
    return other, other_kwargs


# -- evaluate -----------------------------------------------------------------------


def evaluate(
    action: np.ndarray,
    env_kwargs: dict[str, Any],
    episodes: int,
    seed: int = 0,
    backend: str = "process",
    workers: int = 2,
) -> dict[str, Any]:
    """Run a gait over ``episodes`` held-out reset seeds and summarize.

    The seeds are :func:`nao_walk_runs.task.holdout_seed` ``(seed, j)``: odd,
    so never a training seed, and the same as a run's held-out evaluation
    with ``holdout_seed`` = ``seed``.

    :param action: normalized parameters (17,).
    :param env_kwargs: env keyword arguments (terrain, pushes, reset noise, engine...).
        The held-out seeds do not depend on them: on another engine, the same seeds.
    :param episodes: number of reset seeds.
    :param seed: evaluation seed.
    :param backend: evaluation backend name.
    :param workers: workers of the backend.
    :return: success rate (no fall), distance and speed mean and std, per-episode rows.
    """
    from .evaluation import evaluate_action, holdout_seeds
    from .task import engine_of

    res = evaluate_action(
        action, env_kwargs, holdout_seeds(seed, episodes), backend_name=backend, workers=workers
    )
    engine = engine_of({"env_kwargs": env_kwargs})
    return {"seed": seed, "env_kwargs": env_kwargs, "engine": engine, **res}


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``nao-walk evaluate BEST.json|RUN|GAIT``."""
    if args.episodes < 1:
        raise CliError("--episodes must be >= 1")
    folder = policy_folder(args.best)
    if folder is not None:
        return _evaluate_policy(args, folder)
    best = _load_best(args.best)
    if args.backend not in ("serial", "process", "ray"):
        raise CliError(f"unknown backend {args.backend!r}; known: serial, process, ray")
    env_kwargs = _judge_kwargs(best.get("env_kwargs"), args)
    _check_env(env_kwargs)
    if args.backend == "ray":
        from .backends import import_ray

        try:
            import_ray()
        except ImportError as exc:
            raise CliError(str(exc)) from exc
    res = evaluate(
        np.asarray(best["normalized"]),
        env_kwargs,
        args.episodes,
        args.seed,
        args.backend,
        args.workers,
    )
    _print_eval(res, env_kwargs)
    if args.json:
        from .atomic import atomic_write_json

        atomic_write_json(Path(args.json), res)
        print(f"wrote {args.json}")
    return 0


def cmd_card(args: argparse.Namespace) -> int:
    """``nao-walk card GAIT|best.json ...``: each gait under every test condition."""
    from .atomic import atomic_write_json, atomic_write_text
    from .conditions import card_rows, check_conditions, controller_kwargs, gait_card

    if args.episodes < 1:
        raise CliError("--episodes must be >= 1")
    if args.backend not in ("serial", "process", "ray"):
        raise CliError(f"unknown backend {args.backend!r}; known: serial, process, ray")
    try:
        names = check_conditions([c for c in args.conditions.split(",") if c])
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    gaits = []
    for g in args.gaits:  # check every input before the first episode
        best = _load_best(g)
        # a run's best.json carries its training distribution: keep the controller
        # only, and the engine (--engine overrides it)
        own = best.get("env_kwargs") or {}
        kw = controller_kwargs(own)
        if args.engine or own.get("engine"):
            kw["engine"] = args.engine or own["engine"]
        _check_env(kw)
        gaits.append((g, np.asarray(best["normalized"]), kw))
    out: dict[str, Any] = {"episodes": args.episodes, "seed": args.seed, "gaits": {}}
    lines = [
        f"Held-out seeds: --seed {args.seed}, {args.episodes} episodes per condition "
        "(the same on every engine).",
        "",
    ]
    for g, x, kw in gaits:
        card = gait_card(
            x, kw, names, args.episodes, args.seed, backend=args.backend, workers=args.workers
        )
        engine = _engine(kw)
        out["gaits"][g] = {
            "normalized": [float(v) for v in x],
            "env_kwargs": kw,
            "engine": engine,
            "card": card,
        }
        shown = {k: v for k, v in kw.items() if k != "engine"}
        block = [f"### {g}" + (f" ({json.dumps(shown)})" if shown else ""), ""]
        block += [f"Judged on {engine}.", "", *card_rows(card), ""]
        lines += block
        print("\n".join(block), flush=True)
    if args.json:
        atomic_write_json(Path(args.json), out)
        print(f"wrote {args.json}")
    if args.md:
        atomic_write_text(Path(args.md), "\n".join(lines))
        print(f"wrote {args.md}")
    return 0


def _print_eval(res: dict[str, Any], env_kwargs: dict[str, Any]) -> None:
    print(f"episodes {res['episodes']}, env kwargs {json.dumps(env_kwargs)}")
    print(f"held-out seeds of --seed {res['seed']}, judged on {_engine(env_kwargs)}")
    print(f"success rate (no fall): {res['success_rate']:.0%} ({res['falls']} falls)")
    print(f"distance: {res['distance_mean_m']:.3f} +- {res['distance_std_m']:.3f} m")
    print(f"speed:    {res['speed_mean_mps']:.3f} +- {res['speed_std_mps']:.3f} m/s")
    print(f"|drift|:  {res['abs_drift_mean_m']:.3f} m")


def _evaluate_policy(args: argparse.Namespace, folder: Path) -> int:
    """``nao-walk evaluate RUN`` for a trained per-cycle policy (serial, in this process)."""
    from .evaluation import holdout_seeds, report
    from .policies import make_env, observation, run_episodes

    meta, act = _load_policy(folder)
    env_kwargs = _judge_kwargs(meta["env_kwargs"], args)
    try:
        env = make_env(meta["env_id"], env_kwargs, observation(meta))
    except (TypeError, ValueError) as exc:
        raise CliError(f"bad env kwargs {json.dumps(env_kwargs)}: {exc}") from exc
    seeds = holdout_seeds(args.seed, args.episodes)
    res = {
        "seed": args.seed,
        "env_kwargs": env_kwargs,
        "engine": _engine(env_kwargs),
        "policy": str(folder),
        **report(seeds, run_episodes(act, env, seeds)),
    }
    env.close()
    _print_eval(res, env_kwargs)
    if args.json:
        from .atomic import atomic_write_json

        atomic_write_json(Path(args.json), res)
        print(f"wrote {args.json}")
    return 0


# -- compare ------------------------------------------------------------------------


def cmd_compare(args: argparse.Namespace) -> int:
    """``nao-walk compare``: optimizers x variants x seeds, with a report."""
    from .compare import prepare_comparison, read_comparison, run_comparison

    override = None
    if args.resume:
        if args.out:
            raise CliError("give either --out (new comparison) or --resume DIR, not both")
        try:
            old = read_comparison(Path(args.resume))
        except RunError as exc:
            raise CliError(str(exc)) from exc
        out, config = Path(args.resume), None
        override = _resume_override(args)
        _check_resume_engine(out, [r["config"] for r in old["runs"]], args.engine)
    else:
        if not args.optimizers:
            raise CliError("--optimizers is required for a new comparison")
        out = Path(args.out or f"runs/compare-{time.strftime('%Y%m%d-%H%M%S')}")
        _check_new_folder(out)
        variants = _json_arg(args.variants, "--variants") if args.variants else None
        try:
            config = prepare_comparison(
                args.optimizers,
                seeds=args.seeds,
                budget=args.budget,
                variants=variants,
                env_kwargs=_cli_env_kwargs(args),
                options=_json_arg(args.options, "--options"),
                **_run_settings(args),
                seed_base=args.seed_base,
                env_id=args.env_id,
            )
        except (RunError, ImportError) as exc:
            raise CliError(str(exc)) from exc
    res = _run_or_resume("compare", run_comparison, out, config, args, override)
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
    """
    from .compare import CONFIG, export_comparison, read_comparison, write_comparison_report
    from .runfolder import export_run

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


def _engine_arg(p: argparse.ArgumentParser, what: str) -> None:
    """``--engine {pybullet,mujoco}``: an env keyword (default: the env's, pybullet)."""
    from nao_walk_env.sim import DEFAULT_ENGINE, ENGINES

    p.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        default=None,
        help=f"physics engine {what} (default: the recorded one, else {DEFAULT_ENGINE}; "
        "mujoco: pip install 'nao-walk[mujoco]')",
    )


def _holdout_args(p: argparse.ArgumentParser) -> None:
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


# -- parser -------------------------------------------------------------------------


def _optimize_parser(sub: Any) -> None:
    """Add the subcommand parser(s) of ``nao-walk optimize``."""
    o = sub.add_parser("optimize", help="evolve a gait into a run folder")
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
        help="start point: a gait name (GAITS), or a best.json / run folder (default: 'default')",
    )
    o.add_argument(
        "--env-kwargs",
        help="env keyword arguments: a JSON object, @file, or a preset (flat, robust, rough)",
    )
    _engine_arg(o, "of the run (an env keyword, kept on --resume)")
    _holdout_args(o)
    o.add_argument("--out", help="new run folder (default runs/NAME-seedS-TIME)")
    o.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    o.set_defaults(func=cmd_optimize)


def _compare_parser(sub: Any) -> None:
    """Add the subcommand parser(s) of ``nao-walk compare``, ``report`` and ``optimizers``."""
    c = sub.add_parser("compare", help="optimizers x variants x seeds, with a report")
    c.add_argument(
        "--optimizers",
        help="entries: name or name@variant, comma-separated "
        "(optimizer plugins and SB3 algorithms sac, ppo, td3, ars)",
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
    _engine_arg(c, 'of every variant that does not set its own ({"engine": ...})')
    c.add_argument(
        "--env-id",
        default="NaoWalk-v0",
        help="NaoWalk-v0 (default) or NaoWalkResidual-v0 (per-cycle policies: sac, ppo, ars)",
    )
    _holdout_args(c)
    c.add_argument("--workers", type=int, default=None, help="runs at once (default 2)")
    c.add_argument("--backend", default=None, help="process (default) | ray | serial")
    c.add_argument("--ray-address", default=None, help="join this Ray cluster (ray backend)")
    c.add_argument("--out", help="new comparison folder")
    c.add_argument("--resume", metavar="DIR", help="continue the comparison in DIR")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_compare)

    rp = sub.add_parser("report", help="rewrite a comparison's report (and export it)")
    rp.add_argument("dir", help="a comparison folder (or a run folder, with --export)")
    rp.add_argument(
        "--export",
        metavar="DEST",
        help="copy the report and each run's small files (no trial logs) to DEST",
    )
    rp.set_defaults(func=cmd_report)

    ls = sub.add_parser("optimizers", help="list the optimizer plugins and their options")
    ls.add_argument("--json", action="store_true", help="machine-readable listing")
    ls.set_defaults(func=cmd_optimizers)


def _replay_parser(sub: Any) -> None:
    """Add the subcommand parser(s) of ``nao-walk replay``."""
    r = sub.add_parser("replay", help="render a trial of best.json to a video or the GUI")
    r.add_argument(
        "best", help="best.json or folder of a run (a trained policy too), or a gait name (GAITS)"
    )
    r.add_argument("--gif", help="write an animated GIF here")
    r.add_argument("--mp4", help="write an MP4 here (needs imageio-ffmpeg)")
    r.add_argument("--gui", action="store_true", help="open the engine's viewer (a display)")
    r.add_argument(
        "--beside",
        metavar="GAIT",
        help="render this open-loop gait (name or best.json) on the same reset "
        "seed, side by side (left)",
    )
    r.add_argument(
        "--seed", type=int, default=None, help="reset seed (default: the first held-out seed)"
    )
    r.add_argument("--env-kwargs", help="override env keyword arguments (JSON object)")
    _engine_arg(r, "to replay on (overrides the gait's or run's)")
    r.set_defaults(func=cmd_replay)


def _evaluate_parser(sub: Any) -> None:
    """Add the subcommand parser(s) of ``nao-walk evaluate`` and ``card``."""
    e = sub.add_parser("evaluate", help="success rate, distance and speed over reset seeds")
    e.add_argument(
        "best", help="best.json or folder of a run (a trained policy too), or a gait name (GAITS)"
    )
    e.add_argument("--episodes", type=int, default=20, help="number of reset seeds")
    e.add_argument(
        "--seed",
        type=int,
        default=0,
        help="evaluation seed (0: the held-out seeds of runs with holdout seed 0)",
    )
    e.add_argument("--env-kwargs", help="override env keyword arguments (JSON object)")
    _engine_arg(e, "that judges (overrides the gait's or run's; the same held-out seeds)")
    e.add_argument("--backend", default="process", help="serial | process | ray")
    e.add_argument("--workers", type=int, default=2, help="workers")
    e.add_argument("--json", help="also write the figures to this JSON file")
    e.set_defaults(func=cmd_evaluate)

    cd = sub.add_parser("card", help="gaits under every test condition, on held-out seeds")
    cd.add_argument("gaits", nargs="+", help="gait names (GAITS) or best.json files / run folders")
    cd.add_argument(
        "--conditions",
        default="flat,noise,rough1,rough2,physics,pushes,long",
        help="comma-separated condition names (default: all)",
    )
    cd.add_argument("--episodes", type=int, default=20, help="held-out episodes per condition")
    cd.add_argument("--seed", type=int, default=123, help="evaluation seed (123)")
    _engine_arg(cd, "that judges (overrides each gait's; the same held-out seeds)")
    cd.add_argument("--backend", default="process", help="serial | process | ray")
    cd.add_argument("--workers", type=int, default=2, help="workers")
    cd.add_argument("--json", help="also write the figures to this JSON file")
    cd.add_argument("--md", help="also write the cards as markdown to this file")
    cd.set_defaults(func=cmd_card)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``nao-walk``."""
    p = _Parser(prog="nao-walk", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (_optimize_parser, _compare_parser, _replay_parser, _evaluate_parser):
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
    except SystemExit as exc:  # --help
        return int(exc.code or 0)


if __name__ == "__main__":
    sys.exit(main())
