"""Masks from landmarks: the head region the relief covers, and the eye regions NPR treats apart.

Both work in whatever frame the landmarks are in (photo or canonical), since "up" is taken from
the face itself: perpendicular to the eye line, towards the forehead.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..config import FRAME_SIZE
from .landmarks import FACE_OVAL, LEFT_BROW, LEFT_EYE, LIPS, RIGHT_BROW, RIGHT_EYE, eye_centres

_SHIFT = 4  # fillPoly sub-pixel bits: vertices at 1/16 pixel
# The head region's defaults, shared by the functions that draw it: the face oval grows above the eyes by this
# fraction of its height above the eye line (the forehead and the hair line), and its edge is feathered over
# this fraction of the frame height.
FOREHEAD_EXTEND = 0.6
MASK_FEATHER = 0.03


def _face_up(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Mid-point of the eyes, the unit vector towards the forehead (image rows grow down), eye distance."""
    re, le = eye_centres(points)
    d = le - re
    dist = float(np.hypot(*d))
    up = np.array([d[1], -d[0]]) / max(dist, 1e-9)  # eye line turned 90 degrees towards image-up
    return (re + le) / 2, up, dist


def _fill(polygon: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    img = np.zeros((h, w), np.uint8)
    hull = cv2.convexHull(np.round(np.asarray(polygon, np.float64) * (1 << _SHIFT)).astype(np.int32))
    cv2.fillPoly(img, [hull], 1, lineType=cv2.LINE_8, shift=_SHIFT)
    return img


def head_polygon(points: np.ndarray, *, forehead_extend: float = FOREHEAD_EXTEND) -> np.ndarray:
    """The face oval (36 points) with its part above the eyes stretched upwards by ``forehead_extend``
    of its height above the eye line, to take in the forehead and the top of the hair line."""
    p = np.asarray(points, np.float64)[:, :2]
    mid, up, _ = _face_up(p)
    oval = p[list(FACE_OVAL)]
    above = np.clip((oval - mid) @ up, 0.0, None)
    return oval + forehead_extend * above[:, None] * up


def soft_face_mask(points: np.ndarray, size: tuple[int, int] | None = None, *,
                   forehead_extend: float = FOREHEAD_EXTEND, mask_feather: float = MASK_FEATHER) -> np.ndarray:
    """The head region as float32 weights in [0, 1] of a frame ``size = (W, H)`` (default: the paper's
    working frame): the face oval extended by ``forehead_extend`` (:func:`head_polygon`), its edge feathered
    over ``mask_feather * H`` pixels (a Gaussian; 0.5 on the outline)."""
    w, h = size if size is not None else FRAME_SIZE
    m = _fill(head_polygon(points, forehead_extend=forehead_extend), (w, h)).astype(np.float32)
    sigma = mask_feather * h / 2
    if sigma > 0.3:
        m = _blur_roi(m, sigma)
    return m


def _blur_roi(m: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of a 0/1 mask, only over its bounding box grown by 4 sigma (zero elsewhere)."""
    rows, cols = np.nonzero(m.any(axis=1))[0], np.nonzero(m.any(axis=0))[0]
    if len(rows) == 0:
        return m
    g = int(np.ceil(4 * sigma))
    y0, y1 = max(0, rows[0] - g), min(m.shape[0], rows[-1] + g + 1)
    x0, x1 = max(0, cols[0] - g), min(m.shape[1], cols[-1] + g + 1)
    out = np.zeros_like(m)
    out[y0:y1, x0:x1] = cv2.GaussianBlur(m[y0:y1, x0:x1], (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
    return out


def face_mask(points: np.ndarray, size: tuple[int, int] | None = None, *, forehead_extend: float = FOREHEAD_EXTEND,
              mask_feather: float = MASK_FEATHER) -> np.ndarray:
    """The foreground (head) mask, bool (H, W): the feathered mask (:func:`soft_face_mask`) at one half, so
    corners are rounded."""
    return soft_face_mask(points, size, forehead_extend=forehead_extend, mask_feather=mask_feather) >= 0.5


def eye_regions(points: np.ndarray, size: tuple[int, int] | None = None, *, eye_margin: float = 0.12) -> np.ndarray:
    """Both eyes with their brows, bool (H, W) of a frame ``size = (W, H)`` (default: the paper's working
    frame): each eye's contour and brow hull grown by ``eye_margin`` times the eye-centre distance (for NPR's
    lower line threshold around the eyes)."""
    w, h = size if size is not None else FRAME_SIZE
    p = np.asarray(points, np.float64)[:, :2]
    _, _, dist = _face_up(p)
    m = _fill(p[list(LEFT_EYE + LEFT_BROW)], (w, h)) | _fill(p[list(RIGHT_EYE + RIGHT_BROW)], (w, h))
    margin = eye_margin * dist
    if margin <= 0:
        return m.astype(bool)
    rows, cols = np.nonzero(m.any(axis=1))[0], np.nonzero(m.any(axis=0))[0]
    out = np.zeros((h, w), bool)
    if len(rows) == 0:
        return out
    g = int(np.ceil(margin)) + 1
    y0, y1 = max(0, rows[0] - g), min(h, rows[-1] + g + 1)
    x0, x1 = max(0, cols[0] - g), min(w, cols[-1] + g + 1)
    d = cv2.distanceTransform((1 - m[y0:y1, x0:x1]).astype(np.uint8), cv2.DIST_L2, 5)
    out[y0:y1, x0:x1] = d <= margin
    return out


def painted_regions(points: np.ndarray, size: tuple[int, int], brows: bool = True) -> np.ndarray:
    """Where a face's picture is its colour more than its shading, bool (H, W): the lips and what lies between them
    (lipstick, teeth, the dark of an open mouth) and, with ``brows``, the eyebrows (hair): each landmark
    contour's hull."""
    w, h = size
    p = np.asarray(points, np.float64)[:, :2]
    m = _fill(p[list(LIPS)], (w, h))
    if brows:
        m = m | _fill(p[list(LEFT_BROW)], (w, h)) | _fill(p[list(RIGHT_BROW)], (w, h))
    return m.astype(bool)


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` with its holes filled: all but the background 4-connected to the frame's border (as
    ``scipy.ndimage.binary_fill_holes``, by one flood fill: a tenth of the time)."""
    outside = np.pad(~np.asarray(mask, bool), 1, constant_values=True).astype(np.uint8)
    cv2.floodFill(outside, None, (0, 0), 2, flags=4)
    return (outside != 2)[1:-1, 1:-1]


def own_share(shape: tuple[int, int], own: tuple, others: list[tuple]) -> np.ndarray:
    """Where a photo belongs to one face rather than to any of ``others``, bool (H, W); each face is
    ``(centre (x, y), size)`` in photo pixels.

    A pixel belongs to the face whose centre is nearest in units of that face's size: a person's body
    spans a few face sizes around the face, so a nearer (larger) person's shoulders reach further than
    those of one further back, and touching silhouettes are parted along a curve between the two."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)

    def reach(face) -> np.ndarray:
        (cx, cy), size = face
        return np.hypot(xx - np.float32(cx), yy - np.float32(cy)) / np.float32(max(float(size), 1.0))

    mine = reach(own)
    keep = np.ones((h, w), bool)
    for other in others:
        keep &= mine <= reach(other)
    return keep
