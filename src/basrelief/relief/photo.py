"""The photo at the resolution its working frame needs, not at the resolution it was taken at.

The method works in its frame (701x841 by default), whatever the photo's size: a 36-megapixel photo holds
ten times the pixels the frame samples from its face. So the face is looked for on a small copy (a JPEG decoded
at 1/2, 1/4 or 1/8 by DCT scaling, other formats averaged over blocks), the photo-to-frame scale it gives says
how far the photo may be reduced with the frame still sampled from at least its own resolution, and the photo
is read once more, at that reduction, only when it is not the small copy's. A photo too small to be
reduced, or whose face is not found upright on the small copy (the pipeline then turns it, or sculpts its
main subject), is read whole, as before.

The relief's landmarks and photo-to-frame affine are given back in the photo's own pixels.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..config import PipelineConfig
from ..core.imageio import MAX_PIXELS
from ..core.errors import BasReliefError
from ..core.imageio import Photo

# The longer side of the copy the face is looked for on. The detectors' last resort is a pyramid of tiles down
# to 1/8 of the longer side, each at least 128 pixels (face/detect.py): 1024 keeps every tile of it.
FACE_SEARCH_SIDE = 1024
# The frame is sampled from at least FRAME_MARGIN photo pixels per frame pixel where the similarity puts the face:
# the dense alignment stretches parts of the face beyond the similarity's scale, and the landmarks of a small
# copy place the face less exactly.
FRAME_MARGIN = 1.25


def search_size(size: tuple[int, int], side: int = FACE_SEARCH_SIDE) -> tuple[int, int]:
    """The least (width, height) of the copy the face is looked for on: ``side`` on the longer side."""
    w, h = size
    longer = max(w, h)
    return max(1, math.ceil(side * w / longer)), max(1, math.ceil(side * h / longer))


def frame_scale(rgb: np.ndarray, cfg: PipelineConfig) -> float | None:
    """Working-frame pixels per pixel of ``rgb`` where the frame takes the face (the similarity of the face's
    landmarks to the frame's), or None when no face is found upright."""
    from ..face.align import affine_scale, similarity_from_landmarks
    from ..face.landmarks import find_landmarks

    try:
        lm = find_landmarks(rgb, cfg.face_index)
    except BasReliefError:  # no face upright, or not the one asked for: the pipeline's own search decides
        return None
    return affine_scale(similarity_from_landmarks(lm.points, cfg.size, region=cfg.region))


def reduction_allowed(scale: float, reduced_by: int, margin: float = FRAME_MARGIN) -> int:
    """The largest reduction of the photo that keeps ``margin`` photo pixels per frame pixel, from the frame's
    ``scale`` (frame pixels per pixel) on a copy reduced ``reduced_by`` times."""
    return max(1, math.floor(reduced_by / (scale * margin)))


def read_for_frame(path, cfg: PipelineConfig, max_pixels: int = MAX_PIXELS) -> tuple[np.ndarray, int]:
    """The photo at ``path`` as RGB float32 in [0, 1], reduced as far as ``cfg``'s working frame allows, and the
    reduction (1: the photo as it is)."""
    with Photo(path, max_pixels) as photo:
        first = photo.reduction_for(search_size(photo.size)) if photo.size else 1
        if first == 1:
            return photo.picture(1)
        small, got = photo.picture(first)
        scale = frame_scale(small, cfg)
        allowed = 1 if scale is None else reduction_allowed(scale, got)
        want = photo.reduction_for(_size_at(photo.size, allowed))  # the largest the format gives cheaply
        if want == got:
            return small, got
        del small
        return photo.picture(want)


def _size_at(size: tuple[int, int], reduction: int) -> tuple[int, int]:
    return max(1, size[0] // reduction), max(1, size[1] // reduction)


def in_photo_pixels(relief, reduction: int):
    """A relief made from a photo reduced ``reduction`` times, its landmarks and photo-to-frame affine in the
    photo's own pixels: reduced pixel ``x`` has its centre at photo pixel ``r * x + (r - 1) / 2``, and the
    landmarks' z, in pixels as their x and y, grows by ``r`` too."""
    if reduction == 1:
        return relief
    r = float(reduction)
    half = (r - 1.0) / 2.0
    points = np.array(relief.landmarks, np.float32, copy=True)
    if len(points):
        points[:, :2] = points[:, :2] * np.float32(r) + np.float32(half)
        points[:, 2:] *= np.float32(r)
    to_reduced = np.array([[1.0 / r, 0.0, -half / r], [0.0, 1.0 / r, -half / r], [0.0, 0.0, 1.0]])
    affine = np.asarray(relief.affine, np.float64) @ to_reduced
    return replace(relief, landmarks=points, affine=affine)
