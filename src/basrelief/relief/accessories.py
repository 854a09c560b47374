"""What the person wears that the face template has not, given its own shape: glasses as raised frames in front of
the eyes, or left out (``PipelineConfig.glasses``).

Either way the frames are first taken out of the photo (:func:`without_glasses`): a rim's dark line read as shading
is a groove across the cheek and a ridge over the brow, and the eye behind it a hole. ``keep`` then stands the frames
on the relief (:func:`raised_frames`) as a medallist models them: rims and a bridge a little in front of the face
around them, with rounded flanks.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..face.parts import GLASSES

FILL_MARGIN = 2.0  # px at 701 wide: the glasses found are grown by this before the photo is filled under them
RIM_RISE = 0.05  # a rim stands this share of the relief's depth in front of the face round it
RIM_REACH = 6.0  # px at 701 wide: "the face round it" is the highest within this of the rim (the brow, the nose)
RIM_SOFT = 1.2  # px at 701 wide: the flanks' roundness (a Gaussian's sigma)


def glasses_mask(parts, width: int) -> np.ndarray | None:
    """The frame pixels of the glasses found (:class:`~basrelief.face.parts.Parts` in the working frame), grown by
    :data:`FILL_MARGIN`, or None when none were found."""
    if parts is None:
        return None
    found = np.asarray(parts.labels) == GLASSES
    if not found.any():
        return None
    r = max(1, int(round(FILL_MARGIN * width / 701)))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(found.astype(np.uint8), disc) > 0


def without_glasses(aligned: np.ndarray, glasses: np.ndarray) -> np.ndarray:
    """The grey photo (float32 in [0, 1]) with the glasses' pixels filled from the face round them (Telea's fast
    marching inpainting): the eyes, brows and cheeks as the face has them, to the extent the photo shows them."""
    filled = cv2.inpaint(np.clip(aligned, 0.0, 1.0).astype(np.float32), glasses.astype(np.uint8), 3, cv2.INPAINT_TELEA)
    return np.clip(filled, 0.0, 1.0).astype(np.float32)


def raised_frames(heights: np.ndarray, glasses: np.ndarray, mask: np.ndarray, depth: float) -> np.ndarray:
    """The relief (pixel units) with the glasses' frames standing on it: each frame pixel :data:`RIM_RISE` of the
    relief's ``depth`` above the highest of the face within :data:`RIM_REACH` of it, so the rims pass in front of
    the eye sockets and over the nose, their flanks rounded over :data:`RIM_SOFT`. Outside ``mask`` nothing moves."""
    width = heights.shape[1]
    h = np.asarray(heights, np.float32)
    on = glasses & mask
    if not on.any():
        return h
    r = max(1, int(round(RIM_REACH * width / 701)))
    around = cv2.dilate(h, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    target = np.maximum(h, around + np.float32(RIM_RISE * depth))
    sigma = RIM_SOFT * width / 701
    soft = np.clip(cv2.GaussianBlur(on.astype(np.float32), (0, 0), sigma) * 2.0, 0.0, 1.0)
    target = cv2.GaussianBlur(np.where(on, target, h).astype(np.float32), (0, 0), sigma)
    return np.where(mask, h + soft * np.maximum(target - h, 0.0), h).astype(np.float32)
