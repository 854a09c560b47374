"""How well a fitted face matches a head of known geometry: the true head posed in the working frame,
the face region to compare over, and the depth error there (used by tests/test_fit.py and bench/bench_fit.py).
"""

from __future__ import annotations

import cv2
import numpy as np

from basrelief.prior.fit import weighted_similarity
from basrelief.heads.raster import posed_maps

# MediaPipe's inner lip contour: an open mouth is a hole in the ICT model (no mouth interior), where a
# render shows the inside of the head; depth there is no face's.
INNER_LIPS = (78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191)


def truth_in_frame(mesh, photo_maps, affine: np.ndarray, size: tuple[int, int]):
    """``mesh`` rasterised in the working frame (``size = (W, H)``) exactly where ``affine`` (photo ->
    frame similarity) moves its render ``photo_maps``: the pose is recovered from the vertices' own
    projections, so it is exact up to float rounding."""
    cols, rows, z = photo_maps.project(mesh.vertices)
    a = np.asarray(affine, np.float64)
    k = float(np.sqrt(abs(np.linalg.det(a[:, :2]))))
    xy = np.column_stack([cols, rows]) @ a[:, :2].T + a[:, 2]
    cam = np.column_stack([xy[:, 0], -xy[:, 1], k * z])
    s, rot, t = weighted_similarity(mesh.vertices, cam, np.ones(len(cam)))
    return posed_maps(mesh, rot, s, t, size)


def face_region(points: np.ndarray, size: tuple[int, int], margin: int = 4) -> np.ndarray:
    """The face inside its landmark oval, less the open mouth, eroded by ``margin`` px: (H, W) bool."""
    from basrelief.face.landmarks import FACE_OVAL

    w, h = size
    p = np.asarray(points, np.float64)[:, :2]
    region = np.zeros((h, w), np.uint8)
    cv2.fillPoly(region, [np.rint(p[list(FACE_OVAL)]).astype(np.int32)], 1)
    mouth = np.zeros((h, w), np.uint8)
    cv2.fillPoly(mouth, [np.rint(p[list(INNER_LIPS)]).astype(np.int32)], 1)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin + 1, 2 * margin + 1))
    return cv2.erode(region, k).astype(bool) & ~cv2.dilate(mouth, k).astype(bool)


def depth_error(maps, truth, region: np.ndarray) -> float:
    """RMS depth difference (pixels) between two renders over ``region`` where both cover, after the
    mean offset is removed (a render's depth origin is its farthest point, which says nothing of the face)."""
    m = region & maps.mask & truth.mask
    if not m.any():
        return float("nan")
    d = maps.depth[m].astype(np.float64) - truth.depth[m]
    return float(np.sqrt(np.mean((d - d.mean()) ** 2)))
