"""What every family's renderer is: a picture of a step-by-step env's episode as it stands.

A renderer reads the simulator state behind a :class:`~es_tasks.gym_env.TaskEnv`
(``env.stepper``) and never steps or alters it, so an episode played with pictures is the
same episode, bit for bit, as one played without.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class RenderError(RuntimeError):
    """A picture cannot be made here (no headless OpenGL, a bad size, ...)."""


class Renderer(Protocol):
    """Frames of one env's current state."""

    #: simulated seconds per control step (a real-time video shows one frame every
    #: ``1 / (fps · dt)`` steps)
    dt: float

    def frame(self) -> np.ndarray:
        """[height, width, 3] uint8 picture of the episode now."""

    def describe(self, info: dict[str, Any]) -> str:
        """The task's behaviour measure in ``info`` (a step's info) as a short text."""

    def close(self) -> None:
        """Release what the renderer holds."""


def check_size(width: int, height: int) -> None:
    """Frames are at least 16 pixels and at most 4096 a side, with even sides (the
    H.264 encoder of an MP4 wants even sides)."""
    for name, value in (("width", width), ("height", height)):
        if not 16 <= value <= 4096 or value % 2:
            raise RenderError(f"frame {name} must be an even number of pixels in "
                              f"[16, 4096], got {value}")
