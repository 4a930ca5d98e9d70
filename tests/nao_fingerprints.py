"""The Nao's trials as fingerprints: rewards and observations to the bit (``tests/test_robots.py``).

``python tests/nao_fingerprints.py OUT.json`` writes them; the committed
``tests/data/nao_trials.json`` was written by nao-walk 0.2.0 before the robot
seam (:mod:`nao_walk_env.robots`), per MuJoCo version (the engine's own bits).
"""

from __future__ import annotations

import hashlib
import json

import gymnasium as gym
import numpy as np

import nao_walk_env  # noqa: F401 (registers the envs)
from nao_walk_env import DEFAULT_ACTION

#: (label, env id, keywords, reset seed)
TRIALS = (
    ("pybullet-default", "NaoWalk-v1", {}, 0),
    ("pybullet-v0-rough-push", "NaoWalk-v0", {"terrain": "rough", "push_count": 1,
                                              "push_impulse": 2.0}, 5),
    ("pybullet-feedbacks", "NaoWalk-v1", {"heading_gain": 0.5, "ankle_gain": 0.3}, 2),
    ("mujoco-default", "NaoWalk-v1", {"engine": "mujoco"}, 1),
    ("mujoco-feedbacks", "NaoWalk-v1", {"engine": "mujoco", "heading_gain": 0.5}, 3),
    ("ode-default", "NaoWalk-v1", {"engine": "ode"}, 4),
)


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def trial(env_id: str, kwargs: dict, seed: int) -> dict:
    env = gym.make(env_id, **kwargs)
    obs0, _ = env.reset(seed=seed)
    obs, reward, _, _, info = env.step(DEFAULT_ACTION)
    env.close()
    return {
        "reward": float(reward).hex(),
        "forward": float(info["forward_distance_m"]).hex(),
        "obs0": digest(obs0),
        "obs": digest(obs),
    }


def residual(seed: int = 0, steps: int = 60) -> dict:
    env = gym.make("NaoWalkResidual-v1")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    total = 0.0
    for _ in range(steps):
        a = rng.uniform(-0.3, 0.3, size=env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, _ = env.step(a)
        total += r
        if term or trunc:
            break
    env.close()
    return {"reward_sum": float(total).hex(), "obs": digest(obs)}


def fingerprints() -> dict:
    out = {label: trial(env_id, kw, seed) for label, env_id, kw, seed in TRIALS}
    out["pybullet-residual"] = residual()
    return out


if __name__ == "__main__":
    import mujoco

    print(json.dumps({"mujoco": mujoco.__version__, "trials": fingerprints()}, indent=1))
