"""``nao-walk replay``: a video (GIF, MP4) or the viewer of one episode of a gait or policy."""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import share_mode
from ..policies import policy_folder
from .common import (
    CliError,
    check_env,
    engine_arg,
    engine_name,
    gait_names,
    judge_kwargs,
    load_gait,
    load_trained_policy,
)


def _rollout(
    best: dict[str, Any], policy: Any, env_kwargs: dict[str, Any], seed: int, render_mode: str
) -> tuple[list[np.ndarray] | None, float, dict[str, Any]]:
    """One episode of a gait (on its ``env_id``, else NaoWalk-v0) or of a trained policy
    (its per-cycle env).

    :param best: the gait (``normalized``, ``env_id``); ignored for a policy.
    :param policy: ``(policy.json content, act)``, or None for the gait.
    :param env_kwargs: the episode's env kwargs.
    :param seed: its reset seed.
    :param render_mode: ``rgb_array_list`` (frames) or ``human`` (the viewer).
    :return: ``(frames or None, trial reward, trial info)``.
    """
    import gymnasium as gym

    if policy is not None:
        from ..policies import make_env, observation, run_episodes

        meta, act = policy
        env = make_env(meta["env_id"], env_kwargs, observation(meta), render_mode=render_mode)
        ((reward, info),) = run_episodes(act, env, [seed])
    else:
        env_id = best.get("env_id") or "nao_walk_env:NaoWalk-v0"
        env = gym.make(env_id, render_mode=render_mode, **env_kwargs)
        env.reset(seed=seed)
        _, reward, _, _, info = env.step(np.asarray(best["normalized"], dtype=np.float32))
    frames = env.render() if render_mode == "rgb_array_list" else None
    env.close()
    return frames, float(reward), info


def _write_video(frames: list[np.ndarray], path: str, kind: str, fps: int) -> None:
    """Write ``frames`` as a GIF or MP4 to ``path`` atomically (a kill leaves no partial file).

    :param frames: RGB frames.
    :param path: the video file.
    :param kind: ``gif`` or ``mp4``.
    :param fps: frames per second.
    """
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
    """Frames of two episodes next to each other (the shorter one holds its last frame).

    :param left: the left episode's frames.
    :param right: the right episode's frames.
    """
    n = max(len(left), len(right))
    return [
        np.concatenate([left[min(i, len(left) - 1)], right[min(i, len(right) - 1)]], axis=1)
        for i in range(n)
    ]


def cmd_replay(args: argparse.Namespace) -> int:
    """``nao-walk replay BEST.json|RUN|GAIT``: a video of a gait's or a trained policy's episode.

    :param args: the parsed command line.
    :return: 0.
    """
    folder = policy_folder(args.best)
    policy = load_trained_policy(folder) if folder is not None else None
    best = (
        {"normalized": None, "env_kwargs": policy[0]["env_kwargs"]}
        if policy is not None
        else load_gait(args.best)
    )
    if not (args.gif or args.mp4 or args.gui):
        raise CliError("give --gif PATH, --mp4 PATH or --gui")
    env_kwargs = judge_kwargs(best.get("env_kwargs"), args)
    engine = engine_name(env_kwargs)
    from nao_walk_env.nao_walk_residual_v0 import RESIDUAL_ENV_KWARGS

    base_kwargs = {k: v for k, v in env_kwargs.items() if k not in RESIDUAL_ENV_KWARGS}
    check_env(base_kwargs)
    seed = args.seed
    if seed is None:
        from ..task import holdout_seed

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
        other, other_kwargs = _beside(args.beside, base_kwargs, _one_step_env(best, policy))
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


def _one_step_env(best: dict[str, Any], policy: Any) -> str:
    """The one-step env of the replayed episode's version (NaoWalk-v0 when unrecorded)."""
    from nao_walk_env.gaits import env_version

    env_id = policy[0]["env_id"] if policy is not None else best.get("env_id")
    return f"nao_walk_env:NaoWalk-v{env_version(env_id) if env_id else 0}"


def _beside(
    gait: str, base_kwargs: dict[str, Any], env_id: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """``--beside GAIT``: the gait and its env kwargs, checked before anything is rendered.

    The open-loop gait runs on the same reset seed (the same rough floor), on the
    left, with its own controller (extensions) and this episode's conditions and
    engine.

    :param gait: ``--beside``.
    :param base_kwargs: the replayed episode's env kwargs without the residual env's own.
    :param env_id: the one-step env of the replayed episode's version: a name means the
        gait shipped for it, and walks on it.
    """
    from ..conditions import CONTROLLER_KEYS, controller_kwargs

    other = {**load_gait(gait, env_id), "env_id": env_id}
    other_kwargs = {k: v for k, v in base_kwargs.items() if k not in CONTROLLER_KEYS}
    other_kwargs.update(controller_kwargs(other.get("env_kwargs")))
    check_env(other_kwargs)
    return other, other_kwargs


def add_parsers(sub: Any) -> None:
    """Add the parser of ``nao-walk replay``.

    :param sub: the subparsers of ``nao-walk``.
    """
    what = "render a trial of best.json to a video or the GUI"
    r = sub.add_parser(
        "replay",
        help=what,
        description=f"{what[0].upper()}{what[1:]}: a gait, a run's result or a trained "
        "policy, on one reset seed.",
    )
    r.add_argument(
        "best",
        help=f"a gait name ({gait_names()}), or a run's best.json or folder (a trained "
        "policy's too)",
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
    engine_arg(r, "to replay on (overrides the gait's or run's)")
    r.set_defaults(func=cmd_replay)
