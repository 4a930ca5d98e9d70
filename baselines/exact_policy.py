"""The deterministic actor of an SB3 policy, for CPU-independent inference.

:func:`nao_walk_runs.policies.exact_act` computes a network's action in exactly
rounded float64, the same on every CPU (why: see :mod:`nao_walk_runs.policies`).
This module knows which layers of SB3's policies form the deterministic action:
those of SB3's SAC and PPO ``MlpPolicy`` and of sb3-contrib's ARS
(``LinearPolicy`` and ``MlpPolicy``), with ``Linear``, ``Tanh`` and ``ReLU``
layers. Anything else raises ``ValueError``. Training's exploration episodes
still run through torch.
"""

from __future__ import annotations

from typing import Any

from nao_walk_runs.policies import Act
from nao_walk_runs.policies import exact_act as exact_network_act


def _network(policy: Any) -> tuple[list[Any], bool]:
    """The modules from the observation to the (pre-squash) action, and whether tanh squashes."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    try:
        from sb3_contrib.ars.policies import ARSPolicy
    except ImportError:  # sb3-contrib absent: no ARS policies to meet
        ARSPolicy = ()  # noqa: N806
    if isinstance(policy, ARSPolicy):
        return [policy.action_net], False
    if isinstance(policy, ActorCriticPolicy) and not policy.use_sde:
        return [policy.mlp_extractor.policy_net, policy.action_net], False
    if isinstance(policy, SACPolicy) and not policy.actor.use_sde:
        actor = policy.actor
        return [actor.latent_pi, actor.mu], True
    raise ValueError(f"exact policy: unsupported policy {type(policy).__name__}")


def exact_act(model: Any) -> Act:
    """The deterministic policy of an SB3 model, CPU-independent (scaled observation -> action).

    The same post-processing as ``model.predict(obs, deterministic=True)``:
    actions of a squashing policy (SAC's tanh) are mapped from ``[-1, 1]`` to
    the action box, others clipped to it.

    :param model: an SB3 / sb3-contrib model (SAC, PPO, ARS).
    :raises ValueError: a policy or layer this module does not support.
    """
    policy = model.policy
    modules, tanh = _network(policy)
    squash = bool(policy.squash_output) or tanh
    return exact_network_act(modules, policy.action_space, tanh=tanh, squash=squash)
