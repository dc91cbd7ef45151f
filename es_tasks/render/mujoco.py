"""MuJoCo episodes drawn by MuJoCo's own OpenGL renderer, headless (EGL, or OSMesa).

The picture is the episode's row 0 (the step-by-step env runs one row) copied into an
``MjData`` of a private copy of the model: the simulation's own data is never touched, so
rendering cannot change the episode, and the copy may get an offscreen buffer as large as the
frame without altering the task's model. The camera is the asset's ``track`` camera (every
gymnasium locomotion asset has one: a side view that follows the robot's centre of mass), or
a free camera tracking the root body where an asset lacks it.

The OpenGL backend is MuJoCo's EGL context unless ``MUJOCO_GL=osmesa`` asks for OSMesa
(software, needs ``libOSMesa``). The context is made here rather than through
``mujoco.Renderer``, which picks its backend once, when ``mujoco`` is first imported: the
task may well have imported it before anyone set ``MUJOCO_GL``.
"""

from __future__ import annotations

import copy
import os
from typing import Any

import mujoco
import numpy as np

from es_tasks.render.base import RenderError

HEADLESS_BACKENDS = ("egl", "osmesa")


def gl_context(width: int, height: int) -> Any:
    """A current headless OpenGL context of ``MUJOCO_GL``'s backend (default EGL)."""
    backend = os.environ.get("MUJOCO_GL", "").lower().strip() or "egl"
    if backend not in HEADLESS_BACKENDS:
        backend = "egl"  # glfw/glx need a display, which a replay must not
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.egl import GLContext
        context = GLContext(width, height)
        context.make_current()
    except Exception as exc:  # ImportError, OSError, EGL/OSMesa errors alike
        other = "osmesa" if backend == "egl" else "egl"
        raise RenderError(f"MuJoCo's {backend.upper()} renderer is not available ({exc}); "
                          f"try MUJOCO_GL={other}") from exc
    return context


class MujocoRenderer:
    """Frames of a MuJoCo :class:`~es_tasks.gym_env.TaskEnv`'s current state."""

    def __init__(self, env: Any, width: int, height: int) -> None:
        episodes = env.stepper.episodes
        self.sim = episodes.sim
        self.dt = float(episodes.dt)
        self.width, self.height = int(width), int(height)
        self.model = copy.deepcopy(episodes.model)
        visual = self.model.vis.global_
        visual.offwidth = max(visual.offwidth, self.width)
        visual.offheight = max(visual.offheight, self.height)
        self.data = mujoco.MjData(self.model)
        self.context = gl_context(self.width, self.height)
        self.scene = mujoco.MjvScene(self.model, maxgeom=10_000)
        self.mjr = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.mjr)
        self.option, self.perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        self.camera = self._camera()
        self.viewport = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def _camera(self) -> mujoco.MjvCamera:
        camera = mujoco.MjvCamera()
        track = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
        if track >= 0:
            camera.type, camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, track
        else:
            camera.type, camera.trackbodyid = mujoco.mjtCamera.mjCAMERA_TRACKING, 1
            camera.distance, camera.elevation = 1.5 * float(self.model.stat.extent), -20.0
        return camera

    def frame(self) -> np.ndarray:
        """[height, width, 3] uint8 picture of the episode now."""
        self.data.qpos[:] = self.sim.qpos[0]
        self.data.qvel[:] = self.sim.qvel[0]
        mujoco.mj_forward(self.model, self.data)
        self.context.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self.option, self.perturb, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        mujoco.mjr_render(self.viewport, self.scene, self.mjr)
        mujoco.mjr_readPixels(self._pixels, None, self.viewport, self.mjr)
        return np.flipud(self._pixels).copy()  # OpenGL's rows run bottom-up

    @staticmethod
    def describe(info: dict[str, Any]) -> str:
        """The behaviour measure: the displacement of the rewarded position."""
        shift = [f"{axis} {info[key]:+.2f} m" for axis, key in
                 (("dx", "x_displacement"), ("dy", "y_displacement")) if key in info]
        return "  ".join(shift)

    def close(self) -> None:
        """Free the OpenGL resources (the context last)."""
        if self.context is not None:
            self.mjr.free()
            self.context.free()
            self.context = None
