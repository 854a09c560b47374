"""A coin's other side: lines of text set straight in the field, under an emblem if there is one.

The inscription is a block of centred lines (``ONE DOLLAR`` / ``2026``) in the disc the portrait
would fill, each line as large as :data:`INSCRIPTION_SHARE` of the diameter allows and smaller where the
disc's chord is too short for it. An emblem (a logo picture) becomes the height field in that disc's
upper part, a flat-topped mass with drafted flanks, and is placed as a portrait is.
"""

from __future__ import annotations

import math

import numpy as np

from .lettering import line_width_mm, on_line, set_line
from .profile import LETTER_DRAFT_DEG, SHAPE_DRAFT_DEG, drafted, signed_distance

INSCRIPTION_SHARE = 0.09  # the capitals' height / the diameter (a 38.6 mm coin: 3.5 mm)
LINE_SPACING = 1.7  # baseline to baseline, in capital heights
CHORD_SHARE = 0.85  # a line fills at most this share of the disc's chord at its height
EMBLEM_TOP, EMBLEM_SIDE = 0.12, 0.18  # the emblem's box in its square: margins at the top and the sides
EMBLEM_BOTTOM = 0.55  # the box's bottom, as a share of the square's height (the text below it)
ABOVE_EMBLEM = -0.5  # the inscription's centre, in disc radii from the centre, when an emblem is above it


def inscription_distance(xy: np.ndarray, lines: tuple[str, ...], disc_r: float, centre_at: float, cap_mm: float,
                         grid_mm: float, font: str | None = None, letter_px: float = 2.0) -> np.ndarray:
    """Signed distance (mm) of the points to an inscription block centred ``centre_at`` disc radii above
    the centre (negative: below), each line shrunk to fit its chord."""
    out = np.full(len(xy), -np.inf)
    lines = tuple(t.strip() for t in lines if t.strip())
    if not lines:
        return out
    step = LINE_SPACING * cap_mm
    first = centre_at * disc_r + (len(lines) - 1) * step / 2 - cap_mm / 2  # the first line's baseline
    for k, text in enumerate(lines):
        base = first - k * step
        far = max(abs(base), abs(base + cap_mm))
        chord = 2 * math.sqrt(max(disc_r ** 2 - far ** 2, 0.0)) * CHORD_SHARE
        line = set_line(text, cap_mm, letter_px / grid_mm, font)
        width = line_width_mm(line)
        if width > chord > 0:  # set again, smaller, centred on the same middle height
            cap = cap_mm * chord / width
            base += (cap_mm - cap) / 2
            line = set_line(text, cap, letter_px / grid_mm, font)
        out = np.maximum(out, on_line(line, xy, base))
    return out


def inscription_heights(xy: np.ndarray, lines: tuple[str, ...], disc_r: float, centre_at: float,
                        diameter_mm: float, height_mm: float, grid_mm: float, font: str | None = None) -> np.ndarray:
    """The raised inscription's heights (mm), its letters drafted as a legend's are."""
    d = inscription_distance(xy, lines, disc_r, centre_at, INSCRIPTION_SHARE * diameter_mm, grid_mm, font)
    return drafted(d, height_mm, LETTER_DRAFT_DEG)


def emblem_field(picture: np.ndarray, side: int, mm_per_px: float, height_mm: float, with_text: bool) -> np.ndarray:
    """A ``side`` x ``side`` height field (mm) of the emblem: the picture's dark parts (grey, a transparent
    one laid on white) as a raised mass, its flanks drafted, fitted into the box above the text (or the
    middle, without text); ``mm_per_px`` is the scale the square will be placed at."""
    import cv2

    shape = picture < 0.5
    top, bottom = EMBLEM_TOP * side, (EMBLEM_BOTTOM if with_text else 1 - EMBLEM_TOP) * side
    left, right = EMBLEM_SIDE * side, (1 - EMBLEM_SIDE) * side
    h, w = shape.shape
    f = min((bottom - top) / h, (right - left) / w)
    size = (max(1, round(w * f)), max(1, round(h * f)))
    small = cv2.resize(shape.astype(np.float32), size, interpolation=cv2.INTER_AREA) >= 0.5
    canvas = np.zeros((side, side), np.uint8)
    r0 = int(round((top + bottom - size[1]) / 2))
    c0 = int(round((side - size[0]) / 2))
    canvas[r0:r0 + size[1], c0:c0 + size[0]] = small
    return drafted(signed_distance(canvas > 0) * np.float32(mm_per_px), height_mm, SHAPE_DRAFT_DEG).astype(np.float32)
