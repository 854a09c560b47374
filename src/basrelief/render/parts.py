"""A picture of the portrait's parts (:mod:`basrelief.face.parts`): each part in its own colour over the grey photo,
the background left grey and dimmed, and a legend of the parts found with their shares of the subject."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

# Each part's colour (sRGB in [0, 1]), by name: skin tones for skin, hair's brown, and unlike colours for the rest.
PART_COLOURS = {
    "background": (0.5, 0.5, 0.5),
    "face": (0.98, 0.78, 0.62),
    "hair": (0.55, 0.32, 0.10),
    "headwear": (0.18, 0.32, 0.92),
    "glasses": (0.92, 0.10, 0.92),
    "beard": (0.82, 0.12, 0.10),
    "neck": (0.98, 0.86, 0.22),
    "clothes": (0.22, 0.66, 0.34),
}
TINT = 0.55  # how much of a part's pixel is its colour (the rest is the photo's grey)


def parts_picture(grey: np.ndarray, labels: np.ndarray, names: tuple[str, ...], legend: bool = True) -> np.ndarray:
    """(H, W, 3) float32 RGB: the ``labels`` (H, W) (indices into ``names``; 0 the background) in their
    :data:`PART_COLOURS` over the ``grey`` photo (H, W) in [0, 1], the background dimmed, with a legend in the
    top left corner (each part found, its colour and its share of the subject) when ``legend``."""
    g = np.clip(np.asarray(grey, np.float32), 0.0, 1.0)
    lab = np.asarray(labels)
    palette = np.array([PART_COLOURS.get(n, (1.0, 1.0, 1.0)) for n in names], np.float32)
    out = (1.0 - TINT) * g[..., None] + TINT * palette[np.clip(lab, 0, len(names) - 1)]
    background = lab == 0
    out[background] = 0.5 * g[background, None]
    out = out.astype(np.float32)
    return _with_legend(out, lab, names, palette) if legend else out


def _with_legend(picture: np.ndarray, labels: np.ndarray, names: tuple[str, ...], palette: np.ndarray) -> np.ndarray:
    """The legend drawn on ``picture``: a swatch and ``name share%`` per part found (not the background), its text
    a 26th of the picture's width high, so it reads at the sheet's cell size."""
    from .sheet import label_font

    h, w = labels.shape
    counts = np.bincount(np.clip(labels, 0, len(names) - 1).ravel(), minlength=len(names))
    subject = max(int(counts[1:].sum()), 1)
    rows = [(k, f"{names[k]} {100.0 * counts[k] / subject:.0f}%") for k in range(1, len(names)) if counts[k]]
    if not rows:
        return picture
    size = max(8, w // 26)
    font = label_font(size)
    canvas = Image.fromarray((np.clip(picture, 0, 1) * 255.0 + 0.5).astype(np.uint8))
    draw = ImageDraw.Draw(canvas)
    pad, line = size // 2, int(size * 1.35)
    width = int(max(font.getlength(text) for _, text in rows)) + size + 3 * pad
    draw.rectangle([0, 0, width, pad * 2 + line * len(rows)], fill=(245, 245, 240))
    for i, (k, text) in enumerate(rows):
        y = pad + i * line
        colour = tuple(int(c * 255 + 0.5) for c in palette[k])
        draw.rectangle([pad, y + 2, pad + size - 2, y + size], fill=colour, outline=(30, 30, 30))
        draw.text((2 * pad + size, y), text, fill=(30, 30, 30), font=font)
    return np.asarray(canvas, np.float32) / 255.0
