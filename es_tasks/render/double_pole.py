"""The long double pole drawn with matplotlib: the track and its ends, the cart and its two
poles at their true lengths and angles, and the force the network applies.

The state is the env's (x, ẋ, θ1, θ̇1, θ2, θ̇2); a pole at angle θ leans its tip by
``2 l sin θ`` along the track (a push toward +x makes θ negative: the tips lag behind the
cart), ``l`` being the variant's half-length.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.patches import Rectangle

from es_tasks.cartpole.double_pole import TRACK_EDGE
from es_tasks.cartpole.dynamics import DT, SUBSTEPS
from es_tasks.render.canvas import Canvas

CART_WIDTH, CART_HEIGHT = 0.4, 0.2
HALF_SPAN = TRACK_EDGE + 0.35  # the picture's half-width (m)


class DoublePoleRenderer:
    """Frames of a double-pole :class:`~es_tasks.gym_env.TaskEnv`'s current state."""

    dt = DT * SUBSTEPS

    def __init__(self, env: Any, width: int, height: int) -> None:
        self.stepper = env.stepper
        variant = env.task.variant
        self.lengths = tuple(2.0 * float(h) for h in variant.half_lengths)
        self.failure_angle = float(variant.failure_angle)
        self.canvas = Canvas(width, height)
        ax = self.canvas.ax
        low, high = -0.3, max(self.lengths) + CART_HEIGHT + 0.25  # what must show (m)
        scale = min(width / (2 * HALF_SPAN), height / (high - low))  # pixels per metre
        half_x, half_y = width / scale / 2, height / scale / 2  # equal scales on both axes
        ax.set_xlim(-half_x, half_x)
        ax.set_ylim((low + high) / 2 - half_y, (low + high) / 2 + half_y)
        ax.axhline(0.0, color="0.35", lw=2)
        for edge in (-TRACK_EDGE, TRACK_EDGE):
            ax.plot([edge, edge], [-0.12, 0.12], color="firebrick", lw=3)
        self.cart = Rectangle((0, 0), CART_WIDTH, CART_HEIGHT, color="steelblue")
        ax.add_patch(self.cart)
        self.poles = [ax.plot([], [], color=c, lw=w, solid_capstyle="round")[0]
                      for c, w in (("darkorange", 5), ("seagreen", 5))]
        self.hinge = ax.plot([], [], "o", color="black", ms=4)[0]

    def frame(self) -> np.ndarray:
        """[height, width, 3] uint8 picture of the episode now."""
        x, _, t1, _, t2, _ = (float(v) for v in self.stepper.state[:, 0])
        self.cart.set_xy((x - CART_WIDTH / 2, 0.0))
        hinge_y = CART_HEIGHT
        for line, length, angle in zip(self.poles, self.lengths, (t1, t2), strict=True):
            lit = abs(angle) <= self.failure_angle
            line.set_data([x, x + length * math.sin(angle)],
                          [hinge_y, hinge_y + length * math.cos(angle)])
            line.set_alpha(1.0 if lit else 0.45)
        self.hinge.set_data([x], [hinge_y])
        return self.canvas.pixels()

    @staticmethod
    def describe(info: dict[str, Any]) -> str:
        """The behaviour measure: the steps balanced and the mean |x| (m)."""
        return (f"balanced {int(info.get('balanced_steps', 0))} steps  "
                f"mean |x| {info.get('mean_abs_x', 0.0):.2f} m")

    def close(self) -> None:
        self.canvas.close()
