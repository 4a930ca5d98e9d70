"""Headless frames of the robot (PyBullet's TinyRenderer): a three-quarter view that follows it."""

from __future__ import annotations

import numpy as np
import pybullet as p

from nao_walk_env.robot import NaoSim


def frame(sim: NaoSim, width: int, height: int) -> np.ndarray:
    """One RGB frame ``(height, width, 3)`` uint8 of the robot, seen from its right front.

    About 57 ms at 320 x 240 on this project's 2-core VM; changes no physics state.
    """
    pos, _, _, _ = sim.base()
    view = p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=[pos[0], pos[1], 0.25],
        distance=1.0,
        yaw=30.0,  # three-quarter view from the robot's right side
        pitch=-12.0,
        roll=0.0,
        upAxisIndex=2,
        physicsClientId=sim.cid,
    )
    proj = p.computeProjectionMatrixFOV(
        fov=50.0,
        aspect=width / height,
        nearVal=0.05,
        farVal=20.0,
        physicsClientId=sim.cid,
    )
    _, _, rgba, _, _ = p.getCameraImage(
        width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=sim.cid
    )
    img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
    return img[:, :, :3].copy()
