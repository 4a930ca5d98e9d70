"""Deploying a trained per-cycle policy: what it sees, how it acts, how it walks, its files.

A policy trained on ``NaoWalkResidual-v0`` (by :mod:`baselines.sb3_residual`
or any driver registered in :mod:`nao_walk_runs.drivers`) is saved in its run
folder as ``policy.json`` (what rebuilds it) beside its weights. Everything
needed to *use* one is here, in the run machinery, so that ``nao-walk
evaluate`` and ``replay`` and the driver's own held-out evaluations walk a
policy the same way:

- **observation**: the fixed scales of the residual env's 60 observations
  (:data:`OBS_SCALE`; no running statistics to save, so the policy file is all
  a user needs), the named subsets a policy may see (:data:`OBSERVATIONS`) and
  the env wrapped accordingly (:func:`make_env`);
- **exact inference** (:func:`exact_act`): an episode of a residual policy is a
  chaotic system, and torch's float32 matrix products take CPU-specific code
  paths (other low bits on an AMD and an Intel CPU: a shipped ARS policy
  walked its recorded held-out floors to other rewards on another machine).
  So held-out episodes do not use torch's forward pass but the same network
  in float64, every dot product an exactly rounded sum (:func:`math.fsum`; a
  float32 weight times a float32 input is exact in float64): the action
  depends on the weights and the observation only;
- **the episode runner** (:func:`run_episodes`);
- **loading** (:func:`load_policy`): ``policy.json`` read and checked here, the
  network rebuilt around the weights by the driver that trained it.

Nothing here imports torch or a driver at import time: gaits are evaluated
and replayed without them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from operator import mul
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import RunError

if TYPE_CHECKING:
    from .drivers import DriverRegistry

#: A deterministic policy: scaled observation -> action.
Act = Callable[[np.ndarray], np.ndarray]
#: The description of a saved policy in its run folder.
POLICY_JSON = "policy.json"


def obs_scale() -> np.ndarray:
    """Fixed observation scales (typical magnitudes) of the residual env's 60 entries."""
    return np.concatenate(
        [
            np.full(12, 1.0),  # leg joint angles (rad)
            np.full(12, 10.0),  # leg joint rates (rad/s)
            [0.3, 0.3],  # torso roll, pitch (rad)
            [3.0] * 3,  # gyro (rad/s)
            [10.0] * 3,  # accelerometer (m/s^2)
            [30.0] * 2,  # foot forces (N)
            [1.0] * 2,  # contacts
            [1.0] * 6,  # phases sin/cos
            [0.1],  # stride alpha (m)
            np.full(17, 1.0),  # base parameters (normalized)
        ]
    ).astype(np.float32)


#: See :func:`obs_scale`.
OBS_SCALE = obs_scale()

#: What a policy sees: names -> indices of ``NaoWalkResidual-v0``'s 60 observations.
#: ``all``: everything (the default). ``imu-phase``: the torso's roll, pitch, gyro
#: and accelerometer, the foot contacts and the three oscillator phases (sin, cos),
#: 16 entries: the inputs of Rahme et al. 2020's ARS policies (IMU and the gait
#: generator's phase), plus the contacts the CPG's phase reset uses.
OBSERVATIONS: dict[str, tuple[int, ...]] = {
    "all": tuple(range(60)),
    "imu-phase": (24, 25, 26, 27, 28, 29, 30, 31, 34, 35, 36, 37, 38, 39, 40, 41),
}


def observation(meta: Mapping[str, Any]) -> str:
    """The observation set of a run's config or ``policy.json`` (``all`` before it was one).

    :param meta: a run's ``config.json`` or a ``policy.json`` content.
    """
    return str(meta.get("observation", "all"))


def make_env(
    env_id: str, env_kwargs: Mapping[str, Any], observation: str = "all", **extra: Any
) -> Any:
    """The residual env with the fixed observation scaling of the policies.

    :param env_id: the env id (``nao_walk_env:NaoWalkResidual-v0``).
    :param env_kwargs: its keyword arguments.
    :param observation: a name of :data:`OBSERVATIONS`: the entries the policy sees.
    :param extra: more env kwargs (over ``env_kwargs``).
    :raises ValueError: an unknown observation name.
    """
    import gymnasium as gym
    from gymnasium.wrappers import TransformObservation

    if observation not in OBSERVATIONS:
        raise ValueError(f"unknown observation {observation!r}; known: {', '.join(OBSERVATIONS)}")
    env = gym.make(env_id, **{**dict(env_kwargs), **extra})
    idx = np.asarray(OBSERVATIONS[observation])
    scale = OBS_SCALE[idx]
    space = gym.spaces.Box(
        (env.observation_space.low[idx] / scale).astype(np.float32),
        (env.observation_space.high[idx] / scale).astype(np.float32),
    )
    if observation == "all":
        return TransformObservation(env, lambda o: (o / OBS_SCALE).astype(np.float32), space)
    return TransformObservation(env, lambda o: (o[idx] / scale).astype(np.float32), space)


# -- exact inference ----------------------------------------------------------------

Layer = Callable[[list[float]], list[float]]


def _linear(weight: Any, bias: Any | None) -> Layer:
    rows = weight.detach().double().tolist()
    b = None if bias is None else bias.detach().double().tolist()
    fsum = math.fsum
    if b is None:
        return lambda x: [fsum(map(mul, row, x)) for row in rows]
    return lambda x: [fsum([*map(mul, row, x), c]) for row, c in zip(rows, b, strict=True)]


