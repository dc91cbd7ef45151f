"""PyBullet episodes drawn by PyBullet's TinyRenderer (software, no display, no OpenGL).

The camera is a side view that follows the torso along the floor at a fixed height (the
torso's starting height), so a walker's progress shows as the floor's tiles passing by and a
fall as the body dropping out of the centre. ``getCameraImage`` reads the physics client's
state and changes none of it: the episode is the same with pictures as without.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet

from es_tasks.pybullet.world import DT

#: camera distance (m) by robot; the larger robots need more room
CAMERA_DISTANCE = {"Hopper": 2.6, "Walker2d": 2.8, "HalfCheetah": 2.6, "Ant": 3.0,
                   "Humanoid": 3.2}
FIELD_OF_VIEW = 55.0  # degrees, vertical
PITCH = -12.0  # degrees: slightly from above, so the floor shows


class PybulletRenderer:
    """Frames of a PyBullet :class:`~es_tasks.gym_env.TaskEnv`'s current state."""

    dt = DT

    def __init__(self, env: Any, width: int, height: int) -> None:
        self.world = env.stepper.task.world
        self.width, self.height = int(width), int(height)
        self.distance = CAMERA_DISTANCE.get(env.task_name.split("/", 1)[1], 3.0)
        self.projection = pybullet.computeProjectionMatrixFOV(
            fov=FIELD_OF_VIEW, aspect=self.width / self.height, nearVal=0.05, farVal=60.0)

    def _torso(self) -> tuple[float, float, float]:
        world, cid = self.world, self.world.client
        if world.torso_link >= 0:
            return pybullet.getLinkState(world.robot, world.torso_link, physicsClientId=cid)[0]
        return pybullet.getBasePositionAndOrientation(world.robot, physicsClientId=cid)[0]

    def frame(self) -> np.ndarray:
        """[height, width, 3] uint8 picture of the episode now."""
        x, y, _ = self._torso()
        height = float(self.world.initial_z or 0.8)
        view = pybullet.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[x, y, 0.75 * height], distance=self.distance, yaw=0.0,
            pitch=PITCH, roll=0.0, upAxisIndex=2)
        _, _, rgba, _, _ = pybullet.getCameraImage(
            self.width, self.height, view, self.projection, renderer=pybullet.ER_TINY_RENDERER,
            physicsClientId=self.world.client)
        return np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]

    @staticmethod
    def describe(info: dict[str, Any]) -> str:
        """The behaviour measure: the torso's progress toward the target."""
        return f"distance {info.get('distance_m', 0.0):+.2f} m"

    def close(self) -> None:
        """Nothing to release: the physics client belongs to the env."""
