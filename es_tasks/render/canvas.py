"""A matplotlib figure of an exact pixel size drawn off screen (Agg), for the drawn
families: one figure per replay, its artists moved frame after frame (creating a figure per
frame would cost most of the time)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 100


class Canvas:
    """A ``width`` × ``height`` pixel figure with one axes filling it, no frame or ticks."""

    def __init__(self, width: int, height: int, background: str = "white") -> None:
        self.figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI,
                             facecolor=background)
        self.agg = FigureCanvasAgg(self.figure)
        self.ax = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        self.ax.set_axis_off()
        self.size = (height, width)

    def pixels(self) -> np.ndarray:
        """[height, width, 3] uint8: the figure as it stands."""
        self.agg.draw()
        rgba = np.asarray(self.agg.buffer_rgba())
        if rgba.shape[:2] != self.size:  # rounding of inches × dpi; never seen, but cheap
            raise RuntimeError(f"matplotlib drew {rgba.shape[:2]} pixels, not {self.size}")
        return rgba[:, :, :3].copy()

    def close(self) -> None:
        self.figure.clear()