def _layers(modules: Sequence[Any]) -> list[Layer]:
    from torch import nn

    out: list[Layer] = []
    for m in modules:
        if isinstance(m, nn.Sequential):
            out += _layers(list(m))
        elif isinstance(m, nn.Linear):
            out.append(_linear(m.weight, m.bias))
        elif isinstance(m, nn.Tanh):
            out.append(lambda x: [math.tanh(v) for v in x])
        elif isinstance(m, nn.ReLU):
            out.append(lambda x: [v if v > 0.0 else 0.0 for v in x])
        elif isinstance(m, (nn.Identity, nn.Flatten)):
            continue
        else:
            raise ValueError(f"exact policy: unsupported layer {type(m).__name__}")
    return out


def exact_act(modules: Sequence[Any], action_space: Any, *, tanh: bool, squash: bool) -> Act:
    """The deterministic action of a torch network, the same on every CPU.

    :param modules: the torch modules from the scaled observation to the (pre-squash)
        action, in order: ``Linear``, ``Tanh``, ``ReLU``, ``Identity``, ``Flatten`` and
        ``Sequential`` of them.
    :param action_space: the policy's Box action space.
    :param tanh: a tanh follows the modules (SAC's squashing).
    :param squash: map ``[-1, 1]`` to the action box (else clip to it).
    :raises ValueError: a module this function does not support.
    """
    layers = _layers(modules)
    low = action_space.low.astype(np.float64).tolist()
    high = action_space.high.astype(np.float64).tolist()
    dtype = action_space.dtype

    def act(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32).reshape(-1).astype(np.float64).tolist()
        for layer in layers:
            x = layer(x)
        if tanh:
            x = [math.tanh(v) for v in x]
        if squash:
            x = [lo + 0.5 * (v + 1.0) * (hi - lo) for v, lo, hi in zip(x, low, high, strict=True)]
        else:
            x = [min(max(v, lo), hi) for v, lo, hi in zip(x, low, high, strict=True)]
        return np.array(x, dtype=dtype)

    return act


# -- episodes -----------------------------------------------------------------------


def episode_info(info: Mapping[str, Any]) -> dict[str, Any]:
    """The last cycle's info with the trial's reward terms under ``NaoWalk-v0``'s names.

    :param info: the info of an episode's last step on the residual env.
    """
    out = dict(info)
    for k in ("reward_forward", "reward_drift", "reward_gyro", "reward_fall"):
        out[k] = float(info[f"trial_{k}"])
    return out


def run_episodes(act: Act, env: Any, seeds: Sequence[int]) -> list[tuple[float, dict[str, Any]]]:
    """Walk one episode per reset seed; return ``(trial reward, trial info)`` of each.

    :param act: the deterministic policy.
    :param env: the env of :func:`make_env`.
    :param seeds: reset seeds.
    """
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        done = False
        info: dict[str, Any] = {}
        while not done:
            obs, _, term, trunc, info = env.step(act(obs))
            done = term or trunc
        out.append((float(info["trial_reward"]), episode_info(info)))
    return out


# -- files --------------------------------------------------------------------------


def policy_folder(path: str | Path) -> Path | None:
    """The run folder of a trained policy (it holds ``policy.json``), if ``path`` names one.

    :param path: a run folder or a file in it (``best.json``).
    """
    p = Path(path)
    d = p if p.is_dir() else p.parent
    return d if (d / POLICY_JSON).is_file() else None


def read_policy(folder: Path) -> tuple[dict[str, Any], bytes]:
    """A saved policy's ``policy.json`` and the bytes of the weights file it names.

    :param folder: the policy's run folder.
    :raises OSError: a file is missing.
    :raises ValueError: ``policy.json`` is not JSON or not an object.
    :raises KeyError: it names no weights file.
    """
    folder = Path(folder)
    meta = json.loads((folder / POLICY_JSON).read_text(encoding="utf-8"))
    if not isinstance(meta, dict):
        raise ValueError(f"{POLICY_JSON} is not a JSON object")
    return meta, (folder / str(meta["weights"])).read_bytes()


def load_policy(folder: Path, registry: DriverRegistry | None = None) -> tuple[dict[str, Any], Act]:
    """Rebuild a saved policy from ``policy.json`` and its weights (a torch state dict).

    The driver registered for the policy's env (:meth:`DriverRegistry.for_policy
    <nao_walk_runs.drivers.DriverRegistry.for_policy>`) rebuilds the network
    around the weights; its action is :func:`exact_act`'s.

    :param folder: the policy's run folder.
    :param registry: the drivers (default :func:`nao_walk_runs.drivers.default_registry`).
    :return: ``(policy.json content, act)`` where ``act`` maps a scaled observation to an action.
    :raises RunError: missing or corrupt files, or no installed driver loads the policy.
    :raises ImportError: the driver needs a package that is missing (SB3).
    """
    import pickle

    from .drivers import default_registry

    folder = Path(folder)
    try:
        meta, _ = read_policy(folder)
        driver = (registry or default_registry()).for_policy(meta)
        env = make_env(meta["env_id"], meta["env_kwargs"], observation(meta), trial_seconds=0.02)
        try:
            act = driver.load_policy(meta, env, folder / str(meta["weights"]))
        finally:
            env.close()
    except (
        OSError,
        KeyError,
        ValueError,
        TypeError,  # bad env kwargs or options in policy.json
        AssertionError,
        RuntimeError,
        pickle.UnpicklingError,  # the weights are not a torch file
    ) as exc:
        if isinstance(exc, RunError):
            raise
        msg = " ".join(str(exc).split())
        raise RunError(f"{folder}: cannot load the policy: {type(exc).__name__}: {msg}") from exc
    return meta, act
