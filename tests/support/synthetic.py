"""Height fields with known shape, for the shape-recovery tests and benchmarks.

They are ground truth, not faces: smooth, analytic, with the features whose recovery matters in a
relief (a dome, two concave eye sockets, a nose ridge, cheeks, lips with a crease between them).
"""

from __future__ import annotations

import numpy as np

from basrelief.config import FRAME_SIZE, WIDTH_TO_DEPTH
from basrelief.shape.scale import scale_to_ratio


def _gauss(x, y, cx, cy, sx, sy, amp):
    return amp * np.exp(-0.5 * (((x - cx) / sx) ** 2 + ((y - cy) / sy) ** 2))


def face_mask(h: int, w: int) -> np.ndarray:
    """The ellipse the synthetic face fills: 0.44 of the width across, 0.45 of the height up and down."""
    y, x = np.mgrid[:h, :w].astype(np.float64)
    return ((x - 0.5 * w) / (0.44 * w)) ** 2 + ((y - 0.5 * h) / (0.45 * h)) ** 2 < 1.0


def face_like(h: int = FRAME_SIZE[1], w: int = FRAME_SIZE[0], width_to_depth: float = WIDTH_TO_DEPTH) -> tuple[np.ndarray, np.ndarray]:
    """A face-like relief (H, W) float32 scaled to ``width_to_depth`` on its mask, and the mask.

    Coordinates are fractions of the frame, so any size gives the same shape. Eye sockets and the
    lip crease are concave, the rest convex: a recovery that flips convexity shows it at once.
    """
    y, x = np.mgrid[:h, :w].astype(np.float64)
    x, y = x / w, y / h  # fractions; the image's y grows downwards
    z = 0.35 * np.sqrt(np.clip(1.0 - ((x - 0.5) / 0.46) ** 2 - ((y - 0.5) / 0.48) ** 2, 0.0, None))  # the head
    for cx in (0.34, 0.66):
        z += _gauss(x, y, cx, 0.40, 0.075, 0.045, -0.22)  # eye sockets
        z += _gauss(x, y, cx, 0.40, 0.030, 0.018, 0.06)  # the eyeballs inside them
        z += _gauss(x, y, cx, 0.60, 0.09, 0.07, 0.10)  # cheeks
        z += _gauss(x, y, cx, 0.325, 0.07, 0.012, 0.05)  # brows
    z += _gauss(x, y, 0.5, 0.50, 0.028, 0.12, 0.22)  # nose ridge
    z += _gauss(x, y, 0.5, 0.60, 0.05, 0.03, 0.10)  # nose tip
    z += _gauss(x, y, 0.5, 0.735, 0.10, 0.022, 0.07)  # lips
    z += _gauss(x, y, 0.5, 0.735, 0.085, 0.005, -0.04)  # the crease between the lips
    z += _gauss(x, y, 0.5, 0.86, 0.09, 0.05, 0.06)  # chin
    mask = face_mask(h, w)
    return scale_to_ratio(z, mask, width_to_depth), mask


def sphere_cap(h: int, w: int, radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A spherical cap of footprint ``radius`` (pixels) and peak ``height`` centred in the frame, and its disc."""
    y, x = np.mgrid[:h, :w].astype(np.float64)
    r2 = (x - (w - 1) / 2) ** 2 + (y - (h - 1) / 2) ** 2
    big_r = (radius**2 + height**2) / (2 * height)  # the sphere through the rim and the peak
    mask = r2 < radius**2
    z = np.where(mask, np.sqrt(np.clip(big_r**2 - r2, 0, None)) - (big_r - height), 0.0)
    return z.astype(np.float32), mask
