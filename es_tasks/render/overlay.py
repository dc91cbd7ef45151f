"""Text written on a frame (PIL): a few lines, top left, white on a dark translucent band
so that they read on any picture. The font is PIL's bundled one, scaled to the frame, so
that nothing depends on the fonts a machine has."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

MIN_FONT_PX = 8


@lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=size)


def font_size(height: int) -> int:
    """Text height in pixels for a frame ``height`` pixels high (about 1/18 of it)."""
    return max(MIN_FONT_PX, round(height / 18))


def _spacing(size: int) -> tuple[int, int]:
    """(padding, line pitch) in pixels of text ``size`` pixels high."""
    return max(1, size // 4), size + max(1, size // 5)


def band_height(height: int, lines: int) -> int:
    """Pixels from the top that ``lines`` lines of text cover on a frame ``height`` high (a
    drawing can keep clear of them)."""
    pad, step = _spacing(font_size(height))
    return 2 * pad + step * lines


def write_lines(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """``frame`` [h, w, 3] uint8 with ``lines`` written on it (a new array)."""
    image = Image.fromarray(frame).convert("RGBA")
    size = font_size(frame.shape[0])
    font = _font(size)
    band = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(band)
    pad, step = _spacing(size)
    widths = [draw.textlength(line, font=font) for line in lines]
    if lines:
        draw.rectangle((0, 0, pad * 2 + max(widths), band_height(frame.shape[0], len(lines))),
                       fill=(0, 0, 0, 120))
    for i, line in enumerate(lines):
        draw.text((pad, pad + i * step), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, band).convert("RGB"))
