"""What the person wears that the face template has not, given its own shape: glasses as raised frames in front of
the eyes, or left out (``PipelineConfig.glasses``).

``keep`` stands the frames on the relief (:func:`raised_frames`) as a medallist models them: rims and a bridge a
little in front of the face round them, with rounded flanks. ``remove`` leaves the relief the photo's shading makes:
the method already reads a rim's thin dark line as a line or a shadow, not as shape (on held-out renders with drawn
frames the relief in the eyes' band stays within 1.7 % of the depth of the same face's without glasses; filling the
photo under the rims first did no better, bench/README.md, "Tuning record": glasses).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..face.parts import GLASSES

RIM_RISE = 0.05  # a rim stands this share of the relief's depth in front of the face round it
RIM_REACH = 6.0  # px at 701 wide: "the face round it" is the highest within this of the rim (the brow, the nose)
RIM_SOFT = 1.2  # px at 701 wide: the flanks' roundness (a Gaussian's sigma)
RIM_SEARCH = 1.5  # eye widths from an eye's centre: the rim pixels an ellipse is fitted to
MIN_RIM_PIXELS = 20  # fewer found round an eye: no ellipse is fitted there


def glasses_frames(parts, frame_points: np.ndarray) -> np.ndarray | None:
    """The glasses' frames in the working frame, whole, or None when none were found (``parts``, a
    :class:`~basrelief.face.parts.Parts` in the working frame): each rim an ellipse fitted to the rim found round
    that eye (:func:`completed_rims`: the finder misses the rims' tops along the brows), and the bridge as found
    between the eyes."""
    if parts is None:
        return None
    found = np.asarray(parts.labels) == GLASSES
    if not found.any():
        return None
    return completed_rims(found, frame_points) | (found & _bridge_zone(frame_points, found.shape))


def _bridge_zone(frame_points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Where a bridge may be: between the eyes' inner corners, no lower than the eyes (found pixels further down
    the nose are its shading, not a bridge)."""
    from ..face.landmarks import LEFT_EYE, LEFT_EYE_INNER, RIGHT_EYE, RIGHT_EYE_INNER

    p = np.asarray(frame_points, np.float64)[:, :2]
    x0, x1 = sorted((p[RIGHT_EYE_INNER, 0], p[LEFT_EYE_INNER, 0]))
    eyes = p[list(LEFT_EYE) + list(RIGHT_EYE)]
    top, bottom = eyes[:, 1].min(), eyes[:, 1].max()
    rows, cols = np.mgrid[:shape[0], :shape[1]]
    return (cols >= x0) & (cols <= x1) & (rows >= top - (bottom - top)) & (rows <= bottom)


def completed_rims(found: np.ndarray, frame_points: np.ndarray) -> np.ndarray:
    """The two rims as whole ellipses, each fitted (``cv2.fitEllipse``, least squares) to the frame pixels found
    within an eye width and a half of that eye's centre, drawn as thick as the rims found; a side with too little
    of a rim found (fewer than :data:`MIN_RIM_PIXELS`) keeps what was found."""
    from ..face.landmarks import LEFT_EYE, LEFT_EYE_INNER, LEFT_EYE_OUTER, RIGHT_EYE, RIGHT_EYE_INNER, RIGHT_EYE_OUTER

    p = np.asarray(frame_points, np.float64)[:, :2]
    rows, cols = np.nonzero(found)
    xy = np.column_stack([cols, rows]).astype(np.float32)
    out = np.zeros(found.shape, np.uint8)
    thick = max(2, int(round(2 * np.percentile(cv2.distanceTransform(found.astype(np.uint8), cv2.DIST_L2, 3)[found],
                                                  90))))
    for eye, (outer, inner) in ((LEFT_EYE, (LEFT_EYE_OUTER, LEFT_EYE_INNER)),
                                (RIGHT_EYE, (RIGHT_EYE_OUTER, RIGHT_EYE_INNER))):
        centre, span = p[list(eye)].mean(axis=0), float(np.hypot(*(p[outer] - p[inner])))
        close = np.hypot(*(xy - centre).T) < RIM_SEARCH * span
        near = xy[close]
        ellipse = cv2.fitEllipse(near) if len(near) >= MIN_RIM_PIXELS else None
        if ellipse is not None and 0.5 * span < max(ellipse[1]) < 3.0 * span:  # else a strand of hair, a brow
            cv2.ellipse(out, ellipse, 1, thick, cv2.LINE_8)
        else:  # what was found round this eye, as it was
            out[rows[close], cols[close]] = 1
    return out > 0


def raised_frames(heights: np.ndarray, glasses: np.ndarray, mask: np.ndarray, depth: float) -> np.ndarray:
    """The relief (pixel units) with the glasses' frames standing on it: each frame pixel :data:`RIM_RISE` of the
    relief's ``depth`` above the highest of the face within :data:`RIM_REACH` of it (and no higher than the relief's
    highest point), so the rims pass in front of the eye sockets and over the nose, their flanks rounded over
    :data:`RIM_SOFT`. Outside ``mask`` nothing moves."""
    width = heights.shape[1]
    h = np.asarray(heights, np.float32)
    on = glasses & mask
    if not on.any():
        return h
    r = max(1, int(round(RIM_REACH * width / 701)))
    around = cv2.dilate(h, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    # no higher than the relief's own highest point (the nose's tip): the frames do not set its depth
    target = np.maximum(h, np.minimum(around + np.float32(RIM_RISE * depth), h[mask].max()))
    sigma = RIM_SOFT * width / 701
    soft = np.clip(cv2.GaussianBlur(on.astype(np.float32), (0, 0), sigma) * 2.0, 0.0, 1.0)
    target = cv2.GaussianBlur(np.where(on, target, h).astype(np.float32), (0, 0), sigma)
    return np.where(mask, h + soft * np.maximum(target - h, 0.0), h).astype(np.float32)
