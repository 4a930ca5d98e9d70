"""Deterministic policies that give the same actions on every CPU.

An episode of a residual policy is a chaotic system: one action differing in
its last bit changes the walk after a few seconds. Torch's float32 matrix
products (MKL on CPU) take CPU-specific code paths: the same weights and
observation give other low bits on an AMD and on an Intel CPU (measured: a
shipped ARS policy walked its recorded held-out floors to other rewards on
another machine). So the held-out evaluation of a trained policy (training's
held-out log, ``nao-walk evaluate`` and ``replay``) does not use torch's
forward pass but this module: the same network, in float64, every dot product
an exactly rounded sum (:func:`math.fsum`; a float32 weight times a float32
input is exact in float64), so the action depends on the weights and the
observation only. Training's exploration episodes still run through torch.

Supported: the deterministic actions of SB3's SAC and PPO ``MlpPolicy`` and
of sb3-contrib's ARS (``LinearPolicy`` and ``MlpPolicy``), with ``Linear``,
``Tanh`` and ``ReLU`` layers. Anything else raises ``ValueError``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from operator import mul
from typing import Any

import numpy as np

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


def _network(policy: Any) -> tuple[list[Layer], bool]:
    """The layers from the observation to the (pre-squash) action, and whether tanh squashes."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    try:
        from sb3_contrib.ars.policies import ARSPolicy
    except ImportError:  # sb3-contrib absent: no ARS policies to meet
        ARSPolicy = ()  # noqa: N806
    if isinstance(policy, ARSPolicy):
        return _layers([policy.action_net]), False
    if isinstance(policy, ActorCriticPolicy) and not policy.use_sde:
        return _layers([policy.mlp_extractor.policy_net, policy.action_net]), False
    if isinstance(policy, SACPolicy) and not policy.actor.use_sde:
        actor = policy.actor
        return _layers([actor.latent_pi, actor.mu]), True
    raise ValueError(f"exact policy: unsupported policy {type(policy).__name__}")


def exact_act(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of an SB3 model, CPU-independent (scaled observation -> action).

    The same post-processing as ``model.predict(obs, deterministic=True)``:
    actions of a squashing policy (SAC's tanh) are mapped from ``[-1, 1]`` to
    the action box, others clipped to it.

    :param model: an SB3 / sb3-contrib model (SAC, PPO, ARS).
    :raises ValueError: a policy or layer this module does not support.
    """
    policy = model.policy
    layers, tanh = _network(policy)
    space = policy.action_space
    low, high = space.low.astype(np.float64).tolist(), space.high.astype(np.float64).tolist()
    squash = bool(policy.squash_output) or tanh
    dtype = space.dtype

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
