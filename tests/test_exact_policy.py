"""CPU-independent policy inference: the same actions as SB3's predict, to float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("sb3_contrib")

import gymnasium as gym  # noqa: E402
from sb3_contrib import ARS  # noqa: E402
from stable_baselines3 import PPO, SAC  # noqa: E402

from baselines.exact_policy import exact_act  # noqa: E402


class _Box(gym.Env):
    """A stand-in env with the residual env's action box and a 16-entry observation."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (16,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (13,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(16, np.float32), {}

    def step(self, action):
        return np.zeros(16, np.float32), 0.0, True, False, {}


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [
        (ARS, {"policy": "LinearPolicy"}),
        (ARS, {"policy": "MlpPolicy", "policy_kwargs": {"net_arch": [8]}}),
        (PPO, {"policy": "MlpPolicy", "n_steps": 8, "batch_size": 8}),
        (SAC, {"policy": "MlpPolicy", "learning_starts": 0, "buffer_size": 10}),
    ],
)
def test_exact_actions_match_predict(cls, kwargs):
    model = cls(env=_Box(), seed=0, device="cpu", **kwargs)
    # weights away from zero, so the policy's output is not trivially 0
    import torch

    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    act = exact_act(model)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs = rng.uniform(-3, 3, 16).astype(np.float32)
        a = act(obs)
        ref = model.predict(obs, deterministic=True)[0]
        assert a.dtype == ref.dtype and a.shape == ref.shape
        np.testing.assert_allclose(a, ref, rtol=0, atol=2e-5)
        assert np.array_equal(act(obs.copy()), a)  # deterministic
    # clipping / squashing keeps the actions in the box
    big = np.full(16, 5.0, np.float32)
    assert np.all(np.abs(act(big)) <= 1.0)


def test_unsupported_policies_are_refused():
    from stable_baselines3 import TD3

    with pytest.raises(ValueError, match="unsupported"):
        exact_act(TD3("MlpPolicy", _Box(), device="cpu", buffer_size=10))
