"""A stage sheet: the pipeline's pictures side by side with captions, as in the paper's Figs. 3, 6 and 7."""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..core.errors import ConfigError

SHEET_BACKGROUND = (0.96, 0.96, 0.95)
TEXT_COLOUR = (30, 30, 30)


def label_font(size: int):
    try:
        return ImageFont.load_default(size=size)  # Pillow >= 10.1 with FreeType: a scalable font
    except TypeError:
        return ImageFont.load_default()


def _as_rgb(img: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    a = np.nan_to_num(a.astype(np.float32))
    if a.ndim == 3 and a.shape[-1] == 1:
        a = a[..., 0]
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=-1)
    if a.ndim != 3 or a.shape[-1] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise ConfigError(f"panel {name!r}: a picture is (H, W) grey or (H, W, 3) RGB, got shape {np.shape(img)}")
    return np.clip(a[..., :3], 0.0, 1.0)


def _wrap(text: str, font, width: int) -> list[str]:
    """Greedy word wrap to ``width`` pixels; a word longer than a line is cut."""
    lines: list[str] = []
    for para in str(text).split("\n"):
        line = ""
        for word in para.split(" "):
            trial = word if not line else f"{line} {word}"
            if font.getlength(trial) <= width or not line:
                line = trial
            else:
                lines.append(line)
                line = word
            while font.getlength(line) > width and len(line) > 1:
                cut = max(1, int(len(line) * width / font.getlength(line)))
                lines.append(line[:cut])
                line = line[cut:]
        lines.append(line)
    return lines


def contact_sheet(panels: Sequence[tuple[str, np.ndarray]], columns: int = 4, cell_width: int = 256, *,
                  padding: int = 12, label_size: int = 15,
                  background: tuple[float, float, float] = SHEET_BACKGROUND) -> np.ndarray:
    """Lay ``(caption, picture)`` panels out in a grid, each caption under its picture.

    Pictures (grey or RGB, float in [0, 1] or uint8) are scaled to one common height, the largest at
    which every one fits ``cell_width``, and centred in their cells. Returns an (H, W, 3) float32 RGB
    array in [0, 1] of ``padding + cols * (cell_width + padding)`` columns.
    """
    if len(panels) == 0:
        raise ConfigError("a contact sheet needs at least one panel")
    if columns < 1 or cell_width < 8 or padding < 0 or label_size < 4:
        raise ConfigError(f"columns >= 1, cell_width >= 8, padding >= 0 and label_size >= 4, "
                          f"got {columns}, {cell_width}, {padding}, {label_size}")
    imgs = [_as_rgb(img, str(name)) for name, img in panels]
    cell_h = max(1, min(int(round(cell_width * a.shape[0] / a.shape[1])) for a in imgs))
    scaled = []
    for a in imgs:
        w = max(1, min(cell_width, int(round(a.shape[1] * cell_h / a.shape[0]))))
        interp = cv2.INTER_AREA if w < a.shape[1] else cv2.INTER_LINEAR
        scaled.append(cv2.resize(a, (w, cell_h), interpolation=interp))
    font = label_font(label_size)
    captions = [_wrap(str(name), font, cell_width) for name, _ in panels]
    ascent, descent = font.getmetrics()
    line_h = ascent + descent + 2
    label_h = max(len(c) for c in captions) * line_h + padding // 2
    cols = min(columns, len(panels))
    rows = -(-len(panels) // cols)
    W = padding + cols * (cell_width + padding)
    H = padding + rows * (cell_h + label_h + padding)
    sheet = np.empty((H, W, 3), np.float32)
    sheet[:] = np.asarray(background, np.float32)
    places = []
    for k, a in enumerate(scaled):
        r, c = divmod(k, cols)
        x0 = padding + c * (cell_width + padding)
        y0 = padding + r * (cell_h + label_h + padding)
        xi = x0 + (cell_width - a.shape[1]) // 2
        sheet[y0:y0 + cell_h, xi:xi + a.shape[1]] = a
        places.append((x0, y0 + cell_h + padding // 2))
    canvas = Image.fromarray((sheet * 255.0 + 0.5).astype(np.uint8))
    draw = ImageDraw.Draw(canvas)
    for (x0, y0), lines in zip(places, captions):
        for i, line in enumerate(lines):
            x = x0 + (cell_width - font.getlength(line)) / 2
            draw.text((x, y0 + i * line_h), line, fill=TEXT_COLOUR, font=font)
    return np.asarray(canvas, np.float32) / 255.0
