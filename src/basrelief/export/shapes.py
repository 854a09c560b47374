"""Outlines and height preparation for the three solids: rectangle, ellipse (medal, cameo) and coin.

Everything here is in the export frame of :mod:`basrelief.export.mesh`: millimetres, x right, y up,
z up out of the relief (the camera frame's z), the outline centred on the origin. Heights handed in
are in the height field's own units; the relief's physical depth is set later, once, by normalising.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from ..core.geometry import as_height_field
from ..core.numerics import smoothstep

RIM_FLANK_STEPS = 6  # rings across the rim's inner flank: enough for the smoothstep to read as a curve


def check_height_field(heights: np.ndarray, mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """Heights as float64 (H, W) of at least 2x2 and finite; the mask, if any, bool, same shape, not empty.
    Without a mask, a field whose background is 0 (what ``make`` writes) has its standing part as mask."""
    h, mask = as_height_field(heights, mask, dtype=np.float64, need_foreground=True)
    return h, standing(h) if mask is None else mask


def standing(heights: np.ndarray) -> np.ndarray | None:
    """Where a height field stands above a background of exactly 0, or None when it has no such background
    (a depth map, a close-up's plaque): the one foreground of a height file, so ``make`` and ``mesh`` size
    the same solid from the same heights."""
    above = heights > 0
    return above if above.any() and not above.all() and float(heights.min()) == 0.0 else None


def foreground_relief(heights: np.ndarray, mask: np.ndarray | None, blend_px: float, *,
                      border_is_edge: bool = False) -> np.ndarray:
    """Heights above the field (>= 0): the field is the foreground's lowest height and fills the background.

    Inside the mask the heights are multiplied by a smoothstep of the distance to the silhouette over
    ``blend_px`` pixels, so the face rises out of a flat field instead of standing on a cliff (a struck
    coin's die cannot hold an undercut, and a cliff is where a strike fails to fill).
    ``border_is_edge``: the height field's own border counts as silhouette too (a coin, where the
    picture lies inside the field, and a neck running out of the frame would end in a cliff).
    """
    if mask is None:
        return heights - heights.min()
    rel = np.clip(heights - heights[mask].min(), 0.0, None)
    if blend_px > 0:
        m = np.pad(mask, 1) if border_is_edge else mask
        dist = cv2.distanceTransform(m.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        if border_is_edge:
            dist = dist[1:-1, 1:-1]
        rel = rel * smoothstep((dist - 0.5) / blend_px)
    return np.where(mask, rel, 0.0)


def sample(rel: np.ndarray, rows: np.ndarray, cols: np.ndarray, outside: str = "constant") -> np.ndarray:
    """Bilinear samples of ``rel`` at fractional (row, col); zero (``"constant"``) or clamped outside."""
    coords = np.stack([np.ravel(rows), np.ravel(cols)])
    out = ndimage.map_coordinates(rel, coords, order=1, mode=outside, cval=0.0, prefilter=False)
    return out.reshape(np.shape(rows))


def onto_ellipse(xy: np.ndarray, a: float, b: float) -> np.ndarray:
    """Points moved along their ray from the centre onto the ellipse ``(x/a)^2 + (y/b)^2 = 1``."""
    t = 1.0 / np.sqrt((xy[:, 0] / a) ** 2 + (xy[:, 1] / b) ** 2)
    return xy * t[:, None]


def ellipse_extremes(a: float, b: float) -> np.ndarray:
    """The four points that make an outline's bounding box exactly ``2a x 2b``."""
    return np.array([[a, 0.0], [0.0, b], [-a, 0.0], [0.0, -b]])


def inside_ellipse(x: np.ndarray, y: np.ndarray, a: float, b: float) -> np.ndarray:
    return (x / a) ** 2 + (y / b) ** 2 <= 1.0


def rim_rings(inner_r: float, outer_r: float, rim_height: float) -> tuple[np.ndarray, np.ndarray]:
    """Radii and heights (above the field) of a coin rim's rings, from just outside ``inner_r`` outwards.

    The inner flank rises with a smoothstep over ``min(rim_height, half the rim width)`` (at most 45
    degrees on average, so a die can release it); the rim is then flat out to ``outer_r``.
    """
    flank = min(rim_height, 0.5 * (outer_r - inner_r))
    k = np.arange(1, RIM_FLANK_STEPS + 1) / RIM_FLANK_STEPS
    radii = np.append(inner_r + flank * k, outer_r)
    heights = np.append(rim_height * smoothstep(k), rim_height)
    return radii, heights
