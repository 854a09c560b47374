"""Raised shapes with the draft a die needs: heights from a signed distance, every flank leaning back.

A die releases a struck coin only if no flank is vertical or undercut: mints ask at least 5 degrees
from the vertical, 15 on lettering. A shape given by its signed distance ``d`` to the outline (mm,
positive inside) becomes the height ``height * clip(d / run + 1/2, 0, 1)``: a ramp centred on the
outline, ``run = height * tan(draft)`` wide, so its slope is ``1 / tan(draft)`` where the distance is a
true one (its gradient has unit length) and less anywhere else. A height field has no undercut by
construction.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

# Flanks are laid this much further back than the mints' minimum: the top is meshed as triangles
# between grid points, and a triangle across the corner of a ramp can be steeper than the ramp itself
# by up to sqrt(2) (tan 21.2 deg = sqrt(2) tan 15 deg).
LETTER_DRAFT_DEG = 22.0
SHAPE_DRAFT_DEG = 10.0  # borders and the rest: the mints' 5 degrees, with the same sqrt(2) and more


def drafted(distance_mm: np.ndarray, height_mm: float, draft_deg: float) -> np.ndarray:
    """Heights (mm) of the shape whose signed distance is ``distance_mm`` (positive inside), its flanks
    ``draft_deg`` from the vertical, centred on the outline."""
    run = height_mm * math.tan(math.radians(draft_deg))
    if run <= 0:
        return np.where(distance_mm > 0, height_mm, 0.0)
    return height_mm * np.clip(distance_mm / run + 0.5, 0.0, 1.0)


def signed_distance(inside: np.ndarray) -> np.ndarray:
    """Signed distance (pixels, positive inside) of a bool shape's pixel centres to its outline, half a pixel
    past the centres either side of it (exact Euclidean distance transforms)."""
    shape = np.asarray(inside, bool).astype(np.uint8)
    d_in = cv2.distanceTransform(shape, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d_out = cv2.distanceTransform(1 - shape, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.where(shape > 0, d_in - 0.5, 0.5 - d_out).astype(np.float32)
