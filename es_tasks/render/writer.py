"""MP4 and GIF files from frames, written as the frames come.

MP4 (H.264, yuv420p, playable anywhere) goes through imageio's ffmpeg plugin, whose
imageio-ffmpeg package ships an ffmpeg binary, and streams: a long replay never holds its
frames. GIF goes through PIL, which writes a GIF at the end; its frames are kept as
palette images (one byte a pixel), so GIFs are meant for short, small replays (docs).
Several outputs (``replay.mp4`` and ``replay.gif``) are written from the same frames.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

SUFFIXES = (".mp4", ".gif")


class VideoWriter:
    """Frames → every path of ``paths`` (.mp4 or .gif) at ``fps`` frames per second."""

    def __init__(self, paths: list[Path], fps: float) -> None:
        self.paths = [Path(p) for p in paths]
        for path in self.paths:
            if path.suffix.lower() not in SUFFIXES:
                raise ValueError(f"output {path} must end in .mp4 or .gif")
            if not path.parent.is_dir():
                raise ValueError(f"output {path}: directory {path.parent} does not exist")
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.fps = float(fps)
        self.frames = 0
        self._mp4: list[Any] = []
        self._gif_frames: list[Image.Image] = []

    def add(self, frame: np.ndarray) -> None:
        """Append one [h, w, 3] uint8 frame to every output."""
        if not self._mp4 and self.frames == 0:
            self._open_mp4()
        for writer in self._mp4:
            writer.append_data(frame)
        if any(p.suffix.lower() == ".gif" for p in self.paths):
            self._gif_frames.append(Image.fromarray(frame).quantize(colors=128))
        self.frames += 1

    def _open_mp4(self) -> None:
        import imageio.v2 as imageio  # the ffmpeg plugin only where an MP4 is wanted

        for path in self.paths:
            if path.suffix.lower() == ".mp4":
                self._mp4.append(imageio.get_writer(
                    path, format="FFMPEG", fps=self.fps, codec="libx264", quality=7,
                    pixelformat="yuv420p", macro_block_size=2, ffmpeg_log_level="error"))

    def close(self) -> list[Path]:
        """Finish every file; the paths written."""
        for writer in self._mp4:
            writer.close()
        self._mp4 = []
        if self._gif_frames:
            first, *rest = self._gif_frames
            duration = round(1000 / self.fps)  # ms a frame (GIF counts in 10 ms units)
            for path in self.paths:
                if path.suffix.lower() == ".gif":
                    first.save(path, save_all=True, append_images=rest, duration=duration,
                               loop=0, optimize=True, disposal=1)
            self._gif_frames = []
        return [p for p in self.paths if p.exists()]
