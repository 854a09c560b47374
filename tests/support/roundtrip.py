"""Roundtrip of shape recovery on a held-out relief with known geometry (issue 15).

A held-out relief is an ICT face whose identity is a seeded N(0, 1) draw that no training set uses
(seeds from :data:`HELD_OUT_SEED`), rendered to depth, compressed by the paper's target (Sun et al.
AHE) and scaled to a width:depth ratio. Its exact Lambertian images under known lights are fed to
shape recovery, and the recovered normals are compared with the relief's own over the mask's
interior. A 50:1 relief is so flat that every normal is within a few degrees of the view axis, so
the same relief is also judged exaggerated to a face's depth (10:1, 5:1), where a wrong azimuth
costs tens of degrees.
"""

from __future__ import annotations

import cv2
import numpy as np

from basrelief.compress import compress
from basrelief.config import FRAME_SIZE, WIDTH_TO_DEPTH
from basrelief.core.geometry import angular_error_deg, height_to_normals, lambert
from basrelief.shape.scale import scale_to_ratio

HELD_OUT_SEED = 5001  # mapping training draws seeds 0-23 and validates on 1000-1007: 5001 on is unseen
ROUNDTRIP_LIGHTS = ((1.0, 1.0, 1.0), (-1.0, 1.0, 1.0), (0.0, 0.5, 1.0))


def held_out_relief(seed: int = HELD_OUT_SEED, shape: tuple[int, int] = FRAME_SIZE[::-1], width_to_depth: float = WIDTH_TO_DEPTH,
                    identity_modes: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """``(relief, mask)`` of a held-out ICT face: depth -> AHE compression -> ``width_to_depth``.

    ``shape`` is (H, W). The identity is ``identity_modes`` weights drawn from N(0, 1) with ``seed``.
    """
    from basrelief.heads.models import ict_face
    from basrelief.heads.raster import rasterize

    w = np.random.default_rng(seed).standard_normal(identity_modes)
    maps = rasterize(ict_face(identity=w), shape=shape)
    return compress(maps.depth, maps.mask, width_to_depth=width_to_depth), maps.mask


def exaggerate(relief: np.ndarray, mask: np.ndarray, width_to_depth: float) -> np.ndarray:
    """The same relief linearly rescaled to ``width_to_depth`` (deeper for a smaller ratio)."""
    return scale_to_ratio(relief, mask, width_to_depth)


def interior(mask: np.ndarray, margin: int = 3) -> np.ndarray:
    """``mask`` eroded by ``margin`` pixels: the silhouette's step is no part of the shape to recover."""
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin + 1, 2 * margin + 1))
    return cv2.erode(np.asarray(mask, np.uint8), k).astype(bool)


def exact_images(relief: np.ndarray, lights) -> list[np.ndarray]:
    """Exact Lambertian images (albedo 1, attached shadows) of ``relief`` under each light."""
    n = height_to_normals(relief)
    return [lambert(n, l) for l in lights]


def median_normal_error(normals: np.ndarray, relief: np.ndarray, mask: np.ndarray) -> float:
    """Median angle (degrees) between ``normals`` and the relief's own, over the mask's interior."""
    return float(np.median(angular_error_deg(normals, height_to_normals(relief), interior(mask))))
