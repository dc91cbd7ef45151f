"""The swarm foraging arena drawn with matplotlib, seen from above: the walls, the grey nest,
the food still lying in its cells, and each robot as a disc with a tick toward its heading,
its front half blue while its blue LED is on and its rear half red while its red LED is on
(what the other robots' cameras see). A robot out of energy is drawn hollow; the number
beside a robot is the food it carries.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.patches import Circle, Rectangle, Wedge

from es_tasks.render.canvas import Canvas
from es_tasks.render.overlay import band_height

MARGIN = 0.12  # metres of floor shown around the walls
TEXT_LINES = 3  # the lines es_tasks.render.episode writes on a frame


class SwarmRenderer:
    """Frames of a swarm :class:`~es_tasks.gym_env.TaskEnv`'s current state."""

    def __init__(self, env: Any, width: int, height: int) -> None:
        self.stepper = env.stepper
        params = env.task.params
        self.dt = float(params.dt)
        self.radius, self.side = float(params.radius), float(params.side)
        self.canvas = Canvas(width, height, background="0.97")
        ax = self.canvas.ax
        # equal scales; the arena below the band of text (es_tasks.render.overlay), centred
        clear = band_height(height, TEXT_LINES)
        scale = min(width, height - clear) / (self.side + 2 * MARGIN)  # pixels per metre
        middle, top = self.side / 2, self.side + MARGIN + clear / scale
        ax.set_xlim(middle - width / scale / 2, middle + width / scale / 2)
        ax.set_ylim(top - height / scale, top)
        ax.add_patch(Rectangle((0, 0), self.side, self.side, fill=False, lw=2, ec="0.2"))
        self.nest = Circle((0, 0), float(params.nest_radius), color="0.72", zorder=0)
        ax.add_patch(self.nest)
        cell = float(params.cell)
        centres = (np.arange(params.grid) + 0.5) * cell
        self.cells = np.stack(np.meshgrid(centres, centres, indexing="ij"), axis=-1)
        marker = max(1.0, 0.25 * cell * scale)  # points² ≈ pixels² at 100 dpi × 0.72
        self.food = ax.scatter([], [], s=marker, c="olivedrab", marker="s", lw=0, zorder=1)
        self.bodies: list[Any] = []
        self.labels = [ax.text(0, 0, "", fontsize=max(5.0, 0.018 * height), color="0.15",
                               zorder=5) for _ in range(params.robots)]
        self.ax = ax

    def frame(self) -> np.ndarray:
        """[height, width, 3] uint8 picture of the episode now."""
        s = self.stepper
        self.nest.center = (float(s.nest[0]), float(s.nest[1]))
        self.food.set_offsets(self.cells[s.food])  # food[cx, cy]: x cell first
        for patch in self.bodies:
            patch.remove()
        self.bodies = []
        r = self.radius
        for i, ((x, y), heading) in enumerate(zip(s.pos, s.heading, strict=True)):
            degrees = math.degrees(float(heading))
            exhausted = s.ticks[i] <= 0
            front = "royalblue" if s.blue[i] else "0.35"
            rear = "crimson" if s.red[i] else "0.35"
            halves = [Wedge((x, y), r, degrees - 90, degrees + 90, fc=front, ec="black",
                            lw=0.5, zorder=3, fill=not exhausted),
                      Wedge((x, y), r, degrees + 90, degrees + 270, fc=rear, ec="black",
                            lw=0.5, zorder=3, fill=not exhausted)]
            tip = (x + 1.6 * r * math.cos(heading), y + 1.6 * r * math.sin(heading))
            halves += self.ax.plot([x, tip[0]], [y, tip[1]], color="black", lw=1, zorder=4)
            for patch in halves[:2]:
                self.ax.add_patch(patch)
            self.bodies += halves
            carried = int(s.carried[i])
            self.labels[i].set_position((x + 1.2 * r, y + 1.2 * r))
            self.labels[i].set_text(str(carried) if carried else "")
        return self.canvas.pixels()

    @staticmethod
    def describe(info: dict[str, Any]) -> str:
        """The behaviour measures: food delivered and collected, time in the nest."""
        return (f"delivered {int(info.get('food_delivered', 0))}  "
                f"collected {int(info.get('food_collected', 0))}  "
                f"in nest {100 * info.get('nest_fraction', 0.0):.0f}%")

    def close(self) -> None:
        self.canvas.close()
