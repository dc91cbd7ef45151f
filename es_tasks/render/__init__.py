"""Headless pictures of an episode of any es_tasks task, one module per simulator family.

``make_renderer(env, width, height)`` returns the renderer of a step-by-step env
(:func:`es_tasks.gym_env.make_env`): MuJoCo through its own OpenGL renderer on EGL or OSMesa
(:mod:`.mujoco`), PyBullet through its TinyRenderer (:mod:`.pybullet`), matplotlib drawings of
the double pole (:mod:`.double_pole`) and of the swarm arena (:mod:`.swarm`). None needs a
display. :mod:`.overlay` writes text on frames, :mod:`.writer` makes MP4 and GIF files and
:mod:`.episode` plays episodes with a policy into them. docs/replay.md says what each shows.
"""

from __future__ import annotations

import importlib
from typing import Any

from es_tasks.render.base import Renderer, RenderError, check_size

#: family -> "module:class" (imported on use: a swarm replay never loads MuJoCo)
RENDERERS = {
    "mujoco": "es_tasks.render.mujoco:MujocoRenderer",
    "pybullet": "es_tasks.render.pybullet:PybulletRenderer",
    "cartpole": "es_tasks.render.double_pole:DoublePoleRenderer",
    "swarm": "es_tasks.render.swarm:SwarmRenderer",
}

__all__ = ["RENDERERS", "RenderError", "Renderer", "make_renderer"]


def make_renderer(env: Any, width: int, height: int) -> Renderer:
    """The renderer of ``env``'s family, making ``width`` × ``height`` frames."""
    check_size(width, height)
    family = env.task.family
    if family not in RENDERERS:
        raise RenderError(f"no renderer for the {family!r} family of {env.task_name}")
    module, name = RENDERERS[family].split(":")
    return getattr(importlib.import_module(module), name)(env, width, height)
