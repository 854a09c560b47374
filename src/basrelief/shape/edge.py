"""The edge every relief needs to be struck: the relief meets the flat field with a bounded slope, no cliff.

A die cannot strike a vertical wall, and a mesh's silhouette should not stand as a cliff; :func:`bounded_edge`
caps the slope along the silhouette with a distance ramp that rolls the relief over into it, as a head curves away.
The subject's dome (:func:`basrelief.prior.inflate.inflate`) and every portrait relief end in it.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import as_height_field
from ..core.numerics import masked_gaussian


def _distance_inside(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance (pixels) from each mask pixel's centre to the silhouette edge, half a pixel
    short of the nearest outside pixel's centre; 0 outside. The image border counts as outside."""
    m = np.pad(np.asarray(mask, np.uint8), 1)
    d = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    return np.where(mask, np.maximum(d - 0.5, 0.0), 0.0).astype(np.float32)


def smooth_distance_inside(mask: np.ndarray, sigma: float) -> np.ndarray:
    """A distance to the silhouette that is 1-Lipschitz, 0 outside, > 0 inside, free of a pixel mask's staircase.

    ``max(min(d + 1/2, max(G_sigma * sd - 1, 0)), min(d, 1/2))`` with ``d`` the distance inside (``d + 1/2``: to the
    nearest outside pixel's centre) and ``sd`` the signed distance: all are 1-Lipschitz (a Gaussian blur keeps a
    Lipschitz bound, and so do min and max), so a ramp built on it has slope at most its factor, while the blur
    rounds the jaggies a ramp on ``d`` alone streaks. The blurred distance is lowered by a pixel so that it, not the
    staircase's ``d``, is the smaller almost everywhere: with ``min(d, G_sigma * sd)`` the staircase would win along
    every notch of a segmentation mask and stand as ribs across a shoulder ramp (the astronaut's)."""
    d = _distance_inside(mask)
    if sigma <= 0:
        return d
    outside = _distance_inside(~np.asarray(mask, bool))
    signed = np.where(mask, d, -outside).astype(np.float32)  # edge-to-centre distances: steps of 1 across it
    smooth = np.minimum(d + 0.5, np.maximum(cv2.GaussianBlur(signed, (0, 0), sigma) - 1.0, 0.0))
    # a pixel sticking out of the silhouette blurs to <= 0; it keeps half a pixel (still 1-Lipschitz: a max)
    return np.maximum(smooth, np.minimum(d, 0.5))


def bounded_edge(heights: np.ndarray, mask: np.ndarray, max_slope: float = 0.45, *, smooth: float = 1.5,
                 roll: float = 12.0) -> np.ndarray:
    """A height field that meets the flat field (0 outside ``mask``) with slope at most ``max_slope``.

    Parameters
    ----------
    heights : (H, W) heights in pixel units, larger = nearer (values outside ``mask`` are ignored).
    mask : (H, W) bool, the relief's silhouette.
    max_slope : the largest slope (height per pixel) allowed where the relief meets the field: a portrait's
        default, 24 degrees at 50:1, meets it with no cliff yet leaves the jaw and cheeks their own slopes (a
        lower bound caps them too).
    smooth : Gaussian sigma, pixels, of a blur of the capped relief that rounds its kinks.
    roll : Gaussian sigma, pixels, over which the relief rolls over into the cap (0: a hard ``min``): by default as
        a head curves away, not at a ridge.

    Returns
    -------
    (H, W) float32: ``min(heights, max_slope * d)`` with ``d`` the distance to the silhouette, 0 outside
    ``mask``. With ``roll``, what the cap cuts off is blurred before it is taken off (and capped again), so the
    relief rolls over into the ramp like a head curving away, over about ``2 * roll`` pixels inside the crease,
    instead of meeting it at a ridge; the relief's own detail stays up to there, where the hard ``min`` leaves a
    straight ramp, so the head's curvature and the face's detail are kept better (bench/README.md, "Tuning
    record": ``roll``). The blur is a plain one, the field's zeros included: near the silhouette it spreads the cut
    thinner (a normalised blur there would average the deeper cuts inside and sink the ramp's foot to 0, past the
    bound). That
    holds for a relief that rises gently at its own silhouette, as a fused relief does (its prior is a masked
    low-pass there); on one that stands steepest at its edge (a hemisphere) the cuts inside are deep enough to
    sink the foot all the same, so the dome of :func:`inflate` takes no roll (tests/test_inflate.py checks the
    bound, the foot and the interior on the astronaut's relief). Then the ``smooth`` blur (normalised over the
    mask, so the field's zeros do not pull the relief down) rounds what is left, such as a low step of the relief
    a few pixels inside its edge, and the cap is taken once more. Near the edge the cap is
    active and its gradient is ``max_slope`` (the distance's gradient has unit length), so the bound holds
    exactly wherever it is active; heights farther than ~``2 * roll`` from the crease change by the blur only.
    """
    h, m = as_height_field(heights, mask, dtype=np.float32)
    if m is None:
        raise ConfigError("bounded_edge needs the relief's mask")
    if not max_slope > 0:
        raise ConfigError(f"max_slope must be positive, got {max_slope}")
    if smooth < 0 or roll < 0:
        raise ConfigError(f"smooth and roll must be >= 0, got {smooth} and {roll}")
    cap = np.float32(max_slope) * smooth_distance_inside(m, 4 * smooth)  # wide: rounds the staircase of a pixel mask
    h = np.where(m, np.maximum(h, 0.0), 0.0).astype(np.float32)
    out = np.minimum(h, cap)
    if roll > 0:
        cut = cv2.GaussianBlur(h - out, (0, 0), roll, borderType=cv2.BORDER_CONSTANT)
        out = np.minimum(h - cut, cap)
    if smooth > 0:
        out = np.minimum(masked_gaussian(out, m, smooth), cap)
    return np.where(m, np.maximum(out, 0.0), 0.0).astype(np.float32)
