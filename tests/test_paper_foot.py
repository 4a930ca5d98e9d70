"""``foot="2008"``: the paper's era's 3 cm foot beside today's 2 cm one, on every engine.

The model files come from one generator (``urdf/generate_nao_urdf.py``); the
binding of each engine loads the era's file. The sole stays 0.05 m below the
ankle, so the controller's inverse kinematics is the same for both.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import gymnasium as gym
import pytest

import nao_walk_env
from nao_walk_env.robots import NAO
from nao_walk_env.sim.base import MODEL_STEMS, model_path


def _foot_box(stem: str) -> tuple[list[float], float]:
    """The left foot's collision box size (URDF frame) and the ankle-roll joint's z origin."""
    root = ET.parse(model_path(f"{stem}.urdf")).getroot()
    link = next(el for el in root.findall("link") if el.get("name") == "l_foot")
    size = [float(v) for v in link.find("collision/geometry/box").get("size").split()]
    joint = next(el for el in root.findall("joint") if el.get("name") == "llj6")
    return size, float(joint.find("origin").get("xyz").split()[2])


def test_the_two_eras_feet():
    assert _foot_box(MODEL_STEMS["2012"]) == ([0.16, 0.08, 0.02], -0.005)
    # 3 cm high, its centre 5 mm higher: the roll axis on the pitch axis, the sole where it was
    assert _foot_box(MODEL_STEMS["2008"]) == ([0.16, 0.08, 0.03], 0.0)


@pytest.mark.parametrize("engine", NAO.engines)
def test_the_env_loads_the_eras_model(engine):
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    if engine == "ode":
        pytest.importorskip("nao_walk_env._ode")
    assert nao_walk_env
    heights = {}
    for foot in ("2012", "2008"):
        env = gym.make("NaoWalk-v1", engine=engine, foot=foot, trial_seconds=0.5)
        assert env.unwrapped.sim.model == MODEL_STEMS[foot]
        env.reset(seed=0)
        heights[foot] = env.unwrapped.sim.base()[0][2]
        fl, fr, other = env.unwrapped.sim.contacts()
        assert not other and fl > 5 and fr > 5  # stands on both soles
        env.close()
    # the same sole under the ankle: the settled torso stands equally high (to 1 mm)
    assert abs(heights["2012"] - heights["2008"]) < 1e-3


def test_an_unknown_foot_is_one_clear_error():
    with pytest.raises(ValueError, match="foot"):
        gym.make("NaoWalk-v1", foot="2010")
